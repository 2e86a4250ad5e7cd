"""Plans composed by a planner from data: the world model's abstract state, the skills' own
conditions and the task, compiled into a unified-planning problem and solved by Fast Downward.

* The abstract state: the predicates of ``shapes/planning.ttl``, each filled by a packaged SPARQL
  query on the world model (which relations the robot knows, where it is, what is connected, which
  skill failed where).
* The skills: every skill of the library becomes an action with parameters ``?target`` and
  ``?from`` (where the robot is). Its precondition is the rule every skill obeys
  (``plan:AnySkill``) and the planning meaning of the condition shapes in its SHACL precondition;
  its effects are the meaning of the shapes in its postcondition; its cost is ``plan:cost``.
* The task: its desired state and its invariants (shapes on a focus object), as goals; an invariant
  is also demanded before every action, so that it holds in every state of the plan.

The plan maps back onto skills and targets. Detections in it say how the planner expects a
precondition to be obtained; the query machine still decides those itself (its steps B, C, D), and
still checks every action's preconditions with SHACL on the live world model before running it.

Engine: Fast Downward, optimal configuration (A* with LM-cut), through up-fast-downward: the
skills' costs decide between plans of equal length, which pyperplan (plan length only, positive
STRIPS) cannot; docs/design.md gives the measurements.
"""

from __future__ import annotations

import contextlib
import functools
import math
import re
import tempfile
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from rdflib import RDF, RDFS, Graph, Namespace, URIRef
from rdflib.collection import Collection
from rdflib.namespace import SH
from rdflib.term import Identifier, Node

from ..errors import IntegrityError, UnknownTermError
from ..kb import sparql
from ..kb.namespace import AGK
from ..kb.rendering import with_values
from ..kb.terms import Triple, as_iri, as_literal, iris, optional_iri, sorted_terms
from ..kb.world import ASSERTED, WorldModel
from ..skills.library import Skill, SkillKind, SkillLibrary
from .formulas import TRUE, Atom, Formula, Op, conjunction, literals, parse, substitute, support, variables

if TYPE_CHECKING:  # unified-planning has no type information; these name what its objects are
    from unified_planning.environment import Environment
    from unified_planning.model import Problem
    from unified_planning.plans import SequentialPlan

PLAN = Namespace("https://w3id.org/agrikb/planning#")
#: The planning object for the robot's place when it is at no known object.
ELSEWHERE = "elsewhere"
#: The unified-planning engine used, and the others that were measured (docs/design.md, "Planner mode").
ENGINE = "fast-downward-opt"
ENGINES = ("fast-downward-opt", "fast-downward", "pyperplan")
SOLVED = ("SOLVED_SATISFICING", "SOLVED_OPTIMALLY")
#: The types of a predicate's arguments (``plan:arguments``), as the planner has them.
_ARGUMENT_TYPES: dict[Node, str] = {PLAN.Thing: "thing", PLAN.Skill: "skill"}


@dataclass(frozen=True)
class Predicate:
    """A predicate of the abstract state and the query that fills it."""

    name: str
    types: tuple[str, ...]  # "thing" or "skill", one per argument
    query: str | None  # a packaged query's name; with neither it nor text, false of the world model as it is
    cls: URIRef | None
    text: str | None = None  # the query itself (plan:select), for a predicate a skill file declares
    #: ``plan:withinDistance``: true of two objects believed no farther apart than the robot's
    #: value of this property (``agk:reach``), the relations composed (``WorldModel.offsets``).
    within: URIRef | None = None


@dataclass(frozen=True)
class Schema:
    """A skill as a planning action."""

    skill: Skill
    params: tuple[str, ...]  # ?target, ?from, then the further variables
    pre: Formula
    effects: tuple[tuple[Atom, bool], ...]
    cost: int
    #: The variables of negated effects that the precondition does not bind: each such effect holds
    #: for every object (``(not (at ?place))``: the robot is at no place it was at).
    every: tuple[str, ...] = ()


@dataclass(frozen=True)
class Goal:
    """A condition of the task the plan must reach (and, for an invariant, keep)."""

    label: str
    shape: URIRef
    focus: str
    formula: Formula  # ground, but for variables meaning "some object"
    invariant: bool = False


@dataclass(frozen=True)
class PlannedStep:
    """One step of a plan: a skill on a target, from where the robot is then."""

    skill: Skill
    target: str
    place: str
    args: tuple[tuple[str, str], ...]
    cost: int

    def __str__(self) -> str:
        return f"{self.skill.name} {self.target}"


