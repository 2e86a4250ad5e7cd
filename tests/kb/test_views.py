"""A shared view's copy of the world: read whole in one stream where the server keeps every value,
kept on disk when the spec says ``view=DIR`` (closed by the reasoner in parts), and made whole by
the change feed whatever was committed while it was read."""

from __future__ import annotations

import io
import logging
from pathlib import Path

import pytest

from agrikb import Measured, WorldModel
from agrikb.errors import InputError, StoreUnavailableError
from agrikb.kb import reasoning
from agrikb.kb.store import VIEW_MARK, MirrorStore
from agrikb.kb.world import ASSERTED, PROVENANCE
from agrikb.sim.generate import generate
from agrikb.skills.library import SKILL

from ..conftest import Server, free_port
from .test_store import PRIOR, fresh, invariants


def _whole_reads(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.getMessage() for r in caplog.records if "read the whole world model again" in r.getMessage()]


def _mirror(world: WorldModel) -> MirrorStore:
    store = world.store
    assert isinstance(store, MirrorStore)
    return store


def test_a_view_on_disk_holds_what_a_view_in_memory_holds(sparql_server: Server, tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    """The copy on disk is closed in parts (small ones here, so that there are many), differentially
    against the closure of the copy in memory, and follows the feed as that one does."""
    monkeypatch.setattr(reasoning, "PART", 700)
    writer = WorldModel.open(sparql_server.spec, dataset="copies", create=True)
    writer.clear()
    writer.load(generate(tmp_path / "greenhouse.ttl", 12, progress=False))
    on_disk = WorldModel.open(sparql_server.store_spec(view=str(tmp_path / "view")), dataset="copies",
                              writer="disk")
    in_memory = WorldModel.open(sparql_server.spec, dataset="copies", writer="memory")
    assert _mirror(on_disk).memory_bound and not _mirror(in_memory).memory_bound
    assert (tmp_path / "view" / VIEW_MARK).is_file()
    on_disk.ensure_inferred(), in_memory.ensure_inferred()
    assert on_disk.snapshot() == in_memory.snapshot()
    execution = writer.record_execution(SKILL.look, "truss-p3-1", "robot", instruments=["camera"])
    writer.set_relation("robot", "truss-p3-1", [0.5, 0.25, 1.0], Measured(execution))
    writer.disconnect("pot-p2", "ground")
    writer.add_object("leaf-p3-9", "Leaf", part_of="stem-p3")
    assert on_disk.refresh() and in_memory.refresh()
    assert not _mirror(on_disk).refreshed().whole, "the feed, on disk as in memory"
    on_disk.ensure_inferred(), in_memory.ensure_inferred()
    assert on_disk.snapshot() == in_memory.snapshot()
    on_disk.transact(lambda: on_disk.set_relation("robot", "truss-p3-1", [0.5, 0.5, 1.0], Measured(execution)))
    in_memory.refresh()
    in_memory.ensure_inferred()
    assert on_disk.snapshot() == in_memory.snapshot()
    invariants(on_disk)
    on_disk.close()
    again = WorldModel.open(sparql_server.store_spec(view=str(tmp_path / "view")), dataset="copies")
    again.ensure_inferred()
    assert again.snapshot() == in_memory.snapshot(), "a copy left by a closed view is emptied and read again"


def test_a_view_copy_goes_only_where_it_may(sparql_server: Server, tmp_path: Path) -> None:
    fresh(sparql_server.spec, "where")
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "notes.txt").write_text("mine", encoding="utf-8")
    with pytest.raises(InputError, match=r"taken: a directory that is neither empty nor a view's copy"):
        WorldModel.open(sparql_server.store_spec(view=str(taken)), dataset="where")
    assert [p.name for p in taken.iterdir()] == ["notes.txt"] and (taken / "notes.txt").read_text() == "mine"
    disk = tmp_path / "disk-store"
    made = WorldModel.open(f"disk:{disk}", create=True)
    made.load(PRIOR)
    made.close()
    with pytest.raises(InputError, match="neither empty nor a view's copy"):
        WorldModel.open(sparql_server.store_spec(view=str(disk)), dataset="where")
    assert WorldModel.open(f"disk:{disk}").has_object("truss"), "the disk store is untouched"
    a_file = tmp_path / "file"
    a_file.write_text("x", encoding="utf-8")
    with pytest.raises(InputError, match="not a directory"):
        WorldModel.open(sparql_server.store_spec(view=str(a_file)), dataset="where")
    with pytest.raises(InputError, match="view must name a directory"):
        WorldModel.open(sparql_server.spec + ("&" if "?" in sparql_server.spec else "?") + "view=", dataset="where")
    held = WorldModel.open(sparql_server.store_spec(view=str(tmp_path / "held")), dataset="where")
    with pytest.raises(InputError, match="another process has it open"):
        WorldModel.open(sparql_server.store_spec(view=str(tmp_path / "held")), dataset="where")
    assert held.has_object("truss")
    nobody = f"sparql:http://127.0.0.1:{free_port()}?timeout=0.5&view={tmp_path / 'retried'}"
    with pytest.raises(StoreUnavailableError):  # the server does not answer once the copy is open
        WorldModel.open(nobody, dataset="where")
    retried = WorldModel.open(sparql_server.store_spec(view=str(tmp_path / "retried")), dataset="where")
    assert retried.has_object("truss"), "the failed open let go of its copy"


