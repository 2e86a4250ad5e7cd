"""Association of anonymous detections with known objects: the multi-hypothesis problem.

A scan reports what it saw as :class:`Detection` records (a class, a vector from the robot and its
covariance), never a name. :func:`absorb_scan` takes all detections of one scan at once:

1. the candidates are the objects near the scan's target (at most ``agk:searchDepth`` hops from
   it) or, for a skill without a depth, near the target and what the robot has relations of its
   own with: reached over topographic relations, on only through what lies within
   ``agk:searchRadius`` of the robot, and kept only within the field of view's range (its cone is
   not checked), never a walk over the whole greenhouse; each gets a predicted robot-object
   vector (see :func:`candidates`);
2. detections and candidates of a compatible class are assigned jointly, by an optimal assignment
   (:func:`scipy.optimize.linear_sum_assignment`) on their squared Mahalanobis distances, within
   the fusion gate (:class:`~agrikb.kb.uncertainty.FusionPolicy`);
3. a detection with one candidate within the gate, that no other detection gates either, is that
   object: its measurement is observed (fused with the belief, see
   :meth:`~agrikb.kb.world.WorldModel.observe`); one with none becomes a new object (a generated
   name, its class, its measured relation, and where it is from the target, or from the organ an
   ``agk:infersAttachment`` hangs it from); an ambiguous one (two candidates within the gate, or
   two detections for one candidate) keeps weighted hypotheses (``agk:maxHypotheses`` at most, the
   likeliest) and commits none;
4. a detection associated now decides an earlier ambiguous detection that named the same object,
   if the two agree (within the gate, measured from the same target) and no other detection of
   this scan explains the earlier one as well: a ``agk:Resolution`` records which detection decided.

Every detection, hypothesis and resolution is a ``prov:Entity`` of the provenance graph, generated
by the scan's execution; SPARQL reaches them all.

>>> from agrikb.kb.uncertainty import isotropic
>>> d = [Detection(AGK.Truss, np.array([1.0, 0, 0]), isotropic(0.01))]
>>> c = [Candidate("a", frozenset({AGK.Truss}), np.array([1.02, 0, 0]), isotropic(0.01)),
...      Candidate("b", frozenset({AGK.Truss}), np.array([3.0, 0, 0]), isotropic(0.01))]
>>> [(x.kind.value, x.candidate) for x in assign(d, c, gate=11.345)]
[('associated', 0)]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import datetime
from enum import StrEnum

import numpy as np
from rdflib import RDF, XSD, Literal, URIRef
from rdflib.namespace import PROV
from scipy.optimize import linear_sum_assignment

from ..errors import IntegrityError
from . import uncertainty
from .namespace import AGK
from .naming import next_unused
from .provenance import Derived, Measured, invalidation_triples
from .relations import compose
from .terms import Triple, as_literal
from .topology import least_chains
from .world import ASSERTED, ONTOLOGY, PROVENANCE, Observation, WorldModel


@dataclass(frozen=True, eq=False)
class Detection:
    """One thing a scan saw: its class, where it was from the robot (world axes, metres) and the
    covariance of that (m^2). No name: association finds out what it is."""

    cls: URIRef
    vector: np.ndarray
    covariance: np.ndarray


@dataclass(frozen=True, eq=False)
class Candidate:
    """A known object a detection may be: its name, every class of it, and where the world model
    predicts it from the robot (vector and covariance)."""

    name: str
    classes: frozenset[URIRef]
    vector: np.ndarray
    covariance: np.ndarray


class Kind(StrEnum):
    """What association made of one detection."""

    ASSOCIATED = "associated"  #: a known object
    NEW = "new"  #: nothing known: a new object
    AMBIGUOUS = "ambiguous"  #: several possibilities: hypotheses, nothing committed


@dataclass(frozen=True)
class Decision:
    """Association's verdict on one detection: the candidate (by index) and its squared distance,
    or the hypotheses (candidate index, weight) of an ambiguous one."""

    kind: Kind
    candidate: int | None = None
    distance2: float | None = None
    hypotheses: tuple[tuple[int, float], ...] = ()


def distances(detections: Sequence[Detection], candidates: Sequence[Candidate]) -> np.ndarray:
    """The squared Mahalanobis distance of each detection (rows) to each candidate (columns);
    infinite where the candidate is of none of the detection's class."""
    out = np.full((len(detections), len(candidates)), math.inf)
    for i, d in enumerate(detections):
        for j, c in enumerate(candidates):
            if d.cls in c.classes:
                out[i, j] = uncertainty.mahalanobis2(c.vector, c.covariance, d.vector, d.covariance)
    return out


