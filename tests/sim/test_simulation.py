"""The simulator's geometry: which segments a disturbance blocks, and what skills measure."""

from __future__ import annotations

import numpy as np
import pytest

from agrikb.errors import AgrikbError
from agrikb.kb.namespace import AGK
from agrikb.resources import data_dir
from agrikb.sim.simulation import Disturbance, Simulator
from agrikb.skills.library import SkillLibrary

DRIVE = data_dir("scenarios") / "extensions" / "drive.ttl"

THESIS = {"origin": [0, 0, 0], "robot": [1, 1, 3], "stem": [3, 5, 3], "peduncle": [3, 5, 7], "truss": [4, 4, 6.5]}


def square(kinds: set, p0=(0, 0, 0), u=(1, 0, 0), v=(0, 1, 0)) -> Disturbance:
    return Disturbance("square", frozenset(kinds), np.array(p0, float), np.array(u, float), np.array(v, float))


@pytest.fixture(scope="module")
def library() -> SkillLibrary:
    return SkillLibrary.load()


def a(*c: float) -> np.ndarray:
    return np.array(c, dtype=float)


@pytest.mark.parametrize(("start", "end", "hit"), [
    (a(0.5, 0.5, -1), a(0.5, 0.5, 1), True),      # straight through the middle
    (a(1.5, 0.5, -1), a(1.5, 0.5, 1), False),     # beside it
    (a(1, 1, -1), a(1, 1, 1), True),              # through a corner
    (a(0.5, 0.5, 0.5), a(0.5, 0.5, 2), False),    # stops short of the plane (above it)
    (a(0.5, 0.5, -1), a(0.5, 0.5, 0), True),      # ends on the plane
    (a(0.5, 0.5, 1), a(0.5, 0.5, 1), False),      # zero-length, off the plane
    (a(0.5, 0.5, 0), a(0.5, 0.5, 0), True),       # zero-length, on it
    (a(-1, 0.5, 0), a(2, 0.5, 0), True),          # lies in the plane, across it
    (a(-1, 2, 0), a(2, 2, 0), False),             # lies in the plane, beside it
    (a(-1, 0.5, 1), a(2, 0.5, 1), False),         # parallel, off the plane
])
def test_segment_crossing(start: np.ndarray, end: np.ndarray, hit: bool) -> None:
    assert square(set()).crosses(start, end) is hit


def test_thesis_disturbances_block_what_the_thesis_says(library: SkillLibrary) -> None:
    leaves = Disturbance("leaves", frozenset({AGK.VisualOcclusion}), a(3.0, 3.8, 5.4), a(0.8, -0.8, 0), a(0, 0, 0.8))
    other_stem = Disturbance("stem", frozenset({AGK.SpatialOcclusion}), a(3.0, 3.8, 4.0), a(0.8, -0.8, 0),
                             a(0, 0, 3.0))
    sim = Simulator.build(THESIS, disturbances=[leaves, other_stem],
                          connections=[("stem", "peduncle"), ("peduncle", "truss")])
    look, move, shake = (library.skill(n) for n in ("look", "move", "shake"))
    assert not sim.detect(look, "truss").success
    assert sim.detect(look, "stem").success
    assert np.allclose(sim.detect(look, "stem").vector, [2, 4, 0])
    assert not sim.act(move, "truss", [3, 3, 3.5]).success
    assert np.allclose(sim.where("robot"), [1, 1, 3]), "a blocked motion leaves the robot where it was"
    assert sim.act(move, "stem", [2, 4, 0]).success
    assert np.allclose(sim.where("robot"), [3, 5, 3])
    shaken = sim.detect(shake, "peduncle")
    assert shaken.success and np.allclose(shaken.vector, [0, 0, 4])
    assert shaken.connections == (("stem", "peduncle"),)
    assert sim.act(move, "truss", [1, -1, 3.5]).success


def test_shake_needs_the_robot_at_a_connected_object(library: SkillLibrary) -> None:
    sim = Simulator.build(THESIS, connections=[("stem", "peduncle")])
    assert not sim.detect(library.skill("shake"), "peduncle").success


