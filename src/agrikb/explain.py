"""Why do we believe this? A relation's value, its origin and its provenance chain, in words."""

from __future__ import annotations

from rdflib import RDFS, URIRef
from rdflib.namespace import PROV

from .errors import UnknownTermError
from .namespace import AGK
from .relations import format_vector
from .world import PROVENANCE, ValueRecord, WorldModel


def _name(world: WorldModel, iri: URIRef | None) -> str:
    if iri is None:
        return "?"
    try:
        return world.name(iri)
    except UnknownTermError:
        label = world.graph(PROVENANCE).value(iri, RDFS.label)
        return str(label) if label is not None else str(iri)


def _skill_name(world: WorldModel, skill: URIRef | None) -> str:
    from .namespace import GRAPH

    label = world.graph(GRAPH.skills).value(skill, RDFS.label) if skill is not None else None
    return str(label) if label is not None else (skill.fragment if isinstance(skill, URIRef) and skill.fragment
                                                 else str(skill))


def describe_value(world: WorldModel, rec: ValueRecord) -> str:
    """One line: the value, its origin and where it came from."""
    g = world.graph(PROVENANCE)
    head = f"{rec.source} -> {rec.target}"
    if rec.vector is not None:
        head += f" {format_vector(rec.vector)}"
    head += f" (revision {rec.revision}, {rec.origin}"
    if rec.time:
        head += f", {rec.time}"
    head += ")"
    if rec.origin == "nominal":
        agent = g.value(rec.iri, PROV.wasAttributedTo)
        return f"{head}: prior knowledge from {_name(world, agent)}"
    if rec.origin == "measured":
        act = g.value(rec.iri, PROV.wasGeneratedBy)
        skill = _skill_name(world, g.value(act, AGK.executedSkill))
        target = _name(world, g.value(act, AGK.executionTarget))
        robot = _name(world, g.value(act, PROV.wasAssociatedWith))
        used = sorted(_name(world, u) for u in g.objects(act, PROV.used))
        text = f"{head}: measured by {skill} on {target}, run by {robot}"
        return text + (f" with {', '.join(used)}" if used else "")
    act = g.value(rec.iri, PROV.wasGeneratedBy)
    method = g.value(act, RDFS.label) if act is not None else None
    return f"{head}: derived by {method or 'a derivation'} from"


def explain_lines(world: WorldModel, source: str, target: str, kind: str = "topographic") -> list[str]:
    """The explanation of one relation, as lines of text (indentation shows what came from what)."""
    rel = world.relation(source, target, kind)
    if rel is None:
        raise LookupError(f"no {kind} relation between {source!r} and {target!r} in the world model")
    lines = [f"{rel.describe()}"]
    seen: set[URIRef] = set()

    def walk(value: URIRef, depth: int) -> None:
        rec = world.value_record(value)
        lines.append("  " * depth + describe_value(world, rec))
        if value in seen:
            return
        seen.add(value)
        if rec.origin == "derived":
            for src in sorted(world.graph(PROVENANCE).objects(value, PROV.wasDerivedFrom)):
                walk(src, depth + 1)  # type: ignore[arg-type]

    history = world.history(source, target, kind)
    for i, v in enumerate(history):
        if i == 1:
            lines.append("  earlier values:")
        walk(v, 1 if i == 0 else 2)
    return lines


def explain(world: WorldModel, source: str, target: str, kind: str = "topographic") -> str:
    """The explanation of one relation as text."""
    return "\n".join(explain_lines(world, source, target, kind))
