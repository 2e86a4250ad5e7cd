"""Work through a dropped link: a robot whose server does not answer keeps deciding on its view, its
transactions wait in a durable outbox, and once the server answers they are committed in order and
merged with what other robots committed meanwhile (the newest value of a relation current)."""

from __future__ import annotations

import threading
import time
import urllib.parse
import urllib.request
from pathlib import Path

import pytest
from rdflib import Literal, URIRef
from rdflib.namespace import PROV

from agrikb import Nominal, WorldModel
from agrikb.errors import InputError, StoreUnavailableError
from agrikb.kb.namespace import AGK
from agrikb.kb.outbox import Outbox
from agrikb.kb.world import ASSERTED, PROVENANCE
from agrikb.resources import data_dir
from agrikb.sim.scenario import load_scenario, prepare, run_scenario
from agrikb.views.explain import explain

from ..conftest import Server
from ..proxy import Proxy

SCENARIOS = Path(str(data_dir("scenarios")))
PRIOR = SCENARIOS / "worlds" / "thesis-prior.ttl"


def prior(server: Server, dataset: str) -> WorldModel:
    """The thesis prior world, alone in ``dataset`` of ``server``."""
    world = WorldModel.open(server.spec, dataset=dataset)
    world.clear()
    world.load(PRIOR)
    return world


def spec(server: Server, link: Proxy, outbox: Path) -> str:
    return f"sparql:{link.url}{server.path}?" + urllib.parse.urlencode({**server.settings, "outbox": str(outbox)})


def test_a_malformed_outbox_is_one_clear_error_naming_its_line(tmp_path: Path) -> None:
    path = tmp_path / "outbox.jsonl"
    path.write_text('{"id": "a", "queued_at": 1, "removes": "", "adds": ""}\nnot json\n')
    with pytest.raises(InputError, match=r"outbox.jsonl:2: not a queued transaction"):
        Outbox(path)


def test_a_line_cut_short_by_a_crash_is_a_transaction_that_never_returned(tmp_path: Path) -> None:
    path = tmp_path / "outbox.jsonl"
    box = Outbox(path)
    box.append({}, {URIRef("urn:g"): [(URIRef("urn:s"), URIRef("urn:p"), Literal("o"))]})
    with open(path, "a", encoding="utf-8") as f:
        f.write('{"id": "b", "queued_at": 2, "removes": "", "ad')  # killed while writing
    assert [e.id for e in Outbox(path).entries] == [box.entries[0].id]
    assert path.read_text(encoding="utf-8").endswith("\n"), "the cut line is gone from the file"


def test_a_link_dropped_for_30_s_during_a_scenario(sparql_server: Server, tmp_path: Path) -> None:
    scenario = load_scenario(SCENARIOS / "thesis-4-stem-obstruction.toml")
    expected = [s.to_json() for s in run_scenario(scenario).run.steps]
    link = Proxy(sparql_server.root)
    outbox = tmp_path / "robot" / "outbox.jsonl"
    try:
        machine = prepare(scenario, spec(sparql_server, link, outbox), replace=True)
        world = machine.world
        dropped: list[float] = []

        def cut(number: int) -> None:  # after the run's second commit, the Wi-Fi drops for 30 s
            if not dropped and number >= first + 2:
                dropped.append(time.monotonic())
                link.down()
                threading.Timer(30.0, link.up).start()

        first = world.store.commits()
        world.store.commit_hooks.append(cut)  # type: ignore[attr-defined]
        steps = run_scenario(scenario, machine).run.steps
        assert dropped, "the link dropped during the run"
        assert [{k: v for k, v in s.to_json().items() if k != "link"} for s in steps] == expected, \
            "the robot decided on its view as it would have with the link up"
        queued = [s.link for s in steps if s.link]
        assert queued and queued[-1]["queued"] > 0, "the trace says what waits"
        waiting = len(Outbox(outbox))
        assert waiting == queued[-1]["queued"], "each one on disk before its transaction returned"
        world.close()  # the robot restarts while the link is down

        deadline = time.monotonic() + 60
        while link.server is None and time.monotonic() < deadline:
            time.sleep(0.2)
        again = WorldModel.open(spec(sparql_server, link, outbox), dataset=scenario.name)  # flushes at open
        report = again.store.link_report()
        assert report is not None and report["committed"] == waiting and report["queued"] == 0
        assert 25.0 <= report["waited_s"] <= 60.0, "waited about as long as the link was down"
        assert not outbox.exists(), "nothing left to send"
        fresh = WorldModel.open(sparql_server.spec, dataset=scenario.name)
        assert again.snapshot()[ASSERTED] == fresh.snapshot()[ASSERTED]
        assert fresh.relation("robot", "truss") is not None
        assert list(fresh.relation("robot", "truss").vector) == list(machine.world.relation("robot", "truss").vector)
    finally:
        link.down()


