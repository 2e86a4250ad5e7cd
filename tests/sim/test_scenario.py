"""Scenario files: what a file may say, and the one clear line a bad one gets."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from agrikb.cli import main
from agrikb.errors import InputError, IntegrityError
from agrikb.sim.scenario import load_scenario, packaged_scenarios, scenario_path
from agrikb.sim.simulation import Disturbance

from ..data import SCENARIOS

THESIS_2 = (SCENARIOS / "thesis-2-visual-occlusion.toml").read_text(encoding="utf-8")


def variant(tmp_path: Path, old: str, new: str) -> Path:
    """thesis-2 with ``old`` replaced by ``new``, its world files found where they are packaged."""
    assert old in THESIS_2
    text = THESIS_2.replace(old, new).replace('"worlds/', f'"{SCENARIOS}/worlds/')
    path = tmp_path / "variant.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_the_variant_itself_loads(tmp_path: Path) -> None:
    assert load_scenario(variant(tmp_path, "u = [0.8, -0.8, 0]", "u = [0.8, -0.8, 0]")).name == "thesis-2"


@pytest.mark.parametrize(("old", "new"), [
    ("u = [0.8, -0.8, 0]\nv = [0, 0, 0.8]", "u = [0, 0, 0]\nv = [0, 0, 0]"),
    ("v = [0, 0, 0.8]", "v = [1.6, -1.6, 0]"),  # parallel to u
    ("v = [0, 0, 0.8]", "v = [0, 0, 0]"),
], ids=["both zero", "parallel", "one zero"])
def test_a_degenerate_disturbance_is_refused_when_the_file_is_loaded(tmp_path: Path, old: str, new: str) -> None:
    path = variant(tmp_path, old, new)
    with pytest.raises(InputError, match=r"variant.toml: disturbance 'leaves in front of the truss': .* span no area"):
        load_scenario(path)


def test_a_degenerate_disturbance_is_refused_by_the_api_too() -> None:
    with pytest.raises(IntegrityError, match="span no area"):
        Disturbance("flat", frozenset(), np.zeros(3), np.array([1.0, 0, 0]), np.array([2.0, 0, 0]))


@pytest.mark.parametrize(("old", "new", "words"), [
    ("robot = [1, 1, 3]", 'robot = ["1", 1, 3]', "expected three numbers, got '1'"),
    ("robot = [1, 1, 3]", "robot = [true, 1, 3]", "expected three numbers, got True"),
    ('kinds = ["VisualOcclusion"]', 'kinds = "VisualOcclusion"', "kinds must be a list of strings"),
    ('kinds = ["VisualOcclusion"]', "kinds = []", "name at least one kind"),
    ("[truth]\n", '[truth]\nnoise = "modle"\n', 'noise must be a non-negative number or "model", got \'modle\''),
    ("[truth]\n", "[truth]\ntolerance = 0\n", "tolerance must be a number of metres more than 0, got 0"),
    ('outcome = "success"', 'outcome = "success"\ntruth_outcome = "truly"', 'truth_outcome must be "success" or'),
], ids=["string component", "boolean component", "kinds a string", "no kinds", "noise neither number nor model",
        "zero tolerance", "truth outcome neither"])
def test_toml_values_of_the_wrong_type_are_refused(tmp_path: Path, old: str, new: str, words: str) -> None:
    with pytest.raises(InputError, match=words) as err:
        load_scenario(variant(tmp_path, old, new))
    assert str(err.value).startswith(str(tmp_path / "variant.toml"))


def test_a_packaged_scenario_runs_by_the_name_the_list_prints(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)  # not the source tree: the name alone must find it
    assert main(["scenarios", "list"]) == 0
    names = [line.split()[0] for line in capsys.readouterr().out.splitlines()]
    assert "thesis-2" in names and len(names) == len(packaged_scenarios())
    assert scenario_path("thesis-2") == SCENARIOS / "thesis-2-visual-occlusion.toml"
    assert main(["scenarios", "run", "thesis-2", "--json"]) == 0
    assert '"scenario": "thesis-2"' in capsys.readouterr().out


def test_a_name_that_is_neither_a_file_nor_a_packaged_scenario_says_both(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"thesis-9: no such scenario file, nor a packaged scenario of that name"):
        scenario_path(str(tmp_path / "thesis-9"))


def test_a_deeply_nested_toml_file_is_a_clean_error(tmp_path: Path) -> None:
    path = tmp_path / "deep.toml"
    path.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n", encoding="utf-8")
    with pytest.raises(InputError, match="deep.toml: "):
        load_scenario(path)


def test_a_robot_that_believes_it_is_at_the_truss_while_it_truly_is_not_did_not_succeed(tmp_path: Path,
                                                                                         capsys) -> None:
    # As thesis 2, but the truss truly hangs 20 cm from where the plant model puts it: the derived
    # move reaches the believed truss, not the true one.
    path = variant(tmp_path, "truss = [4, 4, 6.5]", "truss = [4.2, 4, 6.5]")
    text = path.read_text(encoding="utf-8")
    cut = text.index("[[expect.relations]]") if "[[expect.relations]]" in text else len(text)
    path.write_text(text[:cut].replace('outcome = "success"', 'outcome = "success"\ntruth_outcome = "failed"'),
                    encoding="utf-8")
    assert main(["scenarios", "run", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[0])
    assert (out["outcome"], out["truth_outcome"]) == ("success", "failed")
    assert out["truth_mismatches"] == ["the robot believes it is at truss; it is truly 0.2 m away"]


def test_every_scenario_reports_its_truth_outcome(capsys) -> None:
    assert main(["scenarios", "run", "thesis-1", "out-of-reach", "--json"]) == 0
    first, second = (json.loads(line) for line in capsys.readouterr().out.strip().splitlines()[:2])
    assert (first["truth_outcome"], second["truth_outcome"]) == ("success", "failed")


def test_a_contradicted_prior_is_a_recorded_conflict_that_check_reports(tmp_path: Path, capsys) -> None:
    saved = tmp_path / "after.trig"
    assert main(["scenarios", "run", "contradiction", "--save", str(saved)]) == 0
    capsys.readouterr()
    assert main(["check", "--world", str(saved)]) == 1
    (line,) = [x for x in capsys.readouterr().out.splitlines() if x.startswith("conflict:")]
    assert line.startswith("conflict: robot -> truss: measured [0.247514793, -0.2757144, -0.180175579]")
    assert "kept over measured [0.0, 0.0, 0.0] (revision 2)" in line and "beyond the gate 11.35" in line
