"""SPARQL: the packaged queries of the decision loop and the user-facing query entry point.

Queries are ``.rq`` files under ``agrikb/queries``. Parameters are bound, never pasted as names:
scalar parameters through the engine's initial bindings (on Oxigraph, a leading ``VALUES`` row
rendered from checked RDF terms), sets of IRIs through the comment lines that say where they go
(``# ?x NOT IN $set``, ``# ?x IN $set``, ``# VALUES ?x $scope``); see
:mod:`agrikb.kb.rendering`, which checks each term so that none can close a list or alter a query.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from functools import cache

from pyparsing import ParseException, ParseResults
from rdflib.plugins.sparql.parser import parseQuery
from rdflib.plugins.sparql.parserutils import CompValue
from rdflib.query import Result, ResultRow
from rdflib.term import Node

from ..errors import AgrikbError, InputError
from ..resources import query_text
from .rendering import SET_MARK, with_values
from .store import Store


def check_syntax(text: str, where: str = "query", *, federation: bool = False) -> None:
    """Raise :class:`InputError` naming the line and column when ``text`` is not SPARQL 1.1, or (unless
    ``federation``) when it would send a part of itself to another endpoint with ``SERVICE``."""
    try:
        parsed = parseQuery(text)
    except ParseException as e:
        raise InputError(f"{where}: SPARQL syntax error at line {e.lineno}, column {e.col}: {e.msg}") from None
    except RecursionError:
        raise InputError(f"{where}: the query is nested too deeply to read") from None
    if not federation:
        endpoints = services(parsed)
        if endpoints:
            raise InputError(f"{where}: SERVICE {endpoints[0].n3()} would send the query elsewhere; federated queries "
                             "are off (agrikb query --federation allows them)")


def services(parsed: object) -> list[Node]:
    """The endpoints (IRIs or variables) of the ``SERVICE`` patterns of a parsed query, in order."""
    found: list[Node] = []
    todo = [parsed]
    while todo:
        node = todo.pop()
        if isinstance(node, CompValue):
            if node.name == "ServiceGraphPattern":
                found.append(node.get("term"))
            todo.extend(reversed(list(node.values())))
        elif isinstance(node, list | tuple | ParseResults):
            todo.extend(reversed(list(node)))
    return found


@cache
def packaged(name: str) -> str:
    """The text of a packaged query. Packaged queries are not parsed here (the engine parses them
    anyway); the test suite holds each of them to :func:`check_syntax`."""
    return query_text(name)


def run(store: Store, name: str, bindings: Mapping[str, Node] | None = None,
        values: Mapping[str, Iterable[Node]] | None = None) -> Result:
    """Run the packaged query ``name`` with scalar ``bindings`` and IRI-set ``values``."""
    text = packaged(name)
    if SET_MARK.search(text):
        text = with_values(text, values or {})
    return store.query(text, dict(bindings or {}), prepared=True)


def rows(result: Result) -> list[ResultRow]:
    """The rows of a SELECT result (each binds its variables by name: ``row.plan``, ``row["plan"]``,
    None for a variable left unbound); :class:`AgrikbError` for the result of any other query."""
    out: list[ResultRow] = []
    for row in result:
        if not isinstance(row, ResultRow):
            raise AgrikbError(f"expected the rows of a SELECT query, got the answer of a {result.type} query")
        out.append(row)
    return out


def select_rows(store: Store, name: str, bindings: Mapping[str, Node] | None = None,
                values: Mapping[str, Iterable[Node]] | None = None) -> list[ResultRow]:
    """The rows of the packaged SELECT query ``name`` (see :func:`run` and :func:`rows`)."""
    return rows(run(store, name, bindings, values))
