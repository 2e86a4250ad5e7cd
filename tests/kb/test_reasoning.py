"""The fast reasoner against the reference: the OWL 2 RL rules agrikb runs (RuleReasoner) give the
same inferred graph as owlrl on the thesis worlds, the extensions and a generated greenhouse, and
absorbing additions one by one gives what a closure from scratch gives."""

from __future__ import annotations

import random
from collections import Counter
from pathlib import Path

import pytest
from rdflib import OWL, RDF, BNode, Literal, URIRef

from agrikb.kb.namespace import AGK
from agrikb.kb.provenance import Nominal
from agrikb.kb.reasoning import VALUE_PREDICATES, ClosureReasoner, RuleReasoner, owlrl_closure
from agrikb.kb.world import ASSERTED, INFERRED, WorldModel
from agrikb.sim.generate import generate

from ..data import EXTENSIONS, WORLDS

GENID = "/.well-known/genid/"


def closure(world: WorldModel) -> Counter:
    """The inferred graph, skolemized blank nodes made anonymous (each load names them anew)."""
    world.ensure_inferred()
    return Counter(tuple("GENID" if GENID in str(x) else x for x in t) for t in world.graph(INFERRED))


def loaded(files: list[Path], spec: str = "memory", reasoner: object = None) -> WorldModel:
    w = WorldModel.open(spec, reasoner=reasoner)
    for f in files:
        w.load(f)
    return w


THESIS = [WORLDS / "thesis-prior.ttl", WORLDS / "thesis-plant.ttl", WORLDS / "thesis-task.ttl"]


# A full closure joins through Oxigraph's indexes below RuleReasoner.in_memory statements and over
# Python sets above: both ways must give owlrl's closure.
MODES = pytest.mark.parametrize("in_memory", [10**9, 0], ids=["indexes", "in-memory"])


@MODES
@pytest.mark.parametrize("files", [
    THESIS,
    THESIS + [EXTENSIONS / "clip.ttl", EXTENSIONS / "rfid-scan.ttl"],  # classes a world file defines
    THESIS[:2] + [WORLDS / "cutter.ttl", WORLDS / "harvest-task.ttl"],
], ids=["thesis", "thesis+extensions", "harvest"])
def test_rules_give_owlrls_closure(files: list[Path], in_memory: int) -> None:
    fast = closure(loaded(files, reasoner=RuleReasoner(in_memory)))
    assert fast == closure(loaded(files, "memory:rdflib", owlrl_closure))
    assert sum(fast.values()) > 100


@MODES
def test_a_class_declared_below_owl_thing_gives_no_owl_thing_types(tmp_path: Path, in_memory: int) -> None:
    path = tmp_path / "things.ttl"
    path.write_text("@prefix agk: <https://w3id.org/agrikb/ontology#> .\n"
                    "@prefix owl: <http://www.w3.org/2002/07/owl#> .\n"
                    "@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .\n"
                    "@prefix : <https://w3id.org/agrikb/id/> .\n"
                    ":Marker a owl:Class ; rdfs:subClassOf owl:Thing .\n:Tag a owl:Class ; rdfs:subClassOf :Marker .\n"
                    ":t a :Tag .\n:stem-marker a :Marker .\n", encoding="utf-8")
    files = [*THESIS, path]
    fast = closure(loaded(files, reasoner=RuleReasoner(in_memory)))
    assert fast == closure(loaded(files, "memory:rdflib", owlrl_closure))
    assert not any(t[2] == OWL.Thing for t in fast)


@MODES
def test_rules_give_owlrls_closure_on_a_generated_greenhouse(tmp_path: Path, in_memory: int) -> None:
    path = generate(tmp_path / "gh.ttl", 4, seed=3, progress=False)
    fast = closure(loaded([path], reasoner=RuleReasoner(in_memory)))
    assert fast == closure(loaded([path], "memory:rdflib", owlrl_closure))
    # The mereology the decision loop relies on: a tomato is part of its plant and of the greenhouse.
    w = loaded([path])
    assert "tomato-p0-0-0" in w.parts("plant-p0") and "tomato-p0-0-0" in w.parts("greenhouse")


def test_the_rules_run_on_an_rdflib_store_too() -> None:
    assert closure(loaded(THESIS, "memory:rdflib")) == closure(loaded(THESIS))


