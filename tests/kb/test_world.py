"""The world model API: objects and parts, relations read either way, paths, derivation, shifts,
neighbours, inference of plant parts, bad writes that must change nothing, and awkward names."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rdflib import RDF, Literal, URIRef
from rdflib.namespace import PROV

from agrikb import (
    AgrikbError,
    Derived,
    IntegrityError,
    Measured,
    Nominal,
    NotInvertibleError,
    UnknownTermError,
    WorldModel,
)
from agrikb.kb.namespace import AGK, ID
from agrikb.kb.world import ASSERTED, INFERRED, PROVENANCE

from ..data import LOOK, PLANT, PRIOR


def vec(relation) -> list[float]:
    assert relation is not None and relation.vector is not None
    return [float(c) + 0.0 for c in relation.vector]


def close(relation, expected: list[float]) -> None:
    np.testing.assert_allclose(vec(relation), expected, atol=1e-12)


@pytest.fixture
def prior() -> WorldModel:
    """The thesis' prior world (fig. 3.5), fresh for each test: cheap, no inference."""
    w = WorldModel()
    w.load(PRIOR)
    return w


@pytest.fixture
def thesis() -> WorldModel:
    """The prior world set in its plant, fresh for each test (for tests that write and infer)."""
    w = WorldModel()
    w.load(PRIOR)
    w.load(PLANT)
    return w


@pytest.fixture(scope="module")
def inferred() -> WorldModel:
    """The prior world in its plant with the closure computed once; tests must only read it."""
    w = WorldModel()
    w.load(PRIOR)
    w.load(PLANT)
    w.infer()
    return w


def measure_robot_stem(w: WorldModel, vector=(2.0, 4.0, 0.0)) -> URIRef:
    execution = w.record_execution(LOOK, "stem", "robot", instruments=["camera"])
    w.set_relation("robot", "stem", list(vector), Measured(execution))
    return execution


# --------------------------------------------------------------------------- objects


def test_add_object_creates_a_named_object_of_its_class(prior: WorldModel) -> None:
    iri = prior.add_object("stem-2", "Stem")
    assert prior.iri("stem-2") == iri
    assert prior.name(iri) == "stem-2"
    assert prior.has_object("stem-2")
    assert (iri, RDF.type, AGK.Stem) in prior.graph(ASSERTED)
    # the class may also be given prefixed or as an IRI
    assert (prior.add_object("leaf-2", "agk:Leaf"), RDF.type, AGK.Leaf) in prior.graph(ASSERTED)
    assert (prior.add_object("leaf-3", AGK.Leaf), RDF.type, AGK.Leaf) in prior.graph(ASSERTED)
    leaf = prior.add_object("leaf-4", "Leaf", part_of="stem-2")
    assert (leaf, AGK.partOf, iri) in prior.graph(ASSERTED)


@pytest.mark.parametrize("cls", ["Stalk", "agk:Stalk", "Relation", "TopographicRelation"])
def test_add_object_with_an_unknown_class_is_refused(prior: WorldModel, cls: str) -> None:
    before = prior.snapshot()
    with pytest.raises(UnknownTermError) as err:
        prior.add_object("thing", cls)
    assert cls in str(err.value)
    assert prior.snapshot() == before
    assert not prior.has_object("thing")


def test_add_object_with_a_taken_name_is_refused(prior: WorldModel) -> None:
    prior.add_object("spare", "Leaf")
    before = prior.snapshot()
    for name, cls in (("stem", "Stem"), ("stem", "Leaf"), ("spare", "Tomato")):
        with pytest.raises(IntegrityError) as err:
            prior.add_object(name, cls)
        assert repr(name) in str(err.value)
    assert prior.snapshot() == before


@pytest.mark.parametrize("name", ["", " leaf", "leaf ", "\nleaf", "   "])
def test_add_object_with_an_empty_or_padded_name_is_refused(prior: WorldModel, name: str) -> None:
    before = prior.snapshot()
    with pytest.raises(IntegrityError):
        prior.add_object(name, "Leaf")
    assert prior.snapshot() == before


