"""Skill conditions compiled to plain checks (agrikb.kb.shapes) against the reference, pyshacl: the
same report (conformance and messages) for every check the packaged scenarios and the small
campaign make, and for each construct of the compiled subset on a world of the thesis."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from rdflib import URIRef

from agrikb.kb import shapes
from agrikb.kb.terms import to_oxigraph
from agrikb.kb.validation import Report
from agrikb.kb.world import WorldModel
from agrikb.sim.campaign import Policy, campaign_path, load_campaign, run_campaign
from agrikb.sim.scenario import load_scenario, packaged_scenarios, run_scenario
from agrikb.skills.library import SkillLibrary

from ..data import PLANT, PRIOR

EX = "https://example.org/shapes#"
SHAPES = """
@prefix agk:  <https://w3id.org/agrikb/ontology#> .
@prefix cond: <https://w3id.org/agrikb/conditions#> .
@prefix ex:   <https://example.org/shapes#> .
@prefix sh:   <http://www.w3.org/ns/shacl#> .
@prefix xsd:  <http://www.w3.org/2001/XMLSchema#> .
@prefix :     <https://w3id.org/agrikb/id/> .

ex:Sequence a sh:NodeShape ; sh:property [ sh:path ( agk:attachedTo agk:attachedTo ) ; sh:minCount 1 ;
    sh:message "hangs from nothing that hangs from something" ] .
ex:Alternative a sh:NodeShape ; sh:property [ sh:path [ sh:alternativePath ( agk:connects agk:attachedTo ) ] ;
    sh:minCount 1 ; sh:maxCount 1 ; sh:message "not exactly one connection or attachment" ] .
ex:ZeroOrMore a sh:NodeShape ; sh:property [ sh:path [ sh:zeroOrMorePath agk:partOf ] ;
    sh:qualifiedValueShape [ sh:class agk:Greenhouse ] ; sh:qualifiedMinCount 1 ; sh:message "not in a greenhouse" ] .
ex:ZeroOrOne a sh:NodeShape ; sh:property [ sh:path [ sh:zeroOrOnePath agk:partOf ] ;
    sh:qualifiedValueShape [ sh:class agk:Truss ] ; sh:qualifiedMaxCount 0 ; sh:message "a truss or part of one" ] .
ex:OneOrMore a sh:NodeShape ; sh:property [ sh:path [ sh:oneOrMorePath agk:attachedTo ] ; sh:class agk:PlantOrgan ;
    sh:message "hangs from something that is no organ" ] ; sh:property [ sh:path [ sh:oneOrMorePath agk:attachedTo ] ;
    sh:minCount 2 ; sh:message "hangs from fewer than two things" ] .
ex:HasTomato a sh:NodeShape ; sh:property [ sh:path [ sh:inversePath agk:partOf ] ; sh:hasValue :tomato-1 ;
    sh:message "tomato-1 is not part of it" ] .
ex:IsTruss a sh:NodeShape ; sh:hasValue :truss ; sh:message "not the truss" .
ex:NotATomato a sh:NodeShape ; sh:not [ sh:class agk:Tomato ] ; sh:message "a tomato" .
ex:AttachedOrgan a sh:NodeShape ; sh:message "not an attached organ" ;
    sh:and ( [ sh:class agk:PlantOrgan ] [ sh:property [ sh:path agk:attachedTo ; sh:minCount 1 ] ] ) .
ex:RobotOrPlant a sh:NodeShape ; sh:or ( [ sh:class agk:Robot ] [ sh:class agk:Plant ] ) ;
    sh:message "neither the robot nor a plant" .
ex:OneName a sh:NodeShape ; sh:property [ sh:path agk:name ; sh:datatype xsd:string ; sh:maxCount 1 ;
    sh:message "a name that is not one string" ] ;
    sh:property [ sh:path ( [ sh:inversePath agk:target ] agk:x ) ; sh:datatype xsd:integer ;
    sh:message "a relation towards it with an x that is no integer" ] .
ex:NumericName a sh:NodeShape ; sh:message "not the robot, and a name that is no number under 100" ;
    sh:or ( [ sh:class agk:Robot ] [ sh:property [ sh:path agk:name ; sh:maxExclusive 100 ] ] ) .
ex:Near a sh:NodeShape ; sh:property [ sh:path ( [ sh:inversePath agk:target ] agk:x ) ; sh:minExclusive -0.5 ;
    sh:maxInclusive 0.5 ; sh:message "a relation towards it with an x beyond half a metre" ] .
ex:Nested a sh:NodeShape ; sh:node ex:Sequence, ex:NotATomato ;
    sh:property [ sh:path agk:attachedTo ; sh:node ex:AttachedOrgan ; sh:message "hangs from a loose thing" ] .
ex:FewTomatoes a sh:NodeShape ; sh:sparql [ a sh:SPARQLConstraint ; sh:prefixes cond:prefixes ;
    sh:message "{?tomato} is a tomato of {$this}" ; agk:reads [ sh:inversePath agk:partOf ] ;
    sh:select "SELECT $this ?tomato WHERE { ?tomato agk:partOf $this ; a agk:Tomato }" ] .
