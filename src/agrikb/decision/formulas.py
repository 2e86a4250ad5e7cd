"""Planning formulas as the data writes them: PDDL-like s-expressions over the abstract state.

``(and (at ?from) (not (blocked ?skill ?target ?from)))``: ``and``, ``or`` and ``not`` over atoms
``(predicate argument ...)``, each argument a ``?variable`` or the name of a planning object. A
formula is parsed once into a small tree (:class:`Atom`, :class:`Op`), which :mod:`agrikb.decision.planning`
turns into unified-planning expressions and evaluates for explanations.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from ..errors import InputError

_TOKEN = re.compile(r"\(|\)|[^\s()]+")
_NAME = re.compile(r"^\??[A-Za-z][A-Za-z0-9_-]*$")


@dataclass(frozen=True)
class Atom:
    """``(predicate argument ...)``; an argument that starts with ``?`` is a variable."""

    predicate: str
    args: tuple[str, ...]

    def __str__(self) -> str:
        return f"({' '.join((self.predicate, *self.args))})"


@dataclass(frozen=True)
class Op:
    """``and``, ``or`` or ``not`` (one part) over sub-formulas."""

    op: str
    parts: tuple[Formula, ...]

    def __str__(self) -> str:
        return f"({' '.join((self.op, *(str(p) for p in self.parts)))})"


Formula = Atom | Op
TRUE = Op("and", ())


def parse(text: str, where: str) -> Formula:
    """Parse one formula; a malformed one is an :class:`InputError` naming ``where``."""
    tokens = _TOKEN.findall(text)
    pos = 0

    def fail(msg: str) -> InputError:
        return InputError(f"{where}: planning formula {text.strip()!r}: {msg}")

    def node() -> Formula:
        nonlocal pos
        if pos >= len(tokens) or tokens[pos] != "(":
            raise fail("expected '('")
        pos += 1
        if pos >= len(tokens) or tokens[pos] in "()":
            raise fail("expected an operator or a predicate after '('")
        head = tokens[pos]
        pos += 1
        if head in ("and", "or", "not"):
            parts = []
            while pos < len(tokens) and tokens[pos] != ")":
                parts.append(node())
            if pos >= len(tokens):
                raise fail("missing ')'")
            pos += 1
            if head == "not" and len(parts) != 1:
                raise fail("'not' takes exactly one formula")
            return Op(head, tuple(parts))
        if not _NAME.match(head) or head.startswith("?"):
            raise fail(f"bad predicate name {head!r}")
        args = []
        while pos < len(tokens) and tokens[pos] != ")":
            if tokens[pos] == "(" or not _NAME.match(tokens[pos]):
                raise fail(f"bad argument {tokens[pos]!r}")
            args.append(tokens[pos])
            pos += 1
        if pos >= len(tokens):
            raise fail("missing ')'")
        pos += 1
        return Atom(head, tuple(args))

    result = node()
    if pos != len(tokens):
        raise fail("text after the formula")
    return result


def conjunction(parts: Iterable[Formula]) -> Formula:
    """``(and ...)`` of the parts, flattened; a single part stands alone."""
    flat: list[Formula] = []
    for p in parts:
        flat.extend(p.parts if isinstance(p, Op) and p.op == "and" else (p,))
    return flat[0] if len(flat) == 1 else Op("and", tuple(flat))


def variables(f: Formula) -> list[str]:
    """The variables of a formula, in order of first appearance."""
    out: list[str] = []

    def walk(g: Formula) -> None:
        if isinstance(g, Atom):
            out.extend(a for a in g.args if a.startswith("?") and a not in out)
        else:
            for p in g.parts:
                walk(p)

    walk(f)
    return out


def substitute(f: Formula, binding: Mapping[str, str]) -> Formula:
    """The formula with variables replaced as ``binding`` says (others stay)."""
    if isinstance(f, Atom):
        return Atom(f.predicate, tuple(binding.get(a, a) for a in f.args))
    return Op(f.op, tuple(substitute(p, binding) for p in f.parts))


def literals(f: Formula, where: str) -> list[tuple[Atom, bool]]:
    """An effect: a conjunction of atoms and negated atoms, as (atom, value) pairs."""
    if isinstance(f, Atom):
        return [(f, True)]
    if f.op == "not" and isinstance(f.parts[0], Atom):
        return [(f.parts[0], False)]
    if f.op == "and":
        return [lit for p in f.parts for lit in literals(p, where)]
    raise InputError(f"{where}: an effect must be a conjunction of atoms and negated atoms, not {f}")


def holds(f: Formula, facts: set[Atom]) -> bool:
    """Whether a ground formula holds in a state given as its true atoms."""
    if isinstance(f, Atom):
        return f in facts
    if f.op == "not":
        return not holds(f.parts[0], facts)
    if f.op == "and":
        return all(holds(p, facts) for p in f.parts)
    return any(holds(p, facts) for p in f.parts)


def support(f: Formula, facts: set[Atom]) -> list[tuple[Atom, bool]]:
    """Why a ground formula holds: the atoms (true) and absent atoms (false) it rests on; for
    ``or``, those of the first part that holds."""
    if isinstance(f, Atom):
        return [(f, True)] if f in facts else []
    if f.op == "not":
        inner = f.parts[0]
        return [(inner, False)] if isinstance(inner, Atom) else []
    if f.op == "and":
        return [s for p in f.parts for s in support(p, facts)]
    for p in f.parts:
        if holds(p, facts):
            return support(p, facts)
    return []


__all__ = ["Atom", "Op", "Formula", "TRUE", "parse", "conjunction", "variables", "substitute", "literals",
           "holds", "support"]
