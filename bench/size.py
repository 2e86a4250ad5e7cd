"""One size of the benchmark, in its own process (so that its peak memory is its own).

    python -m bench.size --plants N --out FILE [--repeat R] [--reference] ...
    python -m bench.size --suite --out FILE [--repeat R]

``python -m bench`` starts this once per size and once for the scenario suite, with a time budget.
The figures are written to ``FILE`` (JSON) after each phase, so a run stopped at its budget still
reports what it measured; progress goes to stderr. Each phase and figure is described in
``bench/__main__.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from agrikb import Measured, WorldModel
from agrikb.decision import planning
from agrikb.kb.association import Detection, ScanSettings, absorb_scan
from agrikb.kb.namespace import AGK
from agrikb.kb.uncertainty import isotropic
from agrikb.sim.scenario import Scenario, load_scenario, run_scenario
from agrikb.skills.library import SKILL, SkillLibrary

from . import queries
from .floor import DictWorld
from .world import (
    SCENARIOS,
    THESIS,
    in_greenhouse,
    median_ms,
    open_world,
    peak_mib,
    plants_file,
    prepare_fast,
    prepare_reference,
    run_timed,
    seconds,
    thesis_scenarios,
    triples,
    world_files,
)

# Where the robot believes the stem is after looking at it (thesis scenario 2, step 8), and what
# a detection of a generated truss writes; the values only need to be finite.
ROBOT_STEM = (2.0, 4.0, 0.0)
DETECTED = (0.4, 0.1, 0.9)
SCAN_DETECTIONS = 20
STARTED = time.monotonic()
MARGIN = 10.0  # seconds kept at the end of the budget to write the figures and exit
FLOOR_INNER = 200  # the floor's operations take microseconds: each timing is of this many calls


class BudgetExceeded(BaseException):  # noqa: N818 - not an error of agrikb: agrikb's handlers must let it through
    """The reference stack ran out of its time budget."""


def say(plants: int | None, text: str) -> None:
    where = f"{plants} plants" if plants is not None else "suite"
    print(f"bench [{where}] {text}", file=sys.stderr, flush=True)


class Figures(dict):
    """The figures so far, written to a file after every change."""

    def __init__(self, path: Path, **initial: Any) -> None:
        super().__init__(**initial)
        self.path = path
        self.save()

    def save(self) -> None:
        tmp = self.path.with_suffix(".part")
        tmp.write_text(json.dumps(self), encoding="utf-8")
        os.replace(tmp, self.path)

    def put(self, **values: Any) -> None:
        self.update(values)
        self.save()


def reference_budget(args: argparse.Namespace) -> float:
    """The seconds left for the reference; 0 is no limit, so at least one second."""
    if not args.budget:
        return 0
    return max(1.0, args.budget - MARGIN - (time.monotonic() - STARTED))


@contextmanager
def budget(seconds_: float) -> Iterator[None]:
    """Raise :class:`BudgetExceeded` in this thread after ``seconds_`` (SIGALRM; 0: no budget)."""
    if seconds_ <= 0:
        yield
        return

    def expire(signum: int, frame: Any) -> None:
        raise BudgetExceeded

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds_)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def trusses(plants: int, n: int) -> list[str]:
    """``n`` generated trusses spread over the greenhouse (each plant has at least three); fewer
    if the greenhouse has fewer."""
    candidates = [f"truss-p{i}-{k}" for k in range(3) for i in range(plants)]
    n = min(n, len(candidates))
    return [candidates[(j * len(candidates)) // n] for j in range(n)]


def absorb(world: WorldModel, target: str, vector: tuple[float, float, float]) -> None:
    """One detection absorbed as query step C writes it: the execution with its provenance, the
    measured relation robot-target, in one transaction (integrity checked), then its inference."""
    with world.transaction():
        execution = world.record_execution(SKILL.look, target, "robot", instruments=["camera"])
        world.set_relation("robot", target, vector, Measured(execution))
    world.ensure_inferred()


def scan_detections(world: WorldModel, plant: int, n: int, rng: np.random.Generator) -> list[Detection]:
    """``n`` anonymous detections of a scan around generated plant ``plant``'s stem, whose relation
    with the robot is known: every truss, peduncle and leaf of the plant where the world model
    believes it (a few millimetres off), and as many new trusses beside the plant as make ``n``."""
    stem = f"stem-p{plant}"
    base = world.relation("robot", stem)
    assert base is not None and base.vector is not None
    seen: list[tuple[str, np.ndarray]] = []
    for organ in world.neighbours(stem, "topographic", excluding=["robot"]):
        hop = world.relation(stem, organ)
        assert hop is not None and hop.vector is not None
        seen.append((organ, base.vector + hop.vector))
        for truss in world.neighbours(organ, "topographic", excluding=["robot", stem]):
            far = world.relation(organ, truss)
            assert far is not None and far.vector is not None
            seen.append((truss, base.vector + hop.vector + far.vector))
    kinds = {"truss": AGK.Truss, "peduncle": AGK.Peduncle, "leaf": AGK.Leaf}
    out = [Detection(kinds[name.split("-", 1)[0]], v + rng.normal(0, 0.003, 3), isotropic(0.005))
           for name, v in seen[:n]]
    while len(out) < n:  # trusses nobody listed, each well apart from the others
        k = len(out)
        out.append(Detection(AGK.Truss, base.vector + np.array([0.6 + 0.5 * k, -0.4, 1.0 + 0.1 * k]), isotropic(0.005)))
    return out


def scan(world: WorldModel, plant: int, settings: ScanSettings, detections: list[Detection]) -> None:
    """One scan absorbed as query step C writes it: the execution, every detection associated with
    what is known within two hops of the stem or made new, in one transaction, then its inference."""
    with world.transaction():
        execution = world.record_execution(SKILL.scan, f"stem-p{plant}", "robot", instruments=["camera"])
        absorb_scan(world, "robot", f"stem-p{plant}", detections, execution, settings)
    world.ensure_inferred()


def scans(world: WorldModel, figures: Figures, prefix: str, plants: int, repeat: int, warmup: int = 1) -> None:
    """Scans of 20 detections, each around another plant (the robot has seen its stem), absorbed
    with their inference: the median and the worst of ``repeat``."""
    library = SkillLibrary.load([SCENARIOS / "extensions" / "scan.ttl"])
    settings = library.skill("scan").scan
    assert settings is not None
    rng = np.random.default_rng(0)
    chosen = [(j * plants) // (repeat + warmup) for j in range(repeat + warmup)]
    times = []
    for k, plant in enumerate(chosen):
        absorb(world, f"stem-p{plant}", ROBOT_STEM)
        found = scan_detections(world, plant, SCAN_DETECTIONS, rng)
        took = seconds(lambda: scan(world, plant, settings, found))  # noqa: B023 - called at once
        if k >= warmup:
            times.append(took * 1000)
    figures.put(**{f"{prefix}scan_ms": statistics.median(times), f"{prefix}scan_max_ms": max(times)})


def plans(world: WorldModel, library: SkillLibrary, figures: Figures, prefix: str, repeat: int) -> None:
    """Plans for the world's task (the thesis' truss), as planner mode asks for them: its
    neighbourhood, the abstract state, the problem, and Fast Downward's process. The domain is made
    first, as a planner-mode machine makes it; the first plan of the process is ``plan_first_ms``,
    the median of ``repeat`` more ``plan_ms``, and the worst of all ``plan_max_ms``."""
    domain, goals = queries.task_goals(world, library)
    times = [seconds(lambda: planning.plan(world, library, goals, domain=domain)) * 1000
             for _ in range(max(1, repeat) + 1)]
    figures.put(**{f"{prefix}plan_first_ms": times[0], f"{prefix}plan_ms": statistics.median(times[1:]),
                   f"{prefix}plan_max_ms": max(times)})


def cut(world: WorldModel, truss: str) -> None:
    """One truss cut from its peduncle, as the harvest's cut writes it, then its inference (what the
    attachment entailed, the truss and its tomatoes being part of the plant, is retracted)."""
    world.disconnect(truss, truss.replace("truss", "peduncle", 1))
    world.ensure_inferred()


# Run in a fresh process, so that neither this process' memory nor its figures are touched.
FLOOR = ("import sys, time, pyoxigraph as ox; store = ox.Store(); start = time.perf_counter(); "
         "store.load(path=sys.argv[1], format=ox.RdfFormat.N_QUADS); print(time.perf_counter() - start)")


def store_floor(world: WorldModel, directory: Path) -> float:
    """How long Oxigraph alone takes to index the ready world: its quads dumped to an N-Quads file,
    then loaded into an empty memory store by a fresh process, with no Python work per statement:
    the store's own share of any load of this world, which ``ready_s`` is compared with."""
    import pyoxigraph as ox

    path = directory / "ready.nq"
    try:
        world.store.oxigraph.dump(str(path), format=ox.RdfFormat.N_QUADS)  # type: ignore[attr-defined]
        done = subprocess.run([sys.executable, "-c", FLOOR, str(path)], capture_output=True, text=True,
                              check=True)
        return float(done.stdout)
    finally:
        path.unlink(missing_ok=True)