def _likelihood(d2: float, d: Detection, c: Candidate) -> float:
    det = float(np.linalg.det(2 * math.pi * (d.covariance + c.covariance)))
    return math.exp(-d2 / 2) / math.sqrt(det) if det > 0 else math.exp(-d2 / 2)


def assign(detections: Sequence[Detection], candidates: Sequence[Candidate], gate: float,
           max_hypotheses: int = 3, margin: float = 4.0) -> list[Decision]:
    """Associate ``detections`` jointly with ``candidates``.

    Each detection is either one candidate within ``gate`` (squared Mahalanobis distance) or a new
    object, which costs ``gate``; the optimal assignment (:func:`scipy.optimize.linear_sum_assignment`)
    minimises the total. Wherever pairing a detection with another candidate within its gate costs
    less than ``margin`` more in the best assignment that makes that pairing, the pairing is in
    doubt: that detection is :attr:`Kind.AMBIGUOUS` (another candidate would do almost as well), and
    so is the detection the best assignment gave the candidate (two detections for one candidate).
    An ambiguous detection keeps at most ``max_hypotheses`` weighted hypotheses (likelihoods,
    normalised) among the candidates in doubt. The verdicts do not depend on the order of the
    detections or of the candidates."""
    if max_hypotheses < 1:
        raise IntegrityError(f"agk:maxHypotheses must be 1 or more, got {max_hypotheses}")
    n, m = len(detections), len(candidates)
    if n == 0:
        return []
    d2 = distances(detections, candidates) if m else np.zeros((n, 0))
    gated = d2 <= gate
    big = gate * 4 * (n + 1) + 1.0  # dearer than any assignment of gated pairs and new objects
    cost = np.full((n, m + n), big)
    cost[:, :m] = np.where(gated, d2, big)
    cost[np.arange(n), m + np.arange(n)] = gate

    def solve(c: np.ndarray) -> tuple[float, dict[int, int]]:
        rows, cols = linear_sum_assignment(c)
        return float(c[rows, cols].sum()), {int(r): int(k) for r, k in zip(rows, cols, strict=True)}

    total, best = solve(cost)
    holder = {j: i for i, j in best.items() if j < m}
    options: dict[int, set[int]] = {}
    for k, j in zip(*np.nonzero(gated), strict=True):
        k, j = int(k), int(j)
        if best[k] == j:
            continue
        forced = cost.copy()  # the best assignment that pairs detection k with candidate j
        forced[k, :], forced[:, j] = big * 10, big * 10
        forced[k, j] = cost[k, j]
        if solve(forced)[0] - total < margin:
            options.setdefault(k, set()).add(j)
            if best[k] < m:
                options[k].add(best[k])
            if j in holder:
                options.setdefault(holder[j], set()).update({j})
    out = []
    for i in range(n):
        j = best[i]
        if i not in options:
            out.append(Decision(Kind.NEW) if j >= m else Decision(Kind.ASSOCIATED, j, float(d2[i, j])))
            continue
        weights = [(k, _likelihood(float(d2[i, k]), detections[i], candidates[k])) for k in sorted(options[i])]
        weights.sort(key=lambda kw: (-kw[1], candidates[kw[0]].name))
        kept = weights[:max_hypotheses]
        norm = sum(w for _, w in kept) or 1.0
        out.append(Decision(Kind.AMBIGUOUS, hypotheses=tuple((k, w / norm) for k, w in kept)))
    return out


