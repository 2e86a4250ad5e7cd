"""agrikb's own SPARQL queries mean the same on rdflib and on Oxigraph, with the same bindings,
on a world model in the state the thesis' scenario 3 leaves it (plus the plant around it)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pyoxigraph as ox
import pytest
from rdflib import BNode, Literal, URIRef, Variable

from agrikb.kb import rendering, sparql
from agrikb.kb.namespace import AGK
from agrikb.kb.world import WorldModel
from agrikb.resources import data_dir
from agrikb.sim.scenario import load_scenario, run_scenario

SCENARIOS = Path(str(data_dir("scenarios")))


def to_ox(term):  # noqa: ANN001, ANN201
    if isinstance(term, URIRef):
        return ox.NamedNode(str(term))
    if isinstance(term, BNode):
        return ox.BlankNode(str(term))
    if term.language:
        return ox.Literal(str(term), language=term.language)
    return ox.Literal(str(term), datatype=ox.NamedNode(str(term.datatype)) if term.datatype else None)


NUMERIC = {"http://www.w3.org/2001/XMLSchema#" + t for t in ("double", "decimal", "integer", "float")}


def norm(term):  # noqa: ANN001, ANN201
    if isinstance(term, ox.NamedNode):
        return ("iri", term.value)
    if isinstance(term, ox.Literal):
        if term.datatype.value in NUMERIC:  # the engines write numbers' lexical forms differently
            return ("num", float(term.value), term.datatype.value)
        return ("lit", term.value, term.datatype.value if not term.language else "", term.language or "")
    if isinstance(term, URIRef):
        return ("iri", str(term))
    if isinstance(term, Literal) and str(term.datatype) in NUMERIC:
        return ("num", float(term), str(term.datatype))
    if isinstance(term, Literal):
        dt = str(term.datatype) if term.datatype else ("" if term.language else "http://www.w3.org/2001/XMLSchema#string")
        return ("lit", str(term), dt, term.language or "")
    return ("bnode",)


@pytest.fixture(scope="module")
def world() -> WorldModel:
    res = run_scenario(load_scenario(SCENARIOS / "thesis-3-spatial-occlusion.toml"))
    w = res.world
    w.load(SCENARIOS / "worlds" / "thesis-plant.ttl")
    w.ensure_inferred()
    return w


@pytest.fixture(scope="module")
def oxigraph(world: WorldModel) -> ox.Store:
    store = ox.Store()
    store.extend(ox.Quad(to_ox(s), to_ox(p), to_ox(o), ox.NamedNode(str(getattr(g, "identifier", g))))
                 for s, p, o, g in world.store.dataset().quads((None, None, None, None)))
    return store


def obj(world: WorldModel, name: str) -> URIRef:
    return world.iri(name)


CALLS = [
    ("neighbours", {"object": "truss", "kind": AGK.TopographicRelation}, {}),
    ("neighbours", {"object": "stem", "kind": AGK.TopologicalRelation}, {}),
    ("neighbours", {"object": "stem", "kind": AGK.TopologicalRelation}, {"excluded": ["peduncle", "robot"]}),
    ("neighbours", {"object": "robot", "kind": AGK.TopographicRelation}, {"excluded": ["truss"]}),
    ("relation_between", {"a": "robot", "b": "truss", "kind": AGK.TopographicRelation}, {}),
    ("relation_between", {"a": "truss", "b": "peduncle", "kind": AGK.TopographicRelation}, {}),
    ("relation_between", {"a": "peduncle", "b": "stem", "kind": AGK.TopologicalRelation}, {}),
    ("reachable", {"source": "origin", "target": "truss"}, {}),
    ("reachable", {"source": "wire", "target": "truss"}, {}),
    ("object_by_name", {"name": Literal("peduncle")}, {}),
    ("touching", {"object": "robot"}, {}),
    ("parts", {"whole": "plant"}, {}),
    ("parts", {"whole": "robot"}, {}),
    ("detection_skills", {"object": "peduncle", "robot": "robot"}, {}),
    ("detection_skills", {"object": "truss", "robot": "robot"}, {"excluded": []}),
    ("plans_from", {"object": "stem"}, {}),
    ("plans_from", {"object": "truss"}, {"excluded": []}),
    ("sensors", {"robot": "robot", "class": AGK.Camera}, {}),
    ("tasks", {}, {}),
]


@pytest.mark.parametrize(("name", "bindings", "values"), CALLS, ids=[f"{c[0]}-{i}" for i, c in enumerate(CALLS)])
def test_packaged_query_means_the_same_on_rdflib_and_oxigraph(world: WorldModel, oxigraph: ox.Store, name: str,
                                                             bindings: dict, values: dict) -> None:
    bound = {k: v if isinstance(v, URIRef | Literal) else obj(world, v) for k, v in bindings.items()}
    sets = {k: [obj(world, v) for v in vs] for k, vs in values.items()}
    text = sparql.packaged(name)
    if rendering.EXCLUDE_MARK.search(text):
        text = rendering.with_values(text, sets)
    mine = world.store.query(text, bound)
    if bound:  # what rdflib's initBindings means: the variables are bound before the pattern is matched
        names = " ".join(f"?{k}" for k in bound)
        row = " ".join(v.n3() for v in bound.values())
        head, brace, rest = text.partition("{")
        text = f"{head}{brace} VALUES ({names}) {{ ({row}) }}{rest}"
    theirs = oxigraph.query(text, use_default_graph_as_union=True)
    if mine.type == "ASK":
        assert bool(mine.askAnswer) == bool(theirs)
        return
    variables = [str(v) for v in mine.vars]
    got_rdflib = [tuple(norm(row[Variable(v)]) if row[Variable(v)] is not None else None for v in variables)
                  for row in mine]
    got_ox = [tuple(norm(sol[v]) if sol[v] is not None else None for v in variables) for sol in theirs]
    assert got_rdflib, f"{name}: the sample bindings should give results"
    ordered = "ORDER BY" in text
    assert (got_rdflib == got_ox) if ordered else (Counter(got_rdflib) == Counter(got_ox)), (got_rdflib, got_ox)