def ready(files: list[Path], reference: bool) -> tuple[WorldModel, dict[str, float]]:
    """A world model of ``files`` ready to decide (loaded, then inferred), and how long that took."""
    world = open_world(reference)
    load = seconds(lambda: [world.load(f) for f in files])
    infer = seconds(world.ensure_inferred)
    return world, {"load_s": load, "infer_s": infer, "ready_s": load + infer}


def micro(world: WorldModel, library: SkillLibrary, figures: Figures, prefix: str, plants: int, repeat: int,
          warmup: int = 1, snapshot: Callable[[WorldModel], Any] | None = None) -> Any:
    """The single operations on a ready world, in the order a decision meets them; each is put
    into ``figures`` as soon as it is measured (names prefixed by ``prefix``), as the median of
    ``repeat`` calls after ``warmup`` calls. Returns what ``snapshot`` made of the world just
    before the path was timed."""
    figures.put(**{f"{prefix}check_ms": median_ms(lambda: library.check(world, "move", "truss"), repeat, warmup)})
    figures.put(**{f"{prefix}hop_ms": median_ms(lambda: world.neighbours("stem"), repeat, warmup)})
    absorb(world, "stem", ROBOT_STEM)  # the robot has looked at the stem: robot-stem-peduncle-truss
    taken = snapshot(world) if snapshot is not None else None
    figures.put(**{f"{prefix}path_ms": median_ms(lambda: world.path("robot", "truss"), repeat, warmup)})
    figures.put(**{f"{prefix}least_path_ms": median_ms(lambda: world.least_uncertain_path("robot", "truss"), repeat,
                                                       warmup)})
    # A derivation writes robot-truss, after which the path is one hop: it is timed once.
    figures.put(**{f"{prefix}derive_ms": seconds(lambda: (world.derive("robot", "truss"), world.ensure_inferred()))
                   * 1000})
    figures.put(**{f"{prefix}check_holds_ms": median_ms(lambda: library.check(world, "move", "truss"), repeat,
                                                         warmup)})
    targets = trusses(plants, repeat + warmup)  # a new relation each time: inference has work
    it = iter(targets)
    figures.put(**{f"{prefix}absorb_ms": median_ms(lambda: absorb(world, next(it), DETECTED),
                                                   len(targets) - warmup, warmup)})
    return taken


