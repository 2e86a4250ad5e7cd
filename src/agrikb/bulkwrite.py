"""Writing many quads into an Oxigraph store at once (a greenhouse file, a full closure).

Oxigraph's memory store indexes a quad in 3-4 us, Python prepares one in about 1 us:
:class:`QuadWriter` turns the triples it is handed into N-Quads chunks in a second thread, whose
``Store.load`` runs without the GIL, so indexing overlaps with what the calling thread does next
on two cores (measured on 1.27 million quads: ``load`` 3.9 s alone, 5.3 s beside a busy Python
thread; ``bulk_load`` was slower there, 6.4 s). The chunks are made in that thread too, one at a
time, so the caller never waits for the indexing until :meth:`QuadWriter.close` and no backlog of
text piles up in memory. Quads with a blank node keep their identity only within one Python object,
so they are added directly at the end.
"""

from __future__ import annotations

import gc
import queue
import threading
from collections.abc import Iterable, Iterator
from contextlib import contextmanager, suppress
from types import TracebackType
from typing import Any

import pyoxigraph as ox

CHUNK = 100_000  # quads per N-Quads chunk: large enough to amortise a call, small enough to overlap


class QuadWriter:
    """Quads added here are in ``store`` once :meth:`close` (or the ``with`` block) returns.

    Not a transaction: meant for a store no one reads meanwhile, and for writes checked beforehand.
    Lists handed to :meth:`add_triples` are read later, in the writing thread: they must not change
    until :meth:`close`.
    """

    def __init__(self, store: Any) -> None:
        self._store = store
        self._lines: list[str] = []
        self._blank: list[ox.Quad] = []
        # N-Quads text, or (triples, graph) still to be turned into it.
        self._jobs: queue.Queue[bytes | tuple[Iterable[tuple[Any, Any, Any]], ox.NamedNode] | None] = queue.Queue()
        self._error: BaseException | None = None
        self._lazy = 0
        self._counted = 0
        self._thread = threading.Thread(target=self._index, name="agrikb-quad-writer", daemon=True)
        self._thread.start()

    @property
    def written(self) -> int:
        """How many quads were handed over (complete once :meth:`close` returned)."""
        return self._counted + self._lazy

    def _index(self) -> None:
        while (job := self._jobs.get()) is not None:
            if self._error is not None:
                continue
            try:
                chunks = [job] if isinstance(job, bytes) else self._chunks(*job)
                for chunk in chunks:
                    self._store.load(chunk, format=ox.RdfFormat.N_QUADS)
            except BaseException as e:  # handed to the writing thread by close()
                self._error = e

    def _chunks(self, triples: Iterable[tuple[Any, Any, Any]], graph: ox.NamedNode) -> Iterator[bytes]:
        name, lines, blank = str(graph), [], ox.BlankNode
        for s, p, o in triples:
            self._lazy += 1
            if isinstance(s, blank) or isinstance(o, blank):
                self._blank.append(ox.Quad(s, p, o, graph))
                continue
            lines.append(f"{s} {p} {o} {name}")
            if len(lines) >= CHUNK:
                lines.append("")
                yield " .\n".join(lines).encode("utf-8")
                lines = []
        if lines:
            lines.append("")
            yield " .\n".join(lines).encode("utf-8")

    def add(self, q: ox.Quad) -> None:
        """Write one quad."""
        if isinstance(q.subject, ox.BlankNode) or isinstance(q.object, ox.BlankNode) or isinstance(
                q.graph_name, ox.BlankNode):
            self._blank.append(q)
        else:
            self._lines.append(str(q))
            if len(self._lines) >= CHUNK:
                self._flush()
        self._counted += 1

    def extend(self, quads: Iterable[ox.Quad]) -> None:
        """Write quads."""
        for q in quads:
            self.add(q)

    def add_triples(self, triples: Iterable[tuple[Any, Any, Any]], graph: ox.NamedNode) -> None:
        """Write triples of pyoxigraph terms into the named graph ``graph``; returns at once, the
        writing thread reads them."""
        self._flush()
        self._jobs.put((triples, graph))

    def _flush(self) -> None:
        if self._lines:
            self._lines.append("")
            self._jobs.put(" .\n".join(self._lines).encode("utf-8"))
            self._lines = []

    def close(self) -> None:
        """Wait until every quad is in the store; re-raises what the indexing thread met (again on
        a second call). An interrupt meanwhile is raised once the chunks in flight have landed, so
        that what follows sees the store as it will stay."""
        if self._thread.is_alive():
            interrupt = None
            try:
                self._flush()
                self._jobs.put(None)
            finally:
                while self._thread.is_alive():
                    try:
                        self._thread.join()
                    except BaseException as e:  # noqa: BLE001 - raised below, once the thread is done
                        interrupt = interrupt or e
            if self._blank:
                self._store.extend(self._blank)
                self._blank = []
            if interrupt is not None:
                raise interrupt
        if self._error is not None:
            raise self._error

    def __enter__(self) -> QuadWriter:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        if error is None:
            self.close()
            return
        with suppress(BaseException):  # the block's own exception is the one to see, not the writer's
            self.close()


@contextmanager
def paused_gc() -> Iterator[None]:
    """No cyclic garbage collection meanwhile: building millions of small objects (terms, tuples)
    otherwise triggers collections that walk all of them again and again (measured: a list of 1.27
    million parsed quads took 4.7 s with the collector, 1.4 s without)."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()
