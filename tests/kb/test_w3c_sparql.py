"""W3C's SPARQL 1.1 property-path, BIND and negation tests, on every store's query engine.

The data are W3C's own (``../shared/w3c/sparql11``, or ``$AGRIKB_W3C_DIR/sparql11``). Each test runs
on rdflib (the memory store's engine and the engine of every local view), on an Oxigraph database
through the disk backend, on a live Oxigraph server through the SPARQL backend, and on a live
Virtuoso server (the second engine of the fleet mode), so that a change of store or of library
version cannot silently change what the decision loop's queries mean.
Known differences are listed in ``EXPECTED_FAILURES`` with the reason for each.
"""

from __future__ import annotations

import io
import os
import urllib.error
import urllib.parse
import urllib.request
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from rdflib import BNode, Dataset, Graph, Literal, Namespace, URIRef
from rdflib.collection import Collection
from rdflib.plugins.sparql.parser import parseQuery
from rdflib.query import Result

from agrikb.kb.backends import OxigraphFile, SparqlEndpoint

from ..conftest import OxigraphServer, VirtuosoServer, require_engine

ROOT = Path(os.environ.get("AGRIKB_W3C_DIR", Path(__file__).resolve().parents[3] / "shared" / "w3c")) / "sparql11"
PUBLISHED = "https://w3c.github.io/rdf-tests/sparql/sparql11/"
MF = Namespace("http://www.w3.org/2001/sw/DataAccess/tests/test-manifest#")
QT = Namespace("http://www.w3.org/2001/sw/DataAccess/tests/test-query#")
FOLDERS = ("property-path", "bind", "negation")

# (engine, test) -> why it is known to differ; measured with rdflib 7.6 and Oxigraph 0.5.13. An entry
# that starts passing fails the run (strict), so the list stays true. None of these constructs is
# used by agrikb's queries (tests/test_sparql_queries.py pins the ones that are).
_RDFLIB_NPS_INVERSE = "rdflib's parser rejects an inverse inside a negated property set: 'Invalid path in NegatedPath'"
_OX_ZERO_LENGTH = ("Oxigraph matches a zero-length path only from terms that occur in the data; this test (added "
                   "after SPARQL 1.1, not approved) expects a constant to match itself on the empty dataset")
EXPECTED_FAILURES: dict[tuple[str, str], str] = {
    ("rdflib", "pp36"): "rdflib finds no solution for a zero-or-more path between two constants on a cycle; "
                        "one empty solution is expected",
    ("rdflib", "pp37"): "rdflib repeats solutions of a nested zero-or-more path ((:P)*)*, which the spec "
                        "makes distinct",
    ("rdflib", "values_and_path"): "rdflib matches a zero-or-one path from a VALUES literal to itself although the "
                                   "literal is not in the data; no solution is expected",
    ("rdflib", "nps_inverse"): _RDFLIB_NPS_INVERSE,
    ("rdflib", "nps_direct_and_inverse"): _RDFLIB_NPS_INVERSE,
    ("rdflib", "nps_a_inverse"): _RDFLIB_NPS_INVERSE,
    **{(engine, name): _OX_ZERO_LENGTH for engine in ("oxigraph-disk", "oxigraph-server")
       for name in ("zero_or_more_set_start", "zero_or_more_set_end", "zero_or_one_set_start", "zero_or_one_set_end")},
    **{(engine, "graph-minus"): "Oxigraph shares the GRAPH variable ?g with a MINUS inside the GRAPH pattern, so "
                                "that MINUS, which by the spec has no variable in common with its left side, "
                                "removes every solution" for engine in ("oxigraph-disk", "oxigraph-server")},
    # Virtuoso 7.2.5 (Debian's virtuoso-opensource). agrikb asks a server only its own store queries
    # (the change feed, the whole read, the guarded updates): no property path, MINUS or BIND among them.
    **{("virtuoso-server", name): "Virtuoso refuses a zero-or-more or one-or-more path whose two ends are both "
                                  "unbound: 'transitive start not given'"
       for name in ("pp14", "pp16", "pp34", "pp35", "values_and_path")},
    **{("virtuoso-server", name): "Virtuoso's parser rejects an inverse inside a negated property set"
       for name in ("nps_inverse", "nps_a_inverse")},
    **{("virtuoso-server", name): "Virtuoso's answer to a transitive or optional path differs from the spec's "
                                  "(another count or other solutions where a node is reached on two paths, from a "
                                  "constant, or through a nested closure)"
       for name in ("pp12", "pp21", "pp23", "pp25", "pp28a", "pp36", "pp37")},
    ("virtuoso-server", "bind10"): "Virtuoso lets a FILTER see a variable that BIND binds outside its group, which "
                                   "the spec's scoping leaves unbound there (so no solution is expected)",
    **{("virtuoso-server", name): "Virtuoso evaluates MINUS as FILTER NOT EXISTS, so it removes a solution whose "
                                  "variables the right side does not bind (or binds only in an OPTIONAL), which "
                                  "the spec keeps"
       for name in ("full-minuend", "partial-minuend", "graph-minus")},
}


