"""Harvest campaigns: a generated greenhouse row, the truth the simulator holds of it and the survey
the robot starts from, harvested truss by truss by several policies on the same seed.

A campaign file (TOML, ``scenarios/campaigns/``) gives the row (plants, trusses per plant, spacing),
the rates of the disturbances of the thesis' scenarios (leaves that hide a truss, another plant's
stem in front of it, a plant intertwined with the stem), the error of the survey, the sensor's
noise and tolerance, the hand-made plans of thesis mode (templates over the truss, its peduncle,
its stem and its box) and a step limit per truss. :func:`generate_row` draws the row from the seed;
:func:`run_campaign` runs the policies of :class:`Policy` on it, each on a fresh world model and
simulator, and measures what each harvested, gave up (and why), and how long it took.

The layout, in the world frame (metres): the row runs along y, a plant every ``spacing``; each
stem stands in a pot on the ground at x = 0, its trusses hang from their peduncles on the aisle
side (+x), and each plant has a harvest box on the ground in the aisle in front of it
(x = :data:`BOX_X`). The robot's end effector starts in the aisle before the first plant. A
disturbance is a parallelogram, as in the thesis' scenarios: leaves or a stem in front of a truss
stand where the line from the plant's box to the truss crosses the plane just in front of it (a
robot coming from the aisle meets them; one at the stem, the peduncle or a truss beside it does
not); an intertwined plant crosses the stem below its lowest peduncle, in the way of a motion
along the stem.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import pickle
import signal
import statistics
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime, timedelta
from enum import StrEnum
from heapq import heappop, heappush
from multiprocessing.queues import Queue
from pathlib import Path
from queue import Empty
from typing import Any

import numpy as np
from rdflib import URIRef

from ..decision import planning
from ..decision.machine import QueryMachine, Run, Step
from ..errors import AgrikbError, InputError, UnknownTermError
from ..kb.namespace import AGK
from ..kb.world import ASSERTED, WorldModel
from ..resources import data_dir
from ..skills.effects import held_objects
from ..skills.library import Skill, SkillKind, SkillLibrary
from .scenario import check_keys, read_toml
from .simulation import Disturbance, Simulator

BOX_X = 0.6  #: where the boxes stand, across the aisle from the stems (m)
START = (0.8, -0.5, 1.0)  #: where the robot's end effector starts
STEM_HEIGHT = 0.2  #: the stem's point above its pot: where the robot looks at it and moves to
ROLES = ("truss", "peduncle", "stem", "box")  #: what a plan template's targets stand for
PREFIXES = ("@prefix agk:  <https://w3id.org/agrikb/ontology#> .\n"
            "@prefix skill: <https://w3id.org/agrikb/skills#> .\n"
            "@prefix task:  <https://w3id.org/agrikb/tasks#> .\n"
            "@prefix rdfs:  <http://www.w3.org/2000/01/rdf-schema#> .\n"
            "@prefix xsd:   <http://www.w3.org/2001/XMLSchema#> .\n"
            "@prefix :      <https://w3id.org/agrikb/id/> .\n")
RATES = ("visual_occlusion", "spatial_occlusion", "intertwined", "ripe", "missing")
DEFAULT_RATES = {"ripe": 1.0}  #: a rate the campaign file leaves out is 0, but for these
NEVER_SEEN = "never seen"  #: why a truss the survey left out was not harvested: no scan found it
RIPE = (0.85, 1.0)  #: the true ripeness of a ripe truss is drawn uniformly from this range
UNRIPE = (0.3, 0.7)  #: and that of an unripe one from this


class Policy(StrEnum):
    """Who decides, in a campaign."""

    THESIS = "thesis"  #: the query machine with the hand-made plans of each truss
    PLANNER = "planner"  #: the query machine with plans from the planner
    FIXED = "fixed"  #: the first hand-made plan as a fixed sequence: a failure ends the truss
    ORACLE = "oracle"  #: a search over the simulator's truth: what could have been harvested


@dataclass(frozen=True)
class Campaign:
    """A campaign file, checked."""

    path: Path
    name: str
    title: str
    seed: int
    plants: int
    trusses: tuple[int, int]  #: the fewest and the most trusses per plant
    spacing: float
    rates: dict[str, float]
    prior_error: float  #: the survey's standard deviation on each surveyed vector (m)
    noise: float  #: the sensor's standard deviation on each detection (m)
    tolerance: float  #: how close the robot must truly be to grasp, cut or place (m)
    max_steps: int  #: the query machine's step limit for one truss
    plans: dict[str, tuple[tuple[str, str], ...]]  #: label -> (skill, role) in order
    skills: tuple[Path, ...] = ()
    #: How far one motion of the robot's arm goes (metres; None: any distance): the survey's
    #: ``agk:reach`` of the robot, and the simulator's.
    reach: float | None = None
    #: In planner mode, how many of the nearest trusses left (by belief) are planned for, the one
    #: with the cheapest plan harvested next; 1: the nearest.
    choose_among: int = 1
    #: A scan misses an object in view with this probability (``[sensor] miss``), and reports this
    #: many false detections on average (``[sensor] false``).
    miss_rate: float = 0.0
    false_rate: float = 0.0
    #: How far from the robot the objects lie that it keeps its own relations to as it moves
    #: (``[robot] keeps_within``, the survey's ``agk:keepsWithin``; None: all of them).
    keeps_within: float | None = None


def _fail(path: Path, msg: str) -> InputError:
    return InputError(f"{path}: {msg}")


def _number(path: Path, where: str, value: Any, *, low: float = 0.0, high: float = math.inf,
            whole: bool = False) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if ok and whole:
        ok = isinstance(value, int)
    if not ok or not low <= value <= high:
        kind = "a whole number" if whole else "a number"
        span = f"from {low:g} to {high:g}" if math.isfinite(high) else f"of {low:g} or more"
        raise _fail(path, f"{where} must be {kind} {span}, got {value!r}")
    return float(value)


def load_campaign(path: str | Path) -> Campaign:
    """Read and check a campaign file: one clear :class:`InputError` naming the file and the key
    for anything wrong, a skill no skill file defines included."""
    path = Path(path)
    raw = read_toml(path, "campaign")
    top = check_keys(path, "the campaign", raw, {"name", "title", "seed", "plants", "trusses_per_plant", "spacing",
                                             "max_steps", "skills", "rates", "prior", "sensor", "plans",
                                             "choose_among", "robot"})
    name = top.get("name")
    if not isinstance(name, str) or not name.strip():
        raise _fail(path, "name must be a non-empty string")
    plants = int(_number(path, "plants", top.get("plants"), low=1, whole=True))
    lo_hi = top.get("trusses_per_plant", [3, 5])
    if not (isinstance(lo_hi, list) and len(lo_hi) == 2):
        raise _fail(path, f"trusses_per_plant must be [fewest, most], got {lo_hi!r}")
    lo, hi = (int(_number(path, "trusses_per_plant", v, low=1, high=8, whole=True)) for v in lo_hi)
    if lo > hi:
        raise _fail(path, f"trusses_per_plant: the fewest ({lo}) is more than the most ({hi})")
    rates_table = check_keys(path, "[rates]", top.get("rates", {}), set(RATES))
    rates = {k: _number(path, f"rates.{k}", rates_table.get(k, DEFAULT_RATES.get(k, 0.0)), high=1.0) for k in RATES}
    prior = check_keys(path, "[prior]", top.get("prior", {}), {"error"})
    sensor = check_keys(path, "[sensor]", top.get("sensor", {}), {"noise", "tolerance", "miss", "false"})
    robot = check_keys(path, "[robot]", top.get("robot", {}), {"reach", "keeps_within"})
    reach = _number(path, "robot.reach", robot["reach"], low=0.05, high=100.0) if "reach" in robot else None
    keeps = (_number(path, "robot.keeps_within", robot["keeps_within"], low=0.05, high=1000.0)
             if "keeps_within" in robot else None)
    skills = top.get("skills", [])
    if not (isinstance(skills, list) and all(isinstance(s, str) for s in skills)):
        raise _fail(path, "skills must be a list of skill files")
    skill_files = tuple((path.parent / s).resolve() for s in skills)
    plans_table = top.get("plans")
    if not isinstance(plans_table, dict) or not plans_table:
        raise _fail(path, "[plans] must give at least one plan (label = [\"skill role\", ...])")
    try:
        library = SkillLibrary.load(skill_files)
    except AgrikbError as e:
        raise _fail(path, f"skills: {e}") from None
    plans: dict[str, tuple[tuple[str, str], ...]] = {}
    for label, steps in plans_table.items():
        if not (isinstance(steps, list) and steps and all(isinstance(s, str) for s in steps)):
            raise _fail(path, f"plans.{label} must be a non-empty list of \"skill role\" strings")
        out = []
        for text in steps:
            parts = text.split()
            if len(parts) != 2 or parts[1] not in ROLES:
                raise _fail(path, f"plans.{label}: {text!r} must be a skill and one of {', '.join(ROLES)}")
            try:
                skill = library.skill(parts[0])
            except UnknownTermError as e:
                raise _fail(path, f"plans.{label}: {e}") from None
            if skill.kind != SkillKind.ACTION:
                raise _fail(path, f"plans.{label}: {skill.name} is a detection skill; a plan runs actions")
            out.append((skill.name, parts[1]))
        plans[label] = tuple(out)
    undated = sorted(s.name for s in library.skills.values() if s.duration is None)
    if undated:
        raise _fail(path, f"skill {undated[0]} has no agk:duration: a campaign's time is the skills' durations")
    return Campaign(path, name.strip(), str(top.get("title", name)), int(_number(path, "seed", top.get("seed", 0),
                                                                              whole=True)),
                    plants, (lo, hi), _number(path, "spacing", top.get("spacing", 0.5), low=0.2, high=5.0),
                    rates, _number(path, "prior.error", prior.get("error", 0.0), high=1.0),
                    _number(path, "sensor.noise", sensor.get("noise", 0.0), high=1.0),
                    _number(path, "sensor.tolerance", sensor.get("tolerance", 0.01), low=1e-6, high=1.0),
                    int(_number(path, "max_steps", top.get("max_steps", 80), low=1, whole=True)), plans,
                    skill_files, reach, int(_number(path, "choose_among", top.get("choose_among", 1), low=1,
                                                    high=50, whole=True)),
                    _number(path, "sensor.miss", sensor.get("miss", 0.0), high=1.0),
                    _number(path, "sensor.false", sensor.get("false", 0.0), high=100.0), keeps)


# ----------------------------------------------------------------- the row


@dataclass(frozen=True)
class Truss:
    """One truss of the row, with the objects its plans and tasks name (by the world model's
    names; for one the world model made of a scan, its peduncle may not be known)."""

    name: str
    plant: int
    peduncle: str | None
    stem: str
    box: str
    ripe: bool = True  #: the truth (the survey knows neither): whether it is to be harvested,
    ripeness: float = 1.0  #: and its ripeness, drawn from :data:`RIPE` or :data:`UNRIPE`
    surveyed: bool = True  #: whether the survey lists it (and its peduncle), or only a scan finds it

    @property
    def task(self) -> str:
        return f"harvest {self.name}"

    def role(self, role: str) -> str | None:
        return {"truss": self.name, "peduncle": self.peduncle, "stem": self.stem, "box": self.box}[role]


@dataclass
class Row:
    """A generated row: the survey the robot starts from (Turtle), and the truth."""

    campaign: Campaign
    prior: str
    positions: dict[str, np.ndarray]
    connections: list[tuple[str, str]]
    disturbances: list[Disturbance]
    trusses: list[Truss]
    classes: dict[str, frozenset[URIRef]] = field(default_factory=dict)
    #: Each plant's stem and box, by the plant's name.
    plants: dict[str, tuple[str, str]] = field(default_factory=dict)

    @property
    def surveyed(self) -> list[Truss]:
        """The trusses the survey lists (each with its harvest task), in the row's order."""
        return [t for t in self.trusses if t.surveyed]

    def truth(self) -> dict[str, Any]:
        """The truth as plain data: positions, connections and disturbances (what the simulator
        knows and the robot does not), the trusses and the objects their tasks name."""
        return {"campaign": self.campaign.name, "seed": self.campaign.seed,
                "positions": {k: [round(float(c), 6) for c in v] for k, v in sorted(self.positions.items())},
                "connections": [list(c) for c in self.connections],
                "disturbances": [{"name": d.name, "kinds": sorted(str(k).rsplit("#", 1)[-1] for k in d.kinds),
                                  "p0": d.p0.round(6).tolist(), "u": d.u.round(6).tolist(),
                                  "v": d.v.round(6).tolist()} for d in self.disturbances],
                "trusses": [{"name": t.name, "plant": t.plant, "peduncle": t.peduncle, "stem": t.stem, "box": t.box,
                             "ripe": t.ripe, "ripeness": round(t.ripeness, 6), "surveyed": t.surveyed}
                            for t in self.trusses]}

    def in_a_box(self, sim: Simulator, truss: str) -> bool:
        """Whether ``truss`` truly lies in a box (any box of the row: the task asks for a box), out of
        the gripper."""
        return truss not in sim.held and any(frozenset((truss, t.box)) in sim.connections for t in self.trusses)

    def simulator(self) -> Simulator:
        """A fresh simulator of the row's truth."""
        return Simulator.build({k: v.tolist() for k, v in self.positions.items()}, disturbances=self.disturbances,
                               connections=self.connections, seed=self.campaign.seed, noise=self.campaign.noise,
                               tolerance=self.campaign.tolerance, classes=self.classes,
                               qualities={t.name: {AGK.ripeness: t.ripeness} for t in self.trusses},
                               reach=self.campaign.reach, miss_rate=self.campaign.miss_rate,
                               false_rate=self.campaign.false_rate)