def test_commits_made_while_a_view_reads_the_world_are_replayed_however_many(
        sparql_server: Server, caplog: pytest.LogCaptureFixture) -> None:
    """More commits than the feed's window land after the asserted graph came in and before the
    provenance does: only the replay of every one of them makes the two agree, and the view ends
    where a fresh read does, having read the world once."""
    writer = fresh(sparql_server.spec, "during")
    execution = writer.record_execution(SKILL.look, "truss", "robot", instruments=["camera"])
    store = WorldModel.open(sparql_server.spec, dataset="during", writer="reader").store
    assert isinstance(store, MirrorStore)
    asserted = store.remote_graphs[ASSERTED]
    landed = []

    def land() -> None:
        for k in range(70):
            writer.set_relation("robot", "truss", [0.01 * k, 0.0, 1.0], Measured(execution))
        writer.disconnect("peduncle", "stem")
        landed.append(True)

    read_graph, select = store.backend.read_graph, store.backend.select

    def after_the_asserted_graph(graph, into):  # type: ignore[no-untyped-def]
        streamed = read_graph(graph, into)
        if streamed and graph == asserted:
            land()  # the asserted graph came without them, the provenance comes with them
        return streamed

    def after_its_select(text, *, exact=False):  # type: ignore[no-untyped-def]
        rows = select(text, exact=exact)
        if exact and f"<{asserted}>" in text:
            land()
        return rows

    store.backend.read_graph = after_the_asserted_graph  # type: ignore[method-assign]
    store.backend.select = after_its_select  # type: ignore[method-assign]
    with caplog.at_level(logging.WARNING, logger="agrikb"):
        store.refresh(force=True)
    assert landed == [True] and store.refreshed().whole
    assert not _whole_reads(caplog), "read once, the commits replayed over it"
    view = WorldModel(store, writer="reader")
    check = WorldModel.open(sparql_server.spec, dataset="during")
    view.ensure_inferred(), check.ensure_inferred()
    assert view.snapshot() == check.snapshot()
    assert list(view.relation("robot", "truss").vector) == [0.01 * 69, 0.0, 1.0]
    invariants(view)


def test_a_whole_read_that_fails_before_every_graph_came_in_leaves_the_view_as_it_was(
        sparql_server: Server) -> None:
    writer = fresh(sparql_server.spec, "broken")
    view = WorldModel.open(sparql_server.spec, dataset="broken", writer="reader")
    view.ensure_inferred()
    before = view.snapshot()
    writer.add_object("leaf-7", "Leaf", part_of="stem")
    store = _mirror(view)
    provenance = store.remote_graphs[PROVENANCE]
    read_graph, select = store.backend.read_graph, store.backend.select

    def fails_on_provenance(graph, into):  # type: ignore[no-untyped-def]
        if graph == provenance:
            raise StoreUnavailableError("the link dropped")
        return read_graph(graph, into)

    def select_fails_on_provenance(text, *, exact=False):  # type: ignore[no-untyped-def]
        if exact and f"<{provenance}>" in text:
            raise StoreUnavailableError("the link dropped")
        return select(text, exact=exact)

    store.backend.read_graph = fails_on_provenance  # type: ignore[method-assign]
    store.backend.select = select_fails_on_provenance  # type: ignore[method-assign]
    with pytest.raises(StoreUnavailableError):
        store.refresh(force=True)
    assert view.snapshot() == before and not view.has_object("leaf-7"), "not one graph replaced"
    store.backend.read_graph, store.backend.select = read_graph, select  # type: ignore[method-assign]
    view.refresh()
    assert view.has_object("leaf-7")


def test_a_graph_is_streamed_whole_only_from_a_server_that_keeps_every_value(sparql_server: Server) -> None:
    """A server whose N-Triples keep every value (Oxigraph's) streams its graphs; one whose do not
    (Virtuoso's round a double) has them selected exactly; the copy holds the same values either
    way (the tests above)."""
    world = fresh(sparql_server.spec, "streamed")
    store = _mirror(world)
    spool = io.BytesIO()
    streams = store.backend.read_graph(store.remote_graphs[ASSERTED], spool)
    assert streams is (sparql_server.engine == "oxigraph")
    assert (b"<https://w3id.org/agrikb/id/truss>" in spool.getvalue()) is streams
