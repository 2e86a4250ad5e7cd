"""The rules a world file must follow, each check with its message, once for both loaders.

The ordinary loader (:mod:`.loader`) reads a file with rdflib, the bulk loader (:mod:`.bulk`) with
Oxigraph; each hands its own kind of terms to these functions, with ``show`` saying how a term is
written in a message (its IRI for a named node, its lexical form for a literal), so that both
refuse the same file with the same line. Every message starts with the file's label.

>>> check_iri("plant.ttl", "urn:x:stem 1")
Traceback (most recent call last):
...
agrikb.errors.InputError: plant.ttl: malformed IRI <urn:x:stem 1> (spaces and <>"{}|^`\\ are not allowed)
>>> object_name("plant.ttl", "https://w3id.org/agrikb/id/stem", [], taken=lambda n: False)
'stem'
"""

from __future__ import annotations

import math
from collections.abc import Callable, Container, Hashable, Iterable, Sequence
from decimal import Decimal
from typing import Any, TypeVar

import numpy as np
from rdflib import OWL, RDF, RDFS, XSD, Literal, URIRef
from rdflib.namespace import PROV, SH, SKOS
from rdflib.term import Node

from ...errors import InputError, IntegrityError, UnknownTermError
from .. import uncertainty
from ..namespace import AGK
from ..naming import name_from_iri
from ..rendering import plain_iri
from ..topology import part_cycle

T = TypeVar("T", bound=Hashable)

#: Vocabularies whose classes a world file may use without defining them.
FOREIGN_OK = (str(RDF), str(RDFS), str(OWL), str(SH), str(PROV), str(SKOS), str(XSD))
AGK_NS = str(AGK)


def local(iri: str) -> str:
    """The local name of an agrikb term (``source`` for ``agk:source``)."""
    return iri[len(AGK_NS):] if iri.startswith(AGK_NS) else iri


def check_iri(label: str, iri: str) -> None:
    """An IRI of the file (a term, or a literal's datatype) must hold no character an IRI may not."""
    if not plain_iri(URIRef(iri)):
        raise InputError(f"{label}: malformed IRI <{iri}> (spaces and <>\"{{}}|^`\\ are not allowed)")


def check_term(label: str, iri: str, term: T, known: Container[T]) -> None:
    """A term of the agrikb vocabulary must be one the ontology defines (or the file itself does)."""
    if iri.startswith(AGK_NS) and term not in known:
        raise UnknownTermError(f"{label}: unknown term agk:{local(iri)}")


def check_class(label: str, subject: str, cls: str, defined: bool) -> None:
    """A class an object is typed with must be defined (by the ontology, the world or the file) or
    belong to a vocabulary agrikb builds on."""
    if not defined and not cls.startswith(FOREIGN_OK):
        raise UnknownTermError(f"{label}: {subject} has unknown class {cls}; define it with rdfs:subClassOf "
                               "an agrikb class")


def check_object_node(label: str, is_literal: bool) -> None:
    """An object of the world is a resource, never a literal."""
    if is_literal:
        raise IntegrityError(f"{label}: a literal cannot be an object")


def object_name(label: str, subject: str, given: Sequence[str], taken: Callable[[str], bool]) -> str:
    """The name of a new object: the one the file gives (at most one), or one made of its IRI; never
    empty, padded, or already ``taken`` (by the world or an earlier object of the file)."""
    if len(given) > 1:
        raise IntegrityError(f"{label}: {subject} has {len(given)} names")
    name = given[0] if given else name_from_iri(subject)
    if not name or name != name.strip():
        raise IntegrityError(f"{label}: {subject} has an empty or padded name {name!r}")
    if taken(name):
        raise IntegrityError(f"{label}: two objects are called {name!r}")
    return name


def check_rename(label: str, subject: str, existing: str, given: Iterable[str]) -> None:
    """An object the world has keeps its name."""
    renamed = [n for n in given if n != existing]
    if renamed:
        raise IntegrityError(f"{label}: {subject} is called {existing!r} already; cannot rename it {renamed[0]!r}")


def relation_end(label: str, rel: str, prop: str, found: Sequence[T], objects: Container[T],
                 show: Callable[[T], str] = str) -> T:
    """A relation's ``agk:source`` or ``agk:target`` (``prop``): exactly one, a known object."""
    name = local(prop)
    if len(found) != 1:
        raise IntegrityError(f"{label}: relation {rel} needs exactly one agk:{name}, found {len(found)}")
    if found[0] not in objects:
        raise UnknownTermError(f"{label}: relation {rel}: agk:{name} {show(found[0])} is not a known object")
    return found[0]