def _vec(v: np.ndarray) -> str:
    return f"agk:x {v[0]:.4f} ; agk:y {v[1]:.4f} ; agk:z {v[2]:.4f}"


def _occluder(name: str, kinds: Iterable[URIRef], box: np.ndarray, truss: np.ndarray) -> Disturbance:
    """Leaves or a stem just in front of ``truss``, where the line from its box meets them."""
    plane_x = truss[0] + 0.05
    f = (plane_x - truss[0]) / (box[0] - truss[0])
    c = truss + f * (box - truss)
    return Disturbance(name, frozenset(kinds), np.array([plane_x, c[1] - 0.1, c[2] - 0.08]),
                       np.array([0.0, 0.2, 0.0]), np.array([0.0, 0.0, 0.16]))


def generate_row(campaign: Campaign) -> Row:
    """The row of ``campaign``, drawn from its seed: the same campaign gives the same row."""
    rng = np.random.default_rng(campaign.seed)
    ripening = np.random.default_rng([campaign.seed, 1])  # its own stream: the layout does not depend on it
    surveying = np.random.default_rng([campaign.seed, 2])  # and which trusses the survey misses,
    boxes = np.random.default_rng([campaign.seed, 3])  # and the survey's error on each stem-box vector
    err = campaign.prior_error
    sigma = f' ; agk:sigma "{err:.6g}"^^xsd:double' if err > 0 else ""

    def surveyed(v: np.ndarray, errors: np.random.Generator = rng) -> np.ndarray:
        return v + (errors.normal(0.0, err, 3) if err > 0 else 0.0)

    start = np.array(START)
    positions: dict[str, np.ndarray] = {"origin": np.zeros(3), "ground": np.zeros(3), "robot": start.copy()}
    lines = [PREFIXES,
             ':greenhouse a agk:Greenhouse ; agk:name "greenhouse" .\n',
             ':ground a agk:Ground ; agk:name "ground" ; agk:partOf :greenhouse .\n',
             ':origin a agk:Origin ; agk:name "origin" .\n',
             ':robot a agk:Robot ; agk:name "robot" .\n']
    if campaign.reach is not None:
        lines.append(f':robot agk:reach "{campaign.reach:g}"^^xsd:double .\n')
    if campaign.keeps_within is not None:
        lines.append(f':robot agk:keepsWithin "{campaign.keeps_within:g}"^^xsd:double .\n')
    for part, cls in (("gripper", "Gripper"), ("cutter", "Cutter"), ("camera", "Camera"), ("encoders", "JointEncoder"),
                      ("wrist-sensor", "ForceTorqueSensor")):
        lines.append(f':{part} a agk:{cls} ; agk:name "{part}" ; agk:partOf :robot .\n')
    lines.append(f":origin--robot a agk:TopographicRelation ; agk:source :origin ; agk:target :robot ; "
                 f"{_vec(start)} .\n")
    connections: list[tuple[str, str]] = []
    disturbances: list[Disturbance] = []
    trusses: list[Truss] = []
    kinds = {"leaves": (AGK.VisualOcclusion,), "stem": (AGK.SpatialOcclusion,), "intertwined": (AGK.StemObstruction,)}
    plants: dict[str, tuple[str, str]] = {}
    before = "origin"  # the survey walks the row: each stem from the one before it, the first from the origin
    for i in range(campaign.plants):
        p = f"p{i}"
        plant, stem, pot, box = f"plant-{p}", f"stem-{p}", f"pot-{p}", f"box-{p}"
        y = i * campaign.spacing
        positions[pot] = np.array([0.0, y, 0.0])
        positions[stem] = np.array([0.0, y, STEM_HEIGHT])
        positions[box] = np.array([BOX_X, y, 0.1])
        plants[plant] = (stem, box)
        lines += [f':{plant} a agk:Plant ; agk:name "{plant}" ; agk:partOf :greenhouse .\n',
                  f':{stem} a agk:Stem ; agk:name "{stem}" ; agk:partOf :{plant} ; agk:connects :{pot} .\n',
                  f':{pot} a agk:Pot ; agk:name "{pot}" ; agk:connects :ground .\n',
                  f':{box} a agk:Box ; agk:name "{box}" ; agk:connects :ground .\n',
                  f":{before}--{stem} a agk:TopographicRelation ; agk:source :{before} ; agk:target :{stem} ; "
                  f"{_vec(surveyed(positions[stem] - positions[before]))}{sigma} .\n",
                  f":robot--{box} a agk:TopographicRelation ; agk:source :robot ; agk:target :{box} ; "
                  f"{_vec(surveyed(positions[box] - start))}{sigma} .\n",
                  f":{stem}--{box} a agk:TopographicRelation ; agk:source :{stem} ; agk:target :{box} ; "
                  f"{_vec(surveyed(positions[box] - positions[stem], boxes))}{sigma} .\n"]
        connections += [(stem, pot), (pot, "ground"), (box, "ground")]
        before = stem
        n = int(rng.integers(campaign.trusses[0], campaign.trusses[1] + 1))
        lowest = math.inf
        for k in range(n):
            ped, truss = f"peduncle-{p}-{k}", f"truss-{p}-{k}"
            hop = np.array([rng.normal(0, 0.02), rng.normal(0, 0.02), 0.5 + 0.4 * k + rng.normal(0, 0.03)])
            hang = np.array([0.08 + rng.normal(0, 0.01), -0.08 + rng.normal(0, 0.01), -0.04])
            positions[ped] = positions[stem] + hop
            positions[truss] = positions[ped] + hang
            lowest = min(lowest, float(hop[2]))
            listed = not surveying.random() < campaign.rates["missing"]
            lines += [f':{ped} a agk:Peduncle ; agk:name "{ped}" ; agk:attachedTo :{stem} ; agk:partOf :{plant} .\n',
                      f":{stem}--{ped} a agk:TopographicRelation ; agk:source :{stem} ; agk:target :{ped} ; "
                      f"{_vec(surveyed(hop))}{sigma} .\n"]
            stated = [f':{truss} a agk:Truss ; agk:name "{truss}" ; agk:attachedTo :{ped} ; agk:partOf :{plant} .\n',
                      f":{ped}--{truss} a agk:TopographicRelation ; agk:source :{ped} ; agk:target :{truss} ; "
                      f"{_vec(surveyed(hang))}{sigma} .\n"]  # drawn either way: the survey's error stays put
            connections += [(stem, ped), (ped, truss)]
            span = RIPE if ripening.random() < campaign.rates["ripe"] else UNRIPE
            t = Truss(truss, i, ped, stem, box, span is RIPE, float(ripening.uniform(*span)), listed)
            trusses.append(t)
            if listed:
                lines += [*stated, _task(t, campaign)]
            for what in ("leaves", "stem"):
                if rng.random() < campaign.rates["visual_occlusion" if what == "leaves" else "spatial_occlusion"]:
                    words = "leaves in front of" if what == "leaves" else "another plant's stem in front of"
                    disturbances.append(_occluder(f"{words} {truss}", kinds[what], positions[box], positions[truss]))
        if n and rng.random() < campaign.rates["intertwined"]:
            z = positions[stem][2] + lowest / 2
            disturbances.append(Disturbance(f"a plant intertwined with {stem}", frozenset(kinds["intertwined"]),
                                            np.array([-0.06, y - 0.06, z]), np.array([0.12, 0.0, 0.0]),
                                            np.array([0.0, 0.12, 0.0])))
    return Row(campaign, "".join(lines), positions, connections, disturbances, trusses, plants=plants)


