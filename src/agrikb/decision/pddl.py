"""PDDL export: the planning problem of a scenario's world model, task and skills, as the domain
and problem files another planner can read (written by unified-planning's PDDL writer)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from . import planning
from .machine import QueryMachine


@dataclass(frozen=True)
class Export:
    """Where the files went, and the problem they describe."""

    domain: Path
    problem: Path
    compiled: planning.Compiled


def compile_for(machine: QueryMachine) -> planning.Compiled:
    """The planning problem of a machine's task on its world model, as it is now."""
    domain = machine.domain or planning.Domain(machine.library)
    t = machine.task
    goals = planning.task_goals(machine.world, machine.library, domain, t.iri, t.object, t.desired)
    name = f"{t.name}"
    return planning.compile_problem(machine.world, machine.library, goals, machine.robot, domain, name=name)


def export(machine: QueryMachine, out: str | Path) -> Export:
    """Write ``domain.pddl`` and ``problem.pddl`` for the machine's task into the directory ``out``."""
    from unified_planning.io import PDDLWriter

    compiled = compile_for(machine)
    target = Path(out)
    try:
        target.mkdir(parents=True, exist_ok=True)
        writer = PDDLWriter(compiled.problem)
        domain, problem = target / "domain.pddl", target / "problem.pddl"
        writer.write_domain(str(domain))
        writer.write_problem(str(problem))
    except OSError as e:
        raise InputError(f"{out}: cannot write: {e.strerror or e}") from None
    return Export(domain, problem, compiled)


def read_back(domain: str | Path, problem: str | Path) -> object:
    """Parse a domain and problem file with unified-planning's PDDL reader."""
    from unified_planning.io import PDDLReader

    planning.environment()
    return PDDLReader().parse_problem(str(domain), str(problem))


__all__ = ["Export", "compile_for", "export", "read_back"]
