"""The report and the drawings as a user gets them.

Every test runs real scenario files through the command line (in-process, or in a subprocess where
the environment must differ), reads back what was written (the page parsed, the pictures decoded)
and, where Debian's chromium is installed, opens the page in a headless browser.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from agrikb.cli import main, open_world
from agrikb.sim.scenario import load_scenario, run_scenario
from agrikb.views import drawing

from ..data import SCENARIOS
from ..test_cli import THESIS, TRACES

ROOT = Path(__file__).resolve().parents[2]
VOID = {"meta", "img", "br", "hr", "link", "input", "source", "wbr", "area", "base", "col", "embed", "track"}
CHROMIUM = Path("/usr/bin/chromium")


class Page(HTMLParser):
    """What a page holds: balanced tags, ids, links, images, trace rows, provenance blocks."""

    def __init__(self) -> None:
        super().__init__()
        self.stack: list[str] = []
        self.errors: list[str] = []
        self.tags: list[str] = []
        self.ids: list[str] = []
        self.hrefs: list[str] = []
        self.imgs: list[str] = []
        self.rows: list[list[str]] = []  # rows of the trace tables, cells as text
        self.headings: list[tuple[str, str]] = []  # (tag, text) of h2/h4
        self.pres: list[str] = []
        self._cell: list[str] | None = None
        self._text: list[str] | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        self.tags.append(tag)
        if tag not in VOID:
            self.stack.append(tag)
        if a.get("id"):
            self.ids.append(a["id"])
        if tag == "a" and a.get("href") is not None:
            self.hrefs.append(a["href"])
        if tag == "img":
            self.imgs.append(a.get("src") or "")
        if tag == "tr":
            self.rows.append([])
        if tag == "td":
            self._cell = []
        if tag in ("h2", "h4", "pre"):
            self._text = []

    def handle_endtag(self, tag: str) -> None:
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1] if self.stack else 'nothing'}")
        else:
            self.stack.pop()
        if tag == "td" and self._cell is not None:
            self.rows[-1].append("".join(self._cell))
            self._cell = None
        if tag in ("h2", "h4") and self._text is not None:
            self.headings.append((tag, "".join(self._text)))
            self._text = None
        if tag == "pre" and self._text is not None:
            self.pres.append("".join(self._text))
            self._text = None

    def handle_data(self, data: str) -> None:
        if self._cell is not None:
            self._cell.append(data)
        if self._text is not None:
            self._text.append(data)


def parse_page(path: Path) -> Page:
    page = Page()
    page.feed(path.read_text(encoding="utf-8"))
    page.close()
    assert not page.errors, page.errors
    assert not page.stack, f"unclosed tags: {page.stack}"
    return page


def cli(argv: list[str | Path]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as e:
            code = e.code
    return code, out.getvalue(), err.getvalue()


def image_colours(path: Path) -> tuple[tuple[int, ...], int, float]:
    """(shape, distinct colours, share of pixels that are not near-white) of a PNG."""
    import matplotlib.image as mpimg

    pixels = mpimg.imread(path)
    rgb = (np.asarray(pixels)[..., :3] * 255).round().astype(np.uint8)
    flat = rgb.reshape(-1, 3)
    distinct = len(np.unique(flat, axis=0))
    inked = float(np.mean(np.any(flat < 235, axis=1)))
    return rgb.shape, distinct, inked


def screenshot(page: Path, shot: Path, size: tuple[int, int]) -> Path:
    """``page`` as headless chromium shows it, written to ``shot`` (a fresh profile, nothing fetched)."""
    with tempfile.TemporaryDirectory() as profile:
        p = subprocess.run([str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                            "--no-first-run", "--disable-background-networking", "--disable-component-update",
                            "--disable-sync", f"--user-data-dir={profile}", f"--screenshot={shot}",
                            f"--window-size={size[0]},{size[1]}", page.resolve().as_uri()],
                           capture_output=True, text=True, timeout=180, env={**os.environ, "HOME": profile})
    assert shot.is_file(), p.stderr[-2000:]
    return shot


@pytest.fixture(scope="module")
def reports(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, int, str, str]]:
    """Each thesis scenario run once with --report into its own directory: (dir, exit, stdout, stderr)."""
    out = {}
    for name, path in THESIS.items():
        d = tmp_path_factory.mktemp(name) / "report"
        out[name] = (d, *cli(["scenarios", "run", path, "--report", d]))
    return out


@pytest.mark.parametrize("name", sorted(THESIS))
def test_report_of_each_thesis_scenario(reports: dict, name: str) -> None:
    d, code, stdout, stderr = reports[name]
    assert code == 0, stderr
    assert f"report written to {d / 'index.html'}" in stderr
    assert "expectations met" in stdout
    page = parse_page(d / "index.html")
    assert name in page.ids
    assert ("h2", f"{name}: {load_scenario(THESIS[name]).title}") in page.headings
    # The trace table: the query steps and conclusions of the thesis' table, in order.
    trace = [r for r in page.rows if r]
    got = ", ".join(f"{r[1]} {r[3].split(':')[0].lower()}" for r in trace)
    assert got == TRACES[name]
    assert [int(r[0]) for r in trace] == list(range(1, len(trace) + 1))
    # Every picture the page names is a non-empty PNG beside it with something drawn on it.
    assert len(page.imgs) == 2
    for src in page.imgs:
        assert "/" not in src and not src.startswith("data:"), src
        f = d / src
        assert f.is_file() and f.stat().st_size > 10_000, src
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        shape, distinct, inked = image_colours(f)
        assert shape[0] > 400 and shape[1] > 600 and distinct > 30 and inked > 0.03, (src, shape, distinct, inked)
    # Nothing to fetch: no scripts, no style sheets, no links out of the page.
    assert "script" not in page.tags and "link" not in page.tags
    assert all(h.startswith("#") for h in page.hrefs), page.hrefs
    assert all(h[1:] in page.ids for h in page.hrefs)
    # The provenance of robot-truss, as agrikb explain gives it.
    titles = [t for tag, t in page.headings if tag == "h4"]
    assert "robot -> truss" in titles
    robot_truss = page.pres[titles.index("robot -> truss")]
    assert robot_truss.startswith("robot -> truss [0.0, 0.0, 0.0] (measured)\n")
    if name != "thesis-1":  # the truss was never seen: robot-truss was derived over the stem
        assert "robot -> truss [3.0, 3.0, 3.5] (revision 1, derived" in robot_truss
        assert "robot -> stem [2.0, 4.0, 0.0] (revision 1, measured" in robot_truss
    else:
        assert "measured by look on truss" in robot_truss


def test_scenario_3_route_goes_round_the_blocking_stem() -> None:
    sc = load_scenario(THESIS["thesis-3"])
    res = run_scenario(sc)
    legs = drawing.route(res.simulator, res.run.steps)
    assert [(g.step, g.skill, g.target, g.success) for g in legs] == [
        (10, "move", "truss", False), (16, "move", "stem", True), (21, "follow", "peduncle", True),
        (23, "move", "truss", True)]
    assert np.allclose([g.end for g in legs[1:]], [[3, 5, 3], [3, 5, 7], [4, 4, 6.5]])
    assert np.allclose(res.simulator.route(), [[1, 1, 3], [3, 5, 3], [3, 5, 7], [4, 4, 6.5]])
    blocked = legs[0]
    assert blocked.blocked_by == "stem of another plant in front of the truss"
    wall = next(d for d in res.simulator.disturbances if d.name == blocked.blocked_by)
    s, t = np.linalg.lstsq(np.column_stack([wall.u, wall.v]), blocked.crossing - wall.p0, rcond=None)[0]
    assert 0 <= s <= 1 and 0 <= t <= 1
    assert np.allclose(wall.p0 + s * wall.u + t * wall.v, blocked.crossing)
    lam = np.dot(blocked.crossing - blocked.start, blocked.end - blocked.start) / np.sum(
        (blocked.end - blocked.start) ** 2)
    assert 0 < lam < 1 and np.allclose(blocked.start + lam * (blocked.end - blocked.start), blocked.crossing)
    held = {(b.source, b.target, b.origin, b.step): (b.anchor, b.vector) for b in
            drawing.beliefs(res.world, res.simulator, res.run.steps)}
    expected = {("robot", "stem", "measured", 8): ([1, 1, 3], [2, 4, 0]),
                ("robot", "truss", "derived", 8): ([1, 1, 3], [3, 3, 3.5]),
                ("robot", "peduncle", "measured", 19): ([3, 5, 3], [0, 0, 4]),
                ("stem", "peduncle", "nominal", None): ([3, 5, 3], [0, 0, 4]),
                ("peduncle", "truss", "nominal", None): ([3, 5, 7], [1, -1, -0.5]),
                ("origin", "robot", "nominal", None): ([0, 0, 0], [1, 1, 3])}
    assert set(held) == set(expected)
    for key, (anchor, vector) in expected.items():
        assert np.allclose(held[key][0], anchor) and np.allclose(held[key][1], vector), key


def test_scenario_4_follow_is_stopped_by_the_obstruction_along_the_stem() -> None:
    res = run_scenario(load_scenario(THESIS["thesis-4"]))
    legs = drawing.route(res.simulator, res.run.steps)
    assert [(g.step, g.skill, g.target, g.success) for g in legs] == [
        (10, "move", "truss", False), (16, "move", "stem", True), (21, "follow", "peduncle", False),
        (27, "move", "truss", True)]
    assert legs[2].blocked_by == "intertwined plant along the stem"
    assert np.allclose(legs[2].crossing, [3, 5, 5])  # the obstruction lies flat at z = 5 m across the stem


def test_scene_is_labelled_and_has_a_legend() -> None:
    sc = load_scenario(THESIS["thesis-4"])
    res = run_scenario(sc)
    fig = drawing.scene_figure(res.world, res.simulator, res.run.steps, sc.title)
    texts = [t.get_text() for t in fig.axes[0].texts]
    for label in ("origin", "stem", "peduncle", "truss", "robot (start)", "10: move → truss blocked",
                  "16: move → stem", "21: follow → peduncle blocked", "27: move → truss"):
        assert label in texts, label
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    for origin in ("nominal", "measured", "derived"):
        assert f"{origin} relation value" in legend
    for d in sc.disturbances:
        assert any(d["name"] in entry and all(k in entry for k in d["kinds"]) for entry in legend), d["name"]
    assert fig.axes[0].get_xlabel() == "x [m]" and fig.axes[0].get_zlabel() == "z [m]"


def _gids(fig: object, gid: str) -> list:
    ax = fig.axes[0]  # type: ignore[attr-defined]
    return [a for a in (*ax.lines, *ax.collections) if a.get_gid() == gid]


def test_the_scene_draws_each_belief_with_its_uncertainty_at_two_sigma() -> None:
    sc = load_scenario(SCENARIOS / "uncertainty-coarse-to-fine.toml")
    res = run_scenario(sc)
    fig = drawing.scene_figure(res.world, res.simulator, res.run.steps, sc.title)
    believed = drawing.beliefs(res.world, res.simulator, res.run.steps)
    assert believed and all(b.covariance is not None for b in believed)
    assert len(_gids(fig, "uncertainty")) == 3 * len([b for b in believed if np.linalg.norm(b.vector) > 1e-9])
    # The ring of a belief is 2 sigma from its tip along its principal axes.
    b = next(b for b in believed if b.origin == "derived")
    ring = drawing.ellipsoid_rings(b.anchor + b.vector, b.covariance)[0]
    radius = np.linalg.norm(ring - (b.anchor + b.vector), axis=1).max()
    assert radius == pytest.approx(2 * np.sqrt(np.linalg.eigvalsh(b.covariance).max()), rel=1e-3)
    assert any("2 sigma" in t.get_text() for t in fig.legends[0].get_texts())


def test_the_scene_marks_what_a_scan_found_and_the_detections_still_undecided() -> None:
    sc = load_scenario(SCENARIOS / "uncertainty-discovery.toml")
    res = run_scenario(sc)
    fig = drawing.scene_figure(res.world, res.simulator, res.run.steps, sc.title)
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert "truss-1 (found, step 3)" in texts and "truss-2 (found, step 3)" in texts
    assert len(_gids(fig, "discovered")) == 2 and not _gids(fig, "hypothesis")
    sc = load_scenario(SCENARIOS / "uncertainty-ambiguity.toml")
    sc.max_steps = 3  # stopped after the first scan: its detection is still undecided
    res = run_scenario(sc)
    fig = drawing.scene_figure(res.world, res.simulator, res.run.steps, sc.title)
    lines = _gids(fig, "hypothesis")
    assert len(lines) == 1 + 2, "the detection and a line to each of its two candidates"
    weights = [float(t.get_text()) for t in fig.axes[0].texts if t.get_text().startswith("0.")]
    assert len(weights) == 2 and sum(weights) == pytest.approx(1.0, abs=0.01)


def test_png_keeps_the_legend_colours_exact(tmp_path: Path) -> None:
    """A PNG is reduced to 256 colours; colours drawn on a few legend pixels only must survive it."""
    sc = load_scenario(ROOT / "scenarios" / "nothing-works.toml")  # measured, derived: only in the legend
    res = run_scenario(sc)
    fig = drawing.scene_figure(res.world, res.simulator, res.run.steps, sc.title)
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert not any("route" in t or "blocked" in t for t in legend)  # the robot never moved
    png = drawing.save_figure(fig, tmp_path / "scene.png")
    import matplotlib.image as mpimg

    pixels = (np.asarray(mpimg.imread(png))[..., :3] * 255).round().astype(int).reshape(-1, 3)
    for colour in drawing.ORIGIN_COLOURS.values():
        rgb = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)])
        assert int(np.sum(np.all(pixels == rgb, axis=1))) > 20, colour


def test_world_graph_of_the_default_world() -> None:
    world = open_world(None)
    g = drawing.world_graph(world)
    assert sorted(g.nodes) == world.objects()
    edges = {(a, b, d["kind"]): d for a, b, d in g.edges(data=True)}
    assert edges[("camera", "robot", "partOf")]["inferred"] is False
    assert edges[("stem", "plant", "partOf")]["inferred"] is False
    assert edges[("peduncle", "plant", "partOf")]["inferred"] is True  # botanical attachment
    assert edges[("tomato-1", "truss", "partOf")]["inferred"] is False
    assert ("tomato-1", "plant", "partOf") not in edges  # implied through the truss: not drawn again
    assert ("pot", "plant", "partOf") not in edges and ("robot", "plant", "partOf") not in edges
    assert edges[("peduncle", "stem", "connection")]["label"] == "attachedTo"
    assert edges[("pot", "ground", "connection")]["label"] == "connects"
    topo = edges[("stem", "peduncle", "topographic")]
    assert np.allclose(topo["vector"], [0, 0, 4]) and topo["origin"] == "nominal"
    assert g.nodes["stem"]["category"] == "plant organ" and g.nodes["camera"]["category"] == "robot"
    assert g.nodes["pot"]["category"] == "environment" and g.nodes["stem"]["cls"] == "Stem"


def test_draw_svg_and_png(tmp_path: Path) -> None:
    worlds = ROOT / "scenarios" / "worlds"
    svg, png = tmp_path / "world.svg", tmp_path / "world.png"
    code, _, err = cli(["draw", "--world", worlds / "thesis-prior.ttl", "--world", worlds / "thesis-plant.ttl",
                        "--out", svg])
    assert code == 0, err
    root = ET.parse(svg).getroot()
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    assert len(list(root.iter("{http://www.w3.org/2000/svg}path"))) > 50
    objects = open_world([str(worlds / "thesis-prior.ttl"), str(worlds / "thesis-plant.ttl")]).objects()
    assert "plant" in objects and f"world graph of {len(objects)} objects written to {svg}" in err
    code, _, err = cli(["draw", "--world", worlds / "thesis-prior.ttl", "--out", png])
    assert code == 0, err
    shape, distinct, inked = image_colours(png)
    assert shape[0] > 400 and distinct > 30 and inked > 0.02


def test_draw_refuses_bad_input(tmp_path: Path) -> None:
    code, _, err = cli(["draw", "--out", tmp_path / "world.jpg"])
    assert code == 2 and "world.jpg: unknown image format '.jpg'; expected .svg or .png" in err
    assert not (tmp_path / "world.jpg").exists()
    code, _, err = cli(["draw", "--world", tmp_path / "nowhere.ttl", "--out", tmp_path / "w.svg"])
    assert code == 2 and "nowhere.ttl: no such file" in err
    bad = tmp_path / "broken.ttl"
    bad.write_text('@prefix agk: <https://w3id.org/agrikb/ontology#> .\n<urn:x> agk:name "x" [ .\n',
                   encoding="utf-8")
    code, _, err = cli(["draw", "--world", bad, "--out", tmp_path / "w.svg"])
    assert code == 2 and "broken.ttl" in err and "malformed" in err.lower()
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "w.svg").exists()


def test_report_directory_that_cannot_be_made(tmp_path: Path) -> None:
    (tmp_path / "a-file").write_text("x", encoding="utf-8")
    code, out, err = cli(["scenarios", "run", THESIS["thesis-1"], "--report", tmp_path / "a-file" / "report"])
    assert code == 2 and "cannot create the report directory" in err
    assert out == ""  # said before anything ran


def test_one_page_for_several_runs(tmp_path: Path) -> None:
    code, _, err = cli(["scenarios", "run", THESIS["thesis-1"], THESIS["thesis-1"], "--report", tmp_path])
    assert code == 0, err
    page = parse_page(tmp_path / "index.html")
    assert "thesis-1" in page.ids and "thesis-1-2" in page.ids
    assert len(page.ids) == len(set(page.ids))
    assert len(set(page.imgs)) == 4 and all((tmp_path / s).stat().st_size > 0 for s in page.imgs)
    assert {"#thesis-1", "#thesis-1-2"} <= set(page.hrefs)
    assert len([r for r in page.rows if r]) == 10


@pytest.mark.parametrize("missing", ["matplotlib", "networkx"])
def test_without_the_plot_extra(tmp_path: Path, missing: str) -> None:
    """A None entry in sys.modules makes ``import matplotlib`` raise ImportError, as when it is not installed."""
    script = ("import sys\n"
              f"sys.modules[{missing!r}] = None\n"
              "from agrikb.cli import main\n"
              "sys.exit(main(sys.argv[1:]))\n")
    out = tmp_path / "w.svg"
    for argv in (["draw", "--out", str(out)], ["scenarios", "run", str(THESIS["thesis-1"]), "--report",
                                               str(tmp_path / "report")]):
        p = subprocess.run([sys.executable, "-c", script, *argv], capture_output=True, text=True, timeout=300,
                           cwd=tmp_path)
        assert p.returncode == 2, p.stderr
        assert p.stderr.strip() == (f"agrikb: error: drawing needs {missing}, which is not installed; install the "
                                    "plot extra: pip install 'agrikb[plot]'")
        assert p.stdout == ""
    assert not out.exists() and not (tmp_path / "report").exists()


@pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium is not installed (apt-get install chromium)")
def test_page_in_headless_chromium(reports: dict) -> None:
    d = reports["thesis-3"][0]
    shot = screenshot(d / "index.html", d / "screenshot.png", (1200, 2000))
    shape, distinct, inked = image_colours(shot)
    assert shape[:2] == (2000, 1200)
    assert distinct > 100 and inked > 0.05, (distinct, inked)
    # The lower half holds the scene picture: it must have been loaded, not left as a broken image.
    import matplotlib.image as mpimg

    lower = (np.asarray(mpimg.imread(shot))[1000:, :, :3] * 255).round().reshape(-1, 3)
    for colour in (drawing.ORIGIN_COLOURS["measured"], drawing.BLOCKED_COLOUR):  # colours only the pictures use
        rgb = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)])
        near = int(np.sum(np.max(np.abs(lower - rgb), axis=1) < 40))
        assert near > 30, (colour, near)
