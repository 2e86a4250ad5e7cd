"""A disk world model used in place (agrikb.kb.disk): the closure kept with its fingerprint and used
when it matches, and a transaction or a closure that a killed process left unfinished never taken
for a whole one."""

from __future__ import annotations

import logging
import signal
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pyoxigraph as ox
import pytest
from rdflib import BNode

from agrikb import Nominal, WorldModel
from agrikb.kb.disk import DiskStore
from agrikb.kb.world import ASSERTED, INFERRED, ONTOLOGY
from agrikb.resources import ontology_fingerprint

from ..data import PLANT, PRIOR


def _made(db: Path) -> dict:
    """A disk world model of the thesis' plant, closed; its statements without blank nodes."""
    world = WorldModel.open(f"disk:{db}", create=True)
    world.load_files([PRIOR, PLANT])
    world.ensure_inferred()
    seen = _plain(world)
    world.close()
    return seen


def _plain(world: WorldModel) -> dict:
    return {g: {t for t in world.graph(g) if not any(isinstance(x, BNode) for x in t)} for g in (ASSERTED, INFERRED)}


def _meta(db: Path, key: str, value: str | None) -> None:
    """Set (or with None remove) one of the store's own records, as another program could."""
    store = ox.Store(str(db))
    subject, predicate = ox.NamedNode(f"urn:agrikb:{key}"), ox.NamedNode("urn:agrikb:fingerprint")
    for q in list(store.quads_for_pattern(subject, predicate, None, ox.NamedNode("urn:agrikb:meta"))):
        store.remove(q)
    if value is not None:
        store.add(ox.Quad(subject, predicate, ox.Literal(value), ox.NamedNode("urn:agrikb:meta")))
    store.flush()
    del store


def test_a_reopened_world_model_uses_its_stored_closure_and_answers_as_a_fresh_one(tmp_path: Path) -> None:
    before = _made(tmp_path / "db")
    world = WorldModel.open(f"disk:{tmp_path / 'db'}")
    assert world.closure_reused and not world.pending_inference()
    assert _plain(world) == before
    fresh = WorldModel()
    fresh.load_files([PRIOR, PLANT])
    fresh.ensure_inferred()
    assert _plain(world) == _plain(fresh), "the kept closure is the closure"
    assert world.parts("plant") == fresh.parts("plant")
    world.close()


def test_a_value_kept_and_a_new_object_forgotten_then_kept_again(tmp_path: Path) -> None:
    _made(tmp_path / "db")
    world = WorldModel.open(f"disk:{tmp_path / 'db'}")
    store = world.store
    assert isinstance(store, DiskStore) and store.closure_fingerprint() is not None
    world.set_relation("peduncle", "truss", [1.0, -1.0, -0.4], Nominal("a new survey"))
    assert store.closure_fingerprint() is not None, "a new value changes no inferred statement"
    world.add_object("truss-9", "Truss")
    assert store.closure_fingerprint() is None, "a new object does"
    assert world.query("ASK { <https://w3id.org/agrikb/id/truss-9> a <https://w3id.org/agrikb/ontology#PlantOrgan> }"
                       ).askAnswer
    assert store.closure_fingerprint() is not None, "a query brought it up to date, and it is kept again"
    world.close()
    again = WorldModel.open(f"disk:{tmp_path / 'db'}")
    assert again.closure_reused and "truss-9" in again.objects()
    again.close()


def test_a_changed_ontology_is_replaced_and_the_closure_computed_again_once(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    db = tmp_path / "db"
    before = _made(db)
    _meta(db, "ontology", "an older agrikb's")
    with caplog.at_level(logging.WARNING, logger="agrikb"):
        world = WorldModel.open(f"disk:{db}")
    assert not world.closure_reused
    assert [r.getMessage() for r in caplog.records] == [
        "the stored ontology is not this agrikb's: replaced by it, and the closure computed again"]
    assert world.store.ontology_fingerprint() == ontology_fingerprint()  # type: ignore[attr-defined]
    world.ensure_inferred()  # what the first query does
    assert len(world.graph(ONTOLOGY)) > 0 and _plain(world) == before
    world.close()
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="agrikb"):
        again = WorldModel.open(f"disk:{db}")
    assert again.closure_reused and caplog.records == [], "once"
    again.close()


