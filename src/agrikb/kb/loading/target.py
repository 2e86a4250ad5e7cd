"""What the world-file loaders need of a world model: the seam between them and
:class:`agrikb.kb.world.WorldModel`, which implements it (and calls the loaders from its ``load``)."""

from __future__ import annotations

from collections.abc import Iterable
from contextlib import AbstractContextManager
from typing import Protocol

import numpy as np
from rdflib import Graph, URIRef
from rdflib.term import Node

from ..provenance import Clock, Origin, OriginKind
from ..reasoning import Reasoner
from ..relations import Relation
from ..store import Store
from ..terms import Triple


class LoadTarget(Protocol):
    """A world model as a loader writes into it."""

    store: Store
    clock: Clock
    reasoner: Reasoner
    writer: str | None

    @property
    def in_transaction(self) -> bool: ...
    def transaction(self) -> AbstractContextManager[None]: ...
    def graph(self, name: URIRef) -> Graph: ...
    def has_object(self, name: str) -> bool: ...
    def name(self, iri: Node) -> str: ...
    def is_subclass(self, cls: Node, ancestor: URIRef, extra: Graph | None = None) -> bool: ...
    def relation(self, source: str, target: str, kind: str = ...) -> Relation | None: ...
    def connect(self, a: str, b: str, *, attached: bool = ..., origin: Origin | None = ...) -> Relation: ...
    def assert_facts(self, asserted: Iterable[Triple], provenance: Iterable[Triple] = ...) -> None: ...
    def record_value(self, relation: URIRef, vector: np.ndarray | None, origin: Origin,
                     covariance: np.ndarray | None = ...) -> URIRef: ...
    def robot_of(self, execution: URIRef) -> URIRef | None: ...
    def prior_covariance(self, origin: OriginKind) -> np.ndarray: ...
    def invalidate_inference(self) -> None: ...
    def mark_inferred(self) -> None: ...


__all__ = ["LoadTarget"]