@dataclass
class Proposal:
    """What the planner proposes (or why it cannot), with the reasons for each step."""

    steps: list[PlannedStep]
    solved: bool
    engine: str = ENGINE
    reasons: list[str] = field(default_factory=list)
    facts: list[URIRef] = field(default_factory=list)
    unreachable: list[Goal] = field(default_factory=list)

    @property
    def actions(self) -> list[PlannedStep]:
        """The action skills of the plan, in order (what the query machine runs)."""
        return [s for s in self.steps if s.skill.kind == SkillKind.ACTION]

    @property
    def cost(self) -> int:
        return sum(s.cost for s in self.steps)

    @property
    def name(self) -> str:
        """The plan named by its actions: ``move stem, follow peduncle, move truss``."""
        return ", ".join(str(s) for s in self.actions) or "nothing to do"


# ----------------------------------------------------------------- the domain, from data


def _local_name(iri: Node) -> str:
    """What formulas call a planning predicate: its name in the planning namespace, or the local
    name of an IRI in another (``ex:ripe``: ``ripe``)."""
    text = str(iri)
    if text.startswith(str(PLAN)):
        return text.removeprefix(str(PLAN))
    return re.split(r"[#/]", text)[-1]


def _whole_number(g: Graph, prop: URIRef, default: int) -> int:
    """``plan:Neighbourhood``'s one value of ``prop``: a whole number of 0 or more (``default`` if none)."""
    what = f"plan:Neighbourhood {prop.n3(g.namespace_manager)}"
    values = sorted(g.objects(PLAN.Neighbourhood, prop), key=str)
    if len(values) > 1:
        raise IntegrityError(f"{what} has {len(values)} values ({', '.join(str(v) for v in values)}); give one")
    try:
        n = int(as_literal(values[0], what)) if values else default
    except ValueError:
        raise IntegrityError(f"{what} must be a whole number, got {values[0]}") from None
    if n < 0:
        raise IntegrityError(f"{what} must be 0 or more, got {n}")
    return n


def _where(iri: URIRef) -> str:
    return f"planning data of {iri}"


