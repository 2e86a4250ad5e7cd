"""The reasoner seam: what follows from the asserted facts under the ontology's OWL 2 RL axioms.

:func:`owlrl_closure` is the reference reasoner (owlrl). Any function with its signature can be
passed to :class:`agrikb.world.WorldModel` instead, without touching callers.
"""

from __future__ import annotations

from collections.abc import Callable

import owlrl
from rdflib import OWL, RDFS, Graph, Literal
from rdflib.namespace import DCTERMS, SKOS

from .store import Triple

Reasoner = Callable[[Graph, Graph], set[Triple]]

# Annotations change no entailment; leaving them out spares the reasoner their literals.
_ANNOTATIONS = {RDFS.label, RDFS.comment, SKOS.definition, DCTERMS.description, OWL.versionInfo}


def _logical(tbox: Graph) -> Graph:
    g = Graph()
    for t in tbox:
        if t[1] not in _ANNOTATIONS:
            g.add(t)
    return g


def owlrl_closure(tbox: Graph, abox: Graph) -> set[Triple]:
    """The OWL 2 RL consequences about the abox's resources, without what was already asserted.

    Only triples about resources that the abox describes are kept (not the closure of the ontology
    itself), and trivial ones (``x owl:sameAs x``) are dropped.
    """
    g = _logical(tbox)
    for t in abox:
        g.add(t)
    owlrl.DeductiveClosure(owlrl.OWLRL_Semantics, axiomatic_triples=False,
                           datatype_axioms=False).expand(g)
    subjects = set(abox.subjects())
    kept: set[Triple] = set()
    for s, p, o in g:
        if s not in subjects or (s, p, o) in abox or isinstance(s, Literal):
            continue
        if p == OWL.sameAs and s == o:
            continue
        kept.add((s, p, o))
    return kept
