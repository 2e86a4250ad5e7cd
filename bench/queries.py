"""Regression benchmark of agrikb's packaged SPARQL queries (``src/agrikb/queries/*.rq``).

Each query runs as agrikb runs it, ``agrikb.kb.sparql.run(world.store, name, bindings, values)`` on the
inferred world, with the bindings the code gives it (world.py, machine.py, effects.py, planning.py)
aimed at the thesis' objects in the middle of a greenhouse of generated plants. A query whose cost
grows with the greenhouse shows as a ratio to its 10-plant figure above 1 (``python -m bench``
reports it); the queries of the decision loop should stay near 1, and so should those of the
planner's abstract state (``plan_*``): they are asked, as the planner asks them, of the task's
neighbourhood (``agrikb.decision.planning.neighbourhood``), not of the greenhouse.

The reasoner's own queries (``rule_*.rq``) run inside the reasoner, on its tables; ``absorb_ms``
measures them. Standalone: ``python -m bench.queries --plants N`` prints this table for one world.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

from rdflib import Literal
from rdflib.term import Node

from agrikb import WorldModel
from agrikb.decision import planning
from agrikb.kb import sparql
from agrikb.kb.namespace import AGK, GRAPH
from agrikb.skills.library import SkillLibrary

from .world import seconds

MAX_REPEAT = 25
CHEAP_S = 0.25
EXPENSIVE_S = 1.0

Terms = Callable[[WorldModel], Mapping[str, Node]]
Sets = Callable[[WorldModel], Mapping[str, Iterable[Node]]]


@dataclass(frozen=True)
class Query:
    """One packaged query with the bindings the code gives it."""

    name: str
    shows: str  # the bindings, in words
    bindings: Terms
    values: Sets = lambda w: {}  # noqa: E731


def _task(world: WorldModel) -> Node:
    return next(iter(sparql.run(world.store, "tasks"))).task


def _robot(w: WorldModel) -> dict[str, Node]:
    return {"robot": w.iri("robot")}


def task_goals(w: WorldModel, library: SkillLibrary) -> tuple[planning.Domain, list[planning.Goal]]:
    """The planning domain of ``library`` and the goals of the world's (first) task."""
    domain = planning.Domain(library)
    row = next(iter(sparql.run(w.store, "tasks")))
    return domain, planning.task_goals(w, library, domain, row.task, w.name(row.object), row.desired)


def _scope(w: WorldModel) -> dict[str, list[Node]]:
    """The objects of the planning problem of the world's task, as the planner gives them."""
    domain, goals = task_goals(w, SkillLibrary.load())
    return {"scope": [w.iri(n) for n in sorted(planning.neighbourhood(w, domain, goals))]}


QUERIES: tuple[Query, ...] = (
    # The decision loop (world.py, machine.py, effects.py).
    Query("relation_between", "a=stem b=peduncle kind=topographic",
          lambda w: {"a": w.iri("stem"), "b": w.iri("peduncle"), "kind": AGK.TopographicRelation}),
    Query("neighbours", "object=stem kind=topographic excluded=[robot]",
          lambda w: {"object": w.iri("stem"), "kind": AGK.TopographicRelation},
          lambda w: {"excluded": [w.iri("robot")]}),
    Query("first_neighbour", "object=ground kind=topological excluded=[robot] (every pot stands on it)",
          lambda w: {"object": w.iri("ground"), "kind": AGK.TopologicalRelation},
          lambda w: {"excluded": [w.iri("robot")]}),
    Query("hops", "object=stem excluded=[robot]", lambda w: {"object": w.iri("stem")},
          lambda w: {"excluded": [w.iri("robot")]}),
    Query("reachable", "source=robot target=truss", lambda w: {"source": w.iri("robot"), "target": w.iri("truss")}),
    Query("parts", "whole=plant-p0 (a generated plant)", lambda w: {"whole": w.iri("plant-p0")}),
    Query("detection_skills", "object=truss robot=robot excluded=[]",
          lambda w: {"object": w.iri("truss"), "robot": w.iri("robot")}, lambda w: {"excluded": []}),
    Query("sensors", "robot=robot class=Camera", lambda w: {"robot": w.iri("robot"), "class": AGK.Camera}),
    Query("object_by_name", 'name="truss"', lambda w: {"name": Literal("truss")}),
    Query("plans", "task=reach the truss", lambda w: {"task": _task(w)}),
    Query("plans_from", "object=stem task=reach the truss excluded=[]",
          lambda w: {"object": w.iri("stem"), "task": _task(w)}, lambda w: {"excluded": []}),
    Query("tasks", "", lambda w: {}),
    Query("task_invariants", "task=reach the truss", lambda w: {"task": _task(w)}),
    Query("failures", "robot=robot", _robot),
    # The planner's abstract state (planning.py: every predicate is bound with robot, and class, and
    # restricted to the task's neighbourhood, which plan_neighbours finds hop by hop).
    Query("plan_neighbours", "frontier=[truss] excluded=[robot]", lambda w: {},
          lambda w: {"frontier": [w.iri("truss")], "excluded": [w.iri("robot")]}),
    Query("plan_applicable", "robot=robot scope", _robot, _scope),
    Query("plan_attached", "robot=robot scope", _robot, _scope),
    Query("plan_connected", "robot=robot scope", _robot, _scope),
    Query("plan_failures", "robot=robot scope", _robot, _scope),
    Query("plan_held", "robot=robot scope", _robot, _scope),
    Query("plan_instances", "robot=robot class=Stem scope", lambda w: {"robot": w.iri("robot"), "class": AGK.Stem},
          _scope),
    Query("plan_recent_failures", "robot=robot scope", _robot, _scope),
    Query("plan_relates", "robot=robot scope", _robot, _scope),
    Query("plan_robot_at", "robot=robot", _robot),
    Query("plan_robot_locates", "robot=robot scope", _robot, _scope),
    Query("plan_unripe", "robot=robot scope", _robot, _scope),
    # A campaign's next truss (WorldModel.offsets): every relation between the objects of the row.
    Query("offsets", "within=the task's neighbourhood", lambda w: {}, lambda w: {"within": _scope(w)["scope"]}),
    # A campaign's world model size at the end (WorldModel.statements).
    Query("statements", "graphs=asserted, inferred, provenance", lambda w: {},
          lambda w: {"graphs": [GRAPH.asserted, GRAPH.inferred, GRAPH.provenance]}),
    # Repair (`agrikb repair`): every relation of the world, looking for doubles.
    Query("doubled_values", "", lambda w: {}),
    Query("doubled_relations", "", lambda w: {}),
    # `agrikb check` and world.conflicts(): every recorded conflict of a measurement with a belief.
    Query("conflicts", "", lambda w: {}),
    # world.hypotheses() and every scan's resolution: the open hypotheses of ambiguous detections.
    Query("hypotheses", "", lambda w: {}),
)
REASONER_QUERIES = ("rule_chains", "rule_tables", "rule_transitive")


