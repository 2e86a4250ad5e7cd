"""Integrity of the world model: the shapes in ``shapes/integrity/``, checked on what a write touched.

Every transaction of a :class:`~agrikb.kb.world.WorldModel` ends with this check on the nodes it wrote
(their own triples, the types of what they point to, their part-whole ancestors and the ontology),
never on the whole greenhouse; a violation refuses the whole transaction.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import pyoxigraph as ox
from rdflib import RDF, RDFS, XSD, Graph, URIRef
from rdflib.namespace import SH
from rdflib.term import Node

from ..errors import InputError
from ..resources import data_dir, ontology_triples
from . import validation
from .namespace import AGK, GRAPH
from .terms import as_literal, sorted_terms, to_oxigraph
from .validation import Report

if TYPE_CHECKING:
    from .store import Store


CHUNK = 250


@lru_cache(maxsize=1)
def integrity_shapes() -> Graph:
    """The shapes every world model conforms to (read once; never modified)."""
    g = Graph()
    for f in sorted((data_dir("shapes") / "integrity").iterdir(), key=lambda f: f.name):
        if f.name.endswith(".ttl"):
            g.parse(data=f.read_text(encoding="utf-8"), format="turtle")
    return g


@lru_cache(maxsize=1)
def class_hierarchy() -> frozenset[tuple[Node, Node, Node]]:
    """The ontology's subclass and type statements: what ``sh:class`` needs of the ontology (for the
    frames it defines, and for a node whose inferred classes are not computed yet)."""
    return frozenset(t for t in ontology_triples() if t[1] in (RDFS.subClassOf, RDF.type))


def extract(store: Store, nodes: Iterable[Node]) -> Graph:
    """What the integrity shapes need to judge ``nodes``: the class hierarchy (the ontology's and the
    world files'), the nodes' own triples, the types of the nodes they point to, and their
    part-whole ancestors."""
    asserted, inferred = (GRAPH.asserted,), (GRAPH.inferred,)
    g = Graph()
    for t in class_hierarchy():
        g.add(t)
    for t in store.triples(asserted, (None, RDFS.subClassOf, None)):  # classes world files define
        g.add(t)
    seen: set[Node] = set()
    todo: list[Node] = [n for n in nodes if isinstance(n, URIRef)]
    while todo:
        node = todo.pop()
        if node in seen:
            continue
        seen.add(node)
        typed = False
        for t in store.triples(asserted, (node, None, None)):
            g.add(t)
            typed = typed or t[1] == RDF.type
            if isinstance(t[2], URIRef):
                for typ in store.triples(asserted + inferred, (t[2], RDF.type, None)):
                    g.add(typ)
            if t[1] == AGK.partOf:
                todo.append(t[2])
        for t in store.triples(asserted, (None, AGK.hasPart, node)):
            g.add(t)
            todo.append(t[0])
        if typed:  # inferred types of a deleted node are stale
            for t in store.triples(inferred, (node, RDF.type, None)):
                g.add(t)
    return g


def check(store: Store, nodes: Iterable[Node] | None = None, *, with_pyshacl: bool = False,
          hierarchy: dict[Any, frozenset[Any]] | None = None) -> Report:
    """Check the integrity of the world model in ``store``, for ``nodes`` only (or everything), by the
    shapes' plain checks (:func:`compiled`) on an Oxigraph store when they compile (much faster than
    pyshacl; ``python -m bench`` measures both, and the tests hold the two to the same judgements),
    by pyshacl otherwise or when asked. ``hierarchy``: each class's superclasses (pyoxigraph terms)
    as the checks of ``nodes`` find them, kept by the caller from one check to the next for as long
    as the class hierarchy (``rdfs:subClassOf`` in the ontology and the asserted graph) stays."""
    checks = compiled()
    engine = getattr(store, "oxigraph", None)
    if nodes is None and checks is not None and engine is not None and not with_pyshacl:
        return _check_whole(engine, checks)
    if nodes is not None and checks is not None and engine is not None and not with_pyshacl:
        return _check_focus(engine, checks, [to_oxigraph(n) for n in sorted({n for n in nodes
                                                                               if isinstance(n, URIRef)})],
                            {} if hierarchy is None else hierarchy)
    if nodes is None:
        g = Graph()
        for name in (GRAPH.ontology, GRAPH.asserted, GRAPH.inferred):
            for t in store.graph(name):
                g.add(t)
        return validation.check_targets(g, integrity_shapes())
    focus = sorted({n for n in nodes if isinstance(n, URIRef)})
    failures: list[str] = []
    # pyshacl's cost per focus node grows with their number, so a large write (a world file) is
    # checked in chunks.
    for start in range(0, len(focus), CHUNK):
        chunk = focus[start:start + CHUNK]
        report = validation.check_targets(extract(store, chunk), integrity_shapes(), chunk)
        failures += report.failures
    return Report(not failures, tuple(sorted(set(failures))))


# ----------------------------------------------------------------- the shapes as plain checks, for bulk loads

@dataclass(frozen=True)
class PropertyCheck:
    """One property shape of the subset a bulk load evaluates itself: a predicate path, counts,
    a datatype, a class, and the shape's message."""

    path: Any
    message: str
    min_count: int | None = None
    max_count: int | None = None
    datatype: Any = None
    cls: Any = None
    #: ``sh:minInclusive``, ``sh:minExclusive``, ``sh:maxInclusive``, ``sh:maxExclusive`` (numbers).
    bounds: tuple[tuple[str, float], ...] = ()

    def in_bounds(self, value: Any) -> bool:
        """Whether ``value`` (a pyoxigraph term) meets every bound (:func:`in_bounds`)."""
        return in_bounds(value, self.bounds)


