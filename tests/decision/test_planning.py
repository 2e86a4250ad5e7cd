"""Planner mode: plans composed by a planner from the skills' own conditions, failures recorded and
respected on replanning, tasks as graphs, harvesting, PDDL export, explanations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rdflib import RDF, Graph, Literal, URIRef
from rdflib.collection import Collection
from rdflib.namespace import PROV

from agrikb.cli import main
from agrikb.decision import planning
from agrikb.decision.formulas import Atom, parse
from agrikb.errors import InputError, IntegrityError
from agrikb.kb.namespace import AGK, ID
from agrikb.kb.provenance import Measured
from agrikb.kb.world import ASSERTED, PROVENANCE, WorldModel
from agrikb.resources import data_dir
from agrikb.sim.scenario import load_scenario, prepare, run_scenario
from agrikb.skills.library import SKILL, SkillLibrary

from ..data import edited_scenario

SCENARIOS = Path(str(data_dir("scenarios")))
WORLDS = SCENARIOS / "worlds"
S3 = "thesis-3-spatial-occlusion.toml"


def _plan_in_file(label: str) -> list[str]:
    """A hand-written plan of thesis-task.ttl, as ``skill target`` strings (to compare with)."""
    g = Graph().parse(WORLDS / "thesis-task.ttl")
    from rdflib import RDFS

    plan = next(g.subjects(RDFS.label, Literal(label)))
    return [f"{g.value(a, AGK.skill).fragment} {g.value(a, AGK.actionTarget).split('/')[-1]}"
            for a in Collection(g, g.value(plan, AGK.actions))]


@pytest.fixture
def reach() -> tuple[WorldModel, SkillLibrary, list[planning.Goal]]:
    """The thesis' prior world with the task only (no plan in any file)."""
    world = WorldModel()
    world.load(WORLDS / "thesis-prior.ttl")
    world.load(WORLDS / "reach-task.ttl")
    library = SkillLibrary.load()
    library.attach(world)
    return world, library, _goals(world, library, "reach the truss")


def _goals(world: WorldModel, library: SkillLibrary, label: str) -> list[planning.Goal]:
    row = next(r for r in world.select("tasks") if str(r.label) == label)
    return planning.task_goals(world, library, planning.Domain(library), row.task, world.name(row.object),
                               row.desired)


def _fail(world: WorldModel, library: SkillLibrary, skill: str, target: str) -> None:
    """A failed execution of ``skill`` on ``target``, recorded as the machine records it."""
    execution = world.record_execution(library.skill(skill).iri, target, "robot", outcome="failed")
    planning.record_failure(world, library.skill(skill), target, "robot", execution)


def _move(world: WorldModel, library: SkillLibrary, target: str) -> None:
    """A successful move to ``target`` (the world model as E leaves it)."""
    execution = world.record_execution(library.skill("move").iri, target, "robot", instruments=["encoders"])
    world.shift("robot", world.relation("robot", target).vector, execution=execution, skip=[target])
    world.set_relation("robot", target, np.zeros(3), Measured(execution))


# --------------------------------------------------------------------------------------- plans A and B


def test_plan_a_comes_from_the_planner(reach) -> None:
    world, library, goals = reach
    proposal = planning.plan(world, library, goals)
    assert proposal.solved
    assert [str(s) for s in proposal.steps] == ["look truss", "move truss"]
    assert [str(s) for s in proposal.actions] == _plan_in_file("A") == ["move truss"]
    assert proposal.cost == 3


def test_after_a_blocked_move_the_planner_tries_another_way_then_a_derived_object(reach) -> None:
    world, library, goals = reach
    world.set_relation("robot", "stem", [2, 4, 0], Measured(world.record_execution(SKILL.look, "stem", "robot")))
    world.derive("robot", "truss")
    _fail(world, library, "move", "truss")
    # Not that move from where it failed; to the truss only from an object connected to it or after
    # a motion of the plan: the stem is located, and from there the way may be free.
    proposal = planning.plan(world, library, goals)
    assert [(str(s), s.place) for s in proposal.steps] == [("move stem", "elsewhere"), ("move truss", "stem")]
    assert any("(moved) by step 1 (move stem)" in r for r in proposal.reasons)
    _fail(world, library, "move", "stem")
    # No detection skill applies to the peduncle, but robot-stem and stem-peduncle are known: the
    # machine derives robot-peduncle (plan:derive), and the peduncle is connected to the truss.
    proposal = planning.plan(world, library, goals)
    assert [(str(s), s.place) for s in proposal.steps] == [
        ("derive peduncle", "elsewhere"), ("move peduncle", "elsewhere"), ("move truss", "peduncle")]
    assert [str(s) for s in proposal.actions] == ["move peduncle", "move truss"]
    assert any("derive peduncle from elsewhere (cost 0)" in r and "(relates stem peduncle) now" in r
               for r in proposal.reasons)
    _fail(world, library, "move", "peduncle")
    proposal = planning.plan(world, library, goals)
    assert not proposal.solved and [g.label for g in proposal.unreachable] == ["'the robot is at the object' (truss)"]


