"""Benchmark of a disk world model used in place, against the memory store and Oxigraph's own floor,
each figure in a fresh process of its own, on one generated greenhouse file of ``--plants`` plants
(``agrikb generate``: the greenhouse, the robot and its sensors, the plants).

    python -m bench.disk [--plants N] [--repeat R] [--no-sparql] [--json]

* ``ready_s``: the file into memory, loaded and inferred (``WorldModel().load``, ``ensure_inferred``),
  in bulk (``agrikb.kb.loading.bulk``).
* ``import_disk_s``: the same into a new disk store (``WorldModel.open("disk:DIR", create=True)``,
  in bulk too), then closed (the closure kept); ``import_disk_vs_ready`` its ratio to ``ready_s``.
* ``store_floor_s``: Oxigraph alone indexing the ready world's quads (N-Quads, a memory store, no
  Python work per statement); ``ready_vs_floor`` and ``import_disk_vs_floor``.
* ``import_sparql_s``: the same to a local SPARQL server (``oxigraph serve`` on 127.0.0.1, a new
  store in a scratch directory; ``WorldModel.open("sparql:URL")``, in bulk: into the process' view,
  then one commit sent ahead in chunks), loaded and inferred; ``import_sparql_vs_ready`` its ratio
  to ``ready_s``. Null, with ``sparql_error``, where no ``oxigraph`` server is installed.
* ``reopen_s``: open the disk world model and answer the first decision step's queries (the
  precondition check of ``move`` on the first plant's first truss, and its stem's neighbours), with
  ``closure_reused`` (the kept closure used as it was).
* ``check_ms``, ``hop_ms``, ``absorb_ms`` (a measured relation written with its provenance and
  inferred) on each store, medians of ``--repeat``, and ``*_disk_vs_memory`` ratios.
* ``memory_peak_mib`` and ``disk_peak_mib``: each process' peak resident memory, the memory one once
  ready and measured, the disk one reopened and measured.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from agrikb.sim.generate import generate

from .servers import serving

MEASURE = """
import json, resource, statistics, sys, time
from agrikb import Measured, WorldModel
from agrikb.skills.library import SKILL, SkillLibrary
kind, path, db, repeat = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
out = {}
start = time.perf_counter()
if kind == "memory":
    world = WorldModel()
elif kind == "import":
    world = WorldModel.open("disk:" + db, create=True)
elif kind == "sparql":
    world = WorldModel.open("sparql:" + db, timeout=60)
else:
    world = WorldModel.open("disk:" + db)
if kind != "reopen":
    world.load(path)
    world.ensure_inferred()
library = SkillLibrary.load()
library.attach(world)
library.check(world, "move", "truss-p0-0")
world.neighbours("stem-p0")
out["took_s"] = time.perf_counter() - start
out["closure_reused"] = world.closure_reused
if kind in ("import", "sparql"):
    world.close()
    out["took_s"] = time.perf_counter() - start
    print(json.dumps(out))
    sys.exit(0)
def median_ms(fn):
    times = []
    for i in range(repeat):
        t = time.perf_counter()
        fn(i)
        times.append((time.perf_counter() - t) * 1000)
    return statistics.median(times), max(times)
out["check_ms"], out["check_max_ms"] = median_ms(lambda i: library.check(world, "move", "truss-p0-0"))
out["hop_ms"], out["hop_max_ms"] = median_ms(lambda i: world.neighbours("stem-p0"))
def absorb(i):
    with world.transaction():
        execution = world.record_execution(SKILL.look, "truss-p0-0", "robot", instruments=["camera"])
        world.set_relation("robot", "truss-p0-0", [0.1, 0.2, 0.3 + i / 1000], Measured(execution))
    world.ensure_inferred()