def test_absorbing_additions_gives_the_closure_from_scratch() -> None:
    w = loaded(THESIS)
    w.ensure_inferred()
    w.add_object("truss-2", "Truss")
    w.add_object("peduncle-2", "Peduncle")
    w.connect("peduncle-2", "stem", attached=True)
    w.connect("truss-2", "peduncle-2", attached=True)
    w.add_object("tomato-9", "Tomato", part_of="truss-2")
    w.set_relation("peduncle-2", "truss-2", [0.1, 0.0, -0.1], Nominal("test"))
    assert w.pending_inference().absorb and not w.pending_inference().recompute  # absorbed, not recomputed
    assert "tomato-9" in w.parts("plant")  # through attachedTo o partOf, two attachments deep
    kept_up_as_from_scratch(w)


def test_what_a_node_was_known_not_to_be_part_of_is_looked_up_again_once_it_is() -> None:
    """A join's lookup that found nothing (what a new peduncle is part of) is kept as nothing until a
    statement answers it: a truss attached to the peduncle after it became part of a rack is part
    of the rack too."""
    w = loaded(THESIS)
    w.ensure_inferred()
    w.add_object("peduncle-2", "Peduncle")
    w.add_object("truss-2", "Truss")
    w.connect("truss-2", "peduncle-2", attached=True)  # what is peduncle-2 part of? nothing
    w.ensure_inferred()
    w.disconnect("truss", "peduncle")  # a removal keeps every lookup that found nothing as it was
    w.ensure_inferred()
    w.add_object("rack", "PhysicalObject")  # part of nothing: nothing more is concluded of peduncle-2
    w.assert_facts([(w.iri("peduncle-2"), AGK.partOf, w.iri("rack"))])
    w.ensure_inferred()
    assert "truss-2" in w.parts("rack")
    w.add_object("truss-3", "Truss")
    w.connect("truss-3", "peduncle-2", attached=True)  # the same lookup, answered now
    w.ensure_inferred()
    assert "truss-3" in w.parts("rack")
    kept_up_as_from_scratch(w)


def test_a_node_the_facts_no_longer_describe_loses_what_was_concluded_about_it() -> None:
    """Whether the asserted facts describe a node is kept from one inference to the next until a
    statement about it is asserted or removed: a truss whose own statements are all taken out of
    the store loses the conclusions about it."""
    w = loaded(THESIS)
    w.add_object("truss-2", "Truss")
    w.connect("truss-2", "peduncle", attached=True)
    w.ensure_inferred()
    truss = w.iri("truss-2")
    assert (truss, AGK.partOf, w.iri("plant")) in w.graph(INFERRED)
    w.add_object("tomato-9", "Tomato", part_of="truss-2")  # truss-2 looked at again: described
    w.ensure_inferred()
    own = [t for t in w.graph(ASSERTED) if t[0] == truss]
    w.store.remove(ASSERTED, own)
    w.note_asserted(removed=own)
    w.ensure_inferred()
    assert not [t for t in w.graph(INFERRED) if t[0] == truss]
    kept_up_as_from_scratch(w)


def closure_of_reference(world: WorldModel) -> Counter:
    """What owlrl infers from the same asserted facts."""
    ref = WorldModel.open("memory:rdflib", reasoner=owlrl_closure)
    ref.store.add(ASSERTED, list(world.graph(ASSERTED)))
    ref.infer()
    return closure(ref)


def kept_up_as_from_scratch(world: WorldModel) -> None:
    """The inferred graph kept up incrementally is the closure from scratch, and owlrl's."""
    incremental = closure(world)
    world.infer()
    assert incremental == closure(world) == closure_of_reference(world)


def test_a_removal_is_retracted_and_gives_the_closure_from_scratch() -> None:
    w = loaded(THESIS)
    assert "truss" in w.parts("plant")
    w.disconnect("truss", "peduncle")
    assert w.pending_inference().retract and not w.pending_inference().recompute  # retracted, not recomputed
    assert "truss" not in w.parts("plant")
    kept_up_as_from_scratch(w)


def test_a_removal_with_a_closure_function_recomputes_it_all() -> None:
    w = loaded(THESIS, reasoner=owlrl_closure)
    w.disconnect("truss", "peduncle")
    assert w.pending_inference().recompute
    assert "truss" not in w.parts("plant")
    assert closure(w) == closure_of_reference(w)


