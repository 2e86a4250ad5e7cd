"""Where a persistent or shared world model lives: an Oxigraph database on disk, or a SPARQL server.

A backend only stores quads; the world model works on a local copy (see
:class:`agrikb.kb.store.MirrorStore`) and sends each transaction to the backend as one SPARQL 1.1
update, which both Oxigraph and any SPARQL 1.1 server apply atomically. The update deletes what the
transaction removed only where it is still there (``DELETE ... INSERT ... WHERE``) and leaves a
commit marker; a missing marker afterwards means another writer changed those triples first.
"""

from __future__ import annotations

import json
import os
import time
import urllib.error
import urllib.parse
import urllib.request
import uuid
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, Protocol

from rdflib import BNode, Literal, URIRef
from rdflib.term import Identifier, Node

from ..errors import AgrikbError, ConflictError, InputError, StoreUnavailableError, StoreWriteError
from .terms import Triple, from_oxigraph, literal

COMMITTED = URIRef("urn:agrikb:committed")


class Backend(Protocol):
    """The quad store behind a mirror."""

    shared: bool

    def triples(self, graph: URIRef) -> Iterator[Triple]: ...
    def count(self, graphs: Sequence[URIRef]) -> int: ...
    def update(self, text: str) -> None: ...
    def ask(self, text: str) -> bool: ...
    def select(self, text: str) -> list[dict[str, Identifier]]: ...
    def close(self) -> None: ...


def _n3(term: Node) -> str:
    if isinstance(term, BNode):
        raise AgrikbError("blank nodes cannot be shared through a backend; world files are skolemized on load")
    return term.n3()


def _block(graph: URIRef, triples: Iterable[Triple]) -> str:
    body = " ".join(f"{_n3(s)} {_n3(p)} {_n3(o)} ." for s, p, o in triples)
    return f"GRAPH {_n3(graph)} {{ {body} }}" if body else ""


def guarded_update(removes: dict[URIRef, list[Triple]], adds: dict[URIRef, list[Triple]],
                   marker: URIRef, commits: URIRef, absent: Sequence[str] = ()) -> str:
    """One SPARQL update: delete ``removes`` and insert ``adds`` only if every removed triple is still
    there and no pattern of ``absent`` (SPARQL group graph patterns) has a match, and record
    ``marker`` in the ``commits`` graph when it happened."""
    deleted = " ".join(_block(g, ts) for g, ts in removes.items() if ts)
    inserted = " ".join(_block(g, ts) for g, ts in adds.items() if ts)
    inserted += f" GRAPH {_n3(commits)} {{ {_n3(marker)} {_n3(COMMITTED)} true . }}"
    guards = " ".join(f"FILTER NOT EXISTS {{ {pattern} }}" for pattern in absent)
    return f"DELETE {{ {deleted} }} INSERT {{ {inserted} }} WHERE {{ {deleted} {guards} }}"


def values_block(variables: Sequence[str], rows: Iterable[Sequence[Node]]) -> str:
    """A SPARQL ``VALUES`` block of ``rows`` (RDF terms, no blank nodes) for ``variables``."""
    body = " ".join("(" + " ".join(_n3(t) for t in row) + ")" for row in rows)
    return f"VALUES ({' '.join('?' + v for v in variables)}) {{ {body} }}"