def _task(t: Truss, campaign: Campaign) -> str:
    """The truss' harvest task and its hand-made plans, in Turtle."""
    iri = f":harvest-{t.name}"
    out = [f'{iri} a agk:Task ; rdfs:label "{t.task}" ; agk:taskObject :{t.name} ;\n'
           f"    agk:initialState task:HarvestInitial ; agk:desiredState task:HarvestDesired ;\n"
           f"    agk:invariant [ a agk:TaskCondition ; agk:conditionShape task:StaysOnGround ; "
           f"agk:conditionFocus :{t.box} ]"]
    complete = [(label, steps) for label, steps in campaign.plans.items()
                if all(t.role(r) is not None for _, r in steps)]  # a plan over what is known of it
    for n, (label, steps) in enumerate(complete):
        plan = f":plan-{t.name}-{n}"
        if n == 0:
            out.append(f" ;\n    agk:initialPlan {plan}")
        actions = " ".join(f"[ a agk:Action ; agk:skill skill:{s} ; agk:actionTarget :{t.role(r)} ]" for s, r in steps)
        out.append(f" .\n{plan} a agk:Plan ; rdfs:label \"{label} {t.name}\" ; agk:planFor {iri} ;\n"
                   f"    agk:actions ( {actions} )")
    return "".join(out) + " .\n"


