"""The world model: objects, their parts and connections, and reified relations with provenance.

A :class:`WorldModel` is an object you pass around; it holds no global state. Its store keeps four
named graphs apart: the ontology, the asserted facts, the facts inferred from them, and the
provenance of every relation value. Every write goes through a transaction, so a write that fails
its checks leaves all four exactly as they were.
"""

from __future__ import annotations

import logging
import random
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from datetime import datetime
from enum import StrEnum
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pyoxigraph as ox
from prov.model import ProvDocument
from rdflib import RDF, RDFS, XSD, Dataset, Graph, Literal, URIRef
from rdflib.namespace import PROV
from rdflib.query import Result, ResultRow
from rdflib.term import Node

from ..errors import AgrikbError, ConflictError, InputError, IntegrityError, NotInvertibleError, UnknownTermError
from ..output import atomic_text, check_writable
from ..resources import ontology_fingerprint, ontology_triples
from . import integrity, provenance, sparql, uncertainty
from .loading.files import ENTITY_LIMIT
from .loading.loader import load_into
from .namespace import AGK, GRAPH, ID
from .naming import (
    execution_iri,
    free_value_iri,
    name_from_iri,
    next_unused,
    object_iri,
    quality_iri,
    relation_iri,
)
from .provenance import Clock, Derived, ExecutionOutcome, Measured, Nominal, Origin, OriginKind, utc_now
from .reasoning import (
    SCHEMA_PREDICATES,
    SCHEMA_TYPES,
    ClosureFunction,
    Reasoner,
    Releasing,
    Retracting,
    as_reasoner,
    changes_schema,
    fingerprint,
    structural,
)
from .relations import (
    CURRENT_TERMS,
    Relation,
    RelationKind,
    as_vector,
    compose,
    current_triples,
    format_vector,
    kind_class,
    relation_kind,
)
from .rendering import plain_iri
from .repair import Repair, resolve, resolve_twins
from .specs import open_store
from .store import WORLD_GRAPHS, KeepsClosure, OxigraphMemoryStore, Store
from .terms import Triple, as_iri, as_literal, iris, optional_iri, to_oxigraph
from .topology import Inconsistency, closure, inconsistencies, least_chain, reaches, shortest_chain

log = logging.getLogger(__name__)

T = TypeVar("T")
ONTOLOGY = GRAPH.ontology
ASSERTED = GRAPH.asserted
INFERRED = GRAPH.inferred
PROVENANCE = GRAPH.provenance


@dataclass(frozen=True, eq=False)
class ValueRecord:
    """One value of a relation as its provenance records it."""

    iri: URIRef
    relation: URIRef
    source: str | None
    target: str | None
    revision: int
    vector: np.ndarray | None
    origin: OriginKind | None
    time: str | None


class Fusion(StrEnum):
    """What became of a new estimate of a relation (see :meth:`WorldModel.observe`)."""

    NEW = "new"  #: the relation had no belief; the estimate is it
    FUSED = "fused"  #: within the gate of the belief: fused with it
    CONFLICT = "conflict"  #: outside the gate: the more trusted of the two was kept, the conflict recorded


@dataclass(frozen=True, eq=False)
class Observation:
    """A new estimate as the world model took it: the relation now, the value the estimate was
    recorded as, what became of it, and (against a belief) their squared Mahalanobis distance."""

    relation: Relation
    estimate: URIRef
    fusion: Fusion
    distance2: float | None = None
    conflict: URIRef | None = None
    kept_estimate: bool = True  #: in a conflict: whether the estimate won


@dataclass(frozen=True, eq=False)
class Conflict:
    """A recorded conflict between two values of one relation (see :meth:`WorldModel.conflicts`)."""

    iri: URIRef
    relation: URIRef
    kept: ValueRecord
    rejected: ValueRecord
    distance2: float
    gate: float
    time: str | None

    def describe(self) -> str:
        """One line for a person."""
        def value(r: ValueRecord) -> str:
            vec = format_vector(r.vector) if r.vector is not None else "?"
            return f"{r.origin or 'unknown'} {vec} (revision {r.revision})"

        return (f"{self.kept.source} -> {self.kept.target}: {value(self.kept)} kept over {value(self.rejected)}; "
                f"squared Mahalanobis distance {self.distance2:.4g} beyond the gate {self.gate:.4g}"
                + (f" ({self.time})" if self.time else ""))


@dataclass(frozen=True)
class Hypothesis:
    """An open hypothesis (see :mod:`agrikb.kb.association`): that an ambiguous detection is the
    object ``candidate``, with its ``weight`` among the detection's hypotheses."""

    iri: URIRef
    detection: URIRef
    candidate: str
    weight: float
    time: str | None


@dataclass(frozen=True)
class PendingInference:
    """What the next inference has to do: recompute the closure from scratch, or absorb and retract
    the statements asserted and removed since the last one (see :meth:`WorldModel.ensure_inferred`)."""

    recompute: bool
    absorb: int
    retract: int

    def __bool__(self) -> bool:
        return self.recompute or bool(self.absorb or self.retract)


class _Schema(Exception):  # noqa: N818 - not an error: load_files reads the files as one transaction
    """A file after the first defines classes or properties."""


def _double(v: float) -> Literal:
    return Literal(float(v), datatype=XSD.double)


def _vector(g: Graph, node: Node) -> np.ndarray | None:
    """The ``agk:x``, ``agk:y``, ``agk:z`` of ``node`` in ``g`` as a vector; None unless all three are there."""
    return _vector_of({p: list(g.objects(node, p)) for p in (AGK.x, AGK.y, AGK.z)}, node)


def _first(said: dict[Node, list[Node]], p: URIRef) -> Node | None:
    """The first object of ``p`` in what :meth:`WorldModel._properties` read (as ``Graph.value`` would)."""
    found = said.get(p)
    return found[0] if found else None


def _vector_of(said: dict[Node, list[Node]], node: Node) -> np.ndarray | None:
    """:func:`_vector` from what was read of ``node``."""
    x, y, z = (_first(said, p) for p in (AGK.x, AGK.y, AGK.z))
    if x is None or y is None or z is None:
        return None
    if isinstance(x, Literal) and isinstance(y, Literal) and isinstance(z, Literal):
        return np.array([float(x), float(y), float(z)])
    raise IntegrityError(f"the components of {node} must be literals, got {x!r}, {y!r}, {z!r}")


def _origin_of(record: dict[Node, list[Node]]) -> OriginKind | None:
    """Which origin a value's record gives it (its class), if any."""
    for t in record.get(RDF.type, ()):
        if isinstance(t, URIRef) and t in provenance.ORIGIN_NAME:
            return provenance.ORIGIN_NAME[t]
    return None


def _route(chain: Sequence[Relation]) -> str:
    """``3 hops via stem, wire``: a chain's length and the objects it passes."""
    via = ", ".join(r.target for r in chain[:-1])
    return f"{len(chain)} hop{'s' if len(chain) != 1 else ''}" + (f" via {via}" if via else "")


