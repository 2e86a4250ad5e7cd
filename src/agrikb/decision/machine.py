"""The query machine: the robot decides its next skill from the world model, step by step.

It follows the query steps of the thesis' figure 3.3:

* A: do the current action's preconditions hold?        yes: E   no: B
* B: is there a detection skill for the object of interest whose preconditions hold?  yes: C  no: D
* C: run it, write what it measured (and derive robot-target over a path).  successful: A  failed: D
* D: one hop over topographic relations to an object not passed.  yes: B  no: F
* E: run the action, write where the robot is now.  successful: next action (A) or done  failed: F
* F: one hop over topological relations to an object not passed.  yes: G  no: the task fails
* G: is there a plan starting at that object?  yes: its first action (A)  no: F

Every question is a SPARQL query or a SHACL check on the world model; every answer that changes
belief is written through the world model, with provenance. An :class:`~agrikb.decision.executor.Executor`
(the simulator, or a robot) is asked only to run skills. Each step leaves a :class:`Step` in the trace;
a step limit ends a loop in failure.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any
from urllib.parse import quote

import numpy as np
from rdflib import RDFS, URIRef
from rdflib.collection import Collection

from ..errors import IntegrityError, UnknownTermError
from ..kb import association
from ..kb.namespace import AGK, ID
from ..kb.naming import name_from_iri
from ..kb.provenance import ExecutionOutcome, Measured
from ..kb.relations import as_vector, format_vector
from ..kb.terms import as_iri, optional_iri
from ..kb.world import ASSERTED, Fusion, Observation, WorldModel
from ..skills import effects
from ..skills.library import Skill, SkillKind, SkillLibrary
from . import planning
from .executor import Executor, LearnsNames, ScanOutcome


class Query(StrEnum):
    """The query steps of the machine (thesis figure 3.3)."""

    A = "A"  #: do the current action's preconditions hold?
    B = "B"  #: is there a detection skill for the object of interest whose preconditions hold?
    C = "C"  #: run the detection, write what it measured
    D = "D"  #: one hop over topographic relations to an object not passed
    E = "E"  #: run the action, write its effects
    F = "F"  #: one hop over topological relations to an object not passed
    G = "G"  #: is there a plan starting at that object?


class Conclusion(StrEnum):
    """The answer of a query step: a question's yes or no, a run's successful or failed."""

    YES = "yes"
    NO = "no"
    SUCCESSFUL = "successful"
    FAILED = "failed"


class RunOutcome(StrEnum):
    """How a run of the machine ended."""

    SUCCESS = "success"
    FAILED = "failed"


class Cause(StrEnum):
    """Why a run failed, as a kind (its reason says it in words)."""

    INITIAL_STATE = "initial state"  #: the task's initial state did not hold
    NOT_LOCATED = "not located"  #: an object could not be located, and nothing else was tried
    ACTION_FAILED = "action failed"  #: an action failed, and nothing else was tried
    NO_PLAN = "no plan"  #: no plan (left) reaches the desired state
    INVARIANT = "invariant"  #: an invariant of the task did not hold
    INCOMPLETE = "incomplete"  #: the plan ran through, and the desired state does not hold
    STEP_LIMIT = "step limit"  #: the machine ran out of steps
    #: a quality of the target, as measured, fails a precondition, and no skill changes it (an
    #: unripe truss)
    UNFIT = "unfit"


@dataclass(frozen=True)
class Finished:
    """The machine stopped: how, and why, in words (and, for a failure, its kind)."""

    outcome: RunOutcome
    reason: str
    cause: Cause | None = None


@dataclass
class Step:
    """One query step: which question, what was read or written, and the conclusion."""

    step: int
    query: Query
    conclusion: Conclusion
    text: str = ""
    skill: str | None = None
    plan: str | None = None
    object: str | None = None
    relation: tuple[str, str] | None = None
    vector: list[float] | None = None
    covariance: list[list[float]] | None = None  # of the value written, world axes, m^2
    derived: dict[str, Any] | None = None
    fusion: dict[str, Any] | None = None  # what became of a measurement against the belief
    scan: dict[str, Any] | None = None  # a scan's detections: how many, the objects created, ...
    measured: dict[str, float] | None = None  # the qualities a detection measured, by property name
    reasons: list[str] = field(default_factory=list)
    facts: list[URIRef] = field(default_factory=list)  # the relation values and failures it used
    link: dict[str, Any] | None = None  # what waited for a shared store's server (Store.link_report)

    def to_json(self) -> dict[str, Any]:
        """The step as the JSON trace contract has it (docs/cli.md, "scenarios run --json"): keys only where
        they apply."""
        out: dict[str, Any] = {"step": self.step, "query": self.query, "conclusion": self.conclusion}
        for key in ("skill", "plan", "object"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        if self.relation is not None:
            out["relation"] = list(self.relation)
        if self.vector is not None:
            out["vector"] = self.vector
        if self.covariance is not None:
            out["covariance"] = self.covariance
        if self.derived is not None:
            out["derived"] = self.derived
        if self.fusion is not None:
            out["fusion"] = self.fusion
        if self.scan is not None:
            out["scan"] = self.scan
        if self.measured is not None:
            out["measured"] = self.measured
        if self.reasons:
            out["reasons"] = self.reasons
        if self.facts:
            out["facts"] = [str(f) for f in self.facts]
        if self.link is not None:
            out["link"] = self.link
        if self.text:
            out["text"] = self.text
        return out

    def headline(self) -> str:
        """The conclusion as the thesis' tables write it: ``Yes: look``."""
        yes = self.conclusion == Conclusion.YES
        value = self.skill if self.query in (Query.B, Query.C) and yes else None
        value = self.plan if self.query == Query.G and self.plan else value
        value = self.object if self.query in (Query.D, Query.F) and self.object and yes else value
        word = self.conclusion.capitalize()
        return f"{word}: {value}" if value and yes else word


