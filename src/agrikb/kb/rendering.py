"""Bound parameters as SPARQL text: terms checked and rendered, never names pasted into a query.

Three ways, for three kinds of parameter:

* :func:`bound`: scalar bindings as a one-row ``VALUES`` block at the start of the outermost group,
  which means what rdflib's initial bindings mean (any query);
* :func:`inline`: each bound variable replaced by its term, as a driver prepares a statement, so
  that the engine plans with constants (agrikb's own queries, which never project a bound variable);
* :func:`with_values`: a set of IRIs in place of a comment line that says how the query uses it:
  ``# ?x NOT IN $set`` becomes ``FILTER (?x NOT IN (...))`` (the objects passed; no filter without
  the set), ``# ?x IN $set`` becomes ``FILTER (?x IN (...))`` and ``# VALUES ?x $set`` an inline
  data block ``VALUES ?x { ... }`` that binds ``?x`` to each IRI before the rest is matched (a
  scope: the line goes, and the query is unrestricted, only when no set of that name is given).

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

#: Every line that takes a set: ``# ?x NOT IN $set``, ``# ?x IN $set`` or ``# VALUES ?x $set``.
SET_MARK = re.compile(r"#\s*(?:\?(\w+)\s+(NOT\s+IN|IN)|(VALUES)\s+\?(\w+))\s+\$(\w+)\s*$", re.MULTILINE)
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
    """Replace each line that takes a set (see the module's description) by what it says, over the
    IRIs given for that set.

    >>> q = "SELECT ?a WHERE {\\n  # VALUES ?a $scope\\n  ?a <urn:p> ?b .\\n  # ?b IN $scope\\n}"
    >>> print(with_values(q, {"scope": [URIRef("urn:x"), URIRef("urn:y")]}))
    SELECT ?a WHERE {
      VALUES ?a { <urn:x> <urn:y> }
      ?a <urn:p> ?b .
      FILTER (?b IN (<urn:x>, <urn:y>))
    }
    >>> print(with_values(q, {}))
    SELECT ?a WHERE {
    <BLANKLINE>
      ?a <urn:p> ?b .
    <BLANKLINE>
    }
    """
    def fill(m: re.Match[str]) -> str:
        var = m.group(1) or m.group(4)
        how = "VALUES" if m.group(3) else " ".join(m.group(2).upper().split())
        given = values.get(m.group(5))
        if given is None:
            return ""  # no set: no filter, no scope
        terms = [render_iri(t) for t in given]
        if not terms:  # Oxigraph 0.5 takes "NOT IN ()" for false, the spec for true; rdflib fails on "VALUES ?x { }"
            return "" if how == "NOT IN" else "FILTER (false)"
        if how == "VALUES":
            return f"VALUES ?{var} {{ {' '.join(terms)} }}"
        return f"FILTER (?{var} {how} ({', '.join(terms)}))"

    return SET_MARK.sub(fill, text)