# ----------------------------------------------------------------- running the policies


@dataclass
class TrussOutcome:
    """What became of one truss under one policy."""

    truss: str
    harvested: bool
    reason: str | None  #: why it was given up (a :class:`Cause`, or what the truth says)
    sim_s: float  #: simulated seconds spent on it
    steps: int
    finished_s: float  #: the campaign's simulated time when it was done with
    ripe: bool = True  #: whether it was truly ripe: an unripe truss is to be left, not harvested
    #: Whether the task was for a truss of its own: False for one the world model made of a false
    #: detection, or of a truss it knew by another name (the time spent counts, the outcome not).
    own: bool = True
    surveyed: bool = True  #: whether the survey listed it (False: found by a scan, or never)


@dataclass
class PolicyResult:
    """One policy's campaign, measured."""

    policy: Policy
    outcomes: list[TrussOutcome]
    step_ms: list[float]
    wrong_object_actions: int
    duplicates: int
    triples_end: int | None
    #: Trusses the world model made of false detections (it holds them, none is there).
    phantoms: int = 0
    wall_s: float = 0.0  #: the wall time of the whole policy (:func:`run_policy`), in its process

    @property
    def harvested(self) -> int:
        """Ripe trusses put in a box."""
        return sum(1 for o in self.outcomes if o.own and o.harvested and o.ripe)

    @property
    def unripe_harvested(self) -> int:
        """Unripe trusses put in a box: a harvest that should not have been."""
        return sum(1 for o in self.outcomes if o.own and o.harvested and not o.ripe)

    @property
    def discovered(self) -> int:
        """Trusses the survey left out that a task was given for (a scan found them)."""
        return sum(1 for o in self.outcomes if o.own and not o.surveyed and o.reason != NEVER_SEEN)

    def given_up(self) -> dict[str, int]:
        """The ripe trusses not harvested, by the reason they were given up."""
        out: dict[str, int] = {}
        for o in self.outcomes:
            if o.own and o.ripe and not o.harvested:
                key = o.reason or "unknown"
                out[key] = out.get(key, 0) + 1
        return dict(sorted(out.items()))

    def to_json(self, ripe: int, harvestable: int) -> dict[str, Any]:
        """The contract's policy object (DESIGN.md, "Contracts")."""
        sim = sum(o.sim_s for o in self.outcomes)
        steps = sorted(self.step_ms)
        return {"ripe": ripe, "harvestable": harvestable, "harvested": self.harvested, "given_up": self.given_up(),
                "unripe_harvested": self.unripe_harvested, "discovered": self.discovered,
                "wrong_object_actions": self.wrong_object_actions, "duplicates": self.duplicates,
                "phantoms": self.phantoms,
                "sim_s_per_truss": round(sim / self.harvested, 3) if self.harvested else None,
                "step_ms_median": round(statistics.median(steps), 3) if steps else None,
                "step_ms_p95": round(percentile(steps, 0.95), 3) if steps else None,
                "triples_end": self.triples_end}


