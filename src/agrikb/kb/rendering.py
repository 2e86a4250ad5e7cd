"""Bound parameters as SPARQL text: terms checked and rendered, never names pasted into a query.

Three ways, for three kinds of parameter:

* :func:`bound`: scalar bindings as a one-row ``VALUES`` block at the start of the outermost group,
  which means what rdflib's initial bindings mean (any query);
* :func:`inline`: each bound variable replaced by its term, as a driver prepares a statement, so
  that the engine plans with constants (agrikb's own queries, which never project a bound variable);
* :func:`with_values`: a set of IRIs (the objects passed) as a ``FILTER (?x NOT IN (...))`` line in
  place of a ``# ?x NOT IN $set`` comment.

Only IRIs without the characters an IRI may not hold (RDF 1.1 Concepts, section 3.2) and
literals escaped by rdflib are rendered; anything else raises :class:`~agrikb.errors.InputError`.

>>> from rdflib import URIRef
>>> inline("SELECT ?n WHERE { ?o <urn:name> ?n }", {"o": URIRef("urn:stem")})
'SELECT ?n WHERE { <urn:stem> <urn:name> ?n }'
>>> inline("ASK { ?o ?p ?q }", {"o": URIRef("urn:x> } DROP ALL #")})
Traceback (most recent call last):
...
agrikb.errors.InputError: cannot bind ?o to rdflib.term.URIRef('urn:x> } DROP ALL #')
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping

from rdflib import Literal, URIRef
from rdflib.term import Node

from ..errors import InputError

EXCLUDE_MARK = re.compile(r"#\s*\?(\w+)\s+NOT\s+IN\s+\$(\w+)\s*$", re.MULTILINE)
_SAFE_IRI = re.compile(r'^[^\s<>"{}|\\^`]+$')
_TOKEN = re.compile(r'''"""(?:[^"\\]|\\.|"(?!""))*"""|\'\'\'(?:[^'\\]|\\.|'(?!''))*\'\'\''''
                    r'''|"(?:[^"\\\n]|\\.)*"|'(?:[^'\\\n]|\\.)*'|<[^<>"{}|^`\\\s]*>|#[^\n]*|[?$](\w+)''')


def plain_iri(term: Node) -> bool:
    """Whether ``term`` is an IRI with none of the characters an IRI may not hold."""
    return isinstance(term, URIRef) and bool(_SAFE_IRI.match(str(term)))


def render(var: str, term: Node) -> str:
    """One bound term as SPARQL text: a checked IRI or a literal escaped by rdflib, nothing else."""
    if not var.isidentifier():
        raise InputError(f"cannot bind {var!r}: not a variable name")
    if isinstance(term, URIRef) and plain_iri(term):
        return f"<{term}>"
    if isinstance(term, Literal) and (term.datatype is None or plain_iri(term.datatype)):
        return term.n3()
    raise InputError(f"cannot bind ?{var} to {term!r}")


def bound(text: str, bindings: Mapping[str, Node] | None) -> str:
    """``text`` with ``bindings`` as a one-row ``VALUES`` block at the start of its outermost group:
    the variables are bound before the pattern is matched, as rdflib's initBindings mean."""
    if not bindings:
        return text
    cells = [render(var, term) for var, term in bindings.items()]
    body = "\n".join(ln for ln in text.splitlines() if not ln.lstrip().startswith("#"))
    where = re.search(r"\bWHERE\s*\{", body, re.IGNORECASE) or re.search(r"\{", body)
    if where is None:
        raise InputError("cannot bind parameters: the query has no group pattern")
    block = f" VALUES ({' '.join('?' + v for v in bindings)}) {{ ({' '.join(cells)}) }}"
    return body[:where.end()] + block + body[where.end():]


def inline(text: str, bindings: Mapping[str, Node] | None) -> str:
    """``text`` with each bound variable replaced by its term; strings, IRIs and comments skipped."""
    if not bindings:
        return text
    rendered = {v: render(v, t) for v, t in bindings.items()}

    def sub(m: re.Match[str]) -> str:
        if m.group(0).startswith("#"):
            return ""
        var = m.group(1)
        return rendered.get(var, m.group(0)) if var else m.group(0)

    return _TOKEN.sub(sub, text)


def render_iri(term: Node) -> str:
    """``term`` as ``<IRI>`` for a list of IRIs, if it is a plain IRI."""
    if not plain_iri(term):
        raise InputError(f"cannot bind {term!r} in a VALUES block: not a plain IRI")
    return f"<{term}>"


def with_values(text: str, values: Mapping[str, Iterable[Node]]) -> str:
    """Replace each ``# ?var NOT IN $set`` line by a filter over the IRIs given for ``set``."""

    def fill(m: re.Match[str]) -> str:
        var, name = m.group(1), m.group(2)
        terms = ", ".join(render_iri(t) for t in values.get(name, ()))
        # No filter for an empty set: Oxigraph 0.5 takes "NOT IN ()" for false, the spec for true.
        return f"FILTER (?{var} NOT IN ({terms}))" if terms else ""

    return EXCLUDE_MARK.sub(fill, text)
