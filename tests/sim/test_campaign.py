"""Harvest campaigns: the generated row, the policies on it, their figures, and bad campaign files."""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from agrikb.cli import main
from agrikb.decision import planning
from agrikb.decision.machine import QueryMachine
from agrikb.errors import AgrikbError, InputError, IntegrityError
from agrikb.kb.provenance import Measured
from agrikb.kb.world import WorldModel
from agrikb.sim.campaign import (
    NEVER_SEEN,
    CampaignClock,
    CampaignResult,
    Policy,
    Row,
    Truss,
    campaign_path,
    choose_next,
    generate_row,
    load_campaign,
    oracle_sequence,
    run_campaign,
)
from agrikb.skills.library import SKILL, SkillLibrary

SMALL = campaign_path("row-5")


@pytest.fixture(scope="module")
def small() -> CampaignResult:
    return run_campaign(load_campaign(SMALL))


def _survey() -> tuple[Row, SkillLibrary, WorldModel]:
    """The small campaign's row, its skills, and a world model of its survey with them beside it."""
    campaign = load_campaign(SMALL)
    row = generate_row(campaign)
    library = SkillLibrary.load(campaign.skills)
    world = WorldModel(clock=CampaignClock())
    world.load("survey", data=row.prior)
    library.attach(world)
    return row, library, world


def test_the_same_seed_gives_the_same_row() -> None:
    campaign = load_campaign(SMALL)
    a, b = generate_row(campaign), generate_row(campaign)
    assert a.prior == b.prior and a.truth() == b.truth()
    other = generate_row(dataclasses.replace(campaign, seed=campaign.seed + 1))
    assert other.prior != a.prior


def test_the_row_is_a_survey_the_world_model_loads_and_a_truth_it_does_not_see() -> None:
    row = generate_row(load_campaign(SMALL))
    world = WorldModel()
    world.load("row-5 survey", data=row.prior)
    assert len(row.trusses) == 13 and {t.plant for t in row.trusses} == set(range(5))
    missed = [t.name for t in row.trusses if not t.surveyed]
    assert missed == ["truss-p1-1", "truss-p2-0", "truss-p2-1", "truss-p3-0"], "about one in five, seeded"
    for t in row.trusses:  # every truss hangs from its peduncle on its plant's stem, its box before it
        assert row.positions[t.box][0] > row.positions[t.name][0] > row.positions[t.stem][0], "the aisle side"
        assert t.peduncle is not None and world.has_object(t.peduncle), "the survey lists every peduncle"
        if not t.surveyed:
            assert not world.has_object(t.name) and t.task not in {str(r.label) for r in world.select("tasks")}
            continue
        assert world.is_a(t.name, world.resolve_class("Truss")) and t.name in world.parts(f"plant-p{t.plant}")
        assert [r.target for r in world.path(t.stem, t.name)] == [t.peduncle, t.name]
    assert [t["surveyed"] for t in row.truth()["trusses"]].count(False) == 4
    truth = row.truth()
    assert len(truth["disturbances"]) == len(row.disturbances) > 0
    assert {k for d in truth["disturbances"] for k in d["kinds"]} == {"VisualOcclusion", "SpatialOcclusion",
                                                                     "StemObstruction"}
    # What the robot is told is the survey: a few millimetres off the truth, never the truth itself.
    surveyed = world.relation(row.trusses[0].stem, row.trusses[0].peduncle)
    assert surveyed is not None and surveyed.vector is not None
    true = row.positions[row.trusses[0].peduncle] - row.positions[row.trusses[0].stem]
    assert 0 < float(np.max(np.abs(surveyed.vector - true))) < 0.02