def check_ends_differ(label: str, rel: str, source: T, target: T, show: Callable[[T], str] = str) -> None:
    """A relation joins two different objects."""
    if source == target:
        raise IntegrityError(f"{label}: relation {rel} joins {show(source)} to itself")


def check_one_per_pair(label: str, seen: dict[tuple[Any, frozenset[T]], Any], kind: str, rel: Any, source: T,
                       target: T, in_world: bool, show: Callable[[Any], str] = str) -> None:
    """One relation of a kind between two objects, in either direction: its history is revisions of
    it. ``seen`` collects the file's relations; ``in_world`` says the world has another already."""
    key = (kind, frozenset((source, target)))
    if seen.setdefault(key, rel) != rel or in_world:
        raise IntegrityError(f"{label}: {show(rel)} is a second {local(kind)} between {show(source)} and "
                             f"{show(target)}; one relation per pair of objects, with its history as revisions")


def number(label: str, rel: str, prop: str, found: Sequence[T], as_rdflib: Callable[[T], Node],
           fast: Callable[[T], float | None] = lambda v: None) -> float:
    """A vector component (``prop``: ``agk:x``, ``agk:y`` or ``agk:z``): exactly one finite number.
    ``fast`` may read a plain lexical form without converting it; ``as_rdflib`` reads it as rdflib
    does (``01`` is 1, a decimal is exact) and renders it in a message."""
    what, name = f"{label}: relation {rel}", local(prop)
    if len(found) != 1:
        raise IntegrityError(f"{what}: expected exactly one agk:{name}, found {len(found)}")
    f = fast(found[0])
    if f is None:
        term = as_rdflib(found[0])
        value = term.toPython() if isinstance(term, Literal) else None
        if not isinstance(value, int | float | Decimal) or isinstance(value, bool):
            raise IntegrityError(f"{what}: agk:{name} must be a number, got {term.n3()}")
        f = float(value)
    if not math.isfinite(f):
        raise IntegrityError(f"{what}: agk:{name} must be finite, got {as_rdflib(found[0])}")
    return f


#: What a world file may give a topographic relation's value: one standard deviation, or the six
#: components of its covariance (see :mod:`agrikb.kb.uncertainty`).
COVARIANCE_TERMS = (AGK.sigma, *(p for p, _, _ in uncertainty.COMPONENTS))


def covariance(label: str, rel: str, found: dict[URIRef, list[Node]]) -> np.ndarray | None:
    """The covariance a relation of a world file gives its value (``found``: the values of each of
    :data:`COVARIANCE_TERMS` on it): None, an ``agk:sigma``, or all six components, each one finite
    number, together a symmetric positive semi-definite matrix."""
    given = {p: v for p, v in found.items() if v}
    if not given:
        return None
    what = f"{label}: relation {rel}"
    if AGK.sigma in given and len(given) > 1:
        raise IntegrityError(f"{what}: give either agk:sigma or the six covariance components, not both")
    if AGK.sigma not in given and len(given) < len(uncertainty.COMPONENTS):
        missing = [f"agk:{local(str(p))}" for p, _, _ in uncertainty.COMPONENTS if p not in given]
        raise IntegrityError(f"{what}: a covariance needs all six components; missing {', '.join(missing)}")
    numbers = {p: number(label, rel, str(p), v, lambda t: t) for p, v in given.items()}
    if AGK.sigma in numbers:
        return uncertainty.as_covariance(numbers[AGK.sigma], f"{what}: agk:sigma")
    m = np.zeros((3, 3))
    for p, i, j in uncertainty.COMPONENTS:
        m[i, j] = m[j, i] = numbers[p]
    return uncertainty.as_covariance(m, f"{what}: its covariance")


def check_model(label: str, rel: str, models: int) -> None:
    """A physical relation names exactly one physical model."""
    if models != 1:
        raise IntegrityError(f"{label}: physical relation {rel} needs exactly one agk:model")


def check_connection(label: str, a: T, prop: str, b: T, objects: Container[T], show: Callable[[T], str] = str) -> None:
    """A connection (``agk:connects``, ``agk:attachedTo``) joins two different known objects."""
    for end in (a, b):
        if end not in objects:
            raise UnknownTermError(f"{label}: {show(a)} {local(prop)} {show(b)}: {show(end)} is not a known object")
    if a == b:
        raise IntegrityError(f"{label}: {show(a)} is connected to itself")


def check_part_cycles(label: str, edges: dict[T, set[T]], show: Callable[[T], str] = str) -> None:
    """No part-whole cycle (``edges``: part to wholes, the file's and the world's above them): the message names
    the cycle's first node by ``show``, whatever the order the statements were read in."""
    node = part_cycle(edges, key=show)
    if node is not None:
        raise IntegrityError(f"{label}: part-whole cycle through {show(node)}")
