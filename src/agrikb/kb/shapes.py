"""Skill conditions as plain checks: SHACL node shapes compiled to walks over an Oxigraph store's
indexes, judging one focus node as pyshacl judges it on :func:`agrikb.kb.validation.focus_extract`.

:func:`compile_shape` turns a shape of a skill library (a precondition, a postcondition, a task
state, and every shape it reaches) into a :class:`Shape`, or gives None for a shape that uses SHACL
outside the subset below; pyshacl judges those. :meth:`Shape.check` then reads the asserted and
inferred statements of the store through :class:`Reader` and gives the :class:`Report` pyshacl's
would give through :func:`agrikb.kb.validation.check`: the same conformance and, for a failure, the
same messages (each failed shape's ``sh:message``, nested results under ``sh:node`` included). A
failure no shape has a message for gets None: pyshacl's own wording is then pyshacl's to give.

The subset (SHACL 1.0, https://www.w3.org/TR/shacl/):

* node shapes without targets, severities or deactivation (section 2.1); property shapes (2.3)
  with any SHACL path of section 2.3.1 (predicate, inverse of a predicate, sequence, alternative,
  zero-or-more, one-or-more, zero-or-one);
* value type: ``sh:class``, ``sh:datatype`` (4.1); cardinality: ``sh:minCount``, ``sh:maxCount``
  (4.2); value range: ``sh:minInclusive``, ``sh:minExclusive``, ``sh:maxInclusive``,
  ``sh:maxExclusive`` on numbers (4.3); ``sh:hasValue`` (4.8.2);
* logical: ``sh:not``, ``sh:and``, ``sh:or`` (4.6); shape-based: ``sh:node``,
  ``sh:qualifiedValueShape`` with ``sh:qualifiedMinCount`` / ``sh:qualifiedMaxCount``, not disjoint
  (4.7);
* SHACL-SPARQL constraints (5) on node shapes whose ``agk:reads`` / ``agk:readsFrom`` declare what
  they read: the select is asked, ``$this`` bound to the focus node, of a scratch store of the
  statements along those paths and the types of the nodes they reach, as the extract has them.

A class is judged on the types stated and inferred (the closure holds every superclass); a
recursive shape is outside the subset.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import pyoxigraph as ox
from rdflib import RDF, Graph, Literal, URIRef
from rdflib.collection import Collection
from rdflib.namespace import SH
from rdflib.term import Node

from ..errors import InputError
from .integrity import BOUNDS, conforms_to_datatype, in_bounds
from .namespace import AGK, GRAPH
from .terms import as_literal, from_oxigraph, to_oxigraph
from .validation import Report

# ---------------------------------------------------------------------------------------- reading

class Reader(Protocol):
    """What a compiled shape reads of the world, in pyoxigraph terms."""

    def objects(self, subject: Any, predicate: Any) -> list[Any]:
        """The objects of ``subject predicate ?o`` (each once)."""
        ...

    def subjects(self, predicate: Any, obj: Any) -> list[Any]:
        """The subjects of ``?s predicate obj`` (each once)."""
        ...

    def has_type(self, node: Any, cls: Any) -> bool:
        """Whether ``node rdf:type cls`` is stated or inferred."""
        ...


class StoreReader:
    """A :class:`Reader` of the asserted and inferred graphs of a pyoxigraph store."""

    def __init__(self, engine: ox.Store) -> None:
        self.engine = engine
        self.graphs = tuple(to_oxigraph(g) for g in (GRAPH.asserted, GRAPH.inferred))

    def objects(self, subject: Any, predicate: Any) -> list[Any]:
        return list(dict.fromkeys(q.object for g in self.graphs
                                  for q in self.engine.quads_for_pattern(subject, predicate, None, g)))

    def subjects(self, predicate: Any, obj: Any) -> list[Any]:
        return list(dict.fromkeys(q.subject for g in self.graphs
                                  for q in self.engine.quads_for_pattern(None, predicate, obj, g)))

    def has_type(self, node: Any, cls: Any) -> bool:
        return any(True for g in self.graphs for _ in self.engine.quads_for_pattern(node, _TYPE, cls, g))


_TYPE = to_oxigraph(RDF.type)
Record = Callable[[Any, Any, Any], None]  #: told each statement a walk crosses: subject, predicate, object


# ------------------------------------------------------------------------------------------ paths

@dataclass(frozen=True)
class Path:
    """A SHACL path (SHACL 2.3.1): ``kind`` is one of :data:`PATH_KINDS`, ``predicate`` the IRI of a
    predicate (or an inverse) path, ``parts`` the paths a composite one is made of."""

    kind: str
    predicate: Any = None
    parts: tuple[Path, ...] = ()

    def values(self, reader: Reader, node: Any, record: Record | None = None) -> set[Any]:
        """The value nodes of the path from ``node``."""
        if isinstance(node, ox.Literal):
            return set()
        if self.kind == "predicate":
            found = reader.objects(node, self.predicate)
            if record is not None:
                for o in found:
                    record(node, self.predicate, o)
            return set(found)
        if self.kind == "inverse":
            found = reader.subjects(self.predicate, node)
            if record is not None:
                for s in found:
                    record(s, self.predicate, node)
            return set(found)
        if self.kind == "alternative":
            return set().union(*(p.values(reader, node, record) for p in self.parts))
        if self.kind == "sequence":
            current = {node}
            for p in self.parts:
                current = {v for n in current for v in p.values(reader, n, record)}
            return current
        inner = self.parts[0]  # zero-or-more, one-or-more, zero-or-one
        reached: set[Any] = set() if self.kind == "oneOrMore" else {node}
        frontier = {node}
        while frontier:
            step = {v for n in frontier for v in inner.values(reader, n, record)} - reached
            reached |= step
            frontier = step if self.kind != "zeroOrOne" else set()
        return reached


PATH_KINDS = ("predicate", "inverse", "alternative", "sequence", "zeroOrMore", "oneOrMore", "zeroOrOne")
_REPEATS = {SH.zeroOrMorePath: "zeroOrMore", SH.oneOrMorePath: "oneOrMore", SH.zeroOrOnePath: "zeroOrOne"}


class _Outside(Exception):
    """The shape uses SHACL outside the compiled subset."""


def _path(g: Graph, path: Node | None) -> Path:
    if isinstance(path, URIRef):
        return Path("predicate", to_oxigraph(path))
    if path is None or isinstance(path, Literal):
        raise _Outside
    keys = set(g.predicates(path))
    if keys == {SH.inversePath}:
        inner = g.value(path, SH.inversePath)
        if not isinstance(inner, URIRef):
            raise _Outside  # the inverse of a composite path
        return Path("inverse", to_oxigraph(inner))
    alternatives = g.value(path, SH.alternativePath)
    if keys == {SH.alternativePath} and alternatives is not None:
        return Path("alternative", parts=tuple(_path(g, p) for p in Collection(g, alternatives)))
    for kind, name in _REPEATS.items():
        if keys == {kind}:
            return Path(name, parts=(_path(g, g.value(path, kind)),))
    if keys <= {RDF.first, RDF.rest} and RDF.first in keys:
        return Path("sequence", parts=tuple(_path(g, p) for p in Collection(g, path)))
    raise _Outside


# ----------------------------------------------------------------------------------------- shapes

@dataclass(frozen=True)
class Result:
    """One validation result: ``messages`` are the failed shape's own (empty: it has none, and
    pyshacl would word it), ``details`` the results of a shape it reached through ``sh:node``."""

    messages: tuple[str, ...]
    details: tuple[Result, ...] = ()


@dataclass(frozen=True)
class SparqlConstraint:
    """A SHACL-SPARQL constraint (SHACL 5.1): the select (``$this`` as ``?this``), its messages,
    and what it reads: paths from the focus node, and paths from every instance of a class."""

    select: str
    messages: tuple[str, ...]
    reads: tuple[Path, ...]
    reads_from: tuple[tuple[Any, tuple[Path, ...]], ...]

    def solutions(self, reader: Reader, focus: Any) -> list[dict[str, Any]]:
        scratch: set[tuple[Any, Any, Any]] = set()

        def record(s: Any, p: Any, o: Any) -> None:
            scratch.add((s, p, o))

        for path in self.reads:
            path.values(reader, focus, record)
        for cls, paths in self.reads_from:
            for start in reader.subjects(_TYPE, cls):
                record(start, _TYPE, cls)
                for path in paths:
                    path.values(reader, start, record)
        nodes = {focus} | {x for s, _, o in scratch for x in (s, o) if not isinstance(x, ox.Literal)}
        for n in nodes:
            for t in reader.objects(n, _TYPE):
                scratch.add((n, _TYPE, t))
        store = ox.Store()
        store.extend(ox.Quad(s, p, o) for s, p, o in scratch)
        rows = store.query(self.select, substitutions={ox.Variable("this"): focus})
        if not isinstance(rows, ox.QuerySolutions):
            raise InputError(f"shapes: sh:select must be a SELECT query, got {self.select!r}")
        names = [v.value for v in rows.variables]
        return [{n: row[n] for n in names if row[n] is not None} for row in rows]


def _format(message: str, bound: dict[str, Any]) -> str:
    """A SPARQL constraint's message with ``{?var}`` / ``{$var}`` replaced by the solution's values,
    written as rdflib writes a term."""
    for var, value in bound.items():
        message = re.sub(r"\{[?$]" + re.escape(var) + r"\}", str(from_oxigraph(value)).replace("\\", "\\\\"), message)
    return message


@dataclass
class Shape:
    """A node or property shape, compiled: its constraints, applied to a focus node (a node shape)
    or to each value node of its path (a property shape)."""

    messages: tuple[str, ...] = ()
    path: Path | None = None
    classes: tuple[Any, ...] = ()
    datatype: Any = None
    bounds: tuple[tuple[str, float], ...] = ()
    has_value: tuple[Any, ...] = ()
    min_count: int | None = None
    max_count: int | None = None
    nodes: list[Shape] = field(default_factory=list)  #: ``sh:node``
    nots: list[Shape] = field(default_factory=list)
    ands: list[list[Shape]] = field(default_factory=list)
    ors: list[list[Shape]] = field(default_factory=list)
    qualified: list[tuple[Shape, int | None, int | None]] = field(default_factory=list)
    properties: list[Shape] = field(default_factory=list)
    sparql: list[SparqlConstraint] = field(default_factory=list)

    def results(self, reader: Reader, focus: Any) -> list[Result]:
        """The validation results of ``focus`` against this shape (none: it conforms)."""
        if self.path is None:
            return self._on_value(reader, focus, focus)
        values = self.path.values(reader, focus)
        out = []
        if self.min_count is not None and len(values) < self.min_count:
            out.append(Result(self.messages))
        if self.max_count is not None and len(values) > self.max_count:
            out.append(Result(self.messages))
        for has in self.has_value:
            if has not in values:
                out.append(Result(self.messages))
        for shape, low, high in self.qualified:
            n = sum(1 for v in values if shape.conforms(reader, v))
            if low is not None and n < low or high is not None and n > high:
                out.append(Result(self.messages))
        for v in values:
            out += self._on_value(reader, focus, v)
        return out

    def conforms(self, reader: Reader, focus: Any) -> bool:
        """Whether ``focus`` conforms (no result at all)."""
        return not self.results(reader, focus)

    def _on_value(self, reader: Reader, focus: Any, value: Any) -> list[Result]:
        """The results of the constraints on one value node (for a node shape: the focus node)."""
        out = []
        fail = Result(self.messages)
        literal = isinstance(value, ox.Literal)
        for cls in self.classes:
            if literal or not reader.has_type(value, cls):
                out.append(fail)
        if self.datatype is not None and not conforms_to_datatype(value, self.datatype):
            out.append(fail)
        if self.bounds and not in_bounds(value, self.bounds):
            out.append(fail)
        if self.path is None:
            out += [fail for has in self.has_value if value != has]
        for inner in self.nodes:
            found = inner.results(reader, value)
            if found:
                out.append(Result(self.messages, tuple(found)))
        out += [fail for inner in self.nots if inner.conforms(reader, value)]
        out += [fail for shapes in self.ands if not all(s.conforms(reader, value) for s in shapes)]
        out += [fail for shapes in self.ors if not any(s.conforms(reader, value) for s in shapes)]
        for properties in self.properties:
            out += properties.results(reader, value)
        for constraint in self.sparql:
            for bound in constraint.solutions(reader, value):
                bound = {"this": value, "value": value, **bound}
                out.append(Result(tuple(_format(m, bound) for m in constraint.messages)
                                  + tuple(_format(m, bound) for m in self.messages)))
        return out

    def check(self, reader: Reader, focus: Any) -> Report | None:
        """``focus`` against this shape, as :func:`agrikb.kb.validation.check` reports it; None for a
        failure whose every result lacks a message of its own (pyshacl words those)."""
        found = self.results(reader, focus)
        if not found:
            return Report(True)
        own: set[str] = set()
        todo = list(found)
        while todo:
            r = todo.pop()
            own.update(r.messages)
            todo += r.details
        return Report(False, tuple(sorted(own))) if own else None


_LABELS = {SH.name, SH.description, SH.message}
_NODE_KEYS = {SH["class"], SH.datatype, SH.node, SH["not"], SH["and"], SH["or"], SH.property, SH.hasValue,
              SH.sparql, *BOUNDS, *_LABELS}
_PROPERTY_KEYS = (_NODE_KEYS - {SH.sparql}) | {SH.path, SH.minCount, SH.maxCount, SH.qualifiedValueShape,
                                                 SH.qualifiedMinCount, SH.qualifiedMaxCount}
_SPARQL_KEYS = {SH.select, SH.message, SH.prefixes}


def compile_shape(shapes: Graph, shape: URIRef) -> Shape | None:
    """``shape`` of ``shapes`` (and every shape it reaches) compiled, or None if one of them uses
    SHACL outside the subset this module evaluates (its docstring lists it)."""
    try:
        return _compile(shapes, shape, ())
    except (_Outside, ValueError, TypeError, InputError):  # a bound or count that is no number, say
        return None


def _int(g: Graph, node: Node, key: URIRef) -> int | None:
    value = g.value(node, key)
    return None if value is None else int(as_literal(value, f"{key} of {node}"))


def _compile(g: Graph, node: Node, above: tuple[Node, ...]) -> Shape:
    if node in above or isinstance(node, Literal):
        raise _Outside  # recursion: SHACL leaves its meaning open (3.4.1)
    within = (*above, node)
    keys = _shacl_keys(g, node)
    is_property = SH.path in keys
    if keys - (_PROPERTY_KEYS if is_property else _NODE_KEYS):
        raise _Outside
    if set(g.objects(node, RDF.type)) - {SH.NodeShape, SH.PropertyShape}:
        raise _Outside
    if any(not isinstance(m, Literal) for m in g.objects(node, SH.message)):
        raise _Outside

    def inner(key: URIRef) -> list[Shape]:
        return [_compile(g, s, within) for s in g.objects(node, key)]

    def lists(key: URIRef) -> list[list[Shape]]:
        return [[_compile(g, s, within) for s in Collection(g, lst)] for lst in g.objects(node, key)]

    datatypes = list(g.objects(node, SH.datatype))
    if len(datatypes) > 1:
        raise _Outside
    bounds = tuple((name, float(as_literal(g.value(node, k), f"{k} of {node}")))
                   for k, name in BOUNDS.items() if g.value(node, k) is not None)
    qualified = []
    for q in g.objects(node, SH.qualifiedValueShape):
        qualified.append((_compile(g, q, within), _int(g, node, SH.qualifiedMinCount),
                          _int(g, node, SH.qualifiedMaxCount)))
    if len(qualified) > 1:
        raise _Outside  # the counts would be whose?
    sparql = [_sparql(g, c) for c in g.objects(node, SH.sparql)]
    return Shape(messages=tuple(sorted(str(m) for m in g.objects(node, SH.message))),
                 path=_path(g, g.value(node, SH.path)) if is_property else None,
                 classes=tuple(to_oxigraph(c) for c in g.objects(node, SH["class"])),
                 datatype=to_oxigraph(datatypes[0]) if datatypes else None, bounds=bounds,
                 has_value=tuple(to_oxigraph(v) for v in g.objects(node, SH.hasValue)),
                 min_count=_int(g, node, SH.minCount), max_count=_int(g, node, SH.maxCount),
                 nodes=inner(SH.node), nots=inner(SH["not"]), ands=lists(SH["and"]), ors=lists(SH["or"]),
                 qualified=qualified, properties=inner(SH.property), sparql=sparql)


def _shacl_keys(g: Graph, node: Node) -> set[Node]:
    """The predicates of ``node`` in SHACL's namespace: a validator ignores the others (an
    annotation of agrikb's own, such as a planning predicate)."""
    return {k for k in g.predicates(node) if str(k).startswith(str(SH))}