def in_bounds(value: Any, bounds: Sequence[tuple[str, float]]) -> bool:
    """Whether ``value`` (a pyoxigraph term) meets every bound (``(name, number)``, the names those
    of :data:`BOUNDS`): a number that compares; any other term fails, as SHACL's value range
    constraints have it (SHACL 4.3)."""
    if not bounds:
        return True
    if not isinstance(value, ox.Literal) or value.datatype.value not in _NUMERIC:
        return False
    try:
        n = float(value.value)
    except ValueError:
        return False
    return all(_COMPARE[kind](n, bound) for kind, bound in bounds)


@dataclass(frozen=True)
class ShapeCheck:
    """One node shape: its targets, its property shapes, and SPARQL selects with their messages and
    the predicates they match (what a scratch store must hold to answer them)."""

    classes: frozenset[Any]
    subjects_of: frozenset[Any]
    nodes: frozenset[Any]
    properties: tuple[PropertyCheck, ...]
    selects: tuple[tuple[str, str, frozenset[Any]], ...]


_NODE_KEYS = {RDF.type, SH.targetClass, SH.targetSubjectsOf, SH.targetNode, SH.property, SH.sparql, SH.message,
              SH.name, SH.description, RDFS.label, RDFS.comment}
#: SHACL's value range parameters (SHACL 4.3), by the names :func:`in_bounds` takes.
BOUNDS = {SH.minInclusive: "minInclusive", SH.minExclusive: "minExclusive", SH.maxInclusive: "maxInclusive",
           SH.maxExclusive: "maxExclusive"}
_COMPARE: dict[str, Callable[[float, float], bool]] = {
    "minInclusive": lambda n, b: n >= b, "minExclusive": lambda n, b: n > b,
    "maxInclusive": lambda n, b: n <= b, "maxExclusive": lambda n, b: n < b}
_PROPERTY_KEYS = {SH.path, SH.minCount, SH.maxCount, SH.datatype, SH["class"], SH.message, SH.name,
                  SH.description, RDFS.label, RDFS.comment, *BOUNDS}
_SPARQL_KEYS = {RDF.type, SH.select, SH.message, SH.prefixes}
# SHACL's datatype constraint also refuses ill-typed literals: the numeric types a world holds.
_NUMERIC = {str(XSD.double), str(XSD.float), str(XSD.decimal), str(XSD.integer)}


