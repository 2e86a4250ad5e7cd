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
    :mod:`agrikb.kb.outbox`). A disk store or a dataset left by an import that never
    finished is refused, or with ``drop_incomplete`` emptied of it."""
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
    url, given, chunk, outbox = _settings_of(parsed.where)
    mirror = MirrorStore(SparqlEndpoint(url, timeout=timeout or given or 5.0), dataset, drop_incomplete=drop_incomplete,
                         outbox=Outbox(outbox) if outbox else None, chunk=chunk)
    return mirror


def _settings_of(url: str) -> tuple[str, float | None, int | None, str | None]:
    """``url`` without its ``timeout``, ``chunk`` and ``outbox`` query parameters, and those
    parameters (seconds; statements a request; a file)."""
    parts = urlsplit(url)
    query = parse_qsl(parts.query, keep_blank_values=True)
    given = {k: v for k, v in query if k in ("timeout", "chunk", "outbox")}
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
    if "outbox" in given and not given["outbox"]:
        raise InputError(f"{url}: outbox must name a file")
    if not given:
        return url, None, None, None
    rest = urlencode([(k, v) for k, v in query if k not in given])
    return (urlunsplit((parts.scheme, parts.netloc, parts.path, rest, parts.fragment)), seconds, chunk,
            given.get("outbox"))
