"""Skills as data: what each skill is, what it needs and what it brings about, checked with SHACL.

A skill is described in Turtle beside its shapes (``shapes/skills/*.ttl``): its kind (detection or
action), the classes it applies to, what it obtains, the sensor it uses, the object it must be at
(its anchor) and the disturbances that block it, plus a precondition and a postcondition node shape
evaluated with the skill's target as focus node. Adding a skill is adding a file.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from enum import StrEnum
from importlib.resources.abc import Traversable
from pathlib import Path

import numpy as np
from rdflib import RDF, RDFS, Graph, Literal, Namespace, URIRef
from rdflib.namespace import SH
from rdflib.term import Node

from ..errors import InputError, IntegrityError, UnknownTermError
from ..kb import integrity, shapes, validation
from ..kb.association import Attachment, ScanSettings
from ..kb.integrity import integrity_shapes
from ..kb.loading.files import parse, read
from ..kb.namespace import AGK, GRAPH
from ..kb.terms import Triple, as_iri, iris, optional_iri, to_oxigraph
from ..kb.uncertainty import NoiseModel, noise_model
from ..kb.validation import Report
from ..kb.world import ASSERTED, INFERRED, ONTOLOGY, WorldModel
from ..resources import data_dir, data_files

# A SHACL-SPARQL constraint must not send its query elsewhere (SERVICE <iri> or SERVICE ?var).
_SERVICE = re.compile(r"\bSERVICE\s+(SILENT\s+)?[<?$]", re.IGNORECASE)
SKILL = Namespace("https://w3id.org/agrikb/skills#")


class SkillKind(StrEnum):
    """What a skill does: a detection measures, an action changes the world; a derivation is what
    the query machine concludes from relations it knows (a rule of the planner's, ``plan:Rule``,
    that no executor runs)."""

    DETECTION = "detection"
    ACTION = "action"
    DERIVATION = "derivation"


class Condition(StrEnum):
    """Which of a skill's conditions to check."""

    PRE = "pre"
    POST = "post"


KIND = {AGK.DetectionSkill: SkillKind.DETECTION, AGK.ActionSkill: SkillKind.ACTION}


@dataclass(frozen=True)
class Skill:
    """One skill as its data describes it."""

    iri: URIRef
    name: str
    kind: SkillKind
    applies_to: tuple[URIRef, ...]
    obtains: frozenset[URIRef]
    sensor: URIRef | None
    anchor: URIRef | None
    blocked_by: tuple[URIRef, ...]
    precondition: URIRef
    postcondition: URIRef | None
    description: str = ""
    #: What a measurement of this (detection) skill is worth: its own ``agk:noise``, or its sensor
    #: class's; None: no model (the value gets the measured prior).
    noise: NoiseModel | None = None
    #: The noise of this (action) skill's motion (``agk:motionNoise``), added to what it shifts.
    motion_noise: NoiseModel | None = None
    #: A scan (a detection skill that obtains ``agk:DiscoversObjects``): what it reports and how
    #: its detections are associated, and the cone it sees.
    scan: ScanSettings | None = None
    field_of_view: FieldOfView | None = None
    #: How long one execution takes, in seconds (``agk:duration``); None: not declared.
    duration: float | None = None
    #: The qualities this (detection) skill measures of its target (``agk:measures``).
    measures: tuple[Measurement, ...] = ()


@dataclass(frozen=True)
class Measurement:
    """One quality a detection skill measures (``agk:measures [ agk:quality P ; agk:sigma S ]``):
    the property, and the standard deviation of one measurement in its unit."""

    quality: URIRef
    sigma: float


@dataclass(frozen=True)
class FieldOfView:
    """The cone a scan sees: from the robot towards where it believes the scan's target is, up to
    ``range`` metres and ``half_angle`` degrees off that axis."""

    range: float
    half_angle: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.range) and self.range > 0):
            raise IntegrityError(f"agk:range must be a finite number of metres more than 0, got {self.range!r}")
        if not (0 < self.half_angle < 90):
            raise IntegrityError(f"agk:halfAngle must be more than 0 and less than 90 degrees, got {self.half_angle!r}")

    def sees(self, axis: np.ndarray, offset: np.ndarray) -> bool:
        """Whether a point ``offset`` from the robot lies in the cone around ``axis`` (with no axis,
        the robot believing itself at the target: anywhere within range)."""
        r = float(np.linalg.norm(offset))
        n = float(np.linalg.norm(axis))
        if r > self.range or r < 1e-6:
            return False  # too far, or what the camera touches
        if n < 1e-9:
            return True  # pointed at where the robot believes it is: around it, every way
        return float(np.dot(axis, offset)) / (n * r) >= math.cos(math.radians(self.half_angle))


