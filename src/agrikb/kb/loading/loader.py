"""Reading world files into a world model, checked before anything is written.

A world file is Turtle (or TriG) in the agrikb vocabulary: objects typed with ontology classes (a
file may add its own classes as subclasses of them), ``agk:partOf`` / ``agk:hasPart``,
``agk:connects`` / ``agk:attachedTo``, and reified ``agk:TopographicRelation`` and
``agk:PhysicalRelation`` nodes. Relations and connections that come without provenance are given
a nominal value attributed to the file. A TriG file saved by :meth:`WorldModel.save` is read back
graph by graph.

Everything is checked first, by the rules of :mod:`.rules` (syntax with line numbers, unknown
terms, vectors, dangling relations, part-whole cycles, duplicate names); only then is it written,
in one transaction.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rdflib import OWL, RDF, RDFS, Dataset, Graph, Literal, URIRef
from rdflib.term import Node

from ...errors import IntegrityError
from .. import uncertainty
from ..namespace import AGK, GRAPH, ID
from ..provenance import Nominal
from ..relations import CURRENT_TERMS
from ..terms import Triple, as_iri, as_literal, iris, sorted_terms
from . import bulk as bulk_loader
from . import rules
from .files import ENTITY_LIMIT, parse, read
from .target import LoadTarget

ASSERTED, INFERRED, PROVENANCE, ONTOLOGY = GRAPH.asserted, GRAPH.inferred, GRAPH.provenance, GRAPH.ontology


def load_into(world: LoadTarget, source: str | Path, *, data: str | None = None,
              fmt: str | None = None, bulk: bool | None = None, fetch_contexts: bool = False,
              entity_limit: int = ENTITY_LIMIT) -> None:
    """Check a world file and add it to ``world``; on any error ``world`` is left as it was.

    A large file goes through :mod:`agrikb.kb.loading.bulk` where it applies (``bulk``: True or
    False to choose, None for files of at least :data:`~agrikb.kb.loading.bulk.BULK_BYTES`); the
    world is the same.
    """
    label, text, fmt = read(source, data, fmt)
    if bulk is None:
        bulk = len(text) >= bulk_loader.BULK_BYTES
    if bulk and bulk_loader.applies(world, fmt) and bulk_loader.load(world, label, text, fmt):
        return
    ds = parse(label, text, fmt, fetch_contexts=fetch_contexts, entity_limit=entity_limit)
    for graph in ds.graphs():
        _check_iris(label, graph)
    named = {c.identifier for c in ds.graphs() if len(c)}
    if {ASSERTED, PROVENANCE, INFERRED} & named:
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
            if isinstance(term, URIRef):
                rules.check_iri(label, str(term))


def _check_terms(world: LoadTarget, label: str, g: Graph) -> None:
    known = set(world.graph(ONTOLOGY).subjects()) | set(g.subjects())
    for triple in g:
        for term in triple:
            if isinstance(term, URIRef):
                rules.check_term(label, str(term), term, known)


def _load_saved(world: LoadTarget, label: str, ds: Dataset) -> None:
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
        world.assert_facts(parts[ASSERTED], parts[PROVENANCE])
        world.store.add(INFERRED, parts[INFERRED])
    world.invalidate_inference()


def _load_world_graph(world: LoadTarget, label: str, g: Graph) -> None:
    _check_terms(world, label, g)
    asserted = world.graph(ASSERTED)
    known_classes = {c for gr in (world.graph(ONTOLOGY), asserted, g)
                     for c in gr.subjects(RDF.type, OWL.Class)} | set(g.subjects(RDFS.subClassOf))
    # The world's objects this file names (what its relations and connections may join), not all of
    # them: a few statements added to a greenhouse are checked in the time their own size takes.
    mentioned = {t for triple in g for t in (triple[0], triple[2]) if isinstance(t, URIRef)}
    objects: set[Node] = {t for t in mentioned if (t, AGK.name, None) in asserted}
    extra: list[Triple] = []
    names: dict[str, Node] = {}
    for s, cls in g.subject_objects(RDF.type):
        rules.check_class(label, str(s), str(cls), cls in known_classes)
        if world.is_subclass(cls, AGK.PhysicalObject, g):
            rules.check_object_node(label, isinstance(s, Literal))
            objects.add(s)
    for s in sorted_terms(objects):
        given = [str(n) for n in g.objects(s, AGK.name)]
        existing = asserted.value(s, AGK.name)
        if existing is None:
            name = rules.object_name(label, str(s), given, lambda n: n in names or world.has_object(n))
            names[name] = s
            extra.append((s, AGK.name, Literal(name)))
        else:
            rules.check_rename(label, str(s), str(existing), given)
        for n in list(g.objects(s, AGK.name)):
            g.remove((s, AGK.name, n))

    new_relations: list[tuple[URIRef, np.ndarray | None, np.ndarray | None]] = []
    restated: list[tuple[URIRef, np.ndarray, np.ndarray | None]] = []
    seen: dict[tuple[object, frozenset[Node]], object] = {}
    for rel in sorted(iris(set(g.subjects(RDF.type, AGK.TopographicRelation)), f"{label}: a topographic relation")):
        src, tgt = _ends(world, label, g, rel, objects)
        rules.check_one_per_pair(label, seen, str(AGK.TopographicRelation), rel, src, tgt,
                                 _in_world(world, AGK.TopographicRelation, rel, src, tgt))
        vec = np.array([rules.number(label, str(rel), str(p), list(g.objects(rel, p)), lambda v: v)
                        for p in (AGK.x, AGK.y, AGK.z)])
        cov = rules.covariance(label, str(rel), {p: list(g.objects(rel, p)) for p in rules.COVARIANCE_TERMS})
        for p in (*CURRENT_TERMS, *rules.COVARIANCE_TERMS):  # the value carries its covariance; the
            g.remove((rel, p, None))  # world model states the relation's current vector, length and sigma
        if asserted.value(rel, AGK.currentValue) is not None:
            if (asserted.value(rel, AGK.source), asserted.value(rel, AGK.target)) != (src, tgt):
                raise IntegrityError(f"{label}: relation {rel} exists already between other objects")
            restated.append((URIRef(rel), vec, cov))  # a new nominal value, if it differs from the current one
            continue
        extra.append((src, AGK.locates, tgt))
        if (rel, AGK.inFrame, None) not in g:
            extra.append((rel, AGK.inFrame, AGK.WorldFrame))
        new_relations.append((URIRef(rel), vec, cov))
    for rel in sorted(iris(set(g.subjects(RDF.type, AGK.PhysicalRelation)), f"{label}: a physical relation")):
        src, tgt = _ends(world, label, g, rel, objects, check_loop=False)
        rules.check_one_per_pair(label, seen, str(AGK.PhysicalRelation), rel, src, tgt,
                                 _in_world(world, AGK.PhysicalRelation, rel, src, tgt))
        rules.check_model(label, str(rel), len(list(g.objects(rel, AGK.model))))
        new_relations.append((URIRef(rel), None, None))

    connections: list[tuple[URIRef, URIRef, URIRef]] = []
    for prop in (AGK.connects, AGK.attachedTo):
        for a, b in g.subject_objects(prop):
            rules.check_connection(label, a, str(prop), b, objects)
            connections.append((as_iri(a, f"{label}: an object"), as_iri(b, f"{label}: an object"), prop))

    rules.check_part_cycles(label, _part_edges(asserted, g))

    with world.transaction():
        world.assert_facts([*g, *extra])
        source = Nominal(label, world.clock())  # one load activity for every value of the file
        for relation, vector, cov in new_relations:
            if asserted.value(relation, AGK.currentValue) is None:
                world.record_value(relation, vector, source, cov)
        for relation, stated, cov in restated:
            current = [float(as_literal(asserted.value(relation, p), f"{label}: relation {relation}: {p}"))
                       for p in (AGK.x, AGK.y, AGK.z)]
            value = asserted.value(relation, AGK.currentValue)
            had = uncertainty.read(world.graph(PROVENANCE), value) if value is not None else None
            if current != list(stated) or (cov is not None and (had is None or not np.allclose(had, cov))):
                world.record_value(relation, stated, source, cov)
        for a, b, prop in sorted(connections):
            an, bn = world.name(URIRef(a)), world.name(URIRef(b))
            if world.relation(an, bn, "topological") is None:
                world.connect(an, bn, attached=prop == AGK.attachedTo, origin=source)


def _part_edges(asserted: Graph, g: Graph) -> dict[Node, set[Node]]:
    """Part to wholes: the file's part-whole statements and the world's above the wholes they name.
    The world has no cycle, so any cycle goes through one of the file's and lies within these."""
    edges: dict[Node, set[Node]] = {}
    for part, whole in g.subject_objects(AGK.partOf):
        edges.setdefault(part, set()).add(whole)
    for whole, part in g.subject_objects(AGK.hasPart):
        edges.setdefault(part, set()).add(whole)
    todo, seen = [w for wholes in edges.values() for w in wholes], set()
    while todo:
        node = todo.pop()
        if node in seen:
            continue
        seen.add(node)
        above = [*asserted.objects(node, AGK.partOf), *asserted.subjects(AGK.hasPart, node)]
        if above:
            edges.setdefault(node, set()).update(above)
            todo += above
    return edges


def _ends(world: LoadTarget, label: str, g: Graph, rel: Node, objects: set[Node],
          check_loop: bool = True) -> tuple[Node, Node]:
    src = rules.relation_end(label, str(rel), str(AGK.source), list(g.objects(rel, AGK.source)), objects)
    tgt = rules.relation_end(label, str(rel), str(AGK.target), list(g.objects(rel, AGK.target)), objects)
    if check_loop:
        rules.check_ends_differ(label, str(rel), src, tgt)
    return src, tgt


def _in_world(world: LoadTarget, kind: URIRef, rel: Node, src: Node, tgt: Node) -> bool:
    """Whether the world has another relation of ``kind`` between ``src`` and ``tgt``."""
    a = world.graph(ASSERTED)
    others = set(a.subjects(AGK.source, src)) | set(a.subjects(AGK.source, tgt))
    return any(r != rel and (r, RDF.type, kind) in a and {a.value(r, AGK.source), a.value(r, AGK.target)} == {src, tgt}
               for r in others)
