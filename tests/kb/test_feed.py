"""The change feed's replay order (agrikb.kb.feed), against a server that evaluates each update on a
snapshot and applies it later, as Oxigraph does: whatever the interleaving, a view that replays the
feed (or reads the whole world where it says it cannot) ends where a fresh read of the store would."""

from __future__ import annotations

from collections import deque

from hypothesis import given, settings
from hypothesis import strategies as st
from rdflib import Literal, URIRef

from agrikb.kb.feed import WINDOW, Change, Located, decode, encode, replay_order

G = URIRef("urn:test:graph")
LOCAL = URIRef("urn:agrikb:graph:asserted")
FACTS: list[Located] = [(G, (URIRef(f"urn:test:s{k}"), URIRef("urn:test:p"), Literal(k))) for k in range(6)]


def change(n: int, removed=(), added=(), marker: str | None = None) -> Change:
    return Change(URIRef(marker or f"urn:test:commit:{n}"), n, frozenset(FACTS[k] for k in removed),
                  frozenset(FACTS[k] for k in added))


def test_commits_of_distinct_numbers_go_in_their_order() -> None:
    a, b, c = change(1, added=[0]), change(2, removed=[0]), change(3, added=[0])
    assert replay_order([], [c, a, b]) == [a, b, c]


def test_two_commits_of_one_number_that_do_not_commute_cannot_be_replayed() -> None:
    add, remove = change(4, added=[1], marker="urn:test:a"), change(4, removed=[1], marker="urn:test:b")
    assert isinstance(replay_order([], [add, remove]), str)
    assert isinstance(replay_order([], [remove], numbers=[4]), str) is False, "one read whole goes before it"
    other = change(4, added=[2], marker="urn:test:c")
    assert replay_order([], [add, other]) == [add, other]


def test_a_late_commit_must_commute_with_what_the_view_applied_after_it() -> None:
    own = change(8, added=[3], marker="urn:test:own")
    late = change(7, added=[4], marker="urn:test:late")  # numbered before the view's own, seen after it
    assert replay_order([own], [late], numbers=[8]) == [late]
    assert isinstance(replay_order([own], [change(7, removed=[3], marker="urn:test:late")], numbers=[8]), str)


def test_late_commits_of_numbers_no_other_has_go_in_their_order() -> None:
    """Two commits of other views, later than the view's own but numbered before it, that do not
    commute with each other: the later one's number was counted from the earlier one's, so they
    are replayed in order; one that commutes with neither is the view's own."""
    mine = Change(URIRef("urn:test:commit:mine"), 6, frozenset(), frozenset({FACTS[5]}), URIRef("urn:test:me"))
    b, a = change(5, removed=[0], added=[1]), change(4, added=[0])
    assert replay_order([mine], [b, a]) == [a, b]
    twin = change(4, added=[2], marker="urn:test:commit:twin")  # another commit numbered 4: then no order is known
    assert "cannot tell" in str(replay_order([mine], [b, a, twin]))


def test_a_commit_later_than_the_window_cannot_be_placed() -> None:
    assert isinstance(replay_order([], [change(3, added=[0])], horizon=5), str)


def test_the_feed_keeps_statements_exactly() -> None:
    odd = (URIRef("urn:test:s"), URIRef("urn:test:p"), Literal('a "quoted"\nline \\ and é'))
    typed = (URIRef("urn:test:s"), URIRef("urn:test:q"), Literal("1.50", datatype=URIRef(
        "http://www.w3.org/2001/XMLSchema#decimal")))
    text = encode({G: [odd, typed, "<urn:test:a> <urn:test:b> <urn:test:c> ."]})
    assert decode(text, {G: LOCAL}) == {(LOCAL, odd), (LOCAL, typed),
                                        (LOCAL, (URIRef("urn:test:a"), URIRef("urn:test:b"), URIRef("urn:test:c")))}
    assert decode(text, {}) == frozenset(), "a graph the view does not keep is left out"


class View:
    """What agrikb.kb.store.MirrorStore does with the feed, on sets."""

    def __init__(self, server: Server) -> None:
        self.server = server
        self.reload()

    def reload(self) -> None:
        self.state, self.known = set(self.server.state), set(self.server.visible)
        self.applied: deque[Change] = deque(maxlen=WINDOW)
        self.reloads = getattr(self, "reloads", -1) + 1

    def refresh(self) -> None:
        new = [c for c in self.server.visible.values() if c.marker not in self.known]
        order = replay_order(list(self.applied), new, numbers=[c.sequence for m, c in self.server.visible.items()
                                                               if m in self.known])
        if isinstance(order, str):
            self.reload()
            return
        for c in order:
            self.apply(c)

    def apply(self, c: Change) -> None:
        self.state = (self.state - c.removed) | c.added
        self.applied.append(c)
        self.known.add(c.marker)


class Server:
    """Updates evaluated on a snapshot, numbered from the counter's highest value then, applied
    later: Oxigraph's behaviour under concurrent writers."""

    def __init__(self) -> None:
        self.state: set[Located] = set()
        self.counter: set[int] = set()
        self.visible: dict[URIRef, Change] = {}


@settings(max_examples=400, deadline=None)
@given(st.data())
def test_any_interleaving_of_three_writers_ends_where_a_fresh_read_does(data: st.DataObject) -> None:
    server = Server()
    view = View(server)
    commits = data.draw(st.integers(2, 8), label="commits")
    # Writer 0 is the view itself; a writer sends a commit only once the server applied its last.
    writers = data.draw(st.lists(st.integers(0, 2), min_size=commits, max_size=commits), label="writers")
    previous = {k: max((j for j in range(k) if writers[j] == writers[k]), default=None) for k in range(commits)}
    # Each commit takes its snapshot (guards, number), then is applied; the view refreshes in between.
    events = [("snap", k) for k in range(commits)] + [("apply", k) for k in range(commits)]
    events += [("refresh", -1)] * data.draw(st.integers(0, 6), label="refreshes")
    order = data.draw(st.permutations(events))
    snapped: dict[int, Change | None] = {}
    done: set[int] = set()

    def ready(ev: tuple[str, int]) -> bool:
        kind, k = ev
        return (kind != "apply" or k in snapped) and (kind != "snap" or previous[k] is None or previous[k] in done)

    waiting: list[tuple[str, int]] = []
    for ev in order:
        waiting.append(ev)
        while (runnable := next((e for e in waiting if ready(e)), None)) is not None:
            waiting.remove(runnable)
            kind, k = runnable
            if kind == "snap":
                base = view.state if writers[k] == 0 else server.state
                removed = data.draw(st.sets(st.sampled_from(sorted(base, key=str))) if base else st.just(set()))
                added = data.draw(st.sets(st.sampled_from(FACTS)))
                ok = removed <= server.state  # the guard, on the snapshot
                number = max(server.counter, default=0) + 1
                snapped[k] = Change(URIRef(f"urn:test:commit:{k}"), number, frozenset(removed), frozenset(added),
                                    URIRef(f"urn:test:writer:{writers[k]}")) if ok else None
            elif kind == "apply":
                done.add(k)
                c = snapped[k]
                if c is not None:
                    server.state = (server.state - c.removed) | c.added
                    server.counter.add(c.sequence)
                    server.visible[c.marker] = c
                    if writers[k] == 0:
                        view.apply(c)  # the view applies its own commit once the server says it did
            else:
                view.refresh()
    assert not waiting
    view.refresh()
    assert view.state == server.state