def test_add_object_part_of_an_unknown_whole_is_undone(prior: WorldModel) -> None:
    before = prior.snapshot()
    with pytest.raises(UnknownTermError) as err:
        prior.add_object("leaf-9", "Leaf", part_of="no-such-stem")
    assert "no-such-stem" in str(err.value)
    assert prior.snapshot() == before
    assert not prior.has_object("leaf-9")


# --------------------------------------------------------------------------- mereology


@pytest.fixture
def nested(prior: WorldModel) -> WorldModel:
    prior.add_object("plant-2", "Plant")
    prior.add_object("stem-2", "Stem", part_of="plant-2")
    prior.add_object("leaf-2", "Leaf", part_of="stem-2")
    return prior


@pytest.mark.parametrize(("part", "whole"), [("plant-2", "leaf-2"), ("plant-2", "stem-2"),
                                             ("stem-2", "leaf-2"), ("plant-2", "plant-2")])
def test_add_part_refuses_a_part_whole_cycle(nested: WorldModel, part: str, whole: str) -> None:
    before = nested.snapshot()
    with pytest.raises(IntegrityError) as err:
        nested.add_part(part, whole)
    assert "cycle" in str(err.value)
    assert nested.snapshot() == before


def test_add_part_sees_has_part_from_a_file() -> None:
    w = WorldModel()
    w.load("parts.ttl", data="@prefix agk: <https://w3id.org/agrikb/ontology#> .\n"
                             "@prefix : <https://w3id.org/agrikb/id/> .\n"
                             ":p a agk:Plant ; agk:hasPart :s .\n:s a agk:Stem .\n")
    before = w.snapshot()
    with pytest.raises(IntegrityError):
        w.add_part("p", "s")
    assert w.snapshot() == before
    w.add_part("s", "p")  # the same direction again is no cycle


# --------------------------------------------------------------------------- reading relations


def test_set_relation_reads_back_in_both_directions(prior: WorldModel) -> None:
    written = prior.set_relation("robot", "stem", [2.0, 4.0, 0.0], Nominal("a survey"))
    forward = prior.relation("robot", "stem")
    backward = prior.relation("stem", "robot")
    close(written, [2.0, 4.0, 0.0])
    close(forward, [2.0, 4.0, 0.0])
    close(backward, [-2.0, -4.0, 0.0])
    assert not forward.stored_reversed
    assert backward.stored_reversed
    assert (backward.source, backward.target) == ("stem", "robot")
    assert forward.iri == backward.iri and forward.value == backward.value
    assert forward.origin == backward.origin == "nominal"


def test_a_relation_from_the_file_reads_backwards_negated(prior: WorldModel) -> None:
    close(prior.relation("peduncle", "truss"), [1.0, -1.0, -0.5])
    back = prior.relation("truss", "peduncle")
    close(back, [-1.0, 1.0, 0.5])
    assert back.stored_reversed
    assert back.describe() == "truss -> peduncle [-1.0, 1.0, 0.5] (nominal)"


def test_relation_is_none_when_there_is_none(prior: WorldModel) -> None:
    assert prior.relation("robot", "truss") is None
    assert prior.relation("truss", "robot") is None


def test_set_relation_the_other_way_updates_the_stored_relation(prior: WorldModel) -> None:
    count = len(prior.relations())
    prior.set_relation("robot", "origin", [-2.0, -2.0, -2.0], Nominal())
    assert len(prior.relations()) == count
    stored = prior.relation("origin", "robot")
    assert stored.iri == ID["origin-robot"] and not stored.stored_reversed
    close(stored, [2.0, 2.0, 2.0])
    close(prior.relation("robot", "origin"), [-2.0, -2.0, -2.0])


def test_relation_to_itself_is_refused(prior: WorldModel) -> None:
    before = prior.snapshot()
    with pytest.raises(IntegrityError):
        prior.set_relation("stem", "stem", [0, 0, 0], Nominal())
    assert prior.snapshot() == before


def test_a_physical_relation_cannot_be_read_backwards(prior: WorldModel) -> None:
    written = prior.add_physical_relation("gripper", "truss", AGK.ForceBalance, Nominal())
    assert written.model == AGK.ForceBalance and written.vector is None
    assert prior.relation("gripper", "truss", "physical").model == AGK.ForceBalance
    with pytest.raises(NotInvertibleError) as err:
        prior.relation("truss", "gripper", "physical")
    assert "truss" in str(err.value) and "gripper" in str(err.value)
    # the topographic reading of the same pair is unaffected
    assert prior.relation("truss", "gripper") is None