@pytest.mark.parametrize("away_at", [150.0, 110.0])
def test_a_queued_revision_merges_with_another_robots_by_time(sparql_server: Server, tmp_path: Path,
                                                               away_at: float) -> None:
    newer, older_z = ([0.0, 0.0, 4.5], 3.5) if away_at > 120.0 else ([0.0, 0.0, 3.5], 4.5)
    link = Proxy(sparql_server.root)
    outbox = tmp_path / "outbox.jsonl"
    try:
        prior(sparql_server, "merge").close()
        away = WorldModel.open(spec(sparql_server, link, outbox), dataset="merge", writer="away")
        near = WorldModel.open(sparql_server.spec, dataset="merge", writer="near")
        link.down()
        away.clock = lambda: _at(away_at)  # measured while its link is down
        away.set_relation("stem", "peduncle", [0.0, 0.0, 4.5], Nominal("away"))
        assert len(Outbox(outbox)) == 1
        near.clock = lambda: _at(120.0)  # committed while the other waits
        near.set_relation("stem", "peduncle", [0.0, 0.0, 3.5], Nominal("near"))
        link.up()
        time.sleep(0.6)  # past the outbox's first pause
        away.refresh()
        assert len(Outbox(outbox)) == 0
        check = WorldModel.open(sparql_server.spec, dataset="merge")
        g = check.graph(ASSERTED)
        rel = check.relation("stem", "peduncle")
        assert len(list(g.objects(URIRef(rel.iri), AGK.currentValue))) == 1, "one current value"
        assert list(rel.vector) == newer, "the newer measurement is current, whoever committed last"
        prov = check.graph(PROVENANCE)
        older = list(prov.subjects(AGK.z, Literal(older_z)))
        assert older and all((v, PROV.invalidatedAtTime, None) in prov for v in older), \
            "the other robot's revision is kept in the provenance, no longer current"
        [(concurrent, beside)] = check.concurrent_revisions("stem", "peduncle")
        assert concurrent in older and beside == rel.value, "the merge shows as two revisions of one value"
        text = explain(check, "stem", "peduncle")
        assert "concurrent revisions" in text and f"beside revision {check.value_record(beside).revision}" in text
        near.refresh()
        away.refresh()
        for view in (near, away):
            assert list(view.relation("stem", "peduncle").vector) == newer
    finally:
        link.down()


def _at(seconds: float):  # noqa: ANN202
    import datetime as dt

    return dt.datetime(2026, 1, 1, tzinfo=dt.UTC) + dt.timedelta(seconds=seconds)


def test_a_dataset_is_not_emptied_ahead_of_queued_transactions(sparql_server: Server, tmp_path: Path) -> None:
    link = Proxy(sparql_server.root)
    outbox = tmp_path / "outbox.jsonl"
    try:
        setup = prior(sparql_server, "ahead")
        away = WorldModel.open(spec(sparql_server, link, outbox), dataset="ahead", writer="away")
        link.down()
        away.set_relation("stem", "peduncle", [0.0, 0.0, 4.5], Nominal("away"))
        with pytest.raises(StoreUnavailableError, match=r"1 transactions wait in .*nothing was written"):
            away.clear()
        assert len(Outbox(outbox)) == 1 and away.has_object("stem"), "the queue and the view as they were"
        assert setup.refresh() is False and setup.has_object("stem"), "nor was the server's dataset touched"
    finally:
        link.down()