def packaged_names() -> list[str]:
    """The names of the packaged queries (``queries/*.rq``)."""
    return sorted(f.name[:-3] for f in (files("agrikb") / "queries").iterdir() if f.name.endswith(".rq"))


def unmeasured() -> list[str]:
    """Packaged queries that this benchmark does not run (a new query should be added above)."""
    known = {q.name for q in QUERIES} | set(REASONER_QUERIES)
    return [n for n in packaged_names() if n not in known]


def median_query_ms(fn: Callable[[], object], repeat: int) -> tuple[float, int]:
    """The median milliseconds of ``fn`` over ``repeat`` calls, and more (up to :data:`MAX_REPEAT`)
    while they take less than :data:`CHEAP_S` in all: cheap queries get more samples, and the
    whole-greenhouse ones no more than asked for. Returns the median and the number of calls."""
    times: list[float] = []
    while len(times) < max(1, repeat) or (len(times) < MAX_REPEAT and sum(times) < CHEAP_S):
        times.append(seconds(fn))
    return statistics.median(times) * 1000, len(times)


def measure(world: WorldModel, repeat: int) -> list[dict]:
    """The median milliseconds of each query on ``world`` (inferred first; see
    :func:`median_query_ms`), and its row count (for an ASK: 1 for true, 0 for false)."""
    world.ensure_inferred()
    out = []
    for q in QUERIES:
        bindings, values = q.bindings(world), q.values(world)

        def once(q: Query = q, bindings: Mapping[str, Node] = bindings, values: Mapping = values) -> int:
            result = sparql.run(world.store, q.name, bindings, values)
            return int(bool(result.askAnswer)) if result.type == "ASK" else len(list(result))

        start = time.perf_counter()
        rows = once()  # also the warm-up
        warm = time.perf_counter() - start
        # A whole-greenhouse query (the planner's, at 10,000 plants) takes seconds: timed once more.
        ms, runs = median_query_ms(once, 1 if warm > EXPENSIVE_S else repeat)
        out.append({"query": q.name, "bindings": q.shows, "rows": rows, "ms": ms, "runs": runs})
    return out


def main(argv: list[str] | None = None) -> int:
    from .world import open_world, plants_file, thesis_scenarios, world_files

    parser = argparse.ArgumentParser(prog="python -m bench.queries", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--plants", type=int, default=10)
    parser.add_argument("--repeat", type=int, default=20)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="agrikb-bench-") as tmp:
        world = open_world(reference=False)
        scenario = thesis_scenarios()[0]
        for f in world_files(scenario, plants_file(Path(tmp), args.plants)):
            world.load(f)
        SkillLibrary.load(scenario.skills).attach(world)
        rows = measure(world, args.repeat)
    print(f"{'query':22} {'rows':>6} {'ms':>9}  bindings")
    for r in rows:
        print(f"{r['query']:22} {r['rows']:6d} {r['ms']:9.3f}  {r['bindings']}")
    missing = unmeasured()
    if missing:
        print(f"not measured: {', '.join(missing)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
