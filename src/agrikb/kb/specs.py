"""Store specs: which store a spec string names (``memory``, ``memory:rdflib``, ``disk:PATH``,
``sparql:URL``), and that store opened (:func:`open_store`)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from urllib.parse import parse_qsl, quote, urlencode, urlsplit, urlunsplit

from ..errors import InputError
from .backends import OxigraphFile, SparqlEndpoint
from .disk import DiskStore, refuse_unfinished
from .outbox import Outbox
from .store import MemoryStore, MirrorStore, OxigraphMemoryStore, Store


class StoreKind(StrEnum):
    """Where a world model's quads live."""

    MEMORY = "memory"
    DISK = "disk"
    SPARQL = "sparql"


@dataclass(frozen=True)
class StoreSpec:
    """A store spec string read: ``memory``, ``memory:oxigraph``, ``memory:rdflib``, ``disk:PATH``
    or ``sparql:URL``.

    >>> StoreSpec.parse("disk:/var/lib/agrikb")
    StoreSpec(kind=<StoreKind.DISK: 'disk'>, where='/var/lib/agrikb')
    """

    kind: StoreKind
    where: str = ""

    @classmethod
    def parse(cls, spec: str) -> StoreSpec:
        """The spec ``spec`` names, or :class:`InputError` saying which specs there are."""
        kind, _, where = spec.partition(":")
        if kind == StoreKind.MEMORY and where in ("", "oxigraph", "rdflib") or (
                kind in (StoreKind.DISK, StoreKind.SPARQL) and where):
            return cls(StoreKind(kind), where)
        raise InputError(f"unknown store {spec!r}; expected memory, memory:oxigraph, memory:rdflib, disk:PATH "
                         "or sparql:URL")

    def directory(self, dataset: str | None = None) -> Path | None:
        """The directory of a disk store (of ``dataset`` in it, if given); None for other stores."""
        if self.kind != StoreKind.DISK:
            return None
        return Path(self.where) / quote(dataset, safe="") if dataset else Path(self.where)


def open_store(spec: str = "memory", *, dataset: str | None = None, create: bool = False,
               timeout: float | None = None, drop_incomplete: bool = False) -> Store:
    """The store a spec names: ``memory`` (Oxigraph in memory, the default; also ``memory:oxigraph``),
    ``memory:rdflib`` (rdflib's store and SPARQL engine, the reference), ``disk:PATH`` or ``sparql:URL``.
    A disk store (or a dataset of one) that does not exist is created only with ``create``. A SPARQL
    server's requests time out after ``timeout`` seconds, or the URL's own ``?timeout=SECONDS``
    (default 5); a transaction larger than the URL's ``?chunk=STATEMENTS`` (default 20,000) goes to
    it in parts of that many statements; with ``?outbox=FILE``, a transaction the server does not
    take (it does not answer) waits in that file and is committed when it answers again (see
    :mod:`agrikb.kb.outbox`); with ``?view=DIR``, the view's copy of the world is an Oxigraph
    database in that directory instead of memory (see :func:`agrikb.kb.store.open_view`). A disk
    store or a dataset left by an import that never finished is refused, or with
    ``drop_incomplete`` emptied of it."""
    parsed = StoreSpec.parse(spec)
    if parsed.kind == StoreKind.MEMORY:
        return MemoryStore() if parsed.where == "rdflib" else OxigraphMemoryStore()
    path = parsed.directory(dataset)
    if path is not None:
        if path.is_dir() and not os.access(path, os.W_OK):  # read in whole, its closure computed here
            backend = OxigraphFile(path, read_only=True)
            try:
                refuse_unfinished(backend.store, path)
            except InputError:
                backend.close()
                raise
            return MirrorStore(backend)
        return DiskStore(path, create=create, drop_incomplete=drop_incomplete)
    s = _settings_of(parsed.where)
    return MirrorStore(SparqlEndpoint(s.url, timeout=timeout or s.timeout or 5.0), dataset,
                       drop_incomplete=drop_incomplete, outbox=Outbox(s.outbox) if s.outbox else None, chunk=s.chunk,
                       view=s.view)


@dataclass(frozen=True)
class _Settings:
    """A ``sparql:`` spec's URL without agrikb's own query parameters, and those parameters."""

    url: str
    timeout: float | None = None  # seconds
    chunk: int | None = None  # statements a request
    outbox: str | None = None  # a file
    view: str | None = None  # a directory


def _settings_of(url: str) -> _Settings:
    """``url`` without its ``timeout``, ``chunk``, ``outbox`` and ``view`` query parameters, and
    those parameters."""
    parts = urlsplit(url)
    query = parse_qsl(parts.query, keep_blank_values=True)
    given = {k: v for k, v in query if k in ("timeout", "chunk", "outbox", "view")}
    seconds = chunk = None
    if "timeout" in given:
        try:
            seconds = float(given["timeout"])
        except ValueError:
            seconds = float("nan")
        if not math.isfinite(seconds) or seconds <= 0:
            raise InputError(f"{url}: timeout must be a positive number of seconds, got {given['timeout']!r}")
    if "chunk" in given:
        text = given["chunk"]
        if not text.isdigit() or int(text) < 1:
            raise InputError(f"{url}: chunk must be a positive whole number of statements, got {text!r}")
        chunk = int(text)
    for key, what in (("outbox", "a file"), ("view", "a directory")):
        if key in given and not given[key]:
            raise InputError(f"{url}: {key} must name {what}")
    if not given:
        return _Settings(url)
    rest = urlencode([(k, v) for k, v in query if k not in given])
    return _Settings(urlunsplit((parts.scheme, parts.netloc, parts.path, rest, parts.fragment)), seconds, chunk,
                     given.get("outbox"), given.get("view"))