def _number(found: Node | None) -> float:
    """A literal's value as a float; NaN for anything else (no value, an IRI, a word)."""
    try:
        return float(found) if isinstance(found, Literal) else math.nan
    except (TypeError, ValueError):
        return math.nan


def packaged_shape_files() -> list[Traversable]:
    """The packaged condition, skill and task shapes (not the integrity shapes, which have targets)."""
    integrity = data_dir("shapes") / "integrity"
    skip = {f.name for f in integrity.iterdir()} if integrity.is_dir() else set()
    return [f for f in data_files("shapes", ".ttl") if f.name not in skip]


class SkillLibrary:
    """The skills a robot has, their shapes, and the condition and task shapes they build on."""

    def __init__(self, graph: Graph) -> None:
        for query in (q for p in (SH.select, SH.ask, SH.construct, SH.update) for q in graph.objects(None, p)):
            if _SERVICE.search(str(query)):
                raise InputError(f"a SPARQL constraint of the skill files uses SERVICE, which would reach another "
                                 f"endpoint: {str(query).strip()[:80]!r}")
        self.graph = graph
        self._reachable: dict[URIRef, Graph] = {}
        self._compiled: dict[URIRef, shapes.Shape | None] = {}
        self._properties: dict[URIRef, dict[URIRef, tuple[URIRef, ...]]] = {}
        self.skills: dict[str, Skill] = {}
        for iri in sorted(iris(set(graph.subjects(RDF.type, AGK.DetectionSkill)) |
                               set(graph.subjects(RDF.type, AGK.ActionSkill)), "a skill")):
            skill = self._describe(iri)
            if skill.name in self.skills:
                raise IntegrityError(f"two skills are called {skill.name!r}")
            self.skills[skill.name] = skill
        # Every named shape (conditions, task states) compiled as the library loads: no decision step waits.
        for shape in set(graph.subjects(RDF.type, SH.NodeShape)):
            if isinstance(shape, URIRef):
                self._compiled[shape] = shapes.compile_shape(graph, shape)

    @classmethod
    def load(cls, extra: Iterable[str | Path] = ()) -> SkillLibrary:
        """The packaged skills, plus skill or shape files of the user's (Turtle)."""
        g = Graph()
        for f in packaged_shape_files():
            g.parse(data=f.read_text(encoding="utf-8"), format="turtle")
        for path in extra:
            label, text, fmt = read(path, None, None)
            ds = parse(label, text, fmt)
            for s, p, o, _ in ds.quads((None, None, None, None)):
                g.add((s, p, o))
        return cls(g)

    def _describe(self, iri: URIRef) -> Skill:
        g = self.graph
        kinds = [KIND[k] for k in g.objects(iri, RDF.type) if isinstance(k, URIRef) and k in KIND]
        name = g.value(iri, RDFS.label)
        pre = g.value(iri, AGK.precondition)
        if len(kinds) != 1:
            raise IntegrityError(f"skill {iri} must be either a detection or an action skill")
        if name is None:
            raise IntegrityError(f"skill {iri} has no rdfs:label to call it by")
        if pre is None or (pre, RDF.type, SH.NodeShape) not in g:
            raise IntegrityError(f"skill {name}: its precondition must be a sh:NodeShape in the skill files")
        post = g.value(iri, AGK.postcondition)
        if post is not None and (post, RDF.type, SH.NodeShape) not in g:
            raise IntegrityError(f"skill {name}: its postcondition must be a sh:NodeShape in the skill files")
        applies = tuple(sorted(iris(g.objects(iri, AGK.appliesTo), f"skill {name}: agk:appliesTo")))
        scan, view = self._scan(iri, str(name))
        if not applies:
            raise IntegrityError(f"skill {name}: it applies to no class (agk:appliesTo)")
        return Skill(iri=iri, name=str(name), kind=kinds[0], applies_to=applies,
                     obtains=frozenset(iris(g.objects(iri, AGK.obtains), f"skill {name}: agk:obtains")),
                     sensor=optional_iri(g.value(iri, AGK.usesSensor), f"skill {name}: agk:usesSensor"),
                     anchor=optional_iri(g.value(iri, AGK.anchor), f"skill {name}: agk:anchor"),
                     blocked_by=tuple(sorted(iris(g.objects(iri, AGK.blockedBy), f"skill {name}: agk:blockedBy"))),
                     precondition=as_iri(pre, f"skill {name}: agk:precondition"),
                     postcondition=optional_iri(post, f"skill {name}: agk:postcondition"),
                     description=str(g.value(iri, RDFS.comment) or ""),
                     noise=self._noise(iri, name), motion_noise=self._model(iri, AGK.motionNoise, name),
                     scan=scan, field_of_view=view, duration=self._duration(iri, str(name)),
                     measures=self._measures(iri, str(name), kinds[0]))

    def _measures(self, iri: URIRef, name: str, kind: SkillKind) -> tuple[Measurement, ...]:
        g = self.graph
        out: list[Measurement] = []
        for node in g.objects(iri, AGK.measures):
            quality = g.value(node, AGK.quality)
            if not isinstance(quality, URIRef):
                raise IntegrityError(f"skill {name}: agk:measures needs [ agk:quality <property> ; agk:sigma ... ], "
                                     f"got no agk:quality")
            found = g.value(node, AGK.sigma)
            sigma = _number(found)
            if not (math.isfinite(sigma) and sigma >= 0):
                raise IntegrityError(f"skill {name}: what it measures of {quality.n3(g.namespace_manager)} needs an "
                                     f"agk:sigma, a finite number of 0 or more, got {found!r}")
            out.append(Measurement(quality, sigma))
        measuring = (iri, AGK.obtains, AGK.MeasuresQuality) in g
        if out and (kind != SkillKind.DETECTION or not measuring):
            raise IntegrityError(f"skill {name}: a skill that measures (agk:measures) is a detection skill that "
                                 f"obtains agk:MeasuresQuality")
        if measuring and not out:
            raise IntegrityError(f"skill {name}: it obtains agk:MeasuresQuality but measures nothing (agk:measures)")
        if out and (iri, AGK.obtains, AGK.RobotTargetRelation) in g:
            raise IntegrityError(f"skill {name}: a skill that measures a quality does not obtain the "
                                 f"robot-target relation; that is another skill's (it may scan as well: "
                                 f"agk:DiscoversObjects, and locate what the image shows)")
        return tuple(sorted(out, key=lambda m: str(m.quality)))

    def condition_properties(self, shape: URIRef) -> dict[URIRef, tuple[URIRef, ...]]:
        """The properties a condition ``shape`` constrains by a property shape (``sh:property`` with
        an IRI ``sh:path``), each with the node shapes (``shape`` itself or reached from it through
        ``sh:node``) that constrain it: what a detection that measures one of them can settle."""
        cached = self._properties.get(shape)
        if cached is not None:
            return cached
        found: dict[URIRef, set[URIRef]] = {}
        for node in self.named_shapes(shape):
            for prop in self.graph.objects(node, SH.property):
                path = self.graph.value(prop, SH.path)
                if isinstance(path, URIRef):
                    found.setdefault(path, set()).add(node)
        out = self._properties[shape] = {p: tuple(sorted(shapes)) for p, shapes in sorted(found.items())}
        return out

    def named_shapes(self, shape: URIRef) -> list[URIRef]:
        """``shape`` and every named shape reached from it through ``sh:node``, once each, in
        the order met (the conditions a skill's precondition or postcondition is made of)."""
        out: list[URIRef] = []
        seen: set[Node] = set()
        todo: list[Node] = [shape]
        while todo:
            node = todo.pop()
            if node in seen:
                continue
            seen.add(node)
            if isinstance(node, URIRef):
                out.append(node)
            todo.extend(self.graph.objects(node, SH.node))
        return out

    @property
    def measured_qualities(self) -> frozenset[URIRef]:
        """The qualities some skill of the library measures."""
        return frozenset(m.quality for s in self.skills.values() for m in s.measures)

    def _duration(self, iri: URIRef, name: str) -> float | None:
        found = self.graph.value(iri, AGK.duration)
        if found is None:
            return None
        seconds = _number(found)
        if not (math.isfinite(seconds) and seconds >= 0):
            raise IntegrityError(f"skill {name}: agk:duration must be a finite number of seconds of 0 or more, "
                                 f"got {found!r}")
        return seconds

    def _scan(self, iri: URIRef, name: str) -> tuple[ScanSettings | None, FieldOfView | None]:
        """A scan skill's association settings and field of view; nothing for another skill."""
        g = self.graph
        if (iri, AGK.obtains, AGK.DiscoversObjects) not in g:
            return None, None
        where = f"skill {name}"

        def number(node: Node | None, prop: URIRef, default: float | None = None) -> float:
            found = g.value(node, prop) if node is not None else None
            if found is None:
                if default is None:
                    raise IntegrityError(f"{where}: its scan needs {prop.n3(g.namespace_manager)}")
                return default
            try:
                n = float(found) if isinstance(found, Literal) else math.nan
            except (TypeError, ValueError):
                n = math.nan
            if not math.isfinite(n):
                raise IntegrityError(f"{where}: {prop.n3(g.namespace_manager)} must be a finite number, got {found!r}")
            return n

        def whole(prop: URIRef, default: int) -> int:
            n = number(iri, prop, float(default))
            if n != int(n):
                raise IntegrityError(f"{where}: {prop.n3(g.namespace_manager)} must be a whole number, got {n!r}")
            return int(n)

        fov = g.value(iri, AGK.fieldOfView)
        if fov is None:
            raise IntegrityError(f"{where}: a scan needs agk:fieldOfView [ agk:range ... ; agk:halfAngle ... ]")
        try:
            view = FieldOfView(number(fov, AGK.range), number(fov, AGK.halfAngle))
            depth = whole(AGK.searchDepth, 0) if g.value(iri, AGK.searchDepth) is not None else None
            scanned = tuple(sorted(iris(g.objects(iri, AGK.scans), f"{where}: agk:scans")))
            rules = []
            for node in g.objects(iri, AGK.infersAttachment):
                part, organ = g.value(node, AGK.partClass), g.value(node, AGK.organClass)
                for prop, cls in ((AGK.partClass, part), (AGK.organClass, organ)):
                    if not isinstance(cls, URIRef) or cls not in scanned:
                        raise IntegrityError(f"agk:infersAttachment: {prop.n3(g.namespace_manager)} must be a "
                                             f"class the skill scans (agk:scans), got {cls!r}")
                assert isinstance(part, URIRef) and isinstance(organ, URIRef)
                rules.append(Attachment(part, organ, number(node, AGK.within)))
            rules.sort(key=lambda r: (str(r.part), str(r.organ), r.within))
            radius = number(iri, AGK.searchRadius) if g.value(iri, AGK.searchRadius) is not None else None
            settings = ScanSettings(scanned, depth, whole(AGK.maxHypotheses, 3),
                                    number(iri, AGK.ambiguityMargin, 4.0), view.range, tuple(rules), radius)
        except IntegrityError as e:
            raise IntegrityError(f"{where}: {e}") if not str(e).startswith(where) else e from None
        return settings, view

    def _model(self, node: Node, prop: URIRef, name: object) -> NoiseModel | None:
        found = self.graph.value(node, prop)
        where = f"skill {name}: agk:{str(prop).rsplit('#', 1)[-1]}"
        return None if found is None else noise_model(self.graph, found, where)

    def _noise(self, iri: URIRef, name: object) -> NoiseModel | None:
        own = self._model(iri, AGK.noise, name)
        sensor = self.graph.value(iri, AGK.usesSensor)
        return own if own is not None or sensor is None else self._model(sensor, AGK.noise, name)

    def skill(self, name: str | URIRef) -> Skill:
        """The skill called ``name`` (or with that IRI)."""
        for s in self.skills.values():
            if name in (s.name, s.iri):
                return s
        raise UnknownTermError(f"unknown skill {str(name)!r}; known skills: {', '.join(sorted(self.skills))}")

    def attach(self, world: WorldModel) -> None:
        """Put the skill descriptions beside the world model, so queries can join the two."""
        world.store.replace(GRAPH.skills, self.graph)

    def check_shape(self, world: WorldModel, shape: URIRef, target: str, *, with_pyshacl: bool = False) -> Report:
        """Does ``target`` conform to ``shape`` in the world model as it is now? Judged by the
        shape's plain checks (:func:`agrikb.kb.shapes.compile_shape`) on an Oxigraph store, by
        pyshacl for a shape outside their subset, for a failure only pyshacl can word, or when
        asked (``with_pyshacl``); the tests hold the two to the same reports."""
        focus = world.iri(target)
        if (shape, RDF.type, SH.NodeShape) not in self.graph:
            raise UnknownTermError(f"unknown shape {shape}")
        world.ensure_inferred()
        return self._check(world, shape, focus, with_pyshacl)

    def _check(self, world: WorldModel, shape: URIRef, focus: URIRef, with_pyshacl: bool) -> Report:
        engine = getattr(world.store, "oxigraph", None)
        if engine is not None and not with_pyshacl:
            if shape not in self._compiled:
                self._compiled[shape] = shapes.compile_shape(self.graph, shape)
            compiled = self._compiled[shape]
            report = None if compiled is None else compiled.check(shapes.StoreReader(engine), to_oxigraph(focus))
            if report is not None:
                return report
        # pyshacl walks every shape of the graph it is given: give it only those ``shape`` reaches.
        reached = self._reachable.get(shape)
        if reached is None:
            reached = self._reachable[shape] = validation.reachable_shapes(self.graph, shape)
        return validation.check(focused_graph(world, reached, shape, focus), reached, focus, shape)

    def check(self, world: WorldModel, skill: str | URIRef | Skill, target: str,
              condition: Condition | str = Condition.PRE, *, with_pyshacl: bool = False) -> Report:
        """Do the skill's preconditions (or ``condition="post"``: postconditions) hold on ``target``?
        Judged as :meth:`check_shape` judges.

        A target outside the classes the skill applies to fails with that reason.
        """
        if condition not in tuple(Condition):
            raise InputError(f"condition must be 'pre' or 'post', got {condition!r}")
        s = skill if isinstance(skill, Skill) else self.skill(skill)
        focus = world.iri(target)
        world.ensure_inferred()
        types = set(world.graph(ASSERTED).objects(focus, RDF.type)) | set(
            world.graph(INFERRED).objects(focus, RDF.type))
        if not types & set(s.applies_to):
            names = ", ".join(c.fragment or str(c) for c in s.applies_to)
            return Report(False, (f"{s.name} applies to {names}; {target!r} is none of these",))
        shape = s.precondition if condition == Condition.PRE else s.postcondition
        if shape is None:
            return Report(True)
        return self._check(world, shape, focus, with_pyshacl)