def commit(backend: Backend, removes: dict[URIRef, list[Triple]], adds: dict[URIRef, list[Triple]],
           commits: URIRef, absent: Sequence[str] = ()) -> None:
    """Apply one transaction to ``backend`` atomically, or raise :class:`ConflictError`: when a
    triple it removes is gone, or a pattern of ``absent`` has a match (another writer made first
    what this one makes).

    The commit marker stays in the ``commits`` graph: their number only grows, so it tells other
    writers' views that something changed."""
    marker = URIRef(f"urn:agrikb:commit:{uuid.uuid4()}")
    ask = f"ASK {{ GRAPH {_n3(commits)} {{ {_n3(marker)} ?p ?o }} }}"
    try:
        backend.update(guarded_update(removes, adds, marker, commits, absent))
    except StoreUnavailableError as e:
        if not e.sent:
            raise  # it never reached the server: nothing was written
        try:  # it may have been applied: the marker says whether it was
            if backend.ask(ask):
                return
        except StoreUnavailableError:
            pass
        raise StoreUnavailableError(f"{e}; its commit marker is not there yet, so it is not known whether it was "
                                    "applied: reopen the world model to see what was committed", sent=True) from None
    try:
        applied = backend.ask(ask)
    except StoreUnavailableError as e:
        raise StoreUnavailableError(f"the update was sent but could not be confirmed ({e}); reopen the world "
                                    "model to see what was committed", sent=True) from None
    if not applied:
        raise ConflictError("another writer changed the same facts first; the transaction was not applied")


class OxigraphFile:
    """An Oxigraph database in a directory (RocksDB): persistent and transactional, one process.

    A missing directory is created only when ``create`` says so (a read of a mistyped path is an
    error, not a new empty store). A directory this process cannot write, or ``read_only``, is opened
    read-only: queries work, an update is an :class:`InputError`.
    """

    shared = False

    def __init__(self, path: str | Path, *, create: bool = False, read_only: bool = False) -> None:
        import pyoxigraph as ox

        self.path = Path(path)
        if not self.path.exists() and not create:
            raise InputError(f"{path}: no such disk store; `agrikb load --store disk:{path} FILE` creates one")
        if self.path.exists() and not self.path.is_dir():
            raise InputError(f"{path}: not a directory, so not an Oxigraph store")
        self.read_only = read_only or (self.path.is_dir() and not os.access(self.path, os.W_OK))
        try:
            if self.read_only:
                self._store = ox.Store.read_only(str(self.path))
            else:
                self.path.mkdir(parents=True, exist_ok=True)
                self._store = ox.Store(str(self.path))
        except OSError as e:
            raise InputError(f"{path}: cannot open the Oxigraph store: {e}") from None

    @property
    def store(self) -> Any:
        """The pyoxigraph store itself."""
        return self._store

    def triples(self, graph: URIRef) -> Iterator[Triple]:
        import pyoxigraph as ox

        for q in self._store.quads_for_pattern(None, None, None, ox.NamedNode(str(graph))):
            yield from_oxigraph(q.subject), from_oxigraph(q.predicate), from_oxigraph(q.object)

    def count(self, graphs: Sequence[URIRef]) -> int:
        return sum(1 for g in graphs for _ in self.triples(g))

    def update(self, text: str) -> None:
        if self.read_only:
            raise InputError(f"{self.path}: the disk store is open read-only; nothing was written")
        try:
            self._store.update(text)  # one RocksDB transaction: committed whole or not at all
        except OSError as e:
            raise StoreWriteError(f"{self.path}: cannot write the disk store ({str(e).splitlines()[0]}); the "
                                  "transaction was not committed") from None

    def ask(self, text: str) -> bool:
        return bool(self._store.query(text))

    def select(self, text: str) -> list[dict[str, Identifier]]:
        import pyoxigraph as ox

        result = self._store.query(text)
        if not isinstance(result, ox.QuerySolutions):
            raise InputError(f"{self.path}: expected a SELECT query, got {text!r}")
        names = [v.value for v in result.variables]
        return [{n: from_oxigraph(row[n]) for n in names if row[n] is not None} for row in result]

    def close(self) -> None:
        if not self.read_only:
            self._store.flush()
        del self._store


def _from_json(binding: dict) -> Identifier:
    kind, value = binding["type"], binding["value"]
    if kind == "uri":
        return URIRef(value)
    if kind == "bnode":
        return BNode(value)
    if "xml:lang" in binding:
        return Literal(value, lang=binding["xml:lang"])
    return literal(value, binding.get("datatype"))


def _refused(error: Exception | None) -> bool:
    """Whether a request failed before anything reached the server (the connection was refused)."""
    reason = error.reason if isinstance(error, urllib.error.URLError) else error
    return isinstance(reason, ConnectionRefusedError)