def percentile(sorted_values: Sequence[float], q: float) -> float:
    """The ``q`` quantile by the nearest rank (the worst of the best ``q`` share)."""
    k = max(0, math.ceil(q * len(sorted_values)) - 1)
    return float(sorted_values[k])


@dataclass
class CampaignResult:
    """Every policy of one campaign, on one row."""

    campaign: Campaign
    row: Row
    results: dict[Policy, PolicyResult]

    @property
    def harvestable(self) -> int | None:
        oracle = self.results.get(Policy.ORACLE)
        return oracle.harvested if oracle is not None else None

    def to_json(self) -> dict[str, Any]:
        """``{"campaign", "seed", "trusses", "policies": {POLICY: P}}`` (DESIGN.md, "Contracts")."""
        ripe = sum(1 for t in self.row.trusses if t.ripe)
        harvestable = self.harvestable
        return {"campaign": self.campaign.name, "seed": self.campaign.seed, "trusses": len(self.row.trusses),
                "unsurveyed": sum(1 for t in self.row.trusses if not t.surveyed),
                "policies": {str(p): r.to_json(ripe, harvestable if harvestable is not None else ripe)
                             for p, r in self.results.items()}}


class CampaignClock:
    """The campaign's simulated time: each executed skill adds its duration."""

    def __init__(self, start: datetime = datetime(2026, 6, 1, 6, 0, tzinfo=UTC)) -> None:
        self.start = self.now = start

    def __call__(self) -> datetime:
        return self.now

    def advance(self, seconds: float) -> None:
        self.now += timedelta(seconds=seconds)

    @property
    def elapsed(self) -> float:
        return (self.now - self.start).total_seconds()


def _executed(step: Step, library: SkillLibrary) -> Skill | None:
    """The skill a step ran (a detection in C, an action in E), if it ran one."""
    if step.query in ("C", "E") and step.skill is not None:
        return library.skill(step.skill)
    return None


def _wrong_object(sim: Simulator, trusses: set[str]) -> int:
    """Grasps and cuts the robot ran where another truss truly was, and not its target."""
    out = 0
    for m in sim.moves:
        if m.skill not in ("grasp", "cut"):
            continue
        near = {n for n in trusses if float(np.max(np.abs(sim.positions[n] - m.start))) <= sim.tolerance
                and n != m.target}
        aimed = sim.positions.get(m.target)  # None: a false detection's object, where nothing is
        out += bool(near) and (aimed is None or float(np.max(np.abs(aimed - m.start))) > sim.tolerance)
    return out


def _world(row: Row, library: SkillLibrary, clock: CampaignClock, beside: Sequence[Path] = ()) -> WorldModel:
    world = WorldModel(clock=clock)
    try:
        world.load(f"{row.campaign.name} (generated row)", data=row.prior)
        for path in beside:
            world.load(path)
    except AgrikbError as e:
        raise type(e)(f"{row.campaign.path}: {e}") from None
    library.attach(world)
    return world


