"""The benchmark harness (``python -m bench``): its JSON contract, its budget, and its floor.

No timing is asserted: only that every documented figure is there, as a number, for the fast path,
the floor and the reference, and that a size beyond its budget is reported instead of hanging.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest

from agrikb import Measured, WorldModel
from agrikb.skills.library import SKILL

from .conftest import ENGINES, require_engine

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ("triples", "ready_s", "peak_mib", "check_ms", "hop_ms", "path_ms", "step_ms", "absorb_ms", "retract_ms",
           "reference_retract_ms", "store_floor_s", "ready_vs_floor", "retract_vs_reference", "dict_step_ms",
           "reference_step_ms", "reference_ready_s", "step_vs_dict", "step_vs_reference", "step_vs_10",
           # the stores (bench/disk.py), in fresh processes
           "reopen_s", "import_disk_s", "import_sparql_s", "disk_peak_mib", "import_disk_vs_ready",
           "import_sparql_vs_ready", "plan_first_ms")


def bench(*args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    return subprocess.run([sys.executable, "-m", "bench", "--json", *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=900)


def number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v)


@pytest.fixture(scope="module")
def run() -> dict:
    # One repetition and the ten steps of scenario 2 (queries A to E) keep it short; the reference runs too.
    proc = bench("--sizes", "10", "--reference-max", "10", "--repeat", "1", "--step-scenarios", "thesis-2")
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1, "exactly one JSON object on stdout; progress goes to stderr"
    assert "bench [10 plants]" in proc.stderr
    return json.loads(lines[0])


def test_the_json_has_the_documented_figures_for_the_fast_path_the_floor_and_the_reference(run: dict) -> None:
    for key in ("cpu_count", "python", "platform"):
        assert run["machine"][key]
    [r] = run["results"]
    assert r["plants"] == 10 and r["error"] is None and r.get("reference_error") is None
    assert r["stores_error"] is None
    for key in FIGURES:
        assert number(r[key]), f"{key}: {r[key]!r}"
    assert r["step_vs_10"] == 1.0
    assert r["steps"] == 10 and r["reference_steps"] == 10, "scenario 2's ten steps, on both stacks"
    assert r["step_scenarios"] == r["reference_step_scenarios"] == ["thesis-2"]
    assert set(r["step_ms_by_query"]) == set("ABCDE")
    assert r["graphs"]["asserted"] > 0 and r["graphs"]["inferred"] > 0
    assert r["triples"] == sum(r["graphs"].values()) == r["reference_triples"], "both stacks hold the same world"
    for key in ("check", "hop", "path", "absorb", "ready"):
        assert number(r[f"{key}_vs_reference"]), key
    assert number(run["scenarios_s"]) and number(run["suite"]["reference_scenarios_s"])


def test_every_packaged_query_of_the_decision_loop_and_the_planner_is_measured(run: dict) -> None:
    packaged = {f.name[:-3] for f in (files("agrikb") / "queries").iterdir() if f.name.endswith(".rq")}
    measured = {q["query"] for q in run["queries"]}
    assert measured == {n for n in packaged if not n.startswith("rule_")}
    for q in run["queries"]:
        assert q["plants"] == 10 and number(q["ms"]) and q["vs_10"] == 1.0 and q["rows"] >= 0


def test_a_size_beyond_its_budget_is_reported_not_waited_for() -> None:
    proc = bench("--sizes", "10", "--budget", "1", "--reference-max", "0")
    assert proc.returncode == 1
    data = json.loads(proc.stdout)
    [r] = data["results"]
    assert r["error"] == "exceeded 1 s budget"
    assert r["step_ms"] is None and r["reference_step_ms"] is None and r["step_vs_dict"] is None
    assert data["suite"]["error"] == "exceeded 1 s budget" and data["scenarios_s"] is None


def test_the_floor_derives_what_the_world_model_derives() -> None:
    from bench.floor import DictWorld
    from bench.world import SCENARIOS

    world = WorldModel()
    world.load(SCENARIOS / "worlds" / "thesis-prior.ttl")
    run = world.record_execution(SKILL.look, "stem", "robot", instruments=["camera"])
    world.set_relation("robot", "stem", [2.0, 4.0, 0.0], Measured(run))
    floor = DictWorld.of(world)
    assert len(floor) == len(world.relations("topographic"))
    assert floor.path("robot", "truss") == [(r.source, r.target) for r in world.path("robot", "truss")]
    np.testing.assert_allclose(floor.composed("robot", "truss"), world.derive("robot", "truss").vector)
    np.testing.assert_allclose(floor.relation("truss", "peduncle"), world.relation("truss", "peduncle").vector)
    assert floor.neighbours("stem", frozenset({"robot"})) == world.neighbours("stem", excluding=["robot"])
    assert not floor.check("robot", "peduncle") and floor.derive("robot", "peduncle") is not None
    assert floor.check("robot", "peduncle")


@pytest.mark.parametrize("engine", ENGINES)
def test_the_fleet_bench_has_its_contract_and_loses_nothing(engine: str) -> None:
    require_engine(engine)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    proc = subprocess.run([sys.executable, "-m", "bench.fleet", "--json", "--engines", engine, "--plants", "5",
                           "--robots", "2", "--rounds", "3", "--views", "memory,disk"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = json.loads(proc.stdout)["results"]
    assert [(r["engine"], r["plants"], r["robots"], r["view"]) for r in rows] == [(engine, 5, 2, "memory"),
                                                                                (engine, 5, 2, "disk")]
    for row in rows:
        for key in ("remote_visible_ms", "remote_visible_p95_ms", "commits_per_s", "robot_peak_mib", "open_s"):
            assert number(row[key]), key
        assert row["double_values"] == 0 and row["lost_updates"] == 0 and row["unseen"] == 0
        assert row["whole_reads"] == 0, "each robot follows the other through the change feed"


def test_the_soak_kills_robots_and_the_server_and_loses_nothing() -> None:
    """A short soak: three robots, kills every few seconds (the server's among them, by the seed)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    proc = subprocess.run([sys.executable, "-m", "bench.soak", "--json", "--robots", "3", "--seconds", "25",
                           "--plants", "4", "--kill-every", "4", "--seed", "3"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    row = json.loads(proc.stdout)
    assert row["robot_kills"] > 0 and row["server_kills"] > 0, row
    assert row["views_equal"] == 3 and row["lost"] == 0 and row["double_values"] == 0, row
    assert row["acknowledged"] > 0, row
