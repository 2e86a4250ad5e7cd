"""Walking the world model's graph: reachability, shortest chains and inconsistent relations.

These take the graph as a function from a node to its neighbours (or as a list of relations), so
they work on any store and on a world as a loader is about to write it.

>>> edges = {"stem": ["peduncle"], "peduncle": ["stem", "truss"], "truss": ["peduncle"]}
>>> shortest_chain("stem", "truss", lambda n: edges.get(n, []))
['stem', 'peduncle', 'truss']
>>> reaches("truss", "stem", lambda n: edges.get(n, []))
True
"""

from __future__ import annotations

import heapq
import math
from collections import deque
from collections.abc import Callable, Hashable, Iterable, Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from ..errors import InputError
from .relations import Relation, format_vector

N = TypeVar("N", bound=Hashable)


def reaches(start: N, goal: N, step: Callable[[N], Iterable[N]]) -> bool:
    """Whether ``goal`` can be reached from ``start`` by repeated ``step``s (cycles are safe)."""
    seen: set[N] = set()
    todo = [start]
    while todo:
        node = todo.pop()
        if node == goal:
            return True
        if node not in seen:
            seen.add(node)
            todo.extend(step(node))
    return False


def closure(starts: Iterable[N], step: Callable[[N], Iterable[N]]) -> set[N]:
    """``starts`` and every node reached from them by repeated ``step``s (cycles are safe).

    >>> sorted(closure(["truss"], lambda n: {"truss": ["peduncle"], "peduncle": ["stem"]}.get(n, [])))
    ['peduncle', 'stem', 'truss']
    """
    seen: set[N] = set()
    todo = list(starts)
    while todo:
        node = todo.pop()
        if node not in seen:
            seen.add(node)
            todo.extend(step(node))
    return seen


def shortest_chain(source: N, target: N, step: Callable[[N], Iterable[N]]) -> list[N]:
    """The nodes along the shortest way from ``source`` to ``target`` by repeated ``step``s
    (breadth first, in the order ``step`` gives); empty when there is none or they are the same."""
    if source == target:
        return []
    parent: dict[N, N] = {source: source}
    todo = deque([source])
    while todo:
        here = todo.popleft()
        for nxt in step(here):
            if nxt in parent:
                continue
            parent[nxt] = here
            if nxt == target:
                chain = [target]
                while chain[-1] != source:
                    chain.append(parent[chain[-1]])
                return chain[::-1]
            todo.append(nxt)
    return []


def least_chain(source: N, target: N, step: Callable[[N], Iterable[tuple[N, float]]]) -> list[N]:
    """The nodes along the way from ``source`` to ``target`` whose steps' costs (non-negative, from
    ``step``) add up least, fewest steps breaking ties, then the order ``step`` gives (Dijkstra);
    empty when there is none or they are the same."""
    if source == target:
        return []
    return least_chains(source, step, target=target).get(target, [])


def least_chains(source: N, step: Callable[[N], Iterable[tuple[N, float]]], *, max_hops: int | None = None,
                 target: N | None = None, expand: Callable[[list[N]], bool] | None = None) -> dict[N, list[N]]:
    """For every node within ``max_hops`` steps of ``source`` (any number: None), the chain from
    ``source`` to it as :func:`least_chain` chooses it (``source`` itself: ``[source]``); with a
    ``target``, the search stops once it is reached. ``expand``: whether to walk on from a node,
    given its chain (a node it refuses is still reached; by default every node is walked from)."""
    best: dict[N, tuple[float, int, tuple[int, ...]]] = {source: (0.0, 0, ())}
    parent: dict[N, N] = {}
    done: dict[N, list[N]] = {}
    heap: list[tuple[float, int, tuple[int, ...], int, N]] = [(0.0, 0, (), 0, source)]
    counter = 1
    while heap:
        cost, hops, order, _, here = heapq.heappop(heap)
        if here in done:
            continue
        chain = [here]
        while chain[-1] != source:
            chain.append(parent[chain[-1]])
        done[here] = chain[::-1]
        if here == target or (max_hops is not None and hops >= max_hops):
            if here == target:
                break
            continue
        if expand is not None and here != source and not expand(done[here]):
            continue
        for rank, (nxt, c) in enumerate(step(here)):
            if nxt in done:
                continue
            key = (round(cost + c, 12), hops + 1, (*order, rank))  # rounded: equal sums tie
            if nxt not in best or key < best[nxt]:
                best[nxt], parent[nxt] = key, here
                heapq.heappush(heap, (key[0], key[1], key[2], counter, nxt))
                counter += 1
    return done


def part_cycle(edges: dict[N, set[N]], key: Callable[[N], str] = str) -> N | None:
    """The first node by ``key`` of a cycle of part -> whole ``edges``, or None (the first, so that
    a message naming it does not depend on the order the edges were read in)."""
    state: dict[N, int] = {}
    for start in list(edges):
        if state.get(start):
            continue
        stack = [(start, iter(edges.get(start, ())))]
        state[start] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                state[node] = 2
                stack.pop()
            elif state.get(nxt) == 1:
                path = [n for n, _ in stack]
                return min(path[path.index(nxt):], key=key)
            elif not state.get(nxt):
                state[nxt] = 1
                stack.append((nxt, iter(edges.get(nxt, ()))))
    return None


@dataclass(frozen=True, eq=False)
class Inconsistency:
    """A relation whose vector disagrees with a chain of other relations between the same objects."""

    relation: Relation
    chain: tuple[Relation, ...]
    composed: np.ndarray

    def describe(self) -> str:
        """Both values and where they came from, in words."""
        way = ", ".join(c.describe() for c in self.chain)
        return (f"{self.relation.describe()} disagrees with {format_vector(self.composed)} composed along "
                f"{way}")


def inconsistencies(relations: Sequence[Relation], orient: Callable[[str, str], Relation],
                    tolerance: float = 1e-6) -> list[Inconsistency]:
    """For each topographic relation of ``relations``, the shortest chain of the others between its
    two objects, where the chain's composed vector differs from it by more than ``tolerance`` (any
    component). ``orient(a, b)`` gives the relation between ``a`` and ``b`` oriented from ``a``.
    ``tolerance`` must be a finite number of 0 or more (:class:`~agrikb.errors.InputError`)."""
    if not math.isfinite(tolerance) or tolerance < 0:
        raise InputError(f"tolerance must be a finite number of metres, 0 or more, got {tolerance!r}")
    adjacency: dict[str, list[tuple[str, int]]] = {}
    for i, r in enumerate(relations):
        adjacency.setdefault(r.source, []).append((r.target, i))
        adjacency.setdefault(r.target, []).append((r.source, i))
    found = []
    for i, r in enumerate(relations):
        if r.vector is None:
            continue
        parent: dict[str, tuple[str, int]] = {r.source: (r.source, -1)}
        todo = deque([r.source])
        while todo and r.target not in parent:
            here = todo.popleft()
            for other, j in sorted(adjacency.get(here, [])):
                if j != i and other not in parent:
                    parent[other] = (here, j)
                    todo.append(other)
        if r.target not in parent:
            continue
        chain, node = [], r.target
        while node != r.source:
            prev, _ = parent[node]
            chain.append(orient(prev, node))
            node = prev
        chain.reverse()
        composed = sum((c.vector for c in chain if c.vector is not None), np.zeros(3))
        if float(np.max(np.abs(composed - r.vector))) > tolerance:
            found.append(Inconsistency(r, tuple(chain), composed))
    return found