@dataclass(frozen=True)
class Attachment:
    """What a scan infers of an object it makes new (``agk:infersAttachment``): one of class
    ``part`` seen within ``within`` metres of an object of class ``organ`` (of the same scan, or
    known) is attached to the nearest such object, and part of what that is part of."""

    part: URIRef
    organ: URIRef
    within: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.within) and self.within > 0):
            raise IntegrityError(f"agk:within must be a finite number of metres more than 0, got {self.within!r}")


@dataclass(frozen=True)
class ScanSettings:
    """What a scan skill's data says about association: the classes it reports, how far from its
    target candidates are sought, and how many hypotheses an ambiguous detection keeps."""

    classes: tuple[URIRef, ...]
    #: At most this many topographic hops from the target (``agk:searchDepth``; None: as far as
    #: the view reaches).
    depth: int | None = None
    max_hypotheses: int = 3
    #: How much dearer (squared Mahalanobis distance) the best assignment without a pairing must be
    #: for the pairing to count as decided (``agk:ambiguityMargin``).
    margin: float = 4.0
    #: How far the scan sees (the field of view's range, metres; None: unbounded): only objects
    #: the robot may see, within the fusion gate, are candidates.
    reach: float | None = None
    attachments: tuple[Attachment, ...] = ()
    #: How far from the robot (metres) the walk for candidates goes on from an object, seen or not
    #: (``agk:searchRadius``: past a stem below the trusses in view, say); None: the range.
    radius: float | None = None

    def __post_init__(self) -> None:
        if not self.classes:
            raise IntegrityError("a scan skill needs at least one agk:scans class")
        if self.depth is not None and self.depth < 0:
            raise IntegrityError(f"agk:searchDepth must be 0 or more, got {self.depth}")
        if self.reach is not None and not (math.isfinite(self.reach) and self.reach > 0):
            raise IntegrityError(f"a scan's range must be a finite number of metres more than 0, got {self.reach!r}")
        if self.radius is not None and not (math.isfinite(self.radius) and self.radius > 0):
            raise IntegrityError(f"agk:searchRadius must be a finite number of metres more than 0, got {self.radius!r}")
        if self.max_hypotheses < 1:
            raise IntegrityError(f"agk:maxHypotheses must be 1 or more, got {self.max_hypotheses}")
        if not (math.isfinite(self.margin) and self.margin >= 0):
            raise IntegrityError(f"agk:ambiguityMargin must be a finite number of 0 or more, got {self.margin!r}")


@dataclass(frozen=True)
class Absorbed:
    """What became of one detection of a scan: its IRI, the verdict, the object it was taken to
    be (known or new) and the observation of its measurement, or its hypotheses (object, weight)."""

    detection: URIRef
    kind: Kind
    vector: np.ndarray
    covariance: np.ndarray
    name: str | None = None
    observation: Observation | None = None
    hypotheses: tuple[tuple[str, float], ...] = ()


@dataclass(frozen=True)
class ScanReport:
    """A scan as the world model took it: each detection, the new objects, and the earlier
    detections it decided (detection IRI, object name)."""

    detections: tuple[Absorbed, ...]
    created: tuple[str, ...] = ()
    resolved: tuple[tuple[URIRef, str], ...] = field(default=())

    def of(self, name: str) -> Absorbed | None:
        """The detection taken to be ``name``, if any."""
        return next((d for d in self.detections if d.name == name), None)

    def summary(self) -> str:
        """In words: ``3 detections: truss (associated), truss-1 (new), 1 ambiguous``."""
        parts = [f"{d.name} ({d.kind})" for d in self.detections if d.name is not None]
        ambiguous = sum(1 for d in self.detections if d.kind == Kind.AMBIGUOUS)
        if ambiguous:
            parts.append(f"{ambiguous} ambiguous")
        text = f"{len(self.detections)} detection{'s' if len(self.detections) != 1 else ''}"
        text += (": " + ", ".join(parts)) if parts else ""
        if self.resolved:
            text += "; resolved " + ", ".join(f"an earlier detection as {n}" for _, n in self.resolved)
        return text