def test_the_small_campaign_gives_what_its_seed_must_give(small: CampaignResult) -> None:
    doc = small.to_json()
    assert (doc["campaign"], doc["seed"], doc["trusses"], doc["unsurveyed"]) == ("row-5", 5, 13, 4)
    figures = {p: {k: v[k] for k in ("harvested", "harvestable", "given_up", "discovered", "wrong_object_actions",
                                     "duplicates", "phantoms", "sim_s_per_truss", "triples_end")}
               for p, v in doc["policies"].items()}
    assert figures == {
        # Thesis mode runs out of steps on the two trusses behind another plant's stem; every plan
        # starts with a drive to the plant's box, so it never leaves with a truss it cannot place.
        # The four trusses the survey missed are found in the images that measure ripeness, and
        # harvested; the false detections made trusses that no task could start on.
        "thesis": {"harvested": 10, "harvestable": 12, "given_up": {"step limit": 2}, "discovered": 4,
                   "wrong_object_actions": 0, "duplicates": 0, "phantoms": 1, "sim_s_per_truss": 21.55,
                   "triples_end": 31810},
        "planner": {"harvested": 12, "harvestable": 12, "given_up": {}, "discovered": 4, "wrong_object_actions": 0,
                    "duplicates": 0, "phantoms": 1, "sim_s_per_truss": 16.292, "triples_end": 29230},
        # The images taken in the canopy locate the trusses around past the leaves that hide them
        # from the aisle, so the sequence meets a hidden truss only on the first plants it visits.
        "fixed": {"harvested": 8, "harvestable": 12, "given_up": {"action failed": 2, "not located": 2},
                  "discovered": 4, "wrong_object_actions": 0, "duplicates": 0, "phantoms": 2,
                  "sim_s_per_truss": 24.062, "triples_end": 25246},
        "oracle": {"harvested": 12, "harvestable": 12, "given_up": {}, "discovered": 0, "wrong_object_actions": 0,
                   "duplicates": 0, "phantoms": 0, "sim_s_per_truss": 13.0, "triples_end": None},
    }
    for p in doc["policies"].values():  # wall time: measured, so only its shape is known
        assert 0 < p["step_ms_median"] <= p["step_ms_p95"]
        assert p["ripe"] == 12 and p["unripe_harvested"] == 0


def test_what_the_survey_missed_is_found_by_the_camera_and_harvested_under_its_true_name(
        small: CampaignResult) -> None:
    missed = {t.name for t in small.row.trusses if not t.surveyed}
    for policy in (Policy.PLANNER, Policy.THESIS):
        result = small.results[policy]
        found = {o.truss: o for o in result.outcomes if o.own and not o.surveyed}
        assert set(found) == missed, policy
        assert all(o.harvested for o in found.values()) or policy == Policy.THESIS, "thesis: a step limit"
        extra = [o for o in result.outcomes if not o.own]
        assert len(extra) == result.phantoms + result.duplicates, "false detections"
        assert all(not o.harvested and not o.ripe for o in extra)
        assert all(o.truss not in {t.name for t in small.row.trusses} for o in extra)
    assert small.results[Policy.THESIS].phantoms == 1 and small.results[Policy.FIXED].phantoms == 2
    # What no scan finds is lost as never seen: the survey without the inspection's scan.
    campaign = load_campaign(SMALL)
    blind = dataclasses.replace(campaign, skills=tuple(s for s in campaign.skills if s.name != "inspect-scans.ttl"))
    result = run_campaign(blind, (Policy.FIXED,)).results[Policy.FIXED]
    lost = {o.truss for o in result.outcomes if o.reason == "never seen"}
    assert lost == missed and result.discovered == 0 and result.phantoms == 0


def test_an_unripe_truss_is_measured_and_left_by_the_robot_and_skipped_by_the_oracle(small: CampaignResult) -> None:
    unripe = [t for t in small.row.trusses if not t.ripe]
    assert [t.name for t in unripe] == ["truss-p1-2"] and unripe[0].ripeness < 0.8
    for policy, result in small.results.items():
        outcome = next(o for o in result.outcomes if o.truss == "truss-p1-2")
        assert not outcome.harvested and not outcome.ripe, policy
        assert outcome.reason == ("unripe" if policy == Policy.ORACLE else "unfit"), policy
    planner = small.results[Policy.PLANNER]
    ripe = sum(1 for t in small.row.trusses if t.ripe)
    assert sum(planner.given_up().values()) == ripe - planner.harvested == 0, "left, as it should be: not given up"
    assert small.row.truth()["trusses"][5]["ripe"] is False


def test_the_oracle_never_does_worse_than_any_policy(small: CampaignResult) -> None:
    oracle = small.results[Policy.ORACLE]
    for policy, result in small.results.items():
        assert result.harvested <= oracle.harvested, policy
    assert {o.truss: o.harvested for o in oracle.outcomes} == {t.name: t.ripe for t in small.row.trusses}


