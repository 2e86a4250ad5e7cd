"""Provenance of relation values: nominal, measured and derived origins in PROV-O, revisions that
keep every earlier value, and export as PROV-N and PROV-JSON."""

from __future__ import annotations

import json
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from prov.model import ProvDocument
from rdflib import RDF, RDFS, XSD, Literal, URIRef
from rdflib.namespace import PROV

from agrikb import Measured, Nominal, UnknownTermError, WorldModel
from agrikb.kb import provenance
from agrikb.kb.namespace import AGK, ID
from agrikb.kb.relations import Relation
from agrikb.kb.world import PROVENANCE

from ..data import LOOK, PLANT, PRIOR

START = datetime(2024, 5, 1, 12, 0, 0, tzinfo=UTC)


class Ticks:
    """A simulated clock, as scenarios pass one: each reading is one second after the last."""

    def __init__(self) -> None:
        self.now = START

    def __call__(self) -> datetime:
        self.now += timedelta(seconds=1)
        return self.now


def stamp(t: datetime) -> Literal:
    return Literal(t.isoformat(), datatype=XSD.dateTime)


@pytest.fixture
def clock() -> Ticks:
    return Ticks()


@pytest.fixture
def world(clock: Ticks) -> WorldModel:
    w = WorldModel(clock=clock)
    w.load(PRIOR)
    w.load(PLANT)
    return w


def prov(w: WorldModel):
    return w.graph(PROVENANCE)


def local(iri: URIRef) -> str:
    """The part of an id: IRI after the namespace, as an export spells it after its prefix."""
    assert str(iri).startswith(str(ID))
    return str(iri)[len(str(ID)):]


# --------------------------------------------------------------------------- nominal


def test_nominal_values_are_attributed_to_the_world_file(world: WorldModel) -> None:
    expected = {("origin", "robot", "topographic"): "thesis-prior.ttl",
                ("stem", "peduncle", "topographic"): "thesis-prior.ttl",
                ("peduncle", "stem", "topological"): "thesis-prior.ttl",
                ("stem", "pot", "topological"): "thesis-plant.ttl",
                ("leaf", "stem", "topological"): "thesis-plant.ttl"}
    g = prov(world)
    for (s, t, kind), label in expected.items():
        rel = world.relation(s, t, kind)
        assert rel.origin == "nominal"
        assert (rel.value, RDF.type, AGK.NominalValue) in g
        agent = provenance.attributed_to(g, rel.value)
        assert g.value(agent, RDFS.label) == Literal(label)
        assert (agent, RDF.type, AGK.PriorKnowledge) in g
        assert world.value_record(rel.value).origin == "nominal"


def test_the_nominal_values_of_one_file_share_one_load(world: WorldModel) -> None:
    g = prov(world)
    values = {r.value for kind in ("topographic", "topological") for r in world.relations(kind)}
    loads = {g.value(v, PROV.wasGeneratedBy) for v in values}
    assert len(loads) == 2  # thesis-prior.ttl and thesis-plant.ttl, each loaded once
    for load in loads:
        assert (load, RDF.type, AGK.Load) in g
        assert g.value(load, PROV.endedAtTime) is not None
        assert (g.value(load, PROV.wasAssociatedWith), RDF.type, AGK.PriorKnowledge) in g
    for v in values:  # each value: its class, its relation, its load and its vector, nothing else
        said = {p for p, _ in g.predicate_objects(v)}
        assert said <= {RDF.type, AGK.valueOf, PROV.wasGeneratedBy, AGK.x, AGK.y, AGK.z}, said
        assert set(g.objects(v, RDF.type)) == {AGK.NominalValue}
        assert provenance.generated_at(g, v) == g.value(g.value(v, PROV.wasGeneratedBy), PROV.endedAtTime)
        assert world.value_record(v).revision == 1


def test_the_export_states_what_a_stored_value_leaves_implied(world: WorldModel) -> None:
    rel = world.relation("stem", "peduncle")
    load = prov(world).value(rel.value, PROV.wasGeneratedBy)
    agent = prov(world).value(load, PROV.wasAssociatedWith)
    provn = world.prov_document("stem", "peduncle").get_provn()
    value = local(rel.value)
    assert f"entity(id:{value}," in provn and "prov:type='agk:RelationValue'" in provn
    assert 'agk:revision="1"' in provn and "prov:generatedAtTime=" in provn
    assert f"wasAttributedTo(id:{value}, id:{local(agent)})" in provn
    assert f"wasGeneratedBy(id:{value}, id:{local(load)}" in provn
    assert f"specializationOf(id:{value}, id:{local(rel.iri)})" in provn


