"""The validator seam: SHACL checks of one focus node against one shape, reported in words.

pyshacl is the validator. A check names its focus node and its shape, so the cost is that of the
nodes a decision touches, not of the whole greenhouse. The shape is aimed at the focus node with a
``sh:targetNode`` added for the duration of the check, so the shapes graph given must declare no
targets of its own. (pyshacl's ``use_shapes`` and ``focus_nodes`` options are not used for this:
measured with pyshacl 0.40, the first leaves shapes reached through ``sh:node`` unloaded and the
second also filters the value nodes of nested shapes, and both then report a false conformance.)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from pyshacl import validate
from rdflib import RDF, Graph, URIRef
from rdflib.namespace import SH
from rdflib.term import Node

from .errors import AgrikbError, InputError


@dataclass(frozen=True)
class Report:
    """Whether the focus node conforms, and each failed condition in words."""

    conforms: bool
    failures: tuple[str, ...] = field(default=())

    def __bool__(self) -> bool:
        return self.conforms


def _validate(data: Graph, shapes: Graph, **options: object) -> tuple[bool, Graph]:
    try:
        conforms, results, _ = validate(data, shacl_graph=shapes, inference="none", **options)
    except AgrikbError:
        raise
    except Exception as e:  # pyshacl raises its own and rdflib's errors for malformed shapes
        raise InputError(f"shapes: cannot validate with them: {type(e).__name__}: {e}") from None
    return conforms, results


def _messages(results: Graph, shapes: Graph) -> list[str]:
    """The messages a person can read: those the shapes wrote themselves, else pyshacl's own."""
    own, generic = [], []
    for result in results.subjects(RDF.type, SH.ValidationResult):
        source = results.value(result, SH.sourceShape)
        for m in results.objects(result, SH.resultMessage):
            bucket = own if source is not None and (source, SH.message, None) in shapes else generic
            if str(m) not in bucket:
                bucket.append(str(m))
    return sorted(own) or sorted(generic) or ["the shape does not hold"]


def check(data: Graph, shapes: Graph, focus: Node, shape: URIRef) -> Report:
    """Validate the ``focus`` node of ``data`` against ``shape`` of ``shapes``."""
    aim = (shape, SH.targetNode, focus)
    added = aim not in shapes
    shapes.add(aim)
    try:
        conforms, results = _validate(data, shapes)
    finally:
        if added:
            shapes.remove(aim)
    if conforms:
        return Report(True)
    return Report(False, tuple(_messages(results, shapes)))


def check_targets(data: Graph, shapes: Graph, focus: Sequence[Node] | None = None) -> Report:
    """Validate ``data`` against the targets the ``shapes`` declare (integrity shapes), only for
    the ``focus`` nodes when given (an empty list checks nothing); each failure names its node. The
    shapes must not nest shapes (``sh:node``, ``sh:qualifiedValueShape``, logical constraints) when
    ``focus`` is given."""
    if focus is not None and not focus:
        return Report(True)
    conforms, results = _validate(data, shapes, focus_nodes=list(focus) if focus is not None else None)
    if conforms:
        return Report(True)
    lines = []
    # Only the report's own results: nested shapes' results hang under sh:detail and name other nodes.
    for report in results.subjects(RDF.type, SH.ValidationReport):
        for result in results.objects(report, SH.result):
            node = results.value(result, SH.focusNode)
            for m in results.objects(result, SH.resultMessage):
                line = f"{node}: {m}"
                if line not in lines:
                    lines.append(line)
    return Report(False, tuple(sorted(lines)))