def test_policies_run_at_once_in_processes_of_their_own_give_the_same_figures(small: CampaignResult) -> None:
    told: list[tuple[Policy, str]] = []
    together = run_campaign(load_campaign(SMALL), progress=lambda p, name: told.append((p, name)), jobs=2)
    timed = ("step_ms_median", "step_ms_p95")
    figures = [{p: {k: v for k, v in f.items() if k not in timed} for p, f in r.to_json()["policies"].items()}
               for r in (small, together)]
    assert figures[0] == figures[1] and list(figures[1]) == [str(p) for p in Policy]
    for policy in Policy:
        assert [(o.truss, o.harvested, o.reason, o.sim_s) for o in together.results[policy].outcomes] == [
            (o.truss, o.harvested, o.reason, o.sim_s) for o in small.results[policy].outcomes]
        tasks = [o for o in small.results[policy].outcomes if o.reason != NEVER_SEEN]  # a task each
        assert len([name for p, name in told if p == policy]) == len(tasks)


ORPHANED = """
import sys
from agrikb.sim.campaign import campaign_path, load_campaign, run_campaign
run_campaign(load_campaign(campaign_path("row-5")), jobs=2, progress=lambda p, name: print(p, name, flush=True))
"""


def _children(pid: int) -> list[int]:
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def _running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_a_policy_whose_process_dies_is_an_error_and_ends_the_others() -> None:
    import os
    import signal

    killed: list[int] = []

    def kill_one(policy: Policy, name: str) -> None:
        if not killed:
            workers = [c for c in _children(os.getpid()) if "spawn_main" in Path(f"/proc/{c}/cmdline").read_text()]
            killed.append(workers[0])
            os.kill(workers[0], signal.SIGKILL)

    with pytest.raises(AgrikbError, match=r"policy's process ended without a result \(exit code -9\)"):
        run_campaign(load_campaign(SMALL), [Policy.THESIS, Policy.FIXED], progress=kill_one, jobs=2)
    assert killed and not [c for c in _children(os.getpid()) if "spawn_main" in Path(f"/proc/{c}/cmdline").read_text()
                           and _running(c)], "the other policy's process was ended too"


