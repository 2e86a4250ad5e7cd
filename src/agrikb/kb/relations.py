"""Reified relations as the API sees them, and the checks on their vectors."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from rdflib import XSD, Literal, URIRef

from ..errors import IntegrityError, UnknownTermError
from . import uncertainty
from .namespace import AGK
from .provenance import OriginKind
from .terms import Triple


class RelationKind(StrEnum):
    """The three kinds of relation between two objects."""

    #: Where the target is from the source: a 3-vector in metres, readable both ways.
    TOPOGRAPHIC = "topographic"
    #: A physical model between the two (a force balance, a maximum pressure): one way only.
    PHYSICAL = "physical"
    #: That the two are connected (``agk:connects``, or botanically ``agk:attachedTo``).
    TOPOLOGICAL = "topological"


KINDS = {
    RelationKind.TOPOGRAPHIC: AGK.TopographicRelation,
    RelationKind.PHYSICAL: AGK.PhysicalRelation,
    RelationKind.TOPOLOGICAL: AGK.TopologicalRelation,
}
KIND_NAME = {v: k for k, v in KINDS.items()}


def relation_kind(kind: str) -> RelationKind:
    """``kind`` (``topographic``, ``physical``, ``topological``) as a :class:`RelationKind`, or
    :class:`~agrikb.errors.UnknownTermError`."""
    try:
        return RelationKind(kind)
    except ValueError:
        raise UnknownTermError(f"unknown relation kind {kind!r}; expected one of "
                               f"{', '.join(RelationKind)}") from None


def kind_class(kind: str) -> URIRef:
    """The class of a relation kind (``topographic``, ``physical``, ``topological``)."""
    return KINDS[relation_kind(kind)]


def as_vector(value: object, what: str = "vector") -> np.ndarray:
    """``value`` as a 3-vector of finite floats, or an :class:`IntegrityError` naming ``what``."""
    if isinstance(value, str | bytes):
        raise IntegrityError(f"{what}: expected three numbers, got the text {value!r}")
    if not isinstance(value, Iterable):
        raise IntegrityError(f"{what}: expected three numbers, got {value!r}")
    try:
        items = list(value)
    except TypeError:  # an iterable that cannot be iterated: a 0-d array
        raise IntegrityError(f"{what}: expected three numbers, got {value!r}") from None
    if len(items) != 3:
        raise IntegrityError(f"{what}: expected three numbers, got {len(items)}: {items!r}")
    out = []
    for c in items:
        if isinstance(c, bool):
            raise IntegrityError(f"{what}: expected numbers, got {c!r}")
        try:
            f = float(c)
        except (TypeError, ValueError):
            raise IntegrityError(f"{what}: {c!r} is not a number") from None
        except OverflowError:
            raise IntegrityError(f"{what}: {c!r} is too large for a vector component") from None
        if not math.isfinite(f):
            raise IntegrityError(f"{what}: {c!r} is not a finite number")
        out.append(f)
    return np.array(out, dtype=float)


@dataclass(frozen=True, eq=False)
class Relation:
    """One reified relation, oriented as it was asked for (``source`` to ``target``).

    ``stored_reversed`` says that the graph holds it the other way; a topographic vector read
    backwards is negated, a physical relation cannot be read backwards at all.
    """

    iri: URIRef
    kind: RelationKind
    source: str
    target: str
    vector: np.ndarray | None = None
    model: URIRef | None = None
    origin: OriginKind | None = None
    value: URIRef | None = None
    stored_reversed: bool = False
    #: A topographic value's covariance in world axes (m^2): its own, or its origin's prior
    #: (see :mod:`agrikb.kb.uncertainty`); the same read either way.
    covariance: np.ndarray | None = None

    def describe(self) -> str:
        """One line for a person: ``robot -> truss [3.0, 3.0, 3.5] (derived)``."""
        text = f"{self.source} -> {self.target}"
        if self.vector is not None:
            text += " " + format_vector(self.vector)
        if self.model is not None:
            text += f" model {self.model}"
        if self.origin:
            text += f" ({self.origin})"
        return text


def format_vector(v: Sequence[float] | np.ndarray) -> str:
    """``[3.0, 3.0, 3.5]``, with -0.0 shown as 0.0 and float noise rounded away."""
    return "[" + ", ".join(repr(round(float(c), 9) + 0.0) for c in v) + "]"


def compose(chain: Sequence[Relation]) -> tuple[np.ndarray, np.ndarray]:
    """The vector and covariance of a chain of topographic relations (each oriented along the
    way): the sums of theirs, the values taken as independent; :class:`IntegrityError` for a hop
    without a vector."""
    total, covariance = np.zeros(3), np.zeros((3, 3))
    for r in chain:
        if r.vector is None or r.covariance is None:
            raise IntegrityError(f"topographic relation {r.source} -> {r.target} has no vector")
        total, covariance = total + r.vector, covariance + r.covariance
    return total, covariance


#: What a relation carries of its current value: its vector, length and sigma (see :func:`current_triples`).
CURRENT_TERMS = (AGK.x, AGK.y, AGK.z, AGK.distance, AGK.currentSigma)


def current_numbers(vector: Sequence[float] | np.ndarray, sigma: float) -> tuple[float, ...]:
    """The numbers of :data:`CURRENT_TERMS`, in its order, as :func:`current_triples` states them
    for ``vector`` and a value of ``sigma``: the components, the length and the sigma (both to 15
    significant digits)."""
    x, y, z = (float(c) for c in np.asarray(vector, dtype=float))
    return x, y, z, float(f"{math.hypot(x, y, z):.15g}"), float(f"{sigma:.15g}")  # inf past the largest double


def current_triples(relation: URIRef, vector: Sequence[float] | np.ndarray, covariance: np.ndarray) -> list[Triple]:
    """What a topographic relation states of its current value: the vector's components
    (``agk:x``, ``agk:y``, ``agk:z``), its length (``agk:distance``) and the value's sigma
    (``agk:currentSigma``, see :func:`~agrikb.kb.uncertainty.sigma_of`), all ``xsd:double``."""
    numbers = current_numbers(vector, uncertainty.sigma_of(covariance))
    return [(relation, p, Literal(n, datatype=XSD.double)) for p, n in zip(CURRENT_TERMS, numbers, strict=True)]
