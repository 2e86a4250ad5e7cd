"""A soak of a fleet: robot processes writing at once to one SPARQL server for a bounded time, while
robot processes and the server itself are killed (SIGKILL, by their pids) and started again.

    python -m bench.soak [--engine oxigraph] [--robots 8] [--seconds 600] [--plants 20]
                         [--kill-every 15] [--seed 0] [--json]

A generated greenhouse of ``--plants`` plants is imported to a new server of the engine on
127.0.0.1 (see ``bench/servers.py``), with one robot object per robot process. Each robot process
opens its view with an outbox of its own (``sparql:URL?outbox=FILE``), then, until told to stop,
runs random transactions through ``WorldModel.transact``: a measured relation of its own to a
truss, a revision of a relation every robot revises, a new object of its own, a connection made
or cut, a failed execution. Each transaction the robot saw return (committed, or queued in its
outbox while the server was down) is *acknowledged*: the value or object it wrote is appended to
a file of the robot's and synced before the next one starts.

Every ``--kill-every`` seconds (jittered) either a robot process or the server is killed with
SIGKILL; a killed robot is started again at once (it sends its outbox, then reads the world), a
killed server after one to three seconds, over the same database and port. At the end every
robot process is told to stop: it waits until its outbox is empty, brings its view up to date and
prints a digest of its world graphs (the closure included); a fresh view reads the store and
computes the same digest.

* ``views_equal``: robot processes whose view's digest equals the fresh read's (of ``robots``);
* ``transactions``: the transactions the robots saw return, every process of each robot counted;
* ``acknowledged``, ``lost``: the values and objects they wrote (a disconnection writes none), and
  those the store does not hold at the end;
* ``double_values``: relations with more than one current value at the end;
* ``robot_kills``, ``server_kills``, ``whole_reads``: what happened meanwhile (the whole reads of
  the robots' last processes after they opened); ``errors``: transactions a robot gave up on (a
  conflict after every retry, an update that may have reached a server killed meanwhile), each a
  line of its log; ``error_kinds``: the commonest of them, their numbers and IRIs left out.

Progress goes to stderr; the result to stdout, one JSON object with ``--json``. The run fails
(exit 1) when a view differs, a write is lost, a relation has two values or nothing was written.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

from agrikb.sim.generate import generate

from .fleet import DOUBLED_QUERY, SETUP, WHOLE_READS, run
from .servers import ENGINES, server

ROBOT = r"""
import hashlib, json, logging, os, random, sys, time
from pathlib import Path
from agrikb import Measured, Nominal, WorldModel
from agrikb.errors import AgrikbError, StoreUnavailableError
from agrikb.skills.library import SKILL
spec, me, plants, seed, work, robots = (sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), Path(sys.argv[5]),
                                        int(sys.argv[6]))
acks = open(work / f"{me}.acks", "a", encoding="utf-8")
""" + WHOLE_READS + r"""
while True:  # a robot started while the server is down waits for it
    try:
        world = WorldModel.open(spec, dataset="soak", writer=me, timeout=10)
        break
    except StoreUnavailableError:
        time.sleep(0.5)
rnd = random.Random(f"{seed}-{me}-{os.getpid()}")
count = 0

def transaction(kind, k):
    truss = f"truss-p{k % plants}-0"
    if kind == "own":
        run = world.record_execution(SKILL.look, truss, me, instruments=[me + "-camera"])
        return str(world.set_relation(me, truss, [rnd.random(), rnd.random(), 1.0], Measured(run)).value)
    if kind == "shared":
        run = world.record_execution(SKILL.look, truss, me, instruments=[me + "-camera"])
        return str(world.set_relation(f"stem-p{k % plants}", truss, [0.1, rnd.random(), 1.2], Measured(run)).value)
    if kind == "object":
        return str(world.add_object(f"leaf-{me}-{os.getpid()}-{k}", "Leaf", part_of=f"stem-p{k % plants}"))
    if kind == "toggle":
        a, b = f"peduncle-p{k % plants}-0", f"stem-p{k % plants}"
        if world.relation(a, b, "topological") is None:
            return str(world.connect(a, b, attached=True).value)
        world.disconnect(a, b)
        return None
    world.record_execution(SKILL.grasp, truss, me, instruments=[me + "-camera"], outcome="failed")
    return str(world.set_relation(f"peduncle-p{k % plants}-0", truss, [0.08, -0.08, rnd.random()],
                                  Nominal("replanned")).value)

