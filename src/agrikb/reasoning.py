"""The reasoner seam: what follows from the asserted facts under the ontology's OWL 2 RL axioms.

A reasoner fills the world model's inferred graph: :meth:`closure` from scratch, :meth:`absorb`
after statements were added (a detection, a new connection), looking only at what they touch.

:class:`RuleReasoner` (the default) compiles the ontology's axioms into flat tables
(``queries/rule_tables.rq``) and runs the OWL 2 RL rules the ontology uses (``queries/rules/*.ru``:
subclasses, subproperties, domains, ranges, inverses, symmetric and transitive properties, chains of
two) as SPARQL updates inside Oxigraph, semi-naively: each round joins only the statements new in
the last round. :func:`owlrl_closure` is the reference (owlrl over the whole world); any function
with its signature can be passed to :class:`agrikb.world.WorldModel` instead.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable, Iterable, Sequence
from functools import cache
from typing import Any, Protocol

import owlrl
import pyoxigraph as ox
from rdflib import OWL, RDF, RDFS, Graph, Literal, URIRef
from rdflib.namespace import DCTERMS, SKOS

from .namespace import AGK, GRAPH
from .resources import query_text, rule_texts
from .store import Store, Triple, inline
from .terms import quad, to_oxigraph, triple

ClosureFunction = Callable[[Graph, Graph], set[Triple]]

# Predicates that hold a relation's current value. No ontology axiom reasons over them, so they are
# kept out of the reasoner's input and changing a value does not make the inferred graph stale.
VALUE_PREDICATES = frozenset({AGK.x, AGK.y, AGK.z, AGK.currentValue})
# Statements that change the rule tables themselves (a world file defining classes or properties).
SCHEMA_PREDICATES = frozenset({RDFS.subClassOf, RDFS.subPropertyOf, RDFS.domain, RDFS.range, OWL.inverseOf,
                               OWL.equivalentClass, OWL.equivalentProperty, OWL.propertyChainAxiom})
SCHEMA_TYPES = frozenset({OWL.TransitiveProperty, OWL.SymmetricProperty})
# Annotations change no entailment; leaving them out spares the reasoner their literals.
_ANNOTATIONS = {RDFS.label, RDFS.comment, SKOS.definition, DCTERMS.description, OWL.versionInfo}

_TABLES = GRAPH.rules
_SAME_AS = ox.NamedNode(str(OWL.sameAs))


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


@cache
def _rules() -> tuple[tuple[str, str | None], ...]:
    return tuple(rule_texts())


class RuleReasoner:
    """The ontology's OWL 2 RL rules run inside Oxigraph, incrementally (see the module's text).

    On an Oxigraph-backed store the rules run in the store itself; on another store (rdflib, the
    reference) the world is copied into a scratch Oxigraph store and the closure copied back.
    """

    def __init__(self) -> None:
        self._id = uuid.uuid4().hex
        self._graphs = 0

    def closure(self, store: Store) -> int:
        engine = _engine(store)
        if engine is None:
            return self._via_scratch(store)
        self._compile(engine)
        engine.clear_graph(to_oxigraph(GRAPH.inferred))
        self._rounds(engine, GRAPH.asserted)
        return _size(engine, GRAPH.inferred)

    def absorb(self, store: Store, added: Sequence[Triple]) -> int:
        engine = _engine(store)
        if engine is None or changes_schema(added):
            before = len(store.graph(GRAPH.inferred))
            return self.closure(store) - before
        before = _size(engine, GRAPH.inferred)
        delta = self._scratch_graph()
        engine.extend(quad(t, to_oxigraph(delta)) for t in structural(added))
        self._rounds(engine, delta)
        return _size(engine, GRAPH.inferred) - before

    def _scratch_graph(self) -> URIRef:
        # A graph name is never reused: Oxigraph keeps what was removed from a graph in its indexes,
        # so a reused scratch graph would make every later scan of it slower.
        self._graphs += 1
        return URIRef(f"urn:agrikb:graph:scratch:{self._id}:{self._graphs}")

    @staticmethod
    def _compile(engine: Any) -> None:
        tables = to_oxigraph(_TABLES)
        engine.clear_graph(tables)
        found = engine.query(query_text("rule_tables"), default_graph=[to_oxigraph(GRAPH.ontology),
                                                                        to_oxigraph(GRAPH.asserted)])
        engine.extend(ox.Quad(t.subject, t.predicate, t.object, tables) for t in found)

    def _rounds(self, engine: Any, first: URIRef) -> None:
        """Semi-naive rounds: each joins the statements new in the last round with everything, then
        keeps of its conclusions those not known yet and about resources the world describes (as
        :func:`owlrl_closure` keeps them). Oxigraph answers a ``FILTER NOT EXISTS`` by evaluating it
        again for every row, so that filtering is done here, by index lookups."""
        asserted, inferred = to_oxigraph(GRAPH.asserted), to_oxigraph(GRAPH.inferred)
        delta = first
        while True:
            fresh, kept = self._scratch_graph(), self._scratch_graph()
            for rule, rows in _rules():
                for params in _rows(engine, rows):
                    engine.update(inline(rule, {"delta": delta, "fresh": fresh, **params}))
            self._joins(engine, delta, fresh)
            if delta != first:
                engine.clear_graph(to_oxigraph(delta))
            new = []
            for q in engine.quads_for_pattern(None, None, None, to_oxigraph(fresh)):
                s, p, o = q.subject, q.predicate, q.object
                if (ox.Quad(s, p, o, asserted) in engine or ox.Quad(s, p, o, inferred) in engine
                        or (p == _SAME_AS and s == o) or isinstance(s, ox.Literal)
                        or next(engine.quads_for_pattern(s, None, None, asserted), None) is None):
                    continue
                new.append(ox.Quad(s, p, o, to_oxigraph(kept)))
            engine.clear_graph(to_oxigraph(fresh))
            if not new:
                break
            engine.extend(new)
            engine.update(f"ADD <{kept}> TO <{GRAPH.inferred}>")
            delta = kept
        if first != GRAPH.asserted:
            engine.clear_graph(to_oxigraph(first))

    @staticmethod
    def _joins(engine: Any, delta: URIRef, fresh: URIRef) -> None:
        """prp-trp and prp-spo2 (``x p1 y``, ``y p2 z`` give ``x q z``), with the new statement on
        either side, for the transitive properties and chains the tables hold. These two joins run
        here, by index lookups from each new statement: Oxigraph's planner answers them with a
        hash join over every statement of the property, round after round."""
        graphs = [to_oxigraph(GRAPH.asserted), to_oxigraph(GRAPH.inferred)]
        d, out = to_oxigraph(delta), to_oxigraph(fresh)
        chains = [(r["p"], r["p"], r["p"]) for r in _rows(engine, query_text("rule_transitive"))]
        chains += [(r["p1"], r["p2"], r["q"]) for r in _rows(engine, query_text("rule_chains"))]
        found = []
        for p1, p2, q in ((to_oxigraph(a), to_oxigraph(b), to_oxigraph(c)) for a, b, c in chains):
            for st in engine.quads_for_pattern(None, p1, None, d):  # x p1 y, new: y p2 z known
                if not isinstance(st.object, ox.Literal):
                    found += [ox.Quad(st.subject, q, z.object, out) for g in graphs
                              for z in engine.quads_for_pattern(st.object, p2, None, g)]
            for st in engine.quads_for_pattern(None, p2, None, d):  # y p2 z, new: x p1 y known
                found += [ox.Quad(x.subject, q, st.object, out) for g in graphs
                          for x in engine.quads_for_pattern(None, p1, st.subject, g)]
        engine.extend(found)

    def _via_scratch(self, store: Store) -> int:
        engine = ox.Store()
        for name in (GRAPH.ontology, GRAPH.asserted):
            g = to_oxigraph(name)
            engine.extend(quad(t, g) for t in store.graph(name) if t[1] not in VALUE_PREDICATES)
        self._compile(engine)
        self._rounds(engine, GRAPH.asserted)
        closure = [triple(q) for q in engine.quads_for_pattern(None, None, None, to_oxigraph(GRAPH.inferred))]
        store.replace(GRAPH.inferred, closure)
        return len(closure)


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


def _rows(engine: Any, query: str | None) -> list[dict[str, URIRef]]:
    """The parameter rows a rule is applied with (one empty row for a rule without a query)."""
    if query is None:
        return [{}]
    answer = engine.query(query)
    names = [v.value for v in answer.variables]
    return [{n: URIRef(row[n].value) for n in names} for row in answer]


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
