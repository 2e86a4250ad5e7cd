"""Concurrent writers on one shared world model never leave a relation with two current values or
with a twin: the store's guards turn most races into retried conflicts, the writer that finds a race
the engine let through repairs it (every writer keeps the same value), and `agrikb repair` mends a
store written before either existed."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from rdflib import RDF, URIRef
from rdflib.namespace import PROV

from agrikb import Nominal, WorldModel
from agrikb.cli import main
from agrikb.errors import AgrikbError, IntegrityError
from agrikb.kb import store as store_module
from agrikb.kb.backends import OxigraphFile
from agrikb.kb.namespace import AGK, ID
from agrikb.kb.world import ASSERTED, PROVENANCE

from ..conftest import OxigraphServer, Server

RACER = textwrap.dedent("""
    import random, sys, time
    from agrikb import Nominal, WorldModel
    spec, me, rounds, start = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
    world = WorldModel.open(spec, dataset="race", writer=me)
    for k in range(rounds):
        plan = random.Random(k)  # both writers draw the same round
        kind, reverse = plan.choice(["same", "opposite", "connect"]), me == "b"
        while time.time() < start + k * 0.08 + plan.random() * 0.002 * reverse:
            time.sleep(0.0005)
        a, b = ("stem", f"obj-{k}")[::-1] if reverse and kind != "same" else ("stem", f"obj-{k}")
        if kind == "connect":
            world.transact(lambda: world.connect(a, b), retries=20, backoff=0.02)
        else:
            sign = -1.0 if (a, b) != ("stem", f"obj-{k}") else 1.0
            vector = [sign * k, sign * (1.0 if me == "a" else 2.0), 0.0]
            world.transact(lambda: world.set_relation(a, b, vector, Nominal(me)), retries=20, backoff=0.02)
    print("done", me, flush=True)
