"""Why do we believe this? A relation's value, its origin and its provenance chain, in words."""

from __future__ import annotations

from rdflib import RDF, RDFS, URIRef
from rdflib.namespace import PROV
from rdflib.term import Node

from ..errors import UnknownTermError
from ..kb import provenance, uncertainty
from ..kb.namespace import AGK
from ..kb.relations import format_vector
from ..kb.terms import iris
from ..kb.world import ASSERTED, PROVENANCE, ValueRecord, WorldModel


def _name(world: WorldModel, iri: Node | None) -> str:
    if iri is None:
        return "?"
    try:
        return world.name(iri)
    except UnknownTermError:
        label = world.graph(PROVENANCE).value(iri, RDFS.label)
        return str(label) if label is not None else str(iri)


def _skill_name(world: WorldModel, skill: Node | None) -> str:
    from ..kb.namespace import GRAPH

    label = world.graph(GRAPH.skills).value(skill, RDFS.label) if skill is not None else None
    return str(label) if label is not None else (skill.fragment if isinstance(skill, URIRef) and skill.fragment
                                                 else str(skill))


def describe_value(world: WorldModel, rec: ValueRecord) -> str:
    """One line: the value, its origin and where it came from."""
    g = world.graph(PROVENANCE)
    head = f"{rec.source} -> {rec.target}"
    if rec.vector is not None:
        head += f" {format_vector(rec.vector)}"
    head += f" (revision {rec.revision}, {rec.origin or 'unknown'}"
    if rec.time:
        head += f", {rec.time}"
    if rec.vector is not None:
        sigma = uncertainty.sigma_of(world.covariance_of(rec.iri))
        own = uncertainty.read(g, rec.iri) is not None
        head += f", sigma {sigma:.3g} m" + ("" if own else " as its origin's prior")
    head += ")"
    if rec.origin == "nominal":
        agent = provenance.attributed_to(g, rec.iri)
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
    return f"{head}: derived ({method or 'a derivation'}) from"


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
            for src in sorted(iris(world.graph(PROVENANCE).objects(value, PROV.wasDerivedFrom),
                                   f"what {value} was derived from")):
                walk(src, depth + 1)

    history = world.history(source, target, kind)
    for i, v in enumerate(history):
        if i == 1:
            lines.append("  earlier values:")
        walk(v, 1 if i == 0 else 2)
    concurrent = world.concurrent_revisions(source, target, kind)
    if concurrent:
        lines.append("  concurrent revisions (each made beside a value above, from the same one; the newest was kept):")
        for value, beside in concurrent:
            lines.append(f"    {describe_value(world, world.value_record(value))}")
            first = world.graph(PROVENANCE).value(beside, PROV.wasRevisionOf) is None
            lines.append(f"      beside revision {world.value_record(beside).revision}, "
                         + ("both first values of the relation" if first else "a revision of the same value"))
    conflicts = [c for c in world.conflicts() if c.relation == rel.iri]
    if conflicts:
        lines.append("  conflicts:")
        lines += [f"    {c.describe()}" for c in conflicts]
    return lines


def describe_fact(world: WorldModel, fact: URIRef, depth: int = 0) -> list[str]:
    """A fact a decision used, with where it came from: a relation value (and, if derived, the
    values it was derived from), or a recorded skill failure and the execution that failed."""
    g = world.graph(PROVENANCE)
    pad = "  " * depth
    if provenance.is_relation_value(g, fact):
        rec = world.value_record(fact)
        lines = [pad + describe_value(world, rec)]
        if rec.origin == "derived":
            for src in sorted(iris(g.objects(fact, PROV.wasDerivedFrom), f"what {fact} was derived from")):
                lines += describe_fact(world, src, depth + 1)
        return lines
    if (fact, RDF.type, AGK.SkillFailure) in world.graph(ASSERTED):
        act = g.value(fact, PROV.wasGeneratedBy)
        skill = _skill_name(world, world.graph(ASSERTED).value(fact, AGK.failedSkill))
        target = _name(world, world.graph(ASSERTED).value(fact, AGK.failedTarget))
        places = sorted(_name(world, p) for p in world.graph(ASSERTED).objects(fact, AGK.failedAt))
        robot = _name(world, g.value(fact, PROV.wasAttributedTo))
        when = g.value(fact, PROV.generatedAtTime)
        return [f"{pad}failure: {skill} on {target} with the robot at {', '.join(places) or 'no known object'} "
                f"({when}): generated by the failed execution {_local(act)} of {robot}"]
    return [f"{pad}{fact}"]


def _local(iri: Node | None) -> str:
    text = str(iri)
    return text.split("/id/", 1)[-1] if "/id/" in text else text


def explain(world: WorldModel, source: str, target: str, kind: str = "topographic") -> str:
    """The explanation of one relation as text."""
    return "\n".join(explain_lines(world, source, target, kind))
