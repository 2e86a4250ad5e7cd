"""RDF terms between rdflib, which the world model's API speaks, and pyoxigraph, which stores them."""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import pyoxigraph as ox
from rdflib import XSD, BNode, Literal, URIRef
from rdflib.term import Node

from ..errors import AgrikbError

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


def from_oxigraph(term: object) -> Node:
    """A pyoxigraph term as an rdflib term."""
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


def to_oxigraph(term: Node) -> ox.NamedNode | ox.BlankNode | ox.Literal:
    """An rdflib term as a pyoxigraph term."""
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
    """One rdflib triple in a named graph, as a pyoxigraph quad."""
    s, p, o = triple
    return ox.Quad(to_oxigraph(s), to_oxigraph(p), to_oxigraph(o), graph)  # type: ignore[arg-type]


def triple(q: ox.Quad) -> Triple:
    """A pyoxigraph quad's triple, in rdflib terms."""
    return from_oxigraph(q.subject), from_oxigraph(q.predicate), from_oxigraph(q.object)