""")


def broken(world: WorldModel) -> tuple[list[URIRef], list[frozenset]]:
    """Relations with more than one current value, and pairs of objects with more than one relation
    of a kind."""
    g = world.graph(ASSERTED)
    doubled = sorted({r for r in g.subjects(AGK.currentValue, None) if len(set(g.objects(r, AGK.currentValue))) > 1})
    pairs: dict[tuple, list] = {}
    for kind in (AGK.TopographicRelation, AGK.TopologicalRelation):
        for r in g.subjects(RDF.type, kind):
            pairs.setdefault((kind, frozenset((g.value(r, AGK.source), g.value(r, AGK.target)))), []).append(r)
    return doubled, [ends for (_, ends), rels in pairs.items() if len(rels) > 1]


def test_two_robots_creating_the_same_relations_at_once_leave_each_one_current_value(sparql_server: Server) -> None:
    rounds = 200
    setup = WorldModel.open(sparql_server.spec, dataset="race")
    setup.clear()
    with setup.transaction():
        setup.add_object("stem", "Stem")
        for k in range(rounds):
            setup.add_object(f"obj-{k}", "Truss")
    setup.close()
    start = time.time() + 3
    procs = [subprocess.Popen([sys.executable, "-c", RACER, sparql_server.spec, me, str(rounds), str(start)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for me in "ab"]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    world = WorldModel.open(sparql_server.spec, dataset="race")
    assert broken(world) == ([], []), "no relation has two current values, no pair two relations"
    g = world.graph(ASSERTED)
    made = {frozenset((g.value(r, AGK.source), g.value(r, AGK.target))) for r in g.subjects(AGK.source, None)}
    assert made == {frozenset((ID.stem, ID[f"obj-{k}"])) for k in range(rounds)}, "every round's relation"
    for rel in set(g.subjects(AGK.currentValue, None)):
        assert len(list(g.objects(rel, AGK.x))) <= 1, rel
    assert world.repair() == [], "nothing left to repair"
    world.close()


def test_a_race_the_engine_lets_through_is_repaired_by_the_writer_that_finds_it(
        oxigraph_server: OxigraphServer, monkeypatch: pytest.MonkeyPatch) -> None:
    # Without the creation guards, a stale view's creation is applied beside the other writer's: what
    # an engine that does not serialise updates does when both evaluate their guards at once.
    monkeypatch.setattr(store_module, "creation_guards", lambda *args, **kwargs: [])
    url = f"sparql:{oxigraph_server.url}"
    setup = WorldModel.open(url, dataset="settle")
    setup.clear()
    for name, cls in (("stem", "Stem"), ("truss", "Truss"), ("leaf", "Leaf")):
        setup.add_object(name, cls)
    setup.close()
    a, b = WorldModel.open(url, dataset="settle", writer="a"), WorldModel.open(url, dataset="settle", writer="b")
    a.set_relation("stem", "truss", [1.0, 0.0, 0.0], Nominal("a"))
    a.set_relation("stem", "leaf", [0.0, 1.0, 0.0], Nominal("a"))
    b.set_relation("stem", "truss", [2.0, 0.0, 0.0], Nominal("b"))  # b has not seen a's commits
    b.set_relation("leaf", "stem", [0.0, -3.0, 0.0], Nominal("b"))  # nor this one, from the other end
    for world in (a, b):
        world.refresh()
        assert broken(world) == ([], [])
        assert world.relation("stem", "truss").vector.tolist() == [2.0, 0.0, 0.0], "the newer value is kept"
        assert world.relation("stem", "leaf").vector.tolist() == [0.0, 3.0, 0.0]
    prov = a.graph(PROVENANCE)
    lost = ID["relation/topographic/stem/truss/value/1@a"]
    assert (lost, PROV.invalidatedAtTime, None) in prov, "the older value stays, invalidated"
    b.set_relation("stem", "truss", [2.5, 0.0, 0.0], Nominal("b"))  # and the relation is not stuck
    a.close(), b.close()


def test_repair_mends_a_store_left_with_two_current_values(tmp_path: Path, capsys) -> None:
    spec = f"disk:{tmp_path / 'db'}"
    world = WorldModel.open(spec, create=True)
    world.add_object("stem", "Stem"), world.add_object("truss", "Truss")
    rel = world.set_relation("stem", "truss", [1.0, 2.0, 3.0], Nominal("survey")).iri
    world.close()
    other = URIRef(f"{rel}/value/1@robot-2")  # what an older agrikb let two robots write
    backend = OxigraphFile(tmp_path / "db")
    backend.update(f"""PREFIX agk: <{AGK}> PREFIX prov: <{PROV}> INSERT DATA {{
        GRAPH <{ASSERTED}> {{ <{rel}> agk:currentValue <{other}> ; agk:x 4.0e0 ; agk:y 5.0e0 ; agk:z 6.0e0 }}
        GRAPH <{PROVENANCE}> {{ <{other}> a agk:RelationValue, agk:NominalValue, prov:Entity ; agk:valueOf <{rel}> ;
            agk:revision 1 ; agk:x 4.0e0 ; agk:y 5.0e0 ; agk:z 6.0e0 ;
            prov:generatedAtTime "2100-01-01T00:00:00Z"^^<http://www.w3.org/2001/XMLSchema#dateTime> }} }}""")
    backend.close()
    world = WorldModel.open(spec)
    with pytest.raises(IntegrityError, match="at most one current value"):
        world.set_relation("stem", "truss", [0.0, 0.0, 1.0], Nominal("survey"))
    world.close()
    assert main(["check", "--store", spec]) == 1
    assert "at most one current value" in capsys.readouterr().out
    assert main(["repair", "--store", spec]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"repaired {rel}: kept {other}"), out
    world = WorldModel.open(spec)
    assert world.relation("stem", "truss").vector.tolist() == [4.0, 5.0, 6.0], "the newer value"
    world.set_relation("stem", "truss", [0.0, 0.0, 1.0], Nominal("survey"))
    assert [v.revision for v in world.values("stem", "truss")] == [2, 1]
    world.close()
    assert main(["repair", "--store", spec]) == 0
    assert "nothing to repair" in capsys.readouterr().out


def test_repair_keeps_one_of_twin_relations(tmp_path: Path) -> None:
    world = WorldModel()
    world.add_object("stem", "Stem"), world.add_object("truss", "Truss")
    world.set_relation("stem", "truss", [1.0, 0.0, 0.0], Nominal("survey"))
    twin = WorldModel()  # the same relation made from the other end, as a racing robot would
    twin.add_object("stem", "Stem"), twin.add_object("truss", "Truss")
    made = twin.set_relation("truss", "stem", [-2.0, 0.0, 0.0], Nominal("robot"))
    world.store.add(ASSERTED, twin.graph(ASSERTED).triples((made.iri, None, None)))
    world.store.add(ASSERTED, [(ID.truss, AGK.locates, ID.stem)])
    world.store.add(PROVENANCE, twin.graph(PROVENANCE))
    [repair] = world.repair()
    assert repair.relation == made.iri and len(repair.removed) == 1, "the newer of the two stays"
    assert broken(world) == ([], [])
    assert world.relation("stem", "truss").vector.tolist() == [2.0, 0.0, 0.0]
    assert (ID.stem, AGK.locates, ID.truss) not in world.graph(ASSERTED), "the removed twin's direction went too"
    assert world.repair() == []


def test_a_shared_view_is_not_refreshed_inside_a_transaction(oxigraph_server: OxigraphServer) -> None:
    world = WorldModel.open(f"sparql:{oxigraph_server.url}", dataset="inside")
    with pytest.raises(AgrikbError, match="inside a transaction"), world.transaction():
        world.add_object("stem", "Stem")
        world.refresh()
    assert not world.has_object("stem"), "the transaction was undone"
    world.close()


@pytest.mark.parametrize("spec", ["disk:{tmp}/missing", "cloud:x", "sparql:http://127.0.0.1:9?timeout=abc"])
def test_repair_of_a_store_that_cannot_be_opened_is_one_clear_line_and_creates_nothing(
        tmp_path: Path, capsys, spec: str) -> None:
    assert main(["repair", "--store", spec.format(tmp=tmp_path)]) == 2
    [line] = capsys.readouterr().err.splitlines()
    assert line.startswith("agrikb: error: "), line
    assert not (tmp_path / "missing").exists(), "a read never creates a disk store"
