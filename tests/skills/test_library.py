"""Skills as data, checked with SHACL on a focus node, with the failed condition in words."""

from __future__ import annotations

from pathlib import Path

import pytest
from rdflib import RDF, URIRef
from rdflib.namespace import SH

from agrikb.errors import InputError, IntegrityError, UnknownTermError
from agrikb.kb.namespace import AGK, ID
from agrikb.kb.provenance import Nominal
from agrikb.kb.world import ASSERTED, WorldModel
from agrikb.resources import data_dir
from agrikb.skills.library import SkillLibrary, check_integrity

WORLDS = Path(str(data_dir("scenarios"))) / "worlds"


@pytest.fixture(scope="module")
def library() -> SkillLibrary:
    return SkillLibrary.load()


@pytest.fixture
def world() -> WorldModel:
    w = WorldModel()
    w.load(WORLDS / "thesis-prior.ttl")
    w.load(WORLDS / "thesis-task.ttl")
    return w


def test_the_thesis_skills_come_from_data(library: SkillLibrary) -> None:
    assert sorted(library.skills) == ["cut", "follow", "grasp", "look", "move", "place", "shake"]
    look, shake, move = library.skill("look"), library.skill("shake"), library.skill("move")
    assert look.kind == "detection" and set(look.applies_to) == {AGK.Truss, AGK.Stem}
    assert look.sensor == AGK.Camera and look.blocked_by == (AGK.VisualOcclusion,)
    assert shake.anchor == AGK.Stem and AGK.AnchorTargetConnection in shake.obtains
    assert move.kind == "action" and move.blocked_by == (AGK.SpatialOcclusion,)
    assert library.skill("follow").blocked_by == (AGK.StemObstruction,)


def test_preconditions_in_words(library: SkillLibrary, world: WorldModel) -> None:
    assert library.check(world, "look", "truss")
    move = library.check(world, "move", "truss")
    assert not move
    assert move.failures == ("no topographic relation between the robot and the target is known",)
    shake = library.check(world, "shake", "peduncle")
    assert shake.failures == ("the robot is not at a stem that the target is connected to",)
    follow = library.check(world, "follow", "peduncle")
    assert set(follow.failures) == {"no topographic relation between the robot and the target is known",
                                    "the robot is not at a stem that the target is connected to"}
    look_peduncle = library.check(world, "look", "peduncle")
    assert "applies to" in look_peduncle.failures[0]


def test_conditions_follow_the_world_model(library: SkillLibrary, world: WorldModel) -> None:
    world.set_relation("robot", "stem", [0.0, 0.0, 0.0], Nominal("test"))
    assert library.check(world, "shake", "peduncle")
    assert not library.check(world, "follow", "peduncle")
    world.set_relation("robot", "peduncle", [0.0, 0.0, 4.0], Nominal("test"))
    assert library.check(world, "follow", "peduncle")
    assert not library.check(world, "move", "peduncle", "post")
    world.set_relation("robot", "stem", [0.0, 0.0, 0.002], Nominal("test"))
    assert not library.check(world, "shake", "peduncle"), "2 mm is outside the 1 mm tolerance"


def test_a_relation_stored_towards_the_robot_counts(library: SkillLibrary, world: WorldModel) -> None:
    world.set_relation("truss", "robot", [-3.0, -3.0, -3.5], Nominal("test"))
    assert library.check(world, "move", "truss")


def test_unknown_skill_names_the_known_ones(library: SkillLibrary, world: WorldModel) -> None:
    with pytest.raises(UnknownTermError, match="known skills: cut, follow, grasp, look, move, place, shake"):
        library.check(world, "climb", "truss")
    with pytest.raises(UnknownTermError, match="unknown object"):
        library.check(world, "look", "tomato-42")


SKILL_FILE = """
@prefix agk: <https://w3id.org/agrikb/ontology#> .
@prefix cond: <https://w3id.org/agrikb/conditions#> .
@prefix sh: <http://www.w3.org/ns/shacl#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
@prefix ex: <http://example.org/> .
ex:probe a agk:DetectionSkill ; rdfs:label "probe" ; agk:appliesTo agk:Peduncle ;
    agk:obtains agk:RobotTargetRelation ; agk:precondition ex:probe-pre .
ex:probe-pre a sh:NodeShape ; sh:node cond:KnownObject .
"""