def test_without_the_failure_the_same_state_gives_the_shorter_plan(reach) -> None:
    world, library, goals = reach
    world.set_relation("robot", "stem", [2, 4, 0], Measured(world.record_execution(SKILL.look, "stem", "robot")))
    world.derive("robot", "truss")
    assert [str(s) for s in planning.plan(world, library, goals).steps] == ["move truss"]


# --------------------------------------------------------------------------------------- replanning


def test_a_failure_is_a_fact_with_provenance(reach) -> None:
    world, library, _ = reach
    _fail(world, library, "move", "truss")
    failure = ID["failure/robot/1"]
    a, p = world.graph(ASSERTED), world.graph(PROVENANCE)
    assert (failure, RDF.type, AGK.SkillFailure) in a
    assert a.value(failure, AGK.failedSkill) == SKILL.move
    assert a.value(failure, AGK.failedTarget) == world.iri("truss")
    assert a.value(failure, AGK.failedAt) is None, "the robot was at no known object"
    execution = p.value(failure, PROV.wasGeneratedBy)
    assert str(p.value(execution, AGK.outcome)) == "failed"
    assert p.value(failure, PROV.wasAttributedTo) == world.iri("robot")
    assert p.value(failure, PROV.generatedAtTime) is not None
    facts = planning.state(world, library, planning.Domain(library), "robot")
    assert Atom("blocked", ("move", "truss", "elsewhere")) in facts
    assert Atom("failed-recently", ("move", "truss")) in facts


def test_the_next_plan_respects_a_failure_until_the_robot_moves(reach) -> None:
    world, library, goals = reach
    world.set_relation("robot", "stem", [2, 4, 0], Measured(world.record_execution(SKILL.look, "stem", "robot")))
    world.derive("robot", "truss")
    _fail(world, library, "move", "truss")
    assert "move truss" not in [f"{s} {s.place}" for s in planning.plan(world, library, goals).steps]
    _move(world, library, "stem")
    facts = planning.state(world, library, planning.Domain(library), "robot")
    assert Atom("failed-recently", ("move", "truss")) not in facts, "the robot has moved since"
    assert Atom("blocked", ("move", "truss", "elsewhere")) in facts, "that motion, from there, stays blocked"
    proposal = planning.plan(world, library, goals)
    assert [(str(s), s.place) for s in proposal.steps] == [("move truss", "stem")]
    assert any("the robot has moved since" in r for r in proposal.reasons)


def test_a_failure_from_the_place_the_robot_is_at_rules_the_skill_out_there(reach) -> None:
    world, library, goals = reach
    world.set_relation("robot", "stem", [2, 4, 0], Measured(world.record_execution(SKILL.look, "stem", "robot")))
    world.derive("robot", "truss")
    _move(world, library, "stem")
    _fail(world, library, "move", "truss")  # now from the stem
    assert ID["failure/robot/1"] in world.graph(ASSERTED).subjects(AGK.failedAt, world.iri("stem"))
    steps = planning.plan(world, library, goals).steps
    assert ("move truss", "stem") not in [(str(s), s.place) for s in steps]
    assert steps[-1].place == "peduncle", "reached along the plant"


@pytest.fixture(scope="module")
def planner_runs() -> dict:
    names = ["planner-1-no-disturbance.toml", "planner-2-visual-occlusion.toml", "planner-3-spatial-occlusion.toml",
             "planner-4-stem-obstruction.toml", "harvest-1-clean.toml", "harvest-2-disturbed.toml",
             "harvest-3-impossible.toml"]
    return {n.split("-")[0] + "-" + n.split("-")[1]: run_scenario(load_scenario(SCENARIOS / n)) for n in names}


@pytest.mark.parametrize("name", ["planner-1", "planner-2", "planner-3", "planner-4"])
def test_planner_mode_reaches_the_truss_in_the_thesis_scenarios(planner_runs, name) -> None:
    res = planner_runs[name]
    assert res.mode == "planner"
    assert res.run.outcome == "success" and res.met is True, res.mismatches
    assert res.run.steps[0].query == "G" and res.run.steps[0].plan == "move truss"