class Domain:
    """The planning vocabulary and every skill as a planning action, read from the library's data.

    Making one also starts unified-planning (:func:`environment`: the library and its engines are
    imported then), so that the first plan costs what every later plan costs."""

    def __init__(self, library: SkillLibrary) -> None:
        self.library = library
        g = library.graph
        self.predicates: dict[str, Predicate] = {}
        declared: dict[str, Node] = {}
        for p in sorted_terms(g.subjects(RDF.type, PLAN.Predicate)):
            name = _local_name(p)
            if name in declared:
                raise IntegrityError(f"planning predicates {declared[name]} and {p} have one name, {name!r}: "
                                     "formulas could not tell them apart")
            declared[name] = p
            if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_-]*", name):
                raise IntegrityError(f"planning predicate {p}: its name {name!r} cannot stand in a formula (a letter, "
                                     "then letters, digits, - or _)")
            args = g.value(p, PLAN.arguments)
            query, select = g.value(p, PLAN.query), g.value(p, PLAN.select)
            within = optional_iri(g.value(p, PLAN.withinDistance), f"planning predicate {name}: plan:withinDistance")
            if args is None:
                raise IntegrityError(f"planning predicate {name}: needs plan:arguments")
            if sum(x is not None for x in (query, select, within)) > 1:
                raise IntegrityError(f"planning predicate {name}: plan:query (a packaged query), plan:select (the "
                                     "query itself) or plan:withinDistance, one of them")
            types = tuple(_ARGUMENT_TYPES.get(t, "?") for t in Collection(g, args))
            if "?" in types:
                raise IntegrityError(f"planning predicate {name}: arguments must be plan:Thing or plan:Skill")
            if within is not None and types != ("thing", "thing"):
                raise IntegrityError(f"planning predicate {name}: plan:withinDistance is about two things "
                                     "(plan:arguments ( plan:Thing plan:Thing ))")
            cls = optional_iri(g.value(p, PLAN["class"]), f"planning predicate {name}: plan:class")
            if select is not None:
                sparql.check_syntax(str(select), f"planning predicate {name}: plan:select")
            self.predicates[name] = Predicate(name, types, None if query is None else str(query), cls,
                                              None if select is None else str(select), within)
        rule = g.value(PLAN.AnySkill, PLAN.holds)
        self.any_skill = parse(str(rule), _where(PLAN.AnySkill)) if rule is not None else TRUE
        self.schemas = {s.name: self._schema(s) for s in library.skills.values()}
        for rule in sorted(iris(g.subjects(RDF.type, PLAN.Rule), "a planning rule")):
            schema = self._rule(rule)
            if schema.skill.name in self.schemas:
                raise IntegrityError(f"planning rule {schema.skill.name}: a skill has that name")
            self.schemas[schema.skill.name] = schema
        self.depth = _whole_number(g, PLAN.depth, 3)
        self.invariant_depth = _whole_number(g, PLAN.invariantDepth, 1)
        self.environment = environment()

    def constants(self, f: Formula) -> set[str]:
        """The objects a formula names (arguments of type thing that are no variables)."""
        if isinstance(f, Op):
            return set().union(*(self.constants(p) for p in f.parts))
        pred = self.predicates[f.predicate]
        return {a for a, t in zip(f.args, pred.types, strict=True) if t == "thing" and not a.startswith("?")}

    def shape_formula(self, shape: URIRef, role: str = "holds", seen: tuple[URIRef, ...] = ()) -> Formula:
        """What a condition shape means for the planner: its own ``plan:holds`` (``plan:brings``),
        or the conjunction of the shapes it names with ``sh:node``."""
        g = self.library.graph
        own = g.value(shape, PLAN[role])
        if own is not None:
            f = parse(str(own), _where(shape))
            self._check(f, shape)
            return f
        nodes = sorted(iris(g.objects(shape, SH.node), f"shape {shape}: sh:node"))
        if not nodes or shape in seen:
            label = g.value(shape, RDFS.label)
            what = "precondition or state" if role == "holds" else "postcondition"
            raise IntegrityError(f"shape {shape}{f' ({label})' if label else ''} has no planning meaning as a "
                                 f"{what} (plan:{role} in shapes/planning.ttl)")
        return conjunction(self.shape_formula(n, role, (*seen, shape)) for n in nodes)

    def _check(self, f: Formula, shape: URIRef) -> None:
        if isinstance(f, Op):
            for p in f.parts:
                self._check(p, shape)
            return
        pred = self.predicates.get(f.predicate)
        if pred is None:
            raise IntegrityError(f"{_where(shape)}: unknown planning predicate {f.predicate!r}; known: "
                                 f"{', '.join(sorted(self.predicates))}")
        if len(pred.types) != len(f.args):
            raise IntegrityError(f"{_where(shape)}: {f} needs {len(pred.types)} arguments")

    def _rule(self, rule: URIRef) -> Schema:
        """A ``plan:Rule``: what the query machine derives by itself, as a planning action with its
        own ``plan:holds`` and ``plan:brings`` (no skill's conditions, no :data:`PLAN.AnySkill`), run
        from wherever the robot is."""
        g = self.library.graph
        label, holds, brings = g.value(rule, RDFS.label), g.value(rule, PLAN.holds), g.value(rule, PLAN.brings)
        if label is None or holds is None or brings is None:
            raise IntegrityError(f"planning rule {rule}: needs an rdfs:label, plan:holds and plan:brings")
        pre = parse(str(holds), _where(rule))
        post = parse(str(brings), _where(rule))
        self._check(pre, rule)
        self._check(post, rule)
        skill = Skill(iri=rule, name=str(label), kind=SkillKind.DERIVATION, applies_to=(), obtains=frozenset(),
                      sensor=None, anchor=None, blocked_by=(), precondition=rule, postcondition=None,
                      description=str(g.value(rule, RDFS.comment) or ""))
        return self._compose(skill, conjunction([Atom("at", ("?from",)), pre]), post, rule)

    def _schema(self, skill: Skill) -> Schema:
        pre = conjunction([substitute(self.any_skill, {"?skill": skill.name}), self.shape_formula(skill.precondition),
                           *self._demands(skill.postcondition)])
        post = self.shape_formula(skill.postcondition, "brings") if skill.postcondition is not None else TRUE
        return self._compose(skill, pre, post, skill.iri)

    def _demands(self, shape: URIRef | None) -> list[Formula]:
        """What the conditions of a postcondition demand before the skill besides its precondition
        (``plan:demands``: a motion to the target does not start at it)."""
        out: list[Formula] = []
        for node in [] if shape is None else self.library.named_shapes(shape):
            own = self.library.graph.value(node, PLAN.demands)
            if own is not None:
                f = parse(str(own), _where(node))
                self._check(f, node)
                out.append(f)
        return out

    def _compose(self, skill: Skill, pre: Formula, post: Formula, node: URIRef) -> Schema:
        what = "rule" if skill.kind == SkillKind.DERIVATION else "skill"
        effects = tuple(literals(post, f"postcondition of {skill.name}"))
        bound = set(variables(pre)) | {"?target", "?from"} | {v for a, positive in effects if positive
                                                              for v in a.args if v.startswith("?")}
        every = tuple(dict.fromkeys(v for a, positive in effects if not positive for v in a.args
                                    if v.startswith("?") and v not in bound))
        extra = [v for v in variables(pre) + [v for a, _ in effects for v in a.args if v.startswith("?")]
                 if v not in ("?target", "?from") and v not in every]
        params = ("?target", "?from", *dict.fromkeys(extra))
        cost = self.library.graph.value(node, PLAN.cost)
        try:
            value = int(as_literal(cost, f"{what} {skill.name}: plan:cost")) if cost is not None else 1
        except ValueError:
            raise IntegrityError(f"{what} {skill.name}: plan:cost must be a whole number, got {cost}") from None
        if value < 0:
            raise IntegrityError(f"{what} {skill.name}: plan:cost must not be negative, got {value}")
        return Schema(skill, params, pre, effects, value, every)