class SparqlEndpoint:
    """Any SPARQL 1.1 Query/Update protocol endpoint, shared by several writers.

    ``url`` is the query endpoint (``.../query``) or the server's base URL; the update endpoint is
    ``.../update`` beside it unless given. Each request has a timeout; connection failures and
    server errors are retried with exponential backoff, then reported as
    :class:`StoreUnavailableError`.
    """

    shared = True

    def __init__(self, url: str, update_url: str | None = None, *, timeout: float = 5.0,
                 retries: int = 3, backoff: float = 0.2) -> None:
        parsed = urllib.parse.urlparse(url)
        if parsed.scheme not in ("http", "https") or not parsed.netloc:
            raise InputError(f"{url}: not an http(s) URL of a SPARQL endpoint")
        base = url.rstrip("/")
        if base.endswith("/query"):
            self.query_url, root = base, base[: -len("/query")]
        elif base.endswith("/sparql"):
            self.query_url, root = base, base[: -len("/sparql")]
        else:
            self.query_url, root = base + "/query", base
        self.update_url = update_url or root + "/update"
        self.timeout, self.retries, self.backoff = timeout, retries, backoff

    def _request(self, url: str, data: bytes, content_type: str, accept: str | None = None, *,
                 update: bool = False) -> bytes:
        """POST ``data``; a refused connection is retried (nothing reached the server), and so is a
        query that timed out or failed on the server; an update that may have reached the server is
        not sent again (it may be large, and may have been applied): :class:`StoreUnavailableError`
        with ``sent`` says so at once."""
        headers = {"Content-Type": content_type}
        if accept:
            headers["Accept"] = accept
        last: Exception | None = None
        for attempt in range(self.retries):
            if attempt:
                time.sleep(self.backoff * 2 ** (attempt - 1))
            try:
                req = urllib.request.Request(url, data=data, headers=headers, method="POST")
                with urllib.request.urlopen(req, timeout=self.timeout) as resp:
                    return resp.read()
            except urllib.error.HTTPError as e:
                if e.code < 500:
                    detail = e.read().decode("utf-8", "replace")[:300]
                    raise AgrikbError(f"{url}: the server refused the request ({e.code}): {detail}") from None
                last = e
            except (urllib.error.URLError, OSError) as e:  # refused, reset, timed out
                last = e
            if update and not _refused(last):
                raise StoreUnavailableError(f"{url}: no answer within {self.timeout:g} s ({type(last).__name__}: "
                                            f"{last}); the update may have reached the server", sent=True)
        written = "; nothing was written" if update else ""
        raise StoreUnavailableError(f"{url}: no answer after {self.retries} tries ({type(last).__name__}: {last})"
                                    f"{written}")

    def _query(self, text: str) -> dict:
        raw = self._request(self.query_url, text.encode(), "application/sparql-query",
                            "application/sparql-results+json")
        return json.loads(raw)

    def triples(self, graph: URIRef) -> Iterator[Triple]:
        for row in self.select(f"SELECT ?s ?p ?o WHERE {{ GRAPH {_n3(graph)} {{ ?s ?p ?o }} }}"):
            yield row["s"], row["p"], row["o"]

    def count(self, graphs: Sequence[URIRef]) -> int:
        total = 0
        for g in graphs:
            rows = self.select(f"SELECT (COUNT(*) AS ?n) WHERE {{ GRAPH {_n3(g)} {{ ?s ?p ?o }} }}")
            total += int(rows[0]["n"]) if rows else 0
        return total

    def update(self, text: str) -> None:
        self._request(self.update_url, text.encode(), "application/sparql-update", update=True)

    def ask(self, text: str) -> bool:
        return bool(self._query(text)["boolean"])

    def select(self, text: str) -> list[dict[str, Identifier]]:
        data = self._query(text)
        return [{k: _from_json(v) for k, v in b.items()} for b in data["results"]["bindings"]]

    def close(self) -> None:
        pass
