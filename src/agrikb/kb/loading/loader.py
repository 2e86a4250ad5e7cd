"""Reading world files into a world model, checked before anything is written.

A world file is Turtle (or TriG) in the agrikb vocabulary: objects typed with ontology classes (a
file may add its own classes as subclasses of them), ``agk:partOf`` / ``agk:hasPart``,
``agk:connects`` / ``agk:attachedTo``, and reified ``agk:TopographicRelation`` and
``agk:PhysicalRelation`` nodes. Relations and connections that come without provenance are given
a nominal value attributed to the file. A TriG file saved by :meth:`WorldModel.save` is read back
graph by graph.

Everything is checked first (syntax with line numbers, unknown terms, vectors, dangling relations,
part-whole cycles, duplicate names); only then is it written, in one transaction.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from decimal import Decimal
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from rdflib import OWL, RDF, RDFS, XSD, Dataset, Graph, Literal, URIRef
from rdflib.namespace import PROV, SH, SKOS
from rdflib.term import Node

from ...errors import InputError, IntegrityError, UnknownTermError
from ..namespace import AGK, GRAPH, ID
from ..provenance import Nominal
from ..rendering import plain_iri
from ..store import Triple

if TYPE_CHECKING:
    from ..world import WorldModel

FORMATS = {".ttl": "turtle", ".turtle": "turtle", ".trig": "trig", ".nt": "nt", ".nq": "nquads",
           ".jsonld": "json-ld", ".rdf": "xml", ".owl": "xml"}
QUAD_FORMATS = {"trig", "nquads"}
# Vocabularies whose classes a world file may use without defining them.
FOREIGN_OK = (str(RDF), str(RDFS), str(OWL), str(SH), str(PROV), str(SKOS), str(XSD))


def _line_of(error: Exception) -> int | None:
    text, pos = getattr(error, "_str", None), getattr(error, "_i", None)
    if text is None or pos is None:
        return getattr(error, "lines", None)
    if isinstance(text, bytes):
        text = text.decode("utf-8", "replace")
    return text[:pos].count("\n") + 1


def parse(label: str, text: str, fmt: str) -> Dataset:
    """Parse ``text`` into a dataset; a syntax error becomes one :class:`InputError` with the line."""
    ds = Dataset()
    try:
        if fmt in QUAD_FORMATS:
            ds.parse(data=text, format=fmt)
        else:
            ds.default_graph.parse(data=text, format=fmt)
    except Exception as e:  # rdflib's parsers raise many types; each becomes one message
        line = _line_of(e)
        why = getattr(e, "_why", None) or str(e).strip().splitlines()[0]
        where = f"{label}, line {line}" if line else label
        raise InputError(f"{where}: malformed {fmt}: {why}") from None
    return ds


def read(source: str | Path, data: str | None, fmt: str | None) -> tuple[str, str, str]:
    """The label, text and format of a world file or of inline ``data``."""
    label = Path(source).name if data is None else str(source)
    if data is None:
        path = Path(source)
        if not path.is_file():
            raise InputError(f"{source}: no such file")
        try:
            data = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise InputError(f"{source}: cannot read: {e}") from None
        fmt = fmt or FORMATS.get(path.suffix.lower())
        if fmt is None:
            raise InputError(f"{source}: unknown file type {path.suffix!r}; expected one of "
                             f"{', '.join(sorted(FORMATS))}")
    return label, data, fmt or "turtle"


def load_into(world: WorldModel, source: str | Path, *, data: str | None = None,
              fmt: str | None = None, bulk: bool | None = None) -> None:
    """Check a world file and add it to ``world``; on any error ``world`` is left as it was.

    A large file goes through :mod:`agrikb.bulk` where it applies (``bulk``: True or False to
    choose, None for files of at least :data:`agrikb.bulk.BULK_BYTES`); the world is the same.
    """
    from . import bulk as bulk_loader

    label, text, fmt = read(source, data, fmt)
    if bulk is None:
        bulk = len(text) >= bulk_loader.BULK_BYTES
    if bulk and bulk_loader.applies(world, fmt) and bulk_loader.load(world, label, text, fmt):
        return
    ds = parse(label, text, fmt)
    for graph in ds.graphs():
        _check_iris(label, graph)
    named = {c.identifier for c in ds.graphs() if len(c)}
    saved = {GRAPH.asserted, GRAPH.provenance, GRAPH.inferred} & named
    if saved:
        _load_saved(world, label, ds)
        return
    g = Graph()
    for s, p, o, _ in ds.quads((None, None, None, None)):
        g.add((s, p, o))
    # Blank nodes (RDF lists, anonymous actions) become IRIs, so that every store can share them.
    _load_world_graph(world, label, g.skolemize(authority=str(ID), basepath=".well-known/genid/"))


def _check_iris(label: str, g: Graph) -> None:
    for triple in g:
        for term in triple:
            if isinstance(term, Literal) and term.datatype is not None:
                term = term.datatype
            if isinstance(term, URIRef) and not plain_iri(term):
                raise InputError(f"{label}: malformed IRI <{term}> (spaces and <>\"{{}}|^`\\ are not allowed)")


def _known_terms(world: WorldModel) -> set[Node]:
    return set(world.graph(GRAPH.ontology).subjects())


def _check_terms(world: WorldModel, label: str, g: Graph) -> None:
    known = _known_terms(world) | set(g.subjects())
    ns = str(AGK._NS)
    for triple in g:
        for term in triple:
            if isinstance(term, URIRef) and str(term).startswith(ns) and term not in known:
                raise UnknownTermError(f"{label}: unknown term agk:{str(term)[len(ns):]}")


def _load_saved(world: WorldModel, label: str, ds: Dataset) -> None:
    from ..world import ASSERTED, INFERRED, PROVENANCE

    parts = {n: ds.graph(n) for n in (ASSERTED, INFERRED, PROVENANCE)}
    for g in parts.values():
        _check_terms(world, label, g)
    names = [str(n) for n in parts[ASSERTED].objects(None, AGK.name)]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise IntegrityError(f"{label}: two objects are called {twice[0]!r}")
    clash = [n for n in names if world.has_object(n)]
    if clash and not all((s, AGK.name, Literal(c)) in world.graph(ASSERTED)
                         for c in clash for s in parts[ASSERTED].subjects(AGK.name, Literal(c))):
        raise IntegrityError(f"{label}: objects {', '.join(sorted(clash))} exist already")
    with world.transaction():
        world._write(ASSERTED, parts[ASSERTED])
        world._write(PROVENANCE, parts[PROVENANCE])
        world.store.add(INFERRED, parts[INFERRED])
    world._stale = True


def _number(g: Graph, label: str, rel: Node, p: URIRef) -> float:
    vals = list(g.objects(rel, p))
    what = f"{label}: relation {rel}"
    if len(vals) != 1:
        raise IntegrityError(f"{what}: expected exactly one agk:{p.fragment}, found {len(vals)}")
    v = vals[0]
    value = v.toPython() if isinstance(v, Literal) else None
    if not isinstance(value, int | float | Decimal) or isinstance(value, bool):
        raise IntegrityError(f"{what}: agk:{p.fragment} must be a number, got {v.n3()}")
    f = float(value)
    if not math.isfinite(f):
        raise IntegrityError(f"{what}: agk:{p.fragment} must be finite, got {v}")
    return f


def _one(g: Graph, label: str, rel: Node, p: URIRef, objects: set[Node]) -> Node:
    vals = list(g.objects(rel, p))
    if len(vals) != 1:
        raise IntegrityError(f"{label}: relation {rel} needs exactly one agk:{p.fragment}, found {len(vals)}")
    if vals[0] not in objects:
        raise UnknownTermError(f"{label}: relation {rel}: agk:{p.fragment} {vals[0]} is not a known object")
    return vals[0]


def _load_world_graph(world: WorldModel, label: str, g: Graph) -> None:
    from ..world import ASSERTED, name_from_iri

    _check_terms(world, label, g)
    known_classes = {c for gr in (world.graph(GRAPH.ontology), world.graph(ASSERTED), g)
                     for c in gr.subjects(RDF.type, OWL.Class)} | set(g.subjects(RDFS.subClassOf))
    objects: set[Node] = set(world.graph(ASSERTED).subjects(AGK.name))
    extra: list[Triple] = []
    names: dict[str, Node] = {}
    for s, cls in g.subject_objects(RDF.type):
        if cls not in known_classes and not str(cls).startswith(FOREIGN_OK):
            raise UnknownTermError(f"{label}: {s} has unknown class {cls}; define it with rdfs:subClassOf "
                                   "an agrikb class")
        if world._subclass_of(cls, AGK.PhysicalObject, g):
            if isinstance(s, Literal):
                raise IntegrityError(f"{label}: a literal cannot be an object")
            objects.add(s)
    for s in sorted(objects):
        existing = world.graph(ASSERTED).value(s, AGK.name)
        if existing is not None:
            renamed = [str(n) for n in g.objects(s, AGK.name) if str(n) != str(existing)]
            if renamed:
                raise IntegrityError(f"{label}: {s} is called {str(existing)!r} already; "
                                     f"cannot rename it {renamed[0]!r}")
            for n in list(g.objects(s, AGK.name)):
                g.remove((s, AGK.name, n))
            continue
        given = list(g.objects(s, AGK.name))
        if len(given) > 1:
            raise IntegrityError(f"{label}: {s} has {len(given)} names")
        name = str(given[0]) if given else name_from_iri(s)
        if not name or name != name.strip():
            raise IntegrityError(f"{label}: {s} has an empty or padded name {name!r}")
        if name in names or world.has_object(name):
            raise IntegrityError(f"{label}: two objects are called {name!r}")
        names[name] = s
        for old in given:
            g.remove((s, AGK.name, old))
        extra.append((s, AGK.name, Literal(name)))

    topo: list[tuple[Node, list[float] | None]] = []
    restated: list[tuple[Node, list[float]]] = []
    ends: dict[tuple[URIRef, frozenset[Node]], Node] = {}
    for rel in sorted(set(g.subjects(RDF.type, AGK.TopographicRelation))):
        src = _one(g, label, rel, AGK.source, objects)
        tgt = _one(g, label, rel, AGK.target, objects)
        if src == tgt:
            raise IntegrityError(f"{label}: relation {rel} joins {src} to itself")
        _one_per_pair(world, label, ends, AGK.TopographicRelation, rel, src, tgt)
        vec = [_number(g, label, rel, p) for p in (AGK.x, AGK.y, AGK.z)]
        for p in (AGK.x, AGK.y, AGK.z):
            g.remove((rel, p, None))
        if world.graph(ASSERTED).value(rel, AGK.currentValue) is not None:
            old = world.graph(ASSERTED)
            if (old.value(rel, AGK.source), old.value(rel, AGK.target)) != (src, tgt):
                raise IntegrityError(f"{label}: relation {rel} exists already between other objects")
            restated.append((rel, vec))  # a new nominal value, if it differs from the current one
            continue
        extra += [(rel, p, Literal(c, datatype=XSD.double)) for p, c in zip((AGK.x, AGK.y, AGK.z), vec, strict=True)]
        extra.append((src, AGK.locates, tgt))
        if (rel, AGK.inFrame, None) not in g:
            extra.append((rel, AGK.inFrame, AGK.WorldFrame))
        topo.append((rel, vec))
    for rel in sorted(set(g.subjects(RDF.type, AGK.PhysicalRelation))):
        _one_per_pair(world, label, ends, AGK.PhysicalRelation, rel, _one(g, label, rel, AGK.source, objects),
                      _one(g, label, rel, AGK.target, objects))
        models = list(g.objects(rel, AGK.model))
        if len(models) != 1:
            raise IntegrityError(f"{label}: physical relation {rel} needs exactly one agk:model")
        topo.append((rel, None))

    connections: list[tuple[Node, Node, URIRef]] = []
    for prop in (AGK.connects, AGK.attachedTo):
        for a, b in g.subject_objects(prop):
            for end in (a, b):
                if end not in objects:
                    raise UnknownTermError(f"{label}: {a} {prop.fragment} {b}: {end} is not a known object")
            if a == b:
                raise IntegrityError(f"{label}: {a} is connected to itself")
            connections.append((a, b, prop))

    _check_part_cycles(world, label, g)

    with world.transaction():
        world._write(ASSERTED, g)
        world._write(ASSERTED, extra)
        source = Nominal(label)
        for rel, vec in topo:
            if world.graph(ASSERTED).value(rel, AGK.currentValue) is None:
                world._new_value(rel, np.array(vec) if vec is not None else None, source)  # type: ignore[arg-type]
        for rel, vec in restated:
            current = [float(world.graph(ASSERTED).value(rel, p)) for p in (AGK.x, AGK.y, AGK.z)]  # type: ignore[arg-type]
            if current != vec:
                world._set_vector(rel, np.array(vec))  # type: ignore[arg-type]
                world._new_value(rel, np.array(vec), source)  # type: ignore[arg-type]
        for a, b, prop in sorted(connections):
            an, bn = world.name(a), world.name(b)  # type: ignore[arg-type]
            if world.relation(an, bn, "topological") is None:
                world.connect(an, bn, attached=prop == AGK.attachedTo, origin=source)


def _one_per_pair(world: WorldModel, label: str, ends: dict[tuple[URIRef, frozenset[Node]], Node],
                  kind: URIRef, rel: Node, src: Node, tgt: Node) -> None:
    """Refuse a second relation of one kind between the same two objects (in either direction)."""
    key = (kind, frozenset((src, tgt)))
    known = ends.setdefault(key, rel)
    a = world.graph(GRAPH.asserted)
    others = [r for r in set(a.subjects(AGK.source, src)) | set(a.subjects(AGK.source, tgt))
              if (r, RDF.type, kind) in a and {a.value(r, AGK.source), a.value(r, AGK.target)} == {src, tgt}]
    if known != rel or any(r != rel for r in others):
        raise IntegrityError(f"{label}: {rel} is a second {kind.fragment} between {src} and {tgt}; "
                             "one relation per pair of objects, with its history as revisions")


def _check_part_cycles(world: WorldModel, label: str, g: Graph) -> None:
    edges: dict[Node, set[Node]] = {}
    for gr in (world.graph(GRAPH.asserted), g):
        for p, w in gr.subject_objects(AGK.partOf):
            edges.setdefault(p, set()).add(w)
        for w, p in gr.subject_objects(AGK.hasPart):
            edges.setdefault(p, set()).add(w)
    node = part_cycle(edges)
    if node is not None:
        raise IntegrityError(f"{label}: part-whole cycle through {node}")


def part_cycle(edges: dict[Any, set[Any]], key: Callable[[Any], str] = str) -> Any:
    """The first node by ``key`` of a cycle of part -> whole ``edges``, or None (the first, so that
    the message does not depend on the order the edges were read in)."""
    state: dict[Any, int] = {}
    for start in list(edges):
        if state.get(start):
            continue
        stack = [(start, iter(edges.get(start, ())))]
        state[start] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                state[node] = 2
                stack.pop()
            elif state.get(nxt) == 1:
                path = [n for n, _ in stack]
                return min(path[path.index(nxt):], key=key)
            elif not state.get(nxt):
                state[nxt] = 1
                stack.append((nxt, iter(edges.get(nxt, ()))))
    return None
