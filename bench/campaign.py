"""Benchmark of a harvest campaign: the whole comparison of its policies, and the decision step of
its row set in a generated greenhouse.

    python -m bench.campaign [CAMPAIGN] [--jobs N] [--plants N] [--trusses K] [--json]

* ``comparison_s``: ``agrikb.sim.campaign.run_campaign`` with every policy on the campaign's row
  (default: the packaged ``row-50``), wall time, ``--jobs`` policies at once (``jobs``); with each
  policy's figures (the campaign contract, and ``wall_s``, its own wall time) and
  ``agrikb_vs_oracle``, the better agrikb mode's harvest over the oracle's.
* With ``--plants N``: the row among ``N`` generated plants (``agrikb.sim.generate``, numbered after
  the row's, on its greenhouse and ground; the simulator knows only the row). The planner and thesis
  modes harvest the first ``K`` trusses of the row, once on the bare row and once in the
  greenhouse, in the same process: ``step_ms`` (median), ``step_p95_ms`` and ``step_max_ms`` of
  each, and ``step_vs_row``, the greenhouse's median over the bare row's (the floor: the same
  decisions on a world of the row alone). ``ready_s``: the greenhouse world model loaded.

Progress goes to stderr, the figures to stdout (a table, or with ``--json`` one JSON object).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from agrikb.sim.campaign import (
    Policy,
    PolicyResult,
    campaign_path,
    load_campaign,
    percentile,
    prepare_row,
    run_campaign,
    run_machine_policy,
)
from agrikb.sim.generate import generate


def say(text: str) -> None:
    print(f"bench.campaign: {text}", file=sys.stderr, flush=True)


def steps(result: PolicyResult) -> dict[str, float]:
    ms = sorted(result.step_ms)
    return {"step_ms": statistics.median(ms), "step_p95_ms": percentile(ms, 0.95),
            "step_max_ms": ms[-1], "steps": len(ms), "harvested": result.harvested}


def comparison(name: str, jobs: int) -> dict[str, Any]:
    campaign = load_campaign(campaign_path(name))
    started = time.perf_counter()
    result = run_campaign(campaign, progress=None, jobs=jobs)
    took = time.perf_counter() - started
    doc = result.to_json()
    for policy, r in result.results.items():
        doc["policies"][str(policy)]["wall_s"] = round(r.wall_s, 1)
    oracle = doc["policies"]["oracle"]["harvested"]
    best = max(doc["policies"][p]["harvested"] for p in ("thesis", "planner"))
    return {"campaign": campaign.name, "comparison_s": took, "jobs": jobs, "policies": doc["policies"],
            "trusses": doc["trusses"],
            "agrikb_vs_oracle": best / oracle if oracle else None}


def in_greenhouse(name: str, plants: int, trusses: int) -> dict[str, Any]:
    campaign = load_campaign(campaign_path(name))
    row, library = prepare_row(campaign)
    chosen = row.trusses[:trusses]
    out: dict[str, Any] = {"plants": plants, "trusses": len(chosen)}
    with tempfile.TemporaryDirectory(prefix="agrikb-bench-") as tmp:
        others = generate(Path(tmp) / "others.ttl", plants, seed=1, progress=False, header=False,
                          first=campaign.plants)
        for policy in (Policy.PLANNER, Policy.THESIS):
            bare = steps(run_machine_policy(row, library, policy, trusses=chosen))
            started = time.perf_counter()
            big = run_machine_policy(row, library, policy, trusses=chosen, beside=[others])
            big_steps = steps(big)
            out[str(policy)] = {"row": bare, "greenhouse": big_steps,
                                "step_vs_row": big_steps["step_ms"] / bare["step_ms"],
                                "run_s": time.perf_counter() - started}
            say(f"{policy} at {plants} plants: step {big_steps['step_ms']:.2f} ms (row alone "
                f"{bare['step_ms']:.2f} ms), worst {big_steps['step_max_ms']:.0f} ms")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.campaign", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("campaign", nargs="?", default="row-50")
    parser.add_argument("--plants", type=int, help="also set the row in a greenhouse of N generated plants")
    parser.add_argument("--trusses", type=int, default=6, help="trusses harvested in the greenhouse (default 6)")
    parser.add_argument("--skip-comparison", action="store_true", help="only the greenhouse figures")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                        help="policies compared at once, each in a process of its own (default: one per core)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    data: dict[str, Any] = {}
    if not args.skip_comparison:
        say(f"comparing the policies on {args.campaign}")
        data["comparison"] = comparison(args.campaign, args.jobs)
        say(f"compared in {data['comparison']['comparison_s']:.1f} s")
    if args.plants:
        data["greenhouse"] = in_greenhouse(args.campaign, args.plants, args.trusses)
    if args.json:
        print(json.dumps(data))
        return 0
    if "comparison" in data:
        c = data["comparison"]
        print(f"{c['campaign']}: {c['trusses']} trusses, every policy in {c['comparison_s']:.1f} s "
              f"({c['jobs']} at once); "
              f"agrikb's better mode harvests {c['agrikb_vs_oracle']:.3f} of the oracle's harvest")
        for name, p in c["policies"].items():
            print(f"  {name:8} {p['wall_s']:6.1f} s  harvested {p['harvested']:4d}  given up {p['given_up']}  "
                  f"sim s/truss {p['sim_s_per_truss']}  step ms {p['step_ms_median']} (p95 {p['step_ms_p95']})")
    if "greenhouse" in data:
        g = data["greenhouse"]
        for policy in ("planner", "thesis"):
            r = g[policy]
            print(f"  {policy:8} at {g['plants']} plants: step {r['greenhouse']['step_ms']:.2f} ms median, "
                  f"p95 {r['greenhouse']['step_p95_ms']:.2f}, worst {r['greenhouse']['step_max_ms']:.1f}; "
                  f"row alone {r['row']['step_ms']:.2f} ms; x row {r['step_vs_row']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
