"""A synthetic greenhouse, for benchmarks and tests at scale: rows of tomato plants and a robot.

Each plant has a stem standing in a pot on the ground, about four trusses hanging from the stem on
their peduncles, about six tomatoes on those trusses and three leaves, with nominal topographic
relations (stem-peduncle, peduncle-truss, stem-leaf) and botanical attachments, as in the thesis'
plant. The same seed gives the same file, byte for byte.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TextIO

import numpy as np
from tqdm import tqdm

from ..errors import InputError
from ..output import atomic_text
from ..resources import data_dir

PREFIXES = ("@prefix agk: <https://w3id.org/agrikb/ontology#> .\n"
            "@prefix : <https://w3id.org/agrikb/id/> .\n")
PLANTS_PER_ROW = 50
ROW_SPACING, PLANT_SPACING = 1.6, 0.5


def _rel(source: str, target: str, v: np.ndarray) -> str:
    return (f":{source}--{target} a agk:TopographicRelation ; agk:source :{source} ; agk:target :{target} ; "
            f"agk:x {v[0]:.4f} ; agk:y {v[1]:.4f} ; agk:z {v[2]:.4f} .\n")


def _obj(name: str, cls: str, extra: str = "") -> str:
    return f':{name} a agk:{cls} ; agk:name "{name}"{extra} .\n'


def plant(i: int, rng: np.random.Generator) -> Iterator[str]:
    """The Turtle statements of plant number ``i``."""
    p = f"p{i}"
    yield _obj(f"plant-{p}", "Plant", " ; agk:partOf :greenhouse")
    yield _obj(f"stem-{p}", "Stem", f" ; agk:partOf :plant-{p} ; agk:connects :pot-{p}")
    yield _obj(f"pot-{p}", "Pot", " ; agk:connects :ground")
    tomatoes = 0
    n_trusses = int(rng.integers(3, 6))
    for k in range(n_trusses):
        ped, truss = f"peduncle-{p}-{k}", f"truss-{p}-{k}"
        yield _obj(ped, "Peduncle", f" ; agk:attachedTo :stem-{p}")
        yield _obj(truss, "Truss", f" ; agk:attachedTo :{ped}")
        height = 0.6 + 0.45 * k + rng.normal(0, 0.03)
        yield _rel(f"stem-{p}", ped, np.array([rng.normal(0, 0.02), rng.normal(0, 0.02), height]))
        yield _rel(ped, truss, np.array([0.08 + rng.normal(0, 0.01), -0.08 + rng.normal(0, 0.01), -0.04]))
        for t in range(int(rng.integers(1, 3))):
            yield _obj(f"tomato-{p}-{k}-{t}", "Tomato", f" ; agk:partOf :{truss}")
            tomatoes += 1
    for leaf in range(3):
        name = f"leaf-{p}-{leaf}"
        yield _obj(name, "Leaf", f" ; agk:attachedTo :stem-{p}")
        yield _rel(f"stem-{p}", name, np.array([rng.normal(0.1, 0.05), rng.normal(0, 0.05), 0.5 + 0.6 * leaf]))


def write_greenhouse(out: TextIO, plants: int, seed: int = 0, *, progress: bool = True, header: bool = True,
                     first: int = 0) -> None:
    """Write a greenhouse of ``plants`` plants as Turtle to ``out``, numbered from ``first``.

    ``header`` (the default) starts with ``greenhouse-robot.ttl``: the greenhouse, the ground, the
    origin and the robot. Without it only the prefixes are written, for plants added to a world that
    defines ``:greenhouse`` and ``:ground`` itself (the benchmarks add them to the thesis' worlds, and
    to a campaign's row, numbered after its plants).
    """
    rng = np.random.default_rng(seed)
    if header:
        out.write((data_dir("scenarios") / "worlds" / "greenhouse-robot.ttl").read_text(encoding="utf-8"))
    else:
        out.write(PREFIXES)
    for i in tqdm(range(first, first + plants), desc="plants", unit="plant", disable=not progress, file=None):
        out.write("".join(plant(i, rng)))


def generate(path: str | Path, plants: int, seed: int = 0, *, progress: bool = True, header: bool = True,
             first: int = 0) -> Path:
    """Write a greenhouse of ``plants`` plants to ``path`` (Turtle); returns the path. ``header`` and
    ``first``: as :func:`write_greenhouse` has them."""
    if plants < 0:
        raise InputError(f"plants must be 0 or more, got {plants}")
    if seed < 0:
        raise InputError(f"the seed must be 0 or more, got {seed}")
    if first < 0:
        raise InputError(f"the first plant's number must be 0 or more, got {first}")
    path = Path(path)
    with atomic_text(path) as f:  # an interrupted run leaves no truncated file
        write_greenhouse(f, plants, seed, progress=progress, header=header, first=first)
    return path


def positions(plants: int) -> dict[str, tuple[float, float, float]]:
    """Where each plant's stem foot stands (world frame), for a simulator of the generated world."""
    return {f"stem-p{i}": ((i // PLANTS_PER_ROW) * ROW_SPACING + 2.0, (i % PLANTS_PER_ROW) * PLANT_SPACING, 0.0)
            for i in range(plants)}
