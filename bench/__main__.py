"""agrikb's benchmark: how fast the world model lets the robot decide, from 10 to 10,000 plants.

    python -m bench [--json] [--quick] [--sizes 10,100,1000,10000] [--budget 1200] [--reference-max 100]

The world of size N is the thesis scenarios' world (its prior world and task) with a greenhouse and
N generated plants around it (``bench/world.py``). Each size runs in its own process, within
``--budget`` seconds (beyond it the size is reported with an ``error`` and the figures it did not
reach as null), and measures, as medians:

* ``triples``: the statements of all graphs of the world model once ready (ontology, asserted,
  inferred, provenance; per graph under ``graphs``).
* ``ready_s``: load the world files and infer (``world.ensure_inferred()``); ``load_s``, ``infer_s``.
* ``store_floor_s``: Oxigraph alone indexing the ready world (its quads dumped to N-Quads, loaded
  into an empty memory store by a fresh process, no Python work per statement): the store's own
  share of any load of this world; ``ready_vs_floor`` = ``ready_s`` / ``store_floor_s``.
* ``peak_mib``: the process' peak resident memory once ready (``peak_end_mib``: after the fast path's
  scenario runs, ``peak_total_mib``: at the end, the reference included).
* ``check_ms``: one precondition check, ``library.check(world, "move", "truss")`` (not holding yet;
  ``check_holds_ms`` once robot-truss is known).
* ``hop_ms``: one one-hop traversal, ``world.neighbours("stem")``.
* ``path_ms``: one path derivation's read, ``world.path("robot", "truss")`` once robot-stem is known
  (three hops); ``least_path_ms``: the path a derivation takes, the least uncertain of those known
  (``world.least_uncertain_path``, Dijkstra on the values' covariances), ``least_path_vs_path`` its
  ratio to the fewest-hop path; ``derive_ms``: the derivation itself (path, sum, write, inference),
  timed once.
* ``step_ms``: one query-machine step: every step of the thesis scenarios 1-4 (65 steps), each scenario
  freshly prepared on the big world, each step method timed (``step_ms_by_query``,
  ``step_ms_by_scenario``, ``step_max_ms``); every run is checked against the thesis' trace.
* ``absorb_ms``: one detection absorbed with its inference: an execution with provenance and a new
  measured relation robot - generated truss, in one transaction, then ``world.ensure_inferred()``.
* ``scan_ms``: one scan of 20 anonymous detections around a generated plant whose stem the robot
  has seen (its trusses, peduncles and leaves where the world model believes them, and new trusses
  beside it), associated and absorbed (``agrikb.kb.association.absorb_scan``: candidates within two
  hops of the stem, the joint assignment, observations, new objects, integrity) with its
  inference; ``scan_max_ms`` the worst of them.
* ``plan_ms``: one plan for the thesis' task as planner mode asks for it (``planning.plan``: the
  task's neighbourhood, the abstract state over it, the problem, Fast Downward's process), the
  median after the first; ``plan_first_ms`` the first plan of the process (its domain made before, as
  planner mode makes it); ``plan_max_ms`` the worst of them all; ``plan_query_max_ms`` the slowest
  of the planner's queries (``plan_*`` in ``queries``).
* ``retract_ms``: one removal absorbed with its inference: a generated truss cut from its peduncle
  (``world.disconnect``, as the harvest's cut), then ``world.ensure_inferred()`` (delete and
  rederive; the reference recomputes owlrl's closure, timed once); measured after the queries.
* ``queries``: each packaged SPARQL query (``bench/queries.py``) with the bindings the code gives it.
* ``reopen_s``, ``import_disk_s``, ``import_sparql_s``, ``disk_peak_mib`` (and ``import_disk_vs_ready``,
  ``import_sparql_vs_ready``: each import over bench/disk.py's own load of the same file into memory,
  not over this row's ``ready_s``): the stores, measured by ``bench/disk.py`` on a generated
  greenhouse of the same size, each in a fresh process within the size's budget:
  a disk world model reopened and its first decision step answered, the file imported into a new disk
  store and to a local ``oxigraph serve``, and the reopened disk world model's peak memory
  (``--no-stores`` leaves them null).
* ``scenarios_s`` (top level): the four thesis scenarios end to end on their own worlds, after a
  warm-up, in one process.

Baselines, in the same process on the same world: ``dict_*``, the floor, the same operations on
plain dictionaries (``bench/floor.py``); ``reference_*``, the base stack (rdflib's memory store, owlrl,
pyshacl) for sizes up to ``--reference-max``, in what is left of the size's budget (it keeps the
scenarios it ran whole; ``reference_error`` says when it stopped), null beyond. Every ratio is the
figure divided by its baseline, so below 1 is faster than the baseline: ``X_vs_dict``,
``X_vs_reference`` (``step_vs_reference`` over the same scenarios' steps), ``X_vs_10`` (the same
figure at 10 plants, when 10 is among the sizes). ``targets`` holds the project's targets, evaluated at
the largest size that has each figure.

Progress goes to stderr, the results to stdout: a table, or with ``--json`` one JSON object. The
exit code is 1 if a size or the suite failed or ran out of its budget (the figures are printed all
the same), else 0.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.metadata
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
SIZES = (10, 100, 1000, 10000)
QUICK_SIZES = (10, 100)
QUICK_STEP_SCENARIOS = "thesis-2"  # ten steps, queries A to E
# Issue 5's targets, at 10,000 plants on this 2-core machine: (figure, upper limit, in words).
TARGETS = (("ready_s", 30.0, "ready to decide <= 30 s"), ("peak_mib", 4096.0, "peak memory <= 4 GiB"),
           ("step_ms", 5.0, "query-machine step <= 5 ms"), ("absorb_ms", 20.0, "detection absorbed <= 20 ms"),
           ("step_vs_10", 2.0, "step within 2x of 10 plants"), ("scenarios_s", 1.0, "thesis suite < 1 s"),
           ("scan_ms", 20.0, "scan of 20 detections absorbed <= 20 ms"),
           ("least_path_ms", 5.0, "derivation's choice among paths <= 5 ms"),
           ("plan_ms", 500.0, "a plan, planner process included, <= 0.5 s"),
           ("plan_max_ms", 500.0, "every plan, the first of the process too, <= 0.5 s"),
           ("plan_query_max_ms", 50.0, "each planning query <= 50 ms"),
           ("reopen_s", 2.0, "disk world model reopened, first step answered <= 2 s"),
           ("import_disk_vs_ready", 1.5, "import into a disk store <= 1.5x memory"),
           ("import_sparql_vs_ready", 3.0, "import to a SPARQL server <= 3x memory"),
           ("disk_peak_mib", 1024.0, "disk world model peak memory <= 1 GiB"))
# What bench/disk.py measures of the stores, as each row carries it.
STORE_FIGURES = ("reopen_s", "import_disk_s", "import_sparql_s", "disk_peak_mib", "import_disk_vs_ready",
                 "import_sparql_vs_ready")
RATIO_FIGURES = ("ready_s", "check_ms", "hop_ms", "path_ms", "least_path_ms", "step_ms", "absorb_ms", "retract_ms")
DICT_FIGURES = ("check_ms", "hop_ms", "path_ms", "step_ms", "absorb_ms")
# The figures every result has, null where they were not measured.
NULL_FIGURES = ("triples", "ready_s", "load_s", "infer_s", "peak_mib", "check_ms", "hop_ms", "path_ms", "least_path_ms",
                "derive_ms", "scan_ms", "scan_max_ms", "plan_ms", "plan_first_ms", "plan_max_ms", "plan_query_max_ms",
                "store_floor_s", "step_ms", "steps", "absorb_ms", "retract_ms", *STORE_FIGURES,
                *(f"dict_{f}" for f in DICT_FIGURES),
                *(f"reference_{f}" for f in (*RATIO_FIGURES, "derive_ms", "steps")))


def say(text: str) -> None:
    print(f"bench: {text}", file=sys.stderr, flush=True)


def machine() -> dict[str, Any]:
    """Where the figures come from."""
    versions = {}
    for dist in ("agrikb", "rdflib", "pyoxigraph", "owlrl", "pyshacl", "numpy"):
        try:
            versions[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            versions[dist] = None
    memory = None
    with contextlib.suppress(OSError, ValueError, IndexError):
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                memory = round(int(line.split()[1]) / 1024 / 1024, 1)
    cpu = platform.processor() or None
    with contextlib.suppress(OSError, StopIteration):
        cpu = next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                   if line.startswith("model name"))
    commit = None
    with contextlib.suppress(OSError, subprocess.SubprocessError):
        git = ["git", "-C", str(HERE.parent)]
        commit = subprocess.run([*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                timeout=10).stdout.strip() or None
        changed = subprocess.run([*git, "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                                 text=True, timeout=10).stdout.strip()
        if commit and changed:
            commit += "+changes"
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {"cpu_count": os.cpu_count(), "cpus_usable": usable, "cpu": cpu, "memory_gib": memory,
            "python": platform.python_version(), "implementation": platform.python_implementation(),
            "platform": platform.platform(), "versions": versions, "commit": commit,
            "date": datetime.now(UTC).isoformat(timespec="seconds")}


def child(args: list[str], budget: float, what: str) -> dict[str, Any]:
    """Run ``python -m bench.size ARGS`` within ``budget`` seconds; its figures, with ``error`` set
    if it failed or ran out of time (the figures it wrote before are kept)."""
    with tempfile.TemporaryDirectory(prefix="agrikb-bench-") as tmp:
        out = Path(tmp) / "figures.json"
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(HERE.parent),
                                                                        os.environ.get("PYTHONPATH")])))
        cmd = [sys.executable, "-m", "bench.size", *args, "--out", str(out), "--budget", f"{budget:g}"]
        start = time.monotonic()
        error = None
        try:
            proc = subprocess.run(cmd, stdout=sys.stderr, env=env, timeout=budget)
            if proc.returncode:
                error = f"exit code {proc.returncode}"
        except subprocess.TimeoutExpired:
            error = f"exceeded {budget:g} s budget"
        figures = json.loads(out.read_text(encoding="utf-8")) if out.is_file() else {}
        figures["wall_s"] = time.monotonic() - start
        if error is not None:
            figures["error"] = figures.get("error") or error
            if error.startswith("exceeded"):
                figures["error"] = error
            say(f"{what}: {figures['error']}")
        return figures


def stores(plants: int, repeat: int, budget: float) -> dict[str, Any]:
    """The store figures of :mod:`bench.disk` at ``plants`` (each process within ``budget`` seconds),
    or ``stores_error`` saying why not."""
    from bench import disk

    try:
        measured = disk.measure(plants, repeat, timeout=budget)
    except SystemExit as e:  # a measuring process failed: bench.disk says which
        say(f"{plants} plants, stores: {e}")
        return {"stores_error": str(e).splitlines()[0]}
    return {**{f: measured[f] for f in STORE_FIGURES}, "stores_error": measured["sparql_error"]}


def ratio(a: Any, b: Any) -> float | None:
    if isinstance(a, int | float) and isinstance(b, int | float) and b > 0:
        return a / b
    return None


def add_ratios(result: dict[str, Any], base: dict[str, Any] | None) -> None:
    """Each figure against the floor, the reference and the 10-plant figure."""
    for f in DICT_FIGURES:
        result[f"{f.removesuffix('_ms')}_vs_dict"] = ratio(result.get(f), result.get(f"dict_{f}"))
    for f in RATIO_FIGURES:
        key = f"{f.rsplit('_', 1)[0]}_vs_reference"
        result[key] = ratio(result.get(f), result.get(f"reference_{f}"))
    # The reference may have run fewer scenarios: compare the steps of the same scenarios.
    done = result.get("reference_step_scenarios") or []
    samples = result.get("step_samples_ms") or {}
    same = [t for name in done for t in samples.get(name, [])]
    result["step_same_scenarios_ms"] = statistics.median(same) if same else None
    result["step_vs_reference"] = ratio(result["step_same_scenarios_ms"], result.get("reference_step_ms"))
    result["ready_vs_floor"] = ratio(result.get("ready_s"), result.get("store_floor_s"))
    result["least_path_vs_path"] = ratio(result.get("least_path_ms"), result.get("path_ms"))
    planner = [q["ms"] for q in result.get("queries") or [] if q["query"].startswith("plan_")]
    result["plan_query_max_ms"] = max(planner) if planner else None
    for f in RATIO_FIGURES:
        result[f"{f.rsplit('_', 1)[0]}_vs_10"] = ratio(result.get(f), base.get(f)) if base else None


def complete(result: dict[str, Any], plants: int) -> dict[str, Any]:
    result["plants"] = plants
    for f in NULL_FIGURES:
        result.setdefault(f, None)
    result.setdefault("error", None)
    return result


def query_table(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The queries of every size in one list, each with its ratio to the 10-plant figure."""
    base = {q["query"]: q["ms"] for r in results if r["plants"] == 10 for q in r.get("queries") or []}
    out = []
    for r in results:
        for q in r.get("queries") or []:
            out.append({**q, "plants": r["plants"], "vs_10": ratio(q["ms"], base.get(q["query"]))})
    return out


