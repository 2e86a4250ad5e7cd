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
from collections.abc import Sequence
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


def read(graph: Graph, value: Node) -> np.ndarray | None:
    """The covariance ``graph`` gives ``value`` (its six components, or its ``agk:sigma``), if any."""
    parts = [term for p, _, _ in COMPONENTS if (term := graph.value(value, p)) is not None]
    if len(parts) == len(COMPONENTS):
        m = np.zeros((3, 3))
        for (_, i, j), lit in zip(COMPONENTS, parts, strict=True):
            m[i, j] = m[j, i] = _number(lit, f"the covariance of {value}")
        return m
    sigma = graph.value(value, AGK.sigma)
    if sigma is not None:
        return isotropic(_number(sigma, f"the sigma of {value}"))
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
