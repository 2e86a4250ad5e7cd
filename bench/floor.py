"""The floor: the decision step's data work done on plain Python dictionaries.

:class:`DictWorld` holds the world model's topographic relations, and nothing else, as a dict keyed
by (source, target) with numpy vectors, and an adjacency dict of sets. It has no provenance, no
inference, no classes, no SHACL, no transactions and no integrity checks, so it is not a world model;
it is the least work any implementation of a step must do with the same relations, and the
benchmark reports each agrikb figure as a multiple of it.
"""

from __future__ import annotations

import numpy as np

from agrikb import WorldModel
from agrikb.kb.world import shortest_chain

RELATIONS = """PREFIX agk: <https://w3id.org/agrikb/ontology#>
SELECT ?s ?t ?x ?y ?z WHERE {
  ?r a agk:TopographicRelation ; agk:source/agk:name ?s ; agk:target/agk:name ?t ; agk:x ?x ; agk:y ?y ; agk:z ?z .
}"""


class DictWorld:
    """Topographic relations in dictionaries: lookups either way (read backwards: negated), one hop,
    the shortest path (breadth first, ties broken by name, as :meth:`agrikb.WorldModel.path`), and
    derivation as the sum of the vectors along it."""

    def __init__(self) -> None:
        self.vectors: dict[tuple[str, str], np.ndarray] = {}
        self.adjacent: dict[str, set[str]] = {}

    @classmethod
    def of(cls, world: WorldModel) -> DictWorld:
        """The topographic relations of ``world`` as they are now, read with one SPARQL query."""
        floor = cls()
        for row in world.query(RELATIONS, where="bench floor"):
            floor.set_relation(str(row.s), str(row.t), np.array([float(row.x), float(row.y), float(row.z)]))
        return floor

    def __len__(self) -> int:
        return len(self.vectors)

    def relation(self, source: str, target: str) -> np.ndarray | None:
        """The vector from ``source`` to ``target``, stored either way, or None."""
        v = self.vectors.get((source, target))
        if v is not None:
            return v
        v = self.vectors.get((target, source))
        return None if v is None else -v

    def set_relation(self, source: str, target: str, vector: np.ndarray) -> None:
        """Write a relation (an existing one stored the other way is updated in its direction)."""
        if (target, source) in self.vectors:
            self.vectors[(target, source)] = -vector
        else:
            self.vectors[(source, target)] = vector
        self.adjacent.setdefault(source, set()).add(target)
        self.adjacent.setdefault(target, set()).add(source)

    def neighbours(self, name: str, excluding: set[str] | frozenset[str] = frozenset()) -> list[str]:
        """Objects one hop away, either direction, sorted by name."""
        return sorted(self.adjacent.get(name, set()) - excluding)

    def path(self, source: str, target: str) -> list[tuple[str, str]]:
        """The shortest chain of (from, to) pairs from ``source`` to ``target``; empty if none."""
        chain = shortest_chain(source, target, self.neighbours)  # the same breadth-first walk as world.path
        return list(zip(chain, chain[1:], strict=False))

    def composed(self, source: str, target: str) -> np.ndarray | None:
        """The sum of the vectors along the shortest path, or None."""
        chain = self.path(source, target)
        if not chain:
            return None
        return sum((self.relation(a, b) for a, b in chain), np.zeros(3))  # type: ignore[misc]

    def derive(self, source: str, target: str) -> np.ndarray | None:
        """Write ``source`` -> ``target`` as the composed vector (None if no path joins them)."""
        v = self.composed(source, target)
        if v is not None:
            self.set_relation(source, target, v)
        return v

    def check(self, robot: str, target: str) -> bool:
        """The move precondition of the thesis: a relation robot-target is known (a key lookup)."""
        return self.relation(robot, target) is not None

    def step(self, robot: str, target: str, interest: str, passed: frozenset[str]) -> bool:
        """The data work of one decision step, all of it at once: the precondition lookup (query A),
        one hop from the object of interest to an object not passed (D), and a path derivation
        robot-target over the shortest path (C), without writing it. A real step does one or two of
        these (and much else: provenance, SHACL, inference), so this floor is generous to agrikb."""
        known = self.check(robot, target)
        self.neighbours(interest, passed | {robot})
        self.composed(robot, target)
        return known
