"""RDF terms between rdflib, which the world model's API speaks, and pyoxigraph, which stores them."""

from __future__ import annotations

import datetime as _dt
from collections.abc import Iterable
from functools import lru_cache
from typing import Any, overload

import pyoxigraph as ox
from rdflib import XSD, BNode, Literal, URIRef
from rdflib.term import Identifier, Node

from ..errors import AgrikbError, IntegrityError

#: An RDF statement in rdflib terms, as the world model's API speaks them.
Triple = tuple[Node, Node, Node]
#: An RDF statement in pyoxigraph terms, as the bulk paths (loading, reasoning) handle them.
OxTriple = tuple[Any, Any, Any]
#: A triple pattern: None matches any term.
Pattern = tuple[Node | None, Node | None, Node | None]
_STRING = str(XSD.string)


def literal(value: str, datatype: str | None) -> Literal:
    """A literal from its lexical form and datatype IRI, a simple literal plain (as agrikb writes it)."""
    # RDF 1.1 has no plain literals: a simple literal is an xsd:string. rdflib keeps them apart,
    # and agrikb writes plain ones, so xsd:string comes back plain.
    if datatype is None or datatype == _STRING:
        return Literal(value)
    return Literal(value, datatype=URIRef(datatype))


_DOUBLES = frozenset(str(XSD[t]) for t in ("double", "float"))
_DATETIME, _BOOLEAN = str(XSD.dateTime), str(XSD.boolean)


def written_form(term: Identifier, datatype: str | None = None) -> Identifier:
    """``term`` in the lexical form agrikb writes its values in, or ``term`` itself.

    A server may give a value back in another lexical form than the one written, or with the
    datatype its result format implies rather than the stored one (Virtuoso answers ``Z`` for
    ``+00:00``, ``1`` for ``true``, and a double in Turtle as a decimal when it has no exponent).
    With ``datatype``, the stored datatype IRI, the literal is read as of that datatype; then a
    double or float is written as Python's shortest ``repr``, a date-time with a numeric offset as
    ``datetime.isoformat`` writes it, a boolean as ``true`` or ``false``. A form that does not parse
    is kept as it came.

    >>> written_form(Literal("2026-01-01T08:00:02Z", datatype=XSD.dateTime))
    rdflib.term.Literal('2026-01-01T08:00:02+00:00', datatype=rdflib.term.URIRef('http://www.w3.org/2001/XMLSchema#dateTime'))
    >>> written_form(Literal("0.000144944560869977103"), str(XSD.double))
    rdflib.term.Literal('0.0001449445608699771', datatype=rdflib.term.URIRef('http://www.w3.org/2001/XMLSchema#double'))
    """
    if not isinstance(term, Literal) or term.language:
        return term
    kind = datatype or (str(term.datatype) if term.datatype is not None else None)
    if kind is None or kind == _STRING:
        return term if datatype is None or term.datatype is None else Literal(str(term))
    text = str(term)
    try:
        if kind in _DOUBLES:
            text = repr(float(text))
        elif kind == _DATETIME:
            text = _dt.datetime.fromisoformat(text).isoformat()
        elif kind == _BOOLEAN:
            text = {"1": "true", "0": "false"}.get(text, text)
    except ValueError:
        pass
    if text == str(term) and term.datatype is not None and str(term.datatype) == kind:
        return term
    return literal(text, kind)


def from_oxigraph(term: object) -> Identifier:
    """A pyoxigraph term as an rdflib term (an IRI, a blank node or a literal)."""
    if isinstance(term, ox.NamedNode):
        return _uri(term.value)
    if isinstance(term, ox.BlankNode):
        return BNode(term.value)
    if isinstance(term, ox.Literal):
        if term.language:
            return Literal(term.value, lang=term.language)
        return literal(term.value, term.datatype.value)
    raise AgrikbError(f"unsupported term {term!r}")


@lru_cache(maxsize=65536)
def _uri(value: str) -> URIRef:
    return URIRef(value)


@lru_cache(maxsize=65536)
def _named(value: str) -> ox.NamedNode:
    return ox.NamedNode(value)


@overload
def to_oxigraph(term: URIRef) -> ox.NamedNode: ...
@overload
def to_oxigraph(term: Node) -> ox.NamedNode | ox.BlankNode | ox.Literal: ...


def to_oxigraph(term: Node) -> ox.NamedNode | ox.BlankNode | ox.Literal:
    """An rdflib term as a pyoxigraph term (an IRI as a named node)."""
    if isinstance(term, URIRef):
        return _named(str(term))
    if isinstance(term, BNode):
        return ox.BlankNode(str(term))
    if isinstance(term, Literal):
        if term.language:
            return ox.Literal(str(term), language=term.language)
        if term.datatype is None:
            return ox.Literal(str(term))
        return ox.Literal(str(term), datatype=_named(str(term.datatype)))
    raise AgrikbError(f"unsupported term {term!r}")


def quad(triple: Triple, graph: ox.NamedNode) -> ox.Quad:
    """One rdflib triple in a named graph, as a pyoxigraph quad; :class:`TypeError` (as pyoxigraph
    raises it) for a triple no store can hold: a literal subject, a predicate that is no IRI."""
    s, p, o = triple
    subject, predicate = to_oxigraph(s), to_oxigraph(p)
    if isinstance(subject, ox.Literal) or not isinstance(predicate, ox.NamedNode):
        raise TypeError(f"no RDF statement has the subject {s!r} and the predicate {p!r}")
    return ox.Quad(subject, predicate, to_oxigraph(o), graph)


def triple(q: ox.Quad | OxTriple) -> Triple:
    """A pyoxigraph quad's triple, or a triple of pyoxigraph terms, in rdflib terms."""
    if isinstance(q, ox.Quad):
        return from_oxigraph(q.subject), from_oxigraph(q.predicate), from_oxigraph(q.object)
    return from_oxigraph(q[0]), from_oxigraph(q[1]), from_oxigraph(q[2])


# ----------------------------------------------------------------- rdflib's terms narrowed
# rdflib types what a graph or a query gives as a bare Node (and Graph.value as Node | None); what
# agrikb writes and reads names its resources by IRI. These say so, or raise naming the term.


def as_iri(term: Node | None, what: str) -> URIRef:
    """``term`` when it is an IRI; otherwise :class:`IntegrityError` saying that ``what`` must be one."""
    if isinstance(term, URIRef):
        return term
    raise IntegrityError(f"{what} must be an IRI, got {'nothing' if term is None else repr(term)}")


def optional_iri(term: Node | None, what: str) -> URIRef | None:
    """None for None, else :func:`as_iri`."""
    return None if term is None else as_iri(term, what)


def iris(terms: Iterable[Node], what: str) -> list[URIRef]:
    """Each of ``terms`` as an IRI (:func:`as_iri`), in their order."""
    return [as_iri(t, what) for t in terms]


def as_literal(term: Node | None, what: str) -> Literal:
    """``term`` when it is a literal; otherwise :class:`IntegrityError` saying that ``what`` must be one."""
    if isinstance(term, Literal):
        return term
    raise IntegrityError(f"{what} must be a literal, got {'nothing' if term is None else repr(term)}")


def sorted_terms(terms: Iterable[Node]) -> list[Identifier]:
    """``terms`` (IRIs, blank nodes, literals: what a graph holds) in rdflib's order of terms."""
    out: list[Identifier] = []
    for t in terms:
        if not isinstance(t, Identifier):
            raise AgrikbError(f"unsupported term {t!r}")
        out.append(t)
    return sorted(out)