# ----------------------------------------------------------------- the state, from the world model


def task_goals(world: WorldModel, library: SkillLibrary, domain: Domain, task: URIRef, task_object: str,
               desired: URIRef | None) -> list[Goal]:
    """The task's desired state, one goal per condition it names, and its invariants."""
    goals: list[Goal] = []

    def add(shape: URIRef, focus: str, invariant: bool) -> None:
        g = library.graph
        parts = [shape] if g.value(shape, PLAN.holds) is not None else sorted(
            iris(g.objects(shape, SH.node), f"shape {shape}: sh:node")) or [shape]
        for part in parts:
            f = substitute(domain.shape_formula(part), {"?target": focus})
            own = g.value(shape, RDFS.label) if len(parts) == 1 else None
            label = str(own or g.value(part, RDFS.label) or part)
            goals.append(Goal(f"'{label}' ({focus})", part, focus, f, invariant))

    if desired is not None:
        add(desired, task_object, False)
    for row in world.select("task_invariants", {"task": task}):
        shape = as_iri(row.shape if row.shape is not None else row.condition, "an invariant's shape")
        focus = world.name(row.focus) if row.focus is not None else task_object
        add(shape, focus, True)
    return goals


def neighbourhood(world: WorldModel, domain: Domain, goals: Sequence[Goal], robot: str = "robot") -> set[str]:
    """The objects a planning problem for ``goals`` holds (by name): those within ``domain.depth``
    hops of the focus of a desired state (the task object) and ``domain.invariant_depth`` hops of an
    invariant's, over connections and topographic relations, either way (the robot not walked
    through); the objects the goals and the skills' conditions name; the robot and its parts, and
    where the robot is (:func:`places`). Each hop is one query over the frontier, never a walk over the greenhouse."""
    me = world.iri(robot)
    scope = {robot, *(g.focus for g in goals), *world.parts(robot)}
    for g in goals:
        scope |= domain.constants(g.formula)
    for schema in domain.schemas.values():
        scope |= domain.constants(schema.pre) | set().union(*(domain.constants(a) for a, _ in schema.effects))
    scope.discard(ELSEWHERE)
    scope |= places(world, robot)
    for depth, seeds in ((domain.depth, {g.focus for g in goals if not g.invariant}),
                         (domain.invariant_depth, {g.focus for g in goals if g.invariant})):
        frontier, seen = set(seeds), set(seeds)
        for _ in range(depth):
            if not frontier:
                break
            rows = world.select("plan_neighbours", values={"frontier": [world.iri(n) for n in sorted(frontier)],
                                                           "excluded": [me]})
            frontier = {str(r.name) for r in rows} - seen
            seen |= frontier
        scope |= seen
    return scope


def places(world: WorldModel, robot: str = "robot") -> set[str]:
    """Where the robot is, for a planning problem: the objects it is at (``plan_robot_at``), but
    those that lie in a box it is at too (a harvested truss): the box names that place already, and
    every truss harvested into it would otherwise join every later problem."""
    at = {world.name(r.a) for r in world.select("plan_robot_at", {"robot": world.iri(robot)})}
    boxes = {a for a in at if world.is_a(a, AGK.Box)}
    return {a for a in at if not any(world.relation(a, b, "topological") is not None for b in boxes - {a})}


def state(world: WorldModel, library: SkillLibrary, domain: Domain, robot: str,
          scope: Iterable[str] | None = None) -> set[Atom]:
    """The abstract state: every true atom, with object and skill names as arguments; with a
    ``scope`` (object names, see :func:`neighbourhood`), only the atoms about those objects."""
    facts: set[Atom] = set()
    me = world.iri(robot)
    scope = None if scope is None else frozenset(scope)
    values = None if scope is None else {"scope": [world.iri(n) for n in sorted(scope)]}
    for pred in domain.predicates.values():
        if pred.within is not None:
            facts |= _within_distance(world, pred, robot, scope)
            continue
        if pred.query is None and pred.text is None:
            continue  # only the plan's actions make it true
        bindings = {"robot": me}
        if pred.cls is not None:
            bindings["class"] = pred.cls
        if pred.text is not None:
            text = with_values(pred.text, values or {})
            rows = sparql.rows(world.query(text, {k: v for k, v in bindings.items() if f"?{k}" in text},
                                           where=f"planning predicate {pred.name}"))
        else:
            assert pred.query is not None
            rows = world.select(pred.query, bindings, values)
        for row in rows:
            args = []
            for kind, col in zip(pred.types, ("a", "b", "c"), strict=False):
                term: Identifier | None = row[col]  # None: unbound
                if term is None:
                    args.append(ELSEWHERE)
                elif kind == "skill":
                    args.append(library.skill(term).name)
                else:
                    args.append(world.name(term))
            if scope is None or all(a in scope or a == ELSEWHERE
                                    for a, kind in zip(args, pred.types, strict=False) if kind == "thing"):
                facts.add(Atom(pred.name, tuple(args)))
        if pred.name == "at" and not any(a.predicate == "at" for a in facts):
            facts.add(Atom("at", (ELSEWHERE,)))
    return facts


