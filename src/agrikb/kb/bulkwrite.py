"""Writing many quads into an Oxigraph store at once (a greenhouse file, a full closure).

Oxigraph's memory store takes longer to index a quad than Python takes to prepare one:
:class:`QuadWriter` hands N-Quads chunks to a second thread whose ``Store.load`` runs without the
GIL, so the two overlap on two cores (``Store.load`` beside a busy Python thread was found faster
than ``bulk_load``; ``python -m bench`` measures the load against Oxigraph alone). Quads with a
blank node keep their identity only within one Python object, so they are added directly at the end.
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
    ``bulk``: index each chunk with Oxigraph's bulk loader, which an on-disk (RocksDB) store takes
    several times faster than its transactional load (a memory store the other way round;
    ``python -m bench.disk`` measures an import into both).
    """

    def __init__(self, store: Any, *, bulk: bool = False) -> None:
        self._store = store
        self._bulk = bulk
        self._lines: list[str] = []
        self._blank: list[ox.Quad] = []
        self._chunks: queue.Queue[bytes | None] = queue.Queue(maxsize=2)
        self._error: BaseException | None = None
        self.written = 0
        self._thread = threading.Thread(target=self._index, name="agrikb-quad-writer", daemon=True)
        self._thread.start()

    def _index(self) -> None:
        while (chunk := self._chunks.get()) is not None:
            if self._error is None:
                try:
                    if self._bulk:
                        self._store.bulk_load(chunk, format=ox.RdfFormat.N_QUADS)
                    else:
                        self._store.load(chunk, format=ox.RdfFormat.N_QUADS)
                except BaseException as e:  # handed to the writing thread by close()
                    self._error = e

    def add(self, q: ox.Quad) -> None:
        """Write one quad."""
        if isinstance(q.subject, ox.BlankNode) or isinstance(q.object, ox.BlankNode) or isinstance(
                q.graph_name, ox.BlankNode):
            self._blank.append(q)
        else:
            self._lines.append(str(q))
            if len(self._lines) >= CHUNK:
                self._flush()
        self.written += 1

    def extend(self, quads: Iterable[ox.Quad]) -> None:
        """Write quads."""
        for q in quads:
            self.add(q)

    def add_triples(self, triples: Iterable[tuple[Any, Any, Any]], graph: ox.NamedNode) -> None:
        """Write triples of pyoxigraph terms into the named graph ``graph``."""
        name, lines, blank = str(graph), self._lines, ox.BlankNode
        for s, p, o in triples:
            if isinstance(s, blank) or isinstance(o, blank):
                self._blank.append(ox.Quad(s, p, o, graph))
            else:
                lines.append(f"{s} {p} {o} {name}")
                if len(lines) >= CHUNK:
                    self._flush()
                    lines = self._lines
            self.written += 1

    def _flush(self) -> None:
        if self._lines:
            self._lines.append("")
            self._chunks.put(" .\n".join(self._lines).encode("utf-8"))
            self._lines = []

    def close(self) -> None:
        """Wait until every quad is in the store; re-raises what the indexing thread met (again on
        a second call). An interrupt meanwhile is raised once the chunks in flight have landed, so
        that what follows sees the store as it will stay."""
        if self._thread.is_alive():
            interrupt = None
            try:
                self._flush()
                self._chunks.put(None)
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
    otherwise triggers collections that walk all of them again and again."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()