def test_a_closure_whose_fingerprint_does_not_match_is_never_used(tmp_path: Path,
                                                                    caplog: pytest.LogCaptureFixture) -> None:
    db = tmp_path / "db"
    before = _made(db)
    _meta(db, "closure", "another reasoner's")
    store = ox.Store(str(db))  # and a closure that is not this reasoner's: some of it missing
    inferred = ox.NamedNode(str(INFERRED))
    for q in list(store.quads_for_pattern(None, None, None, inferred))[::2]:
        store.remove(q)
    store.flush()
    del store
    with caplog.at_level(logging.WARNING, logger="agrikb"):
        world = WorldModel.open(f"disk:{db}")
    assert not world.closure_reused
    assert "the stored closure was computed from another ontology, reasoner or agrikb" in caplog.text
    world.ensure_inferred()
    assert _plain(world) == before, "computed again, whole"
    world.close()


KILLED = textwrap.dedent("""
    import os, signal, sys
    from agrikb import Nominal, WorldModel
    from agrikb.kb.disk import DiskStore
    world = WorldModel.open("disk:" + sys.argv[1])
    if sys.argv[2] == "transaction":
        with world.transaction():
            world.add_object("truss-9", "Truss")
            world.set_relation("peduncle", "truss-9", [0.1, 0.0, -0.2], Nominal("a guess"))
            world.set_relation("peduncle", "truss", [9.0, 9.0, 9.0], Nominal("a guess"))
            os.kill(os.getpid(), signal.SIGKILL)
    # the closure: written by the reasoner but never recorded as whole
    world.add_object("truss-9", "Truss")
    def die(self, fingerprint):
        os.kill(os.getpid(), signal.SIGKILL)
    DiskStore.keep_closure = die
    world.ensure_inferred()
""")


def test_sigkill_inside_a_transaction_is_rolled_back_at_the_next_open(tmp_path: Path) -> None:
    db = tmp_path / "db"
    _made(db)
    world = WorldModel.open(f"disk:{db}")
    snapshot, commits = world.snapshot(), world.store.commits()
    world.close()
    child = subprocess.run([sys.executable, "-c", KILLED, str(db), "transaction"], capture_output=True, text=True,
                           timeout=120)
    assert child.returncode == -signal.SIGKILL, child.stderr
    world = WorldModel.open(f"disk:{db}")
    store = world.store
    assert isinstance(store, DiskStore) and store.recovered > 0
    assert world.snapshot() == snapshot and store.commits() == commits
    assert "truss-9" not in world.objects() and world.relation("peduncle", "truss").vector.tolist() == [1.0, -1.0, -0.5]
    world.close()
    again = WorldModel.open(f"disk:{db}")
    assert again.store.recovered == 0, "rolled back once"  # type: ignore[attr-defined]
    again.close()


def test_a_closure_a_killed_process_did_not_record_is_computed_again(tmp_path: Path) -> None:
    db = tmp_path / "db"
    _made(db)
    child = subprocess.run([sys.executable, "-c", KILLED, str(db), "closure"], capture_output=True, text=True,
                           timeout=120)
    assert child.returncode == -signal.SIGKILL, child.stderr
    world = WorldModel.open(f"disk:{db}")
    assert not world.closure_reused and "truss-9" in world.objects(), "the committed object, its closure again"
    fresh = WorldModel()
    fresh.load_files([PRIOR, PLANT])
    fresh.add_object("truss-9", "Truss")
    fresh.ensure_inferred()
    assert _plain(world) == _plain(fresh)
    world.close()