def test_physical_relation_with_an_unknown_model_is_refused(prior: WorldModel) -> None:
    before = prior.snapshot()
    with pytest.raises(UnknownTermError):
        prior.add_physical_relation("gripper", "truss", AGK.Truss, Nominal())
    assert prior.snapshot() == before


# --------------------------------------------------------------------------- paths and derivation


def test_path_is_the_chain_through_the_measured_stem(prior: WorldModel) -> None:
    measure_robot_stem(prior)
    chain = prior.path("robot", "truss")
    assert [(r.source, r.target) for r in chain] == [("robot", "stem"), ("stem", "peduncle"),
                                                     ("peduncle", "truss")]
    assert [vec(r) for r in chain] == [[2.0, 4.0, 0.0], [0.0, 0.0, 4.0], [1.0, -1.0, -0.5]]
    backwards = prior.path("truss", "robot")
    assert [(r.source, r.target) for r in backwards] == [("truss", "peduncle"), ("peduncle", "stem"),
                                                         ("stem", "robot")]
    close(backwards[-1], [-2.0, -4.0, 0.0])


def test_derive_composes_the_path_vector(prior: WorldModel) -> None:
    measure_robot_stem(prior)
    derived = prior.derive("robot", "truss")
    close(derived, [3.0, 3.0, 3.5])
    assert derived.origin == "derived"
    assert derived.describe() == "robot -> truss [3.0, 3.0, 3.5] (derived)"
    close(prior.relation("robot", "truss"), [3.0, 3.0, 3.5])
    close(prior.relation("truss", "robot"), [-3.0, -3.0, -3.5])


def test_path_takes_the_fewest_hops() -> None:
    w = WorldModel()
    for n in ("a", "b", "c", "t", "z"):
        w.add_object(n, "Stem")
    # a long way round (a-b-c-t) and a short one (a-z-t, the second hop stored backwards)
    w.set_relation("a", "b", [1, 0, 0], Nominal())
    w.set_relation("b", "c", [1, 0, 0], Nominal())
    w.set_relation("c", "t", [1, 0, 0], Nominal())
    w.set_relation("a", "z", [0, 1, 0], Nominal())
    w.set_relation("t", "z", [0, 0, -5], Nominal())
    chain = w.path("a", "t")
    assert [(r.source, r.target) for r in chain] == [("a", "z"), ("z", "t")]
    close(chain[1], [0.0, 0.0, 5.0])
    close(w.derive("a", "t"), [0.0, 1.0, 5.0])
    # c-t is one hop, though c-b-a-z-t also joins them
    assert len(w.path("c", "t")) == 1


def test_no_path_between_unjoined_objects(prior: WorldModel) -> None:
    assert prior.path("robot", "truss") == []
    assert prior.path("stem", "stem") == []
    before = prior.snapshot()
    with pytest.raises(IntegrityError):
        prior.derive("robot", "truss")
    assert prior.snapshot() == before


# --------------------------------------------------------------------------- shift


def test_shift_corrects_relations_in_both_directions(prior: WorldModel) -> None:
    measure_robot_stem(prior)  # stored robot -> stem; origin-robot is stored origin -> robot
    untouched = prior.relation("stem", "peduncle")
    out = prior.shift("robot", [1.0, 1.0, 1.0])
    assert sorted((r.source, r.target) for r in out) == [("robot", "origin"), ("robot", "stem")]
    close(prior.relation("robot", "stem"), [1.0, 3.0, -1.0])       # robot -> X: v - d
    close(prior.relation("origin", "robot"), [2.0, 2.0, 4.0])      # X -> robot: v + d
    close(prior.relation("robot", "origin"), [-2.0, -2.0, -4.0])
    assert prior.relation("robot", "stem").origin == prior.relation("origin", "robot").origin == "derived"
    after = prior.relation("stem", "peduncle")
    assert after.value == untouched.value
    close(after, [0.0, 0.0, 4.0])


