"""SPARQL: the packaged queries of the decision loop and the user-facing query entry point.

Queries are ``.rq`` files under ``agrikb/queries``. Parameters are bound, never pasted as names:
scalar parameters through the engine's initial bindings (on Oxigraph, a leading ``VALUES`` row
rendered from checked RDF terms, see :func:`agrikb.store.bound`), sets of IRIs (the objects passed)
through a ``FILTER (?x NOT IN (...))`` line rendered from RDF terms in place of a ``# ?x NOT IN $set``
comment; :func:`_render_iri` checks each term so that none can close the list or alter the query.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from functools import cache

from pyparsing import ParseException
from rdflib import URIRef
from rdflib.plugins.sparql.parser import parseQuery
from rdflib.query import Result
from rdflib.term import Node

from .errors import InputError
from .resources import query_text
from .store import Store

_EXCLUDE_MARK = re.compile(r"#\s*\?(\w+)\s+NOT\s+IN\s+\$(\w+)\s*$", re.MULTILINE)
_SAFE_IRI = re.compile(r'^[^\s<>"{}|\\^`]+$')


def check_syntax(text: str, where: str = "query") -> None:
    """Raise :class:`InputError` naming the line and column when ``text`` is not SPARQL 1.1."""
    try:
        parseQuery(text)
    except ParseException as e:
        raise InputError(f"{where}: SPARQL syntax error at line {e.lineno}, column {e.col}: {e.msg}") from None


@cache
def packaged(name: str) -> str:
    """The text of a packaged query, checked once."""
    text = query_text(name)
    check_syntax(text, f"queries/{name}.rq")
    return text


def plain_iri(term: Node) -> bool:
    """Whether ``term`` is an IRI with none of the characters an IRI may not hold."""
    return isinstance(term, URIRef) and bool(_SAFE_IRI.match(str(term)))


def _render_iri(term: Node) -> str:
    if not plain_iri(term):
        raise InputError(f"cannot bind {term!r} in a VALUES block: not a plain IRI")
    return f"<{term}>"


def _with_values(text: str, values: Mapping[str, Iterable[Node]]) -> str:
    """Replace each ``# ?var NOT IN $set`` line by a filter over the IRIs given for ``set``."""

    def fill(m: re.Match[str]) -> str:
        var, name = m.group(1), m.group(2)
        terms = ", ".join(_render_iri(t) for t in values.get(name, ()))
        # No filter for an empty set: Oxigraph 0.5 takes "NOT IN ()" for false, the spec for true.
        return f"FILTER (?{var} NOT IN ({terms}))" if terms else ""

    return _EXCLUDE_MARK.sub(fill, text)


def run(store: Store, name: str, bindings: Mapping[str, Node] | None = None,
        values: Mapping[str, Iterable[Node]] | None = None) -> Result:
    """Run the packaged query ``name`` with scalar ``bindings`` and IRI-set ``values``."""
    text = packaged(name)
    if _EXCLUDE_MARK.search(text):
        text = _with_values(text, values or {})
    return store.query(text, dict(bindings or {}), prepared=True)
