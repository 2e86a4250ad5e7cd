"""The query machine on the thesis scenarios and beyond, through the Python API."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rdflib import RDF
from rdflib.namespace import PROV

from agrikb.decision.machine import QueryMachine
from agrikb.kb.namespace import AGK
from agrikb.kb.world import PROVENANCE
from agrikb.resources import data_dir
from agrikb.sim.scenario import SimClock, build, load_scenario, run_scenario

SCENARIOS = Path(str(data_dir("scenarios")))

# The step sequences of DESIGN.md (thesis tables 3.3-3.6), written here independently of the files.
S1 = ["A no", "B yes", "C successful", "A yes", "E successful"]
S2 = ["A no", "B yes", "C failed", "D yes", "B no", "D yes", "B yes", "C successful", "A yes", "E successful"]
S3 = S2[:9] + ["E failed", "F yes", "G no", "F yes", "G yes", "A yes", "E successful", "A no", "B yes",
               "C successful", "A yes", "E successful", "A yes", "E successful"]
S4 = S3[:20] + ["E failed", "F yes", "G no", "F yes", "G yes", "A yes", "E successful"]


def _run(name: str):  # noqa: ANN202
    return run_scenario(load_scenario(SCENARIOS / name))


@pytest.fixture(scope="module")
def results() -> dict:
    names = {"1": "thesis-1-no-disturbance.toml", "2": "thesis-2-visual-occlusion.toml",
             "3": "thesis-3-spatial-occlusion.toml", "4": "thesis-4-stem-obstruction.toml"}
    return {k: _run(v) for k, v in names.items()}


@pytest.mark.parametrize(("key", "expected"), [("1", S1), ("2", S2), ("3", S3), ("4", S4)])
def test_thesis_sequences(results: dict, key: str, expected: list[str]) -> None:
    res = results[key]
    assert [f"{s.query} {s.conclusion}" for s in res.run.steps] == expected
    assert res.run.outcome == "success"
    assert res.met is True


def test_thesis_decisions(results: dict) -> None:
    s2 = results["2"].run.steps
    assert [s.skill for s in s2 if s.query == "B" and s.conclusion == "yes"] == ["look", "look"]
    assert [s.object for s in s2 if s.query == "D"] == ["peduncle", "stem"]
    assert s2[7].relation == ("robot", "stem") and s2[7].vector == [2.0, 4.0, 0.0]
    assert s2[7].derived is not None and s2[7].derived.pop("covariance") is not None
    assert s2[7].derived == {"relation": ["robot", "truss"], "vector": [3.0, 3.0, 3.5]}
    s3 = results["3"].run.steps
    assert [s.plan for s in s3 if s.query == "G"] == [None, "B"]
    assert s3[17].skill == "shake" and s3[18].vector == [0.0, 0.0, 4.0]
    assert s3[21].relation == ("robot", "truss") and s3[21].vector == [1.0, -1.0, -0.5]
    s4 = results["4"].run.steps
    assert [s.object for s in s4[21:25] if s.query == "F"] == ["peduncle", "truss"]
    assert s4[24].plan == "A"


def test_beliefs_and_their_origins(results: dict) -> None:
    world = results["2"].world
    history = world.values("robot", "truss")
    assert [v.origin for v in history] == ["measured", "derived"]
    assert np.allclose(history[1].vector, [3, 3, 3.5]) and np.allclose(history[0].vector, 0)
    stem = world.values("robot", "stem")
    assert [v.origin for v in stem] == ["derived", "measured"], "measured by look, then shifted by the move"
    assert np.allclose(stem[0].vector, [-1, 1, -3.5])
    world3 = results["3"].world
    pedunc = [(v.origin, [float(c) for c in v.vector]) for v in world3.values("robot", "peduncle")]
    assert pedunc[-1] == ("measured", [0.0, 0.0, 4.0]), "measured by shake"
    assert pedunc[-2] == ("measured", [0.0, 0.0, 0.0]), "the robot reached it by follow"
    # Every move shifted origin-robot too: it now says the robot is at the truss's true position.
    assert np.allclose(world3.relation("origin", "robot").vector, [4, 4, 6.5])


def test_every_belief_has_a_recorded_origin(results: dict) -> None:
    world = results["4"].world
    prov = world.graph(PROVENANCE)
    for kind in ("topographic", "topological"):
        for rel in world.relations(kind):
            assert rel.origin in ("nominal", "measured", "derived"), rel.describe()
    for execution in prov.subjects(RDF.type, AGK.SkillExecution):
        assert prov.value(execution, PROV.wasAssociatedWith) is not None
        assert prov.value(execution, PROV.startedAtTime) is not None
        assert prov.value(execution, AGK.outcome) is not None


def test_the_machine_acts_on_belief_not_truth() -> None:
    sc = load_scenario(SCENARIOS / "thesis-2-visual-occlusion.toml")
    clock = SimClock()
    world, library, sim = build(sc, clock)
    # A wrong prior: the robot derives the truss where the world model says, not where it is.
    from agrikb.kb.provenance import Nominal

    world.set_relation("peduncle", "truss", [0.5, -0.5, -0.5], Nominal("a worse plant model"))
    run = QueryMachine(world, library, sim, sc.task, tick=clock.tick).run()
    derived = next(s for s in run.steps if s.derived)
    assert derived.derived["vector"] == [2.5, 3.5, 3.5]
    assert np.allclose(sim.where("robot"), [3.5, 4.5, 6.5])


def test_step_limit_ends_in_failure() -> None:
    sc = load_scenario(SCENARIOS / "thesis-4-stem-obstruction.toml")
    world, library, sim = build(sc)
    run = QueryMachine(world, library, sim, sc.task, max_steps=12).run()
    assert run.outcome == "failed"
    assert "step limit of 12" in run.reason
    assert len(run.steps) == 12


def test_a_new_skill_from_data_is_chosen() -> None:
    res = _run("extension-rfid-clip.toml")
    assert res.met is True
    assert [s.skill for s in res.run.steps if s.query == "B" and s.conclusion == "yes"] == ["look", "rfid-scan"]
    assert res.world.relation("robot", "clip") is not None


def test_nothing_works_fails_with_a_reason() -> None:
    res = _run("nothing-works.toml")
    assert res.run.outcome == "failed"
    assert "plans that failed: A, B" in res.run.reason and "replanning" in res.run.reason
    assert res.met is True


def test_expectations_that_are_not_met_say_where(tmp_path: Path) -> None:
    text = (SCENARIOS / "thesis-1-no-disturbance.toml").read_text()
    text = text.replace('"worlds/', f'"{SCENARIOS}/worlds/').replace('"A yes", "E successful"', '"A no"')
    f = tmp_path / "wrong.toml"
    f.write_text(text)
    res = run_scenario(load_scenario(f))
    assert res.met is False
    assert res.mismatches[0].startswith("step 4: expected 'A no'")


def test_without_alternatives_the_first_failure_ends_the_run_and_says_its_kind() -> None:
    from agrikb.decision.machine import Cause
    from agrikb.errors import IntegrityError
    from agrikb.sim.scenario import load_scenario, prepare

    scenario = load_scenario(Path(str(data_dir("scenarios"))) / "thesis-3-spatial-occlusion.toml")
    m = prepare(scenario)
    fixed = QueryMachine(m.world, m.library, m.executor, scenario.task, alternatives=False)
    run = fixed.run()
    # Thesis scenario 3 without its alternatives: leaves hide the truss, the look fails (step 3), and
    # no related object (D) is tried.
    assert run.outcome == "failed" and run.cause == Cause.NOT_LOCATED
    assert [f"{s.query} {s.conclusion}" for s in run.steps] == ["A no", "B yes", "C failed"]
    assert run.reason == "truss is not located, and the fixed sequence has no alternative"
    with pytest.raises(IntegrityError, match="cannot run without alternatives"):
        QueryMachine(m.world, m.library, m.executor, scenario.task, planner=True, alternatives=False)