"""
NO_MESSAGE = "ex:Unworded a sh:NodeShape ; sh:class agk:Robot ."
OUTSIDE = "ex:Xone a sh:NodeShape ; sh:xone ( [ sh:class agk:Truss ] [ sh:class agk:Stem ] ) ; sh:message \"not one\" ."


@pytest.fixture(scope="module")
def world() -> WorldModel:
    w = WorldModel()
    w.load(PRIOR)
    w.load(PLANT)
    return w


@pytest.fixture(scope="module")
def library(tmp_path_factory: pytest.TempPathFactory) -> SkillLibrary:
    path = tmp_path_factory.mktemp("shapes") / "shapes.ttl"
    path.write_text(SHAPES + NO_MESSAGE + "\n" + OUTSIDE + "\n", encoding="utf-8")
    return SkillLibrary.load([path])


def ex(name: str) -> URIRef:
    return URIRef(EX + name)


NAMES = [line.split()[0][3:] for line in SHAPES.splitlines() if line.startswith("ex:")]


@pytest.mark.parametrize("name", NAMES)
def test_each_construct_of_the_subset_judges_as_pyshacl_does(name: str, world: WorldModel,
                                                               library: SkillLibrary) -> None:
    assert shapes.compile_shape(library.graph, ex(name)) is not None
    compiled = [(o, library.check_shape(world, ex(name), o)) for o in world.objects()]
    reference = [(o, library.check_shape(world, ex(name), o, with_pyshacl=True)) for o in world.objects()]
    assert compiled == reference
    assert {bool(r) for _, r in compiled} == {True, False}, "the shape holds somewhere and fails somewhere"


def test_a_failure_no_shape_words_is_worded_by_pyshacl(world: WorldModel, library: SkillLibrary) -> None:
    compiled = shapes.compile_shape(library.graph, ex("Unworded"))
    assert compiled is not None
    reader = shapes.StoreReader(world.store.oxigraph)  # type: ignore[attr-defined]
    assert compiled.check(reader, _ox(world, "robot")) == Report(True)
    assert compiled.check(reader, _ox(world, "truss")) is None
    report = library.check_shape(world, ex("Unworded"), "truss")
    assert not report and report == library.check_shape(world, ex("Unworded"), "truss", with_pyshacl=True)
    assert "Robot" in report.failures[0], "pyshacl's own words name the class"


def test_a_shape_outside_the_subset_is_judged_by_pyshacl(world: WorldModel, library: SkillLibrary) -> None:
    assert shapes.compile_shape(library.graph, ex("Xone")) is None
    assert library.check_shape(world, ex("Xone"), "truss")
    assert library.check_shape(world, ex("Xone"), "robot").failures == ("not one",)


def _ox(world: WorldModel, name: str) -> Any:
    return to_oxigraph(world.iri(name))


@pytest.fixture
def compared(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[tuple[Any, ...]]]:
    """Every check a run makes, made both ways: (shape or skill, target, compiled, pyshacl)."""
    made: list[tuple[Any, ...]] = []
    check, check_shape = SkillLibrary.check, SkillLibrary.check_shape

    def both_check(self: SkillLibrary, world: WorldModel, skill: Any, target: str, condition: Any = "pre",
                   *, with_pyshacl: bool = False) -> Any:
        ours = check(self, world, skill, target, condition)
        theirs = check(self, world, skill, target, condition, with_pyshacl=True)
        made.append((getattr(skill, "name", skill), condition, target, ours, theirs))
        return theirs

    def both_shape(self: SkillLibrary, world: WorldModel, shape: URIRef, target: str, *,
                   with_pyshacl: bool = False) -> Any:
        ours = check_shape(self, world, shape, target)
        theirs = check_shape(self, world, shape, target, with_pyshacl=True)
        made.append((shape, None, target, ours, theirs))
        return theirs

    monkeypatch.setattr(SkillLibrary, "check", both_check)
    monkeypatch.setattr(SkillLibrary, "check_shape", both_shape)
    yield made


def _judged_alike(made: list[tuple[Any, ...]]) -> None:
    assert made, "the runs checked conditions"
    assert [m for m in made if m[3] != m[4]] == []
    assert any(m[4] for m in made) and any(not m[4] for m in made)


def test_every_check_of_the_packaged_scenarios_is_judged_as_pyshacl_does(compared: list[tuple[Any, ...]]) -> None:
    for path in packaged_scenarios():
        run_scenario(load_scenario(path))
    _judged_alike(compared)
    assert any("beyond its reach of" in f for m in compared for f in m[4].failures), \
        "a SPARQL condition's message, with its values, was compared"


def test_every_check_of_the_small_campaign_is_judged_as_pyshacl_does(compared: list[tuple[Any, ...]]) -> None:
    run_campaign(load_campaign(campaign_path("row-5")), [Policy.THESIS, Policy.PLANNER])
    _judged_alike(compared)


def test_packaged_shapes_all_compile() -> None:
    library = SkillLibrary.load(sorted(Path(str(PRIOR)).parent.parent.glob("extensions/*.ttl")))
    outside = [s for s in library.skills.values() for shape in (s.precondition, s.postcondition)
               if shape is not None and shapes.compile_shape(library.graph, shape) is None]
    assert outside == []
