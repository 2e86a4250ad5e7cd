"""Finding what concurrent writers could leave broken in a shared world model, and how to mend it.

A relation has at most one current value (the integrity shapes say so, and every write is checked
against them). A shared store guards each update against a concurrent creation of the same relation
(see :func:`agrikb.kb.store.creation_guards`), but an engine that does not serialise concurrent
updates (Oxigraph evaluates each update's ``WHERE`` on a snapshot) can apply both; a world model
written by an older agrikb or by another tool can hold such a relation too, and every write to it
is then refused.

:func:`resolve` picks the value to keep: the newest (``prov:generatedAtTime``), then the greatest
IRI, a rule every process applies alike, so that robots repairing at once agree. The others stay
in the provenance, invalidated when the kept one was generated (the same triple, whoever writes
it). A shared store applies it after each commit that gave a relation a current value; the world
model's ``repair`` (``agrikb repair``) applies it to every relation.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from datetime import UTC, datetime

from rdflib import Literal, URIRef


@dataclass(frozen=True)
class Repair:
    """One relation with several current values, or with twins of its kind between the same
    objects: the relation and value kept, the values no longer current, the twins removed."""

    relation: URIRef
    kept: URIRef | None
    dropped: tuple[URIRef, ...]
    #: When the kept value was generated (an ``xsd:dateTime``), if the provenance says.
    at: Literal | None = None
    removed: tuple[URIRef, ...] = ()

    def describe(self) -> str:
        """What the repair does, in words."""
        said = [f"removed its twin {', '.join(str(r) for r in self.removed)}"] if self.removed else []
        if self.dropped:
            said.append(f"invalidated {', '.join(str(d) for d in self.dropped)}")
        return f"{self.relation}: kept {self.kept} as its current value, {' and '.join(said)}"


_NEVER = datetime.min.replace(tzinfo=UTC)


def _rank(value: URIRef, time: object) -> tuple[datetime, str]:
    """A value's place in the order of :func:`doubled`: its generation time (a time without zone
    read as UTC; none at all ranks first), then its IRI."""
    when = time.toPython() if isinstance(time, Literal) else None
    if not isinstance(when, datetime):
        return _NEVER, str(value)
    return (when if when.tzinfo else when.replace(tzinfo=UTC)), str(value)


def resolve(relation: URIRef, values: Iterable[tuple[URIRef, object]]) -> Repair | None:
    """Which of ``relation``'s current values (each with its ``prov:generatedAtTime``, or None) to
    keep, and which to drop; None when there is only one."""
    ranked = sorted(set(values), key=lambda v: _rank(*v), reverse=True)
    if len(ranked) < 2:
        return None
    kept, time = ranked[0]
    return Repair(relation, kept, tuple(sorted(v for v, _ in ranked[1:])),
                  time if isinstance(time, Literal) else None)


def resolve_twins(twins: Iterable[tuple[URIRef, URIRef | None, object]]) -> Repair | None:
    """Which of several relations of one kind between the same objects (each with its current value
    and that value's time, or None) to keep: the one whose value is newest, then the greatest IRI;
    None when there is only one."""
    ranked = sorted(set(twins), key=lambda t: (_rank(t[1] or t[0], t[2])[0], str(t[0])), reverse=True)
    if len(ranked) < 2:
        return None
    relation, kept, time = ranked[0]
    return Repair(relation, kept, tuple(sorted(v for _, v, _ in ranked[1:] if v is not None)),
                  time if isinstance(time, Literal) else None, tuple(sorted(r for r, _, _ in ranked[1:])))
