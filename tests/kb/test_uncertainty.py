"""Uncertainty on topographic values: every value has a covariance (its own, or its origin's prior
from the ontology), compositions add them up, derivation takes the least uncertain path, a move
adds its own noise, measurements get their sensor's noise model; bad covariances and noise models
are refused with one clear message."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from agrikb import Measured, Nominal, WorldModel
from agrikb.cli import main
from agrikb.errors import IntegrityError
from agrikb.kb import world as world_module
from agrikb.kb.namespace import AGK
from agrikb.kb.uncertainty import NoiseModel, as_covariance, isotropic, sigma_of
from agrikb.skills import SKILL, SkillLibrary

from ..data import PRIOR


def chain_world() -> WorldModel:
    """a - b - c - d, and a - d directly: a short path and a long one."""
    w = WorldModel()
    for name in "abcd":
        w.add_object(name, "Stem")
    return w


def test_a_value_without_a_covariance_has_its_origins_prior_from_the_ontology() -> None:
    w = WorldModel()
    w.load(PRIOR)
    rel = w.relation("stem", "peduncle")
    assert rel is not None and np.allclose(rel.covariance, isotropic(0.05)), "agk:NominalValue agk:priorSigma 0.05"
    back = w.relation("peduncle", "stem")
    assert back is not None and np.array_equal(back.covariance, rel.covariance), "the same read backwards"


def test_a_given_covariance_is_stored_on_the_value_and_survives_a_disk_store(tmp_path: Path) -> None:
    spec = f"disk:{tmp_path / 'db'}"
    w = WorldModel.open(spec, create=True)
    w.add_object("a", "Stem"), w.add_object("b", "Truss")
    cov = [[0.04, 0.01, 0.0], [0.01, 0.09, 0.0], [0.0, 0.0, 0.01]]
    w.set_relation("a", "b", [1.0, 0.0, 0.0], Nominal("survey"), covariance=cov)
    w.close()
    again = WorldModel.open(spec)
    assert np.allclose(again.relation("b", "a").covariance, cov)
    again.close()


@pytest.mark.parametrize(("covariance", "message"), [
    ([[1, 2, 0], [0, 1, 0], [0, 0, 1]], "must be symmetric"),
    ([[1, 0, 0], [0, -1, 0], [0, 0, 1]], "positive semi-definite"),
    ([[1, 0], [0, 1]], "expected a 3x3 matrix"),
    ([[float("nan")] * 3] * 3, "finite"),
    (-0.1, "a standard deviation must be a finite number of 0 or more"),
    ("wide", "expected a 3x3 matrix or a standard deviation"),
])
def test_a_bad_covariance_is_refused_and_changes_nothing(covariance: object, message: str) -> None:
    w = chain_world()
    before = w.snapshot()
    with pytest.raises(IntegrityError, match=rf"covariance of 'a' -> 'b': .*{message}"):
        w.set_relation("a", "b", [1.0, 0.0, 0.0], Nominal("survey"), covariance=covariance)
    assert w.snapshot() == before


def test_derivation_adds_the_covariances_and_takes_the_least_uncertain_path() -> None:
    w = chain_world()
    for a, b in ("ab", "bc", "cd"):
        w.set_relation(a, b, [1.0, 0.0, 0.0], Nominal("laser survey"), covariance=0.01)
    w.set_relation("a", "d", [2.9, 0.0, 0.0], Nominal("a guess"), covariance=0.3)
    w.add_object("e", "Truss")
    w.set_relation("d", "e", [0.0, 1.0, 0.0], Nominal("plant model"), covariance=0.02)
    assert [r.target for r in w.path("a", "e")] == ["d", "e"], "the shortest path is the guess"
    assert [r.target for r in w.least_uncertain_path("a", "e")] == ["b", "c", "d", "e"]
    d = w.derive("a", "e")
    assert d.vector.tolist() == [3.0, 1.0, 0.0], "composed along a-b-c-d-e, not the guess"
    assert np.allclose(d.covariance, isotropic(0.01) * 3 + isotropic(0.02)), "the sum of the four"
    method = w.prov_document("a", "e").get_provn()
    assert "least uncertain path (4 hops via b, c, d, sigma" in method
    assert "rather than the first of fewest hops (2 hops via d, sigma" in method


def test_of_equally_uncertain_paths_the_one_of_fewer_hops_is_taken() -> None:
    w = chain_world()
    for a, b in ("ab", "bc", "cd"):
        w.set_relation(a, b, [1.0, 0.0, 0.0], Nominal("survey"), covariance=0.01)
    w.set_relation("a", "d", [3.0, 0.0, 0.0], Nominal("survey"), covariance=float(np.sqrt(3) * 0.01))
    assert [r.target for r in w.least_uncertain_path("a", "d")] == ["d"]


def test_a_move_adds_its_motions_noise_to_what_it_shifts() -> None:
    w = WorldModel()
    w.load(PRIOR)
    run = w.record_execution(SKILL.look, "stem", "robot", instruments=["camera"])
    w.set_relation("robot", "stem", [2.0, 4.0, 0.0], Measured(run), covariance=0.01)
    [shifted] = [r for r in w.shift("robot", [1.0, 0.0, 0.0], motion=0.02) if r.target == "stem"]
    assert np.allclose(shifted.covariance, isotropic(0.01) + isotropic(0.02))


def test_a_detection_gets_its_sensors_noise_model_at_the_measured_range(capsys) -> None:
    library = SkillLibrary.load()
    look, move = library.skill("look"), library.skill("move")
    assert look.noise == NoiseModel(constant=0.002, per_square_metre=0.004), "the camera's (shapes/sensors.ttl)"
    assert move.motion_noise == NoiseModel(constant=0.001, per_metre=0.005)
    assert main(["scenarios", "run", "thesis-1", "--json"]) == 0
    steps = json.loads(capsys.readouterr().out)["steps"]
    [seen] = [s for s in steps if s.get("skill") == "look" and s["conclusion"] == "successful"]
    r = float(np.linalg.norm(seen["vector"]))
    assert np.allclose(seen["covariance"], isotropic(0.002 + 0.004 * r * r)), "the model at the range"
    [moved] = [s for s in steps if s.get("skill") == "move" and s["conclusion"] == "successful"]
    where = isotropic(0.002 + 0.004 * r * r) + isotropic(0.001 + 0.005 * r)
    assert np.allclose(moved["covariance"], where), "as sure as the look it moved on, plus the motion's noise"


def test_a_bad_noise_model_is_refused_naming_the_skill(tmp_path: Path) -> None:
    bad = tmp_path / "probe.ttl"
    bad.write_text("""@prefix agk: <https://w3id.org/agrikb/ontology#> .
