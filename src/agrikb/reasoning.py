"""The reasoner seam: what follows from the asserted facts under the ontology's OWL 2 RL axioms.

A reasoner fills the world model's inferred graph: :meth:`closure` from scratch, :meth:`absorb`
after statements were added (a detection, a new connection), looking only at what they touch.

:class:`RuleReasoner` is the default; :func:`owlrl_closure` is the reference (owlrl over the whole
world), and any function with its signature can be passed to :class:`agrikb.world.WorldModel`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from functools import cache
from typing import Any, Protocol

import owlrl
import pyoxigraph as ox
from rdflib import OWL, RDF, RDFS, Graph, Literal, URIRef
from rdflib.namespace import DCTERMS, SKOS

from .namespace import AGK, GRAPH
from .resources import query_text
from .store import Store, Triple
from .terms import quad, to_oxigraph, triple

ClosureFunction = Callable[[Graph, Graph], set[Triple]]

# Predicates that hold a relation's current value. No ontology axiom reasons over them, so they are
# kept out of the reasoner's input and changing a value does not make the inferred graph stale.
VALUE_PREDICATES = frozenset({AGK.x, AGK.y, AGK.z, AGK.currentValue})
# Statements that change the rule tables themselves (a world file defining classes or properties).
SCHEMA_PREDICATES = frozenset({RDFS.subClassOf, RDFS.subPropertyOf, RDFS.domain, RDFS.range, OWL.inverseOf,
                               OWL.equivalentClass, OWL.equivalentProperty, OWL.propertyChainAxiom})
SCHEMA_TYPES = frozenset({OWL.Class, OWL.TransitiveProperty, OWL.SymmetricProperty})
# Annotations change no entailment; leaving them out spares the reasoner their literals.
_ANNOTATIONS = {RDFS.label, RDFS.comment, SKOS.definition, DCTERMS.description, OWL.versionInfo}

_RULE = "https://w3id.org/agrikb/rules#"
_TYPE = ox.NamedNode(str(RDF.type))
_SUBCLASS = ox.NamedNode(str(RDFS.subClassOf))
_EQUIVALENT = ox.NamedNode(str(OWL.equivalentClass))
_SAME_AS = ox.NamedNode(str(OWL.sameAs))
_ASSERTED = ox.NamedNode(str(GRAPH.asserted))
_SCHEMA = [ox.NamedNode(str(p)) for p in sorted(SCHEMA_PREDICATES)]
_SCHEMA_TYPES = [ox.NamedNode(str(c)) for c in sorted(SCHEMA_TYPES)]
_VALUES = frozenset(ox.NamedNode(str(p)) for p in VALUE_PREDICATES)


class Reasoner(Protocol):
    """What the world model needs from a reasoner."""

    def closure(self, store: Store) -> int:
        """Recompute the inferred graph from the ontology and the asserted facts; its size."""
        ...

    def absorb(self, store: Store, added: Sequence[Triple]) -> int:
        """Bring the inferred graph up to date after ``added`` were asserted; the new statements."""
        ...


def structural(triples: Iterable[Triple]) -> list[Triple]:
    """The statements a reasoner looks at (a relation's current value is not one)."""
    return [t for t in triples if t[1] not in VALUE_PREDICATES]


def changes_schema(triples: Iterable[Triple]) -> bool:
    """Whether statements define classes or properties (the rules must then be compiled again)."""
    return any(p in SCHEMA_PREDICATES or (p == RDF.type and o in SCHEMA_TYPES) for _, p, o in triples)


class _Tables:
    """The ontology's axioms as lookup tables, from ``queries/rule_tables.rq``."""

    def __init__(self, rows: Iterable[Any]) -> None:
        self.supers: dict[Any, list[Any]] = {}
        self.superproperties: dict[Any, list[Any]] = {}
        self.domains: dict[Any, list[Any]] = {}
        self.ranges: dict[Any, list[Any]] = {}
        self.inverses: dict[Any, list[Any]] = {}
        self.symmetric: set[Any] = set()
        chains: dict[Any, dict[str, Any]] = {}
        tables = {"super": self.supers, "superProperty": self.superproperties, "domain": self.domains,
                  "range": self.ranges, "inverse": self.inverses}
        transitive = []
        for t in rows:
            name = t.predicate.value[len(_RULE):] if t.predicate.value.startswith(_RULE) else None
            if name in tables:
                tables[name].setdefault(t.subject, []).append(t.object)
            elif name in ("first", "second", "implies"):
                chains.setdefault(t.subject, {})[name] = t.object
            elif t.predicate == _TYPE and t.object.value == _RULE + "Symmetric":
                self.symmetric.add(t.subject)
            elif t.predicate == _TYPE and t.object.value == _RULE + "Transitive":
                transitive.append(t.subject)
        # prp-trp is the chain p, p implies p.
        links = [(p, p, p) for p in transitive] + [(c["first"], c["second"], c["implies"]) for c in chains.values()]
        self.after: dict[Any, list[tuple[Any, Any]]] = {}  # p1 -> (p2, q)
        self.before: dict[Any, list[tuple[Any, Any]]] = {}  # p2 -> (p1, q)
        for p1, p2, q in links:
            self.after.setdefault(p1, []).append((p2, q))
            self.before.setdefault(p2, []).append((p1, q))


class RuleReasoner:
    """The OWL 2 RL rules the ontology's axioms call for, over the store's own Oxigraph indexes.

    The axioms are compiled by SPARQL (``queries/rule_tables.rq``: every superclass, superproperty,
    domain and range a class or property implies, inverses, symmetric and transitive properties,
    chains of two) into lookup tables; the rules (cax-sco, prp-spo1, prp-dom, prp-rng, prp-inv,
    prp-symp, prp-trp, prp-spo2) then run semi-naively: each round looks only at the statements new
    in the last one, joining them with what is known by index lookups. A conclusion is kept when it
    is new and about a resource the asserted facts describe, as :func:`owlrl_closure` keeps them.
    (Measured: the same rules as SPARQL updates inside Oxigraph were slower by orders of magnitude,
    since Oxigraph evaluates ``FILTER NOT EXISTS`` again for every row and joins a round's new
    statements with every statement of a property by hashing; scratch graphs left Oxigraph's
    indexes full of removed quads.) On a store without Oxigraph indexes (rdflib, the reference) the
    world is copied into a scratch Oxigraph store and the closure copied back.
    """

    def __init__(self) -> None:
        self._tables: tuple[Any, _Tables] | None = None  # the engine they were compiled on, and they

    def closure(self, store: Store) -> int:
        engine = _engine(store)
        if engine is None:
            return self._via_scratch(store)
        engine.clear_graph(to_oxigraph(GRAPH.inferred))
        self._tables = (engine, _compile(engine))
        asserted = engine.quads_for_pattern(None, None, None, to_oxigraph(GRAPH.asserted))
        return self._rounds(engine, self._tables[1], (q for q in asserted if q.predicate not in _VALUES))

    def absorb(self, store: Store, added: Sequence[Triple]) -> int:
        engine = _engine(store)
        if engine is None or changes_schema(added) or self._tables is None or self._tables[0] is not engine:
            before = len(store.graph(GRAPH.inferred))
            return self.closure(store) - before
        return self._rounds(engine, self._tables[1], [quad(t, _ASSERTED) for t in structural(added)])

    @staticmethod
    def _rounds(engine: Any, tables: _Tables, delta: Iterable[Any]) -> int:
        asserted, inferred = _ASSERTED, to_oxigraph(GRAPH.inferred)
        described: dict[Any, bool] = {}
        total = 0

        # Within a round nothing is written, so each lookup is made once: a hub (the greenhouse, whose
        # parts are many) is then looked up once a round, not once for each new statement about it.
        @cache
        def objects(s: Any, p: Any) -> list[Any]:
            return [q.object for g in (asserted, inferred) for q in engine.quads_for_pattern(s, p, None, g)]

        @cache
        def subjects(p: Any, o: Any) -> list[Any]:
            return [q.subject for g in (asserted, inferred) for q in engine.quads_for_pattern(None, p, o, g)]

        while True:
            objects.cache_clear()
            subjects.cache_clear()
            found: set[tuple[Any, Any, Any]] = set()
            for q in delta:
                s, p, o = q.subject, q.predicate, q.object
                if p == _TYPE:
                    found.update((s, _TYPE, c) for c in tables.supers.get(o, ()))
                elif p == _SUBCLASS and s in tables.supers:  # scm-cls, scm-sco: a class a world file defines
                    found.update((s, _SUBCLASS, c) for c in tables.supers[s])
                    found.update(((s, _SUBCLASS, s), (s, _EQUIVALENT, s)))
                found.update((s, sp, o) for sp in tables.superproperties.get(p, ()))
                found.update((s, _TYPE, c) for c in tables.domains.get(p, ()))
                for p1, q1 in tables.before.get(p, ()):
                    found.update((x, q1, o) for x in subjects(p1, s))
                if isinstance(o, ox.Literal):
                    continue
                found.update((o, _TYPE, c) for c in tables.ranges.get(p, ()))
                found.update((o, ip, s) for ip in tables.inverses.get(p, ()))
                if p in tables.symmetric:
                    found.add((o, p, s))
                for p2, q2 in tables.after.get(p, ()):
                    found.update((s, q2, z) for z in objects(o, p2))
            new = []
            for s, p, o in found:
                if isinstance(s, ox.Literal) or (p == _SAME_AS and s == o):
                    continue
                if ox.Quad(s, p, o, asserted) in engine or ox.Quad(s, p, o, inferred) in engine:
                    continue
                known = described.get(s)
                if known is None:
                    known = described[s] = next(engine.quads_for_pattern(s, None, None, asserted), None) is not None
                if known:
                    new.append(ox.Quad(s, p, o, inferred))
            if not new:
                return total
            engine.extend(new)
            total += len(new)
            delta = new

    def _via_scratch(self, store: Store) -> int:
        engine = ox.Store()
        for name in (GRAPH.ontology, GRAPH.asserted):
            g = to_oxigraph(name)
            engine.extend(quad(t, g) for t in store.graph(name) if t[1] not in VALUE_PREDICATES)
        self._rounds(engine, _compile(engine), list(engine.quads_for_pattern(None, None, None, _ASSERTED)))
        closure = [triple(q) for q in engine.quads_for_pattern(None, None, None, to_oxigraph(GRAPH.inferred))]
        store.replace(GRAPH.inferred, closure)
        return len(closure)


def _compile(engine: Any) -> _Tables:
    """The rule tables of the ontology and of the schema statements among the asserted facts, compiled
    in a scratch store that holds only those (the greenhouse's own statements cannot matter)."""
    schema = ox.Store()
    schema.extend(ox.Quad(q.subject, q.predicate, q.object) for q in
                  engine.quads_for_pattern(None, None, None, to_oxigraph(GRAPH.ontology)))
    for p in _SCHEMA:
        schema.extend(ox.Quad(q.subject, q.predicate, q.object)
                      for q in engine.quads_for_pattern(None, p, None, _ASSERTED))
    for o in _SCHEMA_TYPES:
        schema.extend(ox.Quad(q.subject, q.predicate, q.object)
                      for q in engine.quads_for_pattern(None, _TYPE, o, _ASSERTED))
    lists = [q.object for q in schema.quads_for_pattern(None, to_oxigraph(OWL.propertyChainAxiom), None)]
    while lists:  # the RDF lists of property chains
        node = lists.pop()
        for q in engine.quads_for_pattern(node, None, None, _ASSERTED):
            schema.add(ox.Quad(q.subject, q.predicate, q.object))
            if q.predicate.value == str(RDF.rest):
                lists.append(q.object)
    return _Tables(schema.query(query_text("rule_tables")))


class ClosureReasoner:
    """A reasoner from a function of (ontology, asserted facts) to the closure, such as
    :func:`owlrl_closure`: every change recomputes the whole closure."""

    def __init__(self, function: ClosureFunction) -> None:
        self.function = function

    def closure(self, store: Store) -> int:
        abox = Graph()
        for t in store.graph(GRAPH.asserted):
            if t[1] not in VALUE_PREDICATES:
                abox.add(t)
        closure = self.function(store.graph(GRAPH.ontology), abox)
        store.replace(GRAPH.inferred, closure)
        return len(closure)

    def absorb(self, store: Store, added: Sequence[Triple]) -> int:
        before = len(store.graph(GRAPH.inferred))
        return self.closure(store) - before


def as_reasoner(reasoner: Reasoner | ClosureFunction | None) -> Reasoner:
    """A :class:`Reasoner` for a reasoner, a closure function, or None (the default)."""
    if reasoner is None:
        return RuleReasoner()
    if hasattr(reasoner, "closure") and hasattr(reasoner, "absorb"):
        return reasoner  # type: ignore[return-value]
    return ClosureReasoner(reasoner)  # type: ignore[arg-type]


def _engine(store: Store) -> Any:
    return getattr(store, "oxigraph", None)


def _size(engine: Any, name: URIRef) -> int:
    return sum(1 for _ in engine.quads_for_pattern(None, None, None, to_oxigraph(name)))


def _logical(tbox: Graph) -> Graph:
    g = Graph()
    for t in tbox:
        if t[1] not in _ANNOTATIONS:
            g.add(t)
    return g


def owlrl_closure(tbox: Graph, abox: Graph) -> set[Triple]:
    """The OWL 2 RL consequences about the abox's resources, without what was already asserted.

    Only triples about resources that the abox describes are kept (not the closure of the ontology
    itself), and trivial ones (``x owl:sameAs x``) are dropped.
    """
    g = _logical(tbox)
    for t in abox:
        g.add(t)
    owlrl.DeductiveClosure(owlrl.OWLRL_Semantics, axiomatic_triples=False,
                           datatype_axioms=False).expand(g)
    subjects = set(abox.subjects())
    kept: set[Triple] = set()
    for s, p, o in g:
        if s not in subjects or (s, p, o) in abox or isinstance(s, Literal):
            continue
        if p == OWL.sameAs and s == o:
            continue
        kept.add((s, p, o))
    return kept
