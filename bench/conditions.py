"""Benchmark of the skill conditions: every check the packaged scenarios make (a skill's
precondition or postcondition, a task state), judged both ways on the world as it is at that
moment, in this process: by the compiled checks (``agrikb.kb.shapes``, what the decision loop uses)
and by pyshacl on the focused extract (the reference).

    python -m bench.conditions [--json]

Prints the number of checks, the median and the worst milliseconds of each way, and the ratio of
pyshacl's median to the compiled median (how many times faster the compiled checks are), with
``disagreements``, the checks whose reports differ (the tests hold it at 0).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from typing import Any

from agrikb.sim.scenario import load_scenario, packaged_scenarios, run_scenario
from agrikb.skills.library import SkillLibrary


def measure() -> dict[str, Any]:
    compiled_ms: list[float] = []
    pyshacl_ms: list[float] = []
    disagreements = 0
    check, check_shape = SkillLibrary.check, SkillLibrary.check_shape

    def both(fn: Any, *args: Any) -> Any:
        nonlocal disagreements
        started = time.perf_counter()
        ours = fn(*args)
        middle = time.perf_counter()
        theirs = fn(*args, with_pyshacl=True)
        compiled_ms.append((middle - started) * 1000)
        pyshacl_ms.append((time.perf_counter() - middle) * 1000)
        disagreements += ours != theirs
        return theirs

    SkillLibrary.check = lambda self, *a, with_pyshacl=False: both(check, self, *a)  # type: ignore[method-assign]
    SkillLibrary.check_shape = (  # type: ignore[method-assign]
        lambda self, *a, with_pyshacl=False: both(check_shape, self, *a))
    try:
        for path in packaged_scenarios():
            run_scenario(load_scenario(path))
    finally:
        SkillLibrary.check, SkillLibrary.check_shape = check, check_shape  # type: ignore[method-assign]
    med_c, med_p = statistics.median(compiled_ms), statistics.median(pyshacl_ms)
    return {"checks": len(compiled_ms), "compiled_ms_median": round(med_c, 3),
            "compiled_ms_max": round(max(compiled_ms), 3), "pyshacl_ms_median": round(med_p, 3),
            "pyshacl_ms_max": round(max(pyshacl_ms), 3),
            "pyshacl_vs_compiled": round(med_p / med_c, 1), "disagreements": disagreements}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.conditions", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    data = measure()
    if args.json:
        print(json.dumps(data))
        return 0
    print(f"{data['checks']} checks of the packaged scenarios: compiled {data['compiled_ms_median']} ms median "
          f"(worst {data['compiled_ms_max']}), pyshacl {data['pyshacl_ms_median']} ms (worst "
          f"{data['pyshacl_ms_max']}); pyshacl / compiled x{data['pyshacl_vs_compiled']}; "
          f"{data['disagreements']} disagreements")
    return 0


if __name__ == "__main__":
    sys.exit(main())