def test_a_large_file_goes_into_an_empty_disk_store_in_bulk_and_gives_the_ordinary_world(tmp_path: Path) -> None:
    from agrikb.kb.loading import bulk
    from agrikb.sim.generate import generate
    from agrikb.sim.scenario import SimClock

    from .loading.test_bulk import contents

    greenhouse = generate(tmp_path / "gh.ttl", 6, seed=2, progress=False)
    world = WorldModel.open(f"disk:{tmp_path / 'db'}", create=True, clock=SimClock())
    assert bulk.applies(world, "turtle"), "an empty disk store takes a file in bulk"
    world.load(greenhouse, bulk=True)
    on_disk = contents(world)
    world.close()
    ordinary = WorldModel(clock=SimClock())
    ordinary.load(greenhouse, bulk=False)
    assert on_disk == contents(ordinary)
    again = WorldModel.open(f"disk:{tmp_path / 'db'}")
    assert again.closure_reused and again.store.commits() == 2  # type: ignore[attr-defined]  # ontology, import
    again.close()


def _two_files(tmp_path: Path) -> tuple[Path, Path]:
    """A generated greenhouse, and more plants of it in a second file that goes in bulk by default."""
    from agrikb.kb.loading import bulk
    from agrikb.sim.generate import generate

    first = generate(tmp_path / "gh.ttl", 4, seed=2, progress=False)
    more = generate(tmp_path / "more.ttl", 24, seed=3, progress=False, header=False, first=4)
    assert more.stat().st_size >= bulk.BULK_BYTES
    return first, more


def _bulk_outcomes(monkeypatch: pytest.MonkeyPatch) -> list[object]:
    """What each call of the bulk loader gave: True (it wrote the file), False (it handed the file
    to the ordinary loader), or the name of the error it raised."""
    from agrikb.kb.loading import bulk

    seen: list[object] = []
    real = bulk.load

    def spy(*args: Any) -> bool:
        try:
            done = real(*args)
        except Exception as e:
            seen.append(type(e).__name__)
            raise
        seen.append(done)
        return done

    monkeypatch.setattr(bulk, "load", spy)
    return seen


def _logs(world: WorldModel) -> list[str]:
    return [g.value for g in world.store.oxigraph.named_graphs()  # type: ignore[attr-defined]
            if g.value.startswith("urn:agrikb:undo:")]