def cuts(world: WorldModel, figures: Figures, prefix: str, plants: int, repeat: int, warmup: int = 1) -> None:
    """Trusses cut from their peduncles (last: it changes the world), the median of ``repeat``."""
    targets = trusses(plants, repeat + warmup)
    it = iter(targets)
    figures.put(**{f"{prefix}retract_ms": median_ms(lambda: cut(world, next(it)), len(targets) - warmup, warmup)})


def floor_figures(floor: DictWorld, figures: Figures, plants: int, repeat: int) -> None:
    """The same operations on the dictionaries (see :mod:`bench.floor`)."""
    passed = frozenset({"truss", "peduncle"})

    def many(fn: Callable[[], object]) -> Callable[[], None]:
        def run() -> None:
            for _ in range(FLOOR_INNER):
                fn()
        return run

    def per_call(fn: Callable[[], object]) -> float:
        return median_ms(many(fn), repeat) / FLOOR_INNER

    figures.put(dict_relations=len(floor), dict_check_ms=per_call(lambda: floor.check("robot", "truss")),
                dict_hop_ms=per_call(lambda: floor.neighbours("stem", frozenset({"robot"}))),
                dict_path_ms=per_call(lambda: floor.composed("robot", "truss")),
                dict_step_ms=per_call(lambda: floor.step("robot", "truss", "stem", passed)))
    targets = trusses(plants, repeat + 1)
    it = iter(targets)
    figures.put(dict_absorb_ms=median_ms(lambda: floor.set_relation("robot", next(it), np.array(DETECTED)),
                                         len(targets) - 1))