def test_noise_is_seeded(library: SkillLibrary) -> None:
    look = library.skill("look")
    one = Simulator.build(THESIS, noise=0.01, seed=7).detect(look, "truss").vector
    two = Simulator.build(THESIS, noise=0.01, seed=7).detect(look, "truss").vector
    other = Simulator.build(THESIS, noise=0.01, seed=8).detect(look, "truss").vector
    assert np.array_equal(one, two)
    assert not np.array_equal(one, other)
    assert np.allclose(one, [3, 3, 3.5], atol=0.1)


@pytest.mark.parametrize("bad", [{"robot": [1, 2]}, {"robot": [1, float("nan"), 3]}, {"stem": [0, 0, 0]}])
def test_bad_truth_is_refused(bad: dict) -> None:
    with pytest.raises(AgrikbError):
        Simulator.build(bad)


def test_the_arm_reaches_only_so_far_and_the_platform_anywhere() -> None:
    extra = SkillLibrary.load([str(DRIVE)])
    sim = Simulator.build({"robot": [0, 0, 1], "box": [0, 5, 0], "truss": [0.5, 5.5, 1.2]}, reach=2.0)
    far = sim.act(extra.skill("move"), "truss", sim.where("truss") - sim.where("robot"))
    assert not far.success and "beyond the arm's reach of 2 m" in far.reason
    assert np.array_equal(sim.where("robot"), a(0, 0, 1)) and not sim.moves[-1].success, "nothing moved"
    assert sim.act(extra.skill("drive"), "box", sim.where("box") - sim.where("robot")).success, "the platform"
    near = sim.act(extra.skill("move"), "truss", sim.where("truss") - sim.where("robot"))
    assert near.success and np.allclose(sim.where("robot"), sim.where("truss"))
    with pytest.raises(AgrikbError, match="the reach must be a finite number"):
        Simulator.build({"robot": [0, 0, 0]}, reach=0.0)


def test_what_the_world_model_names_a_sighting_the_simulator_acts_on() -> None:
    lib = SkillLibrary.load([data_dir("scenarios") / "extensions" / "scan.ttl"])
    scan, move, grasp, look = (lib.skill(n) for n in ("scan", "move", "grasp", "look"))
    sim = Simulator.build({"robot": [0, 0, 0], "truss": [1, 0, 0], "truss-b": [1, 0.3, 0]},
                          classes={"truss": {AGK.Truss}, "truss-b": {AGK.Truss}}, false_rate=1.0, seed=0)
    out = sim.scan(scan, "truss", [1.0, 0, 0])
    true = sim.scans[-1]
    assert None in true and {"truss", "truss-b"} <= set(true), "seeded: both trusses and a false detection"
    with pytest.raises(AgrikbError, match="reported 3 sightings, not 1"):
        sim.name_sightings(["truss"])
    names = {"truss": "truss", "truss-b": "truss-1", None: "truss-2"}
    sim.name_sightings([names[t] for t in true])
    assert len(out.sightings) == len(true) and sim.aliases == {"truss-1": "truss-b", "truss-2": None}
    assert sim.true_name("truss-1") == "truss-b" and sim.true_name("truss-2") == "truss-2"
    sim.scan(scan, "truss", [1.0, 0, 0])
    again = sim.scans[-1]
    sim.name_sightings(["truss" if t is not None else None for t in again])
    assert ("truss", "truss-b") in sim.mistaken and sim.aliases["truss-1"] == "truss-b", "a known name is kept"
    assert np.array_equal(sim.where("truss-1"), a(1, 0.3, 0))
    assert sim.detect(look, "truss-1").success
    assert not sim.detect(look, "truss-2").success, "nothing is where a false detection was"
    assert sim.act(move, "truss-1", a(1, 0.3, 0)).success and sim.act(grasp, "truss-1", a(0, 0, 0)).success
    assert sim.held == {"truss-b"} and sim.moves[-1].target == "truss-b"