def test_shift_leaves_skipped_relations_alone(prior: WorldModel) -> None:
    measure_robot_stem(prior)
    old = prior.relation("origin", "robot").value
    prior.shift("robot", [1.0, 0.0, 0.0], skip=["origin"])
    assert prior.relation("origin", "robot").value == old
    close(prior.relation("origin", "robot"), [1.0, 1.0, 3.0])
    close(prior.relation("robot", "stem"), [1.0, 4.0, 0.0])


def test_a_motion_lets_go_of_what_it_leaves_far_behind_when_the_rest_still_places_it(prior: WorldModel) -> None:
    measure_robot_stem(prior)
    looked = prior.record_execution(LOOK, "truss", "robot", instruments=["camera"])
    prior.set_relation("robot", "truss", [3.0, 3.0, 3.5], Measured(looked))
    prior.add_object("crate", "Box")
    prior.set_relation("robot", "crate", [9.0, 0.0, 0.0], Measured(looked))
    seen = prior.relation("robot", "truss").value
    moved = prior.record_execution(URIRef("https://w3id.org/agrikb/skills#move"), "stem", "robot")
    out = prior.shift("robot", [1.0, 1.0, 1.0], execution=moved, keep_within=3.5)
    # The stem ends 3.3 m off and is kept; the truss 3.8 m and goes, its place following from the
    # stem's; the crate is far, but nothing else places it; the origin is the frame.
    assert sorted(r.target for r in out) == ["crate", "origin", "stem"]
    assert prior.relation("robot", "truss") is None and "truss" not in prior.neighbours("robot")
    assert (prior.iri("robot"), AGK.locates, prior.iri("truss")) not in prior.graph(ASSERTED)
    prov = prior.graph(PROVENANCE)
    assert (seen, PROV.wasInvalidatedBy, moved) in prov and prov.value(seen, PROV.invalidatedAtTime) is not None
    path = [r.target for r in prior.least_uncertain_path("robot", "truss")]
    assert path[-1] == "truss" and len(path) >= 2, "still placed, by the rest"
    with pytest.raises(UnknownTermError, match="no topographic relation between 'robot' and 'truss'"):
        prior.let_go("robot", "truss")


# --------------------------------------------------------------------------- neighbours, reachable


def test_neighbours_in_either_direction_with_exclusions(prior: WorldModel) -> None:
    measure_robot_stem(prior)
    assert prior.neighbours("robot") == ["origin", "stem"]
    assert prior.neighbours("stem") == ["peduncle", "robot"]
    assert prior.neighbours("stem", excluding=["robot"]) == ["peduncle"]
    assert prior.neighbours("stem", excluding=["robot", "peduncle"]) == []
    assert prior.neighbours("stem", excluding=["truss"]) == ["peduncle", "robot"]
    assert prior.neighbours("gripper") == []
    # topological neighbours come from the connections (peduncle attached to stem, truss to peduncle)
    assert prior.neighbours("peduncle", "topological") == ["stem", "truss"]
    assert prior.neighbours("peduncle", "topological", excluding=["stem"]) == ["truss"]
    # each object's relations, read at once, are what relation() reads of each neighbour
    for name in prior.objects():
        for excluding in ([], ["robot"]):
            hops = prior.hops(name, excluding=excluding)
            assert [r.target for r in hops] == prior.neighbours(name, excluding=excluding)
            for r in hops:
                one = prior.relation(name, r.target)
                assert one is not None and r.source == name
                assert (r.iri, r.value, r.origin, r.stored_reversed) == (one.iri, one.value, one.origin,
                                                                         one.stored_reversed)
                assert np.array_equal(r.vector, one.vector)
                assert np.allclose(r.covariance, one.covariance, rtol=1e-6, atol=0), "aged by the wall clock"
    # the next object steps D and F go to is the first of them, read alone
    for name in prior.objects():
        for kind in ("topographic", "topological"):
            for excluding in ([], ["robot"], ["robot", "peduncle", "stem"]):
                all_of = prior.neighbours(name, kind, excluding=excluding)
                assert prior.first_neighbour(name, kind, excluding=excluding) == (all_of[0] if all_of else None)


