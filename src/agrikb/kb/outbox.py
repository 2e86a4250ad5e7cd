"""A shared view's outbox: the transactions it could not commit because its server did not answer,
kept on disk in order until the server is back.

A robot on a Wi-Fi that drops keeps deciding on its view; each transaction it makes meanwhile is
applied to the view and appended here (what it removed and added, by remote graph, as N-Quads), and
:class:`~agrikb.kb.store.MirrorStore` commits them oldest first once the server answers again. The
file is JSON Lines, one transaction a line, each written and flushed to the disk before the
transaction returns, so a robot that restarts finds what it had not committed yet.

    >>> import tempfile, pathlib
    >>> from rdflib import Literal, URIRef
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "outbox.jsonl"
    >>> box = Outbox(path)
    >>> g = URIRef("urn:g")
    >>> _ = box.append({}, {g: [(URIRef("urn:s"), URIRef("urn:p"), Literal("o"))]})
    >>> [len(e.adds[g]) for e in Outbox(path).entries]
    [1]
    >>> box.drop_first(); Outbox(path).entries
    []
"""

from __future__ import annotations

import json
import os
import time
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pyoxigraph as ox
from rdflib import URIRef

from ..errors import InputError
from .feed import encode
from .terms import Triple, from_oxigraph


@dataclass(frozen=True)
class Entry:
    """One queued transaction: what it removes and adds, by remote graph, and when it was queued
    (seconds since the epoch)."""

    id: str
    queued_at: float
    removes: Mapping[URIRef, Sequence[Triple]] = field(default_factory=dict)
    adds: Mapping[URIRef, Sequence[Triple]] = field(default_factory=dict)


def _decode(text: str) -> dict[URIRef, list[Triple]]:
    out: dict[URIRef, list[Triple]] = {}
    for q in ox.parse(text.encode("utf-8"), format=ox.RdfFormat.N_QUADS):
        graph = URIRef(q.graph_name.value)
        out.setdefault(graph, []).append((from_oxigraph(q.subject), from_oxigraph(q.predicate),
                                          from_oxigraph(q.object)))
    return out


class Outbox:
    """The transactions queued in the file ``path`` (created at the first :meth:`append`)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.entries: list[Entry] = []
        if self.path.exists():
            lines = self.path.read_text(encoding="utf-8").splitlines(keepends=True)
            for number, line in enumerate(lines, 1):
                if not line.strip():
                    continue
                try:
                    row = json.loads(line)
                    self.entries.append(Entry(str(row["id"]), float(row["queued_at"]),
                                              _decode(row["removes"]), _decode(row["adds"])))
                except (ValueError, KeyError, TypeError, SyntaxError) as e:
                    if number == len(lines) and not line.endswith("\n"):
                        self._rewrite(lines[:-1])  # a process killed while it wrote its last line: that
                        break  # transaction had not returned, so it never happened
                    raise InputError(f"{self.path}:{number}: not a queued transaction of an agrikb outbox "
                                     f"({type(e).__name__}: {str(e)[:120]}); nothing was sent") from None

    def __len__(self) -> int:
        return len(self.entries)

    def append(self, removes: Mapping[URIRef, Sequence[Triple]], adds: Mapping[URIRef, Sequence[Triple]]) -> Entry:
        """Queue one transaction, on the disk before this returns."""
        entry = Entry(str(uuid.uuid4()), time.time(), {g: list(ts) for g, ts in removes.items() if ts},
                      {g: list(ts) for g, ts in adds.items() if ts})
        line = json.dumps({"id": entry.id, "queued_at": entry.queued_at, "removes": encode(entry.removes),
                           "adds": encode(entry.adds)})
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(line + "\n")
            f.flush()
            os.fsync(f.fileno())
        self.entries.append(entry)
        return entry

    def drop_first(self) -> None:
        """Forget the oldest transaction (it was committed): the file is rewritten in place of the
        old one, atomically."""
        self.entries.pop(0)
        if not self.entries:
            self.path.unlink(missing_ok=True)
            return
        with open(self.path, encoding="utf-8") as f:
            self._rewrite([line for line in f if line.strip()][1:])

    def _rewrite(self, lines: list[str]) -> None:
        """Put ``lines`` in place of the file, atomically, and on the disk."""
        temporary = self.path.with_name(self.path.name + ".tmp")
        with open(temporary, "w", encoding="utf-8") as f:
            f.writelines(lines)
            f.flush()
            os.fsync(f.fileno())
        os.replace(temporary, self.path)
        directory = os.open(self.path.parent, os.O_RDONLY)
        try:
            os.fsync(directory)  # the rename itself on the disk
        finally:
            os.close(directory)
