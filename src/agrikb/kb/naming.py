"""How a world model names what it creates: objects, relations, their values and executions.

One place for every minted IRI, so that the world model and both world-file loaders name the same
thing the same way (a world loaded in bulk equals the world loaded statement by statement).

>>> object_iri("truss 1")
rdflib.term.URIRef('https://w3id.org/agrikb/id/truss%201')
>>> name_from_iri(object_iri("truss 1"))
'truss 1'
>>> str(relation_iri(RelationKind.TOPOGRAPHIC, "robot", "truss 1"))
'https://w3id.org/agrikb/id/relation/topographic/robot/truss%201'
>>> free_value_iri("urn:r", 1, "robot-2", taken=lambda iri: iri.endswith("/1@robot-2"))
(2, 'urn:r/value/2@robot-2')
"""

from __future__ import annotations

from collections.abc import Callable
from urllib.parse import quote, unquote

from rdflib import URIRef

from ..errors import IntegrityError
from .namespace import ID
from .relations import RelationKind


def object_iri(name: str) -> URIRef:
    """The IRI a world model gives an object it creates by name."""
    try:
        return ID[quote(name, safe="")]
    except UnicodeEncodeError:
        raise IntegrityError(f"object name {name!r}: not valid Unicode text") from None


def name_from_iri(iri: str) -> str:
    """A readable default name for an object IRI that carries no ``agk:name``."""
    text = str(iri)
    if text.startswith(str(ID)):
        return unquote(text[len(str(ID)):])
    for sep in ("#", "/", ":"):
        if sep in text.rstrip(sep):
            return unquote(text.rstrip(sep).rsplit(sep, 1)[1])
    return text


def relation_iri(kind: RelationKind, source: str, target: str) -> URIRef:
    """The IRI of the relation of ``kind`` that a world model creates from ``source`` to ``target``
    (object names)."""
    return ID[f"relation/{kind.value}/{quote(source, safe='')}/{quote(target, safe='')}"]


def quality_iri(name: str, prop: str) -> URIRef:
    """The IRI of the quality ``prop`` (a property's IRI) of the object ``name``: what its values
    are values of.

    >>> str(quality_iri("truss 1", "https://example.org/q#ripeness"))
    'https://w3id.org/agrikb/id/quality/truss%201/https%3A%2F%2Fexample.org%2Fq%23ripeness'
    """
    return ID[f"quality/{quote(name, safe='')}/{quote(prop, safe='')}"]


def value_iri(relation: str, revision: int, writer: str | None = None) -> str:
    """The IRI of a relation's value of ``revision``, as ``writer`` (one of several robots on a
    shared store, or None) mints it."""
    suffix = f"@{quote(writer, safe='')}" if writer else ""
    return f"{relation}/value/{revision}{suffix}"


def free_value_iri(relation: str, revision: int, writer: str | None, taken: Callable[[str], bool]) -> tuple[int, str]:
    """The first revision from ``revision`` on whose value IRI is not ``taken``, and that IRI."""
    iri = value_iri(relation, revision, writer)
    while taken(iri):
        revision += 1
        iri = value_iri(relation, revision, writer)
    return revision, iri


def next_unused(used: Callable[[int], bool]) -> int:
    """The first ``n`` of 1, 2, ... that is not ``used``, for numbers given out in order (each used
    one's predecessors are used): found by doubling, then halving, so a few lookups however many
    were given out before.

    >>> next_unused(lambda n: n <= 5), next_unused(lambda n: False)
    (6, 1)
    """
    low, high = 0, 1  # used(low) (or low is 0); the search ends at the first unused after it
    while used(high):
        low, high = high, high * 2
    while high - low > 1:
        mid = (low + high) // 2
        low, high = (mid, high) if used(mid) else (low, mid)
    return high


def execution_iri(robot: str, n: int) -> URIRef:
    """The IRI of the ``n``-th skill execution of ``robot`` (an object name)."""
    return ID[f"execution/{quote(robot, safe='')}/{n}"]
