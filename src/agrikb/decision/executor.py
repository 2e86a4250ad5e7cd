"""The seam between deciding and doing: what the query machine asks of whatever runs its skills.

The machine never moves anything itself; it hands a skill and its target to an :class:`Executor`
and writes what comes back into the world model. :class:`agrikb.sim.simulation.Simulator` is one
executor (the simulated greenhouse); an adapter to a real robot's skill servers is another.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from rdflib import URIRef

from ..skills.library import Skill


@dataclass(frozen=True)
class Outcome:
    """What one skill execution did: whether it succeeded and why not, for a detection the vector
    it measured from the robot to the target (or the qualities it measured of the target) and the
    connections it found, for a failure what blocked it."""

    success: bool
    reason: str = ""
    vector: np.ndarray | None = None
    connections: tuple[tuple[str, str], ...] = ()
    blocked_by: str | None = None
    #: For a detection that measures qualities (``Skill.measures``): each quality and its value.
    qualities: tuple[tuple[URIRef, float], ...] = ()


@dataclass(frozen=True)
class Sighting:
    """One anonymous detection of a scan: the class it reports, the vector from the robot to it
    (world axes, metres) and that vector's covariance (m^2): never a name."""

    cls: URIRef
    vector: np.ndarray
    covariance: np.ndarray


@dataclass(frozen=True)
class ScanOutcome:
    """What one scan saw: whether it ran (and why not), and its detections."""

    success: bool
    reason: str = ""
    sightings: tuple[Sighting, ...] = ()


class Executor(Protocol):
    """Runs skills for the query machine."""

    def detect(self, skill: Skill, target: str) -> Outcome:
        """Run the detection ``skill`` on ``target`` (an object name)."""
        ...

    def scan(self, skill: Skill, target: str, aim: Sequence[float] | np.ndarray) -> ScanOutcome:
        """Run the scan ``skill`` around ``target``, the camera pointed along ``aim`` (where the world
        model believes the target is from the robot): every object of a class the skill scans that
        is in its field of view and not hidden."""
        ...

    def act(self, skill: Skill, target: str, displacement: Sequence[float] | np.ndarray) -> Outcome:
        """Run the action ``skill`` on ``target``; ``displacement`` is the motion the world model
        believes it needs (zero for an action that does not move the robot)."""
        ...


@runtime_checkable
class LearnsNames(Protocol):
    """An executor that keeps track of what it saw: told, after each scan, which object of the
    world model each sighting was taken to be, it acts on those names from then on (a name the
    world model made for a new object included)."""

    def name_sightings(self, names: Sequence[str | None]) -> None:
        """The world model's name for each sighting of the last scan, in the order they were
        reported (None: left ambiguous, no name)."""
        ...
