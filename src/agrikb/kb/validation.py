"""The validator seam: SHACL checks of one focus node against one shape, reported in words.

pyshacl is the validator. A check names its focus node and its shape, so the cost is that of the
nodes a decision touches, not of the whole greenhouse. The shape is aimed at the focus node with a
``sh:targetNode`` added for the duration of the check, so the shapes graph given must declare no
targets of its own. (pyshacl's ``use_shapes`` and ``focus_nodes`` options are not used for this:
measured with pyshacl 0.40, the first leaves shapes reached through ``sh:node`` unloaded and the
second also filters the value nodes of nested shapes, and both then report a false conformance.)
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

from pyshacl import validate
from rdflib import RDF, BNode, Graph, Literal, URIRef
from rdflib.collection import Collection
from rdflib.namespace import SH
from rdflib.term import Identifier, Node

from ..errors import AgrikbError, InputError
from .namespace import AGK
from .terms import Triple
from .topology import closure


@dataclass(frozen=True)
class Report:
    """Whether the focus node conforms, and each failed condition in words."""

    conforms: bool
    failures: tuple[str, ...] = field(default=())

    def __bool__(self) -> bool:
        return self.conforms


def _validate(data: Graph, shapes: Graph, focus: Sequence[Identifier] | None = None) -> tuple[bool, Graph]:
    try:
        conforms, results, _ = validate(data, shacl_graph=shapes, inference="none",
                                        focus_nodes=list(focus) if focus is not None else None)
    except AgrikbError:
        raise
    except Exception as e:  # pyshacl raises its own and rdflib's errors for malformed shapes
        raise InputError(f"shapes: cannot validate with them: {type(e).__name__}: {e}") from None
    return conforms, results


def _messages(results: Graph, shapes: Graph) -> list[str]:
    """The messages a person can read: those the shapes (or their SPARQL constraints) wrote
    themselves, else pyshacl's own."""
    own: list[str] = []
    generic: list[str] = []
    for result in results.subjects(RDF.type, SH.ValidationResult):
        source = results.value(result, SH.sourceShape)
        constraint = results.value(result, SH.sourceConstraint)  # a SPARQL constraint with its message
        mine = any(n is not None and (n, SH.message, None) in shapes for n in (source, constraint))
        for m in results.objects(result, SH.resultMessage):
            bucket = own if mine else generic
            if str(m) not in bucket:
                bucket.append(str(m))
    return sorted(own) or sorted(generic) or ["the shape does not hold"]


def check(data: Graph, shapes: Graph, focus: Node, shape: URIRef) -> Report:
    """Validate the ``focus`` node of ``data`` against ``shape`` of ``shapes``."""
    aim = (shape, SH.targetNode, focus)
    added = aim not in shapes
    shapes.add(aim)
    try:
        conforms, results = _validate(data, shapes)
    finally:
        if added:
            shapes.remove(aim)
    if conforms:
        return Report(True)
    return Report(False, tuple(_messages(results, shapes)))


def check_targets(data: Graph, shapes: Graph, focus: Sequence[Identifier] | None = None) -> Report:
    """Validate ``data`` against the targets the ``shapes`` declare (integrity shapes), only for
    the ``focus`` nodes when given (an empty list checks nothing); each failure names its node. The
    shapes must not nest shapes (``sh:node``, ``sh:qualifiedValueShape``, logical constraints) when
    ``focus`` is given."""
    if focus is not None and not focus:
        return Report(True)
    conforms, results = _validate(data, shapes, focus)
    if conforms:
        return Report(True)
    lines = []
    # Only the report's own results: nested shapes' results hang under sh:detail and name other nodes.
    for report in results.subjects(RDF.type, SH.ValidationReport):
        for result in results.objects(report, SH.result):
            node = results.value(result, SH.focusNode)
            for m in results.objects(result, SH.resultMessage):
                line = f"{node}: {m}"
                if line not in lines:
                    lines.append(line)
    return Report(False, tuple(sorted(lines)))


Lookup = Callable[[Node | None, Node | None, Node | None], Iterable[Triple]]
_NESTED = (SH.node, SH.qualifiedValueShape, SH["not"])
_LISTS = (SH["and"], SH["or"], SH.xone)


class _Unbounded(Exception):
    """A shape reaches data no path walk can bound (SHACL-SPARQL): validate on the whole graph."""


def focus_extract(lookup: Lookup, shapes: Graph, shape: URIRef, focus: Node) -> Graph | None:
    """Everything validating ``focus`` against ``shape`` can look at: the types of the nodes reached,
    and the triples along the shape's paths, followed from the focus node through nested shapes
    (``sh:property``, ``sh:node``, ``sh:qualifiedValueShape``, ``sh:and``/``or``/``xone``/``not``).
    ``lookup(s, p, o)`` gives the world's triples for a pattern. The extract is what the decision
    touches, not the greenhouse, so a check costs the same for 10 plants or 10,000. A SHACL-SPARQL
    constraint is followed along the paths its ``agk:reads`` declares; None when one declares none
    (the whole graph must be validated then)."""
    out = Graph()
    seen: set[tuple[Node, Node, bool]] = set()
    try:
        _visit(lookup, shapes, shape, {focus}, out, seen)
    except _Unbounded:
        return None
    return out