def test_scenario_4_goes_to_the_truss_from_the_stem_and_never_meets_the_intertwined_plant(planner_runs) -> None:
    steps = planner_runs["planner-4"].run.steps
    plans = [(s.step, s.plan) for s in steps if s.query == "G"]
    assert plans == [(1, "move truss"), (12, "move stem, move truss")]
    why = " ".join(steps[11].reasons)
    assert "move truss from stem" in why and "(moved) by step 1 (move stem)" in why
    assert "move on truss failed" in why and "the robot has not moved since" in why
    assert not [s for s in steps if s.skill == "follow"], "the stem is never followed"
    assert [f for f in steps[11].facts if "failure" in str(f)] == [ID[f"failure/robot/{i}"] for i in (1, 2)]


def test_thesis_files_in_planner_mode_meet_outcome_and_values() -> None:
    sc = load_scenario(SCENARIOS / S3)
    res = run_scenario(sc, prepare(sc, planner=True))
    assert res.mode == "planner" and res.run.outcome == "success"
    assert len(res.run.steps) == 16, "not the thesis' 23: its step expectations are not held against it"
    # The planner goes to the stem and straight on to the truss: it never shakes the stem, so the
    # thesis' measured robot-peduncle and its robot-truss derived along it are not in its run.
    assert res.mismatches == [
        "relation robot - peduncle: not in the world model",
        "relation robot - truss: no derived value [1.0, -1.0, -0.5] (has: [0.0, 0.0, 0.0] measured, [1.0, -1.0, 3.5] "
        "derived, [3.0, 3.0, 3.5] derived)"]


def test_thesis_mode_records_no_failures_and_keeps_its_trace() -> None:
    res = run_scenario(load_scenario(SCENARIOS / "thesis-4-stem-obstruction.toml"))
    assert res.mode == "thesis" and res.met is True and len(res.run.steps) == 27
    assert not list(res.world.graph(ASSERTED).subjects(RDF.type, AGK.SkillFailure))


def test_nothing_works_in_planner_mode_says_what_cannot_be_reached() -> None:
    sc = load_scenario(SCENARIOS / "nothing-works.toml")
    res = run_scenario(sc, prepare(sc, planner=True))
    assert res.run.outcome == "failed" and res.met is True
    last = res.run.steps[-1]
    assert last.query == "G" and last.conclusion == "no"
    assert "no plan reaches 'the robot is at the object' (truss)" in res.run.reason
    assert any("look on stem failed" in r for r in last.reasons)


# --------------------------------------------------------------------------------------- harvesting


def test_harvest_in_a_clean_world() -> None:
    sc = load_scenario(SCENARIOS / "harvest-1-clean.toml")
    machine = prepare(sc)
    res = run_scenario(sc, machine)
    assert res.run.outcome == "success" and res.met is True, res.mismatches
    world = res.world
    assert res.run.steps[0].plan == "move truss, grasp truss, cut truss, move box, place box"
    assert world.is_a("truss", AGK.PlantOrgan)
    assert (world.iri("truss"), AGK.connects, world.iri("box")) in world.graph(ASSERTED)
    assert world.graph(ASSERTED).value(world.iri("truss"), AGK.attachedTo) is None, "cut off its plant"
    assert world.relation("gripper", "truss", "topological") is None, "released"
    assert (world.iri("box"), AGK.connects, world.iri("ground")) in world.graph(ASSERTED), "the invariant"
    assert "truss" not in world.parts("plant"), "no longer part of the plant"
    sim = machine.executor  # the truth: the truss travelled in the gripper and lies in the box
    assert np.allclose(sim.where("truss"), sim.where("box")) and not sim.held
    assert frozenset(("truss", "box")) in sim.connections and frozenset(("truss", "peduncle")) not in sim.connections


def test_harvest_past_the_thesis_disturbances(planner_runs) -> None:
    res = planner_runs["harvest-2"]
    assert res.run.outcome == "success" and res.met is True, res.mismatches
    assert [s.plan for s in res.run.steps if s.query == "G"] == [
        "move truss, grasp truss, cut truss, move box, place box",
        "move box, move truss, grasp truss, cut truss, move box, place box"]


def test_an_impossible_harvest_names_the_condition_and_the_missing_tool(planner_runs) -> None:
    res = planner_runs["harvest-3"]
    assert res.run.outcome == "failed" and res.met is True
    assert res.run.reason == "harvest the truss: no plan reaches 'the truss is in a box' (truss)"
    step = res.run.steps[0]
    assert step.query == "G" and step.conclusion == "no"
    assert "cut cannot run: the robot has no tool of class Cutter" in step.reasons


