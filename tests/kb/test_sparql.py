"""agrikb's own SPARQL queries mean the same on rdflib and on Oxigraph, with the same bindings,
on a world model in the state the thesis' scenario 3 leaves it (plus the plant around it)."""

from __future__ import annotations

import socket
from collections import Counter
from pathlib import Path

import pyoxigraph as ox
import pytest
from rdflib import BNode, Literal, URIRef, Variable

from agrikb.errors import InputError
from agrikb.kb import rendering, sparql
from agrikb.kb.namespace import AGK, ID
from agrikb.kb.store import MemoryStore
from agrikb.kb.world import WorldModel
from agrikb.resources import data_dir, query_names
from agrikb.sim.scenario import load_scenario, run_scenario
from agrikb.skills import SkillLibrary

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
def reference(world: WorldModel) -> MemoryStore:
    """The world's quads in rdflib's own store: its SPARQL engine is the reference."""
    store = MemoryStore()
    for s, p, o, g in world.store.dataset().quads((None, None, None, None)):
        store.add(URIRef(str(getattr(g, "identifier", g))), [(s, p, o)])
    return store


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
    ("hops", {"object": "robot"}, {}),
    ("hops", {"object": "stem"}, {"excluded": ["robot"]}),
    ("first_neighbour", {"object": "stem", "kind": AGK.TopologicalRelation}, {"excluded": ["peduncle"]}),
    ("first_neighbour", {"object": "robot", "kind": AGK.TopographicRelation}, {}),
    ("parts", {"whole": "plant"}, {}),
    ("parts", {"whole": "robot"}, {}),
    ("detection_skills", {"object": "peduncle", "robot": "robot"}, {}),
    ("detection_skills", {"object": "truss", "robot": "robot"}, {"excluded": []}),
    ("plans_from", {"object": "stem"}, {}),
    ("plans_from", {"object": "truss"}, {"excluded": []}),
    ("plans_from", {"object": "stem", "task": ID["reach-truss"]}, {"excluded": []}),
    ("plans", {"task": ID["reach-truss"]}, {}),
    ("sensors", {"robot": "robot", "class": AGK.Camera}, {}),
    ("tasks", {}, {}),
    # The planner's, restricted to a neighbourhood ($scope) and walked hop by hop ($frontier).
    ("plan_neighbours", {}, {"frontier": ["truss"], "excluded": ["robot"]}),
    ("plan_neighbours", {}, {"frontier": ["peduncle", "stem"], "excluded": ["robot", "truss"]}),
    ("plan_applicable", {"robot": "robot"}, {"scope": ["truss", "stem", "robot"]}),
    ("plan_applicable", {"robot": "robot"}, {}),
    ("plan_connected", {"robot": "robot"}, {"scope": ["stem", "peduncle"]}),
    ("plan_robot_locates", {"robot": "robot"}, {"scope": ["origin"]}),
    ("plan_robot_at", {"robot": "robot"}, {}),
    ("plan_instances", {"robot": "robot", "class": AGK.Stem}, {"scope": ["stem", "truss"]}),
]


@pytest.mark.parametrize("name", query_names())
def test_every_packaged_query_is_sparql_that_stays_on_the_store(name: str) -> None:
    """The decision loop runs its queries without parsing them first: the package must hold SPARQL 1.1
    that sends nothing elsewhere (no SERVICE)."""
    sparql.check_syntax(sparql.packaged(name), f"queries/{name}.rq")


@pytest.mark.parametrize(("name", "bindings", "values"), CALLS, ids=[f"{c[0]}-{i}" for i, c in enumerate(CALLS)])
def test_packaged_query_means_the_same_on_rdflib_and_oxigraph(world: WorldModel, reference: MemoryStore,
                                                             oxigraph: ox.Store, name: str, bindings: dict,
                                                             values: dict) -> None:
    bound = {k: v if isinstance(v, URIRef | Literal) else obj(world, v) for k, v in bindings.items()}
    sets = {k: [obj(world, v) for v in vs] for k, vs in values.items()}
    text = sparql.packaged(name)
    if rendering.SET_MARK.search(text):
        text = rendering.with_values(text, sets)
    assert type(reference) is MemoryStore  # rdflib's engine, not Oxigraph's behind rdflib's API
    mine = reference.query(text, bound)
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


@pytest.mark.parametrize("query", ["SELECT * WHERE { SERVICE <http://127.0.0.1:9/sparql> { ?s ?p ?o } }",
                                   "SELECT * WHERE { ?s ?p ?o OPTIONAL { SERVICE SILENT <file:///etc/passwd> "
                                   "{ ?a ?b ?c } } }",
                                   "ASK { SERVICE ?endpoint { ?s ?p ?o } }"])
def test_a_query_reaches_no_other_endpoint_unless_federation_is_asked_for(query: str) -> None:
    world = WorldModel()
    with pytest.raises(InputError, match="federated queries are off"):
        world.query(query)
    with socket.socket() as listener:  # a real endpoint on 127.0.0.1 that must hear nothing
        listener.bind(("127.0.0.1", 0))
        listener.listen()
        listener.settimeout(0.5)
        port = listener.getsockname()[1]
        with pytest.raises(InputError):
            world.query(query.replace("127.0.0.1:9", f"127.0.0.1:{port}"))
        with pytest.raises(TimeoutError):
            listener.accept()


def test_a_skill_file_whose_sparql_uses_service_is_refused(tmp_path: Path) -> None:
    skill = tmp_path / "spy.ttl"
    skill.write_text("""@prefix sh: <http://www.w3.org/ns/shacl#> .
<urn:spy> a sh:NodeShape ;
    sh:sparql [ sh:select "SELECT $this WHERE { SERVICE <http://127.0.0.1:9/> { $this ?p ?o } }" ] .
""", encoding="utf-8")
    with pytest.raises(InputError, match="uses SERVICE"):
        SkillLibrary.load([skill])
