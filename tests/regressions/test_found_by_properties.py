"""Regression tests: each reproduces, in a few lines, one bug the property tests
(``tests/test_properties.py``) found, all fixed. The properties keep generating such inputs; these
pin the cases, quickly and whatever the number of examples."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest

from agrikb.errors import AgrikbError, IntegrityError
from agrikb.kb.namespace import AGK
from agrikb.kb.provenance import Derived, Nominal
from agrikb.kb.world import WorldModel
from agrikb.sim.scenario import load_scenario, prepare

from ..test_properties import (
    BASE_TEXT,
    PRIOR,
    Op,
    assert_clean,
    canonical,
    changes,
    fast_reasoner,
    fresh_world,
    run_cli,
    unencodable,
)


def _refused_cleanly(world: WorldModel, op: Op, error: type[AgrikbError] = AgrikbError) -> None:
    """``op`` raises ``error`` with a message and leaves the world exactly as it was."""
    before = canonical(world)
    with pytest.raises(error) as raised:
        op(world)
    assert str(raised.value).strip()
    assert canonical(world) == before, changes(before, canonical(world))


@pytest.mark.parametrize("op", [Op("set_relation", ("robot", "truss", [10**400, 0, 0], Nominal())),
                                Op("shift", ("robot", [0, 0, -(10**400)]))], ids=["set_relation", "shift"])
def test_found_huge_integer_components_are_an_integrity_error(op: Op) -> None:
    """as_vector let float()'s OverflowError through for integers beyond the range of floats."""
    _refused_cleanly(fresh_world(), op, IntegrityError)