def test_the_invariant_is_checked_at_the_start() -> None:
    sc = load_scenario(SCENARIOS / "harvest-1-clean.toml")
    machine = prepare(sc)
    machine.world.disconnect("box", "ground")
    run = machine.run()
    assert run.outcome == "failed" and run.steps == []
    assert "invariant does not hold at the start" in run.reason and "ground" in run.reason


def test_the_invariant_is_a_precondition_of_every_planned_action() -> None:
    sc = load_scenario(SCENARIOS / "harvest-1-clean.toml")
    machine = prepare(sc, planner=True)
    world, library = machine.world, machine.library
    world.disconnect("box", "ground")
    proposal = planning.plan(world, library, machine.goals())
    assert not proposal.solved
    assert "cannot be reached: 'the box stays on the ground' (box)" in proposal.reasons


def test_a_new_skill_as_data_only_changes_the_plan(tmp_path: Path) -> None:
    skill = tmp_path / "pick.ttl"
    skill.write_text("""
@prefix agk:   <https://w3id.org/agrikb/ontology#> .
@prefix cond:  <https://w3id.org/agrikb/conditions#> .
@prefix plan:  <https://w3id.org/agrikb/planning#> .
@prefix sh:    <http://www.w3.org/ns/shacl#> .
@prefix rdfs:  <http://www.w3.org/2000/01/rdf-schema#> .
@prefix ex:    <https://example.org/skills#> .
ex:pick a agk:ActionSkill ; rdfs:label "pick" ;
    agk:appliesTo agk:Truss ; agk:obtains agk:HoldsTarget, agk:DetachesTarget ;
    agk:usesTool agk:Gripper ; plan:cost 1 ;
    agk:precondition ex:pick-pre ; agk:postcondition ex:pick-post .
ex:pick-pre a sh:NodeShape ; sh:node cond:RobotAtFocus, cond:AttachedToPlant .
ex:pick-post a sh:NodeShape ; sh:node cond:HeldByRobot, cond:Detached .
""")
    text = (SCENARIOS / "harvest-3-impossible.toml").read_text()  # no cutter: cut cannot run, pick can
    text = text.replace('"worlds/', f'"{WORLDS.as_posix()}/').replace('mode = "planner"',
                                                                     f'mode = "planner"\nskills = ["{skill}"]')
    text = text[:text.index("[expect]")]
    f = tmp_path / "pick.toml"
    f.write_text(text)
    res = run_scenario(load_scenario(f))
    assert res.run.outcome == "success", res.run.reason
    assert res.run.steps[0].plan == "move truss, pick truss, move box, place box"
    assert (res.world.iri("truss"), AGK.connects, res.world.iri("box")) in res.world.graph(ASSERTED)


# --------------------------------------------------------------------------------------- PDDL


def test_the_problem_as_fast_downward_is_given_it_is_unified_plannings_own(reach) -> None:
    """Built with its fluents false unless set, a problem gives the solver the same PDDL, with a
    goal action added as up-fast-downward adds it, and the same kind as unified-planning's own
    class would: only the work of listing every false grounding is left out."""
    from unified_planning.io import PDDLWriter
    from unified_planning.model import Problem
    from up_fast_downward.utils import introduce_artificial_goal_action

    world, library, goals = reach
    _fail(world, library, "look", "truss")  # a state with a failure in it, and a goal the look does not reach
    problem = planning.compile_problem(world, library, goals).problem
    assert type(problem) is not Problem
    own = Problem.clone(problem)  # unified-planning's own class, the same content
    assert type(own) is Problem
    for ours, theirs in ((problem, own), (introduce_artificial_goal_action(problem)[0],
                                          introduce_artificial_goal_action(own)[0])):
        assert type(ours) is not Problem and type(theirs) is Problem
        assert PDDLWriter(ours).get_problem() == PDDLWriter(theirs).get_problem()
        assert PDDLWriter(ours).get_domain() == PDDLWriter(theirs).get_domain()
        assert ours.kind == theirs.kind
        assert "(:init" in PDDLWriter(ours).get_problem()
    true = {str(f) for f, v in own.initial_values.items() if v.is_true()}
    assert true == {str(f) for f in problem.initial_values} and true, "the true facts, all of them"


