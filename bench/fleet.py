"""Benchmark of a fleet on one greenhouse: robot processes sharing one world model on a local SPARQL
server, each committing its own detections and following the others' through its view.

    python -m bench.fleet [--engines oxigraph,virtuoso] [--plants 1000,10000] [--robots 2,4,8]
                          [--views memory,disk] [--rounds 20] [--budget 1200] [--json]

For each engine, size and number of robots: a generated greenhouse (``agrikb generate``) is imported
to a new server of that engine on 127.0.0.1 (``oxigraph serve``, or Debian's Virtuoso: see
``bench/servers.py``), with one robot object (and its camera) per robot process. Each robot
process opens its view (``sparql:URL``; with ``disk`` in ``--views``, also ``sparql:URL?view=DIR``,
its copy in an Oxigraph database of its own on disk, as a row of its own), waits until every
robot has opened its own, then,
``--rounds`` times: commits a detection (a measured relation from itself to one truss, with its
execution, through ``WorldModel.transact``), and takes decision steps (``refresh``, then the
relations of every other robot to that truss) until it has seen every other robot's commit of that
round, or a few seconds passed. It reports when it committed each value and when it first saw each
of the others'.

* ``remote_visible_ms``, ``remote_visible_p95_ms``: from a commit's acknowledgement to the first
  decision step of another robot that sees it (median, 95th percentile over all pairs).
* ``commits_per_s``: the commits acknowledged, over the wall time of the rounds.
* ``double_values``: relations with more than one current value at the end; ``lost_updates``:
  acknowledged values the store does not hold at the end (both read by a fresh view).
* ``robot_peak_mib``: the largest peak resident memory of a robot process; ``open_s``: the median
  time a robot took to open its view; ``whole_reads``: how often a view read the whole world again
  after it opened (the change feed could not be replayed), and ``whole_read_reasons`` why.

A size or robot count that does not finish within ``--budget`` seconds is reported with an
``error``. Progress goes to stderr; the results to stdout, one JSON object with ``--json``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from agrikb.sim.generate import generate

from .servers import ENGINES, serving

#: Robot-process code that counts the whole reads of its view, in ``whole``.
WHOLE_READS = """
whole = []
class Count(logging.Handler):
    def emit(self, record):
        if "read the whole world model again" in record.getMessage():
            whole.append(record.getMessage())
logging.getLogger("agrikb").addHandler(Count())
"""

ROBOT = """
import json, logging, resource, sys, time
from agrikb import Measured, WorldModel
from agrikb.skills.library import SKILL
spec, me, robots, rounds, truss, gate = (sys.argv[1], sys.argv[2], sys.argv[3].split(","), int(sys.argv[4]),
                                         sys.argv[5], sys.argv[6])
""" + WHOLE_READS + """
start = time.perf_counter()
world = WorldModel.open(spec, dataset="fleet", writer=me, timeout=120)
world.ensure_inferred()
opened = time.perf_counter() - start
others = [r for r in robots if r != me]
import pathlib
pathlib.Path(gate, me).touch()  # the rounds start once every robot has opened its view
while not all(pathlib.Path(gate, r).exists() for r in robots):
    time.sleep(0.05)
committed, seen, values = [], [], []
def detect(i):
    execution = world.record_execution(SKILL.look, truss, me, instruments=[me + "-camera"])
    rel = world.set_relation(me, truss, [0.01 * i, 0.0, 1.0], Measured(execution))
    return str(rel.value)
first = time.time()
for i in range(rounds):
    value = world.transact(lambda: detect(i), retries=40, backoff=0.02)
    committed.append([i, value, time.time()])
    values.append(value)
    want = set(others)
    deadline = time.monotonic() + 10
    while want and time.monotonic() < deadline:
        world.refresh()
        now = time.time()
        for other in list(want):
            rel = world.relation(other, truss)
            if rel is not None and rel.vector is not None and float(rel.vector[0]) > 0.01 * i - 1e-9:  # or later
                seen.append([other, i, now])
                want.discard(other)
        if want:
            time.sleep(0.002)