def _within_distance(world: WorldModel, pred: Predicate, robot: str, scope: frozenset[str] | None) -> set[Atom]:
    """The atoms of a ``plan:withinDistance`` predicate: every ordered pair of distinct objects
    (of ``scope``) whose believed positions, composed from the robot's relations, lie no farther
    apart than the robot's value of the property; a robot without one reaches any distance."""
    assert pred.within is not None
    found = world.graph(ASSERTED).value(world.iri(robot), pred.within)
    limit = math.inf if found is None else float(as_literal(found, f"the robot's {pred.within}"))
    where = world.offsets(robot, within=scope)
    names = sorted(n for n in where if scope is None or n in scope)
    return {Atom(pred.name, (a, b)) for a in names for b in names
            if a != b and float(np.linalg.norm(where[a] - where[b])) <= limit}


# ----------------------------------------------------------------- compiling to unified-planning

_PDDL_NAME = re.compile(r"[^a-z0-9_-]")


class _Names:
    """Names for PDDL: lower case letters, digits, - and _, starting with a letter; unique."""

    def __init__(self) -> None:
        self.taken: set[str] = set()

    def __call__(self, name: str, prefix: str = "o") -> str:
        base = _PDDL_NAME.sub("_", name.lower())
        if not base or not base[0].isalpha():
            base = f"{prefix}_{base}"
        out, n = base, 1
        while out in self.taken:
            n += 1
            out = f"{base}_{n}"
        self.taken.add(out)
        return out


@dataclass
class Compiled:
    """A unified-planning problem and the way back from its names to the world model's."""

    problem: Problem
    environment: Environment
    domain: Domain
    facts: set[Atom]
    goals: list[Goal]
    objects: dict[str, str]  # PDDL object name -> object or skill name
    actions: dict[str, Schema]  # PDDL action name -> schema
    scope: frozenset[str] | None = None  # the objects of the problem (None: every object of the world model)