def test_the_strips_problem_pyperplan_is_given_starts_where_the_problem_does(reach) -> None:
    """Compiled down to positive STRIPS, each negative condition becomes a fact of its own that is
    true wherever the fluent is false: the same whatever class the problem was built with."""
    import dataclasses

    from unified_planning.model import Problem

    world, library, goals = reach
    compiled = planning.compile_problem(world, library, goals)
    ours, _ = planning.strips(compiled)
    theirs, _ = planning.strips(dataclasses.replace(compiled, problem=Problem.clone(compiled.problem)))
    def start(p: Problem) -> set[str]:
        return {str(f) for f, v in p.initial_values.items() if v.is_true()}

    assert start(ours) == start(theirs)
    assert len(start(ours)) > len(start(Problem.clone(compiled.problem))), "the negated facts are true too"


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
@pytest.mark.filterwarnings("ignore:We cannot establish whether Fast Downward:UserWarning")
def test_pddl_export_reads_back_and_gives_the_same_plan(tmp_path: Path, capsys) -> None:
    scenario = SCENARIOS / "harvest-1-clean.toml"
    assert main(["pddl", "--scenario", str(scenario), "--out", str(tmp_path)]) == 0
    domain, problem = tmp_path / "domain.pddl", tmp_path / "problem.pddl"
    assert "(:action place" in domain.read_text() and "(:init" in problem.read_text()
    from agrikb.decision.pddl import compile_for, read_back

    parsed = read_back(domain, problem)
    planning.environment()
    from unified_planning.shortcuts import OneshotPlanner

    with OneshotPlanner(name=planning.ENGINE) as planner:
        result = planner.solve(parsed)
    assert result.status.name in planning.SOLVED
    compiled = compile_for(prepare(load_scenario(scenario), planner=True))
    again = [str(s) for s in planning.map_back(compiled, result.plan)]
    assert again == [str(s) for s in planning.solve(compiled)]
    assert again == ["look truss", "move truss", "grasp truss", "cut truss", "move box", "place box"]


# --------------------------------------------------------------------------------------- explanations


def test_explain_prints_the_facts_of_every_step_and_their_origins(capsys) -> None:
    code = main(["scenarios", "run", "--explain", str(SCENARIOS / "planner-2-visual-occlusion.toml")])
    out = capsys.readouterr().out
    assert code == 0
    assert "| failure: look on truss with the robot at no known object" in out
    assert "| peduncle -> truss [1.0, -1.0, -0.5] (revision 1, nominal" in out
    assert "prior knowledge from thesis-prior.ttl" in out
    assert "measured by look on stem, run by robot with camera" in out
    assert "| 2. move truss from elsewhere (cost 2)" in out


def test_explain_in_json(capsys) -> None:
    import json

    code = main(["scenarios", "run", "--json", "--explain", str(SCENARIOS / "thesis-1-no-disturbance.toml")])
    doc = json.loads(capsys.readouterr().out.splitlines()[0])
    assert code == 0 and doc["mode"] == "thesis"
    c = doc["steps"][2]
    assert c["query"] == "C" and c["facts"] == [str(ID["relation/topographic/robot/truss/value/1"])]
    assert c["explanation"][0].startswith("robot -> truss [3.0, 3.0, 3.5] (revision 1, measured")


# --------------------------------------------------------------------------------------- data errors


def test_malformed_formulas_are_named() -> None:
    with pytest.raises(InputError, match="missing '\\)'"):
        parse("(and (at ?x)", "here")
    with pytest.raises(InputError, match="'not' takes exactly one formula"):
        parse("(not (a) (b))", "here")
    assert str(parse("(or (not (at ?from)) (connected ?from ?target))", "here")) == \
        "(or (not (at ?from)) (connected ?from ?target))"


def test_a_skill_whose_conditions_have_no_planning_meaning_is_refused(tmp_path: Path) -> None:
    skill = tmp_path / "odd.ttl"
    skill.write_text("""
@prefix agk: <https://w3id.org/agrikb/ontology#> .
@prefix sh:  <http://www.w3.org/ns/shacl#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
@prefix ex:  <https://example.org/skills#> .
ex:odd a agk:ActionSkill ; rdfs:label "odd" ; agk:appliesTo agk:Truss ;
    agk:precondition ex:odd-pre .
ex:odd-pre a sh:NodeShape ; rdfs:label "something unmapped" ; sh:property [ sh:path agk:name ; sh:minCount 1 ] .
""")
    with pytest.raises(IntegrityError, match="something unmapped.*no planning meaning"):
        planning.Domain(SkillLibrary.load([skill]))


