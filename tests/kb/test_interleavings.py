"""Three robots on one server, their transactions interleaved in any order (each robot committing
from a view as stale as the schedule leaves it): the store ends exactly where replaying the
committed transactions one after the other, in the order the server numbered them, ends; every
view ends there too; no relation has two current values."""

from __future__ import annotations

import datetime as dt
import logging
from collections.abc import Callable

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rdflib import Literal

from agrikb import Measured, Nominal, WorldModel
from agrikb.errors import ConflictError
from agrikb.kb.namespace import AGK
from agrikb.kb.store import MirrorStore, OxigraphMemoryStore
from agrikb.kb.world import ASSERTED, PROVENANCE
from agrikb.skills.library import SKILL

from ..conftest import Server
from .test_store import fresh, invariants

ROBOTS = 3
BASE = dt.datetime(2026, 6, 1, 8, 0, tzinfo=dt.UTC)
Work = Callable[[WorldModel], object]


def _programme(i: int) -> list[Work]:
    """Robot ``i``'s transactions: each valid in whatever state the others left the world in."""
    me = f"robot-{i}"

    def look(w: WorldModel) -> object:  # every robot revises the same relation
        run = w.record_execution(SKILL.look, "truss", me, instruments=[f"{me}-camera"])
        return w.set_relation("stem", "truss", [0.1 * i, 0.2, 1.0], Measured(run))

    def own(w: WorldModel) -> object:  # a relation of its own
        run = w.record_execution(SKILL.look, "truss", me, instruments=[f"{me}-camera"])
        return w.set_relation(me, "truss", [0.5, 0.1 * i, 0.9], Measured(run))

    def toggle(w: WorldModel) -> object:  # connecting and disconnecting, the same connection
        if w.relation("peduncle", "stem", "topological") is None:
            return w.connect("peduncle", "stem", attached=True)
        w.disconnect("peduncle", "stem")
        return None

    def grow(w: WorldModel) -> object:
        return w.add_object(f"leaf-{i}", "Leaf", part_of="stem")

    def fail(w: WorldModel) -> object:  # a failed execution, and a nominal revision
        w.record_execution(SKILL.grasp, "truss", me, instruments=[f"{me}-camera"], outcome="failed")
        return w.set_relation("peduncle", "truss", [0.0, 0.05 * i, -0.1], Nominal("replanned"))

    return [look, own, toggle, grow, fail, look]


def _at(i: int, k: int) -> Callable[[], dt.datetime]:
    """The clock of robot ``i``'s ``k``-th transaction: the same on the server and in the replay."""
    return lambda: BASE + dt.timedelta(seconds=10 * k + i)


def _robots(spec: str, dataset: str) -> list[WorldModel]:
    setup = fresh(spec, dataset)
    with setup.transaction():
        for i in range(ROBOTS):
            setup.add_object(f"robot-{i}", "Robot")
            setup.add_object(f"robot-{i}-camera", "Camera", part_of=f"robot-{i}")
    return [WorldModel.open(spec, dataset=dataset, writer=f"robot-{i}") for i in range(ROBOTS)]


def _world_state(world: WorldModel) -> dict:
    world.ensure_inferred()
    return world.snapshot()


def _check(server: Server, schedule: list[tuple[int, bool]], dataset: str) -> None:
    robots = _robots(server.spec, dataset)
    start = WorldModel.open(server.spec, dataset=dataset)
    before = {g: list(start.graph(g)) for g in (ASSERTED, PROVENANCE)}
    first = start.store.commits()  # type: ignore[attr-defined]
    programmes = [_programme(i) for i in range(ROBOTS)]
    done = [0] * ROBOTS
    order: list[tuple[int, int, int]] = []  # (commit number, robot, transaction)
    for i, w in enumerate(robots):
        store = w.store
        assert isinstance(store, MirrorStore)
        store.commit_hooks.append(lambda _, i=i, store=store: order.append((store.last_sequence, i, done[i])))

    def commit(i: int, *, stale: bool) -> None:
        k = done[i]
        w, work = robots[i], programmes[i][k]
        w.clock = _at(i, k)
        if stale:  # from the view as it is: a conflict with what others committed meanwhile is retried
            try:
                with w.transaction():
                    work(w)
            except ConflictError:
                w.transact(lambda: work(w))
        else:
            w.transact(lambda: work(w))
        done[i] += 1

    for i, look in schedule:
        if done[i] == len(programmes[i]):
            continue
        if look:
            robots[i].refresh()
        else:
            commit(i, stale=True)
    for i in range(ROBOTS):
        while done[i] < len(programmes[i]):
            commit(i, stale=False)
    assert len(order) == sum(len(p) for p in programmes), "each transaction committed once"
    numbers = [n for n, _, _ in order]
    assert None not in numbers and len(set(numbers)) == len(numbers), \
        "one robot commits at a time here: the feed gives each commit its own number"

    replay = WorldModel(OxigraphMemoryStore())
    for g, triples in before.items():
        replay.store.add(g, triples)
    for _, i, k in sorted(order):
        replay.writer, replay.clock = f"robot-{i}", _at(i, k)
        with replay.transaction():
            programmes[i][k](replay)
    expected = _world_state(WorldModel(replay.store))
    stored = WorldModel.open(server.spec, dataset=dataset)
    assert stored.store.commits() == first + len(order), "no commit but the transactions': none repaired"  # type: ignore[attr-defined]
    assert _world_state(stored) == expected, "the store ends where the replay in commit order does"
    for w in robots:
        w.refresh()
        assert _world_state(w) == expected, "and so does every view"
    invariants(stored)
    assert not list(stored.query(f"SELECT ?r WHERE {{ ?r <{AGK.currentValue}> ?a , ?b FILTER (?a != ?b) }}"))
    failed = set(stored.graph(PROVENANCE).subjects(AGK.outcome, Literal("failed")))
    assert len(failed) == ROBOTS, "each robot's failed execution, once"


@settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(schedule=st.lists(st.tuples(st.integers(0, ROBOTS - 1), st.booleans()), min_size=6, max_size=30))
def _interleavings(server: Server, schedule: list[tuple[int, bool]]) -> None:
    _check(server, schedule, "interleavings")


def test_any_interleaving_of_three_robots_ends_as_their_commits_replayed_in_order(
        sparql_server: Server, caplog: pytest.LogCaptureFixture) -> None:
    """Also: a stale creation is refused and retried, not let through to be repaired, and every
    view follows the others through the feed, without reading the whole world again."""
    with caplog.at_level(logging.WARNING, logger="agrikb"):
        _interleavings(sparql_server)
    assert not [r for r in caplog.records if "read the whole world model again" in r.getMessage()]