def test_hops_first_neighbour_and_wholes_of_an_unknown_object_are_an_error(prior: WorldModel) -> None:
    before = prior.snapshot()
    for call in (lambda: prior.hops("no-such-thing"), lambda: prior.hops("stem", excluding=["no-such-thing"]),
                 lambda: prior.first_neighbour("no-such-thing"),
                 lambda: prior.first_neighbour("stem", excluding=["no-such-thing"]),
                 lambda: prior.wholes("no-such-thing")):
        with pytest.raises(UnknownTermError, match="no-such-thing"):
            call()
    with pytest.raises(UnknownTermError, match="relation kind"):
        prior.first_neighbour("stem", "sideways")
    assert prior.snapshot() == before


def test_neighbours_excluding_an_unknown_object_is_an_error(prior: WorldModel) -> None:
    with pytest.raises(UnknownTermError) as err:
        prior.neighbours("stem", excluding=["no-such-thing"])
    assert "no-such-thing" in str(err.value)


def test_reachable_over_topographic_relations_either_way(prior: WorldModel) -> None:
    assert prior.reachable("stem", "truss") and prior.reachable("truss", "stem")
    assert not prior.reachable("origin", "truss")
    measure_robot_stem(prior)
    assert prior.reachable("origin", "truss") and prior.reachable("truss", "origin")
    assert not prior.reachable("origin", "gripper")


# --------------------------------------------------------------------------- inference


def test_plant_parts_follow_from_botanical_attachment(inferred: WorldModel) -> None:
    parts = set(inferred.parts("plant"))
    assert {"stem", "peduncle", "truss", "tomato-1", "tomato-2", "tomato-3", "leaf"} <= parts
    assert parts.isdisjoint({"pot", "ground", "gripper", "robot", "box", "wire", "greenhouse", "plant"})


def test_attached_organs_are_parts_only_by_inference(inferred: WorldModel) -> None:
    plant = inferred.iri("plant")
    for organ in ("leaf", "peduncle", "truss", "tomato-1"):
        triple = (inferred.iri(organ), AGK.partOf, plant)
        assert triple not in inferred.graph(ASSERTED)
        assert triple in inferred.graph(INFERRED)


def test_robot_parts_are_its_components(inferred: WorldModel) -> None:
    assert inferred.parts("robot") == ["arm", "base", "camera", "encoders", "gripper", "wrist-sensor"]
    assert set(inferred.parts("greenhouse")) >= {"ground", "plant", "stem", "truss", "leaf"}
    assert "robot" not in inferred.parts("greenhouse")


def test_a_gripper_touching_the_truss_stays_outside_the_plant(thesis: WorldModel) -> None:
    thesis.connect("gripper", "truss")
    assert thesis.relation("gripper", "truss", "topological") is not None
    assert "gripper" in thesis.neighbours("truss", "topological")
    parts = thesis.parts("plant")
    assert "gripper" not in parts and "truss" in parts
    robot = thesis.parts("robot")
    assert "gripper" in robot and "truss" not in robot


@pytest.mark.parametrize("order", [("peduncle", "stem"), ("stem", "peduncle")])
def test_disconnect_removes_what_followed_from_the_attachment(thesis: WorldModel, order) -> None:
    assert "peduncle" in thesis.parts("plant")
    thesis.disconnect(*order)
    assert thesis.relation("peduncle", "stem", "topological") is None
    thesis.ensure_inferred()
    plant = thesis.iri("plant")
    for organ in ("peduncle", "truss", "tomato-1"):
        assert (thesis.iri(organ), AGK.partOf, plant) not in thesis.graph(INFERRED)
    assert thesis.parts("plant") == ["leaf", "stem"]
    # the truss keeps its tomatoes, and the leaf, still attached, stays in the plant
    assert thesis.parts("truss") == ["tomato-1", "tomato-2", "tomato-3"]


def test_disconnect_without_a_connection_is_an_error(prior: WorldModel) -> None:
    before = prior.snapshot()
    with pytest.raises(UnknownTermError):
        prior.disconnect("truss", "stem")
    assert prior.snapshot() == before


# --------------------------------------------------------------------------- bad writes change nothing


