"""Scenarios: a world, a task, the true greenhouse with its disturbances, and what should happen.

A scenario is one TOML file (format in docs/scenarios.md). Running it builds a world model from its world
files, a simulator from its ground truth and disturbances, runs the query machine, and compares
the trace with the expected steps and relation values, if the file gives any.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np
from rdflib import RDFS, URIRef

from ..decision.machine import QueryMachine, Run, RunOutcome, Step
from ..errors import AgrikbError, InputError, IntegrityError, UnknownTermError
from ..kb.namespace import AGK
from ..kb.relations import as_vector, format_vector
from ..kb.topology import closure
from ..kb.world import ASSERTED, ONTOLOGY, WorldModel
from ..resources import data_dir
from ..skills.library import SkillLibrary
from .simulation import Disturbance, Simulator

TOP_KEYS = {"name", "title", "description", "world", "skills", "task", "robot", "max_steps", "truth",
            "disturbances", "expect", "mode"}
MODES = ("thesis", "planner")
TRUTH_KEYS = {"positions", "connections", "noise", "seed", "tolerance", "unknown", "miss_rate", "false_rate",
              "qualities"}
#: ``[truth] noise = "model"``: the simulator draws each detection's noise from its skill's noise model.
MODEL_NOISE = "model"
DISTURBANCE_KEYS = {"name", "kinds", "p0", "u", "v"}
EXPECT_KEYS = {"outcome", "truth_outcome", "steps", "relations"}
RELATION_KEYS = {"relation", "vector", "origin", "current"}
PRINCIPAL = {"A": "skill", "B": "skill", "C": "skill", "E": "skill", "D": "object", "F": "object", "G": "plan"}


class SimClock:
    """A simulated clock: provenance times that are the same on every run."""

    def __init__(self, start: datetime = datetime(2026, 1, 1, 8, 0, tzinfo=UTC)) -> None:
        self.now = start

    def __call__(self) -> datetime:
        return self.now

    def tick(self) -> None:
        self.now += timedelta(seconds=1)


@dataclass
class Scenario:
    """A scenario file, checked and resolved."""

    path: Path
    name: str
    title: str
    description: str
    worlds: list[Path]
    skills: list[Path]
    task: str | None
    robot: str
    max_steps: int
    positions: dict[str, list[float]]
    connections: list[list[str]] | None
    noise: float | str  # a standard deviation (metres), or MODEL_NOISE: each skill's noise model
    seed: int
    disturbances: list[dict[str, Any]]
    expect: dict[str, Any] | None
    mode: str = "thesis"  # thesis: the plans the world files name; planner: plans from the planner
    tolerance: float = 1e-3  # how close the robot must truly be to be at an object (metres, each component)
    unknown: dict[str, str] = field(default_factory=dict)  # objects only the simulator knows: name -> class
    miss_rate: float = 0.0  # a scan misses an object in view with this probability
    false_rate: float = 0.0  # false detections per scan, on average
    #: True measured qualities: object -> quality (an ontology term such as ``ripeness``) -> value.
    qualities: dict[str, dict[str, float]] = field(default_factory=dict)

    @property
    def has_expectations(self) -> bool:
        return self.expect is not None


@dataclass
class Result:
    """A scenario's run and whether it met its expectations (None: it had none)."""

    scenario: Scenario
    run: Run
    world: WorldModel
    met: bool | None
    mismatches: list[str] = field(default_factory=list)
    simulator: Simulator | None = None  # the true greenhouse after the run (positions, moves)
    mode: str = "thesis"
    #: The outcome judged on the truth as well (None: no simulator), and where belief and truth part.
    truth_outcome: RunOutcome | None = None
    truth_mismatches: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        """The JSON trace contract: scenario, outcome, steps (and more keys)."""
        return {"scenario": self.scenario.name, "outcome": self.run.outcome, "reason": self.run.reason,
                "truth_outcome": self.truth_outcome, "truth_mismatches": self.truth_mismatches,
                "title": self.scenario.title, "mode": self.mode, "expectations_met": self.met,
                "mismatches": self.mismatches, "steps": [s.to_json() for s in self.run.steps]}


