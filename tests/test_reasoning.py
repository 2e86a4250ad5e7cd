"""The fast reasoner against the reference: the OWL 2 RL rules agrikb runs (RuleReasoner) give the
same inferred graph as owlrl on the thesis worlds, the extensions and a generated greenhouse, and
absorbing additions one by one gives what a closure from scratch gives."""

from __future__ import annotations

import random
from collections import Counter
from pathlib import Path

import pytest

from agrikb.generate import generate
from agrikb.provenance import Nominal
from agrikb.reasoning import VALUE_PREDICATES, ClosureReasoner, RuleReasoner, owlrl_closure
from agrikb.world import ASSERTED, INFERRED, WorldModel

from .data import EXTENSIONS, WORLDS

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
    assert w._added and not w._stale  # absorbed, not recomputed
    incremental = closure(w)
    assert "tomato-9" in w.parts("plant")  # through attachedTo o partOf, two attachments deep
    w.infer()
    assert incremental == closure(w)
    assert incremental == closure_of_reference(w)


def closure_of_reference(world: WorldModel) -> Counter:
    """What owlrl infers from the same asserted facts."""
    ref = WorldModel.open("memory:rdflib", reasoner=owlrl_closure)
    ref.store.add(ASSERTED, list(world.graph(ASSERTED)))
    ref.infer()
    return closure(ref)


def test_a_removal_is_retracted_and_gives_the_closure_from_scratch() -> None:
    w = loaded(THESIS)
    assert "truss" in w.parts("plant")
    w.disconnect("truss", "peduncle")
    assert w._removed and not w._stale  # retracted, not recomputed
    assert "truss" not in w.parts("plant")
    retracted = closure(w)
    w.infer()
    assert retracted == closure(w) == closure_of_reference(w)


def test_a_removal_with_a_closure_function_recomputes_it_all() -> None:
    w = loaded(THESIS, reasoner=owlrl_closure)
    w.disconnect("truss", "peduncle")
    assert w._stale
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
    assert w._removed and w._added and not w._stale
    assert "truss" in w.parts("plant")
    assert closure(w) == before
    w.add_object("truss-2", "Truss")
    w.connect("truss-2", "peduncle", attached=True)
    w.disconnect("truss-2", "peduncle")  # added and removed again before inference
    assert "truss-2" not in w.parts("plant")
    incremental = closure(w)
    w.infer()
    assert incremental == closure(w) == closure_of_reference(w)


def test_a_closure_function_is_still_accepted() -> None:
    w = loaded(THESIS, reasoner=owlrl_closure)
    assert isinstance(w.reasoner, ClosureReasoner)
    assert isinstance(loaded(THESIS).reasoner, RuleReasoner)
    assert closure(w) == closure(loaded(THESIS))