def test_the_abstract_state_is_the_same_on_the_rdflib_reference(planner_runs) -> None:
    """The planning queries (failures, times, class filters) mean the same on rdflib's engine as on
    Oxigraph's (the default store the planner runs were made on)."""
    sc = load_scenario(SCENARIOS / "planner-4-stem-obstruction.toml")
    ox = run_scenario(sc, prepare(sc, "memory:rdflib"))
    assert ox.met is True, ox.mismatches
    mem = planner_runs["planner-4"]
    domain = planning.Domain(SkillLibrary.load())
    for res in (mem, ox):
        res.world.refresh()
    facts = [planning.state(res.world, SkillLibrary.load(), domain, "robot") for res in (mem, ox)]
    assert facts[0] == facts[1]
    assert not [a for a in facts[0] if a.predicate == "failed-recently"], "the robot moved after every failure"
    assert {a for a in facts[0] if a.predicate == "blocked"} == {
        Atom("blocked", ("look", "truss", "elsewhere")), Atom("blocked", ("move", "truss", "elsewhere"))}
    assert Atom("at", ("truss",)) in facts[0]


@pytest.mark.parametrize("case", ["missing", "malformed", "unwritable"])
def test_pddl_refuses_bad_input_with_one_message_and_writes_nothing(tmp_path: Path, capsys, case: str) -> None:
    scenario, out = SCENARIOS / "planner-1-no-disturbance.toml", tmp_path / "pddl"
    if case == "missing":
        scenario = tmp_path / "nowhere.toml"
    elif case == "malformed":
        scenario = tmp_path / "broken.toml"
        scenario.write_text('name = "x"\nworld = [', encoding="utf-8")
    else:
        (tmp_path / "a-file").write_text("", encoding="utf-8")
        out = tmp_path / "a-file" / "pddl"
    code = main(["pddl", "--scenario", str(scenario), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and str(scenario if case != "unwritable" else out) in err
    assert "Traceback" not in err
    assert not (tmp_path / "pddl").exists()


def test_the_planner_leaves_the_working_directory_alone(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # Fast Downward writes its translation to output.sas in the working directory: two robots
    # planning in one directory would read each other's problems. Each solve runs in a directory
    # of its own, so a working directory where that file cannot be written changes nothing.
    monkeypatch.chdir(tmp_path)
    (tmp_path / "output.sas").mkdir()
    sc = load_scenario(SCENARIOS / "planner-1-no-disturbance.toml")
    result = run_scenario(sc, prepare(sc))
    assert result.met is True, result.mismatches
    assert [p.name for p in tmp_path.iterdir()] == ["output.sas"]


def _harvest_in_greenhouse(tmp_path: Path, plants: int) -> tuple[WorldModel, SkillLibrary, list[planning.Goal]]:
    """harvest-1's world with ``plants`` generated plants beside it, on the greenhouse and ground."""
    from agrikb.sim.generate import generate

    world = WorldModel()
    for name in ("thesis-prior.ttl", "thesis-plant.ttl", "cutter.ttl", "harvest-task.ttl"):
        world.load(WORLDS / name)
    world.load(generate(tmp_path / "plants.ttl", plants, seed=3, progress=False, header=False))
    library = SkillLibrary.load()
    library.attach(world)
    return world, library, _goals(world, library, "harvest the truss")


def test_the_planning_problem_holds_the_task_neighbourhood_not_the_greenhouse(tmp_path: Path) -> None:
    world, library, goals = _harvest_in_greenhouse(tmp_path, 3)
    domain = planning.Domain(library)
    scope = planning.neighbourhood(world, domain, goals)
    # The truss, what it hangs from and what stands on or hangs from that (three hops), the box and
    # what it stands on (one hop), the robot and its parts.
    assert {"truss", "peduncle", "stem", "pot", "wire", "box", "ground", "robot", "gripper", "cutter",
            "camera"} <= scope
    assert not any(n.endswith(("-p0", "-p1", "-p2")) or "-p0-" in n or "-p1-" in n or "-p2-" in n for n in scope)
    compiled = planning.compile_problem(world, library, goals, domain=domain)
    assert compiled.scope == scope
    assert set(compiled.objects.values()) - set(domain.schemas) == scope | {planning.ELSEWHERE}
    assert all(a in scope or a == planning.ELSEWHERE for atom in compiled.facts for a, kind in
               zip(atom.args, domain.predicates[atom.predicate].types, strict=True) if kind == "thing")


def test_a_plan_from_the_neighbourhood_is_the_plan_from_the_whole_world_model(tmp_path: Path) -> None:
    world, library, goals = _harvest_in_greenhouse(tmp_path, 2)
    domain = planning.Domain(library)
    near = planning.solve(planning.compile_problem(world, library, goals, domain=domain))
    whole = planning.solve(planning.compile_problem(world, library, goals, domain=domain, whole=True))
    assert near is not None and whole is not None
    assert [(str(s), s.place) for s in near] == [(str(s), s.place) for s in whole] == [
        ("look truss", "elsewhere"), ("move truss", "elsewhere"), ("grasp truss", "truss"), ("cut truss", "truss"),
        ("move box", "truss"), ("place box", "box")]


def test_the_neighbourhood_depth_is_one_whole_number_of_data(tmp_path: Path) -> None:
    extra = tmp_path / "depth.ttl"
    extra.write_text("@prefix plan: <https://w3id.org/agrikb/planning#> .\nplan:Neighbourhood plan:depth 5 .\n",
                     encoding="utf-8")
    with pytest.raises(IntegrityError, match=r"plan:Neighbourhood plan:depth has 2 values \(3, 5\); give one"):
        planning.Domain(SkillLibrary.load([extra]))


RIPENESS = """@prefix agk: <https://w3id.org/agrikb/ontology#> .
@prefix plan: <https://w3id.org/agrikb/planning#> .
@prefix skill: <https://w3id.org/agrikb/skills#> .
@prefix sh: <http://www.w3.org/ns/shacl#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
@prefix xsd: <http://www.w3.org/2001/XMLSchema#> .
@prefix ex: <https://example.org/ripeness#> .

# A planning predicate in the file's own namespace, with its query in place.
ex:ripe a plan:Predicate ; plan:arguments ( plan:Thing ) ;
    plan:select \"\"\"PREFIX ex: <https://example.org/ripeness#>
SELECT ?a WHERE {
  # VALUES ?a $scope
  ?a ex:ripeness ?r . FILTER (?r >= 0.8)
}\"\"\" .

# Grasp only a ripe truss: a condition shape with its planning meaning, added to grasp's precondition.
ex:Ripe a sh:NodeShape ; rdfs:label "the truss is ripe" ;
    sh:property [ sh:path ex:ripeness ; sh:minInclusive 0.8 ; sh:minCount 1 ; sh:message "not ripe" ] ;
    plan:holds "(ripe ?target)" .
skill:grasp-pre sh:node ex:Ripe .
"""


def test_a_skill_file_declares_a_planning_predicate_in_its_own_namespace(tmp_path: Path) -> None:
    extension = tmp_path / "ripeness.ttl"
    extension.write_text(RIPENESS, encoding="utf-8")
    library = SkillLibrary.load([extension])
    domain = planning.Domain(library)
    assert domain.predicates["ripe"].text is not None
    world = WorldModel()
    for name in ("thesis-prior.ttl", "thesis-plant.ttl", "cutter.ttl", "harvest-task.ttl"):
        world.load(WORLDS / name)
    library.attach(world)
    goals = planning.task_goals(world, library, domain, next(iter(world.select("tasks"))).task, "truss",
                                next(iter(world.select("tasks"))).desired)
    unripe = planning.plan(world, library, goals, domain=domain)
    assert not unripe.solved, "grasp needs a ripe truss, and nothing makes one ripe"
    world.assert_facts([(world.iri("truss"), URIRef("https://example.org/ripeness#ripeness"), Literal(0.9))])
    assert Atom("ripe", ("truss",)) in planning.state(world, library, domain, "robot")
    ripe = planning.plan(world, library, goals, domain=domain)
    assert [str(s) for s in ripe.actions] == ["move truss", "grasp truss", "cut truss", "move box", "place box"]
    assert any("(ripe truss) now" in r for r in ripe.reasons)


def test_two_planning_predicates_of_one_name_are_refused(tmp_path: Path) -> None:
    extension = tmp_path / "twice.ttl"
    extension.write_text("@prefix plan: <https://w3id.org/agrikb/planning#> .\n@prefix ex: <https://example.org/> .\n"
                         'ex:at a plan:Predicate ; plan:arguments ( plan:Thing ) ; plan:select "SELECT ?a {}" .\n',
                         encoding="utf-8")
    with pytest.raises(IntegrityError, match="have one name, 'at'"):
        planning.Domain(SkillLibrary.load([extension]))


# --------------------------------------------------------------------------- measured qualities


def test_a_truss_is_harvested_once_measured_ripe_and_left_uncut_when_measured_unripe() -> None:
    ripe = run_scenario(load_scenario(SCENARIOS / "harvest-4-ripe.toml"))
    assert ripe.run.outcome == "success" and ripe.met is True, ripe.mismatches
    measured = [s for s in ripe.run.steps if s.measured is not None]
    assert [(s.query, s.skill, s.object) for s in measured] == [("C", "inspect", "truss")]
    assert measured[0].measured is not None and measured[0].measured["ripeness"] >= 0.8
    value = measured[0].facts[0]
    assert ripe.world.graph(PROVENANCE).value(value, PROV.wasGeneratedBy) is not None, "the value cites its execution"
    assert "measured" in measured[0].to_json()

    unripe = run_scenario(load_scenario(SCENARIOS / "harvest-5-unripe.toml"))
    assert unripe.met is True, unripe.mismatches
    assert unripe.run.cause == "unfit" and "not ripe" in unripe.run.reason
    assert not {s.query for s in unripe.run.steps} & {"D", "F"}, "nothing else is tried: no skill changes ripeness"
    sim = unripe.simulator
    assert sim is not None and frozenset(("truss", "peduncle")) in sim.connections and not sim.held, "left uncut"


def test_the_planner_counts_on_an_unknown_ripeness_but_not_on_a_measured_unripe_one() -> None:
    machine = prepare(load_scenario(SCENARIOS / "harvest-4-ripe.toml"))
    world, library = machine.world, machine.library
    unknown = planning.plan(world, library, machine.goals(), domain=machine.domain)
    assert unknown.solved and "grasp truss" in [str(s) for s in unknown.actions]
    execution = world.record_execution(SKILL.inspect, "truss", "robot", instruments=["camera"])
    world.record_quality("truss", AGK.ripeness, 0.45, Measured(execution), sigma=0.03)
    assert Atom("unripe", ("truss",)) in planning.state(world, library, machine.domain, "robot")
    assert not planning.plan(world, library, machine.goals(), domain=machine.domain).solved


@pytest.mark.parametrize(("new", "words"), [
    ("qualities = { truss = { sweetness = 0.9 } }", "[truth] qualities of 'truss': unknown quality 'sweetness'"),
    ("qualities = { truss = { ripeness = \"ripe\" } }", "[truth] ripeness of 'truss' must be a finite number"),
    ("qualities = { melon = { ripeness = 0.9 } }", "[truth] qualities of 'melon': it has no true position"),
])
def test_a_bad_true_quality_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str], new: str,
                                                    words: str) -> None:
    path = edited_scenario("harvest-4-ripe.toml", "qualities = { truss = { ripeness = 0.93 } }", new, tmp_path)
    assert main(["scenarios", "run", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0] and str(path) in err[0], err


def test_a_precondition_on_a_relation_to_another_object_is_no_quality_to_measure(tmp_path: Path,
                                                                                 capsys: pytest.CaptureFixture[str]
                                                                                 ) -> None:
    """cut needs the truss attached (an IRI-valued property): query B looks for a skill that
    measures nothing there, and the run goes on as the thesis' machine would."""
    plan = tmp_path / "cut-plan.ttl"
    plan.write_text("""@prefix agk: <https://w3id.org/agrikb/ontology#> .
@prefix skill: <https://w3id.org/agrikb/skills#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
@prefix : <https://w3id.org/agrikb/id/> .
:harvest-truss agk:initialPlan :cut-only .
:cut-only a agk:Plan ; rdfs:label "move and cut" ; agk:planFor :harvest-truss ;
    agk:actions ( [ a agk:Action ; agk:skill skill:move ; agk:actionTarget :truss ]
                  [ a agk:Action ; agk:skill skill:cut ; agk:actionTarget :truss ] ) .
""", encoding="utf-8")
    text = (SCENARIOS / "harvest-1-clean.toml").read_text(encoding="utf-8")
    text = text.replace('mode = "planner"\n', "").replace('"worlds/harvest-task.ttl"]',
                                                           f'"worlds/harvest-task.ttl", "{plan}"]')
    text = text.replace('"worlds/', f'"{SCENARIOS}/worlds/')
    text = text[:text.index("[expect]")]
    scenario = tmp_path / "cut.toml"
    scenario.write_text(text, encoding="utf-8")
    res = run_scenario(load_scenario(scenario))
    assert res.run.outcome == "failed" and res.run.cause == "no plan", res.run.reason
    assert any(s.query == "A" and s.skill == "cut" and s.conclusion == "no" for s in res.run.steps)
    assert main(["scenarios", "run", str(scenario)]) == 0