BAD_VECTORS = [
    pytest.param([1.0, 2.0], id="two-numbers"),
    pytest.param([1.0, 2.0, 3.0, 4.0], id="four-numbers"),
    pytest.param([], id="empty"),
    pytest.param([1.0, math.nan, 2.0], id="nan"),
    pytest.param([math.inf, 0.0, 0.0], id="inf"),
    pytest.param([0.0, 0.0, -math.inf], id="minus-inf"),
    pytest.param(np.array([1.0, 2.0, np.nan]), id="numpy-nan"),
    pytest.param("abc", id="string"),
    pytest.param("1,2,3", id="string-with-commas"),
    pytest.param(["1", "2", "x"], id="list-with-a-word"),
    pytest.param(None, id="none"),
    pytest.param(3.0, id="scalar"),
    pytest.param([True, 0.0, 0.0], id="bool"),
    pytest.param([[1.0], 2.0, 3.0], id="nested"),
]


@pytest.mark.parametrize("vector", BAD_VECTORS)
def test_set_relation_with_a_bad_vector_changes_nothing(prior: WorldModel, vector) -> None:
    before = prior.snapshot()
    with pytest.raises(IntegrityError) as err:
        prior.set_relation("robot", "truss", vector, Nominal())
    assert isinstance(err.value, AgrikbError)
    assert "'robot' -> 'truss'" in str(err.value)
    assert prior.snapshot() == before
    assert prior.relation("robot", "truss") is None


@pytest.mark.parametrize("pair", [("origin", "robot"), ("robot", "origin")], ids=["as-stored", "reversed"])
def test_a_bad_vector_leaves_an_existing_relation_as_it_was(prior: WorldModel, pair) -> None:
    current = prior.relation(*pair)
    before = prior.snapshot()
    for param in BAD_VECTORS:
        with pytest.raises(IntegrityError):
            prior.set_relation(*pair, param.values[0], Nominal())
        assert prior.snapshot() == before, param.id
    after = prior.relation(*pair)
    assert after.value == current.value and vec(after) == vec(current)
    assert len(prior.history(*pair)) == 1


def test_set_relation_with_a_three_digit_string_is_refused(prior: WorldModel) -> None:
    before = prior.snapshot()
    with pytest.raises(IntegrityError):
        prior.set_relation("robot", "truss", "123", Nominal())
    assert prior.snapshot() == before


@pytest.mark.parametrize("displacement", [[1.0, 2.0], [math.nan, 0, 0], "abc", None])
def test_shift_with_a_bad_displacement_changes_nothing(prior: WorldModel, displacement) -> None:
    measure_robot_stem(prior)
    before = prior.snapshot()
    with pytest.raises(IntegrityError):
        prior.shift("robot", displacement)
    assert prior.snapshot() == before


UNKNOWN_NAME_CALLS = {
    "set_relation-target": lambda w: w.set_relation("robot", "nobody", [1, 2, 3], Nominal()),
    "set_relation-source": lambda w: w.set_relation("nobody", "robot", [1, 2, 3], Nominal()),
    "relation": lambda w: w.relation("nobody", "robot"),
    "neighbours": lambda w: w.neighbours("nobody"),
    "path": lambda w: w.path("robot", "nobody"),
    "reachable": lambda w: w.reachable("nobody", "robot"),
    "derive": lambda w: w.derive("nobody", "truss"),
    "shift": lambda w: w.shift("nobody", [1, 0, 0]),
    "connect": lambda w: w.connect("gripper", "nobody"),
    "disconnect": lambda w: w.disconnect("nobody", "stem"),
    "add_part": lambda w: w.add_part("nobody", "robot"),
    "parts": lambda w: w.parts("nobody"),
    "physical": lambda w: w.add_physical_relation("gripper", "nobody", AGK.ForceBalance, Nominal()),
    "record_execution-robot": lambda w: w.record_execution(LOOK, "stem", "nobody"),
    "record_execution-target": lambda w: w.record_execution(LOOK, "nobody", "robot"),
    "record_execution-instrument": lambda w: w.record_execution(LOOK, "stem", "robot", instruments=["nobody"]),
    "history": lambda w: w.history("nobody", "stem"),
}


@pytest.mark.parametrize("call", list(UNKNOWN_NAME_CALLS.values()), ids=list(UNKNOWN_NAME_CALLS))
def test_an_unknown_object_name_is_an_error_that_changes_nothing(prior: WorldModel, call) -> None:
    before = prior.snapshot()
    with pytest.raises(UnknownTermError) as err:
        call(prior)
    assert "nobody" in str(err.value)
    assert prior.snapshot() == before