def test_a_nominal_value_in_code_is_attributed_to_its_source(world: WorldModel) -> None:
    rel = world.set_relation("robot", "stem", [2, 4, 0], Nominal("greenhouse plan"))
    agent = provenance.attributed_to(prov(world), rel.value)
    assert prov(world).value(agent, RDFS.label) == Literal("greenhouse plan")


# --------------------------------------------------------------------------- measured


def test_a_measured_value_comes_from_the_execution_with_its_sensor_robot_and_times(
        world: WorldModel, clock: Ticks) -> None:
    execution = world.record_execution(LOOK, "stem", "robot", instruments=["camera"])
    executed_at = clock.now
    rel = world.set_relation("robot", "stem", [2.0, 4.0, 0.0], Measured(execution))
    g = prov(world)
    value = rel.value
    assert rel.origin == "measured"
    assert (value, RDF.type, AGK.MeasuredValue) in g
    assert (value, PROV.wasGeneratedBy, execution) in g
    assert (value, PROV.wasAttributedTo, world.iri("robot")) in g
    assert (execution, RDF.type, PROV.Activity) in g and (execution, RDF.type, AGK.SkillExecution) in g
    assert (execution, PROV.used, world.iri("camera")) in g
    assert (execution, PROV.wasAssociatedWith, world.iri("robot")) in g
    assert (execution, AGK.executedSkill, LOOK) in g
    assert (execution, AGK.executionTarget, world.iri("stem")) in g
    assert (execution, AGK.outcome, Literal("successful")) in g
    assert g.value(execution, PROV.startedAtTime) == stamp(executed_at)
    assert g.value(execution, PROV.endedAtTime) == stamp(executed_at)
    assert g.value(value, PROV.generatedAtTime) == stamp(clock.now)
    assert clock.now > executed_at
    rec = world.value_record(value)
    assert rec.origin == "measured" and rec.time == clock.now.isoformat() and rec.revision == 1
    np.testing.assert_allclose(rec.vector, [2.0, 4.0, 0.0])


def test_executions_of_one_robot_are_numbered(world: WorldModel) -> None:
    first = world.record_execution(LOOK, "stem", "robot")
    second = world.record_execution(LOOK, "truss", "robot", outcome="failed")
    assert first != second
    assert (second, AGK.outcome, Literal("failed")) in prov(world)


# --------------------------------------------------------------------------- derived


def test_a_derived_value_is_derived_from_the_values_along_the_path(world: WorldModel) -> None:
    execution = world.record_execution(LOOK, "stem", "robot", instruments=["camera"])
    world.set_relation("robot", "stem", [2.0, 4.0, 0.0], Measured(execution))
    sources = {r.value for r in world.path("robot", "truss")}
    assert len(sources) == 3
    rel = world.derive("robot", "truss", execution=execution)
    g = prov(world)
    value = rel.value
    assert (value, RDF.type, AGK.DerivedValue) in g
    assert set(g.objects(value, PROV.wasDerivedFrom)) == sources
    activity = g.value(value, PROV.wasGeneratedBy)
    assert (activity, RDF.type, AGK.Derivation) in g
    assert set(g.objects(activity, PROV.used)) == sources
    assert (activity, PROV.wasInformedBy, execution) in g
    assert (activity, PROV.wasAssociatedWith, world.iri("robot")) in g
    # the measured source still says where it came from
    measured = world.relation("robot", "stem").value
    assert measured in sources and (measured, PROV.wasGeneratedBy, execution) in g


def test_a_shift_derives_each_new_value_from_the_old_one(world: WorldModel) -> None:
    old = world.relation("origin", "robot").value
    world.shift("robot", [1.0, 0.0, 0.0])
    rel = world.relation("origin", "robot")
    g = prov(world)
    assert rel.origin == "derived"
    assert set(g.objects(rel.value, PROV.wasDerivedFrom)) == {old}
    assert (rel.value, PROV.wasRevisionOf, old) in g


