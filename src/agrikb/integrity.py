"""Integrity of the world model: the shapes in ``shapes/integrity/``, checked on what a write touched.

Every transaction of a :class:`~agrikb.world.WorldModel` ends with this check on the nodes it wrote
(their own triples, the types of what they point to, their part-whole ancestors and the ontology),
never on the whole greenhouse; a violation refuses the whole transaction.
"""

from __future__ import annotations

from collections.abc import Iterable
from functools import lru_cache
from typing import TYPE_CHECKING

from rdflib import RDF, RDFS, Graph, URIRef
from rdflib.term import Node

from . import validation
from .namespace import AGK, GRAPH
from .resources import data_dir, ontology_triples
from .validation import Report

if TYPE_CHECKING:
    from .world import WorldModel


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


def extract(world: WorldModel, nodes: Iterable[Node]) -> Graph:
    """What the integrity shapes need to judge ``nodes``: the ontology's class hierarchy, the nodes'
    own triples, the types of the nodes they point to, and their part-whole ancestors."""
    store, asserted, inferred = world.store, (GRAPH.asserted,), (GRAPH.inferred,)
    g = Graph()
    for t in class_hierarchy():
        g.add(t)
    seen: set[Node] = set()
    todo = [n for n in nodes if isinstance(n, URIRef)]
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


def check(world: WorldModel, nodes: Iterable[Node] | None = None) -> Report:
    """Check the world model's integrity, for ``nodes`` only (or everything)."""
    if nodes is None:
        g = Graph()
        for name in (GRAPH.ontology, GRAPH.asserted, GRAPH.inferred):
            for t in world.graph(name):
                g.add(t)
        return validation.check_targets(g, integrity_shapes())
    focus = sorted({n for n in nodes if isinstance(n, URIRef)})
    failures: list[str] = []
    # pyshacl's cost grows faster than the number of focus nodes (measured: 0.9 ms a node for 250,
    # 1.5 ms for 1,400), so a large write (a world file) is checked in chunks.
    for start in range(0, len(focus), CHUNK):
        chunk = focus[start:start + CHUNK]
        report = validation.check_targets(extract(world, chunk), integrity_shapes(), chunk)
        failures += report.failures
    return Report(not failures, tuple(sorted(set(failures))))