def test_a_file_goes_in_bulk_into_a_disk_store_that_holds_a_world_and_gives_the_ordinary_world(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from agrikb.kb.loading import bulk
    from agrikb.sim.scenario import SimClock

    from .loading.test_bulk import contents

    first, more = _two_files(tmp_path)
    world = WorldModel.open(f"disk:{tmp_path / 'db'}", create=True, clock=SimClock())
    world.load(first, bulk=False)
    world.ensure_inferred()
    world.close()
    world = WorldModel.open(f"disk:{tmp_path / 'db'}", clock=SimClock())
    assert world.closure_reused and bulk.applies(world, "turtle"), "a disk store that holds a world takes a bulk load"
    commits = world.store.commits()  # type: ignore[attr-defined]
    outcomes = _bulk_outcomes(monkeypatch)
    world.load(more, bulk=True)
    assert outcomes == [True], "the bulk loader wrote the file"
    on_disk = contents(world)
    assert not _logs(world), "the undo log goes once the import is whole"
    world.close()
    ordinary = WorldModel(clock=SimClock())
    ordinary.load(first, bulk=False)
    ordinary.load(more, bulk=False)
    assert on_disk == contents(ordinary)
    again = WorldModel.open(f"disk:{tmp_path / 'db'}")
    assert again.closure_reused, "the closure computed by the import is kept"
    assert again.store.commits() == commits + 1 and again.store.recovered == 0  # type: ignore[attr-defined]
    assert "tomato-p27-0-0" in again.parts("greenhouse")
    again.close()


REFUSED = {  # what the second file adds: refused before anything is written, or by the checks after writing
    "a part cycle": "<https://w3id.org/agrikb/id/stem-p4>",
    "a part of a frame": "<https://w3id.org/agrikb/ontology#WorldFrame>",
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_a_refused_bulk_import_leaves_a_disk_store_that_held_a_world_as_it_was(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, case: str) -> None:
    from agrikb.errors import IntegrityError
    from agrikb.sim.scenario import SimClock

    first, more = _two_files(tmp_path)
    world = WorldModel.open(f"disk:{tmp_path / 'db'}", create=True, clock=SimClock())
    world.load(first, bulk=False)
    world.ensure_inferred()
    before, commits = _plain(world), world.store.commits()  # type: ignore[attr-defined]
    bad = tmp_path / "bad.ttl"
    bad.write_text(more.read_text() + "\n<https://w3id.org/agrikb/id/plant-p4> "
                   f"<https://w3id.org/agrikb/ontology#partOf> {REFUSED[case]} .\n")
    outcomes = _bulk_outcomes(monkeypatch)
    with pytest.raises(IntegrityError):
        world.load(bad, bulk=True)
    assert outcomes == ["IntegrityError"], "the bulk loader refused it"
    assert not _logs(world)
    world.ensure_inferred()
    assert _plain(world) == before and world.store.commits() == commits  # type: ignore[attr-defined]
    world.close()
    again = WorldModel.open(f"disk:{tmp_path / 'db'}")
    assert again.store.recovered == 0 and again.closure_reused  # type: ignore[attr-defined]
    assert _plain(again) == before
    again.close()


KILLED_PARTWAY = textwrap.dedent("""
    import os, signal, sys, time
    from agrikb.cli import main
    from agrikb.kb import bulkwrite
    bulkwrite.CHUNK = 500
    real = bulkwrite.QuadWriter._flush
    seen = {"log": 0, "data": 0}
    def flush(self):
        if self._lines:
            kind = "log" if "urn:agrikb:undo:" in self._lines[0] else "data"
            seen[kind] += 1
            if kind == sys.argv[3] and seen[kind] == 3:  # two chunks of this pass handed over before
                time.sleep(0.5)
                os.kill(os.getpid(), signal.SIGKILL)
        real(self)
    bulkwrite.QuadWriter._flush = flush
    main(["load", "--store", "disk:" + sys.argv[1], sys.argv[2]])
""")


@pytest.mark.parametrize("when", ["log", "data", "whole"])
def test_sigkill_inside_a_bulk_import_into_a_store_that_held_a_world_rolls_it_back(tmp_path: Path,
                                                                                   when: str) -> None:
    first, more = _two_files(tmp_path)
    db = tmp_path / "db"
    world = WorldModel.open(f"disk:{db}", create=True)
    world.load(first, bulk=False)
    world.ensure_inferred()
    before = _plain(world)
    world.close()
    # killed writing the undo log, writing the data, or with every statement written (not committed)
    args = [KILLED_IMPORT, str(db), str(more)] if when == "whole" else [KILLED_PARTWAY, str(db), str(more), when]
    child = subprocess.run([sys.executable, "-c", *args], capture_output=True, text=True, timeout=300)
    assert child.returncode == -signal.SIGKILL, child.stderr
    world = WorldModel.open(f"disk:{db}")
    # nothing of the world was written yet while the log was
    assert (world.store.recovered > 0) == (when != "log")  # type: ignore[attr-defined]
    assert not world.closure_reused, "the closure the import rewrote is computed again"
    assert not _logs(world)
    world.ensure_inferred()
    assert _plain(world) == before
    world.close()


KILLED_IMPORT = textwrap.dedent("""
    import os, signal, sys
    from agrikb.cli import main
    from agrikb.kb import integrity
    def die(*args, **kwargs):  # every statement written, the import not yet whole
        os.kill(os.getpid(), signal.SIGKILL)
    integrity.failures_of_selects = die
    main(["load", "--store", "disk:" + sys.argv[1], sys.argv[2]])
""")


def test_sigkill_inside_a_bulk_import_leaves_a_store_refused_until_dropped(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from agrikb.cli import main
    from agrikb.errors import InputError
    from agrikb.kb.loading import bulk
    from agrikb.sim.generate import generate

    db, big = tmp_path / "db", tmp_path / "g.ttl"
    generate(big, 20, seed=1, progress=False)
    assert big.stat().st_size >= bulk.BULK_BYTES, "a load in bulk by default"
    child = subprocess.run([sys.executable, "-c", KILLED_IMPORT, str(db), str(big)], capture_output=True, text=True,
                           timeout=300)
    assert child.returncode == -signal.SIGKILL, child.stderr
    with pytest.raises(InputError, match="an import into this disk store did not finish"):
        WorldModel.open(f"disk:{db}")
    assert main(["query", "ASK { ?s ?p ?o }", "--store", f"disk:{db}"]) == 2
    [line] = capsys.readouterr().err.splitlines()
    assert line.endswith(f"`agrikb load --store disk:{db} --drop-incomplete FILE` drops it and imports again")
    assert main(["load", "--store", f"disk:{db}", "--drop-incomplete", str(big)]) == 0
    world = WorldModel.open(f"disk:{db}")
    assert world.closure_reused and "tomato-p19-0-0" in world.parts("greenhouse")
    world.close()


def test_a_log_a_finished_transaction_left_undoes_nothing_later(tmp_path: Path) -> None:
    db = tmp_path / "db"
    _made(db)
    world = WorldModel.open(f"disk:{db}")
    world.add_object("truss-8", "Truss")  # committed
    world.close()
    store = ox.Store(str(db))  # as if the process died after the commit point, before clearing its log
    kept = next(q for q in store.quads_for_pattern(ox.NamedNode("https://w3id.org/agrikb/id/truss-8"), None, None,
                                                   ox.NamedNode(str(ASSERTED))))
    store.add(ox.Quad(kept.subject, kept.predicate, kept.object,
                      ox.NamedNode(f"urn:agrikb:undo:absent:{ASSERTED}")))
    store.flush()
    del store
    child = subprocess.run([sys.executable, "-c", KILLED, str(db), "transaction"], capture_output=True, text=True,
                           timeout=120)
    assert child.returncode == -signal.SIGKILL, child.stderr
    world = WorldModel.open(f"disk:{db}")
    assert world.store.recovered > 0  # type: ignore[attr-defined]
    assert kept in world.store.oxigraph, "the committed statement stays: the old log was not this transaction's"  # type: ignore[attr-defined]
    world.close()


def test_a_query_inside_a_transaction_sees_the_world_not_the_undo_log(tmp_path: Path) -> None:
    _made(tmp_path / "db")
    world = WorldModel.open(f"disk:{tmp_path / 'db'}")
    peduncle_truss = "ASK { ?r <https://w3id.org/agrikb/ontology#attachedTo> ?o }"
    with world.transaction():
        world.disconnect("truss", "peduncle")
        assert not world.query(peduncle_truss.replace("?r", "<https://w3id.org/agrikb/id/truss>")).askAnswer
        assert not world.query("ASK { GRAPH ?g { ?s ?p ?o } FILTER (STRSTARTS(STR(?g), 'urn:agrikb:undo')) }"
                               ).askAnswer
        assert not world.query("ASK { ?s <urn:agrikb:count> ?n }").askAnswer
    world.close()


def test_a_failed_transaction_keeps_the_stores_own_records_too(tmp_path: Path) -> None:
    store = DiskStore(tmp_path / "db", create=True)
    store.claim("alice")
    commits = store.commits()
    with pytest.raises(RuntimeError), store.transaction():
        store.claim("bob")
        raise RuntimeError("the transaction fails")
    assert store.owner() == "alice" and store.commits() == commits
    store.claim("carol")
    store.close()
    again = DiskStore(tmp_path / "db")
    assert again.owner() == "carol" and again.recovered == 0
    again.close()