@lru_cache(maxsize=1)
def compiled() -> tuple[ShapeCheck, ...] | None:
    """The integrity shapes as :class:`ShapeCheck` records, or None if one of them uses more of
    SHACL than targets by class, subject or node, predicate paths, ``sh:minCount``,
    ``sh:maxCount``, ``sh:datatype``, ``sh:class``, numeric value ranges and SPARQL selects on ``$this``, each with a
    message: pyshacl must judge such shapes (a bulk load then goes the ordinary way)."""
    g = integrity_shapes()
    out = []
    shapes = set(g.subjects(RDF.type, SH.NodeShape))
    targeted = {s for p in (SH.targetClass, SH.targetSubjectsOf, SH.targetObjectsOf, SH.targetNode)
                for s in g.subjects(p, None)}
    if targeted - shapes or set(g.subjects(RDF.type, SH.PropertyShape)) - set(g.objects(None, SH.property)):
        return None  # a shape with targets that is no node shape of the subset (a top-level property shape)
    for shape in sorted_terms(shapes):
        if set(g.predicates(shape)) - _NODE_KEYS or set(g.objects(shape, RDF.type)) != {SH.NodeShape}:
            return None
        properties = []
        for prop in g.objects(shape, SH.property):
            keys = set(g.predicates(prop))
            path, message = g.value(prop, SH.path), g.value(prop, SH.message)
            if keys - _PROPERTY_KEYS or not isinstance(path, URIRef) or message is None:
                return None
            min_count, max_count = (_count(g.value(prop, k), f"{k} of a property of {shape}")
                                    for k in (SH.minCount, SH.maxCount))
            datatype, cls = (g.value(prop, k) for k in (SH.datatype, SH["class"]))
            bounds = tuple((name, float(as_literal(g.value(prop, k), f"{k} of a property of {shape}")))
                           for k, name in BOUNDS.items() if g.value(prop, k) is not None)
            properties.append(PropertyCheck(to_oxigraph(path), str(message), min_count, max_count,
                                            to_oxigraph(datatype) if datatype is not None else None,
                                            to_oxigraph(cls) if cls is not None else None, bounds))
        selects = []
        for constraint in g.objects(shape, SH.sparql):
            select, message = g.value(constraint, SH.select), g.value(constraint, SH.message)
            if set(g.predicates(constraint)) - _SPARQL_KEYS or select is None or message is None:
                return None
            prefixes = "".join(f"PREFIX {g.value(d, SH.prefix)}: <{g.value(d, SH.namespace)}>\n"
                               for p in g.objects(constraint, SH.prefixes) for d in g.objects(p, SH.declare))
            text = prefixes + str(select).replace("$this", "?this")
            predicates = _predicates(text)
            if predicates is None:
                return None
            selects.append((text, str(message), predicates))
        classes, subjects_of, nodes = (frozenset(to_oxigraph(t) for t in g.objects(shape, k))
                                       for k in (SH.targetClass, SH.targetSubjectsOf, SH.targetNode))
        out.append(ShapeCheck(classes, subjects_of, nodes, tuple(properties), tuple(selects)))
    return tuple(out)


def _count(term: Node | None, what: str) -> int | None:
    """A property shape's ``sh:minCount`` or ``sh:maxCount``, None when it has none."""
    return None if term is None else int(as_literal(term, what))


def _predicates(text: str) -> frozenset[Any] | None:
    """The predicates a SPARQL select matches, read off its algebra; None if it matches a variable
    predicate, a negated path or another graph (it could then read anything)."""
    from rdflib.paths import AlternativePath, InvPath, MulPath, NegatedPath, SequencePath
    from rdflib.plugins.sparql import prepareQuery
    from rdflib.plugins.sparql.parserutils import CompValue

    found: set[Any] = set()

    def path(p: Any) -> bool:
        if isinstance(p, URIRef):
            found.add(to_oxigraph(p))
            return True
        if isinstance(p, AlternativePath | SequencePath):
            return all(path(q) for q in p.args)
        if isinstance(p, InvPath):
            return path(p.arg)
        if isinstance(p, MulPath):
            return path(p.path)
        return False  # a variable, a negated path

    def walk(node: Any) -> bool:
        if isinstance(node, CompValue):
            if node.name in ("ServiceGraphPattern", "Graph") or isinstance(node.get("p"), NegatedPath):
                return False
            if node.name == "BGP":
                return all(path(p) for _, p, _ in node["triples"])
            return all(walk(v) for v in node.values())
        if isinstance(node, list | tuple):
            return all(walk(v) for v in node)
        return True

    try:
        return frozenset(found) if walk(prepareQuery(text).algebra) else None
    except Exception:  # rdflib's parser raises bare Exceptions: such a select goes to pyshacl
        return None


def superclasses(cls: Any, direct: Callable[[Any], Iterable[Any]]) -> frozenset[Any]:
    """``cls`` and every class above it, ``direct(c)`` giving the classes ``c`` is a subclass of."""
    seen, todo = {cls}, [cls]
    while todo:
        for d in direct(todo.pop()):
            if d not in seen:
                seen.add(d)
                todo.append(d)
    return frozenset(seen)