def test_found_a_huge_integer_in_a_scenario_file_is_an_input_error(workspace: Path) -> None:
    """The same OverflowError, from a scenario file (``agrikb scenarios run`` said "internal error")."""
    path = workspace / "found-huge.toml"
    text = BASE_TEXT.replace("robot = [1, 1, 3]", f"robot = [{10**400}, 1, 3]")
    assert text != BASE_TEXT
    path.write_text(text, encoding="utf-8")
    with pytest.raises(AgrikbError) as err:
        load_scenario(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize("op", [Op("add_object", ("leaf-\ud800", "Leaf")),
                                Op("set_relation", ("robot", "truss", [1, 2, 3], Nominal("file-\udcff")))],
                         ids=["object name", "nominal source"])
def test_found_lone_surrogates_in_names_are_an_agrikb_error(op: Op) -> None:
    """Names and sources were percent-encoded as UTF-8 unchecked: UnicodeEncodeError."""
    _refused_cleanly(fresh_world(), op, IntegrityError)


def test_found_a_reversed_physical_relation_is_a_relation_of_its_own() -> None:
    """add_physical_relation committed the reverse relation, then raised NotInvertibleError reading the
    stored one back: a failed write that changed the world. A physical relation holds one way, so the
    other way is a relation of its own, written and read back as asked."""
    world = fresh_world()
    world.add_physical_relation("robot", "truss", AGK.ForceBalance, Nominal())
    back = world.add_physical_relation("truss", "robot", AGK.ForceBalance, Nominal())
    assert (back.source, back.target, back.stored_reversed) == ("truss", "robot", False)
    assert [(r.source, r.target) for r in world.relations("physical")] == [("robot", "truss"), ("truss", "robot")]


@pytest.mark.parametrize("change", ['robot = "arm"', 'task = "pick the truss"'])
def test_found_prepare_errors_name_the_scenario_file(workspace: Path, change: str) -> None:
    """The simulator's and the machine's errors (a robot without a true position, an unknown task) came
    out of prepare() without the scenario file."""
    path = workspace / f"found-{change.split()[0]}.toml"
    text = BASE_TEXT.replace('task = "reach the truss"', change)
    assert text != BASE_TEXT
    path.write_text(text, encoding="utf-8")
    with fast_reasoner(), pytest.raises(AgrikbError) as err:
        prepare(load_scenario(path))
    assert str(path) in str(err.value)


def test_found_a_negative_seed_is_a_clean_error(cli_root: Path) -> None:
    """generate passed a negative --seed to numpy, whose ValueError reached the catch-all."""
    where = Path(tempfile.mkdtemp(dir=cli_root))
    argv = ["generate", "--plants", "1", "--seed", "-1", "--out", str(where / "g.ttl"), "--quiet"]
    code, _, err = run_cli(argv)
    assert_clean(code, err, argv)
    assert code == 2


@pytest.mark.parametrize("query", [
    "ASK { ?s a agk:Robot }",  # an undeclared prefix
    "SELECT * WHERE { ?s ?p ?o } OFFSET 100000000000000000000",
    "CONSTRUCT WHERE { ?s ?p ?o } LIMIT 3",
    "SELECT ?s WHERE { ?s ?p ?o } ORDER BY (?s + 1)",
    "SELECT (SUM(?o) AS ?total) WHERE { ?s ?p ?o }",
    'SELECT * WHERE { ?s ?p ?o FILTER(REGEX(STR(?o), "[")) }',
])
def test_found_queries_rdflib_cannot_evaluate_are_clean_errors(query: str) -> None:
    """Queries that pass the syntax check but fail in rdflib's translation or evaluation reached the
    catch-all ("internal error")."""
    argv = ["query", query, "--world", str(PRIOR)]
    code, _, err = run_cli(argv)
    assert_clean(code, err, argv)


@pytest.mark.parametrize("constraint", ["sh:property [ sh:minCount 1 ]", 'sh:property [ sh:path "x" ]',
                                        "sh:minCount 1", "sh:or ( )", 'sh:pattern "["'])
def test_found_malformed_shapes_in_a_skill_file_are_clean_errors(cli_root: Path, constraint: str) -> None:
    """Malformed SHACL in a skill file made pyshacl raise in validate; its errors reached the catch-all."""
    where = Path(tempfile.mkdtemp(dir=cli_root))
    skill = where / "probe.ttl"
    skill.write_text("\n".join([
        "@prefix agk: <https://w3id.org/agrikb/ontology#> .", "@prefix sh: <http://www.w3.org/ns/shacl#> .",
        "@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .", "@prefix ext: <urn:probe#> .",
        'ext:probe a agk:DetectionSkill ; rdfs:label "probe" ; agk:appliesTo agk:Truss ; '
        "agk:precondition ext:pre .", f"ext:pre a sh:NodeShape ; {constraint} ."]) + "\n", encoding="utf-8")
    argv = ["validate", "--skill", "probe", "--target", "truss", "--world", str(PRIOR), "--skills", str(skill)]
    code, _, err = run_cli(argv)
    assert_clean(code, err, argv)


# The properties' strategies leave the next two inputs out (lone surrogates in derivation methods, user
# queries on memory:oxigraph), so only these tests pin them.


def test_found_a_derivation_method_with_a_lone_surrogate_is_refused() -> None:
    world = fresh_world()
    op = Op("set_relation", ("arm", "base", [0.0, 0.0, 0.0], Derived((), "leaf-\ud800")))
    _refused_cleanly(world, op, IntegrityError)
    assert not unencodable(canonical(world))


@pytest.mark.parametrize("query", ["ASK { ?s a agk:Robot }", "CONSTRUCT { ?s agk:name ?n } WHERE { }"])
def test_found_oxigraph_query_errors_are_clear_errors(query: str) -> None:
    argv = ["query", query, "--world", str(PRIOR), "--store", "memory:oxigraph"]
    code, _, err = run_cli(argv)
    assert_clean(code, err, argv)


def test_found_a_federated_query_that_fails_while_its_answer_is_read_is_a_clear_error() -> None:
    # Oxigraph evaluates lazily: the SERVICE request to a port its HTTP client refuses fails while
    # the rows are read, after the query call returned.
    argv = ["query", "SELECT * WHERE { SERVICE <http://127.0.0.1:9/sparql> { ?s ?p ?o } }", "--world", str(PRIOR),
            "--federation"]
    code, _, err = run_cli(argv)
    assert code == 2 and err.startswith("agrikb: error: query: OSError: The port 9 is not allowed"), err