def validation_graph(world: WorldModel) -> Graph:
    """What shapes see: the ontology, the asserted and the inferred facts (the whole world; the
    reference for :func:`focused_graph`)."""
    g = Graph()
    for name in (ONTOLOGY, ASSERTED, INFERRED):
        for t in world.graph(name):
            g.add(t)
    return g


def focused_graph(world: WorldModel, shapes: Graph, shape: URIRef, focus: URIRef) -> Graph:
    """What validating ``focus`` against ``shape`` looks at, read from the asserted and inferred
    facts along the shape's paths (see :func:`agrikb.kb.validation.focus_extract`); the whole world
    for a shape that uses SHACL-SPARQL."""
    def lookup(s: Node | None, p: Node | None, o: Node | None) -> Iterator[Triple]:
        return world.store.triples((ASSERTED, INFERRED), (s, p, o))

    extract = validation.focus_extract(lookup, shapes, shape, focus)
    return validation_graph(world) if extract is None else extract


def check_integrity(world: WorldModel, focus: Sequence[str] = ()) -> Report:
    """Check the world model (or only the named objects) against the integrity shapes."""
    world.ensure_inferred()
    return integrity.check(world.store, [world.iri(n) for n in focus] if focus else None)


__all__ = ["SKILL", "Condition", "FieldOfView", "Measurement", "Skill", "SkillKind", "SkillLibrary", "check_integrity",
           "focused_graph", "integrity_shapes", "validation_graph"]