def structural_statements(world: WorldModel) -> list:
    return sorted(t for t in world.graph(ASSERTED) if t[1] not in VALUE_PREDICATES)


def retracted_equals_recomputed(world: WorldModel, removed: list) -> None:
    """Take ``removed`` out of the asserted graph, retract them, and compare with a closure from
    scratch of what is left."""
    world.store.remove(ASSERTED, removed)
    world.reasoner.retract(world.store, removed)
    retracted = closure(world)
    world.infer()
    assert retracted == closure(world), removed


@pytest.mark.parametrize("files", [
    THESIS,
    THESIS + [EXTENSIONS / "clip.ttl", EXTENSIONS / "rfid-scan.ttl"],
    THESIS[:2] + [WORLDS / "cutter.ttl", WORLDS / "harvest-task.ttl"],
    "generated",
], ids=["thesis", "thesis+extensions", "harvest", "generated"])
def test_retracting_any_statements_gives_the_closure_from_scratch(files: object, tmp_path: Path) -> None:
    """Delete and rederive against a full closure: single statements of every predicate, a few at
    once, and every statement about one resource (its remaining inferences must go too)."""
    if files == "generated":
        files = [generate(tmp_path / "gh.ttl", 3, seed=5, progress=False)]
    w = loaded(files)  # type: ignore[arg-type]
    w.ensure_inferred()
    rng = random.Random(7)
    by_predicate: dict = {}
    for t in structural_statements(w):
        by_predicate.setdefault(t[1], []).append(t)
    for statements in by_predicate.values():  # one of each predicate, schema statements included
        retracted_equals_recomputed(w, [rng.choice(statements)])
    for _ in range(15):
        retracted_equals_recomputed(w, rng.sample(structural_statements(w), 3))
    for _ in range(5):
        s = rng.choice(structural_statements(w))[0]
        retracted_equals_recomputed(w, [t for t in structural_statements(w) if t[0] == s])


def test_a_statement_removed_and_added_again_before_inference_keeps_its_entailments() -> None:
    w = loaded(THESIS)
    w.ensure_inferred()
    before = closure(w)
    w.disconnect("truss", "peduncle")
    w.connect("truss", "peduncle", attached=True)
    pending = w.pending_inference()
    assert pending.retract and pending.absorb and not pending.recompute
    assert "truss" in w.parts("plant")
    assert closure(w) == before
    w.add_object("truss-2", "Truss")
    w.connect("truss-2", "peduncle", attached=True)
    w.disconnect("truss-2", "peduncle")  # added and removed again before inference
    assert "truss-2" not in w.parts("plant")
    kept_up_as_from_scratch(w)


def test_a_closure_function_is_still_accepted() -> None:
    w = loaded(THESIS, reasoner=owlrl_closure)
    assert isinstance(w.reasoner, ClosureReasoner)
    assert isinstance(loaded(THESIS).reasoner, RuleReasoner)
    assert closure(w) == closure(loaded(THESIS))


# Found by review: each of these left an inferred graph that a closure from scratch does not give.
EX = "http://example.org/"
A, B, C = (URIRef(EX + x) for x in "abc")


def world_of(statements: list, in_memory: int = 10**9) -> WorldModel:
    w = WorldModel.open("memory", reasoner=RuleReasoner(in_memory))
    w.store.add(ASSERTED, statements)
    w.infer()
    return w


def same_as_from_scratch(w: WorldModel) -> None:
    incremental = set(w.graph(INFERRED))
    w.infer()
    assert incremental == set(w.graph(INFERRED))


def test_a_statement_asserted_again_leaves_the_inferred_graph() -> None:
    w = loaded(THESIS)
    w.ensure_inferred()
    record = next(t for t in w.graph(ASSERTED) if str(t[0]).endswith("/topological/leaf/stem") and t[1] == RDF.type)
    w.store.remove(ASSERTED, [record])
    w.reasoner.retract(w.store, [record])
    assert record in w.graph(INFERRED)  # it still follows (the record has a source)
    w.store.add(ASSERTED, [record])
    w.reasoner.absorb(w.store, [record])
    assert record not in w.graph(INFERRED)
    same_as_from_scratch(w)