# --------------------------------------------------------------------------- revisions


def test_an_update_keeps_the_old_value_as_a_revision(world: WorldModel) -> None:
    first = world.relation("stem", "peduncle").value
    execution = world.record_execution(LOOK, "peduncle", "robot", instruments=["camera"])
    world.set_relation("stem", "peduncle", [0.0, 0.5, 4.5], Measured(execution))
    world.set_relation("peduncle", "stem", [0.0, 0.0, -5.0], Nominal("a correction"))  # written backwards
    history = world.history("stem", "peduncle")
    assert len(history) == 3 and history[-1] == first
    assert history[0] == world.relation("stem", "peduncle").value
    g = prov(world)
    assert (history[0], PROV.wasRevisionOf, history[1]) in g
    assert (history[1], PROV.wasRevisionOf, history[2]) in g
    assert g.value(history[2], PROV.wasRevisionOf) is None
    assert world.history("peduncle", "stem") == history

    values = world.values("stem", "peduncle")
    assert [v.iri for v in values] == history
    assert [v.revision for v in values] == [3, 2, 1]
    assert [v.origin for v in values] == ["nominal", "measured", "nominal"]
    assert [list(v.vector) for v in values] == [[0.0, 0.0, 5.0], [0.0, 0.5, 4.5], [0.0, 0.0, 4.0]]
    assert values[0].time > values[1].time > values[2].time
    backwards = world.values("peduncle", "stem")
    assert all((v.source, v.target) == ("peduncle", "stem") for v in backwards)
    np.testing.assert_allclose([v.vector for v in backwards], [[0, 0, -5.0], [0, -0.5, -4.5], [0, 0, -4.0]])
    # the old values are still in the provenance as they were
    assert world.value_record(first).vector.tolist() == [0.0, 0.0, 4.0]


def test_history_of_a_relation_that_does_not_exist_is_an_error(world: WorldModel) -> None:
    with pytest.raises(UnknownTermError):
        world.history("robot", "truss")
    with pytest.raises(UnknownTermError):
        world.values("robot", "truss")


def test_disconnect_invalidates_the_connection_value_but_keeps_it(world: WorldModel, clock: Ticks) -> None:
    value = world.relation("peduncle", "stem", "topological").value
    world.disconnect("peduncle", "stem")
    g = prov(world)
    assert g.value(value, PROV.invalidatedAtTime) == stamp(clock.now)
    assert (value, RDF.type, AGK.NominalValue) in g
    assert provenance.attributed_to(g, value) is not None


# --------------------------------------------------------------------------- export


@pytest.fixture
def worked(world: WorldModel) -> WorldModel:
    execution = world.record_execution(LOOK, "stem", "robot", instruments=["camera"])
    world.set_relation("robot", "stem", [2.0, 4.0, 0.0], Measured(execution))
    world.derive("robot", "truss")
    world.set_relation("robot", "truss", [3.0, 3.0, 3.4], Nominal("a second look"))
    return world


def records(doc: ProvDocument) -> dict[str, list[str]]:
    """A PROV document's records by kind, each with its attributes, in no particular order (the
    export numbers relations as it meets them)."""
    def normal(x: object) -> object:
        if isinstance(x, dict):
            return {k: normal(v) for k, v in x.items()}
        if isinstance(x, list):
            return sorted((normal(v) for v in x), key=lambda v: json.dumps(v, sort_keys=True))
        return x

    data = json.loads(doc.serialize(format="json"))
    return {kind: sorted(json.dumps([None if key.startswith("_:") else key, normal(attrs)], sort_keys=True)
                         for key, attrs in found.items())
            for kind, found in data.items() if kind != "prefix"}


def _stating_everything(world: WorldModel) -> WorldModel:
    """A copy of ``world`` whose provenance states, for every value, what the stored one leaves
    implied (as worlds saved before the shared load records did)."""
    from agrikb.kb.world import ONTOLOGY

    full = WorldModel(clock=world.clock)
    for name in world.snapshot():
        full.store.replace(name, world.graph(name))
    stored = set(world.graph(PROVENANCE))
    implied = provenance.implied_triples(stored, world.graph(ONTOLOGY))
    assert len(implied) > len(stored)
    full.store.add(PROVENANCE, implied - stored)
    full.invalidate_inference()
    return full