@dataclass(frozen=True)
class Action:
    """One step of a plan: an action skill on a target."""

    skill: Skill
    target: str


@dataclass(frozen=True)
class Plan:
    """A named, ordered list of actions; it starts at its first action's target."""

    iri: URIRef
    name: str
    actions: tuple[Action, ...]

    @property
    def start(self) -> str:
        return self.actions[0].target


@dataclass(frozen=True)
class Task:
    """What to achieve: a desired state of the task object (and the plan to try first)."""

    iri: URIRef
    name: str
    object: str
    desired: URIRef | None
    initial: URIRef | None
    plan: URIRef | None


@dataclass
class Run:
    """The outcome of a run and its trace."""

    outcome: RunOutcome
    reason: str
    steps: list[Step]
    cause: Cause | None = None  #: the kind of failure (None for a success)


def _vec(v: np.ndarray | None) -> list[float] | None:
    return None if v is None else [round(float(c), 9) + 0.0 for c in v]


def _cov(m: np.ndarray | None) -> list[list[float]] | None:
    return None if m is None else [[round(float(c), 12) + 0.0 for c in row] for row in m]


def _fusion_text(seen: Observation) -> str:
    if seen.fusion == Fusion.FUSED:
        assert seen.relation.vector is not None and seen.distance2 is not None
        return (f"; fused with the belief (squared Mahalanobis distance {seen.distance2:.3g}): "
                f"{format_vector(seen.relation.vector)} (derived)")
    if seen.fusion == Fusion.CONFLICT:
        assert seen.distance2 is not None
        kept = "the measurement kept" if seen.kept_estimate else "the belief kept"
        return f"; conflict with the belief (squared Mahalanobis distance {seen.distance2:.3g}): {kept}"
    return ""


def _fusion_json(seen: Observation) -> dict[str, Any] | None:
    if seen.fusion == Fusion.NEW:
        return None
    out: dict[str, Any] = {"result": str(seen.fusion), "distance2": round(float(seen.distance2 or 0.0), 9)}
    if seen.fusion == Fusion.FUSED:
        out |= {"vector": _vec(seen.relation.vector), "covariance": _cov(seen.relation.covariance)}
    else:
        out["kept"] = "measurement" if seen.kept_estimate else "belief"
    return out