def test_a_resource_described_again_gets_the_conclusions_about_it() -> None:
    w = loaded(THESIS)
    w.ensure_inferred()
    peduncle = w.iri("peduncle")
    about = [t for t in structural_statements(w) if t[0] == peduncle]
    w.store.remove(ASSERTED, about)
    w.reasoner.retract(w.store, about)
    again = [(peduncle, AGK.attachedTo, w.iri("stem"))]
    w.store.add(ASSERTED, again)
    w.reasoner.absorb(w.store, again)
    assert (peduncle, AGK.connects, w.iri("truss")) in w.graph(INFERRED)  # truss attachedTo peduncle, read back
    same_as_from_scratch(w)


@MODES
def test_a_resource_with_only_a_value_left_is_no_longer_described(in_memory: int) -> None:
    w = world_of([(A, RDF.type, AGK.Truss), (A, AGK.partOf, B), (B, RDF.type, AGK.Truss), (B, AGK.x, Literal(1.0))],
                 in_memory)
    gone = [(B, RDF.type, AGK.Truss)]
    w.store.remove(ASSERTED, gone)
    w.reasoner.retract(w.store, gone)
    assert (B, AGK.hasPart, A) not in w.graph(INFERRED)
    same_as_from_scratch(w)


def test_removing_a_cell_of_a_property_chain_recompiles_the_rules() -> None:
    p, q, r = URIRef(EX + "p"), URIRef(EX + "q"), URIRef(EX + "r")
    first, second = BNode(), BNode()
    w = world_of([(r, OWL.propertyChainAxiom, first), (first, RDF.first, p), (first, RDF.rest, second),
                  (second, RDF.first, q), (second, RDF.rest, RDF.nil),
                  *((x, RDF.type, AGK.Truss) for x in (A, B, C)), (A, p, B), (B, q, C)])
    assert (A, r, C) in w.graph(INFERRED)
    gone = [(second, RDF.first, q)]
    w.store.remove(ASSERTED, gone)
    w.reasoner.retract(w.store, gone)
    assert (A, r, C) not in w.graph(INFERRED)
    same_as_from_scratch(w)


def test_retract_returns_what_the_inferred_graph_lost() -> None:
    rng = random.Random(1)
    for _ in range(10):
        w = loaded(THESIS)
        w.ensure_inferred()
        before = len(w.graph(INFERRED))
        gone = rng.sample(structural_statements(w), 4)
        w.store.remove(ASSERTED, gone)
        assert w.reasoner.retract(w.store, gone) == before - len(w.graph(INFERRED))


@MODES
def test_removals_and_additions_mixed_give_the_closure_from_scratch(in_memory: int, tmp_path: Path) -> None:
    """Removals and additions in any order between two inferences, as the world model queues them."""
    gen = generate(tmp_path / "gh.ttl", 3, seed=5, progress=False)
    for files, seed in ((THESIS, 1), (THESIS, 2), ([gen], 3)):
        rng = random.Random(seed)
        w = loaded(files, reasoner=RuleReasoner(in_memory))
        w.ensure_inferred()
        original = structural_statements(w)
        taken: list = []
        for _ in range(40):
            roll = rng.random()
            if roll < 0.35:
                batch = rng.sample(original, rng.randint(1, 4))
            elif roll < 0.5:
                s = rng.choice(original)[0]
                batch = [t for t in original if t[0] == s]
            elif roll < 0.8 and taken:
                batch = rng.sample(taken, min(rng.randint(1, 4), len(taken)))
                w.store.add(ASSERTED, batch)
                w.note_asserted(added=batch)
                continue
            else:
                w.ensure_inferred()
                same_as_from_scratch(w)
                continue
            w.store.remove(ASSERTED, batch)
            w.note_asserted(removed=batch)
            taken += batch
        w.ensure_inferred()
        same_as_from_scratch(w)


def test_a_list_that_is_no_property_chain_is_retracted_without_recompiling_the_rules() -> None:
    """A plan's list of actions changes no rule: a removal there is retracted, not recomputed."""
    w = loaded(THESIS)
    w.ensure_inferred()
    tables = w.reasoner.tables
    cell = next(t for t in structural_statements(w) if t[1] == RDF.first)
    w.store.remove(ASSERTED, [cell])
    w.reasoner.retract(w.store, [cell])
    assert w.reasoner.tables is tables
    same_as_from_scratch(w)
