"""Integrity on every write: the shapes in shapes/integrity/ refuse what would break the world
model, for the nodes a write touches, and a refused write changes nothing."""

from __future__ import annotations

from pathlib import Path

import pytest
from rdflib import RDF, Literal

from agrikb import InputError, IntegrityError, Nominal, UnknownTermError, WorldModel
from agrikb.kb.namespace import AGK, ID
from agrikb.kb.world import ASSERTED
from agrikb.resources import data_dir
from agrikb.sim.scenario import load_scenario, prepare

SCENARIOS = Path(str(data_dir("scenarios")))


@pytest.fixture
def world() -> WorldModel:
    w = WorldModel()
    w.load(SCENARIOS / "worlds" / "thesis-prior.ttl")
    return w


@pytest.mark.parametrize(("triples", "words"), [
    ([(ID["r1"], RDF.type, AGK.TopographicRelation), (ID["r1"], AGK.target, ID["stem"])], "exactly one source"),
    ([(ID["r1"], RDF.type, AGK.PhysicalRelation), (ID["r1"], AGK.source, ID["stem"])], "exactly one target"),
    ([(ID["r1"], RDF.type, AGK.TopographicRelation), (ID["r1"], AGK.source, ID["stem"]),
      (ID["r1"], AGK.target, ID["nothing"])], "exactly one target object"),
    ([(ID["stem"], AGK.partOf, ID["truss"]), (ID["truss"], AGK.partOf, ID["stem"])], "part-whole cycle"),
    ([(ID["x"], RDF.type, AGK.Leaf)], "exactly one name"),
    ([(ID["stem"], AGK.name, Literal("stalk"))], "exactly one name"),
])
def test_a_write_that_breaks_a_shape_is_refused_and_changes_nothing(world: WorldModel, triples, words: str) -> None:
    before = world.snapshot()
    with pytest.raises(IntegrityError, match=words):
        world.assert_facts(triples)
    assert world.snapshot() == before


def test_the_check_looks_only_at_what_the_write_touched(world: WorldModel) -> None:
    # A broken node already in the store (written around the checks) does not block other writes ...
    world.store.add(ASSERTED, [(ID["broken"], RDF.type, AGK.TopographicRelation)])
    world.set_relation("robot", "stem", [2.0, 4.0, 0.0], Nominal("survey"))
    # ... but a write that touches it is refused.
    with pytest.raises(IntegrityError, match="broken"):
        world.assert_facts([(ID["broken"], AGK.source, ID["stem"])])


def test_a_plan_naming_an_unknown_skill_is_refused(tmp_path: Path) -> None:
    task = (SCENARIOS / "worlds" / "thesis-task.ttl").read_text().replace("skill:follow", "skill:climb")
    (tmp_path / "task.ttl").write_text(task)
    text = (SCENARIOS / "thesis-1-no-disturbance.toml").read_text()
    text = text.replace('"worlds/thesis-prior.ttl", "worlds/thesis-task.ttl"',
                        f'"{SCENARIOS}/worlds/thesis-prior.ttl", "{tmp_path}/task.ttl"')
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(UnknownTermError, match="unknown skill 'https://w3id.org/agrikb/skills#climb'"):
        prepare(load_scenario(tmp_path / "s.toml"))


def test_cyclic_relations_path_search_ends_and_takes_the_shortest(world: WorldModel) -> None:
    world.set_relation("truss", "stem", [-1.0, 1.0, -3.5], Nominal("a consistent shortcut"))
    world.set_relation("robot", "stem", [2.0, 4.0, 0.0], Nominal("survey"))
    chain = world.path("robot", "truss")
    assert [(r.source, r.target) for r in chain] == [("robot", "stem"), ("stem", "truss")]
    assert world.inconsistencies() == []


def test_a_cycle_whose_vectors_disagree_is_reported_with_both_values_and_origins(world: WorldModel) -> None:
    world.set_relation("stem", "truss", [1.0, -1.0, 3.6], Nominal("a second plant model"))
    found = world.inconsistencies()
    direct = {(i.relation.source, i.relation.target): i for i in found}
    issue = direct[("stem", "truss")]
    assert list(issue.composed) == pytest.approx([1.0, -1.0, 3.5])
    text = issue.describe()
    assert "[1.0, -1.0, 3.6] (nominal)" in text and "[1.0, -1.0, 3.5]" in text
    assert "stem -> peduncle [0.0, 0.0, 4.0] (nominal)" in text
    assert world.inconsistencies(tolerance=0.2) == [], "within tolerance they agree"


def test_a_failed_write_inside_a_transaction_undoes_itself(world: WorldModel) -> None:
    before = world.snapshot()
    with world.transaction():
        with pytest.raises(UnknownTermError):
            world.add_object("b", "Stem", part_of="nonexistent")
        assert not world.has_object("b"), "the failed add_object left nothing behind"
        world.add_object("c", "Stem")
    after = world.snapshot()
    assert after != before and world.has_object("c")


def test_a_second_relation_between_the_same_objects_is_refused(world: WorldModel, tmp_path: Path) -> None:
    f = tmp_path / "dup.ttl"
    f.write_text("@prefix agk: <https://w3id.org/agrikb/ontology#> . @prefix : <https://w3id.org/agrikb/id/> .\n"
                 ":again a agk:TopographicRelation ; agk:source :peduncle ; agk:target :stem ; "
                 "agk:x 0.0 ; agk:y 0.0 ; agk:z -4.0 .\n")
    before = world.snapshot()
    with pytest.raises(IntegrityError, match="second TopographicRelation"):
        world.load(f)
    assert world.snapshot() == before


def test_disconnect_removes_every_connection_between_two_objects(tmp_path: Path) -> None:
    f = tmp_path / "both.ttl"
    f.write_text("@prefix agk: <https://w3id.org/agrikb/ontology#> . @prefix : <https://w3id.org/agrikb/id/> .\n"
                 ":stem a agk:Stem . :leaf a agk:Leaf ; agk:attachedTo :stem ; agk:connects :stem .\n")
    w = WorldModel()
    w.load(f)
    w.disconnect("leaf", "stem")
    assert not w.query("ASK { ?a <https://w3id.org/agrikb/ontology#connects> ?b }").askAnswer
    assert w.relation("leaf", "stem", "topological") is None


@pytest.mark.parametrize("tolerance", [float("nan"), float("inf"), -1.0])
def test_a_tolerance_that_is_no_finite_distance_is_refused(world: WorldModel, tolerance: float) -> None:
    world.set_relation("stem", "truss", [1.0, -1.0, 3.6], Nominal("a second plant model"))
    with pytest.raises(InputError, match="tolerance must be a finite number of metres"):
        world.inconsistencies(tolerance)