def robot_belief(world: WorldModel, robot: str, target: str) -> tuple[np.ndarray, np.ndarray] | None:
    """Where the robot believes ``target`` is (vector, covariance): its relation, or else the least
    uncertain chain of relations between them (composed, not written); None when nothing joins them."""
    rel = world.relation(robot, target)
    if rel is not None and rel.vector is not None and rel.covariance is not None:
        return rel.vector, rel.covariance
    chain = world.least_uncertain_path(robot, target)
    if not chain:
        return None
    return compose(chain)


def candidates(world: WorldModel, robot: str, target: str, settings: ScanSettings,
               base: tuple[np.ndarray, np.ndarray], gate: float = 0.0, beyond: float = 0.0) -> list[Candidate]:
    """The objects of a class the scan reports that the robot may be seeing, each with its
    robot-object prediction; the origin is never walked through. Sorted by name.

    With ``settings.depth`` (``agk:searchDepth``): the objects within that many topographic hops of
    ``target``, each predicted by ``base`` (the robot-target belief) plus the least uncertain chain
    from the target, or by the robot's own relation with it where that is surer. Without: the
    objects reached from the robot over ``base`` or any of its own relations, then over any
    relations, each predicted by the least uncertain such chain (the target: ``base``).

    With ``settings.reach``, only objects the robot may see are candidates (predicted within the
    range, widened by ``gate``, a squared Mahalanobis distance, times the prediction's sigma), and
    the walk goes on only from objects predicted within ``settings.radius`` (so widened; by
    default the range); ``beyond`` (metres) keeps objects that much farther than the range as well."""
    from_robot = settings.depth is None
    seen: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]] = {(robot, target): base}
    widen = math.sqrt(max(gate, 0.0))
    radius = settings.radius if settings.radius is not None else settings.reach
    reach = settings.reach + beyond if settings.reach is not None else None

    def predicted(chain: list[str]) -> tuple[np.ndarray, np.ndarray]:
        if chain[-1] == target:
            return base
        vec, cov = np.zeros(3), np.zeros((3, 3))
        for a, b in zip(chain, chain[1:], strict=False):
            v, c = seen[(a, b)]
            vec, cov = vec + v, cov + c
        return vec, cov

    def within(chain: list[str], bound: float | None) -> bool:
        if bound is None or chain[-1] == target:
            return True
        vec, cov = predicted(chain)
        return float(np.linalg.norm(vec)) <= bound + widen * uncertainty.sigma_of(cov)

    # The frames every survey hangs off: through one, the walk would be the greenhouse's.
    origins = {world.name(r.a) for r in world.select("plan_instances", {"class": AGK.Origin})}

    def step(here: str) -> list[tuple[str, float]]:
        # From the robot: the target (only ever through base, its prediction) and, without a
        # depth, the robot's own relations; from anything else, its relations.
        out = [(target, uncertainty.uncertainty(base[1]))] if here == robot else []
        if here == robot and not from_robot:
            return out
        for rel in world.hops(here, excluding=[target] if here == robot else [robot, target]):
            n = rel.target
            if n in origins or rel.vector is None or rel.covariance is None:
                continue
            seen[(here, n)] = (rel.vector, rel.covariance)
            out.append((n, uncertainty.uncertainty(rel.covariance)))
        return out

    chains = least_chains(robot, step, max_hops=settings.depth + 1 if settings.depth is not None else None,
                          expand=(lambda c: within(c, radius)) if radius is not None else None)
    wanted = set(settings.classes)
    asserted, me = world.graph(ASSERTED), world.iri(robot)
    out = []
    for name, chain in sorted(chains.items()):
        if name == robot:
            continue
        classes = frozenset(world.classes_of(name))
        if not classes & wanted or not within(chain, reach):
            continue
        vec, cov = predicted(chain)
        if not from_robot and name != target:  # the robot's own relation, where it is surer
            it = world.iri(name)
            knows = (me, AGK.locates, it) in asserted or (it, AGK.locates, me) in asserted
            own = world.relation(robot, name) if knows else None
            if own is not None and own.vector is not None and own.covariance is not None and (
                    uncertainty.uncertainty(own.covariance) < uncertainty.uncertainty(cov)):
                vec, cov = own.vector, own.covariance
        out.append(Candidate(name, classes, vec, cov))
    return out