while not (work / "stop").exists():
    kind = rnd.choice(["own", "shared", "object", "toggle", "failed"])
    k = rnd.randrange(plants)
    try:
        written = world.transact(lambda: transaction(kind, k), retries=40, backoff=0.02)
    except AgrikbError as e:
        print(f"{me}: {kind}: {e}", file=sys.stderr, flush=True)
        time.sleep(0.2)
        continue
    count += 1
    acks.write(f"{kind} {written or '-'}\n")  # a disconnection writes nothing to look for
    acks.flush()
    os.fsync(acks.fileno())
    time.sleep(rnd.uniform(0.0, 0.05))
deadline = time.monotonic() + 300
while world.store.outbox.entries and time.monotonic() < deadline:  # its outbox sent
    try:
        world.refresh()
    except AgrikbError:
        pass
    time.sleep(0.2)
(work / f"{me}.drained").touch()
while len(list(work.glob("*.drained"))) < robots and time.monotonic() < deadline:  # every robot's sent
    time.sleep(0.2)
world.refresh()
world.ensure_inferred()
digest = hashlib.sha256("\n".join(sorted(f"{g} {s.n3()} {p.n3()} {o.n3()}" for g, ts in world.snapshot().items()
                                          for s, p, o in ts)).encode()).hexdigest()
print(json.dumps({"robot": me, "digest": digest, "transactions": count, "whole_reads": len(whole)}), flush=True)
"""

CHECK = f"DOUBLED = {DOUBLED_QUERY!r}\n" + """
import hashlib, json, sys
from rdflib import URIRef
from agrikb import WorldModel
from agrikb.kb.world import PROVENANCE, ASSERTED
spec = sys.argv[1]
lines = [line.split() for p in sys.argv[2:] for line in open(p, encoding="utf-8").read().splitlines()]
acks = [line[1] for line in lines if len(line) == 2 and line[1] != "-"]
world = WorldModel.open(spec, dataset="soak", timeout=600)
world.ensure_inferred()
rows = world.store.backend.select(DOUBLED)
prov, asserted = world.graph(PROVENANCE), world.graph(ASSERTED)
lost = [a for a in acks if next(prov.triples((URIRef(a), None, None)), None) is None
        and next(asserted.triples((URIRef(a), None, None)), None) is None]
digest = hashlib.sha256("\\n".join(sorted(f"{g} {s.n3()} {p.n3()} {o.n3()}" for g, ts in world.snapshot().items()
                                           for s, p, o in ts)).encode()).hexdigest()
print(json.dumps({"digest": digest, "double_values": len(rows), "transactions": len(lines), "acknowledged": len(acks),
                  "lost": len(lost)}))
