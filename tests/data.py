"""Where the tests find the packaged scenarios and world files, and IRIs they use often."""

from __future__ import annotations

from pathlib import Path

from rdflib import URIRef

from agrikb.resources import data_dir

SCENARIOS = Path(str(data_dir("scenarios")))
WORLDS = SCENARIOS / "worlds"
EXTENSIONS = SCENARIOS / "extensions"
PRIOR = WORLDS / "thesis-prior.ttl"
PLANT = WORLDS / "thesis-plant.ttl"
LOOK = URIRef("https://w3id.org/agrikb/skills#look")


def edited_scenario(name: str, old: str, new: str, into: Path) -> Path:
    """A packaged scenario file with ``old`` (which must be in it) replaced by ``new``, written into
    the directory ``into`` with its world and skill files named by absolute path."""
    text = (SCENARIOS / name).read_text(encoding="utf-8")
    assert old in text, f"{name} has no {old!r}"
    text = text.replace(old, new, 1).replace('"worlds/', f'"{SCENARIOS}/worlds/').replace(
        '"extensions/', f'"{SCENARIOS}/extensions/')
    path = into / "bad.toml"
    path.write_text(text, encoding="utf-8")
    return path
