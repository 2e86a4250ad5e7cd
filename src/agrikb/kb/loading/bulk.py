"""Loading a large world file (a greenhouse) in bulk: the same checks and the same world as
:mod:`agrikb.kb.loading.loader`, at a fraction of the cost.

The ordinary loader parses with rdflib, writes statement by statement into a journaled transaction
and has pyshacl judge every written node, which takes hours for a greenhouse. Here
Oxigraph parses the file, the loader's checks run over Python dictionaries of pyoxigraph terms, the
integrity shapes run as the plain checks :func:`agrikb.kb.integrity.compiled` makes of them (their
SPARQL selects in Oxigraph), and everything is written by one
:class:`~agrikb.kb.bulkwrite.QuadWriter` while Python checks the integrity shapes and, with the
default reasoner, computes the whole world's closure (:meth:`RuleReasoner.close_over`).

It applies (:func:`applies`) to Turtle and N-Triples files on the default store (Oxigraph in
memory), into a disk store (:meth:`agrikb.kb.disk.DiskStore.bulk_import`: an import into an
empty store is marked incomplete until it is whole, one into a store that holds a world is rolled
back from an undo log if it does not finish) and to a SPARQL server (written into the local view,
then committed as one transaction sent in chunks), outside a transaction, when the integrity shapes
compile. It hands a file back to the ordinary loader (``load`` returns False, before writing
anything) when the file does not parse or holds RDF-star (rdflib then names the line), restates
objects, relations or connections the world has already, carries topological relation records or
current values of its own, or gives one relation two kinds. tests/kb/loading/test_bulk.py loads the
same files both ways and compares the worlds and the messages.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from contextlib import nullcontext
from typing import Any

import pyoxigraph as ox
from rdflib import OWL, RDF, RDFS, XSD, URIRef

from ...errors import InputError, IntegrityError
from .. import integrity, uncertainty
from ..bulkwrite import QuadWriter, paused_gc
from ..disk import BulkImport, DiskStore
from ..namespace import AGK, GRAPH, ID
from ..naming import free_value_iri, relation_iri
from ..provenance import Nominal, OriginKind, value_triples
from ..reasoning import SCHEMA_PREDICATES, SCHEMA_TYPES, VALUE_PREDICATES, RuleReasoner
from ..relations import CURRENT_TERMS, RelationKind, current_numbers
from ..store import MirrorStore, OxigraphMemoryStore
from ..terms import OxTriple, from_oxigraph, to_oxigraph
from . import rules
from .files import too_long
from .target import LoadTarget

BULK_BYTES = 1 << 16  # from about 20 generated plants up; smaller files go the ordinary way
FORMATS = {"turtle": ox.RdfFormat.TURTLE, "nt": ox.RdfFormat.N_TRIPLES}


def _n(term: URIRef) -> ox.NamedNode:
    return to_oxigraph(term)


TYPE, SUBCLASS, OWL_CLASS, NAME = _n(RDF.type), _n(RDFS.subClassOf), _n(OWL.Class), _n(AGK.name)
SOURCE, TARGET, XYZ = _n(AGK.source), _n(AGK.target), (_n(AGK.x), _n(AGK.y), _n(AGK.z))
MODEL, FRAME, LOCATES, CURRENT = _n(AGK.model), _n(AGK.inFrame), _n(AGK.locates), _n(AGK.currentValue)
PART_OF, HAS_PART, CONNECTION = _n(AGK.partOf), _n(AGK.hasPart), _n(AGK.connection)
CONNECTS, ATTACHED = _n(AGK.connects), _n(AGK.attachedTo)
TOPOGRAPHIC, PHYSICAL, TOPOLOGICAL = _n(AGK.TopographicRelation), _n(AGK.PhysicalRelation), _n(AGK.TopologicalRelation)
OBJECT, WORLD_FRAME, DOUBLE = _n(AGK.PhysicalObject), _n(AGK.WorldFrame), _n(XSD.double)
ASSERTED, INFERRED, PROVENANCE, ONTOLOGY = (_n(g) for g in (GRAPH.asserted, GRAPH.inferred, GRAPH.provenance,
                                                            GRAPH.ontology))
# Literals whose lexical form is a plain decimal or double are read with float(); any other literal
# goes through rdflib, as the ordinary loader reads it.
_NUMBER_FORMS = {str(XSD.decimal): re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)$"),
                 str(XSD.integer): re.compile(r"^[+-]?\d+$"),
                 **{str(t): re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$") for t in (XSD.double, XSD.float)}}
_AGK = str(AGK)
_GENID = f"{ID}.well-known/genid/"
_INTEGER = _n(XSD.integer)
_SCHEMA = {_n(p) for p in SCHEMA_PREDICATES} | {_n(RDF.first), _n(RDF.rest)}
_SCHEMA_TYPES = {_n(c) for c in SCHEMA_TYPES}
_VALUES = {_n(p) for p in VALUE_PREDICATES}
_COVARIANCES = {_n(p) for p in rules.COVARIANCE_TERMS}
STATED_CURRENT = tuple(_n(p) for p in CURRENT_TERMS)  # what the world model states of a current value
_KEPT_FORMS = {str(XSD.string), str(XSD.decimal), str(RDF.langString)}


def applies(world: LoadTarget, fmt: str) -> bool:
    """Whether a file of format ``fmt`` may be loaded in bulk into ``world``: on the default store,
    into a disk store (:meth:`agrikb.kb.disk.DiskStore.bulk_import`) that is open for writing, or to
    a SPARQL server (into the local view, then :meth:`agrikb.kb.store.MirrorStore.commit_import`); not
    into the view of a disk store this process may only read."""
    store = world.store
    into = (type(store) is OxigraphMemoryStore or isinstance(store, DiskStore) and not store.read_only
            or isinstance(store, MirrorStore) and store.shared)
    return (into and not store.in_transaction and not world.in_transaction
            and fmt in FORMATS and integrity.compiled() is not None)


class _Fallback(Exception):  # noqa: N818 - not an error: the file goes to the ordinary loader
    """The file needs the ordinary loader."""


def load(world: LoadTarget, label: str, text: str, fmt: str) -> bool:
    """Check ``text`` and add it to ``world`` in bulk; False (nothing written) if the ordinary loader
    must read it instead. Raises what the ordinary loader raises, with the same messages."""
    try:
        with paused_gc():
            _Load(world, label, text, fmt).run()
    except _Fallback:
        return False
    return True


class _Load:
    """One bulk load: the file's triples, indexed, checked, then written."""

    def __init__(self, world: LoadTarget, label: str, text: str, fmt: str) -> None:
        store = world.store
        if not isinstance(store, OxigraphMemoryStore):
            raise _Fallback  # no Oxigraph indexes to write into: the ordinary loader writes through the store
        self.world, self.label, self.engine = world, label, store.oxigraph
        self.into: BulkImport | None = None
        try:
            parsed = ox.parse(text.encode("utf-8"), format=FORMATS[fmt])
            # One Python object per distinct term (pyoxigraph makes a new one at each access): a
            # third of the memory, and set lookups that stop at identity.
            terms: dict[Any, Any] = {}
            one = terms.setdefault
            triples = ((one(s, s), one(p, p), one(o, o)) for s, p, o in
                       ((_skolem(q.subject), q.predicate, _literal(_skolem(q.object))) for q in parsed))
            self.triples = list(dict.fromkeys(triples))  # a statement made twice is one statement
            del terms
            if any(isinstance(t, ox.Triple) for t in (x for triple in self.triples for x in (triple[0], triple[2]))):
                raise _Fallback  # RDF-star: rdflib names what it cannot read
        except (SyntaxError, ValueError):
            raise _Fallback from None
        except MemoryError as e:  # the parser's bounded buffer, not the machine's memory
            if "buffer maximal size" not in str(e):
                raise
            raise InputError(too_long(label)) from None
        self.index: dict[tuple[Any, Any], list[Any]] = {}
        for s, p, o in self.triples:
            self.index.setdefault((s, p), []).append(o)
        self.subjects = {s for s, _, _ in self.triples}
        self._supers: dict[Any, frozenset[Any]] = {}

    # -------------------------------------------------------------- reading the world and the file

    def values(self, s: Any, p: Any) -> list[Any]:
        return self.index.get((s, p), [])

    def world_triples(self, s: Any = None, p: Any = None, o: Any = None, graph: Any = ASSERTED) -> Iterable[Any]:
        return self.engine.quads_for_pattern(s, p, o, graph)

    def supers(self, cls: Any) -> frozenset[Any]:
        """``cls`` and every class above it (ontology, world and file)."""
        found = self._supers.get(cls)
        if found is None:
            found = self._supers[cls] = integrity.superclasses(cls, lambda c: [
                *(q.object for g in (ONTOLOGY, ASSERTED) for q in self.world_triples(c, SUBCLASS, None, g)),
                *self.values(c, SUBCLASS)])
        return found

    # -------------------------------------------------------------- the ordinary loader's checks

    def run(self) -> None:
        if any(p in _COVARIANCES for _, p, _ in self.triples):
            raise _Fallback  # values with covariances of their own: the ordinary loader gives them theirs
        self.check_iris()
        self.check_terms()
        objects = self.find_objects()
        names = self.name_objects(objects)
        known = objects | self.world_objects
        extra: list[OxTriple] = [(s, NAME, ox.Literal(n)) for s, n in names.items()]
        dropped: set[OxTriple] = {(s, NAME, o) for s in objects for o in self.values(s, NAME)}
        ends: dict[tuple[Any, frozenset[Any]], Any] = {}
        world_pairs = self.world_pairs()
        relations: list[tuple[Any, list[ox.Literal] | None]] = []
        sigma = uncertainty.sigma_of(self.world.prior_covariance(OriginKind.NOMINAL))
        for rel in sorted({s for s, p, o in self.triples if p == TYPE and o == TOPOGRAPHIC}, key=_key):
            src, tgt = self.one(rel, SOURCE, known), self.one(rel, TARGET, known)
            rules.check_ends_differ(self.label, rel.value, src, tgt, _key)
            self.one_per_pair(ends, world_pairs, TOPOGRAPHIC, rel, src, tgt)
            numbers = [self.number(rel, p) for p in XYZ]
            vec = [_double(c) for c in numbers]
            dropped.update((rel, p, o) for p in STATED_CURRENT for o in self.values(rel, p))
            current = current_numbers(numbers, sigma)
            extra += [(rel, p, _double(n)) for p, n in zip(STATED_CURRENT, current, strict=True)]
            extra.append((src, LOCATES, tgt))
            if not self.values(rel, FRAME):
                extra.append((rel, FRAME, WORLD_FRAME))
            relations.append((rel, vec))
        physical = {s for s, p, o in self.triples if p == TYPE and o == PHYSICAL}
        if physical & {r for r, _ in relations}:
            raise _Fallback  # a relation of two kinds: the ordinary loader gives it one value
        for rel in sorted(physical, key=_key):
            self.one_per_pair(ends, world_pairs, PHYSICAL, rel, self.one(rel, SOURCE, known),
                              self.one(rel, TARGET, known))
            rules.check_model(self.label, rel.value, len(self.values(rel, MODEL)))
            relations.append((rel, None))
        connections = self.connections(known)
        self.check_part_cycles()

        asserted = [t for t in self.triples if t not in dropped] + extra
        records, provenance = self.records(relations, connections, names)
        asserted = list(dict.fromkeys(asserted + records))  # a record the file stated itself is one statement
        del dropped, extra, records
        self.write(asserted, provenance)

    def check_iris(self) -> None:
        seen: set[Any] = set()
        for triple in self.triples:
            for term in triple:
                if isinstance(term, ox.Literal):
                    term = term.datatype
                if isinstance(term, ox.NamedNode) and term not in seen:
                    seen.add(term)
                    rules.check_iri(self.label, term.value)

    def check_terms(self) -> None:
        known = {q.subject for q in self.world_triples(graph=ONTOLOGY)} | self.subjects
        for triple in self.triples:
            for term in triple:
                if isinstance(term, ox.NamedNode):
                    rules.check_term(self.label, term.value, term, known)

    def find_objects(self) -> set[Any]:
        classes = {q.subject for g in (ONTOLOGY, ASSERTED) for q in self.world_triples(None, TYPE, OWL_CLASS, g)}
        classes |= {s for s, p, o in self.triples if p == TYPE and o == OWL_CLASS or p == SUBCLASS}
        self.world_objects = {q.subject for q in self.world_triples(None, NAME, None)}
        self.world_names = {q.object.value for q in self.world_triples(None, NAME, None)}
        objects: set[Any] = set()
        for s, p, cls in self.triples:
            if p != TYPE:
                continue
            rules.check_class(self.label, s.value, cls.value, cls in classes)
            if OBJECT in self.supers(cls):
                rules.check_object_node(self.label, isinstance(s, ox.Literal))
                objects.add(s)
        if objects & self.world_objects:
            raise _Fallback  # the ordinary loader knows how an existing object may be restated
        return objects

    def name_objects(self, objects: set[Any]) -> dict[Any, str]:
        names: dict[Any, str] = {}
        taken: set[str] = set()
        for s in sorted(objects, key=_key):
            name = rules.object_name(self.label, s.value, [n.value for n in self.values(s, NAME)],
                                     lambda n: n in taken or n in self.world_names)
            taken.add(name)
            names[s] = name
        return names

    def world_pairs(self) -> dict[Any, set[frozenset[Any]]]:
        out: dict[Any, set[frozenset[Any]]] = {}
        for kind in (TOPOGRAPHIC, PHYSICAL):
            for q in self.world_triples(None, TYPE, kind):
                src, tgt = (next(iter(self.world_triples(q.subject, p)), None) for p in (SOURCE, TARGET))
                if src is not None and tgt is not None:
                    out.setdefault(kind, set()).add(frozenset((src.object, tgt.object)))
        return out

    def one(self, rel: Any, p: Any, objects: set[Any]) -> Any:
        if next(iter(self.world_triples(rel)), None) is not None:
            raise _Fallback  # a relation the world has: the ordinary loader restates its value
        if self.values(rel, TOPOLOGICAL) or self.values(rel, CURRENT):
            raise _Fallback
        return rules.relation_end(self.label, rel.value, p.value, self.values(rel, p), objects, _key)

    def one_per_pair(self, ends: dict[tuple[Any, frozenset[Any]], Any], world: dict[Any, set[frozenset[Any]]],
                     kind: Any, rel: Any, src: Any, tgt: Any) -> None:
        rules.check_one_per_pair(self.label, ends, kind.value, rel, src, tgt,
                                 frozenset((src, tgt)) in world.get(kind, ()), _key)

    def number(self, rel: Any, p: Any) -> float:
        return rules.number(self.label, rel.value, p.value, self.values(rel, p), from_oxigraph, _plain_number)

    def connections(self, known: set[Any]) -> list[tuple[Any, Any, Any]]:
        out = []
        for prop in (CONNECTS, ATTACHED):
            for a, p, b in self.triples:
                if p == prop:
                    rules.check_connection(self.label, a, prop.value, b, known, _key)
                    out.append((a, b, prop))
        if any(s == TOPOLOGICAL for s in (o for _, p, o in self.triples if p == TYPE)):
            raise _Fallback
        return out

    def check_part_cycles(self) -> None:
        edges: dict[Any, set[Any]] = {}
        pairs = [(q.subject, q.object) for q in self.world_triples(None, PART_OF)]
        pairs += [(q.object, q.subject) for q in self.world_triples(None, HAS_PART)]
        pairs += [(s, o) for s, p, o in self.triples if p == PART_OF] + [(o, s) for s, p, o in self.triples
                                                                          if p == HAS_PART]
        for part, whole in pairs:
            edges.setdefault(part, set()).add(whole)
        rules.check_part_cycles(self.label, edges, _key)

    # -------------------------------------------------------------- what the load writes

    def records(self, relations: list[tuple[Any, list[ox.Literal] | None]], connections: list[tuple[Any, Any, Any]],
                names: dict[Any, str]) -> tuple[list[OxTriple], list[OxTriple]]:
        """The current value of each new relation and its provenance, and a topological relation
        record for each new connection, as :meth:`LoadTarget.connect` writes them."""
        world = self.world
        at = world.clock()
        template = _ValueTemplate(Nominal(self.label, at), at, world)
        asserted: list[OxTriple] = []
        provenance: list[OxTriple] = list(template.shared)

        def taken(iri: str) -> bool:
            return next(iter(self.world_triples(ox.NamedNode(iri), None, None, PROVENANCE)), None) is not None

        def value_of(rel: Any, vec: Sequence[ox.Literal] | None) -> None:
            revision, iri = free_value_iri(rel.value, 1, world.writer, taken)
            value = ox.NamedNode(iri)
            asserted.append((rel, CURRENT, value))
            provenance.extend(template.of(value, rel, revision, vec))

        for rel, vec in relations:
            value_of(rel, vec)
        joined: set[frozenset[Any]] = set()
        for a, b, prop in sorted(connections, key=lambda c: (c[0].value, c[1].value, c[2].value)):
            pair = frozenset((a, b))
            if pair in joined:
                continue
            an, bn = names.get(a) or world.name(from_oxigraph(a)), names.get(b) or world.name(from_oxigraph(b))
            if a not in names and b not in names and world.relation(an, bn, "topological") is not None:
                raise _Fallback  # a connection the world has: a new value of it
            joined.add(pair)
            rel = ox.NamedNode(str(relation_iri(RelationKind.TOPOLOGICAL, an, bn)))
            asserted += [(rel, TYPE, TOPOLOGICAL), (rel, SOURCE, a), (rel, TARGET, b), (rel, CONNECTION, prop)]
            value_of(rel, None)
        self.shared = len(template.shared)
        if len(provenance) == self.shared:
            del provenance[:]  # no value: no agent to attribute one to
            self.shared = 0
        return asserted, provenance

    def check_integrity(self, asserted: list[OxTriple]) -> None:
        """The integrity shapes on every node the load writes, as the end of a transaction checks
        them: property shapes here, over the file and the world; SPARQL selects after writing."""
        checks = integrity.compiled()
        assert checks is not None
        index: dict[tuple[Any, Any], list[Any]] = {}
        for s, p, o in asserted:
            index.setdefault((s, p), []).append(o)
        new = self.new
        by_types: dict[frozenset[Any], frozenset[Any]] = {}

        def objects(s: Any, p: Any) -> list[Any]:
            found = index.get((s, p), [])
            if s not in new:
                found = found + [q.object for q in self.world_triples(s, p) if q.object not in found]
            return found

        of_world: dict[Any, frozenset[Any]] = {}

        def classes_of(node: Any) -> frozenset[Any]:
            types = index.get((node, TYPE), [])
            if node not in new:
                known = of_world.get(node)  # once a node: a hub (the greenhouse) is slow to look up
                if known is not None:
                    return known
                types = types + [q.object for g in (ONTOLOGY, ASSERTED, INFERRED)
                                 for q in self.world_triples(node, TYPE, None, g)]
            key = frozenset(types)
            known = by_types.get(key)
            if known is None:
                known = by_types[key] = frozenset().union(*(self.supers(t) for t in key))
            if node not in new:
                of_world[node] = known
            return known

        failures = integrity.check_facts(checks, self.focus, objects, classes_of)
        if failures:
            raise IntegrityError(f"the write would break the world model: {'; '.join(failures)}")

    def write(self, asserted: list[OxTriple], provenance: list[OxTriple]) -> None:
        """Write the load (checked so far), on a disk store as one of its bulk imports."""
        store = self.world.store
        try:
            with store.bulk_import() if isinstance(store, DiskStore) else nullcontext() as into:
                self.into = into
                self.write_checked(asserted, provenance)
        except BaseException:
            self.world.invalidate_inference()  # a commit that failed after the closure was written
            raise

    def write_checked(self, asserted: list[OxTriple], provenance: list[OxTriple]) -> None:
        """Write the load while checking the integrity shapes' property shapes and, with the default
        reasoner, computing the new closure of the whole world: Oxigraph indexes on one core what
        Python does on the other. Then the shapes' SPARQL selects. A refusal removes what was written."""
        engine, world = self.engine, self.world
        self.focus = {s for s, _, _ in asserted}
        self.new = {s for s in self.focus if next(iter(self.world_triples(s)), None) is None}
        fresh = [t for t in asserted if t[0] in self.new or ox.Quad(*t, ASSERTED) not in engine]
        # Only the shared agent can be known already (the values' IRIs are new): keep it on a refusal.
        known = [t for t in provenance[:self.shared] if ox.Quad(*t, PROVENANCE) in engine]
        provenance = [t for t in provenance if t not in known] if known else provenance
        reasoner = world.reasoner
        closing = reasoner if isinstance(reasoner, RuleReasoner) else None  # the closure is computed here
        if closing is not None:
            before = [(q.subject, q.predicate, q.object) for q in self.world_triples(None, None, None)
                      if q.predicate not in _VALUES]
        bulk = getattr(world.store, "bulk_loads", False)
        try:
            if self.into is not None and self.into.logged:  # the undo log first: what a crash leaves is in it
                with QuadWriter(engine, bulk=bulk) as logger:
                    for graph, triples in ((ASSERTED, fresh), (PROVENANCE, provenance)):
                        logger.add_triples(triples, self.into.log(graph))
            schema = [t for t in fresh if t[1] in _SCHEMA or t[1] == TYPE and t[2] in _SCHEMA_TYPES]
            engine.extend(ox.Quad(*t, ASSERTED) for t in schema)  # the rule tables are compiled from the store
            with QuadWriter(engine, bulk=bulk) as writer:
                writer.add_triples(fresh, ASSERTED)
                writer.add_triples(provenance, PROVENANCE)
                self.check_integrity(asserted)
                del self.triples, self.index  # what the closure does not need
                if closing is not None:
                    whole = before + [t for t in fresh if t[1] not in _VALUES]
                    del before
                    closing.close_over(world.store, whole, writer)
            failures = integrity.failures_of_selects(integrity.compiled() or (), self.focus, lambda p: (
                q for g in (ONTOLOGY, ASSERTED) for q in self.world_triples(None, p, None, g)))
            if failures:
                raise IntegrityError(f"the write would break the world model: {'; '.join(failures)}")
            if isinstance(world.store, MirrorStore):
                world.store.commit_import({GRAPH.asserted: fresh, GRAPH.provenance: provenance})
        except BaseException:
            world.invalidate_inference()  # computed again, without the refused statements
            if self.into is None or not self.into.logged:  # a logged import is rolled back by its store
                for graph, triples in ((ASSERTED, fresh), (PROVENANCE, provenance)):
                    for s, p, o in triples:
                        engine.remove(ox.Quad(s, p, o, graph))
            raise
        world.mark_inferred()  # the closure was computed above; a closure function computes it next
        if closing is None:
            world.invalidate_inference()