def compile_problem(world: WorldModel, library: SkillLibrary, goals: Sequence[Goal], robot: str = "robot",
                    domain: Domain | None = None, facts: set[Atom] | None = None, name: str = "agrikb", *,
                    scope: Iterable[str] | None = None, whole: bool = False) -> Compiled:
    """The planning problem of reaching ``goals`` from the world model as it is now, over the
    objects of ``scope`` (by default the goals' :func:`neighbourhood`; ``whole``: every object of
    the world model)."""
    from unified_planning.model import Fluent, InstantaneousAction, Object, Problem, Variable
    from unified_planning.model.metrics import MinimizeActionCosts

    domain = domain or Domain(library)
    if scope is None and not whole:
        scope = neighbourhood(world, domain, goals, robot)
    held = None if scope is None else frozenset(scope)
    facts = state(world, library, domain, robot, held) if facts is None else facts
    env = domain.environment
    em, tm = env.expression_manager, env.type_manager
    names = _Names()
    types = {"thing": tm.UserType(names("thing")), "skill": tm.UserType(names("skill"))}
    fluents = {p.name: Fluent(names(p.name, "p"), tm.BoolType(), environment=env,
                              **{f"x{i}": types[t] for i, t in enumerate(p.types)})
               for p in domain.predicates.values()}
    action_names = {s: names(s, "a") for s in domain.schemas}
    problem = false_by_default(Problem)(names(name, "p"), environment=env)
    for f in fluents.values():
        problem.add_fluent(f, default_initial_value=False)
    things: dict[str, object] = {}
    skills: dict[str, object] = {}
    back: dict[str, str] = {}
    for obj in [*(world.objects() if held is None else sorted(held)), ELSEWHERE]:
        o = Object(names(obj), types["thing"], environment=env)
        things[obj] = o
        back[o.name] = obj
    for s in domain.schemas:
        o = Object(names(f"{s}-skill"), types["skill"], environment=env)
        skills[s] = o
        back[o.name] = s
    problem.add_objects([*things.values(), *skills.values()])

    def constant(pred: str, i: int, arg: str):  # noqa: ANN202
        table = skills if domain.predicates[pred].types[i] == "skill" else things
        if arg not in table:
            raise UnknownTermError(f"planning: unknown {domain.predicates[pred].types[i]} {arg!r} in ({pred} ...)")
        return table[arg]

    def expr(f: Formula, scope: dict[str, object]):  # noqa: ANN202
        if isinstance(f, Atom):
            args = [scope[a] if a.startswith("?") else constant(f.predicate, i, a) for i, a in enumerate(f.args)]
            return fluents[f.predicate](*args)
        parts = [expr(p, scope) for p in f.parts]
        if f.op == "not":
            return em.Not(parts[0])
        return em.And(*parts) if f.op == "and" else em.Or(*parts)

    def closed(f: Formula):  # noqa: ANN202  (a ground formula; its variables mean "some object")
        free = variables(f)
        scope = {v: Variable(names(v[1:], "v"), types["thing"], environment=env) for v in free}
        e = expr(f, scope)
        return em.Exists(e, *scope.values()) if free else e

    for atom in sorted(facts, key=str):
        if atom.predicate in fluents:
            problem.set_initial_value(expr(atom, {}), True)
    invariants = [closed(g.formula) for g in goals if g.invariant]
    costs = {}
    actions: dict[str, Schema] = {}
    for sname, schema in domain.schemas.items():
        if not schema.effects:  # changes nothing the planner sees (a measurement): never in a plan
            continue
        act = InstantaneousAction(action_names[sname], _env=env,
                                  **{names(p[1:], "v"): types["thing"] for p in schema.params})
        scope = dict(zip(schema.params, act.parameters, strict=True))
        act.add_precondition(expr(schema.pre, scope))
        for inv in invariants:
            act.add_precondition(inv)
        for atom, value in schema.effects:
            every = [v for v in dict.fromkeys(atom.args) if v in schema.every]
            quantified = {v: Variable(names(v[1:], "v"), types["thing"], environment=env) for v in every}
            act.add_effect(expr(atom, {**scope, **quantified}), value, forall=list(quantified.values()))
        problem.add_action(act)
        costs[act] = em.Int(schema.cost)
        actions[act.name] = schema
    for g in goals:
        problem.add_goal(closed(g.formula))
    problem.add_quality_metric(MinimizeActionCosts(costs, environment=env))
    return Compiled(problem, env, domain, facts, list(goals), back, actions, held)


@functools.cache
def false_by_default(problem_class: type[Problem]) -> type[Problem]:
    """``problem_class`` (unified-planning's ``Problem``) for problems whose every fluent is false
    unless its initial value was set, once built:

    - its ``initial_values`` are the values set, which are the true ones (unified-planning's own
      property enumerates every grounding of every fluent to give the false ones too; its PDDL
      writer, which Fast Downward is given the problem through, reads it only to write the true
      ones). A compiler that reads the false ones too (negative conditions removing) must be given
      a problem of unified-planning's own class (:func:`strips`);
    - its ``kind`` is worked out once, on first use, which must come once the problem is complete
      (the solver and the writer ask for it several times, and each time it walks every expression);
    - its clones (a solver's own copy, with a goal action added) are of this class too.

    The PDDL written is the same (``tests/decision/test_planning.py`` compares them)."""

    class FalseByDefault(problem_class):
        _kind_once: Any = None

        def clone(self) -> Any:
            twin = super().clone()  # a new Problem: no kind worked out yet
            twin.__class__ = type(self)
            return twin

        @property
        def initial_values(self) -> Any:
            return self.explicit_initial_values

        @property
        def kind(self) -> Any:
            if self._kind_once is None:
                self._kind_once = super().kind
            return self._kind_once

    return FalseByDefault


def environment() -> Environment:
    """unified-planning's environment. It must be the library's global one: up-fast-downward builds
    expressions in it. Engine credits are not printed (they would mix into the command's output)."""
    from unified_planning.environment import get_environment

    env = get_environment()
    env.credits_stream = None
    return env


def solve(compiled: Compiled, engine: str = ENGINE) -> list[PlannedStep] | None:
    """Solve the problem with ``engine``; the plan as skills on targets, or None if there is none.

    ``pyperplan`` handles only positive STRIPS and plan length: the problem is compiled down to that
    first (the costs are dropped), and the plan mapped back through the compilations."""
    problem = compiled.problem
    backs: list[Callable[..., Any]] = []  # the compilations' ways back, from the original problem on
    if engine == "pyperplan":
        problem, backs = strips(compiled)
    # Fast Downward's driver writes its translator's output (output.sas) into the working directory:
    # two planners started in one directory (robots of a fleet on one machine) would read each
    # other's problems. Each solve runs in a directory of its own.
    with tempfile.TemporaryDirectory(prefix="agrikb-plan-") as scratch, contextlib.chdir(scratch), \
            compiled.environment.factory.OneshotPlanner(name=engine) as planner, warnings.catch_warnings():
        # unified-planning cannot tell whether the optimal configuration takes effects for every
        # object (an unconditional forall, which Fast Downward's translator grounds): it does.
        warnings.filterwarnings("ignore", message="We cannot establish whether Fast Downward", category=UserWarning)
        result = planner.solve(problem)
    if result.status.name not in SOLVED:
        return None
    found = result.plan
    for back in reversed(backs):
        found = found.replace_action_instances(back)
    return map_back(compiled, found)


