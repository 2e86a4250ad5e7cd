"""Discovery and association (the multi-hypothesis problem): a scan's anonymous detections are
associated jointly with the known objects near its target; the unassociated become new objects,
the ambiguous keep weighted hypotheses until a later scan decides them; one truss seen twice from
two places is one object."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rdflib import RDFS
from rdflib.namespace import PROV

from agrikb.cli import main
from agrikb.errors import IntegrityError
from agrikb.kb.association import Candidate, Detection, Kind, assign
from agrikb.kb.namespace import AGK
from agrikb.kb.uncertainty import isotropic
from agrikb.kb.world import PROVENANCE
from agrikb.sim.scenario import load_scenario, prepare, run_scenario
from agrikb.sim.simulation import Simulator
from agrikb.skills import SkillLibrary

from ..data import EXTENSIONS, SCENARIOS, edited_scenario

GATE = 11.345
TRUSS = frozenset({AGK.Truss, AGK.PlantOrgan})


def det(*v: float, sigma: float = 0.01) -> Detection:
    return Detection(AGK.Truss, np.array(v, dtype=float), isotropic(sigma))


def cand(name: str, *v: float, sigma: float = 0.01) -> Candidate:
    return Candidate(name, TRUSS, np.array(v, dtype=float), isotropic(sigma))


def test_a_detection_near_one_known_truss_is_it_and_one_near_none_is_new() -> None:
    verdicts = assign([det(1.0, 0, 0), det(0, 2.0, 0)], [cand("a", 1.01, 0, 0), cand("b", 5, 5, 5)], GATE)
    assert [(v.kind, v.candidate) for v in verdicts] == [(Kind.ASSOCIATED, 0), (Kind.NEW, None)]


def test_a_detection_between_two_trusses_keeps_both_as_weighted_hypotheses() -> None:
    (verdict,) = assign([det(1.0, 0, 0, sigma=0.05)], [cand("a", 0.98, 0, 0), cand("b", 1.03, 0, 0)], GATE)
    assert verdict.kind == Kind.AMBIGUOUS and verdict.candidate is None
    assert {k for k, _ in verdict.hypotheses} == {0, 1}
    assert sum(w for _, w in verdict.hypotheses) == pytest.approx(1.0)
    assert verdict.hypotheses[0][0] == 0, "the nearer, heavier first"


def test_two_detections_for_one_truss_are_both_ambiguous() -> None:
    verdicts = assign([det(1.0, 0, 0, sigma=0.05), det(1.02, 0, 0, sigma=0.05)], [cand("a", 1.01, 0, 0)], GATE)
    assert [v.kind for v in verdicts] == [Kind.AMBIGUOUS, Kind.AMBIGUOUS]
    assert all(v.hypotheses == ((0, 1.0),) for v in verdicts)


def test_two_detections_of_two_trusses_are_decided_jointly() -> None:
    # Each detection is within the gate of both trusses, but only one pairing explains both.
    verdicts = assign([det(1.0, 0, 0, sigma=0.02), det(1.1, 0, 0, sigma=0.02)],
                      [cand("a", 1.0, 0, 0, sigma=0.02), cand("b", 1.1, 0, 0, sigma=0.02)], GATE)
    assert [(v.kind, v.candidate) for v in verdicts] == [(Kind.ASSOCIATED, 0), (Kind.ASSOCIATED, 1)]


def test_hypotheses_are_bounded() -> None:
    cands = [cand(n, 1.0 + 0.001 * k, 0, 0) for k, n in enumerate("abcde")]
    (verdict,) = assign([det(1.002, 0, 0, sigma=0.05)], cands, GATE, max_hypotheses=2)
    assert verdict.kind == Kind.AMBIGUOUS and len(verdict.hypotheses) == 2


def test_a_detection_of_another_class_is_never_that_object() -> None:
    leaf = Detection(AGK.Leaf, np.array([1.0, 0, 0]), isotropic(0.01))
    assert assign([leaf], [cand("a", 1.0, 0, 0)], GATE)[0].kind == Kind.NEW


points = st.tuples(*(st.floats(-1, 1, allow_nan=False),) * 3)


@settings(max_examples=60, deadline=None)
@given(st.lists(points, min_size=1, max_size=6), st.lists(points, min_size=0, max_size=6),
       st.floats(0.01, 0.2), st.randoms())
def test_relabelling_the_detections_does_not_change_the_assignment(dets, cands, sigma, rnd) -> None:
    detections = [det(*p, sigma=sigma) for p in dets]
    candidates = [cand(f"c{k}", *p, sigma=sigma) for k, p in enumerate(cands)]
    order = list(range(len(detections)))
    rnd.shuffle(order)
    first = assign(detections, candidates, GATE)
    second = assign([detections[k] for k in order], candidates, GATE)

    def named(v):  # the verdict by candidate name, not index
        return (v.kind, candidates[v.candidate].name if v.candidate is not None else None,
                sorted((candidates[k].name, round(w, 9)) for k, w in v.hypotheses))

    assert [named(second[pos]) for pos in range(len(order))] == [named(first[k]) for k in order]


# --------------------------------------------------------------------------- scans in scenarios

def run(name: str):
    scenario = load_scenario(SCENARIOS / f"uncertainty-{name}.toml")
    machine = prepare(scenario)
    seen = []
    machine.observers.append(lambda step: seen.append((step.step, len(machine.world.hypotheses()))))
    return run_scenario(scenario, machine), seen


def detections(world):
    rows = world.query("PREFIX agk: <https://w3id.org/agrikb/ontology#> PREFIX prov: <http://www.w3.org/ns/prov#> "
                       "SELECT ?d ?o ?e WHERE { GRAPH ?g { ?d a agk:Detection ; prov:wasGeneratedBy ?e . "
                       "OPTIONAL { ?d agk:associatedWith ?o } } } ORDER BY ?e ?d")
    return [(r.e, int(str(r.d).rsplit("/", 1)[1]), world.name(r.o) if r.o is not None else None) for r in rows]


def test_a_scan_finds_trusses_nobody_listed_and_a_second_scan_makes_no_duplicate() -> None:
    result, _ = run("discovery")
    w, sim = result.world, result.simulator
    assert result.met and result.truth_outcome == "success"
    assert {"truss-1", "truss-2"} <= set(w.objects()) and "truss-3" not in w.objects()
    assert w.is_a("truss-1", AGK.Truss) and w.is_a("truss-2", AGK.Truss)
    # The same true truss, seen from two places, is the same object of the world model.
    scans = sorted({e for e, _, _ in detections(w)})
    assert len(scans) == 2 and len(sim.scans) == 2
    named = {e: {i: o for e2, i, o in detections(w) if e2 == e} for e in scans}
    truth_to_world = [{sim.scans[k][i - 1]: o for i, o in named[e].items()} for k, e in enumerate(scans)]
    assert truth_to_world[0] == truth_to_world[1]
    assert truth_to_world[0]["truss"] == "truss" and truth_to_world[0]["peduncle"] == "peduncle"
    assert {truth_to_world[0]["truss-b"], truth_to_world[0]["truss-c"]} == {"truss-1", "truss-2"}
    # Seen again from beside the truss, each new truss's belief was fused with the second look.
    prov = w.graph(PROVENANCE)
    for made in ("truss-1", "truss-2"):
        methods = [str(prov.value(prov.value(v.iri, PROV.wasGeneratedBy), RDFS.label)) for v in w.values("robot", made)
                   if v.origin == "derived"]
        assert methods.count("fusion") == 1, methods
    # A new truss's measured relation was generated by the scan that found it.
    value = w.relation("robot", "truss-1").value
    history = w.values("robot", "truss-1")
    assert history[-1].origin == "measured" and value is not None
    first = w.graph(PROVENANCE).value(history[-1].iri, PROV.wasGeneratedBy)
    assert first == scans[0]


def test_an_ambiguous_detection_keeps_hypotheses_until_a_second_viewpoint_decides_it() -> None:
    result, seen = run("ambiguity")
    w = result.world
    assert result.met and result.truth_outcome == "success"
    assert dict(seen)[3] == 2, "after the first scan: two hypotheses, nothing committed"
    assert w.hypotheses() == [] and dict(seen)[9] == 2 and dict(seen)[10] == 0
    rows = list(w.query(
        "PREFIX agk: <https://w3id.org/agrikb/ontology#> SELECT ?r ?old ?o (COUNT(?by) AS ?n) WHERE { GRAPH ?g { "
        "?r a agk:Resolution ; agk:resolves ?old ; agk:associatedWith ?o ; agk:decidedBy ?by } } GROUP BY ?r ?old ?o"))
    assert len(rows) == 1 and w.name(rows[0].o) == "truss" and int(rows[0].n) == 2
    assert (rows[0].old, AGK.associatedWith, w.iri("truss")) in w.graph(PROVENANCE)


def test_a_scan_misses_and_invents_at_the_rates_the_scenario_gives(tmp_path: Path) -> None:
    text = (SCENARIOS / "uncertainty-discovery.toml").read_text(encoding="utf-8")
    text = text.replace('"worlds/', f'"{SCENARIOS}/worlds/').replace('"extensions/', f'"{SCENARIOS}/extensions/')
    blind = tmp_path / "blind.toml"
    blind.write_text(text.replace("[truth]\n", "[truth]\nmiss_rate = 1.0\n").split("[expect]")[0], encoding="utf-8")
    result = run_scenario(load_scenario(blind))
    assert result.simulator is not None and result.simulator.scans[0] == []
    dreamy = tmp_path / "dreamy.toml"
    dreamy.write_text(text.replace("[truth]\n", "[truth]\nfalse_rate = 3.0\n").split("[expect]")[0], encoding="utf-8")
    result = run_scenario(load_scenario(dreamy))
    assert result.simulator is not None and None in result.simulator.scans[0], "false detections, seeded"


@pytest.mark.parametrize(("old", "new", "words"), [
    ('agk:halfAngle "30.0"^^xsd:double', 'agk:halfAngle "95.0"^^xsd:double', "agk:halfAngle must be more than 0"),
    ('agk:range "6.0"^^xsd:double', 'agk:range "-1"^^xsd:double', "agk:range must be a finite number"),
    ("agk:maxHypotheses 3 ;", "agk:maxHypotheses 0 ;", "agk:maxHypotheses must be 1 or more"),
    ("agk:searchDepth 2 ;", "agk:searchDepth 1.5 ;", "agk:searchDepth must be a whole number"),
    ("agk:searchDepth 2 ;", "agk:searchRadius -1 ;", "agk:searchRadius must be a finite number of metres more than 0"),
    ("agk:searchDepth 2 ;", "agk:infersAttachment [ agk:partClass agk:Stem ; agk:organClass agk:Peduncle ; "
     "agk:within 0.2 ] ;", "agk:partClass must be a class the skill scans"),
    ("agk:searchDepth 2 ;", "agk:infersAttachment [ agk:partClass agk:Truss ; agk:within 0.2 ] ;",
     "agk:organClass must be a class the skill scans"),
    ("agk:searchDepth 2 ;", "agk:infersAttachment [ agk:partClass agk:Truss ; agk:organClass agk:Peduncle ; "
     "agk:within 0 ] ;", "agk:within must be a finite number of metres more than 0"),
])
def test_a_scan_skill_that_makes_no_sense_is_refused_naming_the_term(tmp_path: Path, old: str, new: str,
                                                                       words: str) -> None:
    text = (EXTENSIONS / "scan.ttl").read_text(encoding="utf-8")
    assert old in text
    bad = tmp_path / "scan.ttl"
    bad.write_text(text.replace(old, new), encoding="utf-8")
    with pytest.raises(IntegrityError, match=f"skill scan: .*{words}"):
        SkillLibrary.load([bad])


@pytest.mark.parametrize(("old", "new", "words"), [
    ("[truth]\n", "[truth]\nmiss_rate = 1.5\n", "miss_rate must be a probability from 0 to 1, got 1.5"),
    ("[truth]\n", "[truth]\nfalse_rate = -1\n", "false_rate must be a number of 0 or more"),
    ('unknown = { truss-b = "Truss", truss-c = "Truss" }', 'unknown = { truss-z = "Truss" }',
     "unknown object 'truss-z' has no true position"),
    ('unknown = { truss-b = "Truss", truss-c = "Truss" }', 'unknown = { truss-b = "Banana", truss-c = "Truss" }',
     "unknown object 'truss-b': unknown object class 'Banana'"),
])
def test_bad_truth_about_unknown_objects_and_rates_is_one_line_and_exit_2(tmp_path: Path, capsys, old: str,
                                                                          new: str, words: str) -> None:
    path = edited_scenario("uncertainty-discovery.toml", old, new, tmp_path)
    assert main(["scenarios", "run", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0] and str(path) in err[0]


def test_the_field_of_view_is_honoured() -> None:
    lib = SkillLibrary.load([EXTENSIONS / "scan.ttl"])
    scan = lib.skill("scan")
    sim = Simulator.build({"robot": [0, 0, 0], "ahead": [2, 0, 0], "aside": [0, 2, 0], "far": [9, 0, 0]},
                          classes={n: {AGK.Truss} for n in ("ahead", "aside", "far")})
    out = sim.scan(scan, "ahead", [1.0, 0, 0])
    assert out.success and len(out.sightings) == 1 and sim.scans == [["ahead"]]
    assert np.allclose(out.sightings[0].vector, [2, 0, 0]) and out.sightings[0].cls == AGK.Truss


ROW = """@prefix agk: <https://w3id.org/agrikb/ontology#> .
@prefix xsd: <http://www.w3.org/2001/XMLSchema#> .
@prefix : <https://w3id.org/agrikb/id/> .
:origin a agk:Origin ; agk:name "origin" .
:robot a agk:Robot ; agk:name "robot" .
:origin--robot a agk:TopographicRelation ; agk:source :origin ; agk:target :robot ; agk:x 0.3 ; agk:y 0.0 ; agk:z 1.7 ;
    agk:sigma "0.002"^^xsd:double .