def run_machine_policy(row: Row, library: SkillLibrary, policy: Policy,
                       progress: Callable[[str], None] | None = None, *, trusses: Sequence[Truss] | None = None,
                       beside: Sequence[Path] = ()) -> PolicyResult:
    """The query machine harvests the row (or ``trusses`` of it) truss by truss on one world
    model (what it learns on one truss it keeps for the next): ``policy`` is thesis, planner or
    fixed. The next truss is the nearest left, by belief; in planner mode the one with the
    cheapest plan among the :attr:`Campaign.choose_among` nearest (the plan it was chosen by is
    the plan it starts with, and the time spent choosing counts in its first decision step).
    ``beside``: world files loaded with the row (the rest of a greenhouse, say), which the
    simulator knows nothing of."""
    clock = CampaignClock()
    world = _world(row, library, clock, beside)
    sim = row.simulator()
    step_ms: list[float] = []
    outcomes: list[TrussOutcome] = []
    todo = [u for u in (row.surveyed if trusses is None else trusses) if u.surveyed]
    domain = planning.Domain(library) if policy == Policy.PLANNER else None
    layout = [n for n in row.positions if world.has_object(n)]  # the row, not what lies beside it
    before = _truss_instances(world)

    def machine_for(t: Truss) -> QueryMachine:
        return QueryMachine(world, library, sim, t.task, max_steps=row.campaign.max_steps,
                            planner=policy == Policy.PLANNER, alternatives=policy != Policy.FIXED, domain=domain)

    truth = {u.name: u for u in row.trusses}
    judged: dict[str, int] = {}  # the true trusses an outcome of their own was given for: its index
    tasked = {u.name for u in row.surveyed}

    def judge(u: Truss, run: Run | None, spent: float) -> TrussOutcome:
        """The outcome of the task for ``u``, in truth: what it truly was, whether it is in a box."""
        true = truth.get(sim.true_name(u.name))
        if true is not None and true.name in judged:  # known twice: the task that harvests it is its own
            first = outcomes[judged[true.name]]
            if first.harvested or run is None or not row.in_a_box(sim, true.name):
                return TrussOutcome(u.name, False, "not a truss of its own", spent, len(run.steps) if run else 0,
                                    clock.elapsed, False, own=False, surveyed=False)
            outcomes[judged[true.name]] = replace(first, own=False, ripe=False, surveyed=False,
                                                  reason="not a truss of its own")
        if true is None:
            return TrussOutcome(u.name, False, "not a truss of its own", spent, len(run.steps) if run else 0,
                                clock.elapsed, False, own=False, surveyed=False)
        judged[true.name] = len(outcomes)
        if run is None:
            return TrussOutcome(true.name, False, "gripper full", spent, 0, clock.elapsed, true.ripe,
                                surveyed=true.surveyed)
        harvested = row.in_a_box(sim, true.name)
        return TrussOutcome(true.name, harvested, None if harvested else _reason(run), spent, len(run.steps),
                            clock.elapsed, true.ripe, surveyed=true.surveyed)

    def discover() -> list[Truss]:
        """Tasks for the trusses the world model holds and has none for: what scans found."""
        found = discovered_trusses(world, row, tasked)
        if found:
            tasked.update(u.name for u in found)
            layout.extend(u.name for u in found)
            try:
                world.load(f"{row.campaign.name}: tasks for what scans found",
                           data=PREFIXES + "".join(_task(u, row.campaign) for u in found))
            except AgrikbError as e:
                raise type(e)(f"{row.campaign.path}: the tasks for what scans found: {e}") from None
        return found

    while todo:
        full = held_objects(world, "robot")
        if full:  # a truss given up in the gripper: no other can be grasped, and nothing is retried forever
            outcomes += [judge(u, None, 0.0) for u in todo]
            if progress is not None:
                for u in todo:
                    progress(u.name)
            break
        began = clock.elapsed
        last = [time.perf_counter()]
        t, machine = choose_next(world, todo, machine_for, row.campaign.choose_among if domain is not None else 1,
                                 layout)
        todo.remove(t)

        def seen(step: Step, last: list[float] = last) -> None:
            now = time.perf_counter()
            step_ms.append((now - last[0]) * 1000)
            last[0] = now
            skill = _executed(step, library)
            if skill is not None and skill.duration is not None:
                clock.advance(skill.duration)

        machine.observers.append(seen)
        run = machine.run()
        outcomes.append(judge(t, run, clock.elapsed - began))
        if progress is not None:
            progress(t.name)
        todo += discover()
    for u in row.trusses if trusses is None else ():  # what the survey left out and no scan found
        if not u.surveyed and u.name not in judged:
            outcomes.append(TrussOutcome(u.name, False, NEVER_SEEN, 0.0, 0, clock.elapsed, u.ripe, surveyed=False))
    triples = world.statements()
    duplicates, phantoms = _doubles(world, sim, row, before)
    return PolicyResult(policy, outcomes, step_ms, _wrong_object(sim, {t.name for t in row.trusses}),
                        duplicates, triples, phantoms)


def choose_next(world: WorldModel, todo: Sequence[Truss], machine_for: Callable[[Truss], QueryMachine],
                among: int, layout: Iterable[str] | None = None) -> tuple[Truss, QueryMachine]:
    """The truss to harvest next and its machine: the nearest of ``todo`` from where the robot
    believes it is (ties: the first), or of the ``among`` nearest the one whose plan is cheapest
    (then the nearer), its plan kept as the machine's first; but the nearest of those whose task
    cannot start (its initial state does not hold) before any is planned for. ``layout``: the objects whose
    relations place the trusses (the row's; left out: the whole world model)."""
    where = world.offsets("robot", within=layout)

    def distance(t: Truss) -> float:
        v = where.get(t.name)
        return float(np.linalg.norm(v)) if v is not None else math.inf

    ranked = sorted(todo, key=distance)  # stable: ties keep the row's order
    if among <= 1:
        return ranked[0], machine_for(ranked[0])
    best: tuple[tuple[int, int, int], Truss, QueryMachine] | None = None
    for rank, t in enumerate(ranked[:among]):
        machine = machine_for(t)
        if machine.initial_failures():  # a task that cannot start is settled at once, unplanned
            return t, machine
        proposal = machine.propose()
        machine.first_proposal = proposal
        key = (0, proposal.cost, rank) if proposal.solved else (1, 0, rank)
        if best is None or key < best[0]:
            best = (key, t, machine)
    assert best is not None
    return best[1], best[2]


def _reason(run: Run) -> str:
    if run.cause is not None:
        return str(run.cause)
    return "believed harvested" if run.outcome == "success" else "unknown"


def discovered_trusses(world: WorldModel, row: Row, tasked: Iterable[str]) -> list[Truss]:
    """The trusses the world model holds that are not in ``tasked`` (made of scans), by name, each
    with what its plans name: the peduncle it is believed attached to, its plant's stem and box.
    A truss of no plant of the row is left out (there is no box for it)."""
    asserted, known = world.graph(ASSERTED), set(tasked)
    out = []
    for r in _row_trusses(world, row):
        name = world.name(r.a)
        if name in known:
            continue
        plant = next((world.name(w) for w in sorted(asserted.objects(r.a, AGK.partOf), key=str)
                      if world.name(w) in row.plants), None)
        if plant is None:
            continue
        peduncle = next((world.name(o) for o in sorted(asserted.objects(r.a, AGK.attachedTo), key=str)), None)
        stem, box = row.plants[plant]
        out.append(Truss(name, list(row.plants).index(plant), peduncle, stem, box, surveyed=False))
    return sorted(out, key=lambda u: u.name)


