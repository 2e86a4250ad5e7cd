"""Deciding what to do: the query machine, the planner and its formulas, PDDL export, and the
:class:`Executor` seam through which the machine runs skills (the simulator is one executor)."""

from .executor import Executor, Outcome

__all__ = ["Executor", "Outcome"]