def _fail(path: Path, msg: str) -> InputError:
    return InputError(f"{path}: {msg}")


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """The TOML file ``path`` (a ``what``: "scenario", "campaign") as a table; an :class:`InputError`
    naming the file if it is missing, unreadable or not TOML."""
    if not path.is_file():
        raise InputError(f"{path}: no such {what} file")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise _fail(path, f"malformed TOML: {e}") from None
    except RecursionError:
        raise _fail(path, "malformed TOML: nested too deeply to read") from None
    except (OSError, UnicodeDecodeError) as e:
        raise _fail(path, f"cannot read: {e}") from None


def check_keys(path: Path, where: str, table: Any, allowed: set[str]) -> dict[str, Any]:
    """``table`` (``where`` in the file ``path``) as a table of no keys but ``allowed``; an
    :class:`InputError` naming the file, the table and the first unknown key otherwise."""
    if not isinstance(table, dict):
        raise _fail(path, f"{where} must be a table")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise _fail(path, f"{where}: unknown key {unknown[0]!r}; expected one of {', '.join(sorted(allowed))}")
    return table


def _str_list(path: Path, where: str, value: Any) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise _fail(path, f"{where} must be a list of strings")
    return value


def _vector(path: Path, where: str, value: Any) -> list[float]:
    """Three TOML numbers (integers or floats; a string that looks like a number is not one)."""
    if isinstance(value, list) and any(isinstance(c, bool) or not isinstance(c, int | float) for c in value):
        odd = next(c for c in value if isinstance(c, bool) or not isinstance(c, int | float))
        raise _fail(path, f"{where}: expected three numbers, got {odd!r} among {value!r}")
    try:
        return [float(c) for c in as_vector(value, where)]
    except IntegrityError as e:
        raise _fail(path, str(e)) from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and check one scenario file; any problem is an :class:`InputError` naming the file."""
    path = Path(path)
    data = read_toml(path, "scenario")
    check_keys(path, "the scenario", data, TOP_KEYS)
    base = path.parent
    worlds = [base / w for w in _str_list(path, "world", data.get("world", []))]
    if not worlds:
        raise _fail(path, "world: a scenario needs at least one world file")
    skills = [base / s for s in _str_list(path, "skills", data.get("skills", []))]
    for f in worlds + skills:
        if not f.is_file():
            raise _fail(path, f"{'world' if f in worlds else 'skill'} file {f}: no such file")
    truth = check_keys(path, "[truth]", data.get("truth", {}), TRUTH_KEYS)
    positions = truth.get("positions")
    if not isinstance(positions, dict) or not positions:
        raise _fail(path, "[truth] positions: give the true position of each object, e.g. robot = [1, 1, 3]")
    positions = {k: _vector(path, f"[truth] position of {k!r}", v) for k, v in positions.items()}
    connections = truth.get("connections")
    if connections is not None and (not isinstance(connections, list) or not all(
            isinstance(c, list) and len(c) == 2 and all(isinstance(x, str) for x in c) for c in connections)):
        raise _fail(path, "[truth] connections must be a list of [object, object] pairs")
    noise, seed = truth.get("noise", 0.0), truth.get("seed", 0)
    tolerance = truth.get("tolerance", 1e-3)
    if isinstance(tolerance, bool) or not isinstance(tolerance, int | float) or not (
            np.isfinite(tolerance) and tolerance > 0):
        raise _fail(path, f"[truth] tolerance must be a number of metres more than 0, got {tolerance!r}")
    unknown = truth.get("unknown", {})
    if not isinstance(unknown, dict) or not all(isinstance(v, str) for v in unknown.values()):
        raise _fail(path, "[truth] unknown must be a table of object = \"Class\", e.g. truss-b = \"Truss\"")
    for name in unknown:
        if name not in positions:
            raise _fail(path, f"[truth] unknown object {name!r} has no true position")
    qualities = truth.get("qualities", {})
    if not isinstance(qualities, dict) or not all(isinstance(v, dict) for v in qualities.values()):
        raise _fail(path, "[truth] qualities must be a table of object = { quality = value }, e.g. "
                          "truss = { ripeness = 0.9 }")
    for name, table in qualities.items():
        if name not in positions:
            raise _fail(path, f"[truth] qualities of {name!r}: it has no true position")
        for q, v in table.items():
            if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
                raise _fail(path, f"[truth] {q} of {name!r} must be a finite number, got {v!r}")
    rates = {}
    for key, top in (("miss_rate", 1.0), ("false_rate", None)):
        r = truth.get(key, 0.0)
        if isinstance(r, bool) or not isinstance(r, int | float) or not np.isfinite(r) or r < 0 or (
                top is not None and r > top):
            bound = "a probability from 0 to 1" if top is not None else "a number of 0 or more"
            raise _fail(path, f"[truth] {key} must be {bound}, got {r!r}")
        rates[key] = float(r)
    if noise != MODEL_NOISE and (isinstance(noise, bool) or not isinstance(noise, int | float)
                                 or not np.isfinite(noise) or noise < 0):
        raise _fail(path, f"[truth] noise must be a non-negative number or \"{MODEL_NOISE}\", got {noise!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _fail(path, f"[truth] seed must be an integer of 0 or more, got {seed!r}")
    disturbances = data.get("disturbances", [])
    if not isinstance(disturbances, list):
        raise _fail(path, "disturbances must be an array of tables ([[disturbances]])")
    checked = []
    for i, d in enumerate(disturbances, 1):
        d = check_keys(path, f"disturbance {i}", d, DISTURBANCE_KEYS)
        for key in ("name", "kinds", "p0", "u", "v"):
            if key not in d:
                raise _fail(path, f"disturbance {i}: missing {key!r}")
        if not isinstance(d["name"], str):
            raise _fail(path, f"disturbance {i}: name must be a string")
        kinds = _str_list(path, f"disturbance {d['name']!r} kinds", d["kinds"])
        if not kinds:
            raise _fail(path, f"disturbance {d['name']!r} kinds: name at least one kind, e.g. [\"VisualOcclusion\"]")
        corners = {k: _vector(path, f"disturbance {d['name']!r} {k}", d[k]) for k in ("p0", "u", "v")}
        if not Disturbance.spans_area(np.array(corners["u"]), np.array(corners["v"])):
            raise _fail(path, f"disturbance {d['name']!r}: u {corners['u']} and v {corners['v']} span no area (zero or "
                              "parallel); it is the parallelogram p0 + s*u + t*v, s and t in [0, 1]")
        checked.append({"name": d["name"], "kinds": kinds, **corners})
    expect = data.get("expect")
    if expect is not None:
        expect = check_keys(path, "[expect]", expect, EXPECT_KEYS)
        for key in ("outcome", "truth_outcome"):
            if key in expect and expect[key] not in ("success", "failed"):
                raise _fail(path, f"[expect] {key} must be \"success\" or \"failed\"")
        steps = _str_list(path, "[expect] steps", expect.get("steps", []))
        for s in steps:
            parts = s.split()
            if len(parts) < 2 or parts[0] not in PRINCIPAL:
                raise _fail(path, f"[expect] step {s!r}: expected 'QUERY CONCLUSION [VALUE]', e.g. 'B yes look'")
        rels = expect.get("relations", [])
        if not isinstance(rels, list):
            raise _fail(path, "[expect] relations must be an array of tables")
        for r in rels:
            check_keys(path, "[[expect.relations]]", r, RELATION_KEYS)
            rel = _str_list(path, "[[expect.relations]] relation", r.get("relation"))
            if len(rel) != 2:
                raise _fail(path, "[[expect.relations]] relation must be [source, target]")
            if "vector" in r:
                _vector(path, "[[expect.relations]] vector", r["vector"])
            if r.get("origin", "nominal") not in ("nominal", "measured", "derived"):
                raise _fail(path, "[[expect.relations]] origin must be nominal, measured or derived")
    max_steps = data.get("max_steps", 100)
    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
        raise _fail(path, f"max_steps must be a positive integer, got {max_steps!r}")
    for key in ("name", "title", "description", "task", "robot", "mode"):
        if key in data and not isinstance(data[key], str):
            raise _fail(path, f"{key} must be a string")
    mode = data.get("mode", "thesis")
    if mode not in MODES:
        raise _fail(path, f"mode must be \"thesis\" or \"planner\", got {mode!r}")
    return Scenario(path=path, name=data.get("name", path.stem), title=data.get("title", ""),
                    description=data.get("description", ""), worlds=worlds, skills=skills,
                    task=data.get("task"), robot=data.get("robot", "robot"), max_steps=max_steps,
                    positions=positions, connections=connections,
                    noise=noise if noise == MODEL_NOISE else float(noise), seed=seed,
                    disturbances=checked, expect=expect, mode=mode, tolerance=float(tolerance), unknown=dict(unknown),
                    miss_rate=rates["miss_rate"], false_rate=rates["false_rate"],
                    qualities={k: {q: float(v) for q, v in t.items()} for k, t in qualities.items()})


def _agrikb_term(name: str) -> URIRef:
    """A term by its IRI, or by its local name in the agrikb ontology (``agk:`` optional)."""
    return URIRef(name) if "://" in name else URIRef(str(AGK) + name.removeprefix("agk:"))


def quality_term(world: WorldModel, name: str, where: str) -> URIRef:
    """A measured quality by its local name (``ripeness``) or IRI, which the ontology must declare."""
    iri = _agrikb_term(name)
    if not world.is_a_quality(iri):
        raise UnknownTermError(f"{where}: unknown quality {name!r} (the ontology declares no such agk:QualityProperty)")
    return iri


def disturbance_kind(world: WorldModel, kind: str, where: str) -> URIRef:
    """A disturbance kind by its class name (``VisualOcclusion``) or IRI, which must be known."""
    iri = _agrikb_term(kind)
    if not world.is_subclass(iri, AGK.Disturbance):
        raise UnknownTermError(f"{where}: unknown disturbance kind {kind!r}")
    return iri


def build(scenario: Scenario, clock: SimClock | None = None, store: str = "memory", *,
          replace: bool = False) -> tuple[WorldModel, SkillLibrary, Simulator]:
    """The world model (on a fresh dataset of ``store``, named after the scenario), skill library
    and simulator a scenario describes. A persistent dataset of that name that holds a world model
    agrikb did not make for this scenario is replaced only with ``replace``."""
    def read(world: WorldModel) -> SkillLibrary:
        try:
            world.load_files(scenario.worlds)
            return SkillLibrary.load(scenario.skills)
        except AgrikbError as e:
            raise type(e)(f"{scenario.path}: {e}") from None

    if store.startswith("memory"):
        world = WorldModel.open(store, dataset=scenario.name, clock=clock, create=True)
        library = read(world)
    else:  # check every file before the stored world model of an earlier run is replaced
        read(WorldModel())
        world = WorldModel.open(store, dataset=scenario.name, clock=clock, create=True)
        owner = f"scenario {scenario.name}"
        if world.objects() and world.store.owner() != owner and not replace:
            world.close()
            raise InputError(f"{scenario.path}: the dataset {scenario.name!r} of {store} holds a world model that "
                             "agrikb did not make for this scenario; nothing was changed (--replace overwrites it)")
        world.clear()
        world.store.claim(owner)
        library = read(world)
    library.attach(world)
    classes: dict[str, frozenset[URIRef]] = {}
    for name in scenario.positions:
        if name in scenario.unknown:
            if world.has_object(name):
                raise InputError(f"{scenario.path}: [truth] unknown object {name!r} is defined by a world file")
            try:
                cls = world.resolve_class(scenario.unknown[name])
            except UnknownTermError as e:
                raise UnknownTermError(f"{scenario.path}: [truth] unknown object {name!r}: {e}") from None
            classes[name] = frozenset(closure([cls], lambda c: [o for g in (world.graph(ONTOLOGY), world.graph(
                ASSERTED)) for o in g.objects(c, RDFS.subClassOf) if isinstance(o, URIRef)]))
        elif not world.has_object(name):
            raise UnknownTermError(f"{scenario.path}: [truth] names {name!r}, which no world file defines "
                                   "(an object only the simulator knows goes in [truth] unknown)")
        else:
            classes[name] = frozenset(world.classes_of(name))
    connections = scenario.connections
    if connections is None:
        connections = [[r.source, r.target] for r in world.relations("topological")]
    for a, b in connections:
        for n in (a, b):
            if n not in scenario.positions:
                raise UnknownTermError(f"{scenario.path}: [truth] connection {a}-{b}: {n!r} has no true position")
    disturbances = [Disturbance(d["name"], frozenset(disturbance_kind(world, k, f"{scenario.path}: disturbance "
                                                                      f"{d['name']!r}") for k in d["kinds"]),
                                np.array(d["p0"]), np.array(d["u"]), np.array(d["v"]))
                    for d in scenario.disturbances]
    try:
        sim = Simulator.build(scenario.positions, robot=scenario.robot, disturbances=disturbances,
                              connections=connections, seed=scenario.seed,
                              noise=0.0 if scenario.noise == MODEL_NOISE else float(scenario.noise),
                              noise_from_models=scenario.noise == MODEL_NOISE, tolerance=scenario.tolerance,
                              classes=classes, miss_rate=scenario.miss_rate, false_rate=scenario.false_rate,
                              qualities={n: {quality_term(world, q, f"[truth] qualities of {n!r}"): v
                                             for q, v in t.items()} for n, t in scenario.qualities.items()})
    except AgrikbError as e:
        raise type(e)(f"{scenario.path}: {e}") from None
    return world, library, sim


def _step_matches(expected: str, step: Step) -> bool:
    parts = expected.split()
    if parts[0] != step.query or parts[1] != step.conclusion:
        return False
    if len(parts) > 2:
        return " ".join(parts[2:]) == getattr(step, PRINCIPAL[step.query])
    return True


def _describe_step(step: Step) -> str:
    value = getattr(step, PRINCIPAL[step.query])
    return f"{step.query} {step.conclusion}" + (f" {value}" if value and step.conclusion in ("yes",) else "")


def judge_truth(run: Run, world: WorldModel, sim: Simulator) -> tuple[RunOutcome, list[str]]:
    """The run's outcome judged on the truth too: a success only if, besides, the robot truly is
    (within the simulator's tolerance) at every object it believes it is at (a robot-object vector
    within 1 mm of zero) and truly holds every object it believes an end effector of it holds.
    Returns the outcome and, for each belief the truth contradicts, a line saying how."""
    out: list[str] = []
    robot = sim.robot
    for rel in world.hops(robot):
        if rel.vector is None or float(np.max(np.abs(rel.vector))) > 1e-3:
            continue
        other = rel.target
        if other not in sim.positions:
            continue
        off = sim.where(other) - sim.where(robot)
        if float(np.max(np.abs(off))) > sim.tolerance:
            out.append(f"the robot believes it is at {other}; it is truly {float(np.linalg.norm(off)):.3g} m away")
    for tool in world.parts(robot):
        if world.is_a(tool, AGK.EndEffector):
            for held in world.neighbours(tool, "topological"):
                if held not in sim.held and held in sim.positions:
                    out.append(f"the robot believes its {tool} holds {held}; it truly does not")
    if run.outcome != RunOutcome.SUCCESS:
        return RunOutcome.FAILED, out
    return (RunOutcome.FAILED if out else RunOutcome.SUCCESS), out


def compare(scenario: Scenario, run: Run, world: WorldModel, mode: str | None = None) -> list[str]:
    """Where the run differs from the scenario's expectations (empty: it met them). A run in another
    mode than the file's (``--planner`` on a thesis file) is held to its outcome and relation
    values, not to its steps, which belong to the file's mode."""
    exp = scenario.expect or {}
    out = []
    if "outcome" in exp and exp["outcome"] != run.outcome:
        out.append(f"outcome {run.outcome!r} ({run.reason}), expected {exp['outcome']!r}")
    steps = exp.get("steps", []) if (mode or scenario.mode) == scenario.mode else []
    if steps:
        for i, want in enumerate(steps):
            if i >= len(run.steps):
                out.append(f"step {i + 1}: expected {want!r}, the run ended after {len(run.steps)} steps")
                break
            if not _step_matches(want, run.steps[i]):
                out.append(f"step {i + 1}: expected {want!r}, got {_describe_step(run.steps[i])!r}")
                break
        if len(run.steps) > len(steps) and not out:
            out.append(f"the run took {len(run.steps)} steps, {len(steps)} expected")
    for r in exp.get("relations", []):
        src, tgt = r["relation"]
        try:
            values = world.values(src, tgt)
        except (UnknownTermError, LookupError):
            out.append(f"relation {src} - {tgt}: not in the world model")
            continue
        if r.get("current"):
            values = values[:1]
        want = np.array(r["vector"]) if "vector" in r else None
        hit = [v for v in values if (want is None or (v.vector is not None and np.allclose(v.vector, want, atol=1e-9)))
               and ("origin" not in r or v.origin == r["origin"])]
        if not hit:
            what = format_vector(want) if want is not None else "a value"
            had = ", ".join(f"{format_vector(v.vector)} {v.origin}" for v in values if v.vector is not None)
            current = "current " if r.get("current") else ""
            out.append(f"relation {src} - {tgt}: no {current}{r.get('origin', '')} value {what} (has: {had})")
    return out