def _sparql(g: Graph, constraint: Node) -> SparqlConstraint:
    if _shacl_keys(g, constraint) - _SPARQL_KEYS:
        raise _Outside
    select = g.value(constraint, SH.select)
    reads = tuple(_path(g, p) for p in g.objects(constraint, AGK.reads))
    reads_from = []
    for origin in g.objects(constraint, AGK.readsFrom):
        cls = g.value(origin, AGK.instancesOf)
        if cls is None:
            raise _Outside
        reads_from.append((to_oxigraph(cls), tuple(_path(g, p) for p in g.objects(origin, AGK.reads))))
    if select is None or not reads and not reads_from:
        raise _Outside  # it could read anything: pyshacl is given the whole world
    prefixes = "".join(f"PREFIX {g.value(d, SH.prefix)}: <{g.value(d, SH.namespace)}>\n"
                       for p in g.objects(constraint, SH.prefixes) for d in g.objects(p, SH.declare))
    return SparqlConstraint(prefixes + str(select).replace("$this", "?this"),
                            tuple(sorted(str(m) for m in g.objects(constraint, SH.message))), reads,
                            tuple(reads_from))


__all__ = ["PATH_KINDS", "Path", "Reader", "Result", "Shape", "SparqlConstraint", "StoreReader", "compile_shape"]
