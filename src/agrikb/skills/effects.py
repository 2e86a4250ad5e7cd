"""What a successful action skill changes in the world model, by the effects its data names.

A skill's ``agk:obtains`` lists kinds of change (``agk:RobotAtTarget``, ``agk:HoldsTarget``,
``agk:DetachesTarget``, ``agk:PlacesHeld``); each kind is written here once, for every skill that
names it, with the execution as provenance. A new skill made of known kinds of change needs no code.
"""

from __future__ import annotations

import math

import numpy as np
from rdflib import URIRef

from ..errors import IntegrityError
from ..kb.namespace import AGK
from ..kb.provenance import Measured
from ..kb.terms import as_literal
from ..kb.world import ASSERTED, WorldModel
from .library import Skill, SkillKind, SkillLibrary


def held_objects(world: WorldModel, robot: str) -> list[str]:
    """What an end effector of the robot holds (is connected to), by name."""
    return [world.name(r.a) for r in world.select("plan_held", {"robot": world.iri(robot)})]


def tool_of(world: WorldModel, library: SkillLibrary, skill: Skill, robot: str) -> str | None:
    """The part of the robot of the class the skill uses as its tool (``agk:usesTool``), if any."""
    cls = library.graph.value(skill.iri, AGK.usesTool)
    if cls is None:
        return None
    rows = list(world.select("sensors", {"robot": world.iri(robot), "class": cls}))
    return str(rows[0].name) if rows else None


def kept_within(world: WorldModel, robot: str) -> float | None:
    """How far from ``robot`` the objects lie that it keeps its own relations to when it moves
    (its ``agk:keepsWithin``, metres; beyond, it keeps them only to what no detection skill applies
    to, which it could not find again); None: all of them."""
    found = world.graph(ASSERTED).value(world.iri(robot), AGK.keepsWithin)
    if found is None:
        return None
    value = float(as_literal(found, f"the agk:keepsWithin of {robot}"))
    if not (math.isfinite(value) and value > 0):
        raise IntegrityError(f"the agk:keepsWithin of {robot} must be a finite number of metres more than 0, "
                             f"got {found!r}")
    return value


def apply(world: WorldModel, library: SkillLibrary, skill: Skill, target: str, robot: str, execution: URIRef,
          displacement: np.ndarray) -> list[str]:
    """Write the effects of ``skill`` on ``target``, run successfully in ``execution``; returns what
    was written, in words. Call inside a transaction."""
    origin = Measured(execution)
    written: list[str] = []
    if AGK.RobotAtTarget in skill.obtains:
        # The motion's own noise: what it adds to every relation it shifts. How well the robot is at
        # the target afterwards: as well as it knew where the target was, plus that noise.
        motion = skill.motion_noise.covariance(displacement) if skill.motion_noise else None
        before = world.relation(robot, target)
        at = before.covariance if before is not None and before.covariance is not None else np.zeros((3, 3))
        at = at + (motion if motion is not None else np.zeros((3, 3)))
        held = held_objects(world, robot)
        within = kept_within(world, robot)
        sought = {c for d in library.skills.values() if d.kind == SkillKind.DETECTION for c in d.applies_to}
        world.shift(robot, displacement, execution=execution, skip=[target, *held], motion=motion,
                    keep_within=within, keep=None if within is None else (  # what no detection could find again
                        lambda n: not world.classes_of(n) & sought))
        for h in held:  # it travels with the gripper
            world.shift(h, displacement, execution=execution, skip=[robot, *held], motion=motion)
        world.set_relation(robot, target, np.zeros(3), origin, covariance=at)
        written.append(f"write topographic relation {robot} - {target}: [0.0, 0.0, 0.0]")
    if AGK.HoldsTarget in skill.obtains:
        tool = tool_of(world, library, skill, robot) or robot
        world.connect(tool, target, origin=origin)
        written.append(f"write connection {tool} - {target} (measured)")
    if AGK.DetachesTarget in skill.obtains:
        parts = set(world.parts(robot))
        for other in world.neighbours(target, "topological"):
            if other != robot and other not in parts:
                world.disconnect(target, other)
                written.append(f"remove connection {target} - {other}")
    if AGK.PlacesHeld in skill.obtains:
        parts = set(world.parts(robot))
        for h in held_objects(world, robot):
            world.connect(h, target, origin=origin)
            written.append(f"write connection {h} - {target} (measured)")
            for holder in world.neighbours(h, "topological"):
                if holder in parts:
                    world.disconnect(holder, h)
                    written.append(f"remove connection {holder} - {h}")
    return written


__all__ = ["apply", "held_objects", "tool_of"]