def _row_trusses(world: WorldModel, row: Row) -> list[Any]:
    """The rows of ``plan_instances`` for the trusses that are parts of a plant of the row (not of
    the greenhouse around it)."""
    asserted = world.graph(ASSERTED)
    parts = sorted({p for plant in row.plants if world.has_object(plant)
                    for p in asserted.subjects(AGK.partOf, world.iri(plant))}, key=str)
    return world.select("plan_instances", {"class": AGK.Truss}, values={"scope": parts}) if parts else []


def _truss_instances(world: WorldModel) -> set[URIRef]:
    """The trusses the world model holds, asserted or inferred."""
    return {r.a for r in world.select("plan_instances", {"class": AGK.Truss}) if isinstance(r.a, URIRef)}


def _doubles(world: WorldModel, sim: Simulator, row: Row, before: set[URIRef]) -> tuple[int, int]:
    """The trusses the world model holds twice (a second object for a truss it knew: the truth
    knows them by one name) and those it made of false detections (nothing truly there). Only
    what it made since it held the trusses ``before`` can be either: what it held then is the
    row's prior (each truss once, by its true name) and the greenhouse around the row."""
    true = {t.name for t in row.trusses}
    stands = {name: 1 for name in true if world.has_object(name)}
    phantoms = 0
    plants = set(row.plants)
    for made in sorted(_truss_instances(world) - before, key=str):
        it = sim.true_name(world.name(made))
        if it in true:
            stands[it] = stands.get(it, 0) + 1
        elif not (wholes := set(world.wholes(made))) or wholes & plants:
            phantoms += 1  # not a truss of the greenhouse around the row (which the simulator knows nothing of)
    return sum(n - 1 for n in stands.values()), phantoms


def oracle_sequence(sim: Simulator, library: SkillLibrary, t: Truss, max_states: int = 5000
                    ) -> tuple[list[tuple[Skill, str]], float] | None:
    """The quickest sequence of action skills (by their durations) that truly puts ``t`` in its box
    from the simulator's state as it is, over the truss, its peduncle, its stem and its box; None
    if there is none. Searched on forks of the simulator: ``sim`` is left as it is."""
    targets = [n for n in (t.name, t.peduncle, t.stem, t.box) if n is not None]
    actions = [s for s in library.skills.values() if s.kind == SkillKind.ACTION]

    def key(s: Simulator) -> tuple[Any, ...]:
        return (tuple(s.at()), frozenset(s.held), frozenset(c for c in s.connections if t.name in c))

    def applies(skill: Skill, s: Simulator, target: str) -> bool:
        classes = s.classes.get(target, frozenset())
        if not set(skill.applies_to) & classes:
            return False
        return skill.anchor is None or any(skill.anchor in s.classes.get(n, frozenset()) for n in s.at())

    counter = 0
    frontier: list[tuple[float, int, Simulator, list[tuple[Skill, str]]]] = [(0.0, 0, sim.fork(), [])]
    seen: set[tuple[Any, ...]] = set()
    while frontier and len(seen) < max_states:
        cost, _, state, done = heappop(frontier)
        k = key(state)
        if k in seen:
            continue
        seen.add(k)
        if frozenset((t.name, t.box)) in state.connections and not state.held:
            return done, cost
        for skill in actions:
            for target in targets:
                if not applies(skill, state, target):
                    continue
                nxt = state.fork()
                moves = AGK.RobotAtTarget in skill.obtains
                d = nxt.where(target) - nxt.where(nxt.robot) if moves else np.zeros(3)
                if not nxt.act(skill, target, d).success or key(nxt) in seen:
                    continue
                counter += 1
                heappush(frontier, (cost + (skill.duration or 0.0), counter, nxt, [*done, (skill, target)]))
    return None


def run_oracle(row: Row, library: SkillLibrary, progress: Callable[[str], None] | None = None) -> PolicyResult:
    """The upper bound: truss by truss, the nearest left (in truth), the quickest sequence of skills
    that truly harvests it (:func:`oracle_sequence`), run on the simulator; nothing is detected,
    planned or believed, so no world model is kept."""
    sim = row.simulator()
    outcomes: list[TrussOutcome] = []
    step_ms: list[float] = []
    elapsed = 0.0
    todo = list(row.trusses)
    while todo:
        here = sim.where(sim.robot)
        t = min(todo, key=lambda u: float(np.linalg.norm(sim.where(u.name) - here)))
        todo.remove(t)
        if not t.ripe:  # the oracle knows: it leaves the truss
            outcomes.append(TrussOutcome(t.name, False, "unripe", 0.0, 0, elapsed, False))
            if progress is not None:
                progress(t.name)
            continue
        started = time.perf_counter()
        found = oracle_sequence(sim, library, t)
        step_ms.append((time.perf_counter() - started) * 1000)
        spent = 0.0
        if found is not None:
            for skill, target in found[0]:
                moves = AGK.RobotAtTarget in skill.obtains
                d = sim.where(target) - sim.where(sim.robot) if moves else np.zeros(3)
                outcome = sim.act(skill, target, d)
                if not outcome.success:  # a fork of this very state said it would succeed
                    raise AgrikbError(f"oracle: {skill.name} {target} failed on the simulator: {outcome.reason}")
                spent += skill.duration or 0.0
        elapsed += spent
        harvested = found is not None
        outcomes.append(TrussOutcome(t.name, harvested, None if harvested else "unreachable in truth", spent,
                                     len(found[0]) if found else 0, elapsed))  # it knows every truss
        if progress is not None:
            progress(t.name)
    return PolicyResult(Policy.ORACLE, outcomes, step_ms, _wrong_object(sim, {t.name for t in row.trusses}), 0, None)


