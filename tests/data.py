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
