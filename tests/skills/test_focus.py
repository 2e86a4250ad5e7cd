"""Focused SHACL checks against the reference: a skill check validates only what the shape's paths
reach from the target (skills.focused_graph), and must judge exactly as validating the whole world
(skills.validation_graph) does, for every skill, condition and object, before and after the runs."""

from __future__ import annotations

import pytest
from rdflib.namespace import SH

from agrikb.kb import validation
from agrikb.kb.namespace import AGK
from agrikb.kb.world import WorldModel
from agrikb.sim.scenario import load_scenario, prepare, run_scenario
from agrikb.skills.library import SkillLibrary, focused_graph, validation_graph

from ..data import SCENARIOS

RUNS = ["thesis-2-visual-occlusion", "thesis-4-stem-obstruction", "harvest-2-disturbed", "extension-rfid-clip",
        "uncertainty-coarse-to-fine", "uncertainty-contradiction", "uncertainty-out-of-reach"]


def judgements(world: WorldModel, library: SkillLibrary) -> tuple[list, list]:
    """Every (skill, condition, object) report, focused and on the whole world."""
    world.ensure_inferred()
    whole = validation_graph(world)
    focused, reference = [], []
    for skill in library.skills.values():
        for condition, shape in (("pre", skill.precondition), ("post", skill.postcondition)):
            if shape is None:
                continue
            for name in world.objects():
                focus = world.iri(name)
                extract = focused_graph(world, library.graph, shape, focus)
                # Only a SHACL-SPARQL condition that declares nothing it reads needs the whole world;
                # reach, accuracy and place's "holds a cut-off organ" (agk:readsFrom) declare it.
                assert (len(extract) < len(whole)) != unbounded(library, shape)
                focused.append((skill.name, condition, name, validation.check(extract, library.graph, focus, shape)))
                reference.append((skill.name, condition, name, validation.check(whole, library.graph, focus, shape)))
    return focused, reference


def unbounded(library: SkillLibrary, shape: object) -> bool:
    """Whether the shape reaches a SHACL-SPARQL constraint that declares no paths it reads."""
    reached = validation.reachable_shapes(library.graph, shape)
    return any((c, AGK.reads, None) not in reached and (c, AGK.readsFrom, None) not in reached
               for c in reached.objects(None, SH.sparql))


@pytest.mark.parametrize("name", RUNS)
def test_focused_checks_judge_as_the_whole_world_does(name: str) -> None:
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    machine = prepare(scenario)
    before = judgements(machine.world, machine.library)
    assert before[0] == before[1]
    assert any(r.conforms for *_, r in before[0]) and any(not r.conforms for *_, r in before[0])
    run_scenario(scenario, machine)
    after = judgements(machine.world, machine.library)
    assert after[0] == after[1]
    assert after[0] != before[0]  # the run changed what holds


def test_a_check_reads_a_handful_of_statements() -> None:
    machine = prepare(load_scenario(SCENARIOS / "thesis-1-no-disturbance.toml"))
    w, lib = machine.world, machine.library
    w.ensure_inferred()
    move = lib.skill("move")
    extract = focused_graph(w, lib.graph, move.precondition, w.iri("truss"))
    assert 0 < len(extract) < len(validation_graph(w)) / 10


def test_place_reads_what_the_end_effectors_hold_not_the_greenhouse() -> None:
    machine = prepare(load_scenario(SCENARIOS / "harvest-1-clean.toml"))
    run_scenario(load_scenario(SCENARIOS / "harvest-1-clean.toml"), machine)
    w, lib = machine.world, machine.library
    extract = focused_graph(w, lib.graph, lib.skill("place").precondition, w.iri("box"))
    assert 0 < len(extract) < len(validation_graph(w)) / 10
    assert (w.iri("gripper"), AGK.partOf, w.iri("robot")) in extract


def test_a_check_on_reach_and_accuracy_reads_the_robot_target_relation_not_the_greenhouse() -> None:
    machine = prepare(load_scenario(SCENARIOS / "uncertainty-coarse-to-fine.toml"))
    run_scenario(load_scenario(SCENARIOS / "uncertainty-coarse-to-fine.toml"), machine)
    w, lib = machine.world, machine.library
    approach = lib.skill("approach")
    extract = focused_graph(w, lib.graph, approach.precondition, w.iri("truss"))
    assert 0 < len(extract) < len(validation_graph(w)) / 10
    assert any(p == AGK.currentSigma for _, p, _ in extract) and any(p == AGK.reach for _, p, _ in extract)