out["absorb_ms"], out["absorb_max_ms"] = median_ms(absorb)
out["peak_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
if kind == "memory":
    import pyoxigraph as ox
    world.store.oxigraph.dump(db + ".nq", format=ox.RdfFormat.N_QUADS)
world.close()
print(json.dumps(out))
"""
FLOOR = ("import sys, time, pyoxigraph as ox; store = ox.Store(); start = time.perf_counter(); "
         "store.load(path=sys.argv[1], format=ox.RdfFormat.N_QUADS); print(time.perf_counter() - start)")


def run(code: str, *args: str, timeout: float | None = None) -> Any:
    try:
        done = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, check=False,
                              timeout=timeout)
    except subprocess.TimeoutExpired:
        raise SystemExit(f"bench.disk: a measuring process exceeded its {timeout:g} s budget") from None
    if done.returncode != 0:
        raise SystemExit(f"bench.disk: a measuring process failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def measure(plants: int, repeat: int, *, sparql: bool = True, timeout: float | None = None) -> dict[str, Any]:
    """Every figure (see the module's docstring), each measuring process within ``timeout`` seconds."""
    with tempfile.TemporaryDirectory(prefix="agrikb-bench-disk-") as tmp:
        directory = Path(tmp)
        path = str(generate(directory / "greenhouse.ttl", plants, seed=0, progress=False))
        db = str(directory / "db")
        memory = run(MEASURE, "memory", path, db, str(repeat), timeout=timeout)
        floor = float(run(FLOOR, db + ".nq", timeout=timeout))
        imported = run(MEASURE, "import", path, db, str(repeat), timeout=timeout)
        reopened = run(MEASURE, "reopen", path, db, str(repeat), timeout=timeout)
        served: float | None = None
        error = None if sparql else "not asked for"
        if sparql:
            try:
                with serving("oxigraph", directory / "served") as server:
                    served = run(MEASURE, "sparql", path, server.url, str(repeat), timeout=timeout)["took_s"]
            except RuntimeError as e:
                error = str(e)
    out: dict[str, Any] = {"plants": plants, "ready_s": memory["took_s"], "store_floor_s": floor,
                           "import_disk_s": imported["took_s"], "import_sparql_s": served, "sparql_error": error,
                           "reopen_s": reopened["took_s"], "closure_reused": reopened["closure_reused"],
                           "memory_peak_mib": memory["peak_mib"], "disk_peak_mib": reopened["peak_mib"]}
    out["ready_vs_floor"] = out["ready_s"] / floor
    out["import_disk_vs_floor"] = out["import_disk_s"] / floor
    out["import_disk_vs_ready"] = out["import_disk_s"] / out["ready_s"]
    out["import_sparql_vs_ready"] = served / out["ready_s"] if served is not None else None
    for key in ("check_ms", "hop_ms", "absorb_ms"):
        out[f"memory_{key}"], out[f"disk_{key}"] = memory[key], reopened[key]
        worst = key.replace("_ms", "_max_ms")
        out[f"memory_{worst}"], out[f"disk_{worst}"] = memory[worst], reopened[worst]
        out[f"{key[:-3]}_disk_vs_memory"] = reopened[key] / memory[key]
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.disk", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--plants", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=25)
    parser.add_argument("--no-sparql", action="store_true", help="no import to a local SPARQL server")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    data = measure(args.plants, args.repeat, sparql=not args.no_sparql)
    if args.json:
        print(json.dumps(data))
        return 0
    print(f"{data['plants']} plants: ready in memory {data['ready_s']:.2f} s (x{data['ready_vs_floor']:.2f} Oxigraph's "
          f"floor {data['store_floor_s']:.2f} s); imported to disk {data['import_disk_s']:.2f} s "
          f"(x{data['import_disk_vs_ready']:.2f} memory); to a SPARQL server "
          + (f"{data['import_sparql_s']:.2f} s (x{data['import_sparql_vs_ready']:.2f} memory)"
             if data["import_sparql_s"] is not None else f"not measured ({data['sparql_error']})")
          + f"; reopened and first step answered {data['reopen_s']:.3f} s "
          f"(closure reused: {data['closure_reused']})")
    for key in ("check", "hop", "absorb"):
        print(f"  {key}: memory {data[f'memory_{key}_ms']:.3f} ms (worst {data[f'memory_{key}_max_ms']:.3f}), disk "
              f"{data[f'disk_{key}_ms']:.3f} ms (worst {data[f'disk_{key}_max_ms']:.3f}); "
              f"x{data[f'{key}_disk_vs_memory']:.2f}")
    print(f"  peak memory: memory store {data['memory_peak_mib']:.0f} MiB, disk store reopened "
          f"{data['disk_peak_mib']:.0f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
