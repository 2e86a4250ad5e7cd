"""The benchmark world: the thesis scenarios set in a greenhouse of N generated plants.

The thesis scenarios' worlds (its prior world, figure 3.5, and its task) define the robot and the
origin; the generated plants (``agrikb.sim.generate`` without its header) hang from ``:greenhouse`` and
stand on ``:ground``, which :data:`GREENHOUSE` adds (as ``greenhouse-robot.ttl`` has them, without
its robot). ``thesis-plant.ttl`` defines them too, but it also attaches a leaf to the thesis' stem,
and query F of scenario 4 then hops from the stem to that leaf rather than to the peduncle: the run
would no longer be the thesis' table 3.6. With :data:`GREENHOUSE`, each thesis scenario runs
unchanged on the bigger world, and :func:`run_timed` checks that it still meets its expectations
step for step. Its simulator knows the thesis' connections only (the generated plants are away
from the robot's task, as the rest of a greenhouse is).

Two stacks build the same world: the fast path (``agrikb`` as it is: the default store and reasoner,
through :func:`agrikb.sim.scenario.prepare`), and the reference, the base stack (rdflib's memory store,
owlrl over the whole world, pyshacl) that :func:`prepare_reference` builds.
"""

from __future__ import annotations

import dataclasses
import re
import resource
import statistics
import time
from collections.abc import Callable
from pathlib import Path

from agrikb import WorldModel
from agrikb.decision.machine import QueryMachine
from agrikb.kb.reasoning import as_reasoner, owlrl_closure
from agrikb.kb.store import WORLD_GRAPHS
from agrikb.kb.world import ONTOLOGY
from agrikb.resources import data_dir
from agrikb.sim.generate import generate
from agrikb.sim.scenario import Scenario, SimClock, build, load_scenario, prepare, run_scenario

SCENARIOS = Path(str(data_dir("scenarios")))
THESIS = ("thesis-1-no-disturbance", "thesis-2-visual-occlusion", "thesis-3-spatial-occlusion",
          "thesis-4-stem-obstruction")
GREENHOUSE = """@prefix agk: <https://w3id.org/agrikb/ontology#> .
@prefix : <https://w3id.org/agrikb/id/> .
:greenhouse a agk:Greenhouse ; agk:name "greenhouse" .
:ground a agk:Ground ; agk:name "ground" ; agk:partOf :greenhouse .
"""
FAST_STORE = "memory"  # the store agrikb.sim.scenario.prepare uses by default
REFERENCE_STORE = "memory:rdflib"
# The query machine's step methods (machine.py, one per query of the thesis' figure 3.3).
STEP_METHODS = {"A": "a_preconditions", "B": "b_detection", "C": "c_detect", "D": "d_related_object",
                "E": "e_act", "F": "f_connected_object", "G": "g_plan"}


def thesis_scenarios() -> list[Scenario]:
    """The four thesis scenarios (tables 3.3-3.6), as their files have them."""
    return [load_scenario(SCENARIOS / f"{name}.toml") for name in THESIS]


def plants_file(directory: Path, plants: int, seed: int = 0) -> Path:
    """``plants`` generated plants, without the greenhouse and robot header, in ``directory``; the
    greenhouse and its ground are written beside it (:func:`greenhouse_file`)."""
    return generate(directory / f"plants-{plants}.ttl", plants, seed, progress=False, header=False)


def greenhouse_file(plants: Path) -> Path:
    """The file of :data:`GREENHOUSE`, beside the plants' file."""
    path = plants.with_name("greenhouse.ttl")
    if not path.is_file():
        path.write_text(GREENHOUSE, encoding="utf-8")
    return path


def thesis_connections(scenario: Scenario) -> list[list[str]]:
    """The connections the scenario's simulator has on the scenario's own world (those of its
    world files): the simulator of the bigger world gets the same ones."""
    if scenario.connections is not None:
        return scenario.connections
    world, _, _ = build(scenario)
    try:
        return [[r.source, r.target] for r in world.relations("topological")]
    finally:
        world.close()


