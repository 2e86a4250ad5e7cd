"""The simulator: the real greenhouse that the world model only believes in.

It alone knows where things truly are and which disturbances the world model has never heard of.
Disturbances are parallelograms ``p0 + s*u + t*v`` (``s, t`` in [0, 1]); a skill fails when the
segment it needs (from the robot to the target, or along the commanded motion) crosses a
disturbance of a kind that blocks it. Detections measure true relative vectors, with optional
seeded Gaussian noise; actions move the robot.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from rdflib import URIRef

from ..decision.executor import Outcome, ScanOutcome, Sighting
from ..errors import IntegrityError, UnknownTermError
from ..kb.namespace import AGK
from ..kb.naming import name_from_iri
from ..kb.relations import as_vector
from ..skills.library import FieldOfView, Skill

EPS = 1e-9


@dataclass(frozen=True, eq=False)
class Disturbance:
    """A flat obstacle of one or more kinds (visual occlusion, spatial occlusion, ...)."""

    name: str
    kinds: frozenset[URIRef]
    p0: np.ndarray
    u: np.ndarray
    v: np.ndarray

    def __post_init__(self) -> None:
        if not self.spans_area(self.u, self.v):
            raise IntegrityError(f"disturbance {self.name!r}: its sides u and v span no area (zero or parallel)")

    @staticmethod
    def spans_area(u: np.ndarray, v: np.ndarray) -> bool:
        """Whether the sides ``u`` and ``v`` make a parallelogram of some area (neither zero nor
        parallel): a degenerate one would be crossed by every segment in its plane, or by none."""
        scale = float(np.linalg.norm(u) * np.linalg.norm(v))
        return scale > EPS and float(np.linalg.norm(np.cross(u, v))) > EPS * scale

    def blocks(self, skill: Skill) -> bool:
        """Whether this disturbance is of a kind that makes ``skill`` fail."""
        return bool(self.kinds & set(skill.blocked_by))

    def crosses(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the segment from ``a`` to ``b`` meets the parallelogram (edges included)."""
        d = b - a
        m = np.column_stack([d, -self.u, -self.v])
        normal = np.cross(self.u, self.v)
        if abs(np.linalg.det(m)) > EPS:
            lam, s, t = np.linalg.solve(m, self.p0 - a)
            return bool(-EPS <= lam <= 1 + EPS and -EPS <= s <= 1 + EPS and -EPS <= t <= 1 + EPS)
        if abs(float(np.dot(normal, a - self.p0))) > EPS * max(1.0, float(np.linalg.norm(normal))):
            return False  # parallel to the plane and off it
        return self._crosses_in_plane(a, b)

    def _crosses_in_plane(self, a: np.ndarray, b: np.ndarray) -> bool:
        basis = np.column_stack([self.u, self.v])

        def coords(p: np.ndarray) -> np.ndarray:
            return np.linalg.lstsq(basis, p - self.p0, rcond=None)[0]

        pa, pb = coords(a), coords(b)
        # Clip the segment pa + lam*(pb - pa) to the unit square (Liang-Barsky).
        lo, hi = 0.0, 1.0
        for k in range(2):
            delta = pb[k] - pa[k]
            if abs(delta) < EPS:
                if pa[k] < -EPS or pa[k] > 1 + EPS:
                    return False
                continue
            t0, t1 = (-pa[k]) / delta, (1 - pa[k]) / delta
            lo, hi = max(lo, min(t0, t1)), min(hi, max(t0, t1))
        return bool(lo <= hi + EPS)


@dataclass(frozen=True, eq=False)
class Move:
    """One commanded motion of the robot as the simulator ran it; ``end`` is where it was headed."""

    skill: str
    target: str
    start: np.ndarray
    end: np.ndarray
    success: bool
    blocked_by: str | None = None