def conforms_to_datatype(value: Any, datatype: Any) -> bool:
    """Whether ``value`` (a pyoxigraph term) is a well-formed literal of ``datatype`` (SHACL 4.1.2)."""
    if not isinstance(value, ox.Literal) or value.datatype != datatype:
        return False
    if datatype.value in _NUMERIC:
        try:
            (int if datatype.value == str(XSD.integer) else float)(value.value)
        except ValueError:
            return False
    return True


def check_facts(checks: Sequence[ShapeCheck], focus: Iterable[Any], objects: Callable[[Any, Any], Sequence[Any]],
                classes: Callable[[Any], frozenset[Any]]) -> list[str]:
    """The failures of ``focus`` nodes (pyoxigraph terms) against ``checks``' property shapes, each
    ``"node: message"`` as pyshacl's report gives them. ``objects(node, predicate)`` and
    ``classes(node)`` (every class, superclasses included) read the world as it would be."""
    failures = set()
    checks = [c for c in checks if c.properties]
    by_node = [c for c in checks if c.nodes or c.subjects_of]  # targets not by class
    by_classes: dict[frozenset[Any], list[ShapeCheck]] = {}
    for node in focus:
        mine = classes(node)
        shapes = by_classes.get(mine)
        if shapes is None:
            shapes = by_classes[mine] = [c for c in checks if c.classes & mine]
        if by_node:
            shapes = shapes + [c for c in by_node if all(c is not s for s in shapes) and (
                node in c.nodes or any(objects(node, p) for p in c.subjects_of))]
        for shape in shapes:
            for prop in shape.properties:
                values = objects(node, prop.path)
                if (prop.min_count is not None and len(values) < prop.min_count
                        or prop.max_count is not None and len(values) > prop.max_count
                        or prop.datatype is not None and not all(conforms_to_datatype(v, prop.datatype)
                                                                 for v in values)
                        or prop.cls is not None and not all(
                            not isinstance(v, ox.Literal) and prop.cls in classes(v) for v in values)
                        or not all(prop.in_bounds(v) for v in values)):
                    failures.add(f"{node.value}: {prop.message}")
    return sorted(failures)


def failures_of_selects(checks: Sequence[ShapeCheck], focus: set[Any],
                        triples: Callable[[Any], Iterable[Any]]) -> list[str]:
    """The failures of ``focus`` nodes against the shapes' SPARQL selects, each run on a scratch
    store of the statements with the predicates it matches (``triples(predicate)``): Oxigraph walks
    a path with both ends free from every node of the graph it is given, so a scratch store of the
    part-whole statements answers in a small fraction of the time the whole world would take."""
    failures: set[str] = set()
    for shape in checks:
        for text, message, predicates in shape.selects:
            scratch = ox.Store()
            for p in predicates:
                scratch.extend(ox.Quad(q.subject, q.predicate, q.object) for q in triples(p))
            rows = scratch.query(text)
            if not isinstance(rows, ox.QuerySolutions):
                raise InputError(f"integrity shapes: sh:select must be a SELECT query, got {text!r}")
            failures.update(f"{row['this'].value}: {message}" for row in rows if row["this"] in focus)
    return sorted(failures)


def _reader(engine: Any) -> tuple[Callable[[Any, Any], list[Any]], Callable[[Any], frozenset[Any]]]:
    """``objects(node, predicate)`` and ``classes(node)`` (superclasses included) over what
    pyshacl would be given: the ontology, the asserted and the inferred statements."""
    graphs = [to_oxigraph(g) for g in (GRAPH.ontology, GRAPH.asserted, GRAPH.inferred)]
    subclass, rdf_type = to_oxigraph(RDFS.subClassOf), to_oxigraph(RDF.type)
    supers: dict[Any, frozenset[Any]] = {}
    known: dict[Any, frozenset[Any]] = {}

    def objects(s: Any, p: Any) -> list[Any]:
        return list(dict.fromkeys(q.object for g in graphs for q in engine.quads_for_pattern(s, p, None, g)))

    def above(cls: Any) -> frozenset[Any]:
        found = supers.get(cls)
        if found is None:
            found = supers[cls] = superclasses(cls, lambda c: objects(c, subclass))
        return found

    def classes(node: Any) -> frozenset[Any]:
        # Once a node: a hub (the greenhouse, that every organ is part of) is slow to look up.
        found = known.get(node)
        if found is None:
            found = known[node] = frozenset().union(*(above(t) for t in objects(node, rdf_type)))
        return found

    return objects, classes