def map_back(compiled: Compiled, plan: SequentialPlan) -> list[PlannedStep]:
    """A unified-planning plan (of this problem, or read back from its PDDL) as skills on targets."""
    steps = []
    for ai in plan.actions:
        schema = compiled.actions[ai.action.name]
        args = [compiled.objects[str(p.object().name)] for p in ai.actual_parameters]
        binding = dict(zip(schema.params, args, strict=True))
        steps.append(PlannedStep(schema.skill, binding["?target"], binding["?from"],
                                 tuple((k, v) for k, v in binding.items() if k not in ("?target", "?from")),
                                 schema.cost))
    return steps


def strips(compiled: Compiled) -> tuple[Problem, list[Callable[..., Any]]]:
    """The problem compiled down to positive STRIPS (quantifiers, disjunctions and negative
    conditions removed, the costs dropped), what pyperplan solves, with each compilation's way back
    from a plan's action instances, in order."""
    from unified_planning.engines import CompilationKind
    from unified_planning.model import Problem

    kinds = [CompilationKind.QUANTIFIERS_REMOVING, CompilationKind.DISJUNCTIVE_CONDITIONS_REMOVING,
             CompilationKind.NEGATIVE_CONDITIONS_REMOVING]
    # unified-planning's own class: removing negative conditions reads every false grounding too
    problem = Problem.clone(compiled.problem)
    problem.clear_quality_metrics()
    backs = []
    for kind in kinds:
        with compiled.environment.factory.Compiler(problem_kind=problem.kind,
                                                   compilation_kind=kind) as compiler:
            result = compiler.compile(problem, kind)
        problem = result.problem
        backs.append(result.map_back_action_instance)
    return problem, backs


# ----------------------------------------------------------------- planning, with reasons


def plan(world: WorldModel, library: SkillLibrary, goals: Sequence[Goal], robot: str = "robot",
         engine: str = ENGINE, domain: Domain | None = None) -> Proposal:
    """A plan to reach ``goals`` from the world model as it is now, or the goals it cannot reach."""
    domain = domain or Domain(library)
    compiled = compile_problem(world, library, goals, robot, domain)
    steps = solve(compiled, engine)
    if steps is None:
        unreachable = [g for g in goals if solve(compile_problem(
            world, library, [g], robot, domain, compiled.facts, scope=compiled.scope), engine) is None]
        reasons = [f"cannot be reached: {g.label}" for g in unreachable] or [
            "each condition can be reached alone, but not all of them together"]
        reasons += _missing_equipment(world, library, robot)
        reasons += _failure_notes(world, library, robot, None)
        return Proposal([], False, engine, reasons, _failure_facts(world, robot), unreachable)
    reasons, used = explain_plan(world, compiled, steps, robot, engine)
    return Proposal(steps, True, engine, reasons, used)


def explain_plan(world: WorldModel, compiled: Compiled, steps: Sequence[PlannedStep],
                 robot: str, engine: str = ENGINE) -> tuple[list[str], list[URIRef]]:
    """Why each step can run, in words: the atoms its precondition rests on, and whether each holds
    now (with the world-model value behind it) or is brought about by an earlier step."""
    facts = set(compiled.facts)
    made: dict[Atom, str] = {}
    lines = [f"plan by {engine}: {', '.join(str(s) for s in steps) or 'nothing to do'} "
             f"(cost {sum(s.cost for s in steps)})"]
    used: list[URIRef] = []
    for i, step in enumerate(steps, 1):
        schema = compiled.domain.schemas[step.skill.name]
        binding = {"?target": step.target, "?from": step.place, **dict(step.args)}
        pre = substitute(schema.pre, binding)
        why = []
        for atom, positive in dict.fromkeys(support(pre, facts)):
            if atom.predicate == "applicable":
                continue
            if not positive:
                why.append(f"not {atom}")
                continue
            if atom in made:
                why.append(f"{atom} by step {made[atom]}")
                continue
            text = f"{atom} now"
            if atom.predicate in ("locates", "at") and atom.args[0] != ELSEWHERE:
                rel = world.relation(robot, atom.args[0])
                if rel is not None and rel.value is not None:
                    text += f" ({rel.describe()})"
                    used.append(rel.value)
            why.append(text)
        lines.append(f"{i}. {step} from {step.place} (cost {step.cost}): " + "; ".join(why))
        for atom, value in schema.effects:
            ground = substitute(atom, binding)
            assert isinstance(ground, Atom)
            if value:
                facts.add(ground)
                made[ground] = f"{i} ({step})"
            elif any(a in schema.every for a in ground.args):  # for every object
                facts -= {f for f in facts if f.predicate == ground.predicate and all(
                    a in schema.every or a == b for a, b in zip(ground.args, f.args, strict=True))}
            else:
                facts.discard(ground)
    lines += _failure_notes(world, compiled.domain.library, robot, compiled.facts)
    return lines, [*dict.fromkeys(used), *_failure_facts(world, robot)]