@dataclass
class Case:
    folder: str
    name: str
    query: Path
    data: list[Path] = field(default_factory=list)
    graph_data: list[Path] = field(default_factory=list)
    result: Path | None = None

    @property
    def base(self) -> str:
        return f"{PUBLISHED}{self.folder}/"

    def iri(self, path: Path) -> URIRef:
        return URIRef(self.base + path.name)


def cases() -> list[Case]:
    out: list[Case] = []
    if not ROOT.is_dir():
        return out
    for folder in FOLDERS:
        manifest = ROOT / folder / "manifest.ttl"
        base = f"{PUBLISHED}{folder}/"
        g = Graph().parse(manifest, format="turtle", publicID=base + "manifest.ttl")

        def local(iri: URIRef, folder: str = folder, base: str = base) -> Path:
            return ROOT / folder / str(iri)[len(base):]

        head = g.value(URIRef(base + "manifest.ttl"), MF.entries)
        for entry in Collection(g, head):
            action = g.value(entry, MF.action)
            out.append(Case(folder, str(entry).rsplit("#", 1)[1], local(g.value(action, QT.query)),
                            [local(d) for d in g.objects(action, QT.data)],
                            [local(d) for d in g.objects(action, QT.graphData)],
                            local(g.value(entry, MF.result))))
    return out


CASES = cases()


def _norm(term):  # noqa: ANN001, ANN202
    if isinstance(term, BNode):
        return "_:b"
    if isinstance(term, Literal):
        value = term.toPython()
        if term.datatype is not None and not isinstance(value, Literal | str):
            return ("literal", repr(value), str(term.datatype))
        return ("literal", str(term), str(term.datatype or ""), term.language or "")
    return str(term)


def normalise(rows: list[dict]) -> Counter:
    return Counter(frozenset((str(k), _norm(v)) for k, v in row.items() if v is not None) for row in rows)


def expected(case: Case) -> bool | Counter:
    with open(case.result, "rb") as f:
        res = Result.parse(f, format="xml")
    if res.type == "ASK":
        return bool(res.askAnswer)
    return normalise([{str(k): v for k, v in b.items()} for b in res.bindings])


def query_text(case: Case) -> str:
    return f"BASE <{case.base}>\n" + case.query.read_text(encoding="utf-8")


def run_rdflib(case: Case) -> bool | Counter:
    ds = Dataset(default_union=False)
    for d in case.data:
        ds.default_graph.parse(d, format="turtle", publicID=str(case.iri(d)))
    for d in case.graph_data:
        ds.graph(case.iri(d)).parse(d, format="turtle", publicID=str(case.iri(d)))
    res = ds.query(case.query.read_text(encoding="utf-8"), base=case.base)
    if res.type == "ASK":
        return bool(res.askAnswer)
    return normalise([{str(k): v for k, v in row.asdict().items()} for row in res])


def _answer(backend, case: Case) -> bool | Counter:  # noqa: ANN001
    text = query_text(case)
    if parseQuery(text)[1].name == "AskQuery":
        return backend.ask(text)
    return normalise(backend.select(text))


def run_oxigraph_file(case: Case, tmp_path: Path) -> bool | Counter:
    import pyoxigraph as ox

    backend = OxigraphFile(tmp_path / "db", create=True)
    store = backend.store
    for d in case.data:
        store.load(path=str(d), format=ox.RdfFormat.TURTLE, base_iri=str(case.iri(d)), to_graph=ox.DefaultGraph())
    for d in case.graph_data:
        store.load(path=str(d), format=ox.RdfFormat.TURTLE, base_iri=str(case.iri(d)),
                   to_graph=ox.NamedNode(str(case.iri(d))))
    try:
        return _answer(backend, case)
    finally:
        backend.close()