def test_a_world_whose_values_state_everything_they_imply_reads_the_same(worked: WorldModel) -> None:
    from agrikb.views.explain import explain_lines

    def read(w: WorldModel, rel: Relation, kind: str) -> tuple[object, ...]:
        r = w.relation(rel.source, rel.target, kind)
        assert r is not None
        values = [(v.iri, v.relation, v.revision, v.origin, v.time, None if v.vector is None else list(v.vector))
                  for v in w.values(rel.source, rel.target, kind)]
        own = None if r.vector is None or r.value is None else w.covariance_of(r.value).tolist()  # unaged: the
        return r.iri, r.origin, r.value, None if r.vector is None else list(r.vector), own, values  # clock ticks

    full = _stating_everything(worked)
    for kind in ("topographic", "topological"):
        for rel in worked.relations(kind):
            assert read(full, rel, kind) == read(worked, rel, kind)
            assert explain_lines(full, rel.source, rel.target, kind) == explain_lines(worked, rel.source, rel.target,
                                                                                        kind)
    for pair in ((), ("robot", "truss")):
        assert records(full.prov_document(*pair)) == records(worked.prov_document(*pair))


def test_the_export_adds_only_what_a_load_implies(worked: WorldModel) -> None:
    g = prov(worked)
    derived = [v for v in worked.history("robot", "truss") if worked.value_record(v).origin == "derived"]
    assert derived and all(g.value(v, PROV.wasAttributedTo) is None for v in derived)
    text = worked.prov_document().get_provn()
    assert not any(f"wasAttributedTo(id:{local(v)}," in text for v in derived)


def test_the_whole_provenance_exports_as_prov_n_and_prov_json(worked: WorldModel) -> None:
    doc = worked.prov_document()
    provn = doc.get_provn()
    assert provn.startswith("document") and provn.rstrip().endswith("endDocument")
    data = json.loads(doc.serialize(format="json"))
    assert {"entity", "activity", "agent", "wasDerivedFrom", "wasGeneratedBy"} <= set(data)
    text = json.dumps(data)
    values = [worked.relation(*pair).value for pair in (("origin", "robot"), ("robot", "truss"),
                                                        ("robot", "stem"), ("stem", "pot", "topological"))]
    for value in values + worked.history("robot", "truss"):
        assert local(value) in provn
        assert local(value) in text
    assert "thesis-prior.ttl" in provn and "thesis-plant.ttl" in provn
    assert local(ID["execution/robot/1"]) in provn


def test_one_relation_exports_its_history_and_what_it_came_from(worked: WorldModel) -> None:
    doc = worked.prov_document("robot", "truss")
    provn = doc.get_provn()
    text = doc.serialize(format="json")
    data = json.loads(text)
    assert "entity" in data
    wanted = worked.history("robot", "truss") + [worked.relation(*p).value for p in
                                                 (("robot", "stem"), ("stem", "peduncle"), ("peduncle", "truss"))]
    for value in wanted:
        assert local(value) in provn
        assert local(value) in text
    # the measurement behind the derivation, and whom it was run by
    assert local(ID["execution/robot/1"]) in provn and "camera" in provn
    assert "wasDerivedFrom" in provn
    # but not the values of relations it does not depend on
    for unrelated in (worked.relation("origin", "robot").value,
                      worked.relation("stem", "pot", "topological").value):
        assert local(unrelated) not in provn
        assert local(unrelated) not in text


def test_export_of_an_unknown_relation_is_an_error(worked: WorldModel) -> None:
    with pytest.raises(UnknownTermError):
        worked.prov_document("robot", "nobody")
    with pytest.raises(UnknownTermError):
        worked.prov_document("gripper", "truss")


def test_the_export_keeps_a_revision_as_a_prov_relation(worked: WorldModel) -> None:
    data = json.loads(worked.prov_document("robot", "truss").serialize(format="json"))
    newest, older = worked.history("robot", "truss")[:2]
    pairs = [(d.get("prov:generatedEntity", ""), d.get("prov:usedEntity", ""))
             for d in data.get("wasDerivedFrom", {}).values()]
    assert any(g.endswith(local(newest)) and u.endswith(local(older)) for g, u in pairs)
