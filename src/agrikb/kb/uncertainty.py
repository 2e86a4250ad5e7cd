"""How sure a topographic value is: its covariance in world axes (m^2), and where it comes from.

A value entity carries a 3x3 covariance as six ``xsd:double`` components (``agk:covXX``,
``agk:covXY``, ``agk:covXZ``, ``agk:covYY``, ``agk:covYZ``, ``agk:covZZ``), or one isotropic
standard deviation (``agk:sigma``, metres) where that is all that is known. A value that carries
neither has the prior uncertainty its origin class declares in the ontology (``agk:priorSigma`` on
``agk:NominalValue``, ``agk:MeasuredValue``, ``agk:DerivedValue``): never zero, and never silently
(:func:`prior_sigma` names the class it came from).

The rules the world model applies:

- a measured value's covariance is its skill's noise model at the measured range
  (:class:`NoiseModel`, ``agk:noise`` on the skill or on the class of the sensor it uses);
- composing values along a path sums their covariances: the values are taken as independent (the
  world model does not track their correlations, so a path that uses one value twice is counted
  twice, which errs on the side of caution);
- a relation read backwards has the same covariance (negating a vector leaves it unchanged);
- a move adds the motion's own noise (``agk:motionNoise`` on the skill, at the distance moved) to
  every relation it shifts.

>>> cov = isotropic(0.01)
>>> round(sigma_of(cov + isotropic(0.02)), 6)
0.022361
>>> NoiseModel(constant=0.002, per_square_metre=0.004).sigma(2.0)
0.018
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from rdflib import XSD, Graph, Literal, URIRef
from rdflib.term import Node

from ..errors import IntegrityError
from .namespace import AGK
from .terms import Triple

#: The six stored components of a covariance and their places in the matrix.
COMPONENTS = ((AGK.covXX, 0, 0), (AGK.covXY, 0, 1), (AGK.covXZ, 0, 2), (AGK.covYY, 1, 1), (AGK.covYZ, 1, 2),
              (AGK.covZZ, 2, 2))


def isotropic(sigma: float) -> np.ndarray:
    """The covariance of an isotropic standard deviation ``sigma`` (metres)."""
    return np.eye(3) * float(sigma) ** 2


def sigma_of(covariance: np.ndarray) -> float:
    """One number for a covariance: the isotropic standard deviation with the same total variance
    (sqrt of the trace over 3), in metres."""
    return math.sqrt(max(float(np.trace(covariance)), 0.0) / 3.0)


def uncertainty(covariance: np.ndarray) -> float:
    """The total variance (the trace, m^2): what paths are compared by, since it adds up along one."""
    return float(np.trace(covariance))


def as_covariance(value: object, what: str = "covariance") -> np.ndarray:
    """``value`` as a covariance: a 3x3 symmetric positive semi-definite matrix of finite numbers
    (m^2), or one non-negative standard deviation (metres); otherwise :class:`IntegrityError`
    naming ``what``."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        if not (math.isfinite(value) and value >= 0):
            raise IntegrityError(f"{what}: a standard deviation must be a finite number of 0 or more, got {value!r}")
        return isotropic(value)
    try:
        m = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise IntegrityError(f"{what}: expected a 3x3 matrix or a standard deviation, got {value!r}") from None
    if m.shape != (3, 3):
        raise IntegrityError(f"{what}: expected a 3x3 matrix, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise IntegrityError(f"{what}: every component must be a finite number")
    scale = max(1.0, float(np.max(np.abs(m))))
    if not np.allclose(m, m.T, rtol=0, atol=1e-12 * scale):
        raise IntegrityError(f"{what}: a covariance must be symmetric")
    if float(np.min(np.linalg.eigvalsh(m))) < -1e-12 * scale:
        raise IntegrityError(f"{what}: a covariance must be positive semi-definite (no negative variance)")
    return (m + m.T) / 2


def triples(value: URIRef, covariance: np.ndarray) -> list[Triple]:
    """The statements that give ``value`` its covariance, each component to 15 significant digits
    (what a saved world's ``xsd:double`` keeps: a sum's last-bit noise would not read back)."""
    return [(value, p, Literal(float(f"{float(covariance[i, j]):.15g}"), datatype=XSD.double))
            for p, i, j in COMPONENTS]


def as_stored(covariance: np.ndarray) -> np.ndarray:
    """``covariance`` as :func:`read` gives it back once :func:`triples` has written it."""
    m = np.zeros((3, 3))
    for _, i, j in COMPONENTS:
        m[i, j] = m[j, i] = float(f"{float(covariance[i, j]):.15g}")
    return m


def read(graph: Graph, value: Node) -> np.ndarray | None:
    """The covariance ``graph`` gives ``value`` (its six components, or its ``agk:sigma``), if any."""
    return from_properties({p: list(graph.objects(value, p)) for p in (*(c for c, _, _ in COMPONENTS), AGK.sigma)},
                           value)


def from_properties(said: Mapping[Node, Sequence[Node]], value: Node) -> np.ndarray | None:
    """:func:`read` from what was read of ``value`` already (each predicate with its objects)."""
    parts = [found[0] for p, _, _ in COMPONENTS if (found := said.get(p))]
    if len(parts) == len(COMPONENTS):
        m = np.zeros((3, 3))
        for (_, i, j), lit in zip(COMPONENTS, parts, strict=True):
            m[i, j] = m[j, i] = _number(lit, f"the covariance of {value}")
        return m
    sigma = said.get(AGK.sigma)
    if sigma:
        return isotropic(_number(sigma[0], f"the sigma of {value}"))
    return None


def _number(term: Node, what: str) -> float:
    if isinstance(term, Literal):
        try:
            n = float(term)
        except (TypeError, ValueError):
            pass
        else:
            if math.isfinite(n):
                return n
    raise IntegrityError(f"{what} must be a finite number, got {term!r}")


def prior_sigma(ontology: Graph, origin_class: URIRef) -> float:
    """The standard deviation (metres) a value of ``origin_class`` has when it carries none: the
    class's ``agk:priorSigma``, or :class:`IntegrityError` if the ontology gives it none (or zero)."""
    found = ontology.value(origin_class, AGK.priorSigma)
    if found is None:
        raise IntegrityError(f"{origin_class} declares no agk:priorSigma; a value of it needs a covariance")
    n = _number(found, f"the agk:priorSigma of {origin_class}")
    if n <= 0:
        raise IntegrityError(f"the agk:priorSigma of {origin_class} must be more than 0, got {n!r}")
    return n


@dataclass(frozen=True)
class NoiseModel:
    """A standard deviation that grows with a distance ``r`` (metres): ``constant + per_metre * r +
    per_square_metre * r**2``. A camera's grows with the square of the range, an RFID reader's is
    constant, a motion's grows with the distance moved."""

    constant: float = 0.0
    per_metre: float = 0.0
    per_square_metre: float = 0.0

    def __post_init__(self) -> None:
        for name in ("constant", "per_metre", "per_square_metre"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise IntegrityError(f"noise model: {name} must be a finite number of 0 or more, got {v!r}")

    def sigma(self, distance: float) -> float:
        """The standard deviation at ``distance`` (metres)."""
        r = abs(float(distance))
        return round(self.constant + self.per_metre * r + self.per_square_metre * r * r, 15)

    def covariance(self, vector: Sequence[float] | np.ndarray) -> np.ndarray:
        """The isotropic covariance of a measurement (or motion) of ``vector``."""
        return isotropic(self.sigma(float(np.linalg.norm(np.asarray(vector, dtype=float)))))


#: The properties of a noise model node and the field each sets.
NOISE_TERMS = ((AGK.sigmaConstant, "constant"), (AGK.sigmaPerMetre, "per_metre"),
               (AGK.sigmaPerSquareMetre, "per_square_metre"))


def noise_model(graph: Graph, node: Node, what: str) -> NoiseModel:
    """The noise model described at ``node`` of ``graph``; :class:`IntegrityError` naming ``what``
    for a term that is not a finite number of 0 or more."""
    values: dict[str, float] = {}
    for p, name in NOISE_TERMS:
        term = graph.value(node, p)
        if term is not None:
            values[name] = _number(term, f"{what}: {p.n3(graph.namespace_manager)}")
    if not values:
        raise IntegrityError(f"{what}: a noise model needs agk:sigmaConstant, agk:sigmaPerMetre or "
                             "agk:sigmaPerSquareMetre")
    try:
        return NoiseModel(**values)
    except IntegrityError as e:
        raise IntegrityError(f"{what}: {e}") from None


def mahalanobis2(a: np.ndarray, a_cov: np.ndarray, b: np.ndarray, b_cov: np.ndarray) -> float:
    """The squared Mahalanobis distance between two independent estimates of one vector: the
    difference weighed by the sum of their covariances; infinite when the difference lies where
    both are certain (a direction of zero variance).

    >>> round(mahalanobis2(np.zeros(3), isotropic(0.1), np.array([0.3, 0, 0]), isotropic(0.0)), 9)
    9.0
    """
    d = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
    s = np.asarray(a_cov, dtype=float) + np.asarray(b_cov, dtype=float)
    inv = np.linalg.pinv(s, hermitian=True)
    if not np.allclose(s @ inv @ d, d, atol=1e-12):
        return math.inf
    return max(float(d @ inv @ d), 0.0)


def fuse(estimates: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """The fused estimate of independent estimates ``(vector, covariance)`` of one vector, in the
    information form: informations (inverse covariances) add, and so do the informations times the
    vectors. The result does not depend on the order of the estimates, and its covariance is never
    larger than any input's. An estimate with a singular covariance (exact in some direction) is
    fused by the equivalent covariance form, which needs no inverse of it.

    >>> v, c = fuse([(np.zeros(3), isotropic(0.02)), (np.array([0.1, 0, 0]), isotropic(0.02))])
    >>> [round(float(x), 6) for x in v], round(sigma_of(c), 6)
    ([0.05, 0.0, 0.0], 0.014142)
    """
    if not estimates:
        raise ValueError("fuse needs at least one estimate")
    vecs = [np.asarray(v, dtype=float) for v, _ in estimates]
    covs = [np.asarray(c, dtype=float) for _, c in estimates]
    if all(np.linalg.cond(c) < 1e12 for c in covs):
        info = sum((np.linalg.inv(c) for c in covs), np.zeros((3, 3)))
        weighted = sum((np.linalg.solve(c, v) for v, c in zip(vecs, covs, strict=True)), np.zeros(3))
        cov = np.linalg.inv(info)
        vec = cov @ weighted
    else:
        vec, cov = vecs[0], covs[0]
        for v, c in zip(vecs[1:], covs[1:], strict=True):
            gain = cov @ np.linalg.pinv(cov + c, hermitian=True)
            vec, cov = vec + gain @ (v - vec), cov - gain @ cov
    return vec, (cov + cov.T) / 2


@dataclass(frozen=True)
class FusionPolicy:
    """How a new estimate meets the belief (data: ``agk:fusionGate`` on ``agk:RelationValue``,
    ``agk:trust`` on each origin class). ``gate``: the largest squared Mahalanobis distance at
    which the two are taken to see the same thing and fused; beyond it they conflict, and the value
    of the higher ``trust`` is kept (on equal trust, the newer)."""

    gate: float
    trust: dict[URIRef, int]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.gate) and self.gate > 0):
            raise IntegrityError(f"agk:fusionGate must be a finite number more than 0, got {self.gate!r}")

    def keeps_new(self, old_class: URIRef, new_class: URIRef) -> bool:
        """Whether a conflicting new value of ``new_class`` wins over the belief of ``old_class``."""
        return self.trust.get(new_class, 0) >= self.trust.get(old_class, 0)


def fusion_policy(graphs: Sequence[Graph]) -> FusionPolicy:
    """The fusion policy the first of ``graphs`` (a world's asserted facts, then its ontology) that
    declares each term gives; :class:`IntegrityError` naming the term when one is missing or odd."""
    def first(s: Node, p: URIRef) -> Node | None:
        return next((v for g in graphs if (v := g.value(s, p)) is not None), None)

    gate = first(AGK.RelationValue, AGK.fusionGate)
    if gate is None:
        raise IntegrityError("agk:RelationValue declares no agk:fusionGate (the squared Mahalanobis distance "
                             "within which a measurement is fused with the belief)")
    trust: dict[URIRef, int] = {}
    for cls in (AGK.NominalValue, AGK.MeasuredValue, AGK.DerivedValue):
        found = first(cls, AGK.trust)
        if found is None:
            raise IntegrityError(f"{cls} declares no agk:trust (its place in the order of trusted origins)")
        n = _number(found, f"the agk:trust of {cls}")
        if n != int(n):
            raise IntegrityError(f"the agk:trust of {cls} must be a whole number, got {n!r}")
        trust[cls] = int(n)
    return FusionPolicy(_number(gate, "agk:fusionGate"), trust)


def drift_rates(graphs: Sequence[Graph]) -> dict[URIRef, float]:
    """The classes whose objects move or grow by themselves and how fast (``agk:driftRate``: the
    standard deviation, metres, a position of one gains per hour since it was obtained)."""
    out: dict[URIRef, float] = {}
    for g in reversed(graphs):  # the first graph has the last word
        for cls, rate in g.subject_objects(AGK.driftRate):
            n = _number(rate, f"the agk:driftRate of {cls}")
            if n < 0:
                raise IntegrityError(f"the agk:driftRate of {cls} must be 0 or more (metres per hour), got {n!r}")
            if isinstance(cls, URIRef):
                out[cls] = n
    return out


def aged(covariance: np.ndarray, hours: float, rate: float) -> np.ndarray:
    """``covariance`` after ``hours`` of drift at ``rate`` (metres per hour): the drift's standard
    deviation grows linearly with time, in no known direction, so it adds an isotropic variance."""
    if hours <= 0 or rate <= 0:
        return covariance
    return covariance + isotropic(rate * hours)
