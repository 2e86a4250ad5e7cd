"""Fusion and conflict: a measurement consistent with the belief (within the gate declared in data)
is fused with it in the information form and recorded as a derived value of both; an inconsistent
one is a recorded conflict, decided by the trust order in data; beliefs of a drifting class age
with the world model's clock."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rdflib import XSD, Literal, URIRef
from rdflib.namespace import PROV

from agrikb import Measured, Nominal, WorldModel
from agrikb.cli import main
from agrikb.errors import IntegrityError
from agrikb.kb.namespace import AGK
from agrikb.kb.uncertainty import fuse, isotropic, mahalanobis2, sigma_of
from agrikb.kb.world import PROVENANCE, Fusion
from agrikb.views.explain import explain

LOOK = URIRef("https://w3id.org/agrikb/skills#look")


class Clock:
    def __init__(self) -> None:
        self.now = datetime(2026, 6, 1, 8, 0, tzinfo=UTC)

    def __call__(self) -> datetime:
        return self.now


def robot_and_truss(clock: Clock | None = None) -> tuple[WorldModel, URIRef]:
    w = WorldModel(clock=clock)
    w.add_object("robot", "Robot"), w.add_object("truss", "Truss"), w.add_object("stem", "Stem")
    w.set_relation("robot", "truss", [1.0, 0.0, 0.0], Nominal("plant model"), covariance=0.05)
    return w, w.record_execution(LOOK, "truss", "robot")


def test_a_consistent_measurement_is_fused_into_a_derived_value_of_both() -> None:
    w, run = robot_and_truss()
    prior = w.relation("robot", "truss").value
    seen = w.observe("robot", "truss", [1.02, 0.0, 0.0], Measured(run), covariance=0.05)
    assert seen.fusion == Fusion.FUSED and seen.distance2 == pytest.approx(0.02 ** 2 / (2 * 0.05 ** 2))
    rel = seen.relation
    assert np.allclose(rel.vector, [1.01, 0, 0]), "equal covariances: the mean"
    assert sigma_of(rel.covariance) == pytest.approx(0.05 / np.sqrt(2)), "information adds up"
    prov = w.graph(PROVENANCE)
    assert set(prov.objects(rel.value, PROV.wasDerivedFrom)) == {prior, seen.estimate}
    assert (seen.estimate, PROV.wasRevisionOf, prior) in prov and (rel.value, PROV.wasRevisionOf, seen.estimate) in prov
    assert [r.origin for r in w.values("robot", "truss")] == ["derived", "measured", "nominal"]
    assert "derived (fusion) from" in explain(w, "robot", "truss")
    assert w.conflicts() == []


def test_an_inconsistent_measurement_is_kept_over_a_nominal_belief_and_the_conflict_recorded(capsys) -> None:
    w, run = robot_and_truss()
    prior = w.relation("robot", "truss").value
    seen = w.observe("robot", "truss", [1.5, 0.0, 0.0], Measured(run), covariance=0.01)
    assert seen.fusion == Fusion.CONFLICT and seen.kept_estimate
    assert np.allclose(seen.relation.vector, [1.5, 0, 0]) and seen.relation.origin == "measured", "not averaged in"
    (c,) = w.conflicts()
    assert (c.kept.iri, c.rejected.iri) == (seen.estimate, prior)
    assert c.distance2 == pytest.approx(0.25 / (0.05 ** 2 + 0.01 ** 2)) and c.gate == pytest.approx(11.345)
    assert "measured [1.5, 0.0, 0.0] (revision 2) kept over nominal [1.0, 0.0, 0.0] (revision 1)" in c.describe()
    rows = w.query("PREFIX agk: <https://w3id.org/agrikb/ontology#> SELECT ?k ?r WHERE { GRAPH ?g { "
                   "?c a agk:ValueConflict ; agk:kept ?k ; agk:rejected ?r } }")
    assert [(r.k, r.r) for r in rows] == [(seen.estimate, prior)], "the conflict is a fact SPARQL reaches"
    assert "conflicts:" in explain(w, "robot", "truss")


def test_a_less_trusted_estimate_loses_a_conflict_and_is_kept_aside() -> None:
    w, run = robot_and_truss()
    measured = w.observe("robot", "truss", [1.5, 0.0, 0.0], Measured(run), covariance=0.01).relation
    seen = w.observe("robot", "truss", [1.0, 0.0, 0.0], Nominal("an old plan"), covariance=0.01)
    assert seen.fusion == Fusion.CONFLICT and not seen.kept_estimate
    now = w.relation("robot", "truss")
    assert now.value == measured.value and np.allclose(now.vector, [1.5, 0, 0]), "measured beats nominal"
    prov = w.graph(PROVENANCE)
    assert (seen.estimate, PROV.invalidatedAtTime, None) in prov, "recorded, never believed"
    assert (seen.estimate, AGK.valueOf, now.iri) in prov
    assert [c.rejected.iri for c in w.conflicts()][-1] == seen.estimate


def test_the_gate_and_the_trust_order_are_data() -> None:
    w, run = robot_and_truss()
    w.assert_facts([(AGK.RelationValue, AGK.fusionGate, Literal(1000.0, datatype=XSD.double))])
    assert w.observe("robot", "truss", [1.5, 0, 0], Measured(run), covariance=0.01).fusion == Fusion.FUSED
    w2, run2 = robot_and_truss()
    w2.assert_facts([(AGK.NominalValue, AGK.trust, Literal(9))])
    seen = w2.observe("robot", "truss", [1.5, 0, 0], Measured(run2), covariance=0.01)
    assert seen.fusion == Fusion.CONFLICT and not seen.kept_estimate, "a plant model trusted above the camera"
    assert np.allclose(w2.relation("robot", "truss").vector, [1, 0, 0])


@pytest.mark.parametrize(("fact", "message"), [
    ((AGK.RelationValue, AGK.fusionGate, Literal(-1.0)), "agk:fusionGate must be one xsd:double more than 0"),
    ((AGK.RelationValue, AGK.fusionGate, Literal("wide")), "agk:fusionGate must be one xsd:double"),
    ((AGK.Stem, AGK.driftRate, Literal(-0.1)), "agk:driftRate must be one xsd:double of 0 or more"),
])
def test_a_bad_gate_or_drift_rate_is_refused_and_the_world_model_is_unchanged(fact: tuple, message: str) -> None:
    w, _ = robot_and_truss()
    before = w.snapshot()
    with pytest.raises(IntegrityError, match=message):
        w.assert_facts([fact])
    assert w.snapshot() == before


def test_a_trust_that_is_no_whole_number_is_refused_when_used() -> None:
    w, run = robot_and_truss()
    w.assert_facts([(AGK.MeasuredValue, AGK.trust, Literal(1.5))])
    before = w.snapshot()
    with pytest.raises(IntegrityError, match="agk:trust of .*MeasuredValue must be a whole number"):
        w.observe("robot", "truss", [1.01, 0, 0], Measured(run), covariance=0.01)
    assert w.snapshot() == before


def test_a_drifting_class_ages_its_beliefs_with_the_clock() -> None:
    clock = Clock()
    w, _ = robot_and_truss(clock)
    w.set_relation("robot", "stem", [0.5, 0, 0], Nominal("plant model"), covariance=0.05)
    clock.now += timedelta(hours=25)
    truss, stem = w.relation("robot", "truss"), w.relation("robot", "stem")
    assert sigma_of(truss.covariance) == pytest.approx(np.sqrt(0.05 ** 2 + (0.0004 * 25) ** 2)), "a truss sags"
    assert sigma_of(stem.covariance) == pytest.approx(0.05), "a stem is not declared to drift"
    assert sigma_of(w.covariance_of(truss.value)) == pytest.approx(0.05), "what is stored does not change"


def test_check_reports_a_conflict_and_exits_1(tmp_path, capsys) -> None:
    w, run = robot_and_truss()
    w.observe("robot", "truss", [1.5, 0.0, 0.0], Measured(run), covariance=0.01)
    path = tmp_path / "world.trig"
    w.save(path)
    assert main(["check", "--world", str(path)]) == 1
    out = capsys.readouterr().out
    assert "conflict: robot -> truss: measured [1.5, 0.0, 0.0] (revision 2) kept over nominal" in out


vectors = st.lists(st.floats(-5, 5, allow_nan=False), min_size=3, max_size=3).map(np.array)
sigmas = st.floats(0.001, 1.0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(vectors, sigmas, st.floats(0.2, 5.0)), min_size=2, max_size=4), st.randoms())
def test_fusing_is_order_independent_and_never_less_sure_than_an_input(estimates, rnd) -> None:
    covs = [np.diag([s ** 2, (s * k) ** 2, s ** 2]) for _, s, k in estimates]
    pairs = [(v, c) for (v, _, _), c in zip(estimates, covs, strict=True)]
    vec, cov = fuse(pairs)
    shuffled = pairs[:]
    rnd.shuffle(shuffled)
    vec2, cov2 = fuse(shuffled)
    assert np.allclose(vec, vec2, atol=1e-9) and np.allclose(cov, cov2, atol=1e-12)
    for _, c in pairs:
        assert sigma_of(cov) <= sigma_of(c) + 1e-12
        assert np.all(np.linalg.eigvalsh(c - cov) >= -1e-12), "no direction is less sure after fusing"


def test_an_exact_belief_is_fused_without_inverting_it() -> None:
    vec, cov = fuse([(np.zeros(3), np.zeros((3, 3))), (np.ones(3), isotropic(0.1))])
    assert np.allclose(vec, 0) and np.allclose(cov, 0)
    assert mahalanobis2(np.zeros(3), np.zeros((3, 3)), np.ones(3), np.zeros((3, 3))) == float("inf")


@pytest.mark.parametrize("bulk", [False, True])
def test_a_loaded_belief_ages_from_the_time_of_its_load(tmp_path: Path, bulk: bool) -> None:
    clock = Clock()
    world = tmp_path / "world.ttl"
    world.write_text("""@prefix agk: <https://w3id.org/agrikb/ontology#> .
@prefix : <https://w3id.org/agrikb/id/> .
:robot a agk:Robot ; agk:name "robot" .
:truss a agk:Truss ; agk:name "truss" .
:rt a agk:TopographicRelation ; agk:source :robot ; agk:target :truss ; agk:x 1.0 ; agk:y 0.0 ; agk:z 0.0 .
""")
    w = WorldModel(clock=clock)
    w.load(world, bulk=bulk)
    fresh = sigma_of(w.relation("robot", "truss").covariance)
    clock.now += timedelta(hours=25)
    aged = sigma_of(w.relation("robot", "truss").covariance)
    assert aged == pytest.approx(np.sqrt(fresh ** 2 + (0.0004 * 25) ** 2)), "aged from the load, as the truss sags"
    assert w.age_of(w.relation("robot", "truss").value) == pytest.approx(25.0)