def test_unknown_origins_are_refused(prior: WorldModel) -> None:
    before = prior.snapshot()
    with pytest.raises(UnknownTermError):
        prior.set_relation("robot", "stem", [1, 2, 3], Measured(ID["execution/robot/42"]))
    with pytest.raises(UnknownTermError):
        prior.set_relation("robot", "stem", [1, 2, 3], Derived(sources=(ID["no/such/value"],)))
    with pytest.raises(IntegrityError):
        prior.set_relation("robot", "stem", [1, 2, 3], "nominal")  # type: ignore[arg-type]
    with pytest.raises(IntegrityError):
        prior.record_execution(LOOK, "stem", "robot", outcome="maybe")
    assert prior.snapshot() == before


def test_an_unknown_relation_kind_is_an_error(prior: WorldModel) -> None:
    with pytest.raises(UnknownTermError) as err:
        prior.relation("robot", "origin", "spatial")
    assert "spatial" in str(err.value)


@pytest.mark.parametrize("call", [lambda w: w.relations("spatial"), lambda w: w.neighbours("robot", "spatial")],
                         ids=["relations", "neighbours"])
def test_an_unknown_relation_kind_is_an_agrikb_error_everywhere(prior: WorldModel, call) -> None:
    with pytest.raises(UnknownTermError):
        call(prior)


# --------------------------------------------------------------------------- awkward names


NAMES = [
    'tomate "rouge" {x} #1',
    "ü-stem",
    "a\nb",
    "o'brien",
    "x> } ; DROP ALL",
    "' . } UNION { ?s ?p ?o",
    "a b",
    "a%20b",
    "<http://example.org/evil>",
    "back\\slash",
    "?name",
    "%2F/slash",
    "tab\tinside",
    "日本語 トマト",
]


def weird_world() -> WorldModel:
    """The prior world with one tomato per awkward name, each related to the stem."""
    w = WorldModel()
    w.load(PRIOR)
    for i, name in enumerate(NAMES):
        w.add_object(name, "Tomato")
        w.set_relation(name, "stem", [float(i), 1.0, -2.0], Nominal())
    return w


@pytest.fixture(scope="module")
def weird() -> WorldModel:
    """Read-only: do not write in tests that use it."""
    return weird_world()


def test_awkward_names_are_distinct_objects(weird: WorldModel) -> None:
    iris = {weird.iri(n) for n in NAMES}
    assert len(iris) == len(NAMES)
    for name in NAMES:
        assert weird.has_object(name)
        assert weird.name(weird.iri(name)) == name
        assert str(weird.iri(name)).startswith(str(ID))
    plain = WorldModel()
    plain.load(PRIOR)
    assert sorted(weird.objects()) == sorted(plain.objects() + NAMES)


@pytest.mark.parametrize("i", range(len(NAMES)), ids=[repr(n) for n in NAMES])
def test_awkward_names_relate_and_read_back_both_ways(weird: WorldModel, i: int) -> None:
    name = NAMES[i]
    forward = weird.relation(name, "stem")
    assert forward.source == name
    close(forward, [float(i), 1.0, -2.0])
    close(weird.relation("stem", name), [-float(i), -1.0, 2.0])
    assert weird.neighbours(name) == ["stem"]
    assert weird.reachable(name, "truss")


def test_awkward_names_as_neighbours_and_exclusions(weird: WorldModel) -> None:
    assert weird.neighbours("stem") == sorted(NAMES + ["peduncle"])
    assert weird.neighbours("stem", excluding=NAMES) == ["peduncle"]
    assert weird.neighbours("stem", excluding=NAMES[:1]) == sorted(NAMES[1:] + ["peduncle"])


def test_awkward_names_do_not_change_other_answers(weird: WorldModel) -> None:
    close(weird.relation("origin", "robot"), [1.0, 1.0, 3.0])
    assert [(r.source, r.target) for r in weird.path("robot", "origin")] == [("robot", "origin")]
    assert weird.relation("robot", "stem") is None
    assert len(weird.relations()) == 3 + len(NAMES)
    assert weird.parts("robot") == ["arm", "base", "camera", "encoders", "gripper", "wrist-sensor"]
    for name in NAMES:
        rows = list(weird.select("object_by_name", {"name": Literal(name)}))
        assert [r.object for r in rows] == [weird.iri(name)]
        rows = list(weird.query("PREFIX agk: <https://w3id.org/agrikb/ontology#>\n"
                                "SELECT ?o WHERE { ?o agk:name ?name }", {"name": Literal(name)}))
        assert [r.o for r in rows] == [weird.iri(name)]


