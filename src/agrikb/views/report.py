"""A report to look at: per scenario run, the trace, the scene, the world graph and the provenance
of every topographic relation, on one HTML page.

The page is self-contained: its pictures are PNG files beside it, its style is inline, and it loads
nothing from the network (a Content-Security-Policy forbids it). One page holds every run of a
``scenarios run --report DIR`` call, a section each, with a table of contents at the top.
"""

from __future__ import annotations

import html
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from ..errors import InputError
from ..sim.campaign import NEVER_SEEN, CampaignResult
from ..sim.scenario import Result
from ..version import VERSION
from .drawing import (
    campaign_map_figure,
    graph_figure,
    harvest_curve_figure,
    require_plotting,
    save_figure,
    scene_figure,
)
from .explain import explain_lines

VERDICT = {True: "expectations met", False: "expectations NOT met", None: "no expectations"}

STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; color: #222; padding: 0 1em; }
h1 { margin-bottom: 0.2em; } h2 { border-bottom: 2px solid #ccc; padding-bottom: 0.2em; margin-top: 2.5em; }
table.trace { border-collapse: collapse; font-size: 0.9em; width: 100%; }
table.trace th, table.trace td { border: 1px solid #ddd; padding: 0.25em 0.5em; text-align: left;
  vertical-align: top; }
table.trace th { background: #f0f0f0; } table.trace td.n { text-align: right; }
tr.failed td, tr.no td { background: #fff1f0; } tr.successful td, tr.yes td { background: #f3fbf3; }
.outcome { font-weight: bold; } .outcome.failed { color: #b00; } .outcome.success { color: #070; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #555; }
pre { background: #f7f7f7; padding: 0.6em; overflow-x: auto; font-size: 0.85em; border-left: 3px solid #9467bd; }
nav li { margin: 0.2em 0; }
"""


@dataclass
class Section:
    """One run as the page shows it: text, picture file names (beside the page) and provenance."""

    anchor: str
    name: str
    title: str
    outcome: str
    reason: str
    verdict: str
    rows: list[tuple[int, str, str, str]]  # step, query, what was read or written, conclusion
    scene: str | None
    graph: str
    provenance: list[tuple[str, list[str]]]  # "robot -> truss", its explanation lines
    mismatches: list[str] = field(default_factory=list)


def _anchor(name: str, taken: set[str]) -> str:
    base = re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-.") or "run"
    anchor, i = base, 2
    while anchor in taken:
        anchor, i = f"{base}-{i}", i + 1
    taken.add(anchor)
    return anchor


def section(result: Result, directory: str | Path, taken: set[str] | None = None) -> Section:
    """Draw one run's scene and world graph into ``directory`` and gather its trace and provenance.

    Call it while ``result.world`` is still open. ``taken`` holds the anchors used on the page so far."""
    require_plotting()
    directory = Path(directory)
    report_dir(directory)
    sc, run, world = result.scenario, result.run, result.world
    anchor = _anchor(sc.name, taken if taken is not None else set())
    scene = None
    if result.simulator is not None:
        scene = f"{anchor}-scene.png"
        save_figure(scene_figure(world, result.simulator, run.steps, f"{sc.name}: {sc.title}" if sc.title
                                 else sc.name), directory / scene)
    graph = f"{anchor}-graph.png"
    save_figure(graph_figure(world, f"{sc.name}: the world graph at the end of the run"), directory / graph)
    provenance = [(f"{r.source} -> {r.target}", explain_lines(world, r.source, r.target))
                  for r in world.relations("topographic")]
    rows: list[tuple[int, str, str, str]] = [(s.step, s.query, s.text, s.headline()) for s in run.steps]
    return Section(anchor, sc.name, sc.title, run.outcome, run.reason, VERDICT[result.met], rows, scene, graph,
                   provenance, list(result.mismatches))


def _e(text: object) -> str:
    return html.escape(str(text), quote=True)


def _section_html(s: Section) -> str:
    out = [f'<section id="{_e(s.anchor)}">', f"<h2>{_e(s.name)}{': ' + _e(s.title) if s.title else ''}</h2>",
           f'<p class="outcome {_e(s.outcome)}">outcome: {_e(s.outcome)} ({_e(s.reason)}); {len(s.rows)} steps; '
           f"{_e(s.verdict)}</p>"]
    if s.mismatches:
        out.append("<ul>" + "".join(f"<li>{_e(m)}</li>" for m in s.mismatches) + "</ul>")
    out.append("<h3>Trace</h3>")
    out.append('<table class="trace"><thead><tr><th>step</th><th>query</th><th>read or written</th>'
               "<th>conclusion</th></tr></thead><tbody>")
    for step, query, text, conclusion in s.rows:
        word = conclusion.split(":")[0].lower()
        out.append(f'<tr class="{_e(word)}"><td class="n">{step}</td><td>{_e(query)}</td><td>{_e(text)}</td>'
                   f"<td>{_e(conclusion)}</td></tr>")
    out.append("</tbody></table>")
    out.append("<h3>Scene</h3>")
    if s.scene is not None:
        out.append(f'<figure><img src="{_e(s.scene)}" alt="3D scene of {_e(s.name)}: objects, disturbances, the '
                   'robot\'s route and the relation values it held"><figcaption>Objects at their true positions, '
                   "the disturbances, the robot's route (each motion labelled with its query step; blocked ones "
                   "dashed, up to where they were stopped) and the relation values it held, coloured by origin."
                   "</figcaption></figure>")
    else:
        out.append("<p>No simulator was kept for this run, so there is no scene.</p>")
    out.append("<h3>World graph at the end</h3>")
    out.append(f'<figure><img src="{_e(s.graph)}" alt="world graph of {_e(s.name)} at the end of the run">'
               "<figcaption>Objects, part-of edges (dashed: inferred), connections and topographic relations "
               "with their current values, coloured by origin.</figcaption></figure>")
    out.append("<h3>Provenance of the topographic relations</h3>")
    ids = [f"{s.anchor}-{_anchor(heading.replace(' -> ', '-'), set())}" for heading, _ in s.provenance]
    out.append("<p>Each relation's current value, then the values it had before; indented below a derived "
               "value are the values it was derived from.</p>")
    out.append("<p>" + " · ".join(f'<a href="#{_e(i)}">{_e(h)}</a>' for i, (h, _) in zip(ids, s.provenance,
                                                                                       strict=True)) + "</p>")
    for i, (heading, lines) in zip(ids, s.provenance, strict=True):
        out.append(f'<h4 id="{_e(i)}">{_e(heading)}</h4><pre>{_e(chr(10).join(lines))}</pre>')
    out.append("</section>")
    return "\n".join(out)


def page(sections: Sequence[Section], title: str = "agrikb scenario report") -> str:
    """The HTML page for ``sections``."""
    now = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    toc = "".join(f'<li><a href="#{_e(s.anchor)}">{_e(s.name)}</a>{": " + _e(s.title) if s.title else ""} '
                  f"({_e(s.outcome)}, {len(s.rows)} steps)</li>" for s in sections)
    body = "\n".join(_section_html(s) for s in sections)
    runs = f"{len(sections)} run{'s' if len(sections) != 1 else ''}"
    return _head(title) + f"""<p>{runs}, written by agrikb {_e(VERSION)} on {_e(now)}.</p>
<nav><ul>{toc}</ul></nav>
{body}
</body>
</html>
"""


def report_dir(directory: str | Path) -> Path:
    """Create the report directory if needed; an :class:`InputError` if it cannot be."""
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"{directory}: cannot create the report directory: {e.strerror or e}") from None
    return directory


def write_report(sections: Sequence[Section], directory: str | Path) -> Path:
    """Write ``directory/index.html`` for ``sections`` (their pictures are there already)."""
    directory = Path(directory)
    report_dir(directory)
    index = directory / "index.html"
    try:
        index.write_text(page(sections), encoding="utf-8")
    except OSError as e:
        raise InputError(f"{index}: cannot write: {e.strerror or e}") from None
    return index


def _head(title: str) -> str:
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; img-src 'self'; style-src 'unsafe-inline'">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{_e(title)}</title>
<style>{STYLE}</style>
</head>
<body>
<h1>{_e(title)}</h1>
"""


def campaign_page(result: CampaignResult, pictures: tuple[str, str]) -> str:
    """The HTML page of a campaign: every policy's figures, the map of the row with what became of
    each truss (``pictures[0]``), the harvest over simulated time (``pictures[1]``), and every truss
    given up with the reason."""
    doc = result.to_json()
    now = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    c = result.campaign
    out = [_head(f"agrikb campaign {c.name}"),
           f"<p>{_e(c.title)}: {doc['trusses']} trusses on {c.plants} plants, seed {c.seed}; written by agrikb "
           f"{_e(VERSION)} on {_e(now)}.</p>",
           '<table class="trace"><tr><th>policy</th><th>harvested</th><th>harvestable</th><th>given up</th>'
           "<th>sim s per truss</th><th>step ms (median)</th><th>step ms (p95)</th><th>triples at the end</th></tr>"]
    for name, p in doc["policies"].items():
        given = ", ".join(f"{k}: {v}" for k, v in p["given_up"].items()) or "none"
        cells = [name, p["harvested"], p["harvestable"], given, p["sim_s_per_truss"], p["step_ms_median"],
                 p["step_ms_p95"], p["triples_end"]]
        out.append("<tr>" + "".join(f"<td>{_e('-' if v is None else v)}</td>" for v in cells) + "</tr>")
    out.append("</table>")
    out.append(f'<figure><img src="{_e(pictures[0])}" alt="the row, what became of each truss under each policy">'
               "<figcaption>The row from the aisle: each truss at its true height, green where the policy harvested"
               " it, red where it gave it up, yellow-green where it was unripe and left; the disturbances in their"
               " colours.</figcaption></figure>")
    out.append(f'<figure><img src="{_e(pictures[1])}" alt="trusses harvested over simulated time">'
               "<figcaption>Trusses harvested over simulated time (the skills' durations).</figcaption></figure>")
    out.append("<h2>What was given up, and why</h2>")
    for policy, res in result.results.items():
        own = [o for o in res.outcomes if o.own]
        lost = [o for o in own if o.ripe and not o.harvested]
        items = "".join(f"<li>{_e(o.truss)}: {_e(o.reason)} ({o.steps} steps)</li>" for o in lost)
        left = ", ".join(f"{o.truss} ({o.reason})" for o in own if not o.ripe and not o.harvested)
        wrong = ", ".join(o.truss for o in own if not o.ripe and o.harvested)
        found = ", ".join(o.truss for o in own if not o.surveyed and o.reason != NEVER_SEEN)
        ghosts = ", ".join(o.truss for o in res.outcomes if not o.own)
        out.append(f"<h3>{_e(policy)}</h3>" + (f"<ul>{items}</ul>" if lost else "<p>nothing</p>")
                   + (f"<p>left unripe: {_e(left)}</p>" if left else "")
                   + (f"<p>harvested unripe: {_e(wrong)}</p>" if wrong else "")
                   + (f"<p>found, not in the survey: {_e(found)}</p>" if found else "")
                   + (f"<p>tasks for no truss of their own (false detections, or a truss known by another "
                      f"name): {_e(ghosts)}</p>" if ghosts else ""))
    out.append("</body>\n</html>\n")
    return "\n".join(out)


def write_campaign_report(result: CampaignResult, directory: str | Path) -> Path:
    """Write ``directory/index.html`` and its two pictures for a campaign's result."""
    require_plotting()
    directory = report_dir(directory)
    pictures = (f"{result.campaign.name}-row.png", f"{result.campaign.name}-harvest.png")
    save_figure(campaign_map_figure(result), directory / pictures[0])
    save_figure(harvest_curve_figure(result), directory / pictures[1])
    index = directory / "index.html"
    try:
        index.write_text(campaign_page(result, pictures), encoding="utf-8")
    except OSError as e:
        raise InputError(f"{index}: cannot write: {e.strerror or e}") from None
    return index


__all__ = ["Section", "section", "page", "write_report", "report_dir", "campaign_page", "write_campaign_report"]
