"""The store seam: where the world model's quads live and how they are read, written and queried.

The world model talks only to a :class:`Store`; swapping rdflib's in-memory dataset for a persistent
or remote store changes this module, not its callers. Writes are grouped in transactions: if
anything inside raises, every quad written since the transaction began is undone.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import Protocol

from rdflib import Dataset, Graph, URIRef
from rdflib.plugins.sparql import prepareQuery
from rdflib.plugins.sparql.sparql import Query
from rdflib.query import Result
from rdflib.term import Node

Triple = tuple[Node, Node, Node]


class Store(Protocol):
    """What the world model needs from a quad store."""

    def graph(self, name: URIRef) -> Graph: ...
    def add(self, name: URIRef, triples: Iterable[Triple]) -> None: ...
    def remove(self, name: URIRef, triples: Iterable[Triple]) -> None: ...
    def replace(self, name: URIRef, triples: Iterable[Triple]) -> None: ...
    def query(self, text: str, bindings: dict[str, Node] | None = None) -> Result: ...
    def transaction(self) -> Iterator[None]: ...
    def dataset(self) -> Dataset: ...


class MemoryStore:
    """rdflib's in-memory dataset; queries see the union of all named graphs as default graph."""

    def __init__(self) -> None:
        self._ds = Dataset(default_union=True)
        self._journal: list[tuple[str, URIRef, Triple]] | None = None
        self._prepared: dict[str, Query] = {}

    def dataset(self) -> Dataset:
        return self._ds

    def graph(self, name: URIRef) -> Graph:
        return self._ds.graph(name)

    def add(self, name: URIRef, triples: Iterable[Triple]) -> None:
        g = self._ds.graph(name)
        for t in triples:
            if self._journal is not None and t not in g:
                self._journal.append(("add", name, t))
            g.add(t)

    def remove(self, name: URIRef, triples: Iterable[Triple]) -> None:
        g = self._ds.graph(name)
        for t in list(triples):
            if self._journal is not None and t in g:
                self._journal.append(("remove", name, t))
            g.remove(t)

    def replace(self, name: URIRef, triples: Iterable[Triple]) -> None:
        """Make the named graph hold exactly these triples."""
        g = self._ds.graph(name)
        new = set(triples)
        old = set(g)
        self.remove(name, old - new)
        self.add(name, new - old)

    def query(self, text: str, bindings: dict[str, Node] | None = None) -> Result:
        prepared = self._prepared.get(text)
        if prepared is None:
            prepared = prepareQuery(text)
            if len(self._prepared) < 256:
                self._prepared[text] = prepared
        return self._ds.query(prepared, initBindings=bindings or {})

    @contextmanager
    def transaction(self) -> Iterator[None]:
        """Group writes; on an exception undo them all, so the store is as it was."""
        if self._journal is not None:  # nested: the outer transaction owns the rollback
            yield
            return
        self._journal = []
        try:
            yield
        except BaseException:
            for op, name, t in reversed(self._journal):
                g = self._ds.graph(name)
                if op == "add":
                    g.remove(t)
                else:
                    g.add(t)
            raise
        finally:
            self._journal = None