@prefix sh: <http://www.w3.org/ns/shacl#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
@prefix ex: <urn:ex#> .
ex:probe a agk:DetectionSkill ; rdfs:label "probe" ; agk:appliesTo agk:Truss ; agk:precondition ex:pre ;
    agk:noise [ agk:sigmaConstant -0.01 ] .
ex:pre a sh:NodeShape .
""", encoding="utf-8")
    with pytest.raises(IntegrityError, match=r"skill probe: agk:noise: noise model: constant must be a finite number "
                                             r"of 0 or more, got -0.01"):
        SkillLibrary.load([bad])


def test_one_number_for_a_covariance_is_its_isotropic_sigma() -> None:
    assert sigma_of(as_covariance(0.03)) == pytest.approx(0.03)
    assert sigma_of(np.diag([0.01, 0.04, 0.09])) == pytest.approx(np.sqrt(0.14 / 3))


def test_of_two_paths_of_one_length_the_surveyed_one_is_used_and_the_explanation_says_so() -> None:
    from agrikb.sim.scenario import load_scenario, prepare, run_scenario, scenario_path
    from agrikb.views.explain import explain

    sc = load_scenario(scenario_path("two-paths"))
    result = run_scenario(sc, prepare(sc, "memory"))
    assert result.met, result.mismatches
    text = explain(result.world, "robot", "truss")
    assert "least uncertain path (3 hops via stem, wire, sigma 0.08211 m)" in text, text
    assert "rather than the first of fewest hops (3 hops via stem, peduncle, sigma 0.1083 m)" in text, text


WIRE = """@prefix agk: <https://w3id.org/agrikb/ontology#> .
@prefix : <https://w3id.org/agrikb/id/> .
:wire a agk:Wire ; agk:name "wire" .
:stem-wire a agk:TopographicRelation ; agk:source :stem ; agk:target :wire ; agk:x 0.0 ; agk:y 0.0 ; agk:z 1.0 ;
    COVARIANCE .
