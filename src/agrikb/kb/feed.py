"""The change feed of a shared store: what each commit added and removed, and how a view replays it.

Each commit a view sends (:func:`agrikb.kb.backends.guarded_update`) records, in the same update, its
changes as N-Quads beside its commit marker, and a *sequence number*: one more than the highest
the commit's update found (``MAX``, then ``+ 1``, in the update's own ``WHERE``). A server that
applies updates one after the other gives each commit its own number, in the order it applied
them. One that evaluates an update's ``WHERE`` on a snapshot, as Oxigraph does, gives two updates
evaluated on the same snapshot the same number, and may apply either of them after later ones.

So a view replays the commits it has not seen in the order of their numbers, and where that order
may not be the server's it makes sure the order does not matter (:func:`replay_order`): a commit
that shares its number with another (as every commit the server applied after one of a higher
number does) must *commute* with each commit it could have been applied before or after (neither
adds what the other removes). Where one does not, or a commit's changes are not in
the feed (a large import), the view reads the whole world again; so a view always ends where a
fresh read of the store would.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import pyoxigraph as ox
from rdflib import URIRef

from .terms import Triple, from_oxigraph, to_oxigraph

#: How many of the commits it applied a view keeps, to check a late commit against; one later than
#: that cannot be placed, and the view reads the whole world again.
WINDOW = 64

Located = tuple[URIRef, Triple]  # a statement in a named graph


@dataclass(frozen=True)
class Change:
    """One commit of the feed: its marker, its sequence number, the statements (by graph) it
    removed and added, and the view that wrote it (None: not known)."""

    marker: URIRef
    sequence: int
    removed: frozenset[Located]
    added: frozenset[Located]
    writer: URIRef | None = None

    def follows(self, other: Change) -> bool:
        """Whether the server applied the two in the order of their numbers for certain: one view
        wrote both, and a view sends a commit only once the server applied its last (a view whose
        commit went unanswered takes a new writer name), and never refreshes while its own commit
        is on its way."""
        return self.writer is not None and self.writer == other.writer

    def commutes(self, other: Change) -> bool:
        """Whether applying the two in either order gives the same statements: neither adds what
        the other removes."""
        return not (self.added & other.removed or self.removed & other.added)


def encode(changes: Mapping[URIRef, Sequence[Triple | str]]) -> str:
    """``changes`` (statements by graph; a statement as rdflib terms or a line of N-Triples) as
    N-Quads text, the form the feed keeps."""
    lines = []
    for graph, triples in changes.items():
        g = str(to_oxigraph(graph))
        for t in triples:
            if isinstance(t, str):
                lines.append(f"{t.rstrip().removesuffix('.').rstrip()} {g} .")
            else:
                s, p, o = (to_oxigraph(x) for x in t)
                lines.append(f"{s} {p} {o} {g} .")
    return "\n".join(lines)


def decode(text: str, graphs: Mapping[URIRef, URIRef]) -> frozenset[Located]:
    """The statements of N-Quads ``text`` whose graph ``graphs`` maps (a remote graph to its local
    name), by their local graph."""
    out = set()
    for q in ox.parse(text.encode("utf-8"), format=ox.RdfFormat.N_QUADS):
        local = graphs.get(URIRef(q.graph_name.value)) if isinstance(q.graph_name, ox.NamedNode) else None
        if local is not None:
            out.add((local, (from_oxigraph(q.subject), from_oxigraph(q.predicate), from_oxigraph(q.object))))
    return frozenset(out)


def replay_order(applied: Sequence[Change], new: Iterable[Change], *, horizon: int | None = None,
                 numbers: Iterable[int] = ()) -> list[Change] | str:
    """The ``new`` commits in the order to apply them, or why they cannot be replayed.

    ``applied``: the commits the view applied since it last read the whole world, oldest first
    (the last :data:`WINDOW` of them); ``horizon``: the highest number of one it applied but no
    longer keeps; ``numbers``: the numbers of every commit the view reflects, those of the whole
    world it read included.

    A commit is *unordered* when another commit, new or reflected, has its number (a commit the
    server applied after one of a higher number always is); a new one is *late* when the view
    applied one of a higher number before it (its own, say). Each new commit that is unordered or
    late, and each applied one that is unordered, must commute with every other commit of
    ``applied`` and ``new`` whose number is at least its own and that another view wrote: the
    server could have applied it before or after any of them. Two new commits whose numbers no
    other commit has are the exception: a commit numbered ``m`` was counted from one numbered
    ``m - 1`` the server had applied, and that one from one numbered ``m - 2``, down to any lower
    number; a number only one commit has is that commit's, so the server applied the lower one
    first, in the order they are replayed in. The whole world the view read last
    holds what the server applied before it, so no new commit goes before any of those."""
    fresh = sorted(new, key=lambda c: (c.sequence, str(c.marker)))
    if not fresh:
        return []
    if horizon is not None and fresh[0].sequence <= horizon:
        return (f"commit {fresh[0].sequence} arrived after {WINDOW} later ones, more than this view keeps to "
                "place it")
    count = Counter(numbers)
    count.update(c.sequence for c in fresh)
    top = max((c.sequence for c in applied), default=0)
    every = [*applied, *fresh]
    new_ones = set(fresh)
    for c in every:
        if count[c.sequence] < 2 and not (c in new_ones and c.sequence < top):
            continue
        for d in every:
            if d is c or d.sequence < c.sequence or c.commutes(d) or c.follows(d):
                continue
            if c in new_ones and d in new_ones and count[c.sequence] == count[d.sequence] == 1:
                continue  # replayed now in the order of their numbers, which no other commit shares: the server's
            _, (s, p, o) = min(c.added & d.removed | c.removed & d.added, key=str)
            return (f"commits {c.sequence} and {d.sequence} were applied by the server in an order this "
                    f"view cannot tell, and one removes what the other adds ({s.n3()} {p.n3()} {o.n3()})")
    return fresh


__all__ = ["WINDOW", "Change", "Located", "decode", "encode", "replay_order"]
