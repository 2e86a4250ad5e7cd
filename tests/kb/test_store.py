"""The three stores: the same suite gives the same traces; nothing is lost or half-written on disk
after a SIGKILL; four robot processes share one world model on a live Oxigraph server without
losing an update; a server that goes away gives a clear, bounded error and corrupts nothing."""

from __future__ import annotations

import json
import logging
import random
import signal
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import pytest
from rdflib import RDF
from rdflib.namespace import PROV

from agrikb import Measured, Nominal, WorldModel
from agrikb.cli import main
from agrikb.errors import AgrikbError, InputError, StoreUnavailableError
from agrikb.kb.backends import OxigraphFile
from agrikb.kb.namespace import AGK, ID
from agrikb.kb.store import MirrorStore
from agrikb.kb.world import ASSERTED, PROVENANCE
from agrikb.resources import data_dir
from agrikb.sim.scenario import load_scenario, packaged_scenarios, prepare, run_scenario
from agrikb.skills.library import SKILL

from ..conftest import ENGINES, Server, free_port, require_engine, server
from ..proxy import Proxy

SCENARIOS = Path(str(data_dir("scenarios")))
PRIOR = SCENARIOS / "worlds" / "thesis-prior.ttl"


def traces(store: str) -> dict[str, list[dict]]:
    out = {}
    for path in packaged_scenarios():
        sc = load_scenario(path)
        res = run_scenario(sc, prepare(sc, store))
        assert res.met is not False, res.mismatches
        out[sc.name] = [s.to_json() for s in res.run.steps]
        res.world.close()
    return out


@pytest.fixture(scope="module")
def memory_traces() -> dict[str, list[dict]]:
    return traces("memory")


def test_the_suite_gives_identical_traces_on_the_rdflib_reference(memory_traces: dict) -> None:
    """rdflib's store and SPARQL engine, the reference; "memory" and "memory:oxigraph" are one store."""
    assert traces("memory:rdflib") == memory_traces


def test_the_suite_gives_identical_traces_on_disk(memory_traces: dict, tmp_path: Path) -> None:
    assert traces(f"disk:{tmp_path / 'db'}") == memory_traces


def test_the_suite_gives_identical_traces_on_a_sparql_server(memory_traces: dict, sparql_server: Server) -> None:
    assert traces(sparql_server.spec) == memory_traces


def invariants(world: WorldModel) -> None:
    """A world model with no half-applied write: every relation has one current value, which the
    provenance records with the same vector, and every generated value's activity exists."""
    a, p = world.graph(ASSERTED), world.graph(PROVENANCE)
    for rel in set(a.subjects(RDF.type, AGK.TopographicRelation)):
        values = list(a.objects(rel, AGK.currentValue))
        assert len(values) == 1, rel
        for comp in (AGK.x, AGK.y, AGK.z):
            assert list(a.objects(rel, comp)) == list(p.objects(values[0], comp)), (rel, comp)
    for value in p.subjects(RDF.type, AGK.MeasuredValue):
        execution = p.value(value, PROV.wasGeneratedBy)
        assert (execution, RDF.type, AGK.SkillExecution) in p


