"""The bulk loader against the ordinary one: the same world from the same files, the same message
for the same bad file, and nothing written when it refuses one."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
from rdflib import URIRef

from agrikb.errors import AgrikbError, ConflictError
from agrikb.kb import integrity
from agrikb.kb.backends import SparqlEndpoint
from agrikb.kb.loading import bulk, loader
from agrikb.kb.reasoning import RuleReasoner
from agrikb.kb.store import MirrorStore
from agrikb.kb.world import ASSERTED, INFERRED, PROVENANCE, WorldModel
from agrikb.sim.generate import generate
from agrikb.sim.scenario import SimClock

from ...conftest import OxigraphServer
from ...data import EXTENSIONS, WORLDS

GENID = re.compile(r"/\.well-known/genid/[^/]*")
THESIS = [WORLDS / "thesis-prior.ttl", WORLDS / "thesis-plant.ttl", WORLDS / "thesis-task.ttl"]
PREFIXES = "@prefix agk: <https://w3id.org/agrikb/ontology#> .\n@prefix : <https://w3id.org/agrikb/id/> .\n"


def contents(world: WorldModel) -> dict[str, Counter]:
    """Each world graph, with the names of skolemized blank nodes left out (each parse names them anew)."""
    world.ensure_inferred()
    return {str(g): Counter(tuple(GENID.sub("/GENID", str(x)) for x in t) for t in world.graph(g))
            for g in (ASSERTED, INFERRED, PROVENANCE)}


def world_after(files: list[Path], bulk_last: bool, in_memory: int = 20_000) -> WorldModel:
    w = WorldModel(clock=SimClock(), reasoner=RuleReasoner(in_memory))
    for f in files[:-1]:
        w.load(f, bulk=False)
    w.load(files[-1], bulk=bulk_last)
    return w


@pytest.fixture(scope="module")
def greenhouse(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return generate(tmp_path_factory.mktemp("bulk") / "gh.ttl", 6, seed=2, progress=False)


@pytest.fixture(scope="module")
def plants(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Plants without the greenhouse's header, to add to the thesis' world."""
    directory = tmp_path_factory.mktemp("plants")
    (directory / "gh.ttl").write_text(PREFIXES + ':greenhouse a agk:Greenhouse ; agk:name "greenhouse" .\n'
                                      ':ground a agk:Ground ; agk:name "ground" ; agk:partOf :greenhouse .\n',
                                      encoding="utf-8")
    return generate(directory / "plants.ttl", 5, seed=4, progress=False, header=False)


@pytest.mark.parametrize("in_memory", [20_000, 0], ids=["closure-by-indexes", "closure-in-memory"])
@pytest.mark.parametrize("case", ["thesis", "extensions", "harvest", "greenhouse", "plants-in-thesis-world"])
def test_bulk_gives_the_ordinary_loaders_world(case: str, in_memory: int, greenhouse: Path, plants: Path) -> None:
    files = {"thesis": THESIS, "extensions": [*THESIS, EXTENSIONS / "clip.ttl", EXTENSIONS / "rfid-scan.ttl"],
             "harvest": [*THESIS[:2], WORLDS / "cutter.ttl", WORLDS / "harvest-task.ttl"],
             "greenhouse": [greenhouse],
             "plants-in-thesis-world": [*THESIS, plants.with_name("gh.ttl"), plants]}[case]
    fast = contents(world_after(files, True, in_memory))
    assert fast == contents(world_after(files, False, in_memory))
    assert sum(sum(c.values()) for c in fast.values()) > 300