def _failure_facts(world: WorldModel, robot: str) -> list[URIRef]:
    return [as_iri(r.failure, "a failure") for r in world.select("failures", {"robot": world.iri(robot)})]


def _failure_notes(world: WorldModel, library: SkillLibrary, robot: str, facts: set[Atom] | None) -> list[str]:
    facts = facts if facts is not None else set()
    notes = []
    for f in failures(world, library, robot):
        place = ", ".join(f.places) or ELSEWHERE
        recent = Atom("failed-recently", (f.skill, f.target)) in facts
        note = f"respected: {f.skill} on {f.target} failed at {f.time} with the robot at {place}: not again from there"
        note += ("; the robot has not moved since, so only from an object connected to " + f.target if recent
                 else "; the robot has moved since")
        notes.append(note)
    return notes


def _missing_equipment(world: WorldModel, library: SkillLibrary, robot: str) -> list[str]:
    out = []
    me = world.iri(robot)
    for s in library.skills.values():
        tool = optional_iri(library.graph.value(s.iri, AGK.usesTool), f"skill {s.name}: agk:usesTool")
        for what, cls in (("sensor", s.sensor), ("tool", tool)):
            if cls is not None and not list(world.select("sensors", {"robot": me, "class": cls})):
                out.append(f"{s.name} cannot run: the robot has no {what} of class {cls.fragment or cls}")
    return out


# ----------------------------------------------------------------- failures as facts


@dataclass(frozen=True)
class Failure:
    """A recorded failure, as the planner reads it."""

    iri: URIRef
    skill: str
    target: str
    places: tuple[str, ...]
    time: str
    execution: URIRef


def failures(world: WorldModel, library: SkillLibrary, robot: str) -> list[Failure]:
    """The robot's recorded failures, oldest first."""
    out = []
    for r in world.select("failures", {"robot": world.iri(robot)}):
        places = tuple(sorted(world.name(p) for p in world.graph(ASSERTED).objects(r.failure, AGK.failedAt)))
        out.append(Failure(as_iri(r.failure, "a failure"), library.skill(r.skill).name, world.name(r.target), places,
                           str(r.time), as_iri(r.execution, "a failed execution")))
    return out


def record_failure(world: WorldModel, skill: Skill, target: str, robot: str, execution: URIRef) -> URIRef:
    """Write that ``skill`` failed on ``target`` where the robot is now, as a fact generated by the
    failed ``execution`` (PROV), so that the next plan respects it."""
    from rdflib import XSD, Literal
    from rdflib.namespace import PROV

    me = world.iri(robot)
    places = [r.a for r in world.select("plan_robot_at", {"robot": me})]
    n = 1 + len(list(world.select("failures", {"robot": me})))
    node = _failure_iri(robot, n)
    asserted: list[Triple] = [(node, RDF.type, AGK.SkillFailure), (node, AGK.failedSkill, skill.iri),
                              (node, AGK.failedTarget, world.iri(target))]
    asserted += [(node, AGK.failedAt, p) for p in places]
    prov = [(node, RDF.type, PROV.Entity),
            (node, PROV.wasGeneratedBy, execution), (node, PROV.wasAttributedTo, me),
            (node, PROV.generatedAtTime, Literal(world.clock().isoformat(), datatype=XSD.dateTime)),
            (node, RDFS.label, Literal(f"{skill.name} on {target} failed"))]
    world.assert_facts(asserted, prov)
    return node


def _failure_iri(robot: str, n: int) -> URIRef:
    from urllib.parse import quote

    from ..kb.namespace import ID

    return ID[f"failure/{quote(robot, safe='')}/{n}"]


__all__ = ["PLAN", "ELSEWHERE", "ENGINE", "Domain", "Goal", "PlannedStep", "Proposal", "Compiled", "Failure",
           "task_goals", "neighbourhood", "places", "state", "compile_problem", "false_by_default", "solve",
           "map_back", "strips", "plan", "explain_plan",
           "failures", "record_failure"]