def targets(results: list[dict[str, Any]], suite: dict[str, Any]) -> list[dict[str, Any]]:
    out = []
    for figure, limit, words in TARGETS:
        if figure == "scenarios_s":
            plants, value = None, suite.get("scenarios_s")
        else:
            have = [r for r in results if isinstance(r.get(figure), int | float)]
            plants, value = (have[-1]["plants"], have[-1][figure]) if have else (None, None)
        out.append({"target": words, "figure": figure, "limit": limit, "plants": plants, "value": value,
                    "met": None if value is None else value <= limit, "at_target_size": plants in (None, 10000)})
    return out


def fmt(v: Any, digits: int = 2) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return f"{v:,}"
    if abs(v) >= 100:
        return f"{v:,.0f}"
    if abs(v) >= 1 or v == 0:
        return f"{v:.{digits}f}"
    return f"{v:.{digits}g}" if abs(v) < 0.01 else f"{v:.{digits + 1}f}"


def table(heads: list[str], rows: list[list[Any]], title: str) -> str:
    cells = [[fmt(c) if not isinstance(c, str) else c for c in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) for i, h in enumerate(heads)]
    lines = [title, "  ".join(h.rjust(w) if i else h.ljust(w) for i, (h, w) in enumerate(zip(heads, widths,
                                                                                            strict=True)))]
    for r in cells:
        lines.append("  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True))))
    return "\n".join(lines)


def report(data: dict[str, Any]) -> str:
    rs = data["results"]
    m = data["machine"]
    parts = [f"machine: {m['cpu']} ({m['cpus_usable']} usable of {m['cpu_count']} CPUs), {m['memory_gib']} GiB, "
             f"Python {m['python']}, {m['platform']}; agrikb {m['versions']['agrikb']}, checkout {m['commit']}, "
             f"pyoxigraph {m['versions']['pyoxigraph']}, rdflib {m['versions']['rdflib']}"]
    parts.append(table(
        ["plants", "triples", "ready s", "floor s", "peak MiB", "check ms", "hop ms", "path ms", "step ms", "absorb ms",
         "scan ms", "scan max", "plan ms", "plan q ms", "cut ms", "steps", "error"],
        [[r["plants"], r["triples"], r["ready_s"], r["store_floor_s"], r["peak_mib"], r["check_ms"], r["hop_ms"],
          r["path_ms"], r["step_ms"], r["absorb_ms"], r["scan_ms"], r["scan_max_ms"], r["plan_ms"],
          r["plan_query_max_ms"], r["retract_ms"], r.get("steps"),
          r["error"] or ""] for r in rs],
        "\nfigures (medians; ratios below are figure / baseline, under 1 is faster)"))
    parts.append(table(
        ["plants", "dict step ms", "step x dict", "check x dict", "hop x dict", "path x dict", "absorb x dict"],
        [[r["plants"], r["dict_step_ms"], r["step_vs_dict"], r["check_vs_dict"], r["hop_vs_dict"],
          r["path_vs_dict"], r["absorb_vs_dict"]] for r in rs],
        "\nagainst the floor (the same operations on plain dictionaries, bench/floor.py)"))
    parts.append(table(
        ["plants", "ref ready s", "ref step ms", "ref absorb ms", "ref cut ms", "ready x ref", "check x ref",
         "hop x ref", "path x ref", "step x ref", "absorb x ref", "cut x ref", "ref scenarios"],
        [[r["plants"], r["reference_ready_s"], r["reference_step_ms"], r.get("reference_absorb_ms"),
          r.get("reference_retract_ms"), r["ready_vs_reference"], r["check_vs_reference"], r["hop_vs_reference"],
          r["path_vs_reference"], r["step_vs_reference"], r["absorb_vs_reference"], r["retract_vs_reference"],
          ",".join(r.get("reference_step_scenarios") or []) + (" (stopped)" if r.get("reference_error") else "")]
         for r in rs],
        "\nagainst the reference (rdflib memory store, owlrl, pyshacl; up to --reference-max plants)"))
    parts.append(table(
        ["plants", "ready x 10", "check x 10", "hop x 10", "path x 10", "step x 10", "absorb x 10", "cut x 10"],
        [[r["plants"], r["ready_vs_10"], r["check_vs_10"], r["hop_vs_10"], r["path_vs_10"], r["step_vs_10"],
          r["absorb_vs_10"], r["retract_vs_10"]] for r in rs],
        "\nagainst 10 plants"))
    parts.append(table(
        ["plants", "reopen s", "disk import s", "x memory", "sparql import s", "x memory", "disk peak MiB", "error"],
        [[r["plants"], r["reopen_s"], r["import_disk_s"], r["import_disk_vs_ready"], r["import_sparql_s"],
          r["import_sparql_vs_ready"], r["disk_peak_mib"], r.get("stores_error") or ""] for r in rs],
        "\nthe stores (bench/disk.py: a disk world model reopened, imports against memory)"))
    letters = sorted({k for r in rs for k in (r.get("step_ms_by_query") or {})})
    parts.append(table(["plants", *(f"{x} ms" for x in letters), "step max ms"],
                       [[r["plants"], *((r.get("step_ms_by_query") or {}).get(x) for x in letters),
                         r.get("step_max_ms")] for r in rs],
                       "\nstep by query (medians)"))
    sizes = [r["plants"] for r in rs]
    by = {(q["query"], q["plants"]): q for q in data["queries"]}
    names = list(dict.fromkeys(q["query"] for q in data["queries"]))
    parts.append(table(["query", *(f"{n} ms" for n in sizes), *(f"{n} x 10" for n in sizes if n != 10)],
                       [[n, *(by.get((n, s), {}).get("ms") for s in sizes),
                         *(by.get((n, s), {}).get("vs_10") for s in sizes if s != 10)] for n in names],
                       "\npackaged queries (medians)"))
    s = data["suite"]
    parts.append(f"\nthe four thesis scenarios end to end on their own worlds: {fmt(data['scenarios_s'])} s "
                 f"(reference {fmt(s.get('reference_scenarios_s'))} s, x ref {fmt(s.get('scenarios_vs_reference'))})"
                 + (f"; error: {s['error']}" if s.get("error") else ""))
    parts.append(table(["target", "at plants", "value", "met"],
                       [[t["target"], t["plants"] if t["plants"] is not None else "", t["value"], t["met"]]
                        for t in data["targets"]],
                       "\nthe targets (set for 10,000 plants; each evaluated at the largest size measured)"))
    return "\n".join(parts)


def parse_sizes(text: str) -> list[int]:
    try:
        sizes = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected sizes such as 10,100, got {text!r}") from None
    if not sizes or any(n < 1 for n in sizes):
        raise argparse.ArgumentTypeError("sizes must be 1 or more plants")
    return sizes


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quick", action="store_true",
                        help=f"sizes {','.join(map(str, QUICK_SIZES))}, 3 repetitions, the steps of "
                             f"{QUICK_STEP_SCENARIOS} only, the reference at 10 plants only, once")
    parser.add_argument("--sizes", type=parse_sizes, help="plants, comma-separated (default 10,100,1000,10000)")
    parser.add_argument("--budget", type=float, default=1200,
                        help="seconds for each size (default 1200; 10,000 plants take about 11 minutes)")
    parser.add_argument("--reference-max", type=int, help="the largest size the reference runs at (default 100; "
                                                          "--quick: 10)")
    parser.add_argument("--repeat", type=int, help="repetitions of each timed operation (default 7; --quick: 3)")
    parser.add_argument("--no-stores", action="store_true", help="leave out the store figures (bench/disk.py)")
    parser.add_argument("--step-scenarios", help="the thesis scenarios whose steps are timed, by name "
                                                 "(default all four; --quick: thesis-2)")
    args = parser.parse_args(argv)
    sizes = args.sizes or list(QUICK_SIZES if args.quick else SIZES)
    repeat = args.repeat or (3 if args.quick else 7)
    reference_max = args.reference_max if args.reference_max is not None else (10 if args.quick else 100)
    step_scenarios = args.step_scenarios or (QUICK_STEP_SCENARIOS if args.quick else "")
    common = ["--repeat", str(repeat), "--reference-repeat", "1" if args.quick else "3"]

    results = []
    for n in sizes:
        say(f"{n} plants (budget {args.budget:g} s{', with the reference' if n <= reference_max else ''})")
        extra = ["--reference"] if n <= reference_max else []
        if step_scenarios:
            extra += ["--step-scenarios", step_scenarios]
        result = child(["--plants", str(n), *common, *extra], args.budget, f"{n} plants")
        if not args.no_stores:
            say(f"{n} plants: the stores")
            result.update(stores(n, repeat, args.budget))
        results.append(complete(result, n))
    say("the thesis scenarios on their own worlds")
    suite = child(["--suite", *common, "--reference"], args.budget, "suite")
    suite["scenarios_vs_reference"] = ratio(suite.get("scenarios_s"), suite.get("reference_scenarios_s"))

    base = next((r for r in results if r["plants"] == 10), None)
    for r in results:
        add_ratios(r, base)
    data = {"machine": machine(),
            "options": {"sizes": sizes, "budget_s": args.budget, "reference_max": reference_max, "repeat": repeat,
                        "quick": args.quick, "step_scenarios": step_scenarios or "all"},
            "results": results, "scenarios_s": suite.get("scenarios_s"), "suite": suite,
            "queries": query_table(results)}
    data["targets"] = targets(results, suite)
    for r in results:
        r.pop("queries", None)  # one list for every size, at the top level
    print(json.dumps(data) if args.json else report(data))
    return 0 if all(r["error"] is None for r in results) and not suite.get("error") else 1


if __name__ == "__main__":
    sys.exit(main())