class WorldModel:
    """A robot's beliefs about the greenhouse and itself.

    ``store`` holds the quads (Oxigraph in memory by default), ``clock`` stamps provenance (wall
    clock by default; scenarios pass a simulated one) and ``reasoner`` computes the inferred graph
    (:class:`~agrikb.kb.reasoning.RuleReasoner` by default; a closure function such as
    :func:`~agrikb.kb.reasoning.owlrl_closure` is accepted too).
    """

    def __init__(self, store: Store | None = None, *, clock: Clock | None = None,
                 reasoner: Reasoner | ClosureFunction | None = None, writer: str | None = None) -> None:
        self.store: Store = store or OxigraphMemoryStore()
        self.clock: Clock = clock or utc_now
        self.reasoner: Reasoner = as_reasoner(reasoner)
        # Several writers on one shared store mint value IRIs of their own.
        self.writer = writer
        self._stale = True  # the inferred graph must be computed again from scratch
        self._added: list[Triple] = []  # asserted since the last inference; absorbed incrementally
        self._removed: list[Triple] = []  # taken out since the last inference; retracted incrementally
        self._depth = 0
        self._priors: dict[OriginKind, np.ndarray] = {}
        self._drift: dict[URIRef, float] | None = None  # agk:driftRate by class, read when first needed
        self._hierarchy: dict[Any, frozenset[Any]] = {}  # what integrity checks found above each class
        self._drift_of: dict[Node, float] = {}  # by asserted type of an object
        self._load_times: dict[Node, Node | None] = {}  # by activity: see _load_time
        for prefix, ns in (("agk", str(AGK)), ("id", str(ID)), ("prov", str(PROV))):
            self.store.dataset().bind(prefix, ns, replace=True)
        #: Whether the inferred graph the store kept was used as it was (a disk world model reopened
        #: with the fingerprint of this ontology and reasoner), not computed again.
        self.closure_reused = False
        self._keeper = self.store if isinstance(self.store, KeepsClosure) else None
        self._fingerprint = fingerprint(self.reasoner) if self._keeper is not None else ""
        self._closure_kept = False
        if self._keeper is not None and self._keeper.ontology_fingerprint() != ontology_fingerprint():
            if len(self.store.graph(ONTOLOGY)):
                log.warning("the stored ontology is not this agrikb's: replaced by it, and the closure computed again")
            self._keeper.set_ontology(ontology_triples(), ontology_fingerprint())
        elif len(self.store.graph(ONTOLOGY)) == 0:
            self.store.add(ONTOLOGY, ontology_triples())
        if self._keeper is not None:
            kept = self._keeper.closure_fingerprint()
            if kept == self._fingerprint:
                self._stale = False
                self.closure_reused = self._closure_kept = True
            elif kept is not None:
                log.warning("the stored closure was computed from another ontology, reasoner or agrikb: "
                            "computing it again, once")

    # ----------------------------------------------------------------- graphs and transactions

    def graph(self, name: URIRef) -> Graph:
        """One of the named graphs (``ONTOLOGY``, ``ASSERTED``, ``INFERRED``, ``PROVENANCE``)."""
        return self.store.graph(name)

    @classmethod
    def open(cls, spec: str = "memory", *, dataset: str | None = None, create: bool = False,
             timeout: float | None = None, drop_incomplete: bool = False, **kwargs: Any) -> WorldModel:
        """A world model on the store ``spec`` names: ``memory``, ``disk:PATH`` or ``sparql:URL``
        (``dataset`` names one world model among several on a disk directory or a server; ``create``
        makes a disk store, or a dataset of one, that does not exist yet; ``timeout``: seconds a
        SPARQL server has to answer a request, as ``sparql:URL?timeout=SECONDS`` gives it too;
        ``drop_incomplete``: empty a disk store or a server's dataset of an import that never
        finished, which is refused otherwise)."""
        store = open_store(spec, dataset=dataset, create=create, timeout=timeout, drop_incomplete=drop_incomplete)
        try:
            return cls(store, **kwargs)
        except BaseException:
            store.close()  # a disk store's lock released
            raise

    @contextmanager
    def transaction(self) -> Iterator[None]:
        """Group writes: all of them happen, or (on an exception) none does. The outermost
        transaction ends by checking the integrity shapes on the nodes it wrote."""
        if self._depth:
            try:
                with self.store.transaction():  # a savepoint: a failed inner write undoes itself
                    yield
            except BaseException:
                self._stale = True
                raise
            return
        self._depth += 1
        try:
            with self.store.transaction():
                yield
                self._check_written()
        except BaseException:
            self._stale = True
            self._forget_schema()
            raise
        finally:
            self._depth -= 1
        if self.store.unsettled():
            self.settle()

    def _check_written(self) -> None:
        touched = {t[0] for op, g, t in self.store.pending() if g == ASSERTED}
        if not touched:
            return
        report = integrity.check(self.store, touched, hierarchy=self._hierarchy)
        if not report:
            raise IntegrityError(f"the write would break the world model: {'; '.join(report.failures)}")

    def refresh(self) -> bool:
        """See what other writers of a shared store committed; True if anything changed. What the
        store replays of their commits is absorbed by the next inference as this world model's own
        writes are; when it reads the whole world again instead, the closure is computed again,
        and a warning says why."""
        try:
            changed = self.store.refresh()
        except BaseException:
            self._stale = True  # the view may have been read in part
            self._forget_schema()
            raise
        if changed:
            done = self.store.refreshed()
            if done.whole:
                log.warning("read the whole world model again: %s", done.reason)
                self._stale = True
                self._forget_schema()
            else:
                self.note_asserted(added=[t for g, t in done.added if g == ASSERTED],
                                   removed=[t for g, t in done.removed if g == ASSERTED])
        if self.store.unsettled():  # a transaction from the outbox met another writer's
            self.settle()
        return changed

    @property
    def in_transaction(self) -> bool:
        """Whether a transaction of this world model is open."""
        return self._depth > 0

    def pending_inference(self) -> PendingInference:
        """What :meth:`ensure_inferred` will do next."""
        return PendingInference(self._stale, len(self._added), len(self._removed))

    def invalidate_inference(self) -> None:
        """Have the next inference compute the closure from scratch (say, after the asserted graph was
        replaced wholesale)."""
        self._stale = True
        self._forget_schema()

    def mark_inferred(self) -> None:
        """Declare the inferred graph up to date with the asserted facts, nothing pending: for a writer
        that computed the closure itself (the bulk loader does, while Oxigraph indexes the load). A
        store that keeps the closure records it at the next :meth:`ensure_inferred`."""
        self._stale, self._added, self._removed = False, [], []
        self._closure_kept = False

    def note_asserted(self, added: Iterable[Triple] = (), removed: Iterable[Triple] = ()) -> None:
        """Tell the world model of statements added to or removed from its asserted graph directly on
        its store, around its checks: the next inference absorbs and retracts them."""
        added, removed = list(added), list(removed)
        if any(t[1] in (AGK.driftRate, RDFS.subClassOf) for t in (*added, *removed)):
            self._forget_schema()
        if self._stale:
            return
        self._added.extend(structural(added))
        removed = structural(removed)
        if removed and isinstance(self.reasoner, Retracting):
            self._removed.extend(removed)
        elif removed:
            self._stale = True

    def transact(self, work: Callable[[], T], *, retries: int = 8, backoff: float = 0.05) -> T:
        """Run ``work`` as one transaction on a fresh view; if another writer changed the same facts
        first, look again and retry (a bounded number of times, with jittered exponential backoff
        capped at one second)."""
        for attempt in range(retries + 1):
            self.refresh()
            try:
                with self.transaction():
                    return work()
            except ConflictError:
                if attempt == retries:
                    raise
                time.sleep(min(1.0, backoff * 2 ** attempt) * (0.5 + random.random()))
        raise AssertionError("unreachable")

    def clear(self) -> None:
        """Forget every object, relation and value (the ontology stays)."""
        self.store.clear()
        self._stale = True
        self._forget_schema()

    def close(self) -> None:
        """Release the store (a disk store can then be opened by another process)."""
        try:
            if self._keeper is not None and not self._stale and not self.store.in_transaction:
                with suppress(AgrikbError, OSError):  # best effort: the next open computes it otherwise
                    self.ensure_inferred()  # what is pending absorbed, and the closure kept for the next open
        finally:
            if isinstance(self.reasoner, Releasing):
                self.reasoner.release()
            self.store.close()

    def _write(self, graph: URIRef, triples: Iterable[Triple]) -> None:
        self._change(self.store.add, graph, list(triples))

    def _unwrite(self, graph: URIRef, triples: Iterable[Triple]) -> None:
        self._change(self.store.remove, graph, list(triples))

    def _change(self, op: Callable[[URIRef, list[Triple]], None], graph: URIRef, triples: list[Triple]) -> None:
        with self.transaction():
            op(graph, triples)
        if graph == ASSERTED:
            if op == self.store.add:
                self.note_asserted(added=triples)
            else:
                self.note_asserted(removed=triples)  # a reasoner that cannot retract recomputes

    def statements(self) -> int:
        """How many statements the world model holds: asserted, inferred and provenance (not the
        ontology), counted by the store."""
        rows = self.select("statements", values={"graphs": list(WORLD_GRAPHS)})
        return int(as_literal(rows[0].n, "a count")) if rows else 0

    def snapshot(self) -> dict[URIRef, frozenset[Triple]]:
        """The content of the world graphs, for comparing before and after."""
        return {g: frozenset(self.graph(g)) for g in WORLD_GRAPHS}

    # ----------------------------------------------------------------- names and classes

    def iri(self, name: str | URIRef) -> URIRef:
        """The object called ``name`` (or the object IRI itself), or :class:`UnknownTermError`."""
        if isinstance(name, URIRef):
            if next(self.store.triples((ASSERTED,), (name, AGK.name, None)), None) is not None:
                return name
            raise UnknownTermError(f"unknown object {name}")
        found = next(self.store.triples((ASSERTED,), (None, AGK.name, Literal(name))), None)
        if found is None:
            raise UnknownTermError(f"unknown object {name!r}")
        return as_iri(found[0], f"object {name!r}")

    def has_object(self, name: str) -> bool:
        """Whether an object called ``name`` exists."""
        return (None, AGK.name, Literal(name)) in self.graph(ASSERTED)

    def name(self, iri: Node) -> str:
        """The name of an object IRI; :class:`UnknownTermError` for any other term."""
        found = next(self.store.triples((ASSERTED,), (iri, AGK.name, None)), None)
        if found is None:
            raise UnknownTermError(f"unknown object {iri}")
        return str(found[2])

    def objects(self) -> list[str]:
        """The names of all objects, sorted."""
        return sorted(str(n) for n in self.graph(ASSERTED).objects(None, AGK.name))

    def classes_of(self, name: str) -> set[URIRef]:
        """Every class (IRI) of the object, asserted or inferred."""
        iri = self.iri(name)
        self.ensure_inferred()
        return {c for g in (ASSERTED, INFERRED) for c in self.graph(g).objects(iri, RDF.type) if isinstance(c, URIRef)}

    def is_a(self, name: str, cls: URIRef) -> bool:
        """Whether the object belongs to ``cls`` (through subclasses too)."""
        return cls in self.classes_of(name)

    def known_class(self, cls: URIRef) -> bool:
        """Whether ``cls`` is a class of physical objects, in the ontology or asserted."""
        return self.is_subclass(cls, AGK.PhysicalObject)

    def is_subclass(self, cls: Node, ancestor: URIRef, extra: Graph | None = None) -> bool:
        """Whether ``cls`` is ``ancestor`` or a subclass of it, in the ontology, the asserted classes
        and ``extra`` (classes a world file is about to add)."""
        graphs = [self.graph(ONTOLOGY), self.graph(ASSERTED)] + ([extra] if extra is not None else [])
        return reaches(cls, ancestor, lambda c: [o for g in graphs for o in g.objects(c, RDFS.subClassOf)])

    def resolve_class(self, cls: str | URIRef) -> URIRef:
        """``"Stem"``, ``"agk:Stem"`` or an IRI, as a known object class."""
        if isinstance(cls, str) and not isinstance(cls, URIRef):
            local = cls.removeprefix("agk:")
            iri = URIRef(str(AGK) + local) if ":" not in local else URIRef(local)
        else:
            iri = URIRef(cls)
        if not self.known_class(iri):
            raise UnknownTermError(f"unknown object class {cls!r}")
        return iri

    # ----------------------------------------------------------------- objects and mereology

    def add_object(self, name: str, cls: str | URIRef, *, part_of: str | None = None) -> URIRef:
        """Create an object of class ``cls`` called ``name``, optionally as a part of ``part_of``."""
        if not isinstance(name, str) or not name or name != name.strip():
            raise IntegrityError(f"object name {name!r}: expected a non-empty name without outer spaces")
        klass = self.resolve_class(cls)
        if self.has_object(name):
            raise IntegrityError(f"an object called {name!r} exists already")
        iri = object_iri(name)
        if (iri, None, None) in self.graph(ASSERTED) or (None, None, iri) in self.graph(ASSERTED):
            raise IntegrityError(f"object IRI {iri} is in use")
        with self.transaction():
            self._write(ASSERTED, [(iri, RDF.type, klass), (iri, AGK.name, Literal(name))])
            if part_of is not None:
                self.add_part(name, part_of)
        return iri

    def add_part(self, part: str, whole: str) -> None:
        """Assert that ``part`` is part of ``whole``; refuses a part-whole cycle."""
        p, w = self.iri(part), self.iri(whole)
        if p == w or self._part_path(w, p):
            raise IntegrityError(f"{part!r} part of {whole!r} would make a part-whole cycle")
        self._write(ASSERTED, [(p, AGK.partOf, w)])

    def _part_path(self, start: Node, goal: Node) -> bool:
        g = self.graph(ASSERTED)
        if (None, AGK.partOf, goal) not in g and (goal, AGK.hasPart, None) not in g:
            return False  # nothing is a part of goal: no chain of wholes leads down to it
        return reaches(start, goal, lambda n: [*g.objects(n, AGK.partOf), *g.subjects(AGK.hasPart, n)])

    def wholes(self, name: str | URIRef) -> list[str]:
        """What the object is a part of, asserted or inferred, by name."""
        iri = self.iri(name)
        self.ensure_inferred()
        asserted = self.graph(ASSERTED)
        return sorted({str(n) for g in (ASSERTED, INFERRED) for w in self.graph(g).objects(iri, AGK.partOf)
                       if (n := asserted.value(w, AGK.name)) is not None})

    def parts(self, whole: str) -> list[str]:
        """Every part of ``whole``, asserted or inferred, by name."""
        rows = self.select("parts", {"whole": self.iri(whole)})
        return sorted({str(r.name) for r in rows})

    # ----------------------------------------------------------------- reading relations

    def relation(self, source: str, target: str, kind: str = "topographic") -> Relation | None:
        """The relation of ``kind`` from ``source`` to ``target``, stored either way, or None.

        A topographic relation stored the other way comes back with its vector negated; a physical
        relation stored the other way raises :class:`NotInvertibleError`.
        """
        kind = relation_kind(kind)
        cls = kind_class(kind)
        a, b = self.iri(source), self.iri(target)
        rows = sparql.select_rows(self.store, "relation_between", {"a": a, "b": b, "kind": cls})
        if not rows:
            return None
        row = next((r for r in rows if r.source == a), rows[0])  # the asked direction, if stored
        reverse = row.source != a
        if reverse and kind == "physical":
            raise NotInvertibleError(
                f"the physical relation between {source!r} and {target!r} is stored from {target!r} "
                f"to {source!r}; a physical model cannot be reversed")
        return self._read_relation(as_iri(row.relation, "a relation"), kind, source, target, a, b, reverse)

    def hops(self, name: str, excluding: Iterable[str] = ()) -> list[Relation]:
        """The topographic relations of ``name``, each oriented from it, to the objects of
        :meth:`neighbours` (in their order): what :meth:`relation` gives for each, in one query."""
        me = self.iri(name)
        rows = sparql.select_rows(self.store, "hops", {"object": me},
                                  values={"excluded": [self.iri(n) for n in excluding]})
        out: dict[str, Relation] = {}
        for row in rows:
            other = str(row.name)
            reverse = row.source != me
            if other in out and (reverse or not out[other].stored_reversed):
                continue  # stored both ways: the one from here, as relation() reads it
            out[other] = self._read_relation(as_iri(row.relation, "a relation"), RelationKind.TOPOGRAPHIC, name,
                                             other, me, as_iri(row.other, "an object"), reverse)
        return list(out.values())

    def _read_relation(self, rel: URIRef, kind: RelationKind, source: str, target: str, a: URIRef, b: URIRef,
                       reverse: bool) -> Relation:
        """The relation node ``rel`` between ``a`` (``source``) and ``b`` (``target``) as
        :class:`Relation`, oriented from ``a`` (``reverse``: it is stored from ``b``)."""
        said = self._properties(ASSERTED, rel)  # one read of the relation node, one of its value's
        vector = _vector_of(said, rel)
        if vector is not None and reverse:
            vector = -vector
        value = optional_iri(_first(said, AGK.currentValue), "a relation's current value")
        origin, covariance = None, None
        if value is not None:
            record = self._properties(PROVENANCE, value)
            origin = _origin_of(record)
            if vector is not None:
                own = uncertainty.from_properties(record, value)
                covariance = own if own is not None else self.prior_covariance(origin or OriginKind.NOMINAL)
                covariance = self._aged(covariance, value, (a, b), record)
        return Relation(iri=rel, kind=kind, source=source, target=target, vector=vector,
                        model=optional_iri(_first(said, AGK.model), "a relation's model"),
                        origin=origin, value=value, stored_reversed=reverse, covariance=covariance)

    def _properties(self, graph: URIRef, subject: URIRef) -> dict[Node, list[Node]]:
        """What ``graph`` says of ``subject``: each predicate with its objects, in one read."""
        out: dict[Node, list[Node]] = {}
        for _, p, o in self.store.triples([graph], (subject, None, None)):
            out.setdefault(p, []).append(o)
        return out

    def covariance_of(self, value: URIRef, origin: OriginKind | None = None) -> np.ndarray:
        """The covariance (world axes, m^2) of a topographic value: its own, or the prior its origin
        class declares (see :mod:`agrikb.kb.uncertainty`)."""
        own = uncertainty.read(self.graph(PROVENANCE), value)
        if own is not None:
            return own
        return self.prior_covariance(origin or self._origin_name(value) or OriginKind.NOMINAL)

    def prior_covariance(self, origin: OriginKind) -> np.ndarray:
        """The covariance a value of ``origin`` has when it carries none: its class's
        ``agk:priorSigma``, isotropic."""
        prior = self._priors.get(origin)
        if prior is None:
            prior = self._priors[origin] = uncertainty.isotropic(uncertainty.prior_sigma(
                self.graph(ONTOLOGY), provenance.origin_class(origin)))
        return prior.copy()

    def age_of(self, value: URIRef, generated: Node | None = None) -> float:
        """Hours since ``value`` was generated (its ``prov:generatedAtTime``, read unless given as
        ``generated``), by the world model's clock (0 for a value without a time, or one from the
        future)."""
        t = provenance.generated_at(self.graph(PROVENANCE), value) if generated is None else generated
        if not isinstance(t, Literal):
            return 0.0
        when = t.toPython()
        if not isinstance(when, datetime):
            return 0.0
        now = self.clock()
        if when.tzinfo is None and now.tzinfo is not None:
            when = when.replace(tzinfo=now.tzinfo)
        return max((now - when).total_seconds() / 3600.0, 0.0)

    def drift_rate(self, obj: URIRef) -> float:
        """How fast ``obj`` moves or grows by itself (metres of standard deviation per hour): the
        largest ``agk:driftRate`` of its classes, 0 if none declares one."""
        if self._drift is None:
            self._drift = uncertainty.drift_rates([self.graph(ASSERTED), self.graph(ONTOLOGY)])
            self._drift_of.clear()
        if not self._drift:
            return 0.0
        rate = 0.0
        for t in self.graph(ASSERTED).objects(obj, RDF.type):
            found = self._drift_of.get(t)
            if found is None:
                found = self._drift_of[t] = max(
                    (r for cls, r in self._drift.items() if self.is_subclass(t, cls)), default=0.0)
            rate = max(rate, found)
        return rate

    def _forget_schema(self) -> None:
        """Forget what was read of the classes and their drift rates (the schema may have changed)."""
        self._drift = None
        self._drift_of.clear()
        self._hierarchy.clear()
        self._load_times.clear()

    def _aged(self, covariance: np.ndarray, value: URIRef, ends: tuple[URIRef, URIRef],
              record: dict[Node, list[Node]]) -> np.ndarray:
        """``covariance`` grown by the drift of the ends since ``value`` (whose provenance is
        ``record``) was generated."""
        rate = sum(self.drift_rate(e) for e in ends)
        if not rate:
            return covariance
        generated = _first(record, PROV.generatedAtTime)
        if generated is None:
            generated = self._load_time(_first(record, PROV.wasGeneratedBy))
        return uncertainty.aged(covariance, self.age_of(value, generated), rate)

    def _load_time(self, activity: Node | None) -> Node | None:
        """When ``activity`` ended if it is an ``agk:Load`` (the time of the nominal values it
        generated), else None; kept, as a load is one instant that its IRI names."""
        if activity is None:
            return None
        if activity not in self._load_times:
            said = self._properties(PROVENANCE, as_iri(activity, "an activity"))
            self._load_times[activity] = _first(said, PROV.endedAtTime) if AGK.Load in said.get(RDF.type, ()) else None
        return self._load_times[activity]

    def _origin_name(self, value: Node | None) -> OriginKind | None:
        if value is None:
            return None
        return _origin_of({RDF.type: list(self.graph(PROVENANCE).objects(value, RDF.type))})

    def relations(self, kind: str = "topographic") -> list[Relation]:
        """Every relation of ``kind`` in the direction it is stored, sorted by source and target."""
        g = self.graph(ASSERTED)
        out = []
        for r in g.subjects(RDF.type, kind_class(kind)):
            s, t = g.value(r, AGK.source), g.value(r, AGK.target)
            if s is None or t is None:
                raise IntegrityError(f"relation {r} needs an agk:source and an agk:target")
            out.append(self._read_relation(as_iri(r, "a relation"), relation_kind(kind), self.name(s), self.name(t),
                                           as_iri(s, "an object"), as_iri(t, "an object"), False))
        return sorted(out, key=lambda r: (r.source, r.target))

    def neighbours(self, name: str, kind: str = "topographic",
                   excluding: Iterable[str] = ()) -> list[str]:
        """Objects one hop away over relations of ``kind``, either direction, sorted by name."""
        excluded = [self.iri(n) for n in excluding]
        rows = sparql.select_rows(self.store, "neighbours", {"object": self.iri(name), "kind": kind_class(kind)},
                                  values={"excluded": excluded})
        return [str(r.name) for r in rows]

    def first_neighbour(self, name: str, kind: str = "topographic", excluding: Iterable[str] = ()) -> str | None:
        """The first of :meth:`neighbours` (by name), read alone; None if there is none."""
        excluded = [self.iri(n) for n in excluding]
        rows = sparql.select_rows(self.store, "first_neighbour", {"object": self.iri(name),
                                                                   "kind": kind_class(kind)},
                                  values={"excluded": excluded})
        return str(rows[0].name) if rows else None

    def reachable(self, source: str, target: str) -> bool:
        """Whether a chain of topographic relations, walked either way, joins the two objects."""
        res = sparql.run(self.store, "reachable", {"source": self.iri(source), "target": self.iri(target)})
        return bool(res.askAnswer)

    def path(self, source: str, target: str) -> list[Relation]:
        """The shortest chain of topographic relations from ``source`` to ``target``, each oriented
        along the way; empty when there is none (ties are broken by object name)."""
        self.iri(source), self.iri(target)
        chain = shortest_chain(source, target, lambda here: self.neighbours(here, "topographic"))
        return [self._stored(a, b) for a, b in zip(chain, chain[1:], strict=False)]

    def offsets(self, origin: str, within: Iterable[str] | None = None) -> dict[str, np.ndarray]:
        """Where each object joined to ``origin`` by topographic relations is believed to be from
        it (metres, world axes): the current vectors composed along the fewest hops (ties broken
        by name), as :meth:`path` would walk them; ``origin`` itself at zero. ``within``: walk only
        the relations between these objects (``origin`` among them). One query, whatever the
        number of objects: for ranking many objects by distance, where :meth:`derive` or a least
        uncertain path per object would cost a search each."""
        self.iri(origin)
        values = None if within is None else {"within": [self.iri(n) for n in {origin, *within}]}
        edges: dict[str, list[tuple[str, np.ndarray]]] = {}
        for r in self.select("offsets", values=values):
            v = np.array([float(as_literal(c, "a relation's vector")) for c in (r.x, r.y, r.z)])
            a, b = str(r.source), str(r.target)
            edges.setdefault(a, []).append((b, v))
            edges.setdefault(b, []).append((a, -v))
        out = {origin: np.zeros(3)}
        frontier = [origin]
        while frontier:
            nxt: list[str] = []
            for here in frontier:
                for there, v in sorted(edges.get(here, ()), key=lambda e: e[0]):
                    if there not in out:
                        out[there] = out[here] + v
                        nxt.append(there)
            frontier = sorted(nxt)
        return out

    def inconsistencies(self, tolerance: float = 1e-6) -> list[Inconsistency]:
        """Topographic relations that disagree with another way round between the same objects:
        for each relation, the shortest chain that avoids it, if its composed vector differs by more
        than ``tolerance`` (metres, any component). Both values are reported with their origins,
        never averaged."""
        return inconsistencies(self.relations("topographic"), self._stored, tolerance)

    def _stored(self, source: str, target: str, kind: str = "topographic") -> Relation:
        """:meth:`relation` where there is one for certain: just written, or found over relations (the
        ends of a relation of the world, a hop of a chain)."""
        rel = self.relation(source, target, kind)
        assert rel is not None, f"no {kind} relation between {source!r} and {target!r}"
        return rel

    # ----------------------------------------------------------------- writing relations

    def set_relation(self, source: str, target: str, vector: Sequence[float] | np.ndarray,
                     origin: Origin, *, frame: URIRef = AGK.WorldFrame,
                     covariance: object | None = None) -> Relation:
        """Write the topographic relation ``source`` -> ``target`` with ``vector`` (metres) and, if
        given, its ``covariance`` (a 3x3 matrix in m^2, or one standard deviation in metres; without
        one the value has its origin's prior).

        An existing relation (stored either way) gets a new value that is a revision of the old.
        """
        vec = as_vector(vector, f"vector of {source!r} -> {target!r}")
        cov = None if covariance is None else uncertainty.as_covariance(
            covariance, f"covariance of {source!r} -> {target!r}")
        s, t = self.iri(source), self.iri(target)
        if s == t:
            raise IntegrityError(f"a topographic relation from {source!r} to itself is meaningless")
        self._check_origin(origin)
        return self._write_relation(source, target, vec, origin, cov, self.relation(source, target, "topographic"),
                                    frame)

    def _write_relation(self, source: str, target: str, vec: np.ndarray, origin: Origin, cov: np.ndarray | None,
                        existing: Relation | None, frame: URIRef = AGK.WorldFrame) -> Relation:
        """:meth:`set_relation` once checked, ``existing`` the relation as it is (None: there is
        none); the relation as it is now, as :meth:`relation` would read it."""
        with self.transaction():
            if existing is None:
                s, t = self.iri(source), self.iri(target)
                rel = relation_iri(RelationKind.TOPOGRAPHIC, source, target)
                self._write(ASSERTED, [(rel, RDF.type, AGK.TopographicRelation), (rel, AGK.source, s),
                                       (rel, AGK.target, t), (rel, AGK.inFrame, frame),
                                       (s, AGK.locates, t)])
                reverse = False
            else:
                rel, reverse = existing.iri, existing.stored_reversed
            value = self.record_value(rel, -vec if reverse else vec, origin, cov)
        kind = provenance.origin_kind(origin)
        return Relation(iri=rel, kind=RelationKind.TOPOGRAPHIC, source=source, target=target, vector=vec.copy(),
                        model=existing.model if existing is not None else None, origin=kind, value=value,
                        stored_reversed=reverse,
                        covariance=uncertainty.as_stored(cov) if cov is not None else self.prior_covariance(kind))

    def record_value(self, relation: URIRef, vector: np.ndarray | None, origin: Origin,
                     covariance: np.ndarray | None = None) -> URIRef:
        """Give ``relation`` (the IRI of a relation of this world) a new current value with its
        provenance, a revision of the current one; ``vector`` (as stored: from the relation's source
        to its target) becomes a topographic relation's vector, ``covariance`` (checked by the
        caller, see :func:`agrikb.kb.uncertainty.as_covariance`) its covariance. Returns the value's
        IRI. The methods that write relations call it; so do the world-file loaders."""
        g = self.graph(ASSERTED)
        with self.transaction():
            previous = optional_iri(g.value(relation, AGK.currentValue), "a relation's current value")
            removed: list[Triple] = []
            added: list[Triple] = []
            if vector is not None:
                removed, added = self._current_change(relation, vector, covariance if covariance is not None
                                                      else self.prior_covariance(provenance.origin_kind(origin)))
            if previous is not None:
                removed.append((relation, AGK.currentValue, previous))
            revision, value = self._next_value(relation, previous)
            if removed:
                self._unwrite(ASSERTED, removed)
            self._write(ASSERTED, [*added, (relation, AGK.currentValue, value)])
            self._write(PROVENANCE, provenance.value_triples(
                value, relation, revision, vector, origin, previous, self.clock(), self.robot_of)
                + (uncertainty.triples(value, covariance) if covariance is not None else []))
        return value

    def _next_value(self, subject: URIRef, previous: URIRef | None) -> tuple[int, URIRef]:
        """The revision and the IRI of the value of ``subject`` (a relation or a quality) that
        follows ``previous`` (None: the first), as this world model's writer mints it."""
        prov = self.graph(PROVENANCE)
        revision = 1
        if previous is not None:
            n = prov.value(previous, AGK.revision)
            revision = int(as_literal(n, f"the revision of {previous}")) + 1 if n is not None else 2
        revision, iri = free_value_iri(str(subject), revision, self.writer, lambda v: (URIRef(v), None, None) in prov)
        return revision, URIRef(iri)

    def observe(self, source: str, target: str, vector: Sequence[float] | np.ndarray, origin: Origin, *,
                covariance: object | None = None) -> Observation:
        """Take a new, independent estimate of the topographic relation ``source`` -> ``target`` (a
        measurement, usually) with its ``covariance`` (none: its origin's prior).

        Without a belief, the estimate becomes it. Against a belief, their squared Mahalanobis
        distance decides (:class:`~agrikb.kb.uncertainty.FusionPolicy`, data): within the gate the
        estimate is recorded and then fused with the belief into a derived value, method
        ``fusion``, ``prov:wasDerivedFrom`` both; beyond it the more trusted of the two stays the
        belief (the estimate is recorded either way) and an ``agk:ValueConflict`` records both.
        One transaction."""
        vec = as_vector(vector, f"vector of {source!r} -> {target!r}")
        kind = provenance.origin_kind(origin)
        cov = (self.prior_covariance(kind) if covariance is None
               else uncertainty.as_covariance(covariance, f"covariance of {source!r} -> {target!r}"))
        if self.iri(source) == self.iri(target):
            raise IntegrityError(f"a topographic relation from {source!r} to itself is meaningless")
        self._check_origin(origin)
        belief = self.relation(source, target)
        if belief is None or belief.vector is None or belief.covariance is None or belief.value is None:
            rel = self._write_relation(source, target, vec, origin, cov, belief)
            assert rel.value is not None
            return Observation(rel, rel.value, Fusion.NEW)
        policy = uncertainty.fusion_policy([self.graph(ASSERTED), self.graph(ONTOLOGY)])
        distance2 = uncertainty.mahalanobis2(belief.vector, belief.covariance, vec, cov)
        execution = origin.execution if isinstance(origin, Measured | Derived) else None
        with self.transaction():
            flip = -1.0 if belief.stored_reversed else 1.0  # values are stored source to target
            if distance2 <= policy.gate:
                estimate = self.record_value(belief.iri, flip * vec, origin, cov)
                fused, fused_cov = uncertainty.fuse([(belief.vector, belief.covariance), (vec, cov)])
                robot = self.robot_of(execution) if execution is not None else None
                rel = self._write_relation(source, target, fused, Derived(
                    sources=(belief.value, estimate), method="fusion", execution=execution, robot=robot), fused_cov,
                    belief)
                return Observation(rel, estimate, Fusion.FUSED, distance2)
            new_class = provenance.origin_class(kind)
            old_class = new_class if belief.origin is None else provenance.origin_class(belief.origin)
            won = policy.keeps_new(old_class, new_class)
            if won:
                rel = self._write_relation(source, target, vec, origin, cov, belief)
                assert rel.value is not None
                estimate, kept, rejected = rel.value, rel.value, belief.value
            else:
                rel = belief
                estimate = self._record_aside(belief, flip * vec, origin, cov)
                kept, rejected = belief.value, estimate
            conflict = URIRef(f"{estimate}/conflict")
            self._write(PROVENANCE, provenance.conflict_triples(conflict, belief.iri, kept, rejected, distance2,
                                                                policy.gate, self.clock()))
        return Observation(rel, estimate, Fusion.CONFLICT, distance2, conflict, won)

    def _record_aside(self, belief: Relation, stored: np.ndarray, origin: Origin, covariance: np.ndarray) -> URIRef:
        """Record an estimate of ``belief``'s relation that is not believed: a value of it, no
        revision of the current one, invalidated as it is made."""
        prov = self.graph(PROVENANCE)
        n = prov.value(belief.value, AGK.revision)
        start = int(as_literal(n, f"the revision of {belief.value}")) + 1 if n is not None else 2
        revision, iri = free_value_iri(str(belief.iri), start, self.writer, lambda v: (URIRef(v), None, None) in prov)
        value, now = URIRef(iri), self.clock()
        self._write(PROVENANCE, provenance.value_triples(value, belief.iri, revision, stored, origin, None, now,
                                                         self.robot_of)
                    + uncertainty.triples(value, covariance) + provenance.invalidation_triples(value, now))
        return value

    def conflicts(self) -> list[Conflict]:
        """Every recorded conflict between two values of a relation, oldest first."""
        out = []
        for row in sparql.select_rows(self.store, "conflicts"):
            kept, rejected = self.value_record(as_iri(row.kept, "a kept value")), self.value_record(
                as_iri(row.rejected, "a rejected value"))
            out.append(Conflict(as_iri(row.conflict, "a conflict"), as_iri(row.relation, "a relation"), kept,
                                rejected, float(as_literal(row.distance2, "a conflict's distance")),
                                float(as_literal(row.gate, "a conflict's gate")),
                                str(row.time) if row.time is not None else None))
        return out

    def hypotheses(self) -> list[Hypothesis]:
        """Every hypothesis of an ambiguous detection that no later detection has decided yet,
        by detection and then weight (heaviest first)."""
        return [Hypothesis(as_iri(r.hypothesis, "a hypothesis"), as_iri(r.detection, "a detection"),
                           self.name(r.candidate), float(as_literal(r.weight, "a hypothesis's weight")),
                           str(r.time) if r.time is not None else None)
                for r in sparql.select_rows(self.store, "hypotheses")]

    def repair(self) -> list[Repair]:
        """Give every relation with several current values one again, and keep one of several
        relations of a kind between the same objects (see :mod:`agrikb.kb.repair`: the newest is
        kept, what goes stays in the provenance, invalidated); one transaction. Returns what was
        repaired, nothing when nothing was broken."""
        repairs: list[Repair] = []
        with self.transaction():
            found: dict[URIRef, list[tuple[URIRef, object]]] = {}
            for row in sparql.select_rows(self.store, "doubled_values"):
                found.setdefault(as_iri(row.relation, "a relation"), []).append(
                    (as_iri(row.value, "a current value"), row.time))
            for rel, values in sorted(found.items()):
                if (r := resolve(rel, values)) is not None:
                    self._keep_value(r)
                    repairs.append(r)
            twins: dict[tuple[Node, frozenset[Node]], list[tuple[URIRef, URIRef | None, object]]] = {}
            for row in sparql.select_rows(self.store, "doubled_relations"):
                twins.setdefault((row.kind, frozenset((row.a, row.b))), []).append(
                    (as_iri(row.relation, "a relation"), optional_iri(row.value, "a current value"), row.time))
            for _, group in sorted(twins.items(), key=lambda kv: sorted(str(r) for r, _, _ in kv[1])):
                if (r := resolve_twins(group)) is not None:
                    self._remove_twins(r)
                    repairs.append(r)
        return repairs

    def _keep_value(self, repair: Repair) -> None:
        prov = self.graph(PROVENANCE)
        self._unwrite(ASSERTED, [(repair.relation, AGK.currentValue, v) for v in repair.dropped])
        for v in repair.dropped:
            self._write(PROVENANCE, provenance.invalidation_triples(v, repair.at or self.clock()))
        kept = _vector(prov, repair.kept) if repair.kept is not None else None
        if kept is not None and repair.kept is not None:  # the relation's vector is the kept value's
            self._write_vector(repair.relation, kept, self.covariance_of(repair.kept))

    def _write_vector(self, relation: URIRef, vector: np.ndarray, covariance: np.ndarray) -> None:
        """Make ``vector`` the relation's only ``agk:x``, ``agk:y``, ``agk:z``, with its length
        (``agk:distance``) and the sigma of ``covariance`` (``agk:currentSigma``) beside it, for the
        conditions on reach and accuracy to read."""
        removed, added = self._current_change(relation, vector, covariance)
        self._unwrite(ASSERTED, removed)
        self._write(ASSERTED, added)

    def _current_change(self, relation: URIRef, vector: np.ndarray, covariance: np.ndarray
                        ) -> tuple[list[Triple], list[Triple]]:
        """What giving ``relation`` the current ``vector`` and ``covariance`` removes and adds of
        what it states of its current value (:data:`~agrikb.kb.relations.CURRENT_TERMS`)."""
        return ([t for t in self.store.triples([ASSERTED], (relation, None, None)) if t[1] in CURRENT_TERMS],
                current_triples(relation, vector, covariance))

    def _remove_twins(self, repair: Repair) -> None:
        g = self.graph(ASSERTED)
        kept = (g.value(repair.relation, AGK.source), g.value(repair.relation, AGK.target))
        for twin in repair.removed:
            ends = (g.value(twin, AGK.source), g.value(twin, AGK.target))
            gone: list[Triple] = list(g.triples((twin, None, None)))
            if ends != kept and ends[0] is not None and ends[1] is not None:
                gone.append((ends[0], AGK.locates, ends[1]))
            self._unwrite(ASSERTED, gone)
        for v in repair.dropped:
            self._write(PROVENANCE, provenance.invalidation_triples(v, repair.at or self.clock()))

    def settle(self) -> list[Repair]:
        """After a commit that met a concurrent writer's on a shared store (see
        :meth:`~agrikb.kb.store.Store.unsettled`): look again and repair, until it holds."""
        self.store.settled()  # before the refresh, which would settle again
        for attempt in range(8):
            self.refresh()
            try:
                return self.repair()
            except ConflictError:  # another writer repaired or changed them first
                time.sleep(0.01 * (attempt + 1) * (0.5 + random.random()))
        raise ConflictError("other writers kept changing relations that two commits left doubled; "
                            "`agrikb repair` gives each one current value again")

    def robot_of(self, execution: URIRef) -> URIRef | None:
        """The robot a skill execution was associated with, if the provenance knows it."""
        robot = self.graph(PROVENANCE).value(execution, PROV.wasAssociatedWith)
        return optional_iri(robot, "the robot of an execution")

    def _check_origin(self, origin: Origin) -> None:
        if isinstance(origin, Measured):
            if (origin.execution, RDF.type, AGK.SkillExecution) not in self.graph(PROVENANCE):
                raise UnknownTermError(f"unknown skill execution {origin.execution}")
        elif isinstance(origin, Derived):
            for src in origin.sources:
                if not provenance.is_relation_value(self.graph(PROVENANCE), src):
                    raise UnknownTermError(f"unknown relation value {src}")
        elif not isinstance(origin, Nominal):
            raise IntegrityError(f"origin must be Nominal, Measured or Derived, got {origin!r}")

    def add_physical_relation(self, source: str, target: str, model: URIRef,
                              origin: Origin) -> Relation:
        """Write a physical relation (a force balance, a maximum pressure) from source to target."""
        s, t = self.iri(source), self.iri(target)
        if (model, RDF.type, AGK.PhysicalModel) not in self.graph(ONTOLOGY) and (
                model, RDF.type, AGK.PhysicalModel) not in self.graph(ASSERTED):
            raise UnknownTermError(f"unknown physical model {model}")
        self._check_origin(origin)
        rel = relation_iri(RelationKind.PHYSICAL, source, target)
        with self.transaction():
            if (rel, None, None) not in self.graph(ASSERTED):
                self._write(ASSERTED, [(rel, RDF.type, AGK.PhysicalRelation), (rel, AGK.source, s),
                                       (rel, AGK.target, t)])
            self._unwrite(ASSERTED, list(self.graph(ASSERTED).triples((rel, AGK.model, None))))
            self._write(ASSERTED, [(rel, AGK.model, model)])
            self.record_value(rel, None, origin)
        return self._stored(source, target, "physical")

    def connect(self, a: str, b: str, *, attached: bool = False, origin: Origin | None = None) -> Relation:
        """Connect two objects (``attached``: ``a`` grows on ``b``, a botanical attachment).

        The connection is a plain triple, for reasoning, and a topological relation record, for its
        provenance. Connecting again records a new value (say, a measured confirmation).
        """
        s, t = self.iri(a), self.iri(b)
        if s == t:
            raise IntegrityError(f"cannot connect {a!r} to itself")
        origin = origin or Nominal()
        self._check_origin(origin)
        prop = AGK.attachedTo if attached else AGK.connects
        existing = self.relation(a, b, "topological")
        with self.transaction():
            if existing is None:
                rel = relation_iri(RelationKind.TOPOLOGICAL, a, b)
                self._write(ASSERTED, [(rel, RDF.type, AGK.TopologicalRelation), (rel, AGK.source, s),
                                       (rel, AGK.target, t), (rel, AGK.connection, prop), (s, prop, t)])
            else:
                rel = existing.iri
                stored = self.graph(ASSERTED).value(rel, AGK.connection)
                if stored != prop and attached:
                    raise IntegrityError(f"{a!r} and {b!r} are connected already, not as an attachment; "
                                         "disconnect them first")
            self.record_value(rel, None, origin)
        return self._stored(a, b, "topological")

    def disconnect(self, a: str, b: str) -> None:
        """Remove the connection between two objects; what was inferred from it goes at the next
        inference, and its values stay in the provenance, invalidated."""
        existing = self.relation(a, b, "topological")
        if existing is None:
            raise UnknownTermError(f"no connection between {a!r} and {b!r}")
        g = self.graph(ASSERTED)
        rel = existing.iri
        s, t = g.value(rel, AGK.source), g.value(rel, AGK.target)
        if s is None or t is None:
            raise IntegrityError(f"connection {rel} needs an agk:source and an agk:target")
        with self.transaction():
            direct: list[Triple] = [(x, p, y) for p in (AGK.connects, AGK.attachedTo) for x, y in ((s, t), (t, s))]
            self._unwrite(ASSERTED, list(g.triples((rel, None, None))) + direct)
            if existing.value is not None:
                self._write(PROVENANCE, provenance.invalidation_triples(existing.value, self.clock()))

    def derive(self, source: str, target: str, *, execution: URIRef | None = None) -> Relation:
        """Write ``source`` -> ``target`` as the sum of the least uncertain topographic path between
        them (:meth:`least_uncertain_path`), derived from the values along it; its covariance is
        the sum of theirs. When a path of fewer hops was more uncertain, the derivation's method
        says which two were compared."""
        self.iri(source), self.iri(target)
        hops = self._hop_reader()
        chain = self._least_path(source, target, hops)
        if not chain:
            raise IntegrityError(f"no chain of topographic relations joins {source!r} and {target!r}")
        total, covariance = compose(chain)
        method = "composition"
        shortest = self._along(shortest_chain(source, target, lambda here: list(hops(here))), hops)
        if [r.iri for r in shortest] != [r.iri for r in chain]:
            fewer = sum((r.covariance for r in shortest if r.covariance is not None), np.zeros((3, 3)))
            method = (f"composition along the least uncertain path ({_route(chain)}, sigma "
                      f"{uncertainty.sigma_of(covariance):.4g} m) rather than the first of fewest hops "
                      f"({_route(shortest)}, sigma {uncertainty.sigma_of(fewer):.4g} m)")
        robot = self.robot_of(execution) if execution is not None else None
        origin = Derived(sources=tuple(r.value for r in chain if r.value is not None), method=method,
                         execution=execution, robot=robot)
        return self.set_relation(source, target, total, origin, covariance=covariance)

    def least_uncertain_path(self, source: str, target: str) -> list[Relation]:
        """The chain of topographic relations from ``source`` to ``target`` whose covariances add up
        to the least total variance, each oriented along the way; fewest hops, then object names,
        break ties; empty when there is none."""
        self.iri(source), self.iri(target)
        return self._least_path(source, target, self._hop_reader())

    def _hop_reader(self) -> Callable[[str], dict[str, Relation]]:
        """:meth:`hops` of each object by the object at the other end, each object's read once (for
        the searches of one derivation)."""
        memo: dict[str, dict[str, Relation]] = {}

        def hops(here: str) -> dict[str, Relation]:
            found = memo.get(here)
            if found is None:
                found = memo[here] = {r.target: r for r in self.hops(here)}
            return found

        return hops

    def _least_path(self, source: str, target: str, hops: Callable[[str], dict[str, Relation]]) -> list[Relation]:
        chain = least_chain(source, target, lambda here: [
            (n, uncertainty.uncertainty(r.covariance) if r.covariance is not None else 0.0)
            for n, r in hops(here).items()])
        return self._along(chain, hops)

    @staticmethod
    def _along(chain: list[str], hops: Callable[[str], dict[str, Relation]]) -> list[Relation]:
        """The relations between the consecutive objects of ``chain``, each oriented along it."""
        return [hops(a)[b] for a, b in zip(chain, chain[1:], strict=False)]

    def shift(self, name: str, displacement: Sequence[float] | np.ndarray, *,
              execution: URIRef | None = None, skip: Iterable[str] = (),
              motion: object | None = None, keep_within: float | None = None,
              keep: Callable[[str], bool] | None = None) -> list[Relation]:
        """``name`` moved by ``displacement``: correct every topographic relation that touches it,
        in either direction (the ones named in ``skip`` excepted). Each new value is derived from the
        old one and the motion; its covariance is the old one plus ``motion``'s (the motion's own
        noise: a 3x3 matrix in m^2, or one standard deviation in metres; none: an exact motion).

        ``keep_within`` (metres): a relation that would end longer than that is let go instead
        (:meth:`let_go`), when the other object has a topographic relation besides, is not an
        ``agk:Origin`` and is not one ``keep`` holds on to: where it is still follows from the rest
        of the world model. Returns the relations shifted."""
        d = as_vector(displacement, f"displacement of {name!r}")
        noise = np.zeros((3, 3)) if motion is None else uncertainty.as_covariance(motion, f"motion of {name!r}")
        skip = set(skip)
        robot = self.robot_of(execution) if execution is not None else None
        out = []
        with self.transaction():
            for rel in self.hops(name, excluding=[n for n in skip if self.has_object(n)]):
                other_name = rel.target
                assert rel.vector is not None
                if (keep_within is not None and float(np.linalg.norm(rel.vector - d)) > keep_within
                        and not self.is_a(other_name, AGK.Origin) and not (keep is not None and keep(other_name))
                        and self.neighbours(other_name, "topographic", excluding=[name])):
                    self.let_go(name, other_name, execution=execution)
                    continue
                origin = Derived(sources=(rel.value,) if rel.value is not None else (),
                                 method=f"shifted by the displacement of {name}",
                                 execution=execution, robot=robot)
                before = rel.covariance if rel.covariance is not None else np.zeros((3, 3))
                self._check_origin(origin)
                out.append(self._write_relation(name, other_name, rel.vector - d, origin, uncertainty.as_covariance(
                    before + noise, f"covariance of {name!r} -> {other_name!r}"), rel))
        return out

    def let_go(self, source: str, target: str, *, execution: URIRef | None = None) -> None:
        """Remove the topographic relation between two objects (stored either way), its last value
        invalidated (by ``execution``, if given) and kept in the provenance: the world model no
        longer believes it directly."""
        existing = self.relation(source, target)
        if existing is None:
            raise UnknownTermError(f"no topographic relation between {source!r} and {target!r}")
        g = self.graph(ASSERTED)
        ends = (g.value(existing.iri, AGK.source), g.value(existing.iri, AGK.target))
        with self.transaction():
            gone: list[Triple] = list(g.triples((existing.iri, None, None)))
            if ends[0] is not None and ends[1] is not None:
                gone.append((ends[0], AGK.locates, ends[1]))
            self._unwrite(ASSERTED, gone)
            if existing.value is not None:
                self._write(PROVENANCE, provenance.invalidation_triples(existing.value, self.clock())
                            + ([(existing.value, PROV.wasInvalidatedBy, execution)] if execution is not None else []))

    def record_quality(self, name: str, prop: URIRef, value: float, origin: Origin, *,
                       sigma: float | None = None) -> URIRef:
        """Give the object ``name`` a new current value of the measured quality ``prop`` (an
        ``agk:QualityProperty`` of the ontology, such as ``agk:ripeness``), with ``sigma`` (its
        standard deviation, in the property's unit) and its provenance, a revision of the current
        one. The object then states the value directly (what conditions read); every value
        recorded so stays in the provenance graph (a value a world file stated directly, with no
        record, is replaced). Returns the value's IRI."""
        if not self.is_a_quality(prop):
            raise UnknownTermError(f"{prop} is not a quality the ontology declares (agk:QualityProperty)")
        number = float(value)
        if not np.isfinite(number) or (sigma is not None and not (np.isfinite(sigma) and sigma >= 0)):
            raise IntegrityError(f"a value of {name_from_iri(prop)} of {name!r} must be a finite number with a "
                                 f"finite sigma of 0 or more, got {value!r} (sigma {sigma!r})")
        self._check_origin(origin)
        obj = self.iri(name)
        quality = quality_iri(name, str(prop))
        g = self.graph(ASSERTED)
        with self.transaction():
            previous = optional_iri(g.value(quality, AGK.currentQualityValue), "a quality's current value")
            removed: list[Triple] = [(obj, prop, o) for o in g.objects(obj, prop)]
            added: list[Triple] = [(obj, prop, Literal(number, datatype=XSD.double))]
            if previous is None:
                added += [(quality, RDF.type, AGK.Quality), (quality, AGK.qualityOf, obj),
                          (quality, AGK.qualityProperty, prop)]
            else:
                removed.append((quality, AGK.currentQualityValue, previous))
            revision, current = self._next_value(quality, previous)
            if removed:
                self._unwrite(ASSERTED, removed)
            self._write(ASSERTED, [*added, (quality, AGK.currentQualityValue, current)])
            self._write(PROVENANCE, provenance.quality_value_triples(
                current, quality, revision, number, sigma, origin, previous, self.clock(), self.robot_of))
        return current

    def quality(self, name: str, prop: URIRef) -> float | None:
        """The current value of the quality ``prop`` of ``name``; None if it was never measured."""
        found = self.graph(ASSERTED).value(self.iri(name), prop)
        if found is None:
            return None
        try:
            return float(as_literal(found, f"the {name_from_iri(prop)} of {name!r}"))
        except ValueError:
            raise IntegrityError(f"the {name_from_iri(prop)} of {name!r} is {found!r}, not a number") from None

    def is_a_quality(self, prop: URIRef) -> bool:
        """Whether the ontology declares ``prop`` a measured quality (``agk:QualityProperty``)."""
        return (prop, RDF.type, AGK.QualityProperty) in self.graph(ONTOLOGY)

    def assert_facts(self, asserted: Iterable[Triple], provenance: Iterable[Triple] = ()) -> None:
        """Write statements of a kind the world model has no method for (a recorded failure, say),
        with their provenance, in one transaction: checked, inferred from, undone on error."""
        with self.transaction():
            self._write(ASSERTED, asserted)
            self._write(PROVENANCE, provenance)

    def record_execution(self, skill: URIRef, target: str, robot: str, *,
                         instruments: Sequence[str] = (),
                         outcome: ExecutionOutcome | str = ExecutionOutcome.SUCCESSFUL) -> URIRef:
        """Record one skill execution as a PROV activity; measured values then cite it."""
        if outcome not in tuple(ExecutionOutcome):
            raise IntegrityError(f"execution outcome must be successful or failed, got {outcome!r}")
        if not plain_iri(skill):
            raise InputError(f"the skill of an execution must be an IRI, got {skill!r}")
        t, r = self.iri(target), self.iri(robot)
        tools = [self.iri(i) for i in instruments]
        prov_graph = self.graph(PROVENANCE)

        execution = execution_iri(robot, next_unused(  # executions are numbered from 1 in order
            lambda k: (execution_iri(robot, k), RDF.type, AGK.SkillExecution) in prov_graph))
        now = self.clock()
        self._write(PROVENANCE, provenance.execution_triples(execution, skill, t, r, tools, now, now, outcome))
        return execution

    # ----------------------------------------------------------------- inference and queries

    def infer(self) -> int:
        """Recompute the inferred graph from the ontology and the asserted facts; returns its size."""
        if self._keeper is not None:
            self._keeper.forget_closure()  # the inferred graph is about to be rewritten whole
            self._closure_kept = False
        size = self.reasoner.closure(self.store)
        self._stale = False
        self._added, self._removed = [], []
        return size

    def ensure_inferred(self) -> None:
        """Bring the inferred graph up to date: retract what was removed since the last inference and
        absorb what was added (a reasoner without ``retract`` recomputes it all after a removal). On
        a store that keeps the closure, outside a transaction, record that it is current."""
        worked = self._stale or bool(self._added or self._removed)
        self._bring_up_to_date()
        if worked:
            self._closure_kept = False
        if self._keeper is not None and not self._closure_kept and not self.store.in_transaction:
            self._keeper.keep_closure(self._fingerprint)
            self._closure_kept = True

    def _bring_up_to_date(self) -> None:
        if self._stale:
            self.infer()
        elif self._added or self._removed:
            (added, self._added), (removed, self._removed) = (self._added, []), (self._removed, [])
            if removed and changes_schema([*removed, *added]):
                self._stale = True  # until the closure below is whole
                self.infer()  # the rules change: one closure from scratch, not a retraction and another
                return
            try:
                if removed and isinstance(self.reasoner, Retracting):
                    self.reasoner.retract(self.store, removed)
                    asserted = self.graph(ASSERTED)
                    added = [t for t in added if t in asserted]  # some may have been removed again
                if added:
                    self.reasoner.absorb(self.store, added)
            except BaseException:
                self._stale = True
                raise

    def query(self, text: str, bindings: Mapping[str, Node] | None = None, *, where: str = "query",
              federation: bool = False) -> Result:
        """Run a SPARQL 1.1 query over all graphs, with ``bindings`` as bound parameters. A query with
        ``SERVICE`` (which would reach another endpoint over the network) is refused unless
        ``federation``."""
        sparql.check_syntax(text, where, federation=federation)
        self.ensure_inferred()
        return self.store.query(text, dict(bindings or {}))

    def select(self, name: str, bindings: Mapping[str, Node] | None = None,
               values: Mapping[str, Iterable[Node]] | None = None) -> list[ResultRow]:
        """The rows of the packaged SELECT query ``name`` (``queries/<name>.rq``) on the inferred world."""
        self.ensure_inferred()
        return sparql.select_rows(self.store, name, bindings, values)

    # ----------------------------------------------------------------- provenance

    def history(self, source: str, target: str, kind: str = "topographic") -> list[URIRef]:
        """The values the relation has had, newest first."""
        rel = self.relation(source, target, kind)
        if rel is None:
            raise UnknownTermError(f"no {kind} relation between {source!r} and {target!r}")
        out: list[URIRef] = []
        v = rel.value
        while v is not None:
            out.append(v)
            v = optional_iri(self.graph(PROVENANCE).value(v, PROV.wasRevisionOf), "a revised value")
        return out

    def concurrent_revisions(self, source: str, target: str, kind: str = "topographic") -> list[tuple[URIRef, URIRef]]:
        """The values of the relation that are not in its :meth:`history` but revise a value that
        is (two writers revised one value at once, and the newest revision was kept: see
        :mod:`agrikb.kb.repair`), each with the revision in the history beside which it was made,
        oldest first."""
        rel = self.relation(source, target, kind)
        if rel is None:
            raise UnknownTermError(f"no {kind} relation between {source!r} and {target!r}")
        g = self.graph(PROVENANCE)
        chain = self.history(source, target, kind)
        after = {optional_iri(g.value(v, PROV.wasRevisionOf), "a revised value"): v for v in chain}
        out = []
        for v in sorted(iris(g.subjects(AGK.valueOf, rel.iri), "a value of a relation"), key=str):
            previous = optional_iri(g.value(v, PROV.wasRevisionOf), "a revised value")
            if v not in chain and previous in after:
                out.append((v, after[previous]))
        return sorted(out, key=lambda pair: (str(provenance.generated_at(g, pair[0])), str(pair[0])))

    def value_record(self, value: URIRef) -> ValueRecord:
        """What the provenance says about one value: its relation, revision, vector, origin, time."""
        g, a = self.graph(PROVENANCE), self.graph(ASSERTED)
        rel = as_iri(g.value(value, AGK.valueOf), f"the relation of value {value}")
        vector = _vector(g, value)
        src, tgt = a.value(rel, AGK.source), a.value(rel, AGK.target)
        time = provenance.generated_at(g, value)
        revision = g.value(value, AGK.revision)
        return ValueRecord(
            iri=value, relation=rel,
            source=self.name(src) if src is not None else None,
            target=self.name(tgt) if tgt is not None else None,
            revision=int(as_literal(revision, f"the revision of {value}")) if revision else 1, vector=vector,
            origin=self._origin_name(value), time=str(time) if time is not None else None)

    def values(self, source: str, target: str, kind: str = "topographic") -> list[ValueRecord]:
        """The values the relation has had, newest first, oriented from ``source`` to ``target``."""
        rel = self.relation(source, target, kind)
        out = []
        for v in self.history(source, target, kind):
            rec = self.value_record(v)
            if rel is not None and rel.stored_reversed and rec.vector is not None:
                rec = ValueRecord(rec.iri, rec.relation, source, target, rec.revision, -rec.vector,
                                  rec.origin, rec.time)
            out.append(rec)
        return out

    def prov_document(self, source: str | None = None, target: str | None = None) -> ProvDocument:
        """The whole provenance, or that of one relation's history (with what it was derived from),
        as a :class:`prov.model.ProvDocument` (``.get_provn()``, ``.serialize(format='json')``)."""
        g, ontology = self.graph(PROVENANCE), self.graph(ONTOLOGY)
        if source is None or target is None:
            return provenance.to_prov_document(provenance.implied_triples(g, ontology))
        followed = (PROV.wasRevisionOf, PROV.wasDerivedFrom, PROV.wasGeneratedBy, PROV.wasAttributedTo, PROV.used,
                    PROV.wasAssociatedWith, PROV.wasInformedBy)
        history: list[Node] = list(self.history(source, target))
        seen = closure(history,
                       lambda node: [o for p, o in g.predicate_objects(node) if p in followed])
        return provenance.to_prov_document(provenance.implied_triples((t for t in g if t[0] in seen), ontology))

    # ----------------------------------------------------------------- files

    def load(self, source: str | Path, *, data: str | None = None, fmt: str | None = None,
             bulk: bool | None = None, fetch_contexts: bool = False, entity_limit: int = ENTITY_LIMIT) -> None:
        """Add a world file (Turtle, or TriG as saved by :meth:`save`), checked first; on any error
        the world model is left as it was. ``bulk``: load through :mod:`agrikb.kb.loading.bulk`
        (True, False, or None: for large files); ``fetch_contexts``: let a JSON-LD file's remote or
        file contexts be fetched (off: nothing is read but the file); ``entity_limit``: the most
        characters an RDF/XML entity may expand to; see :mod:`agrikb.kb.loading`."""
        try:
            load_into(self, source, data=data, fmt=fmt, bulk=bulk, fetch_contexts=fetch_contexts,
                      entity_limit=entity_limit)
        finally:
            self._forget_schema()  # a file may add classes, and the bulk loader writes past note_asserted
        if not self.in_transaction and self.store.unsettled():  # a bulk import met a concurrent writer's
            self.settle()

    def load_files(self, paths: Iterable[str | Path], *, bulk: bool | None = None) -> None:
        """Add several world files as one transaction: all of them, or (on an error in any of them)
        none, on every store. Inside the transaction a file is read by the ordinary loader; a single
        file goes as :meth:`load` takes it.

        Into an empty world model in memory, the files go one after the other as :meth:`load` takes
        each (a large one in bulk); if one is refused, or one after the first defines classes or
        properties (which could change how an earlier file's nodes are judged), the world model is
        emptied again and the files are read once more as one transaction, whose verdict (and
        message) stands."""
        paths = list(paths)
        if len(paths) == 1:
            self.load(paths[0], bulk=bulk)
            return
        if bulk is not False and not self.in_transaction and type(self.store) is OxigraphMemoryStore and self._empty():
            try:
                for n, path in enumerate(paths):
                    before = self._schema() if n else None
                    self.load(path, bulk=bulk)
                    if before is not None and self._schema() != before:
                        raise _Schema  # a later file's classes could change how an earlier one's nodes are judged
                return
            except (AgrikbError, _Schema):
                self.clear()
            except BaseException:
                self.clear()
                raise
        with self.transaction():
            for path in paths:
                self.load(path, bulk=bulk)

    def _schema(self) -> frozenset[Triple]:
        """The asserted statements that define classes and properties."""
        return frozenset(t for p in SCHEMA_PREDICATES for t in self.store.triples((ASSERTED,), (None, p, None))) | {
            t for c in SCHEMA_TYPES for t in self.store.triples((ASSERTED,), (None, RDF.type, c))}

    def _empty(self) -> bool:
        """Whether the world graphs hold no statement."""
        return next(self.store.triples(WORLD_GRAPHS, (None, None, None)), None) is None

    def dataset(self, *, include_ontology: bool = False) -> Dataset:
        """The world graphs as an rdflib dataset (a copy)."""
        ds = Dataset()
        ds.bind("agk", str(AGK))
        ds.bind("id", str(ID))
        ds.bind("prov", str(PROV))
        names = ((ONTOLOGY,) if include_ontology else ()) + WORLD_GRAPHS
        for n in names:
            g = ds.graph(n)
            for t in self.graph(n):
                g.add(t)
        return ds

    def serialize(self, fmt: str = "trig") -> str:
        """The world model, provenance included, as TriG (or N-Quads). Every literal keeps its
        lexical form (Oxigraph writes the file: rdflib's writer would shorten an ``xsd:double`` to
        seven digits)."""
        self.ensure_inferred()
        formats = {"trig": ox.RdfFormat.TRIG, "nquads": ox.RdfFormat.N_QUADS}
        if fmt not in formats:
            return self.dataset().serialize(format=fmt)
        quads = [ox.Quad(to_oxigraph(s), to_oxigraph(p), to_oxigraph(o), to_oxigraph(n))  # type: ignore[arg-type]
                 for n in WORLD_GRAPHS for s, p, o in self.graph(n)]  # no literal is a subject or predicate
        prefixes = {"agk": str(AGK), "id": str(ID), "prov": str(PROV), "xsd": str(XSD), "rdf": str(RDF),
                    "rdfs": str(RDFS)} if fmt == "trig" else None
        out = ox.serialize(sorted(quads, key=str), format=formats[fmt], prefixes=prefixes)
        return out.decode("utf-8") if out is not None else ""

    def save(self, path: str | Path) -> None:
        """Write the world model, provenance included, as TriG; the file is written whole or not at
        all (:class:`InputError` naming it if it cannot be)."""
        check_writable(path, "the world model's file")
        text = self.serialize("trig")
        with atomic_text(path) as out:
            out.write(text)


__all__ = ["WorldModel", "Inconsistency", "Nominal", "Measured", "Derived", "ASSERTED", "INFERRED", "PROVENANCE",
           "ONTOLOGY", "object_iri", "name_from_iri"]