def prepare(scenario: Scenario, store: str = "memory", planner: bool | None = None, *,
            replace: bool = False) -> QueryMachine:
    """Build a scenario's world, skills and simulator, and the machine that will run it; every
    file the scenario names is read and checked here, before anything runs. ``planner`` overrides
    the file's mode (True: planner mode, False: thesis mode); ``replace``: as :func:`build` has it."""
    clock = SimClock()
    world, library, sim = build(scenario, clock, store, replace=replace)
    use_planner = scenario.mode == "planner" if planner is None else planner
    try:
        return QueryMachine(world, library, sim, scenario.task, robot=scenario.robot,
                            max_steps=scenario.max_steps, tick=clock.tick, planner=use_planner)
    except AgrikbError as e:
        raise type(e)(f"{scenario.path}: {e}") from None


def run_scenario(scenario: Scenario, machine: QueryMachine | None = None) -> Result:
    """Run one scenario (prepared already, or now), and compare it with its expectations."""
    machine = machine or prepare(scenario)
    world = machine.world
    run = machine.run()
    mode = "planner" if machine.planner else "thesis"
    simulator = machine.executor if isinstance(machine.executor, Simulator) else None
    truth, against = judge_truth(run, world, simulator) if simulator is not None else (None, [])
    if not scenario.has_expectations:
        return Result(scenario, run, world, None, simulator=simulator, mode=mode, truth_outcome=truth,
                      truth_mismatches=against)
    mismatches = compare(scenario, run, world, mode)
    want = (scenario.expect or {}).get("truth_outcome")
    if want is not None and want != truth:
        mismatches.append(f"truth outcome {truth!r} ({'; '.join(against) or 'the run failed'}), expected {want!r}")
    return Result(scenario, run, world, not mismatches, mismatches, simulator=simulator, mode=mode,
                  truth_outcome=truth, truth_mismatches=against)


def packaged_scenarios() -> list[Path]:
    """The scenario files of the packaged suite, in order."""
    root = data_dir("scenarios")
    return [Path(str(f)) for f in sorted(root.iterdir(), key=lambda f: f.name) if f.name.endswith(".toml")]



def scenario_path(name: str | Path) -> Path:
    """The scenario file ``name`` means: a file, or else a packaged scenario by the name
    ``agrikb scenarios list`` prints (its ``name``, or its file name without ``.toml``)."""
    path = Path(name)
    if path.is_file():
        return path
    if len(path.parts) == 1:
        for f in packaged_scenarios():
            if str(name) in (f.stem, _declared_name(f)):
                return f
    raise InputError(f"{name}: no such scenario file, nor a packaged scenario of that name (agrikb scenarios list "
                     "names them)")


def _declared_name(path: Path) -> str | None:
    try:
        name = tomllib.loads(path.read_text(encoding="utf-8")).get("name")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None
    return name if isinstance(name, str) else None


__all__ = ["MODES", "Scenario", "Result", "load_scenario", "build", "prepare", "run_scenario", "packaged_scenarios",
           "compare", "SimClock", "scenario_path"]