def _put(server: OxigraphServer, case: Case, path: Path, graph: URIRef | None) -> None:
    target = f"{server.url}/store?" + ("default" if graph is None else "graph=" + urllib.parse.quote(str(graph)))
    body = f"@base <{case.iri(path)}> .\n".encode() + path.read_bytes()
    req = urllib.request.Request(target, data=body, method="POST", headers={"Content-Type": "text/turtle"})
    with urllib.request.urlopen(req, timeout=10):
        pass


def run_sparql_server(case: Case, server: OxigraphServer) -> bool | Counter:
    backend = SparqlEndpoint(server.url)
    backend.update("CLEAR ALL")
    for d in case.data:
        _put(server, case, d, None)
    for d in case.graph_data:
        _put(server, case, d, case.iri(d))
    return _answer(backend, case)


@pytest.fixture(scope="module")
def w3c_server(tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201
    server = OxigraphServer(tmp_path_factory.mktemp("w3c-oxigraph")).start()
    yield server
    server.stop()


def test_the_w3c_data_is_there() -> None:
    if not ROOT.is_dir():
        pytest.skip(f"no W3C test data at {ROOT} (set AGRIKB_W3C_DIR)")
    assert len(CASES) == 55


def _virtuoso_post(server: VirtuosoServer, fields: list[tuple[str, str]], accept: str) -> bytes:
    body = urllib.parse.urlencode(fields).encode()
    req = urllib.request.Request(server.url, data=body, headers={"Accept": accept})
    try:
        with urllib.request.urlopen(req, timeout=30) as resp:
            return resp.read()
    except urllib.error.HTTPError as e:
        raise AssertionError(f"Virtuoso refused it: {' '.join(e.read().decode('utf-8', 'replace').split())[:300]}") \
            from None


#: Where a case's default graph goes on Virtuoso, whose default graph is otherwise the union of
#: every graph it holds (its own system graphs among them).
_DEFAULT = URIRef("urn:agrikb:w3c:default")


def run_virtuoso(case: Case, server: VirtuosoServer) -> bool | Counter:
    """The case on Virtuoso: each graph written with INSERT DATA, the query asked with the
    protocol's dataset (``default-graph-uri``, ``named-graph-uri``)."""
    named = [URIRef(case.iri(d)) for d in case.graph_data]
    fields = [("update", " ; ".join(f"DROP SILENT GRAPH <{g}>" for g in [_DEFAULT, *named]))]
    _virtuoso_post(server, fields, "*/*")
    for d, g in [*((d, _DEFAULT) for d in case.data), *((d, URIRef(case.iri(d))) for d in case.graph_data)]:
        graph = Graph().parse(d, format="turtle", publicID=str(case.iri(d)))
        if len(graph):
            lines = " ".join(f"{s.n3()} {p.n3()} {o.n3()} ." for s, p, o in graph)
            _virtuoso_post(server, [("update", f"INSERT DATA {{ GRAPH <{g}> {{ {lines} }} }}")], "*/*")
    fields = [("query", query_text(case)), ("default-graph-uri", str(_DEFAULT)),
              *(("named-graph-uri", str(g)) for g in named)]
    res = Result.parse(io.BytesIO(_virtuoso_post(server, fields, "application/sparql-results+json")), format="json")
    if res.type == "ASK":
        return bool(res.askAnswer)
    return normalise([{str(k): v for k, v in b.items()} for b in res.bindings])


@pytest.fixture(scope="module")
def w3c_virtuoso(tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201
    require_engine("virtuoso")
    server = VirtuosoServer(tmp_path_factory.mktemp("w3c-virtuoso")).start()
    yield server
    server.stop()


ENGINES = ("rdflib", "oxigraph-disk", "oxigraph-server", "virtuoso-server")


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("case", CASES, ids=[f"{c.folder}/{c.name}" for c in CASES])
def test_w3c_sparql(case: Case, engine: str, tmp_path: Path, request: pytest.FixtureRequest) -> None:
    reason = EXPECTED_FAILURES.get((engine, case.name))
    if reason:
        request.applymarker(pytest.mark.xfail(reason=reason, strict=True))
    if engine == "rdflib":
        got = run_rdflib(case)
    elif engine == "oxigraph-disk":
        got = run_oxigraph_file(case, tmp_path)
    elif engine == "virtuoso-server":
        got = run_virtuoso(case, request.getfixturevalue("w3c_virtuoso"))
    else:
        got = run_sparql_server(case, request.getfixturevalue("w3c_server"))
    assert got == expected(case)
