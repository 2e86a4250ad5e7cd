"""The reasoner seam: what follows from the asserted facts under the ontology's OWL 2 RL axioms.

A reasoner fills the world model's inferred graph: :meth:`closure` from scratch, :meth:`absorb`
after statements were added (a detection, a new connection), looking only at what they touch, and
optionally ``retract`` after statements were removed (a cut attachment); a reasoner without it has
the world model recompute the closure after a removal.

:class:`RuleReasoner` is the default; :func:`owlrl_closure` is the reference (owlrl over the whole
world), and any function with its signature can be passed to :class:`agrikb.kb.world.WorldModel`.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterable, Iterator, Sequence
from functools import cache
from typing import Any, Protocol, runtime_checkable

import owlrl
import pyoxigraph as ox
from rdflib import OWL, RDF, RDFS, Graph, Literal, URIRef
from rdflib.namespace import DCTERMS, SKOS

from ..errors import AgrikbError
from ..resources import ontology_fingerprint, query_names, query_text
from ..version import VERSION
from .bulkwrite import QuadWriter, paused_gc
from .namespace import GRAPH, VALUE_PREDICATES
from .store import BoundedMemory, Store
from .terms import OxTriple, Triple, quad, to_oxigraph, triple

ClosureFunction = Callable[[Graph, Graph], set[Triple]]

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
_LIST_CELLS = frozenset({RDF.first, RDF.rest})
_ASSERTED = ox.NamedNode(str(GRAPH.asserted))
_SCHEMA = [ox.NamedNode(str(p)) for p in sorted(SCHEMA_PREDICATES)]
_SCHEMA_TYPES = [ox.NamedNode(str(c)) for c in sorted(SCHEMA_TYPES)]
_VALUES = frozenset(ox.NamedNode(str(p)) for p in VALUE_PREDICATES)
_KNOWN = frozenset({_ASSERTED, ox.NamedNode(str(GRAPH.inferred))})  # the graphs the rules read
_THING = ox.NamedNode(str(OWL.Thing))
#: Asserted statements a closure of a ``memory_bound`` store starts from at once.
PART = 50_000


class Reasoner(Protocol):
    """What the world model needs from a reasoner (one that is also :class:`Retracting` is told of
    removals; without it a removal has the world model recompute the inferred graph)."""

    def closure(self, store: Store) -> int:
        """Recompute the inferred graph from the ontology and the asserted facts; its size."""
        ...

    def absorb(self, store: Store, added: Sequence[Triple]) -> int:
        """Bring the inferred graph up to date after ``added`` were asserted; the new statements."""
        ...


@runtime_checkable
class Retracting(Protocol):
    """A reasoner that can bring the inferred graph up to date after removals itself."""

    def retract(self, store: Store, removed: Sequence[Triple]) -> int:
        """Bring the inferred graph up to date after ``removed`` left the asserted facts; the number
        of statements it lost."""
        ...


@runtime_checkable
class Releasing(Protocol):
    """A reasoner that holds something of the store it reasoned on (its engine), and lets it go when
    the world model closes the store (a disk store stays locked while anything holds it)."""

    def release(self) -> None:
        """Let go of everything of the stores it reasoned on."""
        ...


def structural(triples: Iterable[Triple]) -> list[Triple]:
    """The statements a reasoner looks at (a relation's current value is not one)."""
    return [t for t in triples if t[1] not in VALUE_PREDICATES]


def changes_schema(triples: Iterable[Triple]) -> bool:
    """Whether statements define classes or properties (the rules must then be compiled again)."""
    return any(p in SCHEMA_PREDICATES or (p == RDF.type and o in SCHEMA_TYPES) for _, p, o in triples)


class _Tables:
    """The ontology's axioms as lookup tables, from ``queries/rule_tables.rq``."""

    def __init__(self, rows: Iterable[Any], chain_cells: frozenset[Any] = frozenset()) -> None:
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
                found = tables[name].setdefault(t.subject, [])
                if t.object != _THING:  # true of every resource: not stored (see owlrl_closure)
                    found.append(t.object)
            elif name in ("first", "second", "implies"):
                chains.setdefault(t.subject, {})[name] = t.object
            elif t.predicate == _TYPE and t.object.value == _RULE + "Symmetric":
                self.symmetric.add(t.subject)
            elif t.predicate == _TYPE and t.object.value == _RULE + "Transitive":
                transitive.append(t.subject)
        # prp-trp is the chain p, p implies p.
        links = [(p, p, p) for p in transitive] + [(c["first"], c["second"], c["implies"]) for c in chains.values()]
        self.chain_cells = chain_cells  # the nodes of the chains' RDF lists
        self.after: dict[Any, list[tuple[Any, Any]]] = {}  # p1 -> (p2, q)
        self.before: dict[Any, list[tuple[Any, Any]]] = {}  # p2 -> (p1, q)
        for p1, p2, q in links:
            self.after.setdefault(p1, []).append((p2, q))
            self.before.setdefault(p2, []).append((p1, q))

    def plan(self, p: Any) -> tuple[Any, ...]:
        """What a statement with predicate ``p`` entails, gathered once per predicate: its
        superproperties, domains, chains it ends, ranges, inverses, symmetry, chains it starts."""
        return (self.superproperties.get(p, ()), self.domains.get(p, ()), self.before.get(p, ()),
                self.ranges.get(p, ()), self.inverses.get(p, ()), p in self.symmetric, self.after.get(p, ()))


class RuleReasoner:
    """The OWL 2 RL rules the ontology's axioms call for, over the store's own Oxigraph indexes.

    The axioms are compiled by SPARQL (``queries/rule_tables.rq``: every superclass, superproperty,
    domain and range a class or property implies, inverses, symmetric and transitive properties,
    chains of two) into lookup tables; the rules (cax-sco, prp-spo1, prp-dom, prp-rng, prp-inv,
    prp-symp, prp-trp, prp-spo2) then run semi-naively: each round looks only at the statements new
    in the last one, joining them with what is known by index lookups. A conclusion is kept when it
    is new and about a resource the asserted facts describe, as :func:`owlrl_closure` keeps them.
    A few new statements (:meth:`absorb`) are joined through Oxigraph's indexes, and so are removed
    ones (:meth:`retract`, delete and rederive), keeping from one to the next the lookups that found
    nothing and whether the facts describe a node; a whole world of at least ``in_memory`` statements
    is closed over Python sets and dictionaries and written in one bulk load (a lookup costs 0.1 us
    there, 2 us through Oxigraph's API).
    (Measured: the same rules as SPARQL updates inside Oxigraph were slower by orders of magnitude,
    since Oxigraph evaluates ``FILTER NOT EXISTS`` again for every row and joins a round's new
    statements with every statement of a property by hashing; scratch graphs left Oxigraph's
    indexes full of removed quads.) On a store without Oxigraph indexes (rdflib, the reference) the
    world is copied into a scratch Oxigraph store and the closure copied back. A store whose
    ``memory_bound`` is true (a view whose copy is on disk) is closed through its indexes, in parts,
    whatever its size.
    """

    def __init__(self, in_memory: int = 20_000) -> None:
        self.in_memory = in_memory
        self._tables: tuple[Any, _Tables] | None = None  # the engine they were compiled on, and they
        self._derivations: tuple[_Tables, _Derivations] | None = None  # the tables read backwards
        self._lookups: tuple[Any, _Lookups] | None = None  # the engine, and its lookups known to find nothing

    def release(self) -> None:
        """Let go of the compiled tables (they name the engine they were compiled on)."""
        self._tables = self._derivations = self._lookups = None

    def _lookups_of(self, engine: Any, *, fresh: bool = False) -> _Lookups:
        """The lookups known to find nothing in ``engine`` (``fresh``: none yet, as after a closure
        computed again, which may have written anything)."""
        if fresh or self._lookups is None or self._lookups[0] is not engine:
            self._lookups = (engine, _Lookups())
        return self._lookups[1]

    @property
    def tables(self) -> object | None:
        """The rule tables compiled from the ontology at the last inference (None before the first);
        they are compiled again only when a change of the ontology or of asserted classes needs it."""
        return self._tables[1] if self._tables is not None else None

    def closure(self, store: Store) -> int:
        engine = _engine(store)
        if engine is None:
            return self._via_scratch(store)
        if isinstance(store, BoundedMemory) and store.memory_bound:
            return self._close_in_parts(engine, store.written)
        with paused_gc():
            asserted = [(q.subject, q.predicate, q.object)
                        for q in engine.quads_for_pattern(None, None, None, _ASSERTED) if q.predicate not in _VALUES]
            if len(asserted) < self.in_memory:
                engine.clear_graph(to_oxigraph(GRAPH.inferred))
                tables = _compile(engine)
                self._tables = (engine, tables)
                return _rounds(_IndexFacts(engine, self._lookups_of(engine, fresh=True)), tables, asserted)
            with QuadWriter(engine, bulk=getattr(store, "bulk_loads", False)) as writer:
                return self.close_over(store, asserted, writer)

    def _close_in_parts(self, engine: Any, written: Callable[[], None]) -> int:
        """The closure through the store's indexes, the asserted statements taken :data:`PART` at a
        time: each part's conclusions are joined with everything the store holds, the asserted
        statements of every part included, so the parts give the closure of the whole, and what
        Python holds at once is one part's rounds, however large the world; ``written`` is called
        after each part (the store flushes what it buffered)."""
        engine.clear_graph(to_oxigraph(GRAPH.inferred))
        tables = _compile(engine)
        self._tables = (engine, tables)
        facts = _IndexFacts(engine, self._lookups_of(engine, fresh=True))
        total, part = 0, []
        for q in engine.quads_for_pattern(None, None, None, _ASSERTED):
            if q.predicate not in _VALUES:
                part.append((q.subject, q.predicate, q.object))
                if len(part) == PART:
                    total += _rounds(facts, tables, part)
                    part = []
                    written()
        total += _rounds(facts, tables, part)
        written()
        return total

    def close_over(self, store: Store, asserted: list[OxTriple], writer: QuadWriter) -> int:
        """The closure of ``asserted`` (every statement of the asserted graph but the value ones, as
        pyoxigraph terms) computed over Python sets and written through ``writer``, which may still
        be writing the asserted statements themselves: the store must hold the schema statements
        among them (the rule tables are compiled from the store) and nothing may read it meanwhile."""
        engine = _engine(store)
        engine.clear_graph(to_oxigraph(GRAPH.inferred))
        tables = _compile(engine)
        self._tables = (engine, tables)
        self._lookups_of(engine, fresh=True)
        facts = _MemoryFacts(asserted, tables)
        total = _rounds(facts, tables, facts.asserted)
        writer.add_triples(facts.inferred, to_oxigraph(GRAPH.inferred))
        return total

    def absorb(self, store: Store, added: Sequence[Triple]) -> int:
        engine = _engine(store)
        tables = self._valid_tables(engine, added)
        if tables is None:
            before = len(store.graph(GRAPH.inferred))
            return self.closure(store) - before
        delta = [(q.subject, q.predicate, q.object) for q in (quad(t, _ASSERTED) for t in structural(added))]
        inferred = to_oxigraph(GRAPH.inferred)
        for t in delta:  # asserted now: a closure keeps an asserted statement out of the inferred graph
            if (q := ox.Quad(*t, inferred)) in engine:
                engine.remove(q)
        # A resource the asserted facts describe only now gets the conclusions about it that were
        # left out before (a statement pointing at it, read backwards).
        fresh = set(delta)
        lookups = self._lookups_of(engine)
        lookups.asserted(delta)
        for s in {t[0] for t in delta}:
            if all((s, q.predicate, q.object) in fresh
                   for q in engine.quads_for_pattern(s, None, None, _ASSERTED) if q.predicate not in _VALUES):
                delta += [(q.subject, q.predicate, q.object) for q in _known(engine, None, None, s)]
        return _rounds(_IndexFacts(engine, lookups), tables, delta)

    def retract(self, store: Store, removed: Sequence[Triple]) -> int:
        """Bring the inferred graph up to date after ``removed`` were taken out of the asserted facts,
        by delete and rederive: whatever followed from them is taken out of the inferred graph, then
        what of it still follows from what remains is put back (with what that entails). Only the
        statements about what they touch are looked up (though Oxigraph walks all of a hub's
        statements for a lookup on it; ``python -m bench`` times a cut as ``retract_ms``). Returns the
        number of statements the inferred graph lost."""
        engine = _engine(store)
        tables = self._valid_tables(engine, removed)
        if tables is None:
            before = len(store.graph(GRAPH.inferred))
            return before - self.closure(store)
        removed_quads = (quad(t, _ASSERTED) for t in structural(removed))
        # Taken out, and not asserted again since.
        gone = [(q.subject, q.predicate, q.object) for q in removed_quads if q not in engine]
        if not gone:
            return 0
        lookups = self._lookups_of(engine)  # a removal leaves a lookup that found nothing finding nothing
        lookups.unasserted(gone)
        over = _Overdeletion(engine, gone, lookups)
        _rounds(over, tables, gone + over.orphaned())
        inferred = over.inferred
        for t in over.deleted:
            engine.remove(ox.Quad(*t, inferred))
        facts = _IndexFacts(engine, lookups)
        if self._derivations is None or self._derivations[0] is not tables:
            self._derivations = (tables, _Derivations(tables))
        holds = self._derivations[1].holds
        back = [t for t in {*over.deleted, *gone} if not (t[1] == _SAME_AS and t[0] == t[2])
                and facts.described(t[0]) and holds(engine, t)]
        facts.write(back)
        # As a closure would have concluded them: a concluded type is looked at again only if
        # rdf:type is in an axiom.
        more = _rounds(facts, tables, back if any(tables.plan(_TYPE)) else [t for t in back if t[1] != _TYPE])
        return len(over.deleted) - len(back) - more

    def _valid_tables(self, engine: Any, triples: Sequence[Triple]) -> _Tables | None:
        """The rule tables of ``engine`` (compiled from its ontology and asserted classes, once), if
        they still hold after ``triples`` changed; None when there is no engine, or the closure must
        be computed again (a class or property defined, or a cell of a property chain's list
        changed)."""
        if engine is None or changes_schema(triples):
            return None
        if self._tables is None or self._tables[0] is not engine:
            # Another engine's, or none yet (a closure the store kept): the tables of this one.
            self._tables = (engine, _compile(engine))
        tables = self._tables[1]
        cells = tables.chain_cells
        if cells and any(p in _LIST_CELLS and to_oxigraph(s) in cells for s, p, _ in triples):
            return None
        return tables

    def _via_scratch(self, store: Store) -> int:
        engine = ox.Store()
        for name in (GRAPH.ontology, GRAPH.asserted):
            g = to_oxigraph(name)
            engine.extend(quad(t, g) for t in store.graph(name) if t[1] not in VALUE_PREDICATES)
        delta = [(q.subject, q.predicate, q.object) for q in engine.quads_for_pattern(None, None, None, _ASSERTED)]
        _rounds(_IndexFacts(engine), _compile(engine), delta)
        closure = [triple(q) for q in engine.quads_for_pattern(None, None, None, to_oxigraph(GRAPH.inferred))]
        store.replace(GRAPH.inferred, closure)
        return len(closure)



class _Lookups:
    """What the rules looked up in one store and may keep from one inference to the next: the
    joins' lookups (a node's objects by a predicate, or a node's subjects) that found nothing, and
    whether the asserted facts describe a node. Oxigraph's memory store answers a lookup on a hub
    by walking all of the hub's statements: the greenhouse is part of nothing, yet asking what it is
    part of walks a statement for each of its parts. Each statement the reasoner writes or is told
    of (:meth:`wrote`, :meth:`asserted`, :meth:`unasserted`) forgets what it could change; a
    removal leaves a lookup that found nothing finding nothing."""

    def __init__(self) -> None:
        self._keys: set[tuple[Any, Any, bool]] = set()
        self._described: dict[Any, bool] = {}

    def described(self, engine: Any, s: Any) -> bool:
        known = self._described.get(s)
        if known is None:
            known = self._described[s] = _described(engine, s)
        return known

    def asserted(self, triples: Iterable[OxTriple]) -> None:
        """Forget what asserted statements added could change: the lookups they answer, and
        whether their subjects are described."""
        self.wrote(triples)
        for t in triples:
            self._described.pop(t[0], None)

    def unasserted(self, triples: Iterable[OxTriple]) -> None:
        """Forget whether the subjects of asserted statements removed are described."""
        for t in triples:
            self._described.pop(t[0], None)

    def objects(self, engine: Any, s: Any, p: Any) -> list[Any]:
        return self._found(engine, (s, p, True), s, p, None)

    def subjects(self, engine: Any, p: Any, o: Any) -> list[Any]:
        return self._found(engine, (o, p, False), None, p, o)

    def _found(self, engine: Any, key: tuple[Any, Any, bool], s: Any, p: Any, o: Any) -> list[Any]:
        """The other end of the statements matching (``s``, ``p``, ``o``), one of the ends unbound."""
        if key in self._keys:
            return []
        found = [q.object if o is None else q.subject for q in _known(engine, s, p, o)]
        if not found:
            self._keys.add(key)
        return found

    def wrote(self, triples: Iterable[OxTriple]) -> None:
        """Forget what statements now in the store answer."""
        keys = self._keys
        if keys:
            for s, p, o in triples:
                keys.discard((s, p, True))
                keys.discard((o, p, False))


class _IndexFacts:
    """What is known, read from the store's Oxigraph indexes; conclusions are written there."""

    def __init__(self, engine: Any, lookups: _Lookups | None = None) -> None:
        self.engine = engine
        self.inferred = to_oxigraph(GRAPH.inferred)
        self._lookups = lookups if lookups is not None else _Lookups()
        self.objects = cache(self._objects)
        self.subjects = cache(self._subjects)

    def _objects(self, s: Any, p: Any) -> list[Any]:
        return self._lookups.objects(self.engine, s, p)

    def _subjects(self, p: Any, o: Any) -> list[Any]:
        return self._lookups.subjects(self.engine, p, o)

    def new_round(self) -> None:
        # Within a round nothing is written, so each lookup is made once: a hub (the greenhouse, whose
        # parts are many) is then looked up once a round, not once for each new statement about it.
        self.objects.cache_clear()
        self.subjects.cache_clear()

    def unknown(self, found: set[OxTriple]) -> Iterable[OxTriple]:
        engine, inferred = self.engine, self.inferred
        return (t for t in found if ox.Quad(*t, _ASSERTED) not in engine and ox.Quad(*t, inferred) not in engine)

    def described(self, s: Any) -> bool:
        return self._lookups.described(self.engine, s)

    def write(self, new: list[OxTriple]) -> None:
        self.engine.extend(ox.Quad(s, p, o, self.inferred) for s, p, o in new)
        self._lookups.wrote(new)


class _Overdeletion:
    """The first half of delete and rederive: the inferred statements that have a derivation using
    a removed one, found by the same rules run over what was known before the removal (the store,
    which still holds them, and the removed statements)."""

    def __init__(self, engine: Any, gone: list[OxTriple], lookups: _Lookups | None = None) -> None:
        self.engine = engine
        self.inferred = to_oxigraph(GRAPH.inferred)
        self.gone = gone
        self._lookups = lookups if lookups is not None else _Lookups()
        self.deleted: set[OxTriple] = set()
        self._by_subject: dict[tuple[Any, Any], list[Any]] = {}
        self._by_object: dict[tuple[Any, Any], list[Any]] = {}
        for s, p, o in gone:
            self._by_subject.setdefault((s, p), []).append(o)
            self._by_object.setdefault((p, o), []).append(s)
        self.objects = cache(self._objects)
        self.subjects = cache(self._subjects)

    def orphaned(self) -> list[OxTriple]:
        """The inferred statements about resources the asserted facts no longer describe: a
        conclusion is only kept about a described resource."""
        engine, found = self.engine, []
        for s in {t[0] for t in self.gone}:
            if not self._lookups.described(engine, s):
                found += [(q.subject, q.predicate, q.object)
                          for q in engine.quads_for_pattern(s, None, None, self.inferred)]
        self.deleted.update(found)
        return found

    def _objects(self, s: Any, p: Any) -> list[Any]:
        return self._lookups.objects(self.engine, s, p) + self._by_subject.get((s, p), [])

    def _subjects(self, p: Any, o: Any) -> list[Any]:
        return self._lookups.subjects(self.engine, p, o) + self._by_object.get((p, o), [])

    def new_round(self) -> None:
        pass  # nothing is written to the store meanwhile: every lookup holds for the whole pass

    def unknown(self, found: set[OxTriple]) -> Iterable[OxTriple]:
        # What _rounds goes on from: here the conclusions that are in the inferred graph, not yet
        # marked for deletion (a forward run goes on from those not known yet).
        engine, inferred, deleted = self.engine, self.inferred, self.deleted
        return (t for t in found if t not in deleted and not isinstance(t[0], ox.Literal)
                and ox.Quad(*t, inferred) in engine)

    def described(self, s: Any) -> bool:
        return True

    def write(self, new: list[OxTriple]) -> None:
        self.deleted.update(new)


class _Derivations:
    """The second half: whether a statement still follows in one step from what a store holds,
    each rule of :func:`_rounds` read backwards from its conclusion (the rule tables inverted, made
    once for each compiled :class:`_Tables`)."""

    def __init__(self, tables: _Tables) -> None:
        self.symmetric = tables.symmetric
        # As in _rounds: a concluded type is not looked at again unless rdf:type is in an axiom, so
        # the superclass rule reads asserted types only.
        self.typed = _KNOWN if any(tables.plan(_TYPE)) else (_ASSERTED,)
        self.subclasses: dict[Any, list[Any]] = {}
        self.by_domain: dict[Any, list[Any]] = {}
        self.by_range: dict[Any, list[Any]] = {}
        self.subproperties: dict[Any, list[Any]] = {}
        self.by_inverse: dict[Any, list[Any]] = {}
        self.chains: dict[Any, list[tuple[Any, Any]]] = {}
        for table, inverted in ((tables.supers, self.subclasses), (tables.domains, self.by_domain),
                                (tables.ranges, self.by_range), (tables.superproperties, self.subproperties),
                                (tables.inverses, self.by_inverse)):
            for key, values in table.items():
                for v in values:
                    inverted.setdefault(v, []).append(key)
        for p1, links in tables.after.items():
            for p2, q in links:
                self.chains.setdefault(q, []).append((p1, p2))

    def holds(self, engine: Any, t: OxTriple) -> bool:
        s, p, o = t

        def has(s: Any, p: Any, o: Any, graphs: Iterable[Any] = _KNOWN) -> bool:
            return not isinstance(s, ox.Literal) and any(ox.Quad(s, p, o, g) in engine for g in graphs)

        def some(s: Any, p: Any, o: Any) -> bool:
            return next(_known(engine, s, p, o), None) is not None

        def joined(p1: Any, p2: Any) -> bool:
            # Some y with s p1 y and y p2 o: both sides are walked in turn, so that a hub on one side
            # (the greenhouse and its many parts) costs no more than the other side's few.
            end = object()
            left = (q.object for q in _known(engine, s, p1, None))
            right = (q.subject for q in _known(engine, None, p2, o))
            while True:
                y = next(left, end)
                if y is end:
                    return False
                if has(y, p2, o):
                    return True
                y = next(right, end)
                if y is end:
                    return False
                if has(s, p1, y):
                    return True

        if p == _TYPE and (any(has(s, _TYPE, c, self.typed) for c in self.subclasses.get(o, ()))
                           or any(some(s, q, None) for q in self.by_domain.get(o, ()))
                           or any(some(None, q, s) for q in self.by_range.get(o, ()))):
            return True
        if any(has(s, q, o) for q in self.subproperties.get(p, ())):
            return True
        if any(has(o, q, s) for q in self.by_inverse.get(p, ())) or (p in self.symmetric and has(o, p, s)):
            return True
        return any(joined(p1, p2) for p1, p2 in self.chains.get(p, ()))


class _MemoryFacts:
    """Every structural statement of the world in Python sets, indexed for the chains' joins only."""

    def __init__(self, asserted: list[OxTriple], tables: _Tables) -> None:
        self.asserted = asserted
        self.inferred: list[OxTriple] = []
        self._known = set(asserted)
        self._subjects = {s for s, _, _ in asserted}
        joined_forward = {p2 for links in tables.after.values() for p2, _ in links}
        joined_backward = {p1 for links in tables.before.values() for p1, _ in links}
        self._by_subject: dict[tuple[Any, Any], list[Any]] = {}
        self._by_object: dict[tuple[Any, Any], list[Any]] = {}
        self._forward, self._backward = joined_forward, joined_backward
        self._index(asserted)

    def _index(self, triples: Iterable[OxTriple]) -> None:
        forward, backward = self._forward, self._backward
        for s, p, o in triples:
            if p in forward:
                self._by_subject.setdefault((s, p), []).append(o)
            if p in backward:
                self._by_object.setdefault((p, o), []).append(s)

    def new_round(self) -> None:
        pass

    def objects(self, s: Any, p: Any) -> list[Any]:
        return self._by_subject.get((s, p), [])

    def subjects(self, p: Any, o: Any) -> list[Any]:
        return self._by_object.get((p, o), [])

    def unknown(self, found: set[OxTriple]) -> Iterable[OxTriple]:
        return found - self._known

    def described(self, s: Any) -> bool:
        return s in self._subjects

    def write(self, new: list[OxTriple]) -> None:
        self._known.update(new)
        self.inferred.extend(new)
        self._index(new)


def _rounds(facts: _IndexFacts | _MemoryFacts | _Overdeletion, tables: _Tables, delta: Iterable[OxTriple]) -> int:
    """Apply the rules semi-naively from ``delta`` until nothing new follows; the number of new
    statements written through ``facts``."""
    total = 0
    objects, subjects, supers = facts.objects, facts.subjects, tables.supers
    plans: dict[Any, tuple[Any, ...]] = {}
    while True:
        facts.new_round()
        found: set[OxTriple] = set()
        add = found.add
        for s, p, o in delta:
            plan = plans.get(p)
            if plan is None:
                plan = plans[p] = tables.plan(p)
            superproperties, domains, before, ranges, inverses, symmetric, after = plan
            if p == _TYPE:
                for c in supers.get(o, ()):
                    add((s, _TYPE, c))
            elif p == _SUBCLASS and s in supers:  # scm-cls, scm-sco: a class a world file defines
                for c in supers[s]:
                    add((s, _SUBCLASS, c))
                add((s, _SUBCLASS, s))
                add((s, _EQUIVALENT, s))
            for sp in superproperties:
                add((s, sp, o))
            for c in domains:
                add((s, _TYPE, c))
            for p1, q1 in before:
                for x in subjects(p1, s):
                    add((x, q1, o))
            if isinstance(o, ox.Literal):
                continue
            for c in ranges:
                add((o, _TYPE, c))
            for ip in inverses:
                add((o, ip, s))
            if symmetric:
                add((o, p, s))
            for p2, q2 in after:
                for z in objects(o, p2):
                    add((s, q2, z))
        new = [t for t in facts.unknown(found) if not isinstance(t[0], ox.Literal)
               and not (t[1] == _SAME_AS and t[0] == t[2]) and facts.described(t[0])]
        if not new:
            return total
        facts.write(new)
        total += len(new)
        # A concluded type entails nothing a closed superclass table did not give with it, unless
        # rdf:type itself takes part in an axiom: such statements need no second look.
        delta = new if any(plans.setdefault(_TYPE, tables.plan(_TYPE))) else [t for t in new if t[1] != _TYPE]


def _described(engine: Any, s: Any) -> bool:
    """Whether the asserted facts describe ``s`` (say more of it than a current value), as
    :func:`owlrl_closure` and the closure over Python sets have it: only then is a conclusion about
    it kept."""
    return any(q.predicate not in _VALUES for q in engine.quads_for_pattern(s, None, None, _ASSERTED))


def _known(engine: Any, s: Any, p: Any, o: Any) -> Iterator[Any]:
    """The asserted and inferred quads matching a pattern. Asked of every graph at once and
    filtered here: Oxigraph's memory store finds a pattern's quads by walking those of one of its
    terms, so a lookup that matches nothing in one graph walks all of a hub's statements, and a
    lookup in two graphs walks them twice."""
    return (q for q in engine.quads_for_pattern(s, p, o, None) if q.graph_name in _KNOWN)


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
    cells: set[Any] = set()
    while lists:  # the RDF lists of property chains
        node = lists.pop()
        cells.add(node)
        for q in engine.quads_for_pattern(node, None, None, _ASSERTED):
            schema.add(ox.Quad(q.subject, q.predicate, q.object))
            if q.predicate.value == str(RDF.rest):
                lists.append(q.object)
    rows = schema.query(query_text("rule_tables"))
    if not isinstance(rows, ox.QueryTriples):
        raise AgrikbError("queries/rule_tables.rq must be a CONSTRUCT query")
    return _Tables(rows, frozenset(cells))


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
        return reasoner
    return ClosureReasoner(reasoner)


def fingerprint(reasoner: Reasoner) -> str:
    """What a closure is computed from, as one hash: agrikb's version, the reasoner's class, the
    rule queries (``queries/rule_*.rq``) and the packaged ontology. (The classes world files add are
    asserted statements: a store forgets its kept closure when they change.)"""
    kind = type(reasoner)
    inner = getattr(reasoner, "function", None)  # a closure function wrapped as a reasoner
    name = f"{kind.__module__}.{kind.__qualname__}"
    if inner is not None:
        name += f"/{getattr(inner, '__module__', '')}.{getattr(inner, '__qualname__', repr(inner))}"
    return hashlib.sha256(f"{VERSION}\n{name}\n{_inputs()}".encode()).hexdigest()


@cache
def _inputs() -> str:
    """The rule queries and the ontology, as one text (read once a process)."""
    rules = "".join(query_text(n) for n in query_names() if n.startswith("rule_"))
    return hashlib.sha256(f"{rules}\n{ontology_fingerprint()}".encode()).hexdigest()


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
    itself), and trivial ones are dropped: ``x owl:sameAs x``; ``x rdf:type owl:Thing``, which
    OWL 2 RL concludes of every individual (rules cls-thing and cax-sco); and ``C rdfs:subClassOf
    owl:Thing`` of every class (rule scm-cls). They hold of every resource, so no query can tell
    resources apart by them, and the world model does not store them.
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
        if (p == OWL.sameAs and s == o) or (p in (RDF.type, RDFS.subClassOf) and o == OWL.Thing):
            continue
        kept.add((s, p, o))
    return kept
