"""The wheel: it carries the data and queries, and an install from it works outside the source tree.

The wheel is built from the repository this file belongs to, installed into a fresh virtual
environment in ``tmp_path`` (with the system site-packages, for the dependencies), and run from a
directory that is not the repository, so that nothing can be read from the checkout by accident.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN = "Scripts" if os.name == "nt" else "bin"
EXPECTED_FILES = [
    "agrikb/data/ontology/agrikb.ttl",
    "agrikb/data/shapes/skills/look.ttl",
    "agrikb/data/scenarios/thesis-1-no-disturbance.toml",
    "agrikb/queries/neighbours.rq",
]


def _run(cmd: list[str | Path], **kw) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AGRIKB_DEBUG")}
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, env=env, timeout=300, **kw)
    assert proc.returncode == 0, f"{cmd} exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}"
    return proc


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", out, ROOT]
    if importlib.util.find_spec("hatchling") is not None:
        cmd.insert(4, "--no-build-isolation")  # the build backend is here already; no download
    _run(cmd, cwd=out)
    wheels = list(out.glob("agrikb-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


@pytest.fixture(scope="module")
def venv(tmp_path_factory, wheel) -> Path:
    """A virtual environment with the wheel installed (and agrikb's dependencies visible)."""
    env_dir = tmp_path_factory.mktemp("venv")
    _run([sys.executable, "-m", "venv", "--system-site-packages", env_dir])
    python = env_dir / BIN / "python"
    site = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"]).stdout.strip())
    if sys.prefix != sys.base_prefix:
        # The tests run in a virtual environment themselves: --system-site-packages reaches the base
        # interpreter's, not this one's, so make this environment's packages (the dependencies) visible,
        # after the new environment's own.
        import sysconfig

        outer = sorted({sysconfig.get_path("purelib"), sysconfig.get_path("platlib")})
        (site / "zz-outer-env.pth").write_text("\n".join(outer) + "\n", encoding="utf-8")
    _run([python, "-m", "pip", "install", "--no-deps", "--force-reinstall", "--quiet", wheel])
    return env_dir


def test_wheel_contains_data_and_queries(wheel):
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        for f in EXPECTED_FILES:
            assert f in names, f"{f} missing from {wheel.name}"
        entry_points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
        assert "agrikb = agrikb.cli:main" in z.read(entry_points).decode()


def test_installed_console_script_runs_the_suite_outside_the_tree(venv, tmp_path):
    proc = _run([venv / BIN / "agrikb", "scenarios", "run", "--json"], cwd=tmp_path)
    lines = proc.stdout.splitlines()
    assert len(lines) == len(list((ROOT / "scenarios").glob("*.toml"))), proc.stdout
    traces = [json.loads(line) for line in lines]
    assert {"thesis-1", "thesis-2", "thesis-3", "thesis-4"} <= {t["scenario"] for t in traces}
    assert all(t["expectations_met"] is True for t in traces)
    assert "Traceback" not in proc.stderr


def test_installed_package_reads_its_own_data(venv, tmp_path):
    code = ("import json, sysconfig, agrikb\n"
            "from agrikb.resources import data_dir\n"
            "d = data_dir('ontology')\n"
            "print(json.dumps({'data': str(d), 'ttl': (d / 'agrikb.ttl').is_file(), 'module': agrikb.__file__,\n"
            "                  'site': sysconfig.get_path('purelib')}))\n")
    found = json.loads(_run([venv / BIN / "python", "-c", code], cwd=tmp_path).stdout)
    site = Path(found["site"]).resolve()
    data = Path(found["data"]).resolve()
    assert data.is_relative_to(site), found
    assert not data.is_relative_to(ROOT), found
    assert Path(found["module"]).resolve().is_relative_to(site), found
    assert found["ttl"]