def test_a_large_file_goes_in_bulk_by_default(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    seen = []
    real = bulk.load

    def spy(*args: object) -> bool:
        seen.append(args[1])
        return real(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(bulk, "load", spy)
    small = generate(tmp_path / "small.ttl", 2, progress=False)
    monkeypatch.setattr(bulk, "BULK_BYTES", small.stat().st_size + 1)
    WorldModel().load(small)
    assert seen == []
    large = generate(tmp_path / "large.ttl", 4, progress=False)
    w = WorldModel()
    w.load(large)
    assert seen == ["large.ttl"]
    assert "tomato-p3-0-0" in w.parts("greenhouse")


def test_bulk_applies_only_to_oxigraph_stores_outside_a_transaction() -> None:
    assert bulk.applies(WorldModel(), "turtle")
    assert not bulk.applies(WorldModel(), "trig")
    assert not bulk.applies(WorldModel.open("memory:rdflib"), "turtle")
    w = WorldModel()
    with w.transaction():
        assert not bulk.applies(w, "turtle")


def _on_server(url: str, dataset: str, files: list[Path]) -> WorldModel:
    """A world model on a cleared dataset of the server, with ``files`` loaded the ordinary way."""
    world = WorldModel.open(f"sparql:{url}", dataset=dataset, clock=SimClock(), reasoner=RuleReasoner(20_000))
    world.clear()
    for f in files:
        world.load(f, bulk=False)
    return world


def test_a_file_goes_to_a_sparql_server_in_bulk_as_one_commit_and_gives_the_ordinary_world(
        oxigraph_server: OxigraphServer, plants: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    files = [*THESIS, plants.with_name("gh.ttl")]
    world = _on_server(oxigraph_server.url, "bulk", files)
    store = world.store
    assert isinstance(store, MirrorStore) and bulk.applies(world, "turtle")
    store.chunk = 500  # sent ahead in many parts
    commits = store.commits()
    loaded, real = [], bulk.load
    monkeypatch.setattr(bulk, "load", lambda *args: loaded.append(real(*args)) or loaded[-1])
    world.load(plants, bulk=True)
    assert loaded == [True], "the bulk loader took the file"
    assert store.commits() == commits + 1
    expected = contents(world_after([*files, plants], False))
    assert contents(world) == expected
    world.close()
    again = WorldModel.open(f"sparql:{oxigraph_server.url}", dataset="bulk", clock=SimClock())
    assert contents(again) == expected, "the server holds what the view holds"
    again.close()


KILLED_WHILE_SENT = """
import os, signal, sys
from pathlib import Path
from agrikb.kb import backends
from agrikb.kb.backends import SparqlEndpoint
from agrikb.kb.reasoning import RuleReasoner
from agrikb.kb.store import MirrorStore
from agrikb.kb.world import WorldModel
from agrikb.sim.scenario import SimClock
world = WorldModel.open("sparql:" + sys.argv[1], dataset=sys.argv[3], clock=SimClock(), reasoner=RuleReasoner(20_000))
world.store.chunk = 500
sent = backends.SparqlEndpoint.update
parts = []
def update(self, text, *, repeatable=False):
    if repeatable:
        parts.append(text)
        if len(parts) == 3:  # two parts sent ahead, the import not yet committed
            os.kill(os.getpid(), signal.SIGKILL)
    sent(self, text, repeatable=repeatable)
backends.SparqlEndpoint.update = update
world.load(Path(sys.argv[2]), bulk=True)
"""


def test_a_bulk_import_killed_while_it_is_sent_leaves_the_servers_world_as_it_was(tmp_path: Path,
                                                                                 plants: Path) -> None:
    server = OxigraphServer(tmp_path / "server").start()  # its own: what was sent ahead stays staged there
    try:
        files = [*THESIS, plants.with_name("gh.ttl")]
        _on_server(server.url, "killed", files).close()
        child = subprocess.run([sys.executable, "-c", KILLED_WHILE_SENT, server.url, str(plants), "killed"],
                               capture_output=True, text=True, timeout=300)
        assert child.returncode == -signal.SIGKILL, child.stderr
        again = WorldModel.open(f"sparql:{server.url}", dataset="killed", clock=SimClock())
        assert contents(again) == contents(world_after(files, False))
        again.close()
    finally:
        server.stop()


def test_the_first_import_to_a_dataset_goes_in_place_as_one_commit(oxigraph_server: OxigraphServer,
                                                                    greenhouse: Path,
                                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    world = _on_server(oxigraph_server.url, "first", [])
    store = world.store
    assert isinstance(store, MirrorStore)
    store.chunk = 500
    sent: list[str] = []
    update = store.backend.update

    def spy(text: str, **kwargs: Any) -> None:
        sent.append(text)
        update(text, **kwargs)

    monkeypatch.setattr(store.backend, "update", spy)
    commits = store.commits()
    world.load(greenhouse, bulk=True)
    assert len(sent) > 4 and not any("staging" in text for text in sent), "nothing staged: written in place"
    mark = re.search(r"<(urn:agrikb:import:[^>]+)>", sent[0])
    assert mark and ":marks>" in sent[0], "marked incomplete first"
    assert all(text.startswith("INSERT {") and mark.group(1) in text for text in sent[1:-1]), "each part on the mark"
    assert sent[-1].startswith("DELETE {") and mark.group(1) in sent[-1], "the mark's removal is the commit"
    assert store.commits() == commits + 1 and not store.import_unfinished()
    expected = contents(world_after([greenhouse], False))
    assert contents(world) == expected
    world.close()
    again = WorldModel.open(f"sparql:{oxigraph_server.url}", dataset="first", clock=SimClock())
    assert contents(again) == expected
    again.close()


def test_a_first_import_killed_partway_is_refused_until_it_is_dropped(tmp_path: Path, greenhouse: Path,
                                                                      capsys: pytest.CaptureFixture[str]) -> None:
    from agrikb.cli import main

    server = OxigraphServer(tmp_path / "server").start()
    try:
        child = subprocess.run([sys.executable, "-c", KILLED_WHILE_SENT, server.url, str(greenhouse), "half"],
                               capture_output=True, text=True, timeout=300)
        assert child.returncode == -signal.SIGKILL, child.stderr
        with pytest.raises(AgrikbError, match="an import to this dataset is under way or did not finish"):
            WorldModel.open(f"sparql:{server.url}", dataset="half")
        store = ["--store", f"sparql:{server.url}", "--dataset", "half"]
        assert main(["query", "ASK { ?s ?p ?o }", *store]) == 2
        [line] = capsys.readouterr().err.splitlines()
        assert line.endswith(f"`agrikb load --store sparql:{server.url}/query --dataset half --drop-incomplete FILE` "
                             "drops it and imports again")
        assert main(["load", *store, "--drop-incomplete", str(greenhouse)]) == 0
        world = WorldModel.open(f"sparql:{server.url}", dataset="half")
        assert "tomato-p5-0-0" in world.parts("greenhouse")
        assert world.store.commits() == 1  # type: ignore[attr-defined]
        world.close()
    finally:
        server.stop()


def test_a_bulk_import_the_server_refuses_leaves_both_worlds_as_they_were(
        oxigraph_server: OxigraphServer, plants: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    files = [*THESIS, plants.with_name("gh.ttl")]
    world = _on_server(oxigraph_server.url, "conflict", files)
    before = contents(world)
    other = WorldModel.open(f"sparql:{oxigraph_server.url}", dataset="conflict", clock=SimClock())
    other.load(plants, bulk=False)  # another writer made the same relations first
    theirs = contents(other)[str(ASSERTED)]
    other.close()
    refused, real = [], bulk.load

    def spy(*args: Any) -> bool:
        try:
            return real(*args)
        except ConflictError:
            refused.append(True)
            raise

    monkeypatch.setattr(bulk, "load", spy)
    with pytest.raises(ConflictError):
        world.load(plants, bulk=True)
    assert refused == [True], "the bulk loader's commit met the other writer's"
    assert contents(world) == before, "the view is as it was"
    world.close()
    again = WorldModel.open(f"sparql:{oxigraph_server.url}", dataset="conflict", clock=SimClock())
    assert contents(again)[str(ASSERTED)] == theirs, "the server holds the other writer's world, nothing more"
    again.close()
    staged = SparqlEndpoint(oxigraph_server.url).select(
        'SELECT DISTINCT ?g WHERE { GRAPH ?g { ?s ?p ?o } FILTER CONTAINS(STR(?g), "conflict:commits:staging") }')
    assert staged == [], "what was sent ahead was dropped"


def test_the_integrity_shapes_compile() -> None:
    checks = integrity.compiled()
    assert checks is not None
    assert sum(len(c.properties) for c in checks) == 13 and sum(len(c.selects) for c in checks) == 1


HEADER = (PREFIXES + ':house a agk:Greenhouse ; agk:name "house" .\n'
          ':stem a agk:Stem ; agk:name "stem" ; agk:partOf :house .\n'
          ':leaf a agk:Leaf ; agk:name "leaf" ; agk:attachedTo :stem .\n')
REL = ":r a agk:TopographicRelation ; "
BAD = {
    "unknown term": ":stem agk:colour :leaf .",
    "unknown class": ":x a agk:Banana .",
    "two names": ':x a agk:Tomato ; agk:name "a", "b" .',
    "same name": ':x a agk:Tomato ; agk:name "leaf" .',
    "padded name": ':x a agk:Tomato ; agk:name " x" .',
    "no target": REL + "agk:source :stem ; agk:x 1 ; agk:y 2 ; agk:z 3 .",
    "unknown target": REL + "agk:source :stem ; agk:target :nowhere ; agk:x 1 ; agk:y 2 ; agk:z 3 .",
    "to itself": REL + "agk:source :stem ; agk:target :stem ; agk:x 1 ; agk:y 2 ; agk:z 3 .",
    "second relation": (REL + "agk:source :stem ; agk:target :leaf ; agk:x 1 ; agk:y 2 ; agk:z 3 .\n"
                        ":s a agk:TopographicRelation ; agk:source :leaf ; agk:target :stem ; "
                        "agk:x 1 ; agk:y 2 ; agk:z 3 ."),
    "text for x": REL + 'agk:source :stem ; agk:target :leaf ; agk:x "one" ; agk:y 2 ; agk:z 3 .',
    "infinite x": (REL + "agk:source :stem ; agk:target :leaf ; "
                   'agk:x "INF"^^<http://www.w3.org/2001/XMLSchema#double> ; agk:y 2 ; agk:z 3 .'),
    "two x": REL + "agk:source :stem ; agk:target :leaf ; agk:x 1, 4 ; agk:y 2 ; agk:z 3 .",
    "no model": ":r a agk:PhysicalRelation ; agk:source :stem ; agk:target :leaf .",
    "unknown end": ":stem agk:connects :nowhere .",
    "self connection": ":stem agk:connects :stem .",
    "part cycle": ":house agk:partOf :stem .",
    "part of a non-object": ":leaf agk:partOf <https://w3id.org/agrikb/ontology#WorldFrame> .",
    "frame not a frame": (REL + "agk:source :stem ; agk:target :leaf ; agk:x 1 ; agk:y 2 ; "
                          "agk:z 3 ; agk:inFrame :leaf ."),
    "two frames": (REL + "agk:source :stem ; agk:target :leaf ; agk:x 1 ; agk:y 2 ; "
                   "agk:z 3 ; agk:inFrame agk:WorldFrame, agk:RobotFrame ."),
    "syntax": ":stem agk:connects :leaf",
    "bad IRI": "<https://w3id.org/agrikb/id/a b> a agk:Tomato .",
    "negative reach": ':arm a agk:Robot ; agk:name "arm" ; agk:reach -1.0e0 .',
    "text drift rate": 'agk:Stem agk:driftRate "fast" .',
}


def refusal(text: str, use_bulk: bool) -> tuple[str, dict[str, Counter]]:
    w = WorldModel(clock=SimClock())
    w.load(data=PREFIXES + ':robot a agk:Robot ; agk:name "robot" .', source="robot.ttl", bulk=False)
    before = contents(w)
    with pytest.raises(AgrikbError) as caught:
        if use_bulk:  # refused by the bulk loader itself, not handed back to the ordinary one
            bulk.load(w, "bad.ttl", text, "turtle")
        else:
            loader.load_into(w, "bad.ttl", data=text, fmt="turtle", bulk=False)
    assert contents(w) == before, "a refused file must leave the world as it was"
    return f"{type(caught.value).__name__}: {caught.value}", before


@pytest.mark.parametrize("case", sorted(set(BAD) - {"syntax", "bad IRI"}))
def test_bulk_refuses_what_the_ordinary_loader_refuses_with_its_message(case: str) -> None:
    text = HEADER + BAD[case] + "\n"
    assert refusal(text, True)[0] == refusal(text, False)[0]


@pytest.mark.parametrize("case", ["syntax", "bad IRI"])
def test_a_file_oxigraph_cannot_parse_goes_to_rdflib_which_names_the_line(case: str) -> None:
    w = WorldModel()
    assert bulk.load(w, "bad.ttl", HEADER + BAD[case] + "\n", "turtle") is False
    with pytest.raises(AgrikbError, match=r"bad.ttl, line \d+: malformed turtle|malformed IRI"):
        loader.load_into(w, "bad.ttl", data=HEADER + BAD[case] + "\n", fmt="turtle", bulk=True)


def test_a_statement_made_twice_is_one_statement(tmp_path: Path) -> None:
    text = (HEADER + REL + "agk:source :stem ; agk:target :leaf ; agk:x 1 ; agk:y 2 ; agk:z 3 .\n"
            ":r agk:x 1 .\n:leaf agk:attachedTo :stem .\n")
    path = tmp_path / "twice.ttl"
    path.write_text(text, encoding="utf-8")
    assert contents(world_after([path], True)) == contents(world_after([path], False))


def test_a_file_restating_known_objects_goes_the_ordinary_way() -> None:
    # The thesis plant restated: bulk hands it back, and the ordinary loader accepts it unchanged.
    files = [*THESIS, WORLDS / "thesis-plant.ttl"]
    assert contents(world_after(files, True)) == contents(world_after(files, False))


def test_the_quad_writer_writes_what_it_is_given() -> None:
    import pyoxigraph as ox

    from agrikb.kb.bulkwrite import CHUNK, QuadWriter

    g, p = ox.NamedNode("urn:g"), ox.NamedNode("urn:p")
    objects = [ox.Literal('a "quoted"\nline\\ with é and 🍅'), ox.Literal("chat", language="fr"),
               ox.Literal("0.5", datatype=ox.NamedNode("http://www.w3.org/2001/XMLSchema#double")),
               ox.NamedNode("urn:o"), ox.BlankNode("b1"), ox.Literal("")]
    quads = [ox.Quad(ox.NamedNode(f"urn:s{i}"), p, o, g) for i in range(CHUNK + 5) for o in objects[i % 6:i % 6 + 1]]
    quads.append(ox.Quad(ox.BlankNode("b2"), p, ox.Literal("x"), g))
    expected, written = ox.Store(), ox.Store()
    expected.extend(quads)
    with QuadWriter(written) as writer:
        writer.extend(quads[:10])
        writer.add_triples([(q.subject, q.predicate, q.object) for q in quads[10:]], g)
    assert writer.written == len(quads)
    assert set(written) == set(expected)


def broken(damage: str) -> WorldModel:
    """The thesis world with one statement written past the checks, straight into the store."""
    import pyoxigraph as ox

    w = world_after(THESIS, False)
    w.ensure_inferred()
    engine, asserted = w.store.oxigraph, ox.NamedNode(str(ASSERTED))
    agk, ident = "https://w3id.org/agrikb/ontology#", "https://w3id.org/agrikb/id/"
    rel = next(q.subject for q in engine.quads_for_pattern(None, ox.NamedNode(agk + "x"), None, asserted))
    stem, leaf = ox.NamedNode(ident + "stem"), ox.NamedNode(ident + "peduncle")
    writes = {
        "none": [],
        "text x": [ox.Quad(rel, ox.NamedNode(agk + "x"), ox.Literal("abc"), asserted)],
        "negative drift": [ox.Quad(ox.NamedNode(agk + "Truss"), ox.NamedNode(agk + "driftRate"),
                                   ox.Literal("-1", datatype=ox.NamedNode("http://www.w3.org/2001/XMLSchema#double")),
                                   asserted)],
        "second name": [ox.Quad(stem, ox.NamedNode(agk + "name"), ox.Literal("stalk"), asserted)],
        "part of a frame": [ox.Quad(leaf, ox.NamedNode(agk + "partOf"), ox.NamedNode(agk + "WorldFrame"), asserted)],
        "part cycle": [ox.Quad(stem, ox.NamedNode(agk + "partOf"), leaf, asserted),
                       ox.Quad(leaf, ox.NamedNode(agk + "partOf"), stem, asserted)],
        "no source": [],
    }[damage]
    engine.extend(writes)
    if damage == "no source":
        engine.remove(next(iter(engine.quads_for_pattern(rel, ox.NamedNode(agk + "source"), None, asserted))))
    return w


@pytest.mark.parametrize("damage", ["none", "text x", "negative drift", "second name", "part of a frame", "part cycle",
                                    "no source"])
def test_the_whole_world_check_judges_as_pyshacl_does(damage: str) -> None:
    w = broken(damage)
    fast, reference = integrity.check(w.store), integrity.check(w.store, with_pyshacl=True)
    assert fast == reference
    assert fast.conforms == (damage == "none")


@pytest.mark.parametrize("damage", ["none", "text x", "negative drift", "second name", "part of a frame", "part cycle",
                                    "no source"])
def test_the_check_of_what_a_write_touched_judges_as_pyshacl_does(damage: str) -> None:
    w = broken(damage)
    nodes = sorted({s for s, _, _ in w.graph(ASSERTED)}, key=str)
    fast, reference = integrity.check(w.store, nodes), integrity.check(w.store, nodes, with_pyshacl=True)
    assert fast == reference
    assert fast.conforms == (damage == "none")


def test_a_relation_deleted_before_inference_is_judged_as_pyshacl_judges_it() -> None:
    w = world_after(THESIS, False)
    w.ensure_inferred()
    rel = w.relation("truss", "peduncle", "topological")
    assert rel is not None
    gone = list(w.graph(ASSERTED).triples((rel.iri, None, None)))
    w.store.remove(ASSERTED, gone)  # its inferred types stay until the next inference
    nodes = [rel.iri, w.iri("truss"), w.iri("peduncle")]
    fast, reference = integrity.check(w.store, nodes), integrity.check(w.store, nodes, with_pyshacl=True)
    assert fast == reference and fast.conforms


def test_the_check_of_what_a_write_touched_judges_as_pyshacl_does_on_the_ontology_nodes(damage: str = "none") -> None:
    w = broken(damage)
    nodes = sorted({s for s, _, _ in w.graph(ASSERTED)} | {o for _, _, o in w.graph(ASSERTED)
                                                             if isinstance(o, URIRef)}, key=str)
    fast, reference = integrity.check(w.store, nodes), integrity.check(w.store, nodes, with_pyshacl=True)
    assert fast == reference
    assert fast.conforms == (damage == "none")


def outcome(text: str, use_bulk: bool, first: str | None = None) -> tuple[str, dict[str, Counter]]:
    """What loading ``text`` (after ``first``, loaded the ordinary way, both as x.ttl) leaves: the
    refusal's message or none, and the world."""
    w = WorldModel(clock=SimClock())
    if first is not None:
        loader.load_into(w, "x.ttl", data=first, fmt="turtle", bulk=False)
    try:
        loader.load_into(w, "x.ttl", data=text, fmt="turtle", bulk=use_bulk)
        message = ""
    except AgrikbError as e:
        message = f"{type(e).__name__}: {e}"
    return message, contents(w)


SAME = {  # files on which the two loaders once differed (found by review)
    "one value in two forms": HEADER + REL + "agk:source :stem ; agk:target :leaf ; agk:x 1, 01 ; agk:y 2 ; agk:z 3 .",
    "a name written as a number": PREFIXES + ":x a agk:Tomato ; agk:name 007 .",
    "two forms of one name": PREFIXES + ":x a agk:Tomato ; agk:name 1, 01 .",
    "an ill-typed integer": (HEADER + REL + 'agk:source :stem ; agk:target :leaf ; '
                             'agk:x "1.5"^^<http://www.w3.org/2001/XMLSchema#integer> ; agk:y 2 ; agk:z 3 .'),
    "a record the file states itself": HEADER + "<https://w3id.org/agrikb/id/relation/topological/leaf/stem> "
                                                "agk:source :leaf ; agk:target :stem .",
    "a relation of two kinds": (HEADER + REL + "a agk:PhysicalRelation ; agk:model <urn:m> ; agk:source :stem ; "
                                "agk:target :leaf ; agk:x 1 ; agk:y 2 ; agk:z 3 ."),
    "RDF-star": HEADER + "<< :stem agk:partOf :house >> <urn:p> \"x\" .",
    # The ordinary loader checks a large file in chunks of 250 nodes: a class the file defines must
    # be known in every chunk.
    "a class the file defines, used in another chunk": (
        PREFIXES + "".join(f':filler{i} a agk:Tomato ; agk:name "filler{i}" .\n' for i in range(300))
        + ':zzzStem rdfs:subClassOf agk:Stem .\n:x a :zzzStem ; agk:name "x" .\n'
        ':aaa a agk:Leaf ; agk:name "aaa" ; agk:partOf :x .\n').replace(
            "@prefix : ", "@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .\n@prefix : "),
}


@pytest.mark.parametrize("case", sorted(SAME))
def test_both_loaders_end_alike(case: str) -> None:
    assert outcome(SAME[case] + "\n", True) == outcome(SAME[case] + "\n", False)


def test_a_refused_bulk_load_keeps_what_the_world_had() -> None:
    # The same label: the refused file's source agent exists already and must stay.
    bad = HEADER.replace(":house", ":house2").replace(":stem", ":stem2").replace(":leaf", ":leaf2").replace(
        '"house"', '"house2"').replace('"stem"', '"stem2"').replace('"leaf"', '"leaf2"')
    bad += (":r2 a agk:TopographicRelation ; agk:source :stem2 ; agk:target :leaf2 ; agk:x 1 ; agk:y 2 ; agk:z 3 ; "
            "agk:inFrame :leaf2 .\n")
    first = HEADER + REL + "agk:source :stem ; agk:target :leaf ; agk:x 1 ; agk:y 2 ; agk:z 3 .\n"
    fast, ordinary = outcome(bad, True, first), outcome(bad, False, first)
    assert fast == ordinary and "exactly one frame" in fast[0]


def test_the_quad_writer_lets_the_blocks_own_error_through() -> None:
    import pyoxigraph as ox

    from agrikb.kb.bulkwrite import QuadWriter

    store = ox.Store()
    with pytest.raises(KeyError), QuadWriter(store) as writer:
        writer.add(ox.Quad(ox.NamedNode("urn:s"), ox.NamedNode("urn:p"), ox.NamedNode("urn:o"), ox.NamedNode("urn:g")))
        raise KeyError("the block's own")
    assert len(store) == 1  # what was handed over landed before the error went on


def test_shapes_outside_the_subset_go_to_pyshacl(monkeypatch: pytest.MonkeyPatch) -> None:
    from rdflib import Graph

    extra = Graph().parse(data="""@prefix sh: <http://www.w3.org/ns/shacl#> .
        @prefix agk: <https://w3id.org/agrikb/ontology#> .
        <urn:two-names> a sh:PropertyShape ; sh:targetClass agk:Stem ; sh:path agk:name ; sh:minCount 2 .""",
                          format="turtle")
    packaged = integrity.integrity_shapes()
    monkeypatch.setattr(integrity, "integrity_shapes", lambda: packaged + extra)
    integrity.compiled.cache_clear()
    try:
        assert integrity.compiled() is None
        assert not bulk.applies(WorldModel(), "turtle")
    finally:
        monkeypatch.undo()
        integrity.compiled.cache_clear()
    assert integrity.compiled() is not None


def test_files_into_an_empty_world_go_one_by_one_a_large_one_in_bulk(
        tmp_path: Path, plants: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[object] = []
    real = bulk.load

    def spy(*args: object) -> bool:
        seen.append(args[1])
        return real(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(bulk, "load", spy)
    monkeypatch.setattr(bulk, "BULK_BYTES", plants.stat().st_size // 2)
    files = [*THESIS, plants.with_name("gh.ttl"), plants]
    fast = WorldModel(clock=SimClock())
    fast.load_files(files)
    assert seen == ["plants.ttl"]
    ordinary = WorldModel(clock=SimClock())
    with ordinary.transaction():  # what load_files did before: one transaction, the ordinary loader
        for f in files:
            ordinary.load(f)
    assert contents(fast) == contents(ordinary)


def test_files_that_lean_on_a_later_one_load_as_one_transaction(tmp_path: Path) -> None:
    first, second = tmp_path / "first.ttl", tmp_path / "second.ttl"
    first.write_text(PREFIXES + ':s a agk:Stem .\n:t a agk:Truss .\n:r a agk:TopographicRelation ; agk:source :s ; '
                     "agk:target :t ; agk:x 0 ; agk:y 0 ; agk:z 1 ; agk:inFrame :camera-frame .\n", encoding="utf-8")
    second.write_text(PREFIXES + ":camera-frame a agk:Frame .\n", encoding="utf-8")
    alone = WorldModel()
    with pytest.raises(AgrikbError, match="exactly one frame"):
        alone.load(first)  # by itself the relation's frame is no frame
    both = WorldModel()
    both.load_files([first, second])
    assert both.relation("s", "t") is not None


def test_a_refused_file_among_several_leaves_the_world_empty_with_the_transactions_message(tmp_path: Path,
                                                                                          plants: Path) -> None:
    bad = tmp_path / "bad.ttl"
    bad.write_text(PREFIXES + ":x a agk:Stem ; agk:partOf :x .\n", encoding="utf-8")
    files = [*THESIS, plants.with_name("gh.ttl"), plants, bad]
    fast = WorldModel()
    with pytest.raises(AgrikbError) as refused:
        fast.load_files(files, bulk=None)
    ordinary = WorldModel()
    with pytest.raises(AgrikbError) as reference, ordinary.transaction():
        for f in files:
            ordinary.load(f)
    assert str(refused.value) == str(reference.value)
    assert fast.statements() == 0 and fast.objects() == []


def test_a_later_file_that_defines_classes_is_judged_with_the_earlier_ones_as_one_transaction(
        tmp_path: Path) -> None:
    first, second = tmp_path / "first.ttl", tmp_path / "second.ttl"
    first.write_text(PREFIXES + "@prefix owl: <http://www.w3.org/2002/07/owl#> .\n"
                     ":Sprout a owl:Class .\n:n a :Sprout .\n", encoding="utf-8")
    second.write_text(PREFIXES + "@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .\n"
                      ":Sprout rdfs:subClassOf agk:Stem .\n", encoding="utf-8")
    w = WorldModel()
    with pytest.raises(AgrikbError, match="exactly one name"):  # :n becomes an object, and has no name
        w.load_files([first, second])
    assert w.statements() == 0