def _visit(lookup: Lookup, shapes: Graph, shape: Node, nodes: set[Node], out: Graph,
           seen: set[tuple[Node, Node, bool]], values: bool = False) -> None:
    """Collect what ``shape`` looks at on ``nodes``; for a property shape, ``values`` says whether
    ``nodes`` are its value nodes already (reached through ``sh:property``) or its focus nodes."""
    path = shapes.value(shape, SH.path)
    if path is not None and not values:
        reached: set[Node] = set()
        for n in nodes:
            reached |= _walk(lookup, shapes, path, n, out)
        _visit(lookup, shapes, shape, reached, out, seen, values=True)
        return
    todo = {n for n in nodes if (shape, n, values) not in seen}
    if not todo:
        return
    seen.update((shape, n, values) for n in todo)
    for constraint in shapes.objects(shape, SH.sparql):
        _read_along(lookup, shapes, constraint, todo, out)
    for n in todo:
        if not isinstance(n, Literal):
            for t in lookup(n, RDF.type, None):
                out.add(t)
    for p in _NESTED:
        for inner in shapes.objects(shape, p):
            _visit(lookup, shapes, inner, todo, out, seen)
    for p in _LISTS:
        for lst in shapes.objects(shape, p):
            for inner in Collection(shapes, lst):
                _visit(lookup, shapes, inner, todo, out, seen)
    for prop in shapes.objects(shape, SH.property):
        _visit(lookup, shapes, prop, todo, out, seen)


def _read_along(lookup: Lookup, shapes: Graph, constraint: Node, nodes: set[Node], out: Graph) -> None:
    """What a SHACL-SPARQL ``constraint`` reads of ``nodes``: the triples along each SHACL path its
    ``agk:reads`` declares (walked from the focus node), along those of each ``agk:readsFrom`` (walked
    from every instance of its ``agk:instancesOf`` class), and the types of every node they reach. A
    constraint that declares neither could read anything: :class:`_Unbounded`."""
    paths = list(shapes.objects(constraint, AGK.reads))
    elsewhere = list(shapes.objects(constraint, AGK.readsFrom))
    if not paths and not elsewhere:
        raise _Unbounded
    walked = Graph()
    for n in nodes:
        for path in paths:
            _walk(lookup, shapes, path, n, walked)
    for origin in elsewhere:  # paths walked from every instance of a class, wherever the focus is
        cls = shapes.value(origin, AGK.instancesOf)
        if cls is None:
            raise _Unbounded
        for start, _, _ in lookup(None, RDF.type, cls):
            walked.add((start, RDF.type, cls))
            for path in shapes.objects(origin, AGK.reads):
                _walk(lookup, shapes, path, start, walked)
    for t in walked:
        out.add(t)
    for node in {x for s, _, o in walked for x in (s, o) if not isinstance(x, Literal)}:
        for t in lookup(node, RDF.type, None):
            out.add(t)


def _walk(lookup: Lookup, shapes: Graph, path: Node | None, node: Node, out: Graph) -> set[Node]:
    """The value nodes of ``path`` from ``node``, adding the triples walked to ``out``."""
    if path is None or isinstance(node, Literal):
        return set()
    if isinstance(path, URIRef):
        return _step(lookup(node, path, None), out, 2)
    inverse = shapes.value(path, SH.inversePath)
    if isinstance(inverse, URIRef):
        return _step(lookup(None, inverse, node), out, 0)
    alternatives = shapes.value(path, SH.alternativePath)
    if alternatives is not None:
        found = set()
        for p in Collection(shapes, alternatives):
            found |= _walk(lookup, shapes, p, node, out)
        return found
    for kind in (SH.zeroOrMorePath, SH.oneOrMorePath, SH.zeroOrOnePath):
        inner = shapes.value(path, kind)
        if inner is not None:
            reached: set[Node] = {node} if kind != SH.oneOrMorePath else set()
            frontier = {node}
            while frontier:
                nxt: set[Node] = set()
                for n in frontier:
                    nxt |= _walk(lookup, shapes, inner, n, out)
                nxt -= reached
                reached |= nxt
                frontier = nxt if kind != SH.zeroOrOnePath else set()
            return reached
    if isinstance(path, BNode) and (path, RDF.first, None) in shapes:  # a sequence path
        current = {node}
        for p in Collection(shapes, path):
            current = {v for n in current for v in _walk(lookup, shapes, p, n, out)}
        return current
    raise _Unbounded


def _step(triples: Iterable[tuple[Node, Node, Node]], out: Graph, end: int) -> set[Node]:
    """The ``end`` (0: subject, 2: object) of each triple, adding the triples to ``out``."""
    found = set()
    for t in triples:
        out.add(t)
        found.add(t[end])
    return found


def reachable_shapes(shapes: Graph, shape: URIRef) -> Graph:
    """The part of ``shapes`` that validating against ``shape`` can use: the statements about it and
    about every node reached from it (nested shapes, paths, lists, prefixes)."""
    out = Graph()
    start: list[Node] = [shape]
    for node in closure(start, lambda n: [o for o in shapes.objects(n) if not isinstance(o, Literal)]):
        for t in shapes.triples((node, None, None)):
            out.add(t)
    return out