def steps(scenarios: list[Scenario], prepare: Callable[[Scenario], Any], figures: Figures, prefix: str,
          plants: int) -> None:
    """Run each scenario, freshly prepared, on the benchmark world; time every step."""
    by_scenario: dict[str, list[float]] = {}
    by_query: dict[str, list[float]] = {}
    prepare_s = []
    for sc in scenarios:
        start = time.perf_counter()
        machine = prepare(sc)
        prepare_s.append(time.perf_counter() - start)
        timed = run_timed(sc, machine)
        del machine  # one world at a time: the next one is built before this name is rebound
        by_scenario[sc.name] = [t * 1000 for _, t in timed]
        for letter, t in timed:
            by_query.setdefault(letter, []).append(t * 1000)
        every = [t for ts in by_scenario.values() for t in ts]
        figures.put(**{f"{prefix}step_ms": statistics.median(every), f"{prefix}steps": len(every),
                       f"{prefix}step_max_ms": max(every), f"{prefix}prepare_s": statistics.median(prepare_s),
                       f"{prefix}step_scenarios": list(by_scenario),
                       f"{prefix}step_ms_by_scenario": {k: statistics.median(v) for k, v in by_scenario.items()},
                       f"{prefix}step_ms_by_query": {k: statistics.median(v) for k, v in sorted(by_query.items())},
                       f"{prefix}step_samples_ms": by_scenario})
        say(plants, f"{prefix or 'fast '}steps of {sc.name}: median {statistics.median(by_scenario[sc.name]):.2f} ms "
                    f"over {len(timed)} (prepared in {prepare_s[-1]:.2f} s)")


def size(args: argparse.Namespace, figures: Figures) -> None:
    n = args.plants
    names = [x for x in args.step_scenarios.split(",") if x]
    with tempfile.TemporaryDirectory(prefix="agrikb-bench-") as tmp:
        gen = seconds(lambda: plants_file(Path(tmp), n))
        plants = Path(tmp) / f"plants-{n}.ttl"
        base = thesis_scenarios()
        big = [in_greenhouse(sc, plants) for sc in base]
        chosen = [sc for sc in big if not names or sc.name in names]
        if not chosen:
            raise ValueError(f"no thesis scenario is called {', '.join(names)}")
        files = world_files(base[0], plants)
        say(n, f"generated in {gen:.2f} s; loading {', '.join(f.name for f in files)}")
        figures.put(generate_s=gen, world_files=[f.name for f in files])

        # The fast path: ready to decide, then each operation, the floor, the queries, the steps.
        world, times = ready(files, reference=False)
        counts = triples(world)
        figures.put(**times, triples=sum(counts.values()), graphs=counts, peak_mib=peak_mib())
        say(n, f"ready in {times['ready_s']:.2f} s (load {times['load_s']:.2f} s, infer {times['infer_s']:.2f} s), "
               f"{figures['triples']:,} triples, peak {figures['peak_mib']:.0f} MiB")
        figures.put(store_floor_s=store_floor(world, Path(tmp)))
        say(n, f"Oxigraph alone indexes the ready world in {figures['store_floor_s']:.2f} s")
        library = SkillLibrary.load(base[0].skills)
        library.attach(world)
        floor = micro(world, library, figures, "", n, args.repeat, snapshot=DictWorld.of)
        say(n, f"check {figures['check_ms']:.2f} ms, hop {figures['hop_ms']:.2f} ms, path {figures['path_ms']:.2f} ms, "
               f"absorb {figures['absorb_ms']:.2f} ms")
        floor_figures(floor, figures, n, args.repeat)
        figures.put(queries=queries.measure(world, args.repeat))
        say(n, f"queries: {len(figures['queries'])} measured")
        plans(world, library, figures, "", args.repeat)
        say(n, f"plan {figures['plan_ms']:.0f} ms (first {figures['plan_first_ms']:.0f} ms, "
               f"worst {figures['plan_max_ms']:.0f} ms)")
        scans(world, figures, "", n, args.repeat)
        say(n, f"scan of {SCAN_DETECTIONS} {figures['scan_ms']:.2f} ms (worst {figures['scan_max_ms']:.2f} ms)")
        cuts(world, figures, "", n, args.repeat)
        say(n, f"cut {figures['retract_ms']:.2f} ms")
        world.close()
        del world, floor, library  # the library holds the world it was attached to
        steps(chosen, prepare_fast, figures, "", n)
        if not all(sc.name in figures["step_scenarios"] for sc in chosen):
            raise AssertionError("a step scenario did not run")
        figures.put(peak_end_mib=peak_mib())

        if not args.reference:
            return
        # The reference (base stack) on the same world, in the same process, in what is left of the
        # budget; it stops where the budget ends, and keeps what it measured.
        left = reference_budget(args)
        try:
            with budget(left):
                ref, times = ready(files, reference=True)
                figures.put(**{f"reference_{k}": v for k, v in times.items()},
                            reference_triples=sum(triples(ref).values()))
                say(n, f"reference ready in {times['ready_s']:.2f} s")
                library = SkillLibrary.load(base[0].skills)
                library.attach(ref)
                # No warm-up: a reference operation takes up to seconds, its first call is like the others.
                micro(ref, library, figures, "reference_", n, args.reference_repeat, warmup=0)
                cuts(ref, figures, "reference_", n, 1, warmup=0)  # owlrl's whole closure again: once
                ref.close()
                del ref
                # Reference steps scenario by scenario, each kept only once it ran whole.
                steps(chosen, prepare_reference, figures, "reference_", n)
        except BudgetExceeded:
            figures.put(reference_error=f"stopped at the end of the budget ({left:.0f} s were left for it)")
            say(n, figures["reference_error"])
        figures.put(peak_total_mib=peak_mib())


