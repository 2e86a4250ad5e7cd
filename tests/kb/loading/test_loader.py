"""Reading world files: what a good file gives, how a bad one is refused (naming the file, line or
term, and leaving the world as it was), and saving a world model and reading it back."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rdflib import RDF, RDFS, Literal, URIRef

from agrikb import (
    AgrikbError,
    InputError,
    IntegrityError,
    Measured,
    Nominal,
    NotInvertibleError,
    UnknownTermError,
    WorldModel,
)
from agrikb.kb import provenance
from agrikb.kb.namespace import AGK, ID
from agrikb.kb.world import ASSERTED, PROVENANCE

from ...data import LOOK, PLANT, PRIOR

HEADER = (
    "@prefix agk: <https://w3id.org/agrikb/ontology#> .\n"
    "@prefix : <https://w3id.org/agrikb/id/> .\n"
    "@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .\n"
    "@prefix xsd: <http://www.w3.org/2001/XMLSchema#> .\n"
)  # four lines: the body of a world file below starts on line 5


def write(tmp_path: Path, name: str, body: str) -> Path:
    path = tmp_path / name
    path.write_text(HEADER + body, encoding="utf-8")
    return path


def vec(relation) -> list[float]:
    assert relation is not None and relation.vector is not None
    return [float(c) + 0.0 for c in relation.vector]


@pytest.fixture
def thesis() -> WorldModel:
    w = WorldModel()
    w.load(PRIOR)
    w.load(PLANT)
    return w


# --------------------------------------------------------------------------- good files


def test_the_thesis_worlds_load_with_their_objects_relations_and_connections(thesis: WorldModel) -> None:
    assert thesis.objects() == sorted([
        "origin", "robot", "base", "arm", "gripper", "camera", "wrist-sensor", "encoders", "stem", "peduncle",
        "truss", "greenhouse", "ground", "plant", "pot", "wire", "leaf", "tomato-1", "tomato-2", "tomato-3",
        "box"])
    assert {(r.source, r.target): vec(r) for r in thesis.relations()} == {
        ("origin", "robot"): [1.0, 1.0, 3.0],
        ("stem", "peduncle"): [0.0, 0.0, 4.0],
        ("peduncle", "truss"): [1.0, -1.0, -0.5],
    }
    assert {(r.source, r.target) for r in thesis.relations("topological")} == {
        ("peduncle", "stem"), ("truss", "peduncle"), ("stem", "pot"), ("pot", "ground"), ("wire", "stem"),
        ("leaf", "stem"), ("box", "ground")}
    g = thesis.graph(ASSERTED)
    assert (ID.peduncle, AGK.attachedTo, ID.stem) in g
    assert (ID.pot, AGK.connects, ID.ground) in g
    assert (ID.stem, RDF.type, AGK.Stem) in g
    # the plain edge beside each topographic relation, for property paths
    assert (ID.stem, AGK.locates, ID.peduncle) in g
    assert all(r.origin == "nominal" for r in thesis.relations() + thesis.relations("topological"))


def test_loading_a_file_again_changes_nothing(thesis: WorldModel) -> None:
    before = thesis.snapshot()
    thesis.load(PRIOR)
    thesis.load(PLANT)
    assert thesis.snapshot() == before


def test_a_file_may_add_its_own_classes_and_name_its_objects(tmp_path: Path) -> None:
    w = WorldModel()
    w.load(write(tmp_path, "cherry.ttl",
                 ":CherryTomato rdfs:subClassOf agk:Tomato .\n"
                 ":c1 a :CherryTomato ; agk:name \"cherry one\" .\n"
                 ":s a agk:Stem .\n"
                 ":c1 agk:attachedTo :s .\n"
                 ":r a agk:TopographicRelation ; agk:source :s ; agk:target :c1 ; agk:x 1 ; agk:y 2 ; agk:z 3 .\n"))
    assert w.objects() == ["cherry one", "s"]
    assert vec(w.relation("cherry one", "s")) == [-1.0, -2.0, -3.0]
    assert w.relation("cherry one", "s", "topological") is not None
    w.add_object("c2", ID.CherryTomato)
    assert (w.iri("c2"), RDF.type, ID.CherryTomato) in w.graph(ASSERTED)


def test_inline_data_is_attributed_to_its_label() -> None:
    w = WorldModel()
    w.load("greenhouse survey", data=HEADER + ":s a agk:Stem .\n:t a agk:Truss .\n"
           ":r a agk:TopographicRelation ; agk:source :s ; agk:target :t ; agk:x 0 ; agk:y 0 ; agk:z 1 .\n")
    rec = w.values("s", "t")[0]
    assert rec.origin == "nominal"
    agent = provenance.attributed_to(w.graph(PROVENANCE), rec.iri)
    assert w.graph(PROVENANCE).value(agent, RDFS.label) == Literal("greenhouse survey")


def test_a_physical_relation_from_a_file_holds_one_way_only(tmp_path: Path) -> None:
    w = WorldModel()
    w.load(write(tmp_path, "grip.ttl",
                 ":g a agk:Gripper .\n:t a agk:Truss .\n"
                 ":hold a agk:PhysicalRelation ; agk:source :g ; agk:target :t ; agk:model agk:ForceBalance .\n"))
    rel = w.relation("g", "t", "physical")
    assert rel.model == AGK.ForceBalance and rel.origin == "nominal"
    with pytest.raises(NotInvertibleError):
        w.relation("t", "g", "physical")


# --------------------------------------------------------------------------- bad files

BAD_FILES = {
    # id: (body, error class, words the message must contain)
    "unknown-class-term": (":a a agk:Stalk .\n", UnknownTermError, ["agk:Stalk"]),
    "unknown-property-term": (":stem agk:colour :red .\n", UnknownTermError, ["agk:colour"]),
    "unknown-foreign-class": (":q a :Nothing .\n", UnknownTermError, ["Nothing"]),
    "missing-z": (":r a agk:TopographicRelation ; agk:source :stem ; agk:target :truss ; agk:x 1.0 ; agk:y 2.0 .\n",
                  IntegrityError, ["agk:z", "r"]),
    "nan-z": (":r a agk:TopographicRelation ; agk:source :stem ; agk:target :truss ; agk:x 1.0 ; agk:y 2.0 ; "
              "agk:z \"NaN\"^^xsd:double .\n", IntegrityError, ["agk:z", "finite"]),
    "inf-x": (":r a agk:TopographicRelation ; agk:source :stem ; agk:target :truss ; agk:x \"-INF\"^^xsd:double ; "
              "agk:y 2.0 ; agk:z 1.0 .\n", IntegrityError, ["agk:x", "finite"]),
    "overflowing-y": (":r a agk:TopographicRelation ; agk:source :stem ; agk:target :truss ; agk:x 0 ; agk:y 1e999 ; "
                      "agk:z 1.0 .\n", IntegrityError, ["agk:y"]),
    "string-z": (":r a agk:TopographicRelation ; agk:source :stem ; agk:target :truss ; agk:x 1 ; agk:y 2 ; "
                 "agk:z \"high\" .\n", IntegrityError, ["agk:z", "high"]),
    "boolean-x": (":r a agk:TopographicRelation ; agk:source :stem ; agk:target :truss ; agk:x true ; agk:y 2 ; "
                  "agk:z 3 .\n", IntegrityError, ["agk:x"]),
    "two-z": (":r a agk:TopographicRelation ; agk:source :stem ; agk:target :truss ; agk:x 1 ; agk:y 2 ; "
              "agk:z 3, 4 .\n", IntegrityError, ["agk:z"]),
    "undefined-target": (":r a agk:TopographicRelation ; agk:source :stem ; agk:target :nowhere ; agk:x 1 ; "
                         "agk:y 2 ; agk:z 3 .\n", UnknownTermError, ["nowhere"]),
    "missing-source": (":r a agk:TopographicRelation ; agk:target :stem ; agk:x 1 ; agk:y 2 ; agk:z 3 .\n",
                       IntegrityError, ["agk:source"]),
    "relation-to-itself": (":r a agk:TopographicRelation ; agk:source :stem ; agk:target :stem ; agk:x 1 ; "
                           "agk:y 2 ; agk:z 3 .\n", IntegrityError, ["itself"]),
    "physical-without-model": (":r a agk:PhysicalRelation ; agk:source :gripper ; agk:target :truss .\n",
                               IntegrityError, ["agk:model"]),
    "connection-to-nothing": (":new-pot a agk:Pot ; agk:connects :nowhere .\n", UnknownTermError, ["nowhere"]),
    "connected-to-itself": (":new-pot a agk:Pot ; agk:connects :new-pot .\n", IntegrityError, ["itself"]),
    "part-of-cycle": (":a a agk:Stem ; agk:partOf :b .\n:b a agk:Plant ; agk:partOf :c .\n"
                      ":c a agk:Greenhouse ; agk:partOf :a .\n", IntegrityError, ["cycle"]),
    "cycle-with-the-world": (":new-arm a agk:Arm ; agk:hasPart :robot .\n:new-arm agk:partOf :robot .\n",
                             IntegrityError, ["cycle"]),
    "cycle-with-the-world-2": (":robot agk:partOf :camera .\n", IntegrityError, ["cycle"]),
    "duplicate-of-a-world-name": (":stalk a agk:Stem ; agk:name \"stem\" .\n", IntegrityError, ["'stem'"]),
    "duplicate-inside-the-file": (":a a agk:Stem ; agk:name \"twin\" .\n:b a agk:Leaf ; agk:name \"twin\" .\n",
                                  IntegrityError, ["'twin'"]),
    "two-names": (":q a agk:Stem ; agk:name \"q1\", \"q2\" .\n", IntegrityError, ["names"]),
    "padded-name": (":q a agk:Stem ; agk:name \" q\" .\n", IntegrityError, ["' q'"]),
}


@pytest.mark.parametrize("case", list(BAD_FILES), ids=list(BAD_FILES))
def test_a_bad_world_file_is_refused_and_changes_nothing(thesis: WorldModel, tmp_path: Path, case: str) -> None:
    body, error, words = BAD_FILES[case]
    # a valid object first, so that a partial write would show
    path = write(tmp_path, f"bad-{case}.ttl", ":fresh-leaf a agk:Leaf .\n" + body)
    objects = thesis.objects()
    before = thesis.snapshot()
    with pytest.raises(error) as err:
        thesis.load(path)
    assert isinstance(err.value, AgrikbError)
    message = str(err.value)
    assert path.name in message
    for word in words:
        assert word in message
    assert thesis.snapshot() == before
    assert thesis.objects() == objects


@pytest.mark.parametrize(("body", "line"), [
    (":a a agk:Stem .\n\n\n:b a agk:Stem ;; ] .\n", 8),
    (":a a agk:Stem .\n:a agk:name \"abc .\n", 6),
    (":a a agk:Stem .\n:b a foo:Stem .\n", 6),
    ("\n\n\nthis is not turtle\n", 8),
    (":a a agk:Stem .\n:b a agk:Stem\n", 6),
], ids=["double-semicolon", "unterminated-string", "unbound-prefix", "prose", "missing-final-dot"])
def test_malformed_turtle_names_the_file_and_line(thesis: WorldModel, tmp_path: Path, body: str,
                                                  line: int) -> None:
    path = write(tmp_path, "broken-world.ttl", body)
    before = thesis.snapshot()
    with pytest.raises(InputError) as err:
        thesis.load(path)
    assert str(err.value).startswith(f"broken-world.ttl, line {line}:")
    assert thesis.snapshot() == before


def test_a_missing_file_is_an_input_error(thesis: WorldModel, tmp_path: Path) -> None:
    before = thesis.snapshot()
    missing = tmp_path / "no-such-world.ttl"
    with pytest.raises(InputError) as err:
        thesis.load(missing)
    assert str(missing) in str(err.value)
    with pytest.raises(InputError):
        thesis.load(tmp_path)  # a directory is no file either
    assert thesis.snapshot() == before


def test_an_unreadable_or_unknown_kind_of_file_is_an_input_error(thesis: WorldModel, tmp_path: Path) -> None:
    before = thesis.snapshot()
    latin = tmp_path / "latin1.ttl"
    latin.write_bytes(b"# caf\xe9\n")
    with pytest.raises(InputError) as err:
        thesis.load(latin)
    assert "latin1.ttl" in str(err.value)
    notes = tmp_path / "notes.txt"
    notes.write_text("stem\n")
    with pytest.raises(InputError) as err:
        thesis.load(notes)
    assert "notes.txt" in str(err.value) and ".txt" in str(err.value)
    assert thesis.snapshot() == before


@pytest.mark.parametrize(("name", "body", "error"), [
    ("spaced.ttl", "<https://w3id.org/agrikb/id/x y> a agk:Leaf .\n", InputError),  # an IRI with a space
    ("rename.ttl", ":stem agk:name \"stalk\" .\n", IntegrityError),  # a second name for an object
])
def test_a_refused_file_changes_nothing(thesis: WorldModel, tmp_path: Path, name: str, body: str, error) -> None:
    path = write(tmp_path, name, body)
    before = thesis.snapshot()
    with pytest.raises(error):
        thesis.load(path)
    assert thesis.snapshot() == before


def test_reloading_a_relation_with_another_vector_records_a_revision(thesis: WorldModel, tmp_path: Path) -> None:
    path = write(tmp_path, "moved.ttl", ":origin-robot a agk:TopographicRelation ; agk:source :origin ; "
                 "agk:target :robot ; agk:x 5.0 ; agk:y 1.0 ; agk:z 3.0 .\n")
    thesis.load(path)
    assert len(list(thesis.graph(ASSERTED).objects(ID["origin-robot"], AGK.x))) == 1
    assert vec(thesis.relation("origin", "robot")) == [5.0, 1.0, 3.0]
    assert len(thesis.history("origin", "robot")) == 2


def test_disconnect_removes_a_connection_stated_both_ways(tmp_path: Path) -> None:
    w = WorldModel()
    w.load(write(tmp_path, "both.ttl", ":p a agk:Pot ; agk:connects :g .\n:g a agk:Ground ; agk:connects :p .\n"))
    w.disconnect("p", "g")
    assert list(w.graph(ASSERTED).triples((None, AGK.connects, None))) == []


# --------------------------------------------------------------------------- save and load


def record(w: WorldModel) -> dict:
    """Everything a user reads back about the relations: vectors, origins, histories, value records."""
    out = {}
    for kind in ("topographic", "topological", "physical"):
        for r in w.relations(kind):
            out[(kind, r.source, r.target)] = (
                None if r.vector is None else vec(r), r.origin, r.model, r.iri,
                [(v.iri, v.revision, v.origin, v.time, None if v.vector is None else list(v.vector))
                 for v in w.values(r.source, r.target, kind)])
    return out


@pytest.fixture
def busy(thesis: WorldModel) -> WorldModel:
    """The thesis world after some work: a measurement, a derivation, an update, a shift, a grasp."""
    execution = thesis.record_execution(LOOK, "stem", "robot", instruments=["camera"])
    thesis.set_relation("robot", "stem", [2.0, 4.0, 0.0], Measured(execution))
    thesis.derive("robot", "truss")
    thesis.set_relation("truss", "robot", [0.0, 0.0, 0.5], Nominal("a second look"))
    thesis.shift("robot", [0.0, 0.0, 0.5])
    thesis.connect("gripper", "truss")
    thesis.add_physical_relation("gripper", "truss", AGK.MaximumPressure, Nominal())
    thesis.add_object('tomate "rouge" {x} #1', "Tomato", part_of="truss")
    thesis.add_object("a\nb", "Leaf")
    thesis.set_relation('tomate "rouge" {x} #1', "a\nb", [1.0, 2.0, 3.0], Nominal("ü-survey"))
    return thesis


def test_a_saved_world_reads_back_the_same(busy: WorldModel, tmp_path: Path) -> None:
    path = tmp_path / "w.trig"
    busy.save(path)
    again = WorldModel()
    again.load(path)
    assert again.objects() == busy.objects()
    assert record(again) == record(busy)
    assert again.history("robot", "truss") == busy.history("robot", "truss")
    assert len(again.history("robot", "truss")) == 3
    assert again.snapshot() == busy.snapshot()
    # the reloaded world goes on: the next value is a revision of the saved one
    newest = again.history("robot", "truss")[0]
    again.set_relation("robot", "truss", [0.0, 0.0, 0.0], Nominal())
    assert again.history("robot", "truss")[1:] == busy.history("robot", "truss")
    assert again.values("robot", "truss")[0].revision == 4
    assert again.history("robot", "truss")[1] == newest
    assert again.record_execution(LOOK, "truss", "robot") == ID["execution/robot/2"]


def test_a_saved_world_keeps_its_inferred_parts(busy: WorldModel, tmp_path: Path) -> None:
    path = tmp_path / "w.trig"
    busy.save(path)
    again = WorldModel()
    again.load(path)
    assert again.parts("plant") == busy.parts("plant")
    assert 'tomate "rouge" {x} #1' in again.parts("plant")


def test_loading_a_saved_world_over_a_name_clash_changes_nothing(busy: WorldModel, tmp_path: Path) -> None:
    path = tmp_path / "w.trig"
    busy.save(path)
    other = WorldModel()
    other.load(write(tmp_path, "clash.ttl", ":stalk a agk:Stem ; agk:name \"stem\" .\n"))
    before = other.snapshot()
    with pytest.raises(IntegrityError) as err:
        other.load(path)
    assert "w.trig" in str(err.value) and "stem" in str(err.value)
    assert other.snapshot() == before
    # loading it into the world it came from adds nothing
    before = busy.snapshot()
    busy.load(path)
    assert busy.snapshot() == before


def test_a_damaged_saved_world_is_refused(busy: WorldModel, tmp_path: Path) -> None:
    path = tmp_path / "w.trig"
    busy.save(path)
    damaged = tmp_path / "damaged.trig"
    damaged.write_text(path.read_text(encoding="utf-8")[:-60], encoding="utf-8")
    w = WorldModel()
    w.load(PRIOR)
    before = w.snapshot()
    with pytest.raises(InputError) as err:
        w.load(damaged)
    assert "damaged.trig" in str(err.value)
    assert w.snapshot() == before
    np.testing.assert_allclose(vec(w.relation("origin", "robot")), [1.0, 1.0, 3.0])


JSONLD = """{"@context": %s,
 "@id": "https://w3id.org/agrikb/id/leaf-x", "@type": "agk:Leaf", "agk:name": "leaf-x"}"""
INLINE = '{"agk": "https://w3id.org/agrikb/ontology#"}'


def json_ld(where: Path, context: str) -> Path:
    """w.jsonld with ``context`` as its @context, beside a context.jsonld it may name."""
    (where / "context.jsonld").write_text('{"@context": ' + INLINE + "}", encoding="utf-8")
    doc = where / "w.jsonld"
    doc.write_text(JSONLD % context, encoding="utf-8")
    return doc


def refused_unchanged(path: Path, message: str) -> None:
    """Loading ``path`` into a world model is an InputError matching ``message`` that changes nothing."""
    world = WorldModel()
    before = world.snapshot()
    with pytest.raises(InputError, match=message):
        world.load(path)
    assert world.snapshot() == before


@pytest.mark.parametrize("context", ['"file://{tmp}/context.jsonld"', '"http://127.0.0.1:9/context.jsonld"',
                                     '[{INLINE}, "context.jsonld"]'], ids=["file", "http", "relative in a list"])
def test_a_json_ld_file_fetches_no_context(tmp_path: Path, context: str) -> None:
    doc = json_ld(tmp_path, context.format(tmp=tmp_path, INLINE=INLINE))
    refused_unchanged(doc, r"w.jsonld: its JSON-LD @context .* would be fetched")


def test_a_json_ld_context_is_fetched_only_when_asked_for(tmp_path: Path) -> None:
    doc = json_ld(tmp_path, f'"file://{tmp_path}/context.jsonld"')
    world = WorldModel()
    world.load(doc, fetch_contexts=True)
    assert world.has_object("leaf-x")
    inline = tmp_path / "inline.jsonld"
    inline.write_text(JSONLD.replace("leaf-x", "leaf-y") % INLINE, encoding="utf-8")
    world.load(inline)
    assert world.has_object("leaf-y")


def laughs(levels: int) -> str:
    """An RDF/XML file whose entity &lolN; expands to 3 * 10**N characters."""
    decls = ['<!ENTITY lol0 "lol">'] + [f'<!ENTITY lol{i} "{f"&lol{i - 1};" * 10}">' for i in range(1, levels + 1)]
    return ('<?xml version="1.0"?>\n<!DOCTYPE rdf:RDF [\n' + "\n".join(decls) + "\n]>\n"
            '<rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#" '
            'xmlns:agk="https://w3id.org/agrikb/ontology#">\n'
            f'<rdf:Description rdf:about="urn:x"><agk:name>&lol{levels};</agk:name></rdf:Description>\n</rdf:RDF>\n')


def test_a_billion_laughs_file_is_refused_before_it_expands(tmp_path: Path) -> None:
    lol = tmp_path / "lol.rdf"
    lol.write_text(laughs(9), encoding="utf-8")
    refused_unchanged(lol, r"lol.rdf: the XML entity &lol9; expands to 3,000,000,000 characters")


def test_the_entity_limit_is_an_option(tmp_path: Path) -> None:
    small = tmp_path / "small.rdf"
    small.write_text(laughs(3), encoding="utf-8")  # 3,000 characters
    with pytest.raises(InputError, match="more than the limit of 1,000"):
        WorldModel().load(small, entity_limit=1000)
    world = WorldModel()
    world.load(small)  # within the default limit: read, the entity expanded
    assert (URIRef("urn:x"), AGK.name, Literal("lol" * 1000)) in world.graph(ASSERTED)


@pytest.mark.parametrize("bulk", [True, False], ids=["bulk", "ordinary"])
def test_a_term_longer_than_the_parsers_limit_is_refused_by_both_loaders(tmp_path: Path, bulk: bool) -> None:
    huge = tmp_path / "huge.ttl"  # Oxigraph's parser stops at 16 MiB with a MemoryError; rdflib reads on
    huge.write_text(f'<urn:x> a <{AGK.Stem}> ; <{AGK.name}> "{"x" * (17 * 1024 * 1024)}" .\n', encoding="utf-8")
    world = WorldModel()
    before = world.snapshot()
    with pytest.raises(InputError, match=r"^huge.ttl: a term \(a literal or an IRI\) longer than the limit of "
                                         r"16,777,216 bytes"):
        world.load(huge, bulk=bulk)
    assert world.snapshot() == before