def _check_focus(engine: Any, checks: Sequence[ShapeCheck], focus: Sequence[Any],
                 supers: dict[Any, frozenset[Any]]) -> Report:
    """The ``focus`` nodes against the plain checks, judged on what :func:`extract` would give
    pyshacl: the nodes' asserted statements, the types (asserted and inferred) of what they point
    to, a node's own inferred types only while it has an asserted one (those of a deleted node are
    stale), the class hierarchy of the ontology and the world files. Each SPARQL select is asked,
    with ``?this`` bound to each focus node it targets, of that node's asserted statements and its
    part-whole ancestors' (the pending writes of a transaction included), as :func:`extract` has
    them."""
    asserted, inferred, ontology = (to_oxigraph(g) for g in (GRAPH.asserted, GRAPH.inferred, GRAPH.ontology))
    subclass, rdf_type = to_oxigraph(RDFS.subClassOf), to_oxigraph(RDF.type)

    def objects(s: Any, p: Any) -> list[Any]:
        return list(dict.fromkeys(q.object for q in engine.quads_for_pattern(s, p, None, asserted)))

    def in_graphs(s: Any, p: Any, graphs: Sequence[Any]) -> list[Any]:
        return [q.object for g in graphs for q in engine.quads_for_pattern(s, p, None, g)]

    pointed = {q.object for n in focus for q in engine.quads_for_pattern(n, None, None, asserted)
               if isinstance(q.object, ox.NamedNode)}
    known: dict[Any, frozenset[Any]] = {}

    def above(cls: Any) -> frozenset[Any]:
        found = supers.get(cls)
        if found is None:
            found = supers[cls] = superclasses(cls, lambda c: in_graphs(c, subclass, (ontology, asserted)))
        return found

    def classes(node: Any) -> frozenset[Any]:
        found = known.get(node)
        if found is None:
            own = in_graphs(node, rdf_type, (asserted,))
            types = own + in_graphs(node, rdf_type, (ontology,))
            if own or node in pointed:
                types += in_graphs(node, rdf_type, (inferred,))
            found = known[node] = frozenset().union(*(above(t) for t in types))
        return found

    failures = check_facts(checks, focus, objects, classes)
    part_of, has_part = to_oxigraph(AGK.partOf), to_oxigraph(AGK.hasPart)
    around: dict[Any, list[Any]] = {}
    for shape in checks:
        for text, message, _ in shape.selects:
            for node in focus:
                if not (node in shape.nodes or classes(node) & shape.classes
                        or any(objects(node, p) for p in shape.subjects_of)):
                    continue
                # What extract() gives pyshacl of the node's surroundings: its part-whole ancestry
                # (a scratch store of it: Oxigraph walks a path over the whole graph it is given).
                scratch, todo, seen = ox.Store(), [node], set()
                while todo:
                    here = todo.pop()
                    if here in seen:
                        continue
                    seen.add(here)
                    found = around.get(here)
                    if found is None:  # each node's once a check: the greenhouse is slow to look up
                        found = around[here] = [*engine.quads_for_pattern(here, None, None, asserted),
                                                *engine.quads_for_pattern(None, has_part, here, asserted)]
                    for q in found:
                        scratch.add(ox.Quad(q.subject, q.predicate, q.object))
                        if q.predicate == part_of:
                            todo.append(q.object)
                        elif q.predicate == has_part and q.object == here:
                            todo.append(q.subject)
                rows = scratch.query(text, substitutions={ox.Variable("this"): node})
                if not isinstance(rows, ox.QuerySolutions):
                    raise InputError(f"integrity shapes: sh:select must be a SELECT query, got {text!r}")
                if any(True for _ in rows):
                    failures.append(f"{node.value}: {message}")
    return Report(not failures, tuple(sorted(set(failures))))


def _check_whole(engine: Any, checks: Sequence[ShapeCheck]) -> Report:
    """The whole world against the plain checks: the data graph pyshacl would be given (ontology,
    asserted and inferred statements), every node in it a candidate focus node."""
    graphs = [to_oxigraph(g) for g in (GRAPH.ontology, GRAPH.asserted, GRAPH.inferred)]
    objects, classes = _reader(engine)
    focus = {q.subject for g in graphs for q in engine.quads_for_pattern(None, None, None, g)}
    failures = check_facts(checks, focus, objects, classes)
    failures += failures_of_selects(checks, focus, lambda p: (
        q for g in graphs[:2] for q in engine.quads_for_pattern(None, p, None, g)))
    return Report(not failures, tuple(sorted(set(failures))))