def _double(v: float) -> Literal:
    return Literal(float(f"{float(v):.15g}"), datatype=XSD.double)


def _free_name(world: WorldModel, cls: URIRef, taken: set[str]) -> str:
    """``truss-N`` for a new truss: the first N after the last in use (names are given in order, so
    the last is found by doubling, then halving: a few lookups however many were found before)."""
    stem = (cls.fragment or str(cls).rsplit("/", 1)[-1]).lower() or "object"
    return f"{stem}-{next_unused(lambda n: f'{stem}-{n}' in taken or world.has_object(f'{stem}-{n}'))}"


def _wholes(world: WorldModel, name: str) -> list[str]:
    return sorted(world.name(w) for w in world.graph(ASSERTED).objects(world.iri(name), AGK.partOf))


def _anchors(detections: Sequence[Detection], decisions: Sequence[Decision], cands: Sequence[Candidate],
             organs: Sequence[Candidate], settings: ScanSettings) -> dict[int, tuple[int | None, str | None, float]]:
    """For each detection to be made a new object that an attachment of ``settings`` applies to,
    what it hangs from: the nearest detection of this scan (by index; not an ambiguous one) or
    known object of ``organs`` (by name) of the attachment's organ class within its distance; and
    that distance."""
    out: dict[int, tuple[int | None, str | None, float]] = {}
    for i, (d, verdict) in enumerate(zip(detections, decisions, strict=True)):
        if verdict.kind != Kind.NEW:
            continue
        for rule in settings.attachments:
            if d.cls != rule.part:
                continue
            near: list[tuple[float, int, int | None, str | None]] = []
            for j, (e, other) in enumerate(zip(detections, decisions, strict=True)):
                if j != i and e.cls == rule.organ and other.kind != Kind.AMBIGUOUS:
                    near.append((float(np.linalg.norm(e.vector - d.vector)), 0, j, None))
            taken = {cands[k].name for n in near if n[2] is not None
                     and (k := decisions[n[2]].candidate) is not None}
            near += [(float(np.linalg.norm(c.vector - d.vector)), 1, None, c.name) for c in organs
                     if rule.organ in c.classes and c.name not in taken]
            near = [n for n in near if n[0] <= rule.within]
            if near:
                _, _, at, name = min(near, key=lambda n: (n[0], n[1], n[2] or 0, n[3] or ""))
                out[i] = (at, name, rule.within)
                break
    return out


