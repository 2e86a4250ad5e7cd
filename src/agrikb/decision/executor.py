"""The seam between deciding and doing: what the query machine asks of whatever runs its skills.

The machine never moves anything itself; it hands a skill and its target to an :class:`Executor`
and writes what comes back into the world model. :class:`agrikb.sim.simulation.Simulator` is one
executor (the simulated greenhouse); an adapter to a real robot's skill servers is another.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..skills.library import Skill


@dataclass(frozen=True)
class Outcome:
    """What one skill execution did: whether it succeeded and why not, for a detection the vector
    it measured from the robot to the target and the connections it found, for a failure what
    blocked it."""

    success: bool
    reason: str = ""
    vector: np.ndarray | None = None
    connections: tuple[tuple[str, str], ...] = ()
    blocked_by: str | None = None


class Executor(Protocol):
    """Runs skills for the query machine."""

    def detect(self, skill: Skill, target: str) -> Outcome:
        """Run the detection ``skill`` on ``target`` (an object name)."""
        ...

    def act(self, skill: Skill, target: str, displacement: Sequence[float] | np.ndarray) -> Outcome:
        """Run the action ``skill`` on ``target``; ``displacement`` is the motion the world model
        believes it needs (zero for an action that does not move the robot)."""
        ...