"""


def _row(plants: dict[str, float]) -> str:
    """Plants along y (a stem at 0.2 m, one peduncle 1.5 m above it, its truss hanging from it), the
    survey walking the row from the origin: each stem from the one before."""
    out, before, y0 = [ROW], "origin", 0.0
    for p, y in plants.items():
        out.append(f':plant-{p} a agk:Plant ; agk:name "plant-{p}" .\n'
                   f':stem-{p} a agk:Stem ; agk:name "stem-{p}" ; agk:partOf :plant-{p} .\n'
                   f':peduncle-{p} a agk:Peduncle ; agk:name "peduncle-{p}" ; agk:attachedTo :stem-{p} ; '
                   f'agk:partOf :plant-{p} .\n'
                   f':truss-{p} a agk:Truss ; agk:name "truss-{p}" ; agk:attachedTo :peduncle-{p} ; '
                   f'agk:partOf :plant-{p} .\n')
        dy, dz = (y - y0, 0.2) if before == "origin" else (y - y0, 0.0)
        for a, b, v in ((before, f"stem-{p}", (0, dy, dz)), (f"stem-{p}", f"peduncle-{p}", (0, 0, 1.5)),
                        (f"peduncle-{p}", f"truss-{p}", (0.08, -0.08, -0.04))):
            out.append(f":{a}--{b} a agk:TopographicRelation ; agk:source :{a} ; agk:target :{b} ; "
                       f"agk:x {v[0]} ; agk:y {v[1]} ; agk:z {v[2]} ; agk:sigma \"0.002\"^^xsd:double .\n")
        before, y0 = f"stem-{p}", y
    return "".join(out)


def _row_world(plants: dict[str, float]):
    from agrikb.kb.world import WorldModel
    world = WorldModel()
    world.load("a row", data=_row(plants))
    return world


def _inspect_settings():
    lib = SkillLibrary.load([EXTENSIONS / "ripeness.ttl", EXTENSIONS / "inspect-scans.ttl"])
    scan = lib.skill("inspect").scan
    assert scan is not None
    return scan


def test_a_scan_seeks_candidates_as_far_as_it_sees_through_what_it_does_not_see() -> None:
    from dataclasses import replace

    from agrikb.kb.association import candidates, robot_belief
    world = _row_world({"a": 0.0, "b": 0.5, "c": 5.0})
    settings = _inspect_settings()
    assert settings.depth is None and settings.reach == 1.0 and settings.radius == 2.5
    base = robot_belief(world, "robot", "truss-a")
    assert base is not None
    found = {c.name for c in candidates(world, "robot", "truss-a", settings, base, GATE)}
    # The next plant's truss hangs within the camera's metre, reached through two stems 1.5 m
    # below that it does not see; the plant 5 m on is not walked to, nor a stem a candidate.
    assert found == {"truss-a", "peduncle-a", "truss-b", "peduncle-b"}
    blinkered = replace(settings, radius=None)
    assert {c.name for c in candidates(world, "robot", "truss-a", blinkered, base, GATE)} == {"truss-a", "peduncle-a"}


def test_a_truss_nobody_knew_hangs_from_the_peduncle_seen_nearest_it() -> None:
    from agrikb.kb.association import absorb_scan
    from agrikb.kb.world import ASSERTED
    world = _row_world({"a": 0.0, "b": 0.5})
    settings = _inspect_settings()
    robot = np.array([0.3, 0.0, 1.7])
    truth = {"truss-a": [0.08, -0.08, 1.66], "peduncle-b": [0.0, 0.5, 1.7]}
    new_near_b, new_alone = np.array([0.1, 0.42, 1.64]), np.array([0.3, 0.25, 1.3])
    sightings = [Detection(AGK.Truss, np.array(truth["truss-a"]) - robot, isotropic(0.002)),
                 Detection(AGK.Peduncle, np.array(truth["peduncle-b"]) - robot, isotropic(0.002)),
                 Detection(AGK.Truss, new_near_b - robot, isotropic(0.002)),
                 Detection(AGK.Truss, new_alone - robot, isotropic(0.002))]
    execution = world.record_execution(AGK.Truss, "truss-a", "robot")
    before = set(world.objects())
    report = absorb_scan(world, "robot", "truss-a", sightings, execution, settings)
    assert [d.kind for d in report.detections] == [Kind.ASSOCIATED, Kind.ASSOCIATED, Kind.NEW, Kind.NEW]
    near, alone = report.created
    assert set(world.objects()) - before == {near, alone}
    asserted = world.graph(ASSERTED)
    assert [world.name(o) for o in asserted.objects(world.iri(near), AGK.attachedTo)] == ["peduncle-b"]
    assert [world.name(o) for o in asserted.objects(world.iri(near), AGK.partOf)] == ["plant-b"]
    assert list(asserted.objects(world.iri(alone), AGK.attachedTo)) == [], "20 cm from no peduncle: hangs from none"
    assert [world.name(o) for o in asserted.objects(world.iri(alone), AGK.partOf)] == ["plant-a"], "the target's plant"
    (value,) = world.values(near, "peduncle-b", "topological")
    assert value.origin == "derived"
    assert report.detections[2].observation is not None
    seen_it = report.detections[2].observation.estimate
    assert (value.iri, PROV.wasDerivedFrom, seen_it) in world.graph(PROVENANCE), "derived from the sighting"
    # Placed from what it hangs from, which stays when the truss the camera looked at is cut.
    hangs = world.relation("peduncle-b", near)
    assert hangs is not None and hangs.vector is not None
    assert np.allclose(hangs.vector, new_near_b - np.array(truth["peduncle-b"]), atol=1e-9)
    assert world.relation("truss-a", near) is None
    assert world.relation("truss-a", alone) is not None, "hanging from nothing: placed from the target"


def test_what_the_robot_located_itself_is_a_candidate_though_nothing_else_places_it() -> None:
    """A truss known only by the robot's own sighting (its relations to the plant let go, say) is
    still what the camera sees there: associated, not made twice."""
    from agrikb.kb.association import absorb_scan, candidates, robot_belief
    from agrikb.kb.provenance import Measured
    world = _row_world({"a": 0.0})
    settings = _inspect_settings()
    robot = np.array([0.3, 0.0, 1.7])
    lone = np.array([0.35, -0.3, 1.5])
    first = world.record_execution(AGK.Truss, "truss-a", "robot")
    world.add_object("truss-x", AGK.Truss)
    world.observe("robot", "truss-x", lone - robot, Measured(first), covariance=isotropic(0.002))
    base = robot_belief(world, "robot", "truss-a")
    assert base is not None
    assert "truss-x" in {c.name for c in candidates(world, "robot", "truss-a", settings, base, GATE)}
    again = world.record_execution(AGK.Truss, "truss-a", "robot")
    report = absorb_scan(world, "robot", "truss-a", [Detection(AGK.Truss, lone - robot, isotropic(0.002))],
                         again, settings)
    assert [(d.kind, d.name) for d in report.detections] == [(Kind.ASSOCIATED, "truss-x")]
    assert report.created == ()