def absorb_scan(world: WorldModel, robot: str, target: str, detections: Sequence[Detection], execution: URIRef,
                settings: ScanSettings) -> ScanReport:
    """Take the detections of one scan of ``target`` by ``robot`` (run as ``execution``) into the
    world model, in one transaction (see the module's description). A new object is a part of what
    the target is a part of (its plant, say), unless an attachment of ``settings`` hangs it from
    a known object: then it is attached to that and part of what that is part of (one made new
    by the same scan: attached to it, part of what the target is part of)."""
    base = robot_belief(world, robot, target)
    rel = world.relation(robot, target)
    base_value = rel.value if rel is not None else None
    if base is None:
        raise IntegrityError(f"the robot does not know where {target!r} is: a scan of it cannot be associated")
    policy = uncertainty.fusion_policy([world.graph(ASSERTED), world.graph(ONTOLOGY)])
    beyond = max((r.within for r in settings.attachments), default=0.0)
    wide = candidates(world, robot, target, settings, base, policy.gate, beyond)
    if beyond > 0 and settings.reach is not None:  # what is seen, and the organs just beyond it
        widen = math.sqrt(max(policy.gate, 0.0))
        cands = [c for c in wide if c.name == target or float(np.linalg.norm(c.vector))
                 <= settings.reach + widen * uncertainty.sigma_of(c.covariance)]
    else:
        cands = wide
    decisions = assign(detections, cands, policy.gate, settings.max_hypotheses, settings.margin)
    anchors = _anchors(detections, decisions, cands, wide, settings)
    target_iri = world.iri(target)
    absorbed: list[Absorbed] = []
    created: list[str] = []
    names: dict[int, str] = {}
    now = world.clock()
    with world.transaction():
        records: list[Triple] = []
        offsets: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        for i, (d, verdict) in enumerate(zip(detections, decisions, strict=True), 1):
            iri = URIRef(f"{execution}/detection/{i}")
            offset, offset_cov = d.vector - base[0], d.covariance + base[1]
            offsets[i] = (offset, offset_cov)
            records += [(iri, RDF.type, PROV.Entity), (iri, RDF.type, AGK.Detection),
                        (iri, PROV.wasGeneratedBy, execution), (iri, AGK.detectedClass, d.cls),
                        (iri, PROV.generatedAtTime, Literal(now.isoformat(), datatype=XSD.dateTime)),
                        *((iri, p, _double(c)) for p, c in zip((AGK.x, AGK.y, AGK.z), d.vector, strict=True)),
                        *uncertainty.triples(iri, d.covariance),
                        (iri, AGK.relativeTo, target_iri),
                        *((iri, p, _double(c)) for p, c in zip((AGK.offsetX, AGK.offsetY, AGK.offsetZ), offset,
                                                                  strict=True)),
                        (iri, AGK.offsetSigma, _double(uncertainty.sigma_of(offset_cov)))]
            if verdict.kind == Kind.AMBIGUOUS:
                hyps = []
                for k, (j, w) in enumerate(verdict.hypotheses, 1):
                    h = URIRef(f"{iri}/hypothesis/{k}")
                    records += [(h, RDF.type, PROV.Entity), (h, RDF.type, AGK.Hypothesis), (h, AGK.hypothesisOf, iri),
                                (h, AGK.candidate, world.iri(cands[j].name)), (h, AGK.weight, _double(w)),
                                (h, PROV.wasGeneratedBy, execution),
                                (h, PROV.generatedAtTime, Literal(now.isoformat(), datatype=XSD.dateTime))]
                    hyps.append((cands[j].name, w))
                absorbed.append(Absorbed(iri, Kind.AMBIGUOUS, d.vector, d.covariance, hypotheses=tuple(hyps)))
                continue
            if verdict.kind == Kind.NEW:
                name = _free_name(world, d.cls, set(created))
                at, known, _ = anchors.get(i - 1, (None, None, 0.0))
                again = decisions[at].candidate if at is not None else None
                if again is not None:
                    known = cands[again].name  # hangs from what this scan saw again
                wholes = _wholes(world, known if known is not None else target)
                world.add_object(name, d.cls, part_of=wholes[0] if wholes else None)
                created.append(name)
            else:
                assert verdict.candidate is not None
                name = cands[verdict.candidate].name
            seen = world.observe(robot, name, d.vector, Measured(execution), covariance=d.covariance)
            if verdict.kind == Kind.NEW and i - 1 not in anchors:
                # Where it is from the target too (the measurement less the robot-target belief), so
                # that the next scan near the target finds it among its candidates (one that hangs
                # from an organ is placed from the organ, below).
                world.set_relation(target, name, offset, Derived(
                    sources=tuple(v for v in (seen.estimate, base_value) if v is not None),
                    method=f"the detection less the robot-{target} belief", execution=execution,
                    robot=world.iri(robot)), covariance=offset_cov)
            records.append((iri, AGK.associatedWith, world.iri(name)))
            names[i - 1] = name
            absorbed.append(Absorbed(iri, verdict.kind, d.vector, d.covariance, name, seen))
        for i, (at, known, distance) in sorted(anchors.items()):
            organ = names[at] if at is not None else known
            assert organ is not None
            seen_by = [absorbed[i].observation, absorbed[at].observation if at is not None else None]
            sources = tuple(o.estimate for o in seen_by if o is not None)
            world.connect(names[i], organ, attached=True, origin=Derived(
                sources=sources, method=f"seen nearest {organ}, within {distance:g} m",
                execution=execution, robot=world.iri(robot)))
            # Where it is from what it hangs from (which stays where it is when the target is
            # harvested): the two sightings' difference, or the sighting less the organ's prediction.
            d = detections[i]
            if at is not None:
                there, spread, said = detections[at].vector, detections[at].covariance, "the two sightings"
            else:
                known_organ = next(c for c in wide if c.name == organ)
                there, spread = known_organ.vector, known_organ.covariance
                said = f"the sighting less the robot-{organ} belief"
            world.set_relation(organ, names[i], d.vector - there, Derived(
                sources=sources, method=f"{said}: where it hangs from {organ}", execution=execution,
                robot=world.iri(robot)), covariance=d.covariance + spread)
        world.assert_facts([], records)
        resolved = _resolve(world, robot, absorbed, policy.gate, now)
    return ScanReport(tuple(absorbed), tuple(created), tuple(resolved))


