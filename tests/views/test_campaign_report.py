"""The report of a campaign: its figures, the map of the row and the harvest over time, on one page
that loads nothing from the network; opened in headless chromium where Debian's is installed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from agrikb.cli import main
from agrikb.views import drawing

from .test_report import CHROMIUM, image_colours, screenshot


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("campaign") / "report"
    assert main(["campaign", "run", "row-5", "--policy", "fixed", "--policy", "oracle", "--quiet",
                 "--report", str(out)]) == 0
    return out


def _near(path: Path, colour: str) -> int:
    import matplotlib.image as mpimg

    pixels = (np.asarray(mpimg.imread(path))[..., :3] * 255).round().reshape(-1, 3)
    rgb = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)])
    return int(np.sum(np.max(np.abs(pixels - rgb), axis=1) < 30))


def test_the_page_has_every_policy_and_every_truss_given_up(report: Path) -> None:
    text = (report / "index.html").read_text(encoding="utf-8")
    assert "default-src 'none'" in text and "http://" not in text.replace("http://www.w3.org", "")
    assert "<td>fixed</td><td>8</td><td>12</td><td>action failed: 2, not located: 2</td>" in text
    assert "<td>oracle</td><td>12</td><td>12</td><td>none</td>" in text
    assert text.count("<li>truss-") == 4 and "<li>truss-p0-0: action failed (" in text
    assert "<p>found, not in the survey: truss-p1-1, truss-p2-0, truss-p2-1, truss-p3-0</p>" in text, "fixed"
    assert text.count("<p>found, not in the survey:") == 1, "the oracle knew them: it found nothing"
    assert "<p>left unripe: truss-p1-2 (unfit)</p>" in text, "the fixed sequence measured it and left it"
    assert "<p>left unripe: truss-p1-2 (unripe)</p>" in text, "the oracle knew"
    for picture in ("row-5-row.png", "row-5-harvest.png"):
        assert f'src="{picture}"' in text and (report / picture).is_file()


def test_the_map_marks_harvested_and_given_up_trusses(report: Path) -> None:
    shape, distinct, inked = image_colours(report / "row-5-row.png")
    assert shape[1] >= 800 and distinct > 20 and inked > 0.02
    assert _near(report / "row-5-row.png", drawing.OUTCOME_COLOURS["harvested"]) > 200
    assert _near(report / "row-5-row.png", drawing.OUTCOME_COLOURS["given up"]) > 50
    assert _near(report / "row-5-row.png", drawing.OUTCOME_COLOURS["unripe"]) > 20, "truss-p1-2, left"
    assert _near(report / "row-5-harvest.png", drawing.POLICY_COLOURS[1]) > 100, "the oracle's curve"


def test_a_report_needs_a_directory_it_can_make(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x", encoding="utf-8")
    assert main(["campaign", "run", "row-5", "--quiet", "--report", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot create the report directory" in err[0]


@pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium is not installed (apt-get install chromium)")
def test_the_campaign_page_in_headless_chromium(report: Path) -> None:
    shot = screenshot(report / "index.html", report.parent / "screenshot.png", (1000, 1400))
    assert _near(shot, drawing.OUTCOME_COLOURS["harvested"]) > 100, "the map was loaded, not a broken image"