@dataclass
class Simulator:
    """Ground truth: positions (world frame, metres), true connections and disturbances."""

    positions: dict[str, np.ndarray]
    robot: str = "robot"
    disturbances: list[Disturbance] = field(default_factory=list)
    connections: set[frozenset[str]] = field(default_factory=set)
    noise: float = 0.0
    seed: int = 0
    held: set[str] = field(default_factory=set)  # what the robot's gripper holds; it moves with the robot
    #: Draw each detection's noise from its skill's noise model (at the true range) instead of
    #: ``noise``: the model the world model records the covariance of.
    noise_from_models: bool = False
    #: How close (metres, each component) the robot must truly be to an object to be at it: what a
    #: grasp, a shake or a place forgives.
    tolerance: float = 1e-3
    #: Every class of each object (superclasses included): what a scan reports it as.
    classes: dict[str, frozenset[URIRef]] = field(default_factory=dict)
    #: A scan misses an object in view with this probability, and reports this many false
    #: detections on average (Poisson), anywhere in its view (seeded).
    miss_rate: float = 0.0
    false_rate: float = 0.0
    #: How far one motion of the arm goes at most (metres; None: any distance); a motion that
    #: moves the base (``agk:MovesBase``) is not bounded by it.
    reach: float | None = None
    #: The true value of each measured quality of each object (object name -> property -> value):
    #: what a detection that measures qualities reports, with its sigma as noise.
    qualities: dict[str, dict[URIRef, float]] = field(default_factory=dict)
    #: Each scan: the true names of what it reported, in order (None: a false detection). Only the
    #: simulator knows them; the world model never sees this.
    scans: list[list[str | None]] = field(default_factory=list, init=False)
    #: The world model's names for objects it made of a scan's sightings (see
    #: :meth:`name_sightings`): what each truly is, None for a false detection.
    aliases: dict[str, str | None] = field(default_factory=dict, init=False)
    #: Sightings the world model took to be another object it knows: (its name, the true one).
    mistaken: list[tuple[str, str | None]] = field(default_factory=list, init=False)
    moves: list[Move] = field(default_factory=list, init=False)  # every act(), in order
    start: np.ndarray = field(init=False, repr=False)  # where the robot stood before any move

    def __post_init__(self) -> None:
        if self.robot not in self.positions:
            raise UnknownTermError(f"the simulator has no true position for the robot {self.robot!r}")
        self.positions = {k: as_vector(v, f"true position of {k!r}") for k, v in self.positions.items()}
        if not (self.noise >= 0 and np.isfinite(self.noise)):
            raise IntegrityError(f"noise must be a finite non-negative number, got {self.noise!r}")
        if isinstance(self.tolerance, bool) or not (isinstance(self.tolerance, int | float)
                                                    and np.isfinite(self.tolerance) and self.tolerance > 0):
            raise IntegrityError(f"the tolerance must be a finite number more than 0 (metres), got {self.tolerance!r}")
        if not (0 <= self.miss_rate <= 1):
            raise IntegrityError(f"the miss rate must be a probability from 0 to 1, got {self.miss_rate!r}")
        if not (np.isfinite(self.false_rate) and self.false_rate >= 0):
            raise IntegrityError(f"the false detection rate must be a finite number of 0 or more, got "
                                 f"{self.false_rate!r}")
        if self.reach is not None and (isinstance(self.reach, bool) or not isinstance(self.reach, int | float)
                                       or not np.isfinite(self.reach) or self.reach <= 0):
            raise IntegrityError(f"the reach must be a finite number of metres more than 0, got {self.reach!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise IntegrityError(f"the seed must be an integer of 0 or more, got {self.seed!r}")
        self._rng = np.random.default_rng(self.seed)
        self.start = self.positions[self.robot].copy()

    def fork(self) -> Simulator:
        """An independent copy of the true state as it is now (positions, what is held and
        connected; the same disturbances and classes), with no record of moves or scans: to try a
        sequence of skills without changing this one."""
        twin = dataclasses.replace(self, positions=dict(self.positions), held=set(self.held),
                                   connections=set(self.connections))
        twin.start = self.positions[self.robot].copy()
        twin.aliases = dict(self.aliases)
        return twin

    def name_sightings(self, names: Sequence[str | None]) -> None:
        """Learn the world model's names for the last scan's sightings (in the order reported): a
        name the simulator does not know stands, from now on, for what was truly seen (the first
        sighting it was made of); a known name given to something else is kept in
        :attr:`mistaken`."""
        if not self.scans:
            raise IntegrityError("no scan was run: there are no sightings to name")
        seen = self.scans[-1]
        if len(names) != len(seen):
            raise IntegrityError(f"the last scan reported {len(seen)} sightings, not {len(names)}")
        for name, true in zip(names, seen, strict=True):
            if name is None:
                continue
            if name in self.positions:
                if name != true:
                    self.mistaken.append((name, true))
            else:
                self.aliases.setdefault(name, true)

    def true_name(self, name: str) -> str:
        """What ``name`` truly is: itself, or what the world model made it of (a false detection
        keeps its name, and nothing is there)."""
        return self.aliases.get(name) or name

    def route(self) -> list[np.ndarray]:
        """The robot's true positions: where it started, then after each successful move."""
        return [self.start.copy()] + [m.end.copy() for m in self.moves if m.success]

    @classmethod
    def build(cls, positions: Mapping[str, Sequence[float]], *, robot: str = "robot",
              disturbances: Iterable[Disturbance] = (), connections: Iterable[Sequence[str]] = (),
              noise: float = 0.0, seed: int = 0, noise_from_models: bool = False,
              tolerance: float = 1e-3, classes: Mapping[str, Iterable[URIRef]] | None = None,
              miss_rate: float = 0.0, false_rate: float = 0.0,
              qualities: Mapping[str, Mapping[URIRef, float]] | None = None,
              reach: float | None = None) -> Simulator:
        """A simulator from plain data (positions as lists)."""
        pos = {k: np.asarray(v, dtype=float) for k, v in positions.items()}
        conns = {frozenset(c) for c in connections}
        return cls(pos, robot, list(disturbances), conns, noise, seed, noise_from_models=noise_from_models,
                   tolerance=tolerance, classes={k: frozenset(v) for k, v in (classes or {}).items()},
                   miss_rate=miss_rate, false_rate=false_rate,
                   qualities={k: dict(v) for k, v in (qualities or {}).items()}, reach=reach)

    def where(self, name: str) -> np.ndarray:
        """The true position of an object (by a name the world model gave it too)."""
        name = self.true_name(name)
        if name not in self.positions:
            raise UnknownTermError(f"the simulator has no true position for {name!r}")
        return self.positions[name]

    def _blocker(self, skill: Skill, a: np.ndarray, b: np.ndarray) -> Disturbance | None:
        for d in self.disturbances:
            if d.blocks(skill) and d.crosses(a, b):
                return d
        return None

    def _noisy(self, v: np.ndarray, skill: Skill) -> np.ndarray:
        sigma = self.noise
        if self.noise_from_models:
            sigma = skill.noise.sigma(float(np.linalg.norm(v))) if skill.noise is not None else 0.0
        if sigma == 0:
            return v.copy()
        return v + self._rng.normal(0.0, sigma, size=3)

    def at(self, tolerance: float | None = None) -> list[str]:
        """The objects at the robot's true position (within ``tolerance``, by default the
        simulator's, on each component), sorted."""
        tolerance = self.tolerance if tolerance is None else tolerance
        here = self.positions[self.robot]
        return sorted(n for n, p in self.positions.items()
                      if n != self.robot and float(np.max(np.abs(p - here))) <= tolerance)

    def detect(self, skill: Skill, target: str) -> Outcome:
        """Run a detection skill on ``target``: the true robot-target vector, unless blocked.

        A skill that obtains an anchor-target connection (shake) also reports the true connection
        between the object the robot is at and the target. A target that stands for a false
        detection is not found."""
        target = self.true_name(target)
        if target not in self.positions:
            return Outcome(False, f"{skill.name}: nothing is where {target} was seen")
        robot, goal = self.where(self.robot), self.where(target)
        blocker = self._blocker(skill, robot, goal)
        if blocker is not None:
            return Outcome(False, f"{skill.name} of {target} blocked by {blocker.name}", blocked_by=blocker.name)
        if skill.measures:
            truth = self.qualities.get(target, {})
            missing = [m.quality for m in skill.measures if m.quality not in truth]
            if missing:
                return Outcome(False, f"{skill.name}: {target} has no {name_from_iri(missing[0])} to measure")
            return Outcome(True, qualities=tuple(
                (m.quality, truth[m.quality] + (float(self._rng.normal(0.0, m.sigma)) if m.sigma > 0 else 0.0))
                for m in skill.measures))
        connections: list[tuple[str, str]] = []
        if AGK.AnchorTargetConnection in skill.obtains:
            connections = [(here, target) for here in self.at() if frozenset((here, target)) in self.connections]
            if not connections:
                return Outcome(False, f"{skill.name}: the robot is at nothing connected to {target}")
        return Outcome(True, vector=self._noisy(goal - robot, skill), connections=tuple(connections))

    def scan(self, skill: Skill, target: str, aim: Sequence[float] | np.ndarray) -> ScanOutcome:
        """Run a scan around ``target`` with the camera pointed along ``aim``: every object of a
        class the skill scans inside its field of view (from the robot's true position) and not
        hidden by a disturbance that blocks the skill, each missed at the miss rate, plus false
        detections; each reported by class, noisy vector and the skill's noise model."""
        if skill.field_of_view is None or skill.scan is None:
            raise IntegrityError(f"{skill.name} is not a scan skill (it declares no agk:fieldOfView)")
        view, wanted = skill.field_of_view, set(skill.scan.classes)
        axis = as_vector(aim, f"aim of {skill.name} at {target}")
        here = self.where(self.robot)
        seen: list[tuple[str | None, URIRef, np.ndarray]] = []
        for name in sorted(self.positions):
            kinds = self.classes.get(name, frozenset()) & wanted
            offset = self.positions[name] - here
            if name == self.robot or not kinds or not view.sees(axis, offset):
                continue
            if self._blocker(skill, here, self.positions[name]) is not None:
                continue
            if self.miss_rate and self._rng.random() < self.miss_rate:
                continue
            seen.append((name, min(kinds), offset))
        for _ in range(int(self._rng.poisson(self.false_rate)) if self.false_rate else 0):
            seen.append((None, sorted(wanted)[int(self._rng.integers(len(wanted)))], self._in_view(axis, view)))
        order: list[int] = [int(k) for k in self._rng.permutation(len(seen))]  # in no particular order
        self.scans.append([seen[k][0] for k in order])
        sightings = []
        for k in order:
            _, cls, offset = seen[k]
            measured = self._noisy(offset, skill)
            cov = skill.noise.covariance(measured) if skill.noise is not None else np.zeros((3, 3))
            sightings.append(Sighting(cls, measured, cov))
        return ScanOutcome(True, sightings=tuple(sightings))

    def _in_view(self, axis: np.ndarray, view: FieldOfView) -> np.ndarray:
        """A point drawn uniformly from the directions and ranges of the cone (a false detection);
        with no axis (the robot believes itself at the target), from the whole ball of its range."""
        r = view.range * float(self._rng.random()) ** (1 / 3)
        if float(np.linalg.norm(axis)) < 1e-9:
            d = self._rng.normal(size=3)
            return d / np.linalg.norm(d) * r
        u = axis / np.linalg.norm(axis)
        helper = np.array([1.0, 0, 0]) if abs(u[0]) < 0.9 else np.array([0, 1.0, 0])
        e1 = np.cross(u, helper)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(u, e1)
        cos_max = np.cos(np.radians(view.half_angle))
        c = 1 - self._rng.random() * (1 - cos_max)
        phi = self._rng.random() * 2 * np.pi
        d = c * u + np.sqrt(1 - c * c) * (np.cos(phi) * e1 + np.sin(phi) * e2)
        return d * r

    def act(self, skill: Skill, target: str, displacement: Sequence[float] | np.ndarray) -> Outcome:
        """Run an action skill: move the robot (and what it holds) by ``displacement`` unless the
        motion is blocked, then bring about the other effects the skill obtains (hold, detach,
        place), each only if the true state allows it."""
        d = as_vector(displacement, f"displacement of {skill.name} to {target}")
        target = self.true_name(target)
        start = self.where(self.robot)
        blocker = self._blocker(skill, start, start + d)
        length = float(np.linalg.norm(d))
        too_far = self.reach is not None and AGK.MovesBase not in skill.obtains and length > self.reach
        self.moves.append(Move(skill.name, target, start.copy(), start + d, blocker is None and not too_far,
                               blocker.name if blocker is not None else None))
        if blocker is not None:
            return Outcome(False, f"{skill.name} to {target} blocked by {blocker.name}", blocked_by=blocker.name)
        if too_far:
            return Outcome(False, f"{skill.name} to {target}: {length:.3f} m, beyond the arm's reach of "
                                  f"{self.reach:g} m")
        problem = self._effects_refused(skill, target, d)
        if problem:
            return Outcome(False, f"{skill.name} of {target}: {problem}")
        self.positions[self.robot] = start + d
        for h in self.held:
            self.positions[h] = self.positions[h] + d
        self._bring_about(skill, target)
        return Outcome(True, vector=d)

    def _effects_refused(self, skill: Skill, target: str, d: np.ndarray) -> str:
        here = AGK.RobotAtTarget not in skill.obtains and target not in self.at()
        if AGK.HoldsTarget in skill.obtains and here:
            return "the robot is not at it"
        if AGK.HoldsTarget in skill.obtains and self.held - {target}:
            return f"the gripper holds {', '.join(sorted(self.held - {target}))} already"
        if AGK.DetachesTarget in skill.obtains and target not in self.held and AGK.HoldsTarget not in skill.obtains:
            return "the robot does not hold it"
        if AGK.PlacesHeld in skill.obtains and (here or not self.held):
            return "the robot is not at it" if here else "the robot holds nothing"
        if AGK.RobotAtTarget in skill.obtains and any(
                c & self.held and not c <= self.held | {self.robot} for c in self.connections) and np.any(d):
            return "what the robot holds is still attached"
        return ""

    def _bring_about(self, skill: Skill, target: str) -> None:
        if AGK.HoldsTarget in skill.obtains:
            self.held.add(target)
        if AGK.DetachesTarget in skill.obtains:
            self.connections = {c for c in self.connections if target not in c}
        if AGK.PlacesHeld in skill.obtains:
            for h in sorted(self.held):
                self.connections.add(frozenset((h, target)))
                self.positions[h] = self.where(target).copy()
            self.held.clear()