def suite(args: argparse.Namespace, figures: Figures) -> None:
    """The four thesis scenarios end to end on their own worlds, after a warm-up, in this process:
    read the file, build the world, run the machine, compare with the expectations."""

    def once(prepare: Callable[[Scenario], Any]) -> None:
        for name in THESIS:
            sc = load_scenario(SCENARIOS / f"{name}.toml")
            result = run_scenario(sc, prepare(sc))
            result.world.close()
            if result.met is False:
                raise AssertionError(f"{sc.name}: {'; '.join(result.mismatches)}")

    warm = seconds(lambda: once(prepare_fast))
    say(None, f"warm-up {warm:.2f} s")
    times = [seconds(lambda: once(prepare_fast)) for _ in range(max(1, args.repeat))]
    figures.put(scenarios_s=statistics.median(times), scenarios_warmup_s=warm, scenarios_runs=len(times))
    say(None, f"four thesis scenarios: median {figures['scenarios_s']:.2f} s over {len(times)} runs")
    if args.reference:
        left = reference_budget(args)
        try:
            with budget(left):
                once(prepare_reference)  # warm-up of the reference's own code paths
                ref = [seconds(lambda: once(prepare_reference)) for _ in range(max(1, args.reference_repeat))]
                figures.put(reference_scenarios_s=statistics.median(ref))
                say(None, f"reference: median {figures['reference_scenarios_s']:.2f} s")
        except BudgetExceeded:
            figures.put(reference_error=f"stopped at the end of the budget ({left:.0f} s were left for it)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.size", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--plants", type=int, help="generated plants around the thesis' world")
    what.add_argument("--suite", action="store_true", help="the thesis scenarios on their own worlds")
    parser.add_argument("--out", type=Path, required=True, help="where the figures go (JSON)")
    parser.add_argument("--repeat", type=int, default=7, help="repetitions of each timed operation")
    parser.add_argument("--reference", action="store_true", help="also measure the base stack")
    parser.add_argument("--reference-repeat", type=int, default=3)
    parser.add_argument("--budget", type=float, default=0,
                        help="seconds this process may take (the caller stops it then); the reference stops "
                             f"{MARGIN:g} s before, keeping what it measured (0: no limit)")
    parser.add_argument("--step-scenarios", default="",
                        help="the thesis scenarios (by name, comma-separated) whose steps are timed; default all")
    args = parser.parse_args(argv)
    if args.plants is not None and args.plants < 1:
        parser.error("--plants must be 1 or more")
    figures = Figures(args.out, **({"plants": args.plants} if args.plants is not None else {}))
    try:
        (suite if args.suite else size)(args, figures)
    except Exception as e:
        figures.put(error=f"{type(e).__name__}: {e}")
        traceback.print_exc()
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