def test_the_workers_of_a_killed_campaign_end_with_it() -> None:
    parent = subprocess.Popen([sys.executable, "-c", ORPHANED], stdout=subprocess.PIPE, text=True)
    try:
        assert parent.stdout is not None and parent.stdout.readline(), "a truss done: the workers run"
        workers = [c for c in _children(parent.pid) if "spawn_main" in Path(f"/proc/{c}/cmdline").read_text()]
        assert len(workers) == 2
    finally:
        parent.kill()
        parent.wait()
    deadline = time.monotonic() + 30
    while any(_running(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(_running(w) for w in workers), "no worker goes on computing for nobody"


def test_each_harvest_is_judged_on_the_truth(small: CampaignResult) -> None:
    for policy, result in small.results.items():
        done = [o for o in result.outcomes if o.harvested]
        assert all(o.reason is None for o in done) and all(o.reason for o in result.outcomes if not o.harvested)
        assert [o.finished_s for o in result.outcomes] == sorted(o.finished_s for o in result.outcomes), policy


def test_the_fixed_sequence_stops_at_its_first_failure(small: CampaignResult) -> None:
    fixed = small.results[Policy.FIXED]
    assert set(fixed.given_up()) <= {"not located", "action failed", "gripper full"}
    planner = small.results[Policy.PLANNER]
    by_name = {o.truss: o for o in fixed.outcomes}
    rescued = [p for p in planner.outcomes if p.harvested and not by_name[p.truss].harvested]
    assert len(rescued) == 4, "the planner's alternatives harvest what the sequence cannot"


def test_the_oracle_goes_around_what_blocks_the_straight_way_and_leaves_the_simulator_alone() -> None:
    campaign = load_campaign(SMALL)
    row = generate_row(campaign)
    library = SkillLibrary.load(campaign.skills)
    world = WorldModel()
    world.load("survey", data=row.prior)
    row.classes = {n: frozenset(world.classes_of(n)) for n in row.positions if world.has_object(n)}
    blocked = next(t for t in row.trusses if any(d.name == f"another plant's stem in front of {t.name}"
                                                 for d in row.disturbances))
    sim = row.simulator()
    before = {k: v.copy() for k, v in sim.positions.items()}
    found = oracle_sequence(sim, library, blocked)
    assert found is not None
    steps, seconds = found
    # Another plant's stem stands on the line from the truss to its box, both ways: the quickest way
    # in is by the peduncle, the way out with the truss a drive (the platform goes round it).
    assert blocked.name == "truss-p0-0"
    assert [f"{s.name} {target}" for s, target in steps] == [
        "move peduncle-p0-0", "move truss-p0-0", "grasp truss-p0-0", "cut truss-p0-0", "drive box-p0", "place box-p0"]
    assert seconds == sum(s.duration or 0 for s, _ in steps)
    assert all(np.array_equal(before[k], v) for k, v in sim.positions.items()) and not sim.moves


def test_a_plan_names_only_its_own_task() -> None:
    """Thesis mode takes up a truss' hand-made plans, never those of the truss beside it."""
    row, library, world = _survey()
    t = row.surveyed[1]
    machine = QueryMachine(world, library, row.simulator(), t.task)
    rows = world.select("plans_from", {"object": world.iri(t.box), "task": machine.task.iri})
    assert sorted(str(r.label) for r in rows) == [f"A {t.name}", f"B {t.name}"], "both start with the drive"
    assert len(world.select("plans_from", {"object": world.iri(t.box)})) == 2 * sum(
        1 for u in row.surveyed if u.box == t.box)


def test_the_greenhouse_around_the_row_changes_nothing_a_policy_counts(tmp_path: Path) -> None:
    """Set among other plants (which the simulator knows nothing of), the row gives the same
    outcomes, duplicates and phantoms: the greenhouse's trusses are neither discovered nor counted."""
    from agrikb.sim.campaign import prepare_row, run_machine_policy
    from agrikb.sim.generate import generate
    campaign = load_campaign(SMALL)
    row, library = prepare_row(campaign)
    others = generate(tmp_path / "others.ttl", 3, seed=1, progress=False, header=False, first=campaign.plants)
    chosen = row.surveyed[:3]
    alone = run_machine_policy(row, library, Policy.THESIS, trusses=chosen)
    among = run_machine_policy(row, library, Policy.THESIS, trusses=chosen, beside=[others])
    assert [(o.truss, o.harvested, o.reason) for o in among.outcomes] == [
        (o.truss, o.harvested, o.reason) for o in alone.outcomes]
    assert (among.duplicates, among.phantoms, among.discovered) == (alone.duplicates, alone.phantoms,
                                                                     alone.discovered)
    assert among.triples_end > alone.triples_end, "the other plants are in the world model"


def test_campaign_run_prints_the_contract_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["campaign", "run", "row-5", "--json", "--policy", "fixed", "--policy", "oracle"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {"campaign", "seed", "trusses", "unsurveyed", "policies"}
    assert list(doc["policies"]) == ["fixed", "oracle"]
    assert set(doc["policies"]["fixed"]) == {"ripe", "harvestable", "harvested", "given_up", "unripe_harvested",
                                             "discovered", "wrong_object_actions", "duplicates", "phantoms",
                                             "sim_s_per_truss", "step_ms_median", "step_ms_p95", "triples_end"}
    assert doc["policies"]["fixed"]["harvested"] == 8 and doc["policies"]["oracle"]["harvestable"] == 12


def test_campaign_run_wants_at_least_one_job(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["campaign", "run", "row-5", "--jobs", "0"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == ["agrikb: error: --jobs 0: at least 1"]


def test_generate_writes_the_survey_and_the_truth(tmp_path: Path) -> None:
    assert main(["generate", "--campaign", "row-5", "--out", str(tmp_path)]) == 0
    survey, truth = tmp_path / "row-5-survey.ttl", tmp_path / "row-5-truth.json"
    world = WorldModel()
    world.load(survey)
    data = json.loads(truth.read_text(encoding="utf-8"))
    assert len(data["trusses"]) == 13 and all(world.has_object(t["name"]) == t["surveyed"] for t in data["trusses"])
    assert set(data["positions"]) >= {t["name"] for t in data["trusses"]}


def _small_text() -> str:
    """The small campaign's file, its skill files named by absolute path (to be written elsewhere)."""
    text = SMALL.read_text(encoding="utf-8")
    assert '"../extensions/' in text
    return re.sub(r'"(\.\./extensions/[^"]+)"', lambda m: json.dumps(str((SMALL.parent / m[1]).resolve())), text)


@pytest.mark.parametrize(("edit", "words"), [
    (("visual_occlusion = 0.3", "visual_occlusion = 1.5"), "rates.visual_occlusion must be a number from 0 to 1"),
    (("plants = 5", "plants = 0"), "plants must be a whole number of 1 or more, got 0"),
    (('"move box"', '"carry box"'), "plans.A: unknown skill 'carry'"),
    (('"grasp truss"', '"look truss"'), "plans.A: look is a detection skill"),
    (('"cut truss"', '"cut tomato"'), "plans.A: 'cut tomato' must be a skill and one of truss, peduncle, stem, box"),
    (("[prior]", "[priors]"), "the campaign: unknown key 'priors'"),
    (("seed = 5", "seed = 5.5"), "seed must be a whole number of 0 or more"),
    (("reach = 2.0", "reach = -1"), "robot.reach must be a number from 0.05 to 100, got -1"),
    (("choose_among = 3", "choose_among = 0"), "choose_among must be a whole number from 1 to 50"),
    (("missing = 0.2", "missing = 1.2"), "rates.missing must be a number from 0 to 1, got 1.2"),
    (("keeps_within = 2.0", "keeps_within = 0"), "robot.keeps_within must be a number from 0.05 to 1000, got 0"),
    (("miss = 0.05", "miss = -0.1"), "sensor.miss must be a number from 0 to 1, got -0.1"),
    (("false = 0.2", "false = true"), "sensor.false must be a number from 0 to 100, got True"),
])
def test_a_bad_campaign_file_gets_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                       edit: tuple[str, str], words: str) -> None:
    text = _small_text()
    assert edit[0] in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(edit[0], edit[1], 1), encoding="utf-8")
    with pytest.raises(InputError, match=str(bad)):
        load_campaign(bad)
    assert main(["campaign", "run", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0] and words in err[0], err


def test_a_skill_without_a_duration_cannot_run_a_campaign(tmp_path: Path) -> None:
    skill = tmp_path / "poke.ttl"
    skill.write_text("""@prefix agk: <https://w3id.org/agrikb/ontology#> .
@prefix cond: <https://w3id.org/agrikb/conditions#> .
@prefix sh: <http://www.w3.org/ns/shacl#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
@prefix ex: <https://example.org/> .
ex:poke a agk:ActionSkill ; rdfs:label "poke" ; agk:appliesTo agk:Truss ; agk:precondition ex:poke-pre .
ex:poke-pre a sh:NodeShape ; sh:node cond:KnownObject .
""", encoding="utf-8")
    bad = tmp_path / "c.toml"
    bad.write_text(_small_text().replace('skills = ["', 'skills = ["poke.ttl", "'), encoding="utf-8")
    with pytest.raises(InputError, match="skill poke has no agk:duration"):
        load_campaign(bad)


@pytest.mark.parametrize(("args", "words"), [
    (["--campaign", "row-7"], "row-7: no such campaign file (packaged: row-5, row-50)"),
    (["--campaign", "row-5", "--plants", "3"], "--plants and --campaign do not go together"),
])
def test_generate_refuses_a_bad_campaign_and_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                            args: list[str], words: str) -> None:
    assert main(["generate", *args, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert list(tmp_path.iterdir()) == []


def test_generate_wants_a_directory_for_a_campaign(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "row.ttl"
    assert main(["generate", "--campaign", "row-5", "--out", str(target)]) == 2
    assert "a directory that exists" in capsys.readouterr().err and not target.exists()


def test_planner_mode_harvests_next_the_truss_with_the_cheapest_plan_among_the_nearest() -> None:
    row, library, world = _survey()
    domain = planning.Domain(library)

    def machine_for(t: Truss) -> QueryMachine:
        return QueryMachine(world, library, row.simulator(), t.task, planner=True, domain=domain)

    # The robot stands at the first box (as a drive would have left it).
    drove = world.record_execution(SKILL.drive, "box-p0", "robot")
    world.set_relation("robot", "box-p0", [0.0, 0.0, 0.0], Measured(drove))
    where = world.offsets("robot")
    nearest, machine = choose_next(world, row.surveyed, machine_for, 1)
    assert nearest == min(row.surveyed, key=lambda t: float(np.linalg.norm(where[t.name])))
    assert machine.first_proposal is None, "the nearest by belief, nothing planned"
    chosen, machine = choose_next(world, row.surveyed, machine_for, 3)
    assert chosen == nearest and machine.first_proposal is not None, "the same cost: the nearest"
    # Once the way in to the nearest truss from the box is known to be blocked, its plan goes round
    # and costs more: a truss as near with the straight plan comes first.
    execution = world.record_execution(SKILL.move, nearest.name, "robot")
    planning.record_failure(world, library.skill("move"), nearest.name, "robot", execution)
    chosen, machine = choose_next(world, row.surveyed, machine_for, 3)
    assert chosen != nearest and machine.first_proposal is not None
    assert machine.first_proposal.cost < machine_for(nearest).propose().cost
    run = machine.run()
    assert run.steps[0].query == "G" and machine.proposals[0] is machine.first_proposal, "the plan it was chosen by"


def test_the_nearest_truss_is_ranked_on_where_the_world_model_believes_things_are() -> None:
    row = generate_row(load_campaign(SMALL))
    world = WorldModel()
    world.load("survey", data=row.prior)
    where = world.offsets("robot")
    for t in row.surveyed:  # composed over the survey: a few millimetres off the truth
        true = row.positions[t.name] - row.positions["robot"]
        assert float(np.max(np.abs(where[t.name] - true))) < 0.02
    assert np.array_equal(where["robot"], np.zeros(3)) and "origin" in where
    t = row.surveyed[0]
    near = world.offsets("robot", within=["origin", t.stem, t.peduncle, t.name])
    assert set(near) == {"robot", "origin", t.stem, t.peduncle, t.name}, "only relations between those"
    assert float(np.max(np.abs(near[t.name] - where[t.name]))) < 0.02, "the same, the other way round the survey"


def test_the_planner_drives_where_the_arm_cannot_reach_and_moves_the_arm_where_it_can() -> None:
    row, library, world = _survey()
    assert row.campaign.reach == 2.0
    domain = planning.Domain(library)
    far = next(t for t in row.surveyed if t.plant == 4)
    near = row.surveyed[0]

    def first_plan(t: Truss) -> list[str]:
        machine = QueryMachine(world, library, row.simulator(), t.task, planner=True, domain=domain)
        proposal = machine.propose()
        assert proposal.solved, t.name
        return [str(s) for s in proposal.actions]

    # From the aisle, at no known object, the arm can go nowhere: the platform drives first, to a
    # box from which the arm reaches the truss; from there on the arm alone.
    plan = first_plan(far)
    assert plan[0].startswith("drive box-p") and not any(s.startswith("drive") for s in plan[1:-1]), plan
    box = plan[0].removeprefix("drive ")
    where = world.offsets("robot")
    assert float(np.linalg.norm(where[box] - where[far.name])) <= 2.0
    assert float(np.linalg.norm(where[far.box] - where[near.name])) > 2.0, "the far box is beyond reach of the first"
    # The planner's notion of near is the believed distance within the robot's reach.
    scope = planning.neighbourhood(world, domain, QueryMachine(world, library, row.simulator(), far.task,
                                                                planner=True, domain=domain).goals())
    atoms = planning.state(world, library, domain, "robot", scope)
    for a in scope:
        for b in scope:
            if a != b and a in where and b in where:
                within = float(np.linalg.norm(where[a] - where[b])) <= 2.0
                assert (planning.Atom("near", (a, b)) in atoms) == within, (a, b)


def test_a_planning_predicate_within_a_distance_is_about_two_things(tmp_path: Path) -> None:
    f = tmp_path / "p.ttl"
    f.write_text("""@prefix agk: <https://w3id.org/agrikb/ontology#> .
@prefix plan: <https://w3id.org/agrikb/planning#> .
@prefix ex: <https://example.org/> .
ex:close a plan:Predicate ; plan:arguments ( plan:Thing ) ; plan:withinDistance agk:reach .
""", encoding="utf-8")
    with pytest.raises(IntegrityError, match="plan:withinDistance is about two things"):
        planning.Domain(SkillLibrary.load([f]))


def test_a_drive_lets_go_of_what_the_robot_could_find_again_and_keeps_what_it_could_not() -> None:
    from agrikb.skills.effects import apply, kept_within
    row, library, world = _survey()
    assert kept_within(world, "robot") == 2.0, "the survey states the campaign's keeps_within"
    looked = world.record_execution(SKILL.look, "truss-p0-0", "robot")
    first = [t.name for t in row.surveyed if t.plant == 0]
    for name in first:
        world.set_relation("robot", name, row.positions[name] - row.positions["robot"], Measured(looked))
    drive = library.skill("drive")
    execution = world.record_execution(drive.iri, "box-p4", "robot")
    with world.transaction():
        apply(world, library, drive, "box-p4", "robot", execution, row.positions["box-p4"] - row.positions["robot"])
    kept = set(world.neighbours("robot"))
    assert {f"box-p{i}" for i in range(5)} <= kept, "no detection finds a box: every box is kept, however far"
    assert not kept & set(first), "the first plant's trusses lie over 2 m behind, and a look finds them again"
    assert all(world.least_uncertain_path("robot", n) for n in first), "where they are follows from the survey"
