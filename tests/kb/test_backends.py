"""The SPARQL backend's pieces that differ between engines, on their own: a Turtle result set as
Virtuoso writes one, literals put back in the form agrikb writes them, and guards asked ahead of an
update that would carry too many."""

from __future__ import annotations

from pathlib import Path

import pytest
from rdflib import XSD, Literal, URIRef

from agrikb.errors import ConflictError
from agrikb.kb.backends import COMMITTED, OxigraphFile, SparqlEndpoint, commit, turtle_results
from agrikb.kb.terms import written_form

# What Virtuoso 7.2.5 answered to a SELECT with Accept: text/turtle (a prefix after the first
# statements, a double without an exponent, a variable left unbound in the second solution).
VIRTUOSO_RESULTS = b"""@prefix res: <http://www.w3.org/2005/sparql-results#> .
@prefix rdf: <http://www.w3.org/1999/02/22-rdf-syntax-ns#> .
_:_ a res:ResultSet .
_:_ res:resultVariable "s" , "o" , "x" .
@prefix ns0:\t<urn:> .
@prefix xsd:\t<http://www.w3.org/2001/XMLSchema#> .
_:_ res:solution [
      res:binding [ res:variable "s" ; res:value ns0:x0 ] ;
      res:binding [ res:variable "o" ; res:value 1.288184753155462807e-07 ] ;
      res:binding [ res:variable "x" ; res:value "a\\"b\\nc"@en ] ] .
_:_ res:solution [
      res:binding [ res:variable "s" ; res:value ns0:x1 ] ;
      res:binding [ res:variable "o" ; res:value 0.00014494456086997710323 ] ] .
"""


def test_a_turtle_result_set_gives_each_solution_with_its_bound_variables() -> None:
    rows = sorted(turtle_results(VIRTUOSO_RESULTS), key=lambda r: str(r["s"]))
    assert [sorted(r) for r in rows] == [["o", "s", "x"], ["o", "s"]]
    assert rows[0]["s"] == URIRef("urn:x0") and rows[0]["x"] == Literal('a"b\nc', lang="en")
    assert float(rows[0]["o"]) == 1.2881847531554628e-07, "every digit"
    assert written_form(rows[1]["o"], str(XSD.double)) == Literal(0.0001449445608699771)


def test_an_answer_cut_off_by_a_server_error_does_not_parse() -> None:
    with pytest.raises(SyntaxError):
        turtle_results(VIRTUOSO_RESULTS + b"\nVirtuoso 40001 Error SR172: Transaction deadlocked\n")


@pytest.mark.parametrize(("given", "datatype", "written"), [
    (Literal("2026-01-01T08:00:02Z", datatype=XSD.dateTime), None,
     Literal("2026-01-01T08:00:02+00:00", datatype=XSD.dateTime)),
    (Literal("2026-01-01T08:00:02.123456Z", datatype=XSD.dateTime), None,
     Literal("2026-01-01T08:00:02.123456+00:00", datatype=XSD.dateTime)),
    (Literal("1", datatype=XSD.boolean), None, Literal("true", datatype=XSD.boolean)),
    (Literal("1.0", datatype=XSD.double), None, Literal("1.0", datatype=XSD.double)),
    (Literal("1.5", datatype=XSD.decimal), str(XSD.double), Literal(1.5)),
    (Literal("1.5", datatype=XSD.decimal), str(XSD.decimal), Literal("1.5", datatype=XSD.decimal)),
    (Literal("x", datatype=XSD.string), str(XSD.string), Literal("x")),
    (Literal("not a date", datatype=XSD.dateTime), None, Literal("not a date", datatype=XSD.dateTime)),
    (Literal("é", lang="en"), None, Literal("é", lang="en")),
    (URIRef("urn:x"), None, URIRef("urn:x")),
])
def test_a_literal_is_put_back_in_the_form_agrikb_writes(given, datatype, written) -> None:  # noqa: ANN001
    got = written_form(given, datatype)
    assert got == written and type(got) is type(written)
    if isinstance(got, Literal):
        assert (str(got), got.datatype, got.language) == (str(written), written.datatype, written.language)


def test_a_url_ending_in_sparql_is_one_endpoint_for_queries_and_updates() -> None:
    one = SparqlEndpoint("http://127.0.0.1:8890/sparql")
    assert one.one_endpoint and one.query_url == one.update_url == "http://127.0.0.1:8890/sparql"
    split = SparqlEndpoint("http://127.0.0.1:7878")
    assert not split.one_endpoint and (split.query_url, split.update_url) == (
        "http://127.0.0.1:7878/query", "http://127.0.0.1:7878/update")
    named = SparqlEndpoint("http://127.0.0.1:3030/ds/sparql", update_url="http://127.0.0.1:3030/ds/update")
    assert (named.query_url, named.update_url) == ("http://127.0.0.1:3030/ds/sparql", "http://127.0.0.1:3030/ds/update")


def test_guards_asked_ahead_refuse_the_update_when_one_matches(tmp_path: Path) -> None:
    backend = OxigraphFile(tmp_path / "db", create=True)
    g, commits = URIRef("urn:g"), URIRef("urn:commits")
    backend.update("INSERT DATA { GRAPH <urn:g> { <urn:a> <urn:p> <urn:b> } }")
    fact = (URIRef("urn:c"), URIRef("urn:p"), URIRef("urn:d"))
    absent = [f"GRAPH <urn:g> {{ <urn:{n}> <urn:p> ?any }}" for n in ("x", "y", "a")]
    with pytest.raises(ConflictError):
        commit(backend, {}, {g: [fact]}, commits, absent, guards=1)
    assert not backend.ask("ASK { GRAPH <urn:g> { <urn:c> ?p ?o } }"), "nothing was written"
    marker, _ = commit(backend, {}, {g: [fact]}, commits, absent[:2], guards=1)
    assert backend.ask(f"ASK {{ GRAPH <urn:g> {{ <urn:c> ?p ?o }} "
                       f"GRAPH <{commits}> {{ <{marker}> <{COMMITTED}> true }} }}"), "none matched: committed"
    backend.close()
