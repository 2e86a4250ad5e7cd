"""A scenario run as a person reads it: the trace table of the thesis' tables 3.3-3.6, and for each
step the facts it used with where they came from."""

from __future__ import annotations

from ..decision.machine import Query
from ..sim.scenario import Result
from .explain import describe_fact


def explanations(result: Result) -> list[list[str]]:
    """For every step of a run, the facts it used and where they came from (PROV), in words; a
    planning step (G) also gives the planner's reasons."""
    out = []
    for st in result.run.steps:
        lines = list(st.reasons) if st.query == Query.G else []
        for fact in st.facts:
            lines += describe_fact(result.world, fact)
        out.append(lines)
    return out


def table(result: Result, explain: bool = False) -> str:
    """The run as a table (step, query, what was read or written, conclusion), its outcome and
    whether it met the scenario's expectations; ``explain`` adds :func:`explanations` under each step."""
    s = result.scenario
    lines = [f"{s.name}: {s.title}" if s.title else s.name]
    if result.mode != "thesis":
        lines[0] += f" [{result.mode} mode]"
    rows = [(str(st.step), st.query, st.text, st.headline()) for st in result.run.steps]
    head = ("step", "query", "read or written", "conclusion")
    widths = [max(len(head[i]), *(len(r[i]) for r in rows)) if rows else len(head[i]) for i in range(4)]
    widths[2] = min(widths[2], 100)
    lines.append("  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)).rstrip())
    why = explanations(result) if explain else [[] for _ in rows]
    for r, because in zip(rows, why, strict=True):
        text = r[2] if len(r[2]) <= widths[2] else r[2][: widths[2] - 1] + "…"
        lines.append("  ".join((r[0].rjust(widths[0]), r[1].ljust(widths[1]), text.ljust(widths[2]), r[3])))
        lines += [" " * (widths[0] + 2) + "| " + b for b in because]
    verdict = {True: "expectations met", False: "EXPECTATIONS NOT MET", None: "no expectations"}[result.met]
    if result.mode != s.mode and (s.expect or {}).get("steps"):
        verdict += f" (outcome and values; its steps are expected of {s.mode} mode, not compared)"
    truth = "" if result.truth_outcome is None else f"; in truth: {result.truth_outcome}"
    lines.append(f"outcome: {result.run.outcome} ({result.run.reason}){truth}; {len(rows)} steps; {verdict}")
    lines += [f"  - {m}" for m in result.mismatches]
    lines += [f"  - truly: {m}" for m in result.truth_mismatches]
    return "\n".join(lines)