class QueryMachine:
    """Decides and runs skills for one task on one world model, with one simulated greenhouse."""

    def __init__(self, world: WorldModel, library: SkillLibrary, executor: Executor, task: str | None = None,
                 *, robot: str = "robot", max_steps: int = 100, tick: Callable[[], None] | None = None,
                 planner: bool = False, engine: str = planning.ENGINE, alternatives: bool = True,
                 domain: planning.Domain | None = None) -> None:
        if max_steps < 1:
            raise IntegrityError(f"max_steps must be at least 1, got {max_steps}")
        self.world, self.library, self.executor = world, library, executor
        self.robot = robot
        self.world.iri(robot)
        self.max_steps = max_steps
        self._tick = tick or (lambda: None)
        #: Called with each step as it is recorded (a live trace, a progress display).
        self.observers: list[Callable[[Step], None]] = []
        library.attach(world)
        self.task = self._task(task)
        for row in world.select("plans", {"task": self.task.iri}):  # each must name known skills and objects
            self.load_plan(as_iri(row.plan, "a plan"))
        self.steps: list[Step] = []
        # The machine's state: the plan, its current action, the object of interest, the objects passed.
        self.plan: Plan | None = None
        self.index = 0
        self.interest = ""
        self.passed: list[str] = []
        self._action_key: tuple[URIRef, int] | None = None
        self.tried: set[tuple[str, str]] = set()  # detections tried since the robot last moved
        self.failed_plans: set[URIRef] = set()  # plans that failed since the robot last moved
        self.f_from = ""
        self.f_passed: list[str] = []
        self.f_found: list[str] = []
        self._detection: Skill | None = None
        self._sighted: list[str | None] | None = None  # the last scan's names, for the executor
        # Planner mode: plans come from the planner, failures are recorded, and a failure replans.
        self.planner, self.engine = planner, engine
        #: Whether a failure leads on to the alternatives (a related object, a connected object, a
        #: new plan); without, the run fails at the first one, as a fixed sequence of skills would.
        self.alternatives = alternatives
        if planner and not alternatives:
            raise IntegrityError("planner mode replans after every failure: it cannot run without alternatives")
        self.domain = (domain or planning.Domain(library)) if planner else None
        self.proposals: list[planning.Proposal] = []
        #: Planner mode: the first plan, if the caller already asked the planner for it on the world
        #: model as it is (see :meth:`propose`); otherwise the first query step G asks.
        self.first_proposal: planning.Proposal | None = None
        self._learned = True  # something was recorded since the last plan

    # ----------------------------------------------------------------- data

    def _task(self, label: str | None) -> Task:
        rows = list(self.world.select("tasks"))
        if label is not None:
            iri = URIRef(label) if ":" in label and not re.search(r'[\s<>"{}|\\^`]', label) else None  # a task IRI
            rows = [r for r in rows if str(r.label) == label or (iri is not None and r.task == iri)]
        if not rows:
            known = ", ".join(str(r.label) for r in self.world.select("tasks")) or "none"
            raise UnknownTermError(f"unknown task {label!r}; tasks in the world model: {known}")
        r = rows[0]
        return Task(as_iri(r.task, "a task"), str(r.label), self.world.name(r.object),
                    optional_iri(r.desired, "a task's desired state"),
                    optional_iri(r.initial, "a task's initial state"), optional_iri(r.plan, "a task's initial plan"))

    def load_plan(self, iri: URIRef) -> Plan:
        """A plan of the world model, with its actions in order."""
        g = self.world.graph(ASSERTED)
        label = g.value(iri, RDFS.label)
        head = g.value(iri, AGK.actions)
        if label is None or head is None:
            raise UnknownTermError(f"unknown plan {iri} (a plan needs an rdfs:label and agk:actions)")
        actions = []
        for node in Collection(g, head):
            skill = self.library.skill(as_iri(g.value(node, AGK.skill), f"plan {label}: the agk:skill of an action"))
            target = g.value(node, AGK.actionTarget)
            if skill.kind != SkillKind.ACTION:
                raise IntegrityError(f"plan {label}: {skill.name} is a detection skill, not an action")
            if target is None:
                raise IntegrityError(f"plan {label}: an action has no agk:actionTarget")
            actions.append(Action(skill, self.world.name(target)))
        if not actions:
            raise IntegrityError(f"plan {label} has no actions")
        return Plan(iri, str(label), tuple(actions))

    @property
    def _running(self) -> Plan:
        """The plan being run (there is one from query step A on)."""
        assert self.plan is not None
        return self.plan

    @property
    def action(self) -> Action:
        return self._running.actions[self.index]

    def _record(self, query: Query, conclusion: Conclusion, **fields: Any) -> Step:
        step = Step(len(self.steps) + 1, query, conclusion, **fields)
        step.link = self.world.store.link_report()
        self.steps.append(step)
        self._tick()
        for observe in self.observers:
            observe(step)
        return step

    def _instruments(self, skill: Skill) -> list[str]:
        if skill.sensor is None:
            return []
        rows = self.world.select("sensors", {"robot": self.world.iri(self.robot), "class": skill.sensor})
        return [str(r.name) for r in rows]

    # ----------------------------------------------------------------- the run

    def initial_failures(self) -> list[str]:
        """What of the task's initial state does not hold (nothing: it may start)."""
        t = self.task
        if t.initial is None:
            return []
        return list(self.library.check_shape(self.world, t.initial, t.object).failures)

    def run(self) -> Run:
        """Run the machine until the task is done, fails, or the step limit is reached."""
        t = self.task
        failures = self.initial_failures()
        if failures:
            return Run(RunOutcome.FAILED, f"the task's initial state does not hold: {'; '.join(failures)}",
                       [], Cause.INITIAL_STATE)
        state: Query | Finished = Query.A
        if self.planner:
            state = Query.G
            broken = self._broken_invariants()
            if broken:
                return Run(RunOutcome.FAILED, f"the task's invariant does not hold at the start: {broken}", [],
                           Cause.INVARIANT)
        else:
            plan_iri = t.plan
            if plan_iri is None:
                rows = list(self.world.select("plans_from", {"object": self.world.iri(t.object), "task": t.iri}))
                if not rows:
                    return Run(RunOutcome.FAILED, f"no plan starts at {t.object} and the task names none", [],
                               Cause.NO_PLAN)
                plan_iri = as_iri(rows[0].plan, "a plan")
            self.plan = self.load_plan(plan_iri)
            self.index = 0
        steps: dict[Query, Callable[[], Query | Finished]] = {
            Query.A: self.a_preconditions, Query.B: self.b_detection, Query.C: self.c_detect,
            Query.D: self.d_related_object, Query.E: self.e_act, Query.F: self.f_connected_object,
            Query.G: self.g_plan,
        }
        while isinstance(state, Query):
            if len(self.steps) >= self.max_steps:
                return Run(RunOutcome.FAILED, f"step limit of {self.max_steps} reached", self.steps, Cause.STEP_LIMIT)
            self.world.refresh()  # on a shared store: what other robots wrote; one view per step
            state = steps[state]()
        return Run(state.outcome, state.reason, self.steps, state.cause)

    # ----------------------------------------------------------------- query steps

    def a_preconditions(self) -> Query | Finished:
        """A: do the current action's preconditions hold on its target?"""
        act = self.action
        key = (self._running.iri, self.index)
        if key != self._action_key:
            self._action_key = key
            self.passed = []
        rel = self.world.relation(self.robot, act.target)
        report = self.library.check(self.world, act.skill, act.target)
        reading = f"read topographic relation {self.robot} - {act.target}"
        if rel is not None and rel.vector is not None:
            reading += f": {format_vector(rel.vector)}"
        facts = [rel.value] if rel is not None and rel.value is not None else []
        if report:
            self._record(Query.A, Conclusion.YES, skill=act.skill.name, object=act.target,
                         relation=(self.robot, act.target), vector=_vec(rel.vector) if rel else None,
                         text=f"{reading}; preconditions of {act.skill.name} hold", facts=facts)
            return Query.E
        self._record(Query.A, Conclusion.NO, skill=act.skill.name, object=act.target, relation=(self.robot, act.target),
                     vector=_vec(rel.vector) if rel else None, reasons=list(report.failures),
                     text=f"{reading}; {'; '.join(report.failures)}", facts=facts)
        unfit = self._unfit(act)
        if unfit:
            return Finished(RunOutcome.FAILED, f"{act.skill.name} {act.target}: {'; '.join(unfit)} (as measured; no "
                                               "skill changes it)", Cause.UNFIT)
        self.interest = act.target
        if act.target not in self.passed:
            self.passed.append(act.target)
        return Query.B

    def _unfit(self, act: Action) -> list[str]:
        """The failures of the conditions of ``act``'s precondition on qualities of its target
        that were measured: no detection can make them hold, and no skill changes a quality. A
        condition on a quality is a node shape of its own that the precondition names (as
        ``cond:Ripe``); one stated on the precondition itself is checked with the rest of it."""
        out: list[str] = []
        for prop, shapes in self.library.condition_properties(act.skill.precondition).items():
            if prop not in self.library.measured_qualities or self.world.quality(act.target, prop) is None:
                continue
            for shape in shapes:
                if shape != act.skill.precondition:
                    out += self.library.check_shape(self.world, shape, act.target).failures
        return out

    def _measuring(self) -> list[Skill]:
        """Detection skills that measure a quality the current action's precondition reads of the
        object of interest (its target), which has no value of it yet, and that the robot can run."""
        act = self.action
        if self.interest != act.target:
            return []
        wanted = {p for p in self.library.condition_properties(act.skill.precondition)
                  if p in self.library.measured_qualities and self.world.quality(act.target, p) is None}
        out = []
        for skill in sorted(self.library.skills.values(), key=lambda s: s.name):
            if (skill.name, self.interest) in self.tried or not {m.quality for m in skill.measures} & wanted:
                continue
            if not any(self.world.is_a(self.interest, c) for c in skill.applies_to):
                continue
            if skill.sensor is not None and not self._instruments(skill):
                continue
            out.append(skill)
        return out

    def b_detection(self) -> Query | Finished:
        """B: a detection skill that obtains robot-interest (or measures the quality of the
        interest that the action's precondition reads) and whose preconditions hold?"""
        reasons: list[str] = []
        tried = [s.iri for s in self.library.skills.values() if (s.name, self.interest) in self.tried]
        rows = self.world.select("detection_skills", {"object": self.world.iri(self.interest),
                                                     "robot": self.world.iri(self.robot)},
                                 values={"excluded": tried})
        for skill in [*self._measuring(), *(self.library.skill(row.skill) for row in rows)]:
            report = self.library.check(self.world, skill, self.interest)
            if report:
                self._record(Query.B, Conclusion.YES, skill=skill.name, object=self.interest,
                             text=f"detection skill for {self.interest}: {skill.name}")
                self._detection = skill
                return Query.C
            reasons += [f"{skill.name}: {f}" for f in report.failures]
        if not reasons:
            reasons = [f"no untried detection skill for {self.interest} that the robot can run"]
        self._record(Query.B, Conclusion.NO, object=self.interest, reasons=reasons,
                     text=f"detection skill for {self.interest}: none ({'; '.join(reasons)})")
        return Query.D

    def c_detect(self) -> Query | Finished:
        """C: run the detection; write its result and, if needed, derive robot-target."""
        skill, obj, target = self._detection, self.interest, self.action.target
        assert skill is not None
        self.tried.add((skill.name, obj))
        if skill.measures or skill.scan is not None:
            done = self._measure(skill, obj) if skill.measures else self._scan(skill, obj, target)
            names, self._sighted = self._sighted, None
            if names is not None and isinstance(self.executor, LearnsNames):  # once what it wrote is committed
                self.executor.name_sightings(names)
            return done
        outcome = self.executor.detect(skill, obj)
        with self.world.transaction():
            execution, facts = self._executed(skill, obj, outcome.success)
            if not outcome.success:
                self._record(Query.C, Conclusion.FAILED, skill=skill.name, object=obj, relation=(self.robot, obj),
                             reasons=[outcome.reason], facts=facts,
                             text=f"write topographic relation {self.robot} - {obj}: {outcome.reason}")
                return Query.D
            measured = as_vector(outcome.vector, f"vector of {self.robot!r} -> {obj!r}")
            noise = skill.noise.covariance(measured) if skill.noise else None
            seen = self.world.observe(self.robot, obj, measured, Measured(execution), covariance=noise)
            for a, b in outcome.connections:
                self.world.connect(a, b, origin=Measured(execution))
            text = f"write topographic relation {self.robot} - {obj}: {format_vector(measured)} (measured)"
            text += _fusion_text(seen)
            current = seen.relation.value
            facts = [seen.estimate, *([current] if current is not None and current != seen.estimate else [])]
            fusion = _fusion_json(seen)
            derived, said = self._derive_target(obj, target, execution, facts)
            text += said
            self._record(Query.C, Conclusion.SUCCESSFUL, skill=skill.name, object=obj, relation=(self.robot, obj),
                         vector=_vec(measured), covariance=_cov(self.world.covariance_of(seen.estimate)),
                         derived=derived, fusion=fusion, text=text, facts=facts)
        return Query.A

    def _executed(self, skill: Skill, obj: str, success: bool) -> tuple[URIRef, list[URIRef]]:
        """Record a detection's execution on ``obj`` (in the caller's transaction): its IRI and, for
        a failure in planner mode, the recorded failure (the facts its step cites)."""
        execution = self.world.record_execution(skill.iri, obj, self.robot, instruments=self._instruments(skill),
                                                outcome=ExecutionOutcome.of(success))
        return execution, [self._remember_failure(skill, obj, execution)] if self.planner and not success else []

    def _measure(self, skill: Skill, obj: str) -> Query:
        """C for a detection that measures qualities: write each value with its provenance. One
        that scans as well (the same image) takes its detections in too, as a scan does."""
        outcome = self.executor.detect(skill, obj)
        with self.world.transaction():
            execution, facts = self._executed(skill, obj, outcome.success)
            if not outcome.success:
                self._record(Query.C, Conclusion.FAILED, skill=skill.name, object=obj, reasons=[outcome.reason],
                             facts=facts, text=f"measure {obj}: {outcome.reason}")
                return Query.D
            sigma = {m.quality: m.sigma for m in skill.measures}
            values = [self.world.record_quality(obj, prop, value, Measured(execution), sigma=sigma.get(prop))
                      for prop, value in outcome.qualities]
            said = ", ".join(f"{name_from_iri(p)} {v:.3g}" for p, v in outcome.qualities)
            text = f"write the measured {said} of {obj} (measured)"
            scan_json = None
            belief = association.robot_belief(self.world, self.robot, obj) if skill.scan is not None else None
            if belief is not None:
                image = self.executor.scan(skill, obj, belief[0])
                if image.success:
                    report, scan_json = self._absorb(skill, obj, image, execution)
                    text += f"; in the same image: {report.summary()}"
                    values += [d.observation.relation.value for d in report.detections
                               if d.observation is not None and d.observation.relation.value is not None]
            self._record(Query.C, Conclusion.SUCCESSFUL, skill=skill.name, object=obj, facts=values,
                         measured={name_from_iri(p): round(float(v), 9) for p, v in outcome.qualities},
                         text=text, scan=scan_json)
        return Query.A

    def _absorb(self, skill: Skill, obj: str, outcome: ScanOutcome,
                execution: URIRef) -> tuple[association.ScanReport, dict[str, Any]]:
        """Take a scan's sightings into the world model (in the caller's transaction), keeping what
        each was taken to be for the executor, if it keeps track, once committed; the report and its
        JSON."""
        assert skill.scan is not None
        report = association.absorb_scan(
            self.world, self.robot, obj, [association.Detection(s.cls, s.vector, s.covariance)
                                          for s in outcome.sightings], execution, skill.scan)
        self._sighted = [d.name for d in report.detections]
        return report, {"detections": len(report.detections), "created": list(report.created),
                        "ambiguous": sum(1 for d in report.detections if d.kind == association.Kind.AMBIGUOUS),
                        "resolved": [name for _, name in report.resolved]}

    def _derive_known(self, obj: str) -> Query:
        """C without a detection: the robot locates ``obj`` already, and ``obj`` is related to what
        the action needs, so the robot-target relation follows from what is known: derive it."""
        target = self.action.target
        with self.world.transaction():
            facts: list[URIRef] = []
            derived, said = self._derive_target(obj, target, None, facts)
        self._record(Query.C, Conclusion.SUCCESSFUL, object=obj, relation=(self.robot, obj), derived=derived,
                     facts=facts, text=f"the robot locates {obj} already{said}")
        return Query.A

    def _derive_target(self, obj: str, target: str, execution: URIRef | None,
                       facts: list[URIRef]) -> tuple[dict[str, Any] | None, str]:
        """After ``obj`` was located for the action on ``target``: if the robot-target relation is
        still unknown, derive it (adding its value to ``facts``); the JSON and the words for it."""
        if obj == target or self.world.relation(self.robot, target) is not None:
            return None, ""
        d = self.world.derive(self.robot, target, execution=execution)
        assert d.vector is not None
        if d.value is not None:
            facts.append(d.value)
        return ({"relation": [self.robot, target], "vector": _vec(d.vector), "covariance": _cov(d.covariance)},
                f"; derive {self.robot} - {target}: {format_vector(d.vector)} (derived)")

    def _scan(self, skill: Skill, obj: str, target: str) -> Query | Finished:
        """C for a scan: point the camera where ``obj`` is believed to be, take every detection in,
        associated jointly with what is known nearby (see :mod:`agrikb.kb.association`);
        successful if one of them was ``obj``."""
        assert skill.scan is not None
        belief = association.robot_belief(self.world, self.robot, obj)
        if belief is None:
            self._record(Query.C, Conclusion.FAILED, skill=skill.name, object=obj, relation=(self.robot, obj),
                         reasons=[f"{skill.name}: where {obj} is is not known, so there is nowhere to point"],
                         text=f"scan around {obj}: where it is is not known")
            return Query.D
        outcome = self.executor.scan(skill, obj, belief[0])
        with self.world.transaction():
            execution = self.world.record_execution(
                skill.iri, obj, self.robot, instruments=self._instruments(skill),
                outcome=ExecutionOutcome.of(outcome.success))
            if not outcome.success:
                self._record(Query.C, Conclusion.FAILED, skill=skill.name, object=obj, relation=(self.robot, obj),
                             reasons=[outcome.reason], text=f"scan around {obj}: {outcome.reason}")
                return Query.D
            report, scan_json = self._absorb(skill, obj, outcome, execution)
            found = report.of(obj)
            text = f"scan around {obj}: {report.summary()}"
            facts = [d.observation.relation.value for d in report.detections
                     if d.observation is not None and d.observation.relation.value is not None]
            if found is None or found.observation is None:
                why = f"{obj} was not among them, or not told apart from another"
                self._record(Query.C, Conclusion.FAILED, skill=skill.name, object=obj, relation=(self.robot, obj),
                             reasons=[why], text=f"{text}; {why}", derived=None, facts=facts, scan=scan_json)
                return Query.D
            seen = found.observation
            derived, said = self._derive_target(obj, target, execution, facts)
            text += said
            self._record(Query.C, Conclusion.SUCCESSFUL, skill=skill.name, object=obj, relation=(self.robot, obj),
                         vector=_vec(found.vector), covariance=_cov(found.covariance), derived=derived,
                         fusion=_fusion_json(seen), text=text + _fusion_text(seen), facts=facts, scan=scan_json)
        return Query.A

    def d_related_object(self) -> Query | Finished:
        """D: one hop over topographic relations to an object not passed."""
        if not self.alternatives:
            return Finished(RunOutcome.FAILED, f"{self.interest} is not located, and the fixed sequence has no "
                                               "alternative", Cause.NOT_LOCATED)
        found = self.world.first_neighbour(self.interest, "topographic", excluding=[*self.passed, self.robot])
        if found is not None:
            here, self.interest = self.interest, found
            self.passed.append(self.interest)
            hop = self.world.relation(here, self.interest)
            self._record(Query.D, Conclusion.YES, object=self.interest, relation=(here, self.interest),
                         text=f"read topographic relation {here} - {self.interest}",
                         facts=[hop.value] if hop is not None and hop.value is not None else [])
            if self.world.relation(self.robot, self.interest) is not None:
                return self._derive_known(self.interest)
            return Query.B
        self._record(Query.D, Conclusion.NO, object=self.interest,
                     text=f"read topographic relations of {self.interest}: none to an object not passed")
        self.failed_plans.add(self._running.iri)
        if self.planner:
            return Query.G
        self._start_f()
        return Query.F

    def e_act(self) -> Query | Finished:
        """E: run the action; on success write its effects (for a motion: the robot is at its
        target and its relations shift)."""
        act = self.action
        rel = self.world.relation(self.robot, act.target)
        moved = AGK.RobotAtTarget in act.skill.obtains
        displacement: np.ndarray = np.zeros(3)
        if moved:
            assert rel is not None and rel.vector is not None
            displacement = rel.vector
        used = [rel.value] if rel is not None and rel.value is not None else []
        outcome = self.executor.act(act.skill, act.target, displacement)
        with self.world.transaction():
            execution = self.world.record_execution(
                act.skill.iri, act.target, self.robot, instruments=self._instruments(act.skill),
                outcome=ExecutionOutcome.of(outcome.success))
            if not outcome.success:
                facts = [*used, self._remember_failure(act.skill, act.target, execution)] if self.planner else used
                self._record(Query.E, Conclusion.FAILED, skill=act.skill.name, object=act.target,
                             relation=(self.robot, act.target), reasons=[outcome.reason], facts=facts,
                             text=f"write topographic relation {self.robot} - {act.target}: {outcome.reason}")
                self.failed_plans.add(self._running.iri)
                if self.planner:
                    return Query.G
                if not self.alternatives:
                    return Finished(RunOutcome.FAILED, f"{act.skill.name} {act.target} failed ({outcome.reason}), "
                                                       "and the fixed sequence has no alternative",
                                    Cause.ACTION_FAILED)
                self._start_f()
                return Query.F
            written = effects.apply(self.world, self.library, act.skill, act.target, self.robot, execution,
                                    displacement)
        after = self.world.relation(self.robot, act.target)
        self._record(Query.E, Conclusion.SUCCESSFUL, skill=act.skill.name, object=act.target,
                     relation=(self.robot, act.target),
                     vector=[0.0, 0.0, 0.0] if moved else (_vec(after.vector) if after else None),
                     covariance=_cov(after.covariance) if moved and after is not None else None,
                     text="; ".join(written) or f"ran {act.skill.name} on {act.target}",
                     facts=used + ([after.value] if moved and after is not None and after.value else []))
        if moved:
            self.tried.clear()
            self.failed_plans.clear()
        broken = self._broken_invariants()
        if broken:
            return Finished(RunOutcome.FAILED,
                            f"the task's invariant no longer holds after {act.skill.name} {act.target}: {broken}",
                            Cause.INVARIANT)
        self.index += 1
        if self.index < len(self._running.actions):
            return Query.A
        return self._finish()

    def _broken_invariants(self) -> str:
        if not self.planner:
            return ""
        bad: list[str] = []
        for g in sorted({(g.shape, g.focus) for g in self.goals() if g.invariant}):
            report = self.library.check_shape(self.world, *g)
            if not report:
                bad.extend(report.failures)
        return "; ".join(bad)

    def _finish(self) -> Finished:
        t = self.task
        if t.desired is None:
            return Finished(RunOutcome.SUCCESS, f"plan {self._running.name} completed")
        report = self.library.check_shape(self.world, t.desired, t.object)
        if report:
            return Finished(RunOutcome.SUCCESS, f"{t.name}: the desired state holds")
        return Finished(RunOutcome.FAILED, f"plan {self._running.name} completed but {'; '.join(report.failures)}",
                        Cause.INCOMPLETE)

    def _start_f(self) -> None:
        self.f_from = self._running.start
        self.f_passed = [self.f_from]
        self.f_found = []

    def f_connected_object(self) -> Query | Finished:
        """F: one hop over topological relations (from the last object found, backing up to earlier
        ones and finally to where the failed plan started) to an object not passed."""
        for here in [*reversed(self.f_found), self.f_from]:
            found = self.world.first_neighbour(here, "topological", excluding=[*self.f_passed, self.robot])
            if found is not None:
                self.f_found.append(found)
                self.f_passed.append(found)
                link = self.world.relation(here, found, "topological")
                self._record(Query.F, Conclusion.YES, object=found, relation=(here, found),
                             text=f"read topological relation {here} - {found}",
                             facts=[link.value] if link is not None and link.value is not None else [])
                return Query.G
        self._record(Query.F, Conclusion.NO, object=self.f_from,
                     text=f"read topological relations around {self.f_from}: no object left to try")
        failed = ", ".join(sorted(self._plan_name(p) for p in self.failed_plans))
        return Finished(RunOutcome.FAILED, f"no other plan starts at an object connected to {self.f_from} "
                                           f"(plans that failed: {failed}); the task needs replanning", Cause.NO_PLAN)

    def _plan_name(self, iri: URIRef) -> str:
        return str(self.world.graph(ASSERTED).value(iri, RDFS.label) or iri)

    def g_plan(self) -> Query | Finished:
        """G: is there a plan starting at the object F found? In planner mode: is there a plan, from
        the planner, from the world model as it is now?"""
        if self.planner:
            return self._replan()
        obj = self.f_found[-1]
        rows = list(self.world.select("plans_from", {"object": self.world.iri(obj), "task": self.task.iri},
                                      values={"excluded": sorted(self.failed_plans)}))
        if rows:
            self.plan = self.load_plan(as_iri(rows[0].plan, "a plan"))
            self.index = 0
            self._record(Query.G, Conclusion.YES, plan=self.plan.name, object=obj,
                         text=f"plan starting at {obj}: {self.plan.name}")
            return Query.A
        self._record(Query.G, Conclusion.NO, object=obj, text=f"plan starting at {obj}: none")
        return Query.F

    # ----------------------------------------------------------------- planner mode

    def goals(self) -> list[planning.Goal]:
        """The task's conditions as planning goals (its desired state and the invariants it keeps)."""
        t = self.task
        assert self.domain is not None
        return planning.task_goals(self.world, self.library, self.domain, t.iri, t.object, t.desired)

    def _remember_failure(self, skill: Skill, target: str, execution: URIRef) -> URIRef:
        self._learned = True
        return planning.record_failure(self.world, skill, target, self.robot, execution)

    def propose(self) -> planning.Proposal:
        """Planner mode: a plan for the task from the world model as it is now (nothing recorded)."""
        return planning.plan(self.world, self.library, self.goals(), self.robot, self.engine, self.domain)

    def _replan(self) -> Query | Finished:
        """G in planner mode: plan again from the world model, recorded failures included."""
        first = not self.proposals
        if not first and not self._learned:
            self._record(Query.G, Conclusion.NO, text="no plan: nothing was learned since the last plan failed",
                         reasons=["the planner would propose the plan that just failed"])
            return Finished(RunOutcome.FAILED,
                            f"plan {self._running.name} failed and nothing new was recorded to plan around",
                            Cause.NO_PLAN)
        proposal = self.first_proposal if first and self.first_proposal is not None else self.propose()
        self.proposals.append(proposal)
        self._learned = False
        if not proposal.solved:
            unreachable = "; ".join(g.label for g in proposal.unreachable) or "the conditions together"
            self._record(Query.G, Conclusion.NO, reasons=proposal.reasons, facts=proposal.facts,
                         text=f"plan from the planner: none; cannot reach {unreachable}")
            return Finished(RunOutcome.FAILED, f"{self.task.name}: no plan reaches {unreachable}", Cause.NO_PLAN)
        n = len(self.proposals)
        actions = tuple(Action(s.skill, s.target) for s in proposal.actions)
        self.plan = Plan(ID[f"plan/{quote(self.task.name, safe='')}/{n}"], proposal.name, actions)
        self.index = 0
        self._action_key = None
        verb = "plan" if first else "plan again"
        self._record(Query.G, Conclusion.YES, plan=proposal.name, reasons=proposal.reasons, facts=proposal.facts,
                     text=f"{verb} with {proposal.engine}: {', '.join(str(s) for s in proposal.steps) or 'nothing'}"
                          f" (cost {proposal.cost})")
        if not actions:
            return self._finish()
        return Query.A