def prepare_row(campaign: Campaign) -> tuple[Row, SkillLibrary]:
    """The campaign's row, its simulator's classes known, and its skills."""
    row = generate_row(campaign)
    library = SkillLibrary.load(campaign.skills)
    probe = _world(row, library, CampaignClock())
    for t in row.trusses:  # what the survey left out is still a truss, to the camera
        if not t.surveyed:
            probe.add_object(t.name, AGK.Truss)
    row.classes = {n: frozenset(probe.classes_of(n)) for n in row.positions if probe.has_object(n)}
    probe.close()
    return row, library


def run_policy(row: Row, library: SkillLibrary, policy: Policy,
               progress: Callable[[str], None] | None = None) -> PolicyResult:
    """One policy's campaign on the row: :func:`run_oracle` for the oracle, else
    :func:`run_machine_policy`, its wall time in :attr:`PolicyResult.wall_s`."""
    started = time.perf_counter()
    if policy == Policy.ORACLE:
        result = run_oracle(row, library, progress)
    else:
        result = run_machine_policy(row, library, policy, progress)
    return replace(result, wall_s=time.perf_counter() - started)


def run_campaign(campaign: Campaign, policies: Sequence[Policy] = tuple(Policy),
                 progress: Callable[[Policy, str], None] | None = None, *,
                 prepared: tuple[Row, SkillLibrary] | None = None, jobs: int = 1) -> CampaignResult:
    """Generate the row (or take the one :func:`prepare_row` gave, ``prepared``) and run each
    policy on it, each from the same start.

    ``jobs`` > 1 runs that many policies at once, each in a process of its own started afresh
    (``spawn``): the policies share nothing but the row, so the figures are those of one process,
    wall times per step aside. ``progress`` is then called in this process, as trusses are done."""
    row, library = prepared if prepared is not None else prepare_row(campaign)
    policies = list(dict.fromkeys(policies))
    if jobs > 1 and len(policies) > 1:
        results = _run_in_processes(row, library, policies, jobs, progress)
    else:
        results = {}
        for policy in policies:
            tell = None if progress is None else (lambda name, p=policy: progress(p, name))
            results[policy] = run_policy(row, library, policy, tell)
    return CampaignResult(campaign, row, {p: results[p] for p in policies})


def _run_in_processes(row: Row, library: SkillLibrary, policies: Sequence[Policy], jobs: int,
                      progress: Callable[[Policy, str], None] | None) -> dict[Policy, PolicyResult]:
    """Each policy in a process of its own (``spawn``), ``jobs`` at a time. What a process reports
    (a truss done, its result, its error) comes back on one queue; a process that ends without a
    result (killed, out of memory) is an error, and on any error the others are terminated."""
    context = multiprocessing.get_context("spawn")
    reports: Queue[tuple[str, Policy, Any]] = context.Queue()
    waiting = list(policies)
    running: dict[Policy, multiprocessing.process.BaseProcess] = {}
    results: dict[Policy, PolicyResult] = {}
    try:
        while waiting or running:
            while waiting and len(running) < jobs:
                policy = waiting.pop(0)
                running[policy] = context.Process(target=_policy_in_worker, name=f"agrikb-{policy}", daemon=True,
                                                  args=(row, library, policy, reports, progress is not None,
                                                        os.getpid()))
                running[policy].start()
            try:
                kind, policy, value = reports.get(timeout=0.5)
            except Empty:
                ended = [p for p, proc in running.items() if proc.exitcode is not None]
                if ended and reports.empty():  # its last words would be on the queue by now
                    code = running[ended[0]].exitcode
                    raise AgrikbError(f"the {ended[0]} policy's process ended without a result (exit code {code})"
                                      ) from None
                continue
            if kind == "done":
                if progress is not None:
                    progress(policy, value)
            elif kind == "result":
                results[policy] = value
                running.pop(policy).join()
            else:
                raise value
    finally:
        for proc in running.values():
            proc.terminate()
            proc.join()
    return results


def _policy_in_worker(row: Row, library: SkillLibrary, policy: Policy, reports: Queue[tuple[str, Policy, Any]],
                      tell: bool, parent: int) -> None:
    """A policy's process: its campaign, each truss reported done, then its result or its error;
    a watch ends it if its parent process dies."""
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os.kill(os.getpid(), signal.SIGTERM)  # the campaign it ran for is gone: nobody reads what it computes

    threading.Thread(target=watch, name="agrikb-parent-watch", daemon=True).start()
    try:
        result = run_policy(row, library, policy, (lambda name: reports.put(("done", policy, name))) if tell else None)
    except Exception as e:  # noqa: BLE001 - handed to the campaign's process, which raises it
        try:
            pickle.dumps(e)
        except Exception:  # noqa: BLE001 - an exception that does not cross processes, in words
            e = AgrikbError(f"{policy}: {type(e).__name__}: {e}")
        reports.put(("error", policy, e))
        return
    reports.put(("result", policy, result))


def packaged_campaigns() -> list[Path]:
    """The packaged campaign files, by name."""
    root = data_dir("scenarios") / "campaigns"
    return sorted((Path(str(f)) for f in root.iterdir() if f.name.endswith(".toml")), key=lambda p: p.name)


def campaign_path(name: str | Path) -> Path:
    """A campaign file by path, or a packaged one by its file name (with or without ``.toml``)."""
    path = Path(name)
    if path.is_file():
        return path
    for p in packaged_campaigns():
        if p.name in (str(name), f"{name}.toml"):
            return p
    known = ", ".join(p.stem for p in packaged_campaigns())
    raise InputError(f"{name}: no such campaign file (packaged: {known})")


__all__ = ["NEVER_SEEN", "Policy", "Campaign", "Row", "Truss", "TrussOutcome", "PolicyResult", "CampaignResult",
           "CampaignClock", "percentile", "load_campaign", "generate_row", "discovered_trusses", "prepare_row",
           "run_machine_policy", "choose_next", "oracle_sequence", "run_oracle", "run_policy", "run_campaign",
           "packaged_campaigns", "campaign_path"]
