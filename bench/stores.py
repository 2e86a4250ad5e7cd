"""Store benchmark: the scenario suite, single-write transactions and reopening, on each store,
as ratios against the in-memory store run in the same process.

    python -m bench.stores [--json]

Starts a throw-away ``oxigraph serve`` on a free loopback port for the sparql store.
"""

from __future__ import annotations

import argparse
import json
import shutil
import socket
import statistics
import subprocess
import tempfile
import time
import urllib.request
from collections.abc import Callable
from pathlib import Path

from agrikb import Nominal, WorldModel
from agrikb.resources import data_dir
from agrikb.sim.scenario import load_scenario, packaged_scenarios, prepare, run_scenario

PRIOR = Path(str(data_dir("scenarios"))) / "worlds" / "thesis-prior.ttl"


def timed(fn: Callable[[], object], repeat: int = 3) -> float:
    """The median wall time of ``fn`` in seconds."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def suite(store: str) -> None:
    for path in packaged_scenarios():
        sc = load_scenario(path)
        run_scenario(sc, prepare(sc, store)).world.close()


def writes(store: str, n: int = 50) -> float:
    world = WorldModel.open(store, dataset="bench-writes", create=True)
    world.clear()
    world.load(PRIOR)
    start = time.perf_counter()
    for i in range(n):
        world.set_relation("robot", "stem", [2.0, 4.0, i / 1000], Nominal("bench"))
    elapsed = (time.perf_counter() - start) / n
    world.close()
    return elapsed


def reopen(store: str) -> float:
    def once() -> None:
        WorldModel.open(store, dataset="bench-writes").close()
    return timed(once)


def server(location: Path) -> tuple[subprocess.Popen, str]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen([shutil.which("oxigraph") or "oxigraph", "serve", "--location", str(location),
                             "--bind", f"127.0.0.1:{port}"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    for _ in range(200):
        try:
            urllib.request.urlopen(urllib.request.Request(f"{url}/query", data=b"ASK {}", headers={
                "Content-Type": "application/sparql-query"}), timeout=1).close()
            return proc, url
        except OSError:
            time.sleep(0.05)
    proc.kill()
    raise RuntimeError("oxigraph serve did not start")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="agrikb-bench-"))
    proc, url = server(tmp / "server")
    try:
        stores = {"memory": "memory", "disk": f"disk:{tmp / 'disk'}", "sparql": f"sparql:{url}"}
        rows = []
        for name, spec in stores.items():
            rows.append({"store": name, "suite_s": timed(lambda spec=spec: suite(spec), repeat=1),
                         "write_ms": writes(spec) * 1000, "reopen_ms": reopen(spec) * 1000})
        base = rows[0]
        for r in rows:
            for k in ("suite_s", "write_ms", "reopen_ms"):
                r[k.split("_")[0] + "_ratio"] = r[k] / base[k] if base[k] else None
    finally:
        proc.terminate()
        proc.wait()
        shutil.rmtree(tmp, ignore_errors=True)
    if args.json:
        print(json.dumps({"results": rows}))
        return
    heads = ("suite s", "x memory", "write ms", "x memory", "reopen ms", "x memory")
    print(f"{'store':8} " + " ".join(f"{h:>9}" for h in heads))
    for r in rows:
        print(f"{r['store']:8} {r['suite_s']:9.2f} {r['suite_ratio']:9.2f} {r['write_ms']:9.2f} "
              f"{r['write_ratio']:9.2f} {r['reopen_ms']:10.2f} {r['reopen_ratio']:9.2f}")


if __name__ == "__main__":
    main()