def test_awkward_names_in_paths_and_derivations() -> None:
    w = weird_world()
    first, second = NAMES[0], NAMES[2]
    chain = w.path(first, second)
    assert [(r.source, r.target) for r in chain] == [(first, "stem"), ("stem", second)]
    close(w.derive(first, second), [0.0 - 2.0, 0.0, 0.0])
    close(w.relation(second, first), [2.0, 0.0, 0.0])
    w.shift(second, [1.0, 1.0, 1.0])
    close(w.relation(second, "stem"), [1.0, 0.0, -3.0])
    w.connect(first, second)
    assert w.neighbours(second, "topological") == [first]


def test_awkward_names_cannot_be_taken_twice() -> None:
    w = weird_world()
    before = w.snapshot()
    for name in NAMES:
        with pytest.raises(IntegrityError):
            w.add_object(name, "Leaf")
    assert w.snapshot() == before


# --------------------------------------------------------------------------- measured qualities


def test_a_measured_quality_is_current_and_keeps_its_history_with_provenance(prior: WorldModel) -> None:
    first = prior.record_execution(LOOK, "truss", "robot", instruments=["camera"])
    v1 = prior.record_quality("truss", AGK.ripeness, 0.62, Measured(first), sigma=0.03)
    second = prior.record_execution(LOOK, "truss", "robot", instruments=["camera"])
    v2 = prior.record_quality("truss", AGK.ripeness, 0.91, Measured(second), sigma=0.03)
    assert prior.quality("truss", AGK.ripeness) == pytest.approx(0.91)
    assert list(prior.graph(ASSERTED).objects(prior.iri("truss"), AGK.ripeness)) == [Literal(0.91)], \
        "one current value, stated on the truss itself (what conditions read)"
    prov = prior.graph(PROVENANCE)
    assert (v2, PROV.wasRevisionOf, v1) in prov and (v2, PROV.wasGeneratedBy, second) in prov
    assert (v1, PROV.wasGeneratedBy, first) in prov and prov.value(v1, PROV.value) == Literal(0.62)
    assert prov.value(v2, AGK.sigma) == Literal(0.03) and (v2, PROV.wasAttributedTo, prior.iri("robot")) in prov
    assert prior.quality("stem", AGK.ripeness) is None, "never measured"
    assert "agk:QualityValue" in prior.prov_document().serialize(format="provn")


def test_a_quality_the_ontology_does_not_declare_is_refused_and_nothing_is_written(prior: WorldModel) -> None:
    before = prior.snapshot()
    execution = prior.record_execution(LOOK, "truss", "robot")
    after_execution = prior.snapshot()
    with pytest.raises(UnknownTermError, match="is not a quality the ontology declares"):
        prior.record_quality("truss", AGK.reach, 0.5, Measured(execution))
    with pytest.raises(IntegrityError, match="must be a finite number"):
        prior.record_quality("truss", AGK.ripeness, math.nan, Measured(execution))
    assert prior.snapshot() == after_execution != before


def test_a_quality_a_world_file_states_as_no_number_is_one_clear_error() -> None:
    w = WorldModel()
    w.load(PRIOR)
    w.load("bad ripeness", data='@prefix agk: <https://w3id.org/agrikb/ontology#> . '
                                '@prefix : <https://w3id.org/agrikb/id/> . :truss agk:ripeness "high" .')
    with pytest.raises(IntegrityError, match="the ripeness of 'truss' is .*high.*, not a number"):
        w.quality("truss", AGK.ripeness)


@pytest.mark.parametrize("spec", ["memory", "memory:rdflib"])
def test_the_size_of_a_world_model_is_counted_by_its_store(spec: str) -> None:
    w = WorldModel.open(spec)
    w.load(PRIOR)
    measure_robot_stem(w)
    w.ensure_inferred()
    assert w.statements() == sum(len(w.graph(g)) for g in (ASSERTED, INFERRED, PROVENANCE)) > 0
