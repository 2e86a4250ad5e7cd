"""The synthetic greenhouse generator: deterministic, loadable, shaped like the thesis' plant."""

from __future__ import annotations

from pathlib import Path

from agrikb.cli import main
from agrikb.kb.world import WorldModel
from agrikb.sim.generate import generate


def test_the_same_seed_gives_the_same_file(tmp_path: Path) -> None:
    a = generate(tmp_path / "a.ttl", 5, seed=3, progress=False).read_bytes()
    b = generate(tmp_path / "b.ttl", 5, seed=3, progress=False).read_bytes()
    c = generate(tmp_path / "c.ttl", 5, seed=4, progress=False).read_bytes()
    assert a == b and a != c


def test_a_generated_greenhouse_loads_and_its_plants_have_their_parts(tmp_path: Path) -> None:
    world = WorldModel()
    world.load(generate(tmp_path / "g.ttl", 3, seed=1, progress=False))
    assert len([n for n in world.objects() if n.startswith("plant-")]) == 3
    parts = world.parts("plant-p1")
    assert "stem-p1" in parts and any(p.startswith("truss-p1-") for p in parts)
    assert any(p.startswith("tomato-p1-") for p in parts), "tomatoes are in the plant through their truss"
    assert not any(p.endswith("p0") or "-p0-" in p for p in parts), "no part of another plant"
    assert "pot-p1" not in parts and "ground" not in parts
    chain = world.path("stem-p1", "truss-p1-0")
    assert [(r.source, r.target) for r in chain] == [("stem-p1", "peduncle-p1-0"), ("peduncle-p1-0", "truss-p1-0")]


def test_the_command_line_writes_a_greenhouse(tmp_path: Path, capsys) -> None:
    out = tmp_path / "gh.ttl"
    assert main(["generate", "--plants", "4", "--seed", "2", "--out", str(out), "--quiet"]) == 0
    assert out.read_text().count("a agk:Plant") == 4
    assert main(["generate", "--plants", "-1", "--out", str(out)]) == 2


def test_without_its_header_a_greenhouse_adds_plants_to_the_thesis_world(tmp_path: Path) -> None:
    from agrikb.resources import data_dir

    path = generate(tmp_path / "plants.ttl", 2, seed=1, progress=False, header=False)
    text = path.read_text()
    assert "a agk:Robot" not in text and "a agk:Greenhouse" not in text
    worlds = Path(str(data_dir("scenarios"))) / "worlds"
    world = WorldModel()
    for f in ("thesis-prior.ttl", "thesis-plant.ttl"):
        world.load(worlds / f)
    world.load(path)
    assert "plant-p1" in world.objects() and "robot" in world.objects()
    assert "stem-p1" in world.parts("plant-p1") and "stem" not in world.parts("plant-p1")