@pytest.fixture(params=["disk", *ENGINES])
def persistent(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    """A persistent store spec: an Oxigraph database on disk, or a live server of each engine."""
    if request.param == "disk":
        return f"disk:{tmp_path / 'db'}"
    return str(request.getfixturevalue(f"{request.param}_server").spec)


def fresh(store: str, dataset: str) -> WorldModel:
    """The thesis prior world on a cleared dataset of ``store``."""
    world = WorldModel.open(store, dataset=dataset, create=True)
    world.clear()
    world.load(PRIOR)
    return world


def test_a_world_model_survives_reopening(persistent: str) -> None:
    store = persistent
    world = fresh(store, "reopen")
    execution = world.record_execution(SKILL.look, "stem", "robot", instruments=["camera"])
    world.set_relation("robot", "stem", [2.0, 4.0, 0.0], Measured(execution))
    world.derive("robot", "truss")
    before = {g: set(world.graph(g)) for g in (ASSERTED, PROVENANCE)}
    world.close()
    again = WorldModel.open(store, dataset="reopen")
    assert {g: set(again.graph(g)) for g in (ASSERTED, PROVENANCE)} == before
    assert again.relation("robot", "truss").origin == "derived"
    assert "camera" in again.parts("robot"), "the inferred part is derived again after reopening"
    invariants(again)
    again.close()


def test_a_failed_transaction_writes_nothing(persistent: str) -> None:
    store = persistent
    world = fresh(store, "rollback")
    snapshot = world.snapshot()
    with pytest.raises(AgrikbError), world.transaction():
        world.set_relation("robot", "stem", [2.0, 4.0, 0.0], Nominal("half"))
        world.set_relation("robot", "truss", [1.0, float("nan"), 0.0], Nominal("half"))
    assert world.snapshot() == snapshot
    world.close()
    again = WorldModel.open(store, dataset="rollback")
    assert again.relation("robot", "stem") is None
    again.close()


KILLED_RUN = textwrap.dedent("""
    import os, signal, sys
    from agrikb.sim.scenario import load_scenario, prepare
    machine = prepare(load_scenario(sys.argv[1]), sys.argv[2])
    def kill_inside(n):  # the backend applied commit n; the transaction has not returned yet
        if n == int(sys.argv[3]):
            print("killed in commit", n, flush=True)
            os.kill(os.getpid(), signal.SIGKILL)
    machine.world.store.commit_hooks.append(kill_inside)
    machine.observers.append(lambda step: print(step.step, step.query, step.conclusion, flush=True))
    machine.run()
    print("finished", flush=True)
""")


def test_sigkill_inside_a_commit_loses_no_committed_update(tmp_path: Path) -> None:
    scenario = SCENARIOS / "thesis-4-stem-obstruction.toml"
    store = f"disk:{tmp_path / 'db'}"
    setup = prepare(load_scenario(scenario), store)  # the scenario's world, committed before the run
    first = setup.world.store.commits()
    setup.world.close()
    kill_at = first + 6  # the sixth commit of the run: mid-plan
    child = subprocess.run([sys.executable, "-c", KILLED_RUN, str(scenario), store, str(kill_at)],
                           capture_output=True, text=True, timeout=120)
    assert child.returncode == -signal.SIGKILL, child.stderr
    lines = [line.split() for line in child.stdout.splitlines()]
    assert lines[-1] == ["killed", "in", "commit", str(kill_at)]
    world = WorldModel.open(store, dataset="thesis-4")
    invariants(world)
    assert world.store.commits() == kill_at, "every commit up to the one it died in, and no other"
    executions = set(world.graph(PROVENANCE).subjects(RDF.type, AGK.SkillExecution))
    ran = [s for s in lines[:-1] if s[1] in ("C", "E")]  # each recorded inside the transaction it died in
    assert len(executions) == len(ran) == 6
    world.close()


FLEET_WORKER = textwrap.dedent("""
    import sys
    from agrikb import Measured, WorldModel
    from agrikb.skills.library import SKILL
    url, robot, count = sys.argv[1], sys.argv[2], int(sys.argv[3])
    world = WorldModel.open("sparql:" + url, dataset="fleet", writer=robot)
    for i in range(count):
        def detect():
            execution = world.record_execution(SKILL.look, "truss", robot, instruments=[robot + "-camera"])
            world.set_relation(robot, "truss", [float(i), 0.0, 0.0], Measured(execution))
        def move():  # a small motion: every relation of this robot shifts
            execution = world.record_execution(SKILL.move, "truss", robot)
            world.shift(robot, [0.5, 0.0, 0.0], execution=execution)
        world.transact(detect, retries=40, backoff=0.02)
        world.transact(move, retries=40, backoff=0.02)
    print("done", robot, flush=True)
""")


def test_four_robots_share_one_world_model_and_lose_no_update(sparql_server: Server) -> None:
    robots, count = [f"robot-{k}" for k in range(4)], 8
    setup = WorldModel.open(sparql_server.spec, dataset="fleet")
    setup.clear()
    setup.add_object("stem", "Stem")
    setup.add_object("truss", "Truss")
    setup.set_relation("stem", "truss", [1.0, -1.0, 3.5], Nominal("plant model"))
    for r in robots:
        setup.add_object(r, "Robot")
        setup.add_object(f"{r}-camera", "Camera", part_of=r)
    setup.close()
    procs = [subprocess.Popen([sys.executable, "-c", FLEET_WORKER, sparql_server.url, r, str(count)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for r in robots]
    for p in procs:
        out, err = p.communicate(timeout=240)
        assert p.returncode == 0, err
    world = WorldModel.open(sparql_server.spec, dataset="fleet")
    invariants(world)
    prov = world.graph(PROVENANCE)
    executions = list(prov.subjects(RDF.type, AGK.SkillExecution))
    assert len(executions) == 2 * len(robots) * count, "every robot's every detection and move is stored"
    for r in robots:
        history = world.values(r, "truss")  # newest first: shifted, measured, shifted, measured, ...
        assert len(history) == 2 * count, r
        assert [v.origin for v in history] == ["derived", "measured"] * count
        measured = [v for v in history if v.origin == "measured"]
        assert all(prov.value(v.iri, PROV.wasAttributedTo) == ID[r] for v in measured), r
        assert [float(v.vector[0]) for v in measured] == [float(i) for i in reversed(range(count))]
        assert float(history[0].vector[0]) == count - 1 - 0.5, "the last move shifted the last detection"
        assert sorted(v.revision for v in history) == list(range(1, 2 * count + 1)), "one linear chain"
        for v in history[::2]:  # each shift was made by this robot's move
            activity = prov.value(v.iri, PROV.wasGeneratedBy)
            assert prov.value(activity, PROV.wasAssociatedWith) == ID[r]
    world.close()


@pytest.mark.parametrize("engine", ENGINES)
def test_a_server_that_goes_away(engine: str, tmp_path: Path) -> None:
    require_engine(engine)
    srv = server(engine, tmp_path / "srv").start()
    store = srv.spec
    try:
        world = WorldModel.open(store, dataset="outage")
        world.clear()
        world.load(PRIOR)
        snapshot = world.snapshot()
        srv.stop()
        with pytest.raises(StoreUnavailableError, match="no answer after 3 tries .*; nothing was written") as err:
            world.set_relation("robot", "stem", [2.0, 4.0, 0.0], Nominal("during the outage"))
        assert not err.value.sent, "the connection was refused: nothing reached the server"
        assert world.snapshot() == snapshot, "the local view is as it was"
        srv.start()
        again = WorldModel.open(store, dataset="outage")
        assert again.snapshot()[ASSERTED] == snapshot[ASSERTED]
        assert again.relation("robot", "stem") is None
        again.set_relation("robot", "stem", [2.0, 4.0, 0.0], Nominal("after the outage"))
        invariants(again)
    finally:
        srv.stop()


def test_the_command_line_says_when_the_server_is_unreachable(capsys: pytest.CaptureFixture) -> None:
    url = f"http://127.0.0.1:{free_port()}"
    code = main(["scenarios", "run", str(SCENARIOS / "thesis-1-no-disturbance.toml"), "--store", f"sparql:{url}"])
    err = capsys.readouterr().err
    assert code == 2
    assert "no answer after 3 tries" in err and "Traceback" not in err  # bounded: three tries, then one line


@pytest.mark.parametrize("spec", ["disk:", "sparql:ftp://x", "cloud:somewhere", "memory:x"])
def test_bad_store_specs(spec: str) -> None:
    with pytest.raises(InputError):
        WorldModel.open(spec)


def test_json_trace_is_the_same_through_the_command_line_on_disk(tmp_path: Path, capsys) -> None:
    scenario = str(SCENARIOS / "thesis-3-spatial-occlusion.toml")
    assert main(["scenarios", "run", scenario, "--json"]) == 0
    on_memory = json.loads(capsys.readouterr().out)
    assert main(["scenarios", "run", scenario, "--json", "--store", f"disk:{tmp_path / 'db'}"]) == 0
    on_disk = json.loads(capsys.readouterr().out)
    assert on_disk["steps"] == on_memory["steps"]


def test_a_stale_writer_gets_a_conflict_and_transact_retries(sparql_server: Server) -> None:
    from agrikb.errors import ConflictError

    store = sparql_server.spec
    first = WorldModel.open(store, dataset="conflict", writer="first")
    first.clear()
    first.load(PRIOR)
    second = WorldModel.open(store, dataset="conflict", writer="second")
    first.set_relation("stem", "peduncle", [0.0, 0.0, 4.1], Nominal("first"))
    stale = second.snapshot()
    with pytest.raises(ConflictError):
        second.set_relation("stem", "peduncle", [0.0, 0.0, 3.9], Nominal("second"))
    assert second.snapshot() == stale, "the refused transaction left the local view as it was"
    second.transact(lambda: second.set_relation("stem", "peduncle", [0.0, 0.0, 3.9], Nominal("second")))
    check = WorldModel.open(store, dataset="conflict")
    assert [round(float(v.vector[2]), 6) for v in check.values("stem", "peduncle")] == [3.9, 4.1, 4.0]
    invariants(check)


def test_writes_whose_sizes_cancel_out_are_still_seen(sparql_server: Server) -> None:
    store = sparql_server.spec
    first = fresh(store, "cancel")
    watcher = WorldModel.open(store, dataset="cancel")
    first.disconnect("peduncle", "stem")
    first.add_object("extra", "Leaf")
    assert watcher.refresh() is True
    assert watcher.has_object("extra") and watcher.relation("peduncle", "stem", "topological") is None


def test_a_broken_scenario_does_not_replace_the_stored_run(tmp_path: Path, capsys) -> None:
    store = f"disk:{tmp_path / 'runs'}"
    good = SCENARIOS / "thesis-2-visual-occlusion.toml"
    assert main(["scenarios", "run", str(good), "--store", store]) == 0
    broken_world = tmp_path / "task.ttl"
    broken_world.write_text((SCENARIOS / "worlds" / "thesis-task.ttl").read_text() + "\n:oops agk:actions (\n")
    text = good.read_text().replace('"worlds/thesis-prior.ttl", "worlds/thesis-task.ttl"',
                                    f'"{SCENARIOS}/worlds/thesis-prior.ttl", "{broken_world}"')
    bad = tmp_path / "thesis-2.toml"
    bad.write_text(text)
    assert main(["scenarios", "run", str(bad), "--store", store]) == 2
    capsys.readouterr()
    world = WorldModel.open(store, dataset="thesis-2")
    assert world.relation("robot", "truss") is not None, "the earlier run is still there"
    world.close()


def test_a_read_does_not_create_a_disk_store(tmp_path: Path, capsys) -> None:
    typo = tmp_path / "typo.db"
    assert main(["query", "ASK { ?s ?p ?o }", "--store", f"disk:{typo}"]) == 2
    assert "no such disk store" in capsys.readouterr().err and not typo.exists()
    with pytest.raises(InputError, match="no such disk store"):
        WorldModel.open(f"disk:{typo}")
    assert not typo.exists()


def test_a_mistyped_dataset_creates_no_subdirectory(tmp_path: Path, capsys) -> None:
    store = f"disk:{tmp_path / 'db'}"
    assert main(["load", str(PRIOR), "--store", store, "--dataset", "gh1"]) == 0
    assert main(["query", "ASK { ?s ?p ?o }", "--store", store, "--dataset", "gh2"]) == 2
    assert sorted(p.name for p in (tmp_path / "db").iterdir()) == ["gh1"]
    assert main(["query", "ASK { ?s a <https://w3id.org/agrikb/ontology#Stem> }", "--store", store,
                 "--dataset", "gh1"]) == 0
    capsys.readouterr()


def test_load_and_the_api_create_a_disk_store_when_asked(tmp_path: Path) -> None:
    world = WorldModel.open(f"disk:{tmp_path / 'new'}", create=True)
    world.load(PRIOR)
    world.close()
    again = WorldModel.open(f"disk:{tmp_path / 'new'}")
    assert again.has_object("truss")
    again.close()


def test_a_read_only_disk_store_answers_queries_and_refuses_writes(tmp_path: Path) -> None:
    world = WorldModel.open(f"disk:{tmp_path / 'db'}", create=True)
    world.load(PRIOR)
    world.close()
    frozen = WorldModel(MirrorStore(OxigraphFile(tmp_path / "db", read_only=True)))
    assert frozen.has_object("truss") and frozen.relation("peduncle", "truss") is not None
    before = frozen.snapshot()
    with pytest.raises(InputError, match="open read-only; nothing was written"):
        frozen.set_relation("robot", "stem", [2.0, 4.0, 0.0], Nominal("a survey"))
    assert frozen.snapshot() == before
    frozen.close()


def test_load_of_several_files_is_one_transaction(persistent: str, tmp_path: Path, capsys) -> None:
    truncated = tmp_path / "trunc.ttl"
    truncated.write_text(PRIOR.read_text(encoding="utf-8")[:400], encoding="utf-8")
    plant = SCENARIOS / "worlds" / "thesis-plant.ttl"
    assert main(["load", str(PRIOR), "--store", persistent, "--dataset", "atomic"]) == 0
    before = WorldModel.open(persistent, dataset="atomic")
    objects = before.objects()
    before.close()
    assert main(["load", str(plant), str(truncated), "--store", persistent, "--dataset", "atomic"]) == 2
    assert "trunc.ttl" in capsys.readouterr().err
    after = WorldModel.open(persistent, dataset="atomic")
    assert after.objects() == objects, "the first file was not kept"
    after.close()


def test_a_scenario_run_leaves_a_dataset_it_did_not_make_alone(persistent: str, tmp_path: Path, capsys) -> None:
    text = (SCENARIOS / "thesis-1-no-disturbance.toml").read_text(encoding="utf-8")
    text = text.replace('name = "thesis-1"', 'name = "left-alone"').replace('"worlds/', f'"{SCENARIOS}/worlds/')
    scenario = tmp_path / "left-alone.toml"
    scenario.write_text(text, encoding="utf-8")
    # Another robot's world model happens to live in a dataset of the scenario's name.
    assert main(["load", str(PRIOR), str(SCENARIOS / "worlds" / "thesis-plant.ttl"), "--store", persistent,
                 "--dataset", "left-alone"]) == 0
    theirs = WorldModel.open(persistent, dataset="left-alone")
    before = theirs.snapshot()
    theirs.close()
    assert main(["scenarios", "run", str(scenario), "--store", persistent]) == 2
    assert "did not make for this scenario; nothing was changed (--replace overwrites it)" in capsys.readouterr().err
    again = WorldModel.open(persistent, dataset="left-alone")
    assert again.snapshot() == before
    again.close()
    assert main(["scenarios", "run", str(scenario), "--store", persistent, "--replace"]) == 0
    assert main(["scenarios", "run", str(scenario), "--store", persistent]) == 0, "its own dataset it may run again"
    capsys.readouterr()


def test_an_update_that_was_applied_but_answered_late_is_confirmed_not_resent(sparql_server: Server) -> None:
    fresh(sparql_server.spec, "late").close()
    proxy = Proxy(sparql_server.root, delay=1.5)
    try:
        world = WorldModel.open(f"sparql:{proxy.url}{sparql_server.path}?timeout=0.5", dataset="late")
        world.set_relation("robot", "stem", [2.0, 4.0, 0.0], Nominal("over a slow link"))  # no error: it was applied
        assert proxy.updates == 1, "the update was sent once"
        world.close()
    finally:
        proxy.close()
    again = WorldModel.open(sparql_server.spec, dataset="late")
    assert list(again.relation("robot", "stem").vector) == [2.0, 4.0, 0.0]
    again.close()


def test_an_update_with_no_answer_is_never_said_to_have_written_nothing(sparql_server: Server) -> None:
    fresh(sparql_server.spec, "lost").close()
    proxy = Proxy(sparql_server.root, delay=1.0, apply=False)
    try:
        world = WorldModel.open(f"sparql:{proxy.url}{sparql_server.path}", dataset="lost", timeout=0.3)
        before = world.snapshot()
        with pytest.raises(StoreUnavailableError) as err:
            world.set_relation("robot", "stem", [2.0, 4.0, 0.0], Nominal("into the void"))
        assert err.value.sent and "nothing was written" not in str(err.value)
        assert "not known whether it was applied" in str(err.value)
        assert proxy.updates == 1 and world.snapshot() == before
        world.close()
    finally:
        proxy.close()


@pytest.mark.parametrize("timeout", ["abc", "0", "-1", "nan"])
def test_a_bad_timeout_in_the_store_spec_is_refused(timeout: str) -> None:
    with pytest.raises(InputError, match="timeout must be a positive number of seconds"):
        WorldModel.open(f"sparql:http://127.0.0.1:9/?timeout={timeout}")


@pytest.mark.parametrize(("setting", "said"), [("chunk=0", "chunk must be a positive whole number"),
                                               ("chunk=ten", "chunk must be a positive whole number"),
                                               ("outbox=", "outbox must name a file")])
def test_a_bad_chunk_or_outbox_in_the_store_spec_is_refused(setting: str, said: str, tmp_path: Path) -> None:
    with pytest.raises(InputError, match=said):
        WorldModel.open(f"sparql:http://127.0.0.1:9/?{setting}")
    assert list(tmp_path.iterdir()) == [], "nothing was written"


def test_a_malformed_outbox_is_refused_before_the_server_is_asked(tmp_path: Path) -> None:
    box = tmp_path / "outbox.jsonl"
    box.write_text("not json\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"outbox.jsonl:1: not a queued transaction"):
        WorldModel.open(f"sparql:http://127.0.0.1:9/?outbox={box}")  # nothing listens there
    assert box.read_text(encoding="utf-8") == "not json\n", "the outbox as it was"


def test_transact_gives_up_after_its_retries_with_the_conflict(sparql_server: Server) -> None:
    from agrikb.errors import ConflictError

    store = sparql_server.spec
    first = fresh(store, "busy")
    rival = WorldModel.open(store, dataset="busy", writer="rival")
    tries = []

    def work() -> None:
        tries.append(len(tries))
        first.set_relation("stem", "peduncle", [0.0, 0.0, 4.0 + len(tries)], Nominal("mine"))
        # another robot commits the same relation first, every time
        rival.refresh()
        rival.set_relation("stem", "peduncle", [0.0, 0.0, 3.0 - len(tries)], Nominal("the rival's"))

    before = first.snapshot()
    with pytest.raises(ConflictError):
        first.transact(work, retries=2, backoff=0.01)
    assert len(tries) == 3, "the first try and two retries"
    first.refresh()
    assert first.relation("stem", "peduncle").vector[2] == pytest.approx(0.0), "the rival's last value stands"
    assert first.snapshot() != before


def test_a_disk_store_another_process_holds_is_a_clear_error(tmp_path: Path) -> None:
    holder = WorldModel.open(f"disk:{tmp_path / 'db'}", create=True)
    try:
        probe = subprocess.run([sys.executable, "-m", "agrikb", "query", "ASK { ?s ?p ?o }", "--store",
                                f"disk:{tmp_path / 'db'}"], capture_output=True, text=True, timeout=60)
    finally:
        holder.close()
    assert probe.returncode == 2 and "cannot open the Oxigraph store" in probe.stderr
    assert len(probe.stderr.strip().splitlines()) == 1


def test_an_http_error_from_the_server_is_one_clear_line(sparql_server: Server) -> None:
    from agrikb.kb.backends import SparqlEndpoint

    endpoint = SparqlEndpoint(sparql_server.url)
    with pytest.raises(AgrikbError, match=r"the server refused the request \(400\)"):
        endpoint.update("INSERT DATA { this is not SPARQL }")


FULL_DISK = textwrap.dedent("""
    import resource, signal, sys
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG, as on a full disk
    resource.setrlimit(resource.RLIMIT_FSIZE, (1_000_000, 1_000_000))
    from agrikb.cli import main
    sys.exit(main(["load", "--store", "disk:" + sys.argv[1], sys.argv[2]]))
""")


def test_a_disk_that_cannot_take_a_load_is_one_clear_error_and_keeps_the_store(tmp_path: Path) -> None:
    db, big = tmp_path / "db", tmp_path / "g.ttl"
    assert main(["load", "--store", f"disk:{db}", str(PRIOR)]) == 0
    assert main(["generate", "--plants", "100", "--out", str(big), "--quiet"]) == 0
    before = WorldModel.open(f"disk:{db}")
    objects, snapshot = before.objects(), before.snapshot()
    before.close()
    proc = subprocess.run([sys.executable, "-c", FULL_DISK, str(db), str(big)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2, proc.stderr
    [line] = proc.stderr.splitlines()
    assert line.startswith(f"agrikb: error: {db}: cannot write the disk store (IO error: ") and line.endswith(
        "the transaction was not committed"), line
    after = WorldModel.open(f"disk:{db}")
    assert after.objects() == objects and after.snapshot() == snapshot, "the store is as it was"
    after.close()
    assert main(["load", "--store", f"disk:{db}", str(big)]) == 0, "and takes the load where there is room"


def test_a_failed_load_into_a_new_disk_store_leaves_no_directory(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.ttl"
    bad.write_text("<urn:x> <urn:p> .\n", encoding="utf-8")
    assert main(["load", "--store", f"disk:{tmp_path / 'new'}", str(bad)]) == 2
    assert "bad.ttl, line 1: malformed turtle" in capsys.readouterr().err
    assert not (tmp_path / "new").exists(), "the store it would have made is not left behind"
    assert main(["load", "--store", f"disk:{tmp_path / 'old'}", str(PRIOR)]) == 0
    assert main(["load", "--store", f"disk:{tmp_path / 'old'}", "--dataset", "d2", str(bad)]) == 2
    assert (tmp_path / "old").is_dir() and not (tmp_path / "old" / "d2").exists()


def requests_of(world: WorldModel) -> list[str]:
    """The update requests ``world``'s shared store sends from now on (it still sends them)."""
    sent: list[str] = []
    backend = world.store.backend
    send = backend.update

    def update(text: str, **kwargs: object) -> None:
        sent.append(text)
        send(text, **kwargs)

    backend.update = update
    return sent


def test_a_large_transaction_reaches_a_server_in_bounded_parts_and_commits_whole(
        sparql_server: Server, tmp_path: Path) -> None:
    world_file = tmp_path / "g.ttl"
    assert main(["generate", "--plants", "20", "--out", str(world_file), "--quiet"]) == 0
    url = sparql_server.spec
    whole = WorldModel.open(url, dataset="whole")
    whole.clear()
    whole.load(world_file, bulk=False)  # one transaction of the ordinary loader (a bulk import has its own way)
    parts = WorldModel.open(url, dataset="parts")
    parts.clear()
    parts.store.chunk = 500
    sent = requests_of(parts)
    parts.load(world_file, bulk=False)
    assert len(sent) > 10 and max(len(text) for text in sent[:-1]) < 200_000, "bounded parts, then the commit"
    assert all(text.startswith("INSERT DATA") for text in sent[:-1]) and "DROP SILENT GRAPH" in sent[-1]
    again = WorldModel.open(url, dataset="parts")
    assert set(again.graph(ASSERTED)) == set(whole.graph(ASSERTED)), "the same world as one update gives"
    assert len(again.graph(PROVENANCE)) == len(whole.graph(PROVENANCE))
    assert again.store.commits() == parts.store.commits() == 1, "one commit, seen by the next view"
    assert server_graphs(sparql_server.url, "staging") == [], "nothing is left staged"
    for w in (whole, parts, again):
        w.close()


def server_graphs(url: str, containing: str) -> list[str]:
    from agrikb.kb.backends import SparqlEndpoint

    rows = SparqlEndpoint(url).select(
        f'SELECT DISTINCT ?g WHERE {{ GRAPH ?g {{ ?s ?p ?o }} FILTER CONTAINS(STR(?g), "{containing}") }}')
    return sorted(str(r["g"]) for r in rows)


@pytest.mark.parametrize("engine", ENGINES)
def test_a_server_lost_between_the_parts_of_a_transaction_keeps_the_world_model(engine: str, tmp_path: Path) -> None:
    require_engine(engine)
    srv = server(engine, tmp_path / "server").start()
    try:
        world = fresh(srv.store_spec(timeout=1), "lost-part")
        before = world.snapshot()
        world.store.chunk = 5
        sent = requests_of(world)
        send = world.store.backend.update

        def update(text: str, **kwargs: object) -> None:
            if len(sent) == 2:
                srv.stop()  # the link drops after two parts
            send(text, **kwargs)

        world.store.backend.update = update
        with pytest.raises(StoreUnavailableError) as err, world.transaction():
            for k in range(10):  # 20 triples: four parts of five
                world.add_object(f"truss-{k}", "Truss")
        assert "the world model is as it was; what was sent ahead stays in" in str(err.value)
        assert not err.value.sent
        assert world.snapshot() == before, "the local view is undone"
        srv.start()
        again = WorldModel.open(srv.spec, dataset="lost-part")
        assert again.snapshot() == before, "and the server's world model is as it was"
        again.close()
    finally:
        srv.stop()


def _whole_reads(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.getMessage() for r in caplog.records if "read the whole world model again" in r.getMessage()]


def test_a_view_follows_another_robots_commits_through_the_change_feed(sparql_server: Server,
                                                                       caplog: pytest.LogCaptureFixture) -> None:
    store = sparql_server.spec
    writer = fresh(store, "feed")
    watcher = WorldModel.open(store, dataset="feed", writer="watcher")
    watcher.ensure_inferred()
    execution = writer.record_execution(SKILL.look, "truss", "robot", instruments=["camera"])
    writer.set_relation("robot", "truss", [0.25, -0.5, 1.0], Measured(execution))
    writer.add_object("leaf-9", "Leaf", part_of="stem")
    writer.disconnect("peduncle", "stem")
    with caplog.at_level(logging.WARNING, logger="agrikb"):
        assert watcher.refresh() is True
        assert watcher.refresh() is False, "nothing new"
    done = watcher.store.refreshed()
    assert not done.whole and done.commits == 4 and not _whole_reads(caplog)
    pending = watcher.pending_inference()
    assert not pending.recompute and pending.absorb and pending.retract, "absorbed as its own writes are"
    assert list(watcher.relation("robot", "truss").vector) == [0.25, -0.5, 1.0]
    assert watcher.is_a("leaf-9", AGK.PlantOrgan) and watcher.relation("peduncle", "stem", "topological") is None
    check = WorldModel.open(store, dataset="feed")
    watcher.ensure_inferred(), check.ensure_inferred()
    assert watcher.snapshot() == check.snapshot(), "the inferred facts included"


def test_views_writing_in_turn_end_where_a_fresh_read_does(sparql_server: Server,
                                                         caplog: pytest.LogCaptureFixture) -> None:
    store = sparql_server.spec
    views = [fresh(store, "turns")] + [WorldModel.open(store, dataset="turns", writer=f"robot-{k}") for k in (1, 2)]
    rnd = random.Random(11)
    objects = ["stem", "peduncle", "truss", "robot"]
    with caplog.at_level(logging.WARNING, logger="agrikb"):
        for step in range(30):
            view = rnd.choice(views)
            a, b = rnd.sample(objects, 2)
            vector = [rnd.uniform(-1, 1) for _ in range(3)]
            if step % 5 == 4:
                view.transact(lambda view=view, step=step: view.add_object(f"leaf-{step}", "Leaf", part_of="stem"))
                objects.append(f"leaf-{step}")
            else:
                view.transact(lambda view=view, a=a, b=b, v=vector: view.set_relation(a, b, v, Nominal("turns")))
            if rnd.random() < 0.5:
                rnd.choice(views).refresh()
        for view in views:
            view.refresh()
            view.ensure_inferred()
    assert not _whole_reads(caplog), "one writer at a time: every commit replays"
    check = WorldModel.open(store, dataset="turns")
    check.ensure_inferred()
    for view in views:
        assert view.snapshot() == check.snapshot()
    invariants(check)


def test_a_commit_too_large_for_the_feed_is_read_whole_and_said(sparql_server: Server,
                                                                caplog: pytest.LogCaptureFixture) -> None:
    store = sparql_server.spec
    writer = fresh(store, "large")
    watcher = WorldModel.open(store, dataset="large", writer="watcher")
    writer.store.chunk = 5  # type: ignore[attr-defined]  # sent ahead in parts: not in the feed
    with writer.transaction():
        for k in range(4):
            writer.add_object(f"leaf-{k}", "Leaf", part_of="stem")
    with caplog.at_level(logging.WARNING, logger="agrikb"):
        assert watcher.refresh() is True
    assert watcher.store.refreshed().whole
    assert any("too large for the change feed" in m for m in _whole_reads(caplog))
    check = WorldModel.open(store, dataset="large")
    watcher.ensure_inferred(), check.ensure_inferred()
    assert watcher.snapshot() == check.snapshot()
    caplog.clear()
    writer.clear()
    writer.load(PRIOR)
    with caplog.at_level(logging.WARNING, logger="agrikb"):
        assert watcher.refresh() is True
    assert any("emptied" in m for m in _whole_reads(caplog)), "another writer emptied the dataset"
    assert not watcher.has_object("leaf-0")


@pytest.mark.parametrize("engine", ENGINES)
def test_a_server_killed_in_the_middle_of_a_commit_has_it_whole_or_not_at_all(engine: str, tmp_path: Path) -> None:
    require_engine(engine)
    srv = server(engine, tmp_path / "srv").start()
    proxy = None
    try:
        fresh(srv.spec, "killed").close()
        killed = threading.Event()

        def kill() -> None:  # the server dies as the update reaches it
            if not killed.is_set():
                killed.set()
                srv.kill()

        proxy = Proxy(srv.root, on_update=kill)
        settings = "".join(f"&{k}={v}" for k, v in srv.settings.items())
        world = WorldModel.open(f"sparql:{proxy.url}{srv.path}?timeout=1{settings}", dataset="killed")
        before = world.snapshot()
        with pytest.raises(StoreUnavailableError) as err, world.transaction():
            for k in range(50):  # one update (below either engine's chunk)
                world.add_object(f"leaf-{k}", "Leaf", part_of="stem")
        assert killed.is_set(), "the server was killed under the update"
        assert err.value.sent and "nothing was written" not in str(err.value), "it may have been applied"
        assert world.snapshot() == before, "the view keeps what it knew committed"
        srv.start()
        again = WorldModel.open(srv.spec, dataset="killed")
        there = [k for k in range(50) if again.has_object(f"leaf-{k}")]
        assert there in ([], list(range(50))), "the server applied the update whole or not at all"
        invariants(again)
        again.close()
    finally:
        if proxy is not None:
            proxy.close()
        srv.stop()