print(json.dumps({"robot": me, "open_s": opened, "committed": committed, "seen": seen, "values": values,
                  "wall_s": time.time() - first, "whole_reads": whole,
                  "peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""

SETUP = """
import sys
from agrikb import WorldModel
spec, path, robots, dataset = sys.argv[1], sys.argv[2], sys.argv[3].split(","), sys.argv[4]
world = WorldModel.open(spec, dataset=dataset, timeout=600, create=True)
world.load(path)
with world.transaction():
    for r in robots:
        world.add_object(r, "Robot")
        world.add_object(r + "-camera", "Camera", part_of=r)
world.close()
"""

#: The relations with more than one current value, in a store's own graphs.
DOUBLED_QUERY = ("SELECT ?r WHERE { GRAPH ?g { ?r <https://w3id.org/agrikb/ontology#currentValue> ?v } } "
                 "GROUP BY ?r HAVING (COUNT(DISTINCT ?v) > 1)")

CHECK = f"DOUBLED = {DOUBLED_QUERY!r}\n" + """
import json, sys
from agrikb import WorldModel
from agrikb.kb.world import PROVENANCE
spec, values = sys.argv[1], json.loads(sys.argv[2])
world = WorldModel.open(spec, dataset="fleet", timeout=600)
rows = world.store.backend.select(DOUBLED)
prov = world.graph(PROVENANCE)
from rdflib import URIRef
lost = [v for v in values if next(prov.triples((URIRef(v), None, None)), None) is None]
print(json.dumps({"double_values": len(rows), "lost_updates": len(lost)}))
"""


def percentile(xs: list[float], q: float) -> float:
    """The ``q`` quantile of ``xs`` (nearest rank)."""
    ordered = sorted(xs)
    return ordered[min(len(ordered) - 1, max(0, round(q * (len(ordered) - 1))))]


def run(code: str, *args: str, timeout: float) -> Any:
    done = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, check=False,
                          timeout=timeout)
    if done.returncode != 0:
        raise RuntimeError(f"a fleet process failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1]) if done.stdout.strip() else None


def measure(engine: str, plants: int, robots: int, rounds: int, budget: float, view: str = "memory"
            ) -> dict[str, Any]:
    """One row: ``robots`` robot processes on a new server of ``engine`` holding ``plants`` generated
    plants, each with its copy of the world in ``view`` (``memory`` or ``disk``)."""
    row: dict[str, Any] = {"engine": engine, "plants": plants, "robots": robots, "view": view}
    deadline = time.monotonic() + budget
    names = [f"robot-{k}" for k in range(robots)]
    with tempfile.TemporaryDirectory(prefix="agrikb-fleet-") as tmp, serving(engine, Path(tmp) / "db") as server:
        url = server.spec
        world = generate(Path(tmp) / "greenhouse.ttl", plants, progress=False)
        run(SETUP, url, str(world), ",".join(names), "fleet", timeout=max(1.0, deadline - time.monotonic()))
        gate = Path(tmp) / "opened"
        gate.mkdir()
        specs = {r: url if view == "memory" else server.store_spec(view=str(Path(tmp) / f"view-{r}"))
                 for r in names}
        procs = [subprocess.Popen([sys.executable, "-c", ROBOT, specs[r], r, ",".join(names), str(rounds),
                                   "truss-p0-0", str(gate)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                 for r in names]
        reports = []
        for p in procs:
            out, err = p.communicate(timeout=max(1.0, deadline - time.monotonic()))
            if p.returncode != 0:
                raise RuntimeError(f"a robot process failed:\n{err[-2000:]}")
            reports.append(json.loads(out.strip().splitlines()[-1]))
        committed = {(r["robot"], i): t for r in reports for i, _, t in r["committed"]}
        latencies = [(t - committed[(other, i)]) * 1000 for r in reports for other, i, t in r["seen"]]
        expected = robots * (robots - 1) * rounds
        check = run(CHECK, url, json.dumps([v for r in reports for v in r["values"]]),
                    timeout=max(1.0, deadline - time.monotonic()))
    row.update(
        remote_visible_ms=statistics.median(latencies) if latencies else None,
        remote_visible_p95_ms=percentile(latencies, 0.95) if latencies else None,
        unseen=expected - len(latencies),
        commits_per_s=sum(len(r["committed"]) for r in reports) / max(r["wall_s"] for r in reports),
        double_values=check["double_values"], lost_updates=check["lost_updates"],
        robot_peak_mib=max(r["peak_mib"] for r in reports),
        open_s=statistics.median(r["open_s"] for r in reports),
        whole_reads=sum(len(r["whole_reads"]) for r in reports),
        whole_read_reasons=sorted({m for r in reports for m in r["whole_reads"]}))
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.fleet", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--engines", default=",".join(ENGINES),
                        help=f"SPARQL engines, comma-separated (default {','.join(ENGINES)})")
    parser.add_argument("--plants", default="1000,10000", help="plants, comma-separated (default 1000,10000)")
    parser.add_argument("--robots", default="2,4,8", help="robot processes, comma-separated (default 2,4,8)")
    parser.add_argument("--views", default="memory,disk",
                        help="where each robot keeps its copy of the world: memory, disk (default both)")
    parser.add_argument("--rounds", type=int, default=20, help="commits of each robot (default 20)")
    parser.add_argument("--budget", type=float, default=1200, help="seconds for each row (default 1200)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    rows, failed = [], False
    unknown = [v for v in args.views.split(",") if v and v not in ("memory", "disk")]
    if unknown:
        parser.error(f"--views: {unknown[0]!r} is neither memory nor disk")
    grid = [(e, int(p), int(r), v) for e in args.engines.split(",") if e for p in args.plants.split(",") if p
            for r in args.robots.split(",") if r for v in args.views.split(",") if v]
    for engine, plants, robots, view in grid:
        print(f"bench.fleet: {engine}, {plants} plants, {robots} robots, views in {view}", file=sys.stderr)
        try:
            row = measure(engine, plants, robots, args.rounds, args.budget, view)
        except (RuntimeError, ValueError, subprocess.TimeoutExpired) as e:
            row = {"engine": engine, "plants": plants, "robots": robots, "view": view,
                   "error": str(e).splitlines()[0]}
            failed = True
        print(f"bench.fleet: {json.dumps(row)}", file=sys.stderr)
        rows.append(row)
    if args.json:
        print(json.dumps({"results": rows}, indent=2))
    else:
        keys = ["engine", "plants", "robots", "remote_visible_ms", "remote_visible_p95_ms", "commits_per_s",
                "double_values", "lost_updates", "robot_peak_mib", "open_s", "whole_reads"]
        print("\t".join(keys))
        for r in rows:
            print("\t".join(str(r.get(k, r.get("error", ""))) for k in keys))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