def _resolve(world: WorldModel, robot: str, absorbed: Sequence[Absorbed], gate: float,
             now: datetime) -> list[tuple[URIRef, str]]:
    """Decide the earlier ambiguous detections whose every candidate this scan associated without
    doubt: each was the candidate whose new detection lies nearest to it (squared Mahalanobis
    distance, both measured from the earlier scan's target; a tie goes to the heavier
    hypothesis). Returns them with the object each was."""
    prov = world.graph(PROVENANCE)
    by_detection: dict[URIRef, list[tuple[URIRef, str, float]]] = {}
    for h in world.hypotheses():
        by_detection.setdefault(h.detection, []).append((h.iri, h.candidate, h.weight))
    mine = {a.detection for a in absorbed}
    located = {a.name: a for a in absorbed if a.kind == Kind.ASSOCIATED and a.name is not None}
    out: list[tuple[URIRef, str]] = []
    triples: list[Triple] = []
    stamp = Literal(now.isoformat(), datatype=XSD.dateTime)
    for old, hyps in sorted(by_detection.items()):
        names = {n for _, n, _ in hyps}
        if old in mine or not names <= set(located):
            continue
        anchor = prov.value(old, AGK.relativeTo)
        base = robot_belief(world, robot, world.name(anchor)) if anchor is not None else None
        weights = {n: w for _, n, w in hyps}

        offset = np.array([float(as_literal(prov.value(old, p), f"the offset of {old}"))
                           for p in (AGK.offsetX, AGK.offsetY, AGK.offsetZ)])
        spread = uncertainty.isotropic(float(as_literal(prov.value(old, AGK.offsetSigma), f"the offset of {old}")))
        scores = {}
        for name in names:
            a = located[name]
            d2 = 0.0 if base is None else uncertainty.mahalanobis2(offset, spread, a.vector - base[0],
                                                                  a.covariance + base[1])
            scores[name] = (round(d2, 9), -weights[name], name)
        winner = min(scores, key=lambda n: scores[n])
        res = URIRef(f"{old}/resolution")
        triples += [(res, RDF.type, PROV.Entity), (res, RDF.type, AGK.Resolution), (res, AGK.resolves, old),
                    (res, AGK.associatedWith, world.iri(winner)), (res, PROV.wasDerivedFrom, old),
                    (res, PROV.generatedAtTime, stamp), (old, AGK.associatedWith, world.iri(winner))]
        for name in sorted(names):
            triples += [(res, AGK.decidedBy, located[name].detection),
                        (res, PROV.wasDerivedFrom, located[name].detection)]
        for hypothesis, _, _ in hyps:
            triples += invalidation_triples(hypothesis, stamp)
        out.append((old, winner))
    if triples:
        world.assert_facts([], triples)
    return out


__all__ = ["Absorbed", "Attachment", "Candidate", "Decision", "Detection", "Kind", "ScanReport", "ScanSettings",
           "absorb_scan", "assign", "candidates", "distances", "robot_belief"]