class _ValueTemplate:
    """:func:`agrikb.kb.provenance.value_triples` of one nominal value, made once, then filled in for
    each relation: the provenance the ordinary loader writes, without its cost per value."""

    VALUE, RELATION = URIRef("urn:agrikb:template:value"), URIRef("urn:agrikb:template:relation")

    def __init__(self, origin: Nominal, at: Any, world: LoadTarget) -> None:
        import numpy as np

        def triples(vector: Any) -> list[OxTriple]:
            return [(to_oxigraph(s), to_oxigraph(p), to_oxigraph(o)) for s, p, o in value_triples(
                self.VALUE, self.RELATION, 1, vector, origin, None, at, world.robot_of)]

        value, relation = to_oxigraph(self.VALUE), to_oxigraph(self.RELATION)
        with_vector, without = triples(np.zeros(3)), triples(None)  # revision 1: stated by no triple
        self.shared = [t for t in without if t[0] != value]
        self._revision = _n(AGK.revision)

        def plan(triples: list[OxTriple]) -> list[tuple[Any, Any]]:
            # (predicate, object or what fills it in: a component's index, "relation")
            return [(p, XYZ.index(p) if p in XYZ else "relation" if o == relation else o)
                    for s, p, o in triples if s == value]

        self._with, self._without = plan(with_vector), plan(without)

    def of(self, value: Any, rel: Any, revision: int, vector: Sequence[ox.Literal] | None) -> list[OxTriple]:
        """The value's own triples (the shared load's are in :attr:`shared`)."""
        components: Sequence[ox.Literal] = vector if vector is not None else ()  # only _with has components
        out = []
        for p, o in self._with if vector is not None else self._without:
            if isinstance(o, int):
                o = components[o]
            elif o == "relation":
                o = rel
            out.append((value, p, o))
        if revision != 1:
            out.append((value, self._revision, ox.Literal(str(revision), datatype=_INTEGER)))
        return out


def _double(c: float) -> ox.Literal:
    # rdflib writes a double's lexical form as Python's repr (agrikb.kb.world writes them through rdflib)
    return ox.Literal(repr(float(c)), datatype=DOUBLE)


def _key(term: Any) -> str:
    return term.value


def _plain_number(term: Any) -> float | None:
    """A literal whose lexical form is a plain decimal or double, read with float(); None for any
    other, which the rules read through rdflib as the ordinary loader does."""
    form = _NUMBER_FORMS.get(term.datatype.value) if isinstance(term, ox.Literal) else None
    return float(term.value) if form is not None and form.match(term.value) else None


def _literal(term: Any) -> Any:
    """A literal as rdflib reads it: "01"^^xsd:integer is "1", "1E3"^^xsd:double is "1000.0"
    (xsd:decimal, strings and language-tagged strings keep their form)."""
    if isinstance(term, ox.Literal) and term.datatype.value not in _KEPT_FORMS:
        return to_oxigraph(from_oxigraph(term))
    return term


def _skolem(term: Any) -> Any:
    return ox.NamedNode(_GENID + term.value) if isinstance(term, ox.BlankNode) else term