def test_a_new_skill_is_a_new_file(tmp_path: Path, world: WorldModel) -> None:
    f = tmp_path / "probe.ttl"
    f.write_text(SKILL_FILE)
    library = SkillLibrary.load([f])
    assert library.skill("probe").kind == "detection"
    assert library.check(world, "probe", "peduncle")


def test_broken_skill_files(tmp_path: Path) -> None:
    bad = tmp_path / "bad.ttl"
    bad.write_text(SKILL_FILE.replace('rdfs:label "probe" ;', 'rdfs:label "probe" ;;;\n ] ['))
    with pytest.raises(InputError, match=r"bad\.ttl, line \d+"):
        SkillLibrary.load([bad])
    nopre = tmp_path / "nopre.ttl"
    nopre.write_text(SKILL_FILE.replace("agk:precondition ex:probe-pre", "agk:postcondition ex:probe-pre"))
    with pytest.raises(IntegrityError, match="precondition"):
        SkillLibrary.load([nopre])


def test_integrity_shapes(world: WorldModel) -> None:
    assert check_integrity(world)
    world.store.add(ASSERTED, [(ID["dangling"], RDF.type, AGK.TopographicRelation)])
    report = check_integrity(world)
    assert not report
    assert any("dangling" in f and "source" in f for f in report.failures)
    assert any("dangling" in f and "x component" in f for f in report.failures)
    assert check_integrity(world, ["truss"]), "a focused check looks only at the named object"


def test_checks_do_not_change_the_world(library: SkillLibrary, world: WorldModel) -> None:
    world.ensure_inferred()
    before, shapes = world.snapshot(), set(library.graph)
    for skill, target in [("look", "truss"), ("move", "truss"), ("shake", "peduncle"), ("follow", "peduncle")]:
        library.check(world, skill, target)
    assert world.snapshot() == before
    assert set(library.graph) == shapes, "the shapes are as they were (a check aims them with sh:targetNode)"
    assert not list(library.graph.triples((None, SH.targetNode, None)))


MEASURING = """@prefix agk: <https://w3id.org/agrikb/ontology#> .
@prefix skill: <https://w3id.org/agrikb/skills#> .
@prefix cond: <https://w3id.org/agrikb/conditions#> .
@prefix sh: <http://www.w3.org/ns/shacl#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
skill:weigh a agk:{kind} ; rdfs:label "weigh" ; agk:appliesTo agk:Truss ; {obtains}
    agk:measures [ agk:quality agk:ripeness {sigma} ] ; agk:precondition skill:weigh-pre .
skill:weigh-pre a sh:NodeShape ; sh:node cond:KnownObject .
"""


@pytest.mark.parametrize(("kind", "obtains", "sigma", "message"), [
    ("DetectionSkill", "agk:obtains agk:MeasuresQuality ;", "", "needs an agk:sigma"),
    ("DetectionSkill", "", "; agk:sigma 0.1", "obtains agk:MeasuresQuality"),
    ("ActionSkill", "agk:obtains agk:MeasuresQuality ;", "; agk:sigma 0.1", "is a detection skill"),
    ("DetectionSkill", "agk:obtains agk:MeasuresQuality, agk:RobotTargetRelation ;", "; agk:sigma 0.1",
     "does not obtain the robot-target relation"),
])
def test_a_skill_that_measures_is_checked(tmp_path: Path, kind: str, obtains: str, sigma: str, message: str) -> None:
    f = tmp_path / "weigh.ttl"
    f.write_text(MEASURING.format(kind=kind, obtains=obtains, sigma=sigma), encoding="utf-8")
    with pytest.raises(IntegrityError, match=message):
        SkillLibrary.load([f])


def test_a_skill_that_measures_names_its_quality_and_what_reads_it(tmp_path: Path) -> None:
    f = tmp_path / "weigh.ttl"
    f.write_text(MEASURING.format(kind="DetectionSkill", obtains="agk:obtains agk:MeasuresQuality ;",
                                  sigma="; agk:sigma 0.1") + "skill:grasp-pre sh:node cond:Ripe .\n", encoding="utf-8")
    library = SkillLibrary.load([f])
    assert [(m.quality, m.sigma) for m in library.skill("weigh").measures] == [(AGK.ripeness, 0.1)]
    reads = library.condition_properties(library.skill("grasp").precondition)
    assert reads[AGK.ripeness] == (URIRef("https://w3id.org/agrikb/conditions#Ripe"),)