"""


def soak(engine: str, robots: int, seconds: float, plants: int, kill_every: float, seed: int) -> dict[str, Any]:
    """One soak; the result row (see the module's docstring)."""
    rnd = random.Random(seed)
    names = [f"robot-{k}" for k in range(robots)]
    row: dict[str, Any] = {"engine": engine, "robots": robots, "seconds": seconds, "plants": plants}
    with tempfile.TemporaryDirectory(prefix="agrikb-soak-") as tmp:
        work = Path(tmp)
        srv = server(engine, work / "db").start()
        procs: dict[str, subprocess.Popen] = {}
        try:
            spec = srv.spec
            run(SETUP, spec, str(generate(work / "greenhouse.ttl", plants, progress=False)), ",".join(names), "soak",
                timeout=600)

            def start(name: str) -> subprocess.Popen:
                outbox = srv.store_spec(outbox=str(work / f"{name}.outbox"))
                log = open(work / f"{name}.log", "a", encoding="utf-8")  # noqa: SIM115  # the process keeps it
                return subprocess.Popen([sys.executable, "-c", ROBOT, outbox, name, str(plants), str(seed), str(work),
                                         str(robots)], stdout=subprocess.PIPE, stderr=log, text=True)

            procs.update((name, start(name)) for name in names)
            robot_kills = server_kills = 0
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                time.sleep(min(max(0.0, end - time.monotonic()), kill_every * rnd.uniform(0.5, 1.5)))
                if time.monotonic() >= end:
                    break
                if rnd.random() < 0.25:
                    srv.kill()  # by the process group of its pid
                    server_kills += 1
                    time.sleep(rnd.uniform(1.0, 3.0))
                    srv.start()
                else:
                    name = rnd.choice(names)
                    if procs[name].poll() is not None:  # it ended of itself: a crash, not a kill
                        log = (work / f"{name}.log").read_text(encoding="utf-8")
                        raise RuntimeError(f"{name} exited ({procs[name].returncode}) before it was killed:\n"
                                           f"{log[-2000:]}")
                    os.kill(procs[name].pid, signal.SIGKILL)
                    procs[name].wait()
                    robot_kills += 1
                    procs[name] = start(name)
                print(f"bench.soak: {robot_kills} robot and {server_kills} server kills", file=sys.stderr)
            (work / "stop").touch()
            reports = []
            for name, p in procs.items():
                out, _ = p.communicate(timeout=900)
                if p.returncode != 0:
                    log = (work / f"{name}.log").read_text(encoding="utf-8")
                    raise RuntimeError(f"{name} failed:\n{log[-2000:]}")
                reports.append(json.loads(out.strip().splitlines()[-1]))
            check = run(CHECK, spec, *[str(work / f"{n}.acks") for n in names if (work / f"{n}.acks").exists()],
                         timeout=600)
            logged = [line for n in names for line in (work / f"{n}.log").read_text(encoding="utf-8").splitlines()]
            kinds = Counter(re.sub(r"\d+|<[^>]*>|\S+://\S+", "…", line.split(": ", 2)[-1])[:100] for line in logged)
        finally:
            for p in procs.values():
                if p.poll() is None:
                    p.kill()
                    p.wait()
            srv.stop()
    row.update(views_equal=sum(r["digest"] == check["digest"] for r in reports),
               acknowledged=check["acknowledged"], lost=check["lost"], double_values=check["double_values"],
               transactions=check["transactions"], robot_kills=robot_kills,
               server_kills=server_kills, whole_reads=sum(r["whole_reads"] for r in reports), errors=len(logged),
               error_kinds=dict(kinds.most_common(5)))
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.soak", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--engine", default="oxigraph", choices=ENGINES, help="SPARQL engine (default oxigraph)")
    parser.add_argument("--robots", type=int, default=8, help="robot processes (default 8)")
    parser.add_argument("--seconds", type=float, default=600, help="how long the robots write (default 600)")
    parser.add_argument("--plants", type=int, default=20, help="plants of the greenhouse (default 20)")
    parser.add_argument("--kill-every", type=float, default=15, help="seconds between kills, jittered (default 15)")
    parser.add_argument("--seed", type=int, default=0,
                        help="the kills' seed; each robot process's writes come from it and its pid (default 0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    row = soak(args.engine, args.robots, args.seconds, args.plants, args.kill_every, args.seed)
    print(json.dumps(row, indent=2) if args.json else " ".join(f"{k}={v}" for k, v in row.items()))
    failed = row["views_equal"] != row["robots"] or row["lost"] or row["double_values"] or not row["acknowledged"]
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