"""


@pytest.mark.parametrize("bulk", [True, False], ids=["bulk", "ordinary"])
def test_a_world_file_gives_a_value_its_covariance(bulk: bool) -> None:
    w = WorldModel()
    w.load(PRIOR)
    six = "agk:covXX 0.04 ; agk:covXY 0.01 ; agk:covXZ 0.0 ; agk:covYY 0.09 ; agk:covYZ 0.0 ; agk:covZZ 0.01"
    w.load("wire.ttl", data=WIRE.replace("COVARIANCE", six), bulk=bulk)
    assert np.allclose(w.relation("wire", "stem").covariance, [[0.04, 0.01, 0], [0.01, 0.09, 0], [0, 0, 0.01]])
    rel = w.relation("stem", "wire")
    on_relation = list(w.graph(world_module.ASSERTED).triples((rel.iri, AGK.covXX, None)))
    assert not on_relation, "on the value, not the relation"


@pytest.mark.parametrize(("given", "message"), [
    ("agk:sigma -0.1", "agk:sigma: a standard deviation must be a finite number of 0 or more"),
    ("agk:sigma 0.1 ; agk:covXX 0.1", "give either agk:sigma or the six covariance components, not both"),
    ("agk:covXX 0.1", "a covariance needs all six components; missing agk:covXY"),
    ('agk:sigma "wide"', 'agk:sigma must be a number, got "wide"'),
    ("agk:covXX 1 ; agk:covXY 2 ; agk:covXZ 0 ; agk:covYY 1 ; agk:covYZ 0 ; agk:covZZ 1",
     "its covariance: a covariance must be positive semi-definite"),
])
def test_a_bad_covariance_in_a_world_file_is_refused_and_changes_nothing(given: str, message: str) -> None:
    w = WorldModel()
    w.load(PRIOR)
    before = w.snapshot()
    with pytest.raises(IntegrityError,
                       match=rf"^wire.ttl: relation https://w3id.org/agrikb/id/stem-wire: {message}"):
        w.load("wire.ttl", data=WIRE.replace("COVARIANCE", given))
    assert w.snapshot() == before


def noisy_thesis_1(tmp_path: Path, seed: int) -> Path:
    """Thesis scenario 1 with the simulator drawing its noise from the skills' models."""
    from agrikb.sim.scenario import scenario_path

    text = scenario_path("thesis-1").read_text(encoding="utf-8")
    worlds = scenario_path("thesis-1").parent / "worlds"
    text = text.replace('"worlds/', f'"{worlds}/').replace("[truth]\n", f'[truth]\nnoise = "model"\nseed = {seed}\n')
    text = text.split("[[expect.relations]]")[0]  # the measured vector is noisy now
    path = tmp_path / f"noisy-{seed}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_the_simulator_draws_noise_from_the_model_the_world_records(tmp_path: Path, capsys) -> None:
    runs = {}
    for seed in (3, 3, 4):
        assert main(["scenarios", "run", str(noisy_thesis_1(tmp_path, seed)), "--json"]) == 0, "thesis 1's decisions"
        steps = json.loads(capsys.readouterr().out)["steps"]
        [seen] = [s for s in steps if s.get("skill") == "look" and s["conclusion"] == "successful"]
        runs.setdefault(seed, []).append(seen)
    (first, again), [other] = runs[3], runs[4]
    assert first["vector"] == again["vector"] != other["vector"], "seeded: the same seed, the same sample"
    truth = np.array([3.0, 3.0, 3.5])
    sigma = 0.002 + 0.004 * float(np.linalg.norm(truth)) ** 2  # the camera's model at the true range
    error = np.array(first["vector"]) - truth
    assert 0 < float(np.max(np.abs(error))) < 4 * sigma, (error, sigma)
    r = float(np.linalg.norm(first["vector"]))
    assert np.allclose(first["covariance"], isotropic(0.002 + 0.004 * r * r)), "the model's covariance, not the sample"
