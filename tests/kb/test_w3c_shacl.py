"""W3C's SHACL Core tests for node shapes, property shapes, paths and targets, run through agrikb's validator.

The data are W3C's own (``../shared/w3c/shacl-core/core/{node,property,path,targets}``, or
``$AGRIKB_W3C_DIR/shacl-core/...``). Every test runs through ``agrikb.kb.validation.check_targets``, the
function the integrity checks use, so that a pyshacl upgrade that changes what a shape means fails here
before it changes a decision. Two checks per test:

* ``test_w3c_shacl_conforms``: ``Report.conforms`` equals the expected ``sh:conforms`` (W3C's "partial
  compliance"). This is the one that matters to agrikb.
* ``test_w3c_shacl_result_count``: pyshacl reports as many results as the expected report lists.

Known differences are listed in ``EXPECTED_FAILURES`` with the reason for each.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import pytest
from pyshacl import validate
from rdflib import RDF, Graph, Namespace, URIRef
from rdflib.collection import Collection
from rdflib.namespace import SH

from agrikb.kb.validation import check_targets

ROOT = Path(os.environ.get("AGRIKB_W3C_DIR", Path(__file__).resolve().parents[3] / "shared" / "w3c")) / "shacl-core"
# The test files have no @base, so their relative IRIs resolve against the file's own location. Upstream
# implementation reports use the base ``urn:x-shacl-test:/``, but rdflib's Turtle parser cannot resolve a
# relative IRI against it ("Base <urn:...> has no slash after colon"), so the published location is used and
# mapped back to the local files. The base only names things; no test depends on it.
PUBLISHED = "https://w3c.github.io/data-shapes/data-shapes-test-suite/tests/"
MF = Namespace("http://www.w3.org/2001/sw/DataAccess/tests/test-manifest#")
SHT = Namespace("http://www.w3.org/ns/shacl-test#")
FOLDERS = ("node", "property", "path", "targets")
TESTS_PER_FOLDER = {"node": 32, "property": 38, "path": 13, "targets": 7}

# (test, check) -> why it is known to differ; measured with pyshacl 0.40.2 and rdflib 7.6. An entry that
# starts passing fails the run (strict), so the list stays true. agrikb's shapes write sh:uniqueLang (if
# ever) as ``true``, so this difference does not reach the integrity checks.
_UNIQUE_LANG_ONE = ('pyshacl activates sh:uniqueLang "1"^^xsd:boolean because it reads the literal\'s Python '
                    "value (rdflib maps \"1\" to True); the spec activates it only for the term true (sameTerm), "
                    "so the constraint should be ignored and the data conform with no result")
EXPECTED_FAILURES: dict[tuple[str, str], str] = {
    ("core/property/uniqueLang-002", "conforms"): _UNIQUE_LANG_ONE,
    ("core/property/uniqueLang-002", "result_count"): _UNIQUE_LANG_ONE,
}


@dataclass(frozen=True)
class Case:
    folder: str
    name: str
    file: Path
    data: Path
    shapes: Path
    conforms: bool
    results: int

    @property
    def id(self) -> str:
        return f"core/{self.folder}/{self.name}"


def _local(iri: URIRef, base: str, folder: Path) -> Path:
    assert str(iri).startswith(base), f"{iri} is not in {base}"
    return folder / str(iri)[len(base):]


def cases() -> list[Case]:
    """Every sht:Validate test that the four folders' manifests include, sorted by file."""
    out: list[Case] = []
    if not ROOT.is_dir():
        return out
    for folder in FOLDERS:
        here, base = ROOT / "core" / folder, f"{PUBLISHED}core/{folder}/"
        manifest = Graph().parse(here / "manifest.ttl", format="turtle", publicID=base + "manifest.ttl")
        includes = sorted(manifest.objects(URIRef(base + "manifest.ttl"), MF.include))
        for include in includes:
            test_file = _local(include, base, here)
            g = Graph().parse(test_file, format="turtle", publicID=str(include))
            for entry in Collection(g, g.value(include, MF.entries)):
                assert (entry, RDF.type, SHT.Validate) in g, entry
                action, expected = g.value(entry, MF.action), g.value(entry, MF.result)
                out.append(Case(
                    folder=folder,
                    name=str(entry)[len(base):],
                    file=test_file,
                    data=_local(g.value(action, SHT.dataGraph), base, here),
                    shapes=_local(g.value(action, SHT.shapesGraph), base, here),
                    conforms=bool(g.value(expected, SH.conforms).toPython()),
                    results=len(set(g.objects(expected, SH.result))),
                ))
    return out


CASES = cases()
IDS = [c.id for c in CASES]


def graphs(case: Case) -> tuple[Graph, Graph]:
    """The data and shapes graphs; one graph object when the test names the same file for both (``<>``)."""
    base = f"{PUBLISHED}core/{case.folder}/"
    loaded: dict[Path, Graph] = {}
    for path in (case.data, case.shapes):
        if path not in loaded:
            # Some files hold deliberately ill-typed literals ("aldi"^^xsd:integer); rdflib keeps them, with
            # no Python value, and logs a warning.
            loaded[path] = Graph().parse(path, format="turtle", publicID=base + path.name)
    return loaded[case.data], loaded[case.shapes]


def _expect(request: pytest.FixtureRequest, case: Case, kind: str) -> None:
    reason = EXPECTED_FAILURES.get((case.id, kind))
    if reason:
        request.applymarker(pytest.mark.xfail(reason=reason, strict=True))


def test_the_w3c_shacl_data_is_there() -> None:
    if not ROOT.is_dir():
        pytest.skip(f"no W3C SHACL test data at {ROOT} (set AGRIKB_W3C_DIR to the w3c folder)")
    for folder, n in TESTS_PER_FOLDER.items():
        assert sum(c.folder == folder for c in CASES) == n, folder
    assert len(set(IDS)) == len(CASES) == 90
    for case in CASES:
        assert case.data.is_file() and case.shapes.is_file(), case.id


def test_every_expected_failure_names_a_case() -> None:
    if not CASES:
        pytest.skip(f"no W3C SHACL test data at {ROOT} (set AGRIKB_W3C_DIR to the w3c folder)")
    assert {test for test, _ in EXPECTED_FAILURES} <= set(IDS)
    assert {kind for _, kind in EXPECTED_FAILURES} <= {"conforms", "result_count"}


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_w3c_shacl_conforms(case: Case, request: pytest.FixtureRequest) -> None:
    _expect(request, case, "conforms")
    data, shapes = graphs(case)
    assert check_targets(data, shapes).conforms is case.conforms


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_w3c_shacl_result_count(case: Case, request: pytest.FixtureRequest) -> None:
    _expect(request, case, "result_count")
    data, shapes = graphs(case)
    # check_targets keeps only "node: message" lines, de-duplicated, so it cannot give the number of results;
    # this calls pyshacl with the arguments check_targets passes (inference="none", no focus nodes) only to
    # count them. Only the report's own sh:result values count: pyshacl 0.40 also types the results of nested
    # shapes (sh:node) as sh:ValidationResult under sh:detail, which W3C's comparison leaves out.
    conforms, results, _ = validate(data, shacl_graph=shapes, inference="none")
    reports = list(results.subjects(RDF.type, SH.ValidationReport))
    assert len(reports) == 1
    assert len(set(results.objects(reports[0], SH.result))) == case.results
    assert conforms is check_targets(data, shapes).conforms