def world_files(scenario: Scenario, plants: Path) -> list[Path]:
    """The scenario's world files, then the greenhouse with its ground, then the generated plants."""
    return [*scenario.worlds, greenhouse_file(plants), plants]


def in_greenhouse(scenario: Scenario, plants: Path) -> Scenario:
    """The scenario set in the bigger world: the same task, truth and expectations."""
    return dataclasses.replace(scenario, worlds=world_files(scenario, plants),
                               connections=thesis_connections(scenario))


def prepare_reference(scenario: Scenario) -> QueryMachine:
    """:func:`agrikb.sim.scenario.prepare` on the base stack: rdflib's memory store and owlrl over the
    whole world after every structural change (pyshacl checks the conditions on both stacks).
    ``build`` reads the files; the reasoner is then replaced by owlrl and the inferred graph
    computed again from scratch, so all of it is owlrl's."""
    clock = SimClock()
    world, library, sim = build(scenario, clock, REFERENCE_STORE)
    world.reasoner = as_reasoner(owlrl_closure)
    world.infer()
    return QueryMachine(world, library, sim, scenario.task, robot=scenario.robot, max_steps=scenario.max_steps,
                        tick=clock.tick)


def open_world(reference: bool) -> WorldModel:
    """An empty world model on the fast path or on the reference stack, with a simulated clock."""
    if reference:
        return WorldModel.open(REFERENCE_STORE, reasoner=owlrl_closure, clock=SimClock())
    return WorldModel.open(FAST_STORE, clock=SimClock())


def prepare_fast(scenario: Scenario) -> QueryMachine:
    """The fast path: agrikb's own :func:`~agrikb.sim.scenario.prepare` on its default store."""
    return prepare(scenario)


def triples(world: WorldModel) -> dict[str, int]:
    """The statements of each graph of the world model (ontology, asserted, inferred, provenance)."""
    return {re.split(r"[/#:]", str(g))[-1]: len(world.graph(g)) for g in (ONTOLOGY, *WORLD_GRAPHS)}


def peak_mib() -> float:
    """This process' peak resident memory so far (Linux reports ru_maxrss in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def seconds(fn: Callable[[], object]) -> float:
    """The wall time of one call of ``fn``."""
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def median_ms(fn: Callable[[], object], repeat: int, warmup: int = 1) -> float:
    """The median wall time of ``fn`` in milliseconds, over ``repeat`` calls after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    return statistics.median(seconds(fn) for _ in range(max(1, repeat))) * 1000


def timed_steps(machine: QueryMachine) -> list[tuple[str, float]]:
    """Wrap the machine's step methods so that each call is timed; the list fills as it runs with
    (query letter, seconds), one entry per step of the trace."""
    out: list[tuple[str, float]] = []
    for letter, name in STEP_METHODS.items():
        method = getattr(machine, name, None)
        if method is None:
            raise AttributeError(f"QueryMachine has no step method {name!r} (query {letter}); update bench/world.py")

        def timed(method: Callable[[], str] = method, letter: str = letter) -> str:
            start = time.perf_counter()
            try:
                return method()
            finally:
                out.append((letter, time.perf_counter() - start))

        setattr(machine, name, timed)
    return out


def run_timed(scenario: Scenario, machine: QueryMachine) -> list[tuple[str, float]]:
    """Run a prepared scenario; its steps' (query letter, seconds). Raises if the run did not meet
    the scenario's expectations (the bigger world must not change the thesis' trace)."""
    steps = timed_steps(machine)
    result = run_scenario(scenario, machine)
    result.world.close()
    if result.met is False:
        raise AssertionError(f"{scenario.name} on the benchmark world: {'; '.join(result.mismatches)}")
    if len(steps) != len(result.run.steps):
        raise AssertionError(f"{scenario.name}: {len(steps)} timed steps for {len(result.run.steps)} in the trace")
    return steps
