"""Where a persistent or shared world model lives: an Oxigraph database on disk, or a SPARQL server.

A backend only stores quads; the world model works on a local copy (see
:class:`agrikb.kb.store.MirrorStore`) and sends each transaction to the backend as one SPARQL 1.1
update, which both Oxigraph and any SPARQL 1.1 server apply atomically. The update deletes what the
transaction removed only where it is still there (``DELETE ... INSERT ... WHERE``) and leaves a
commit marker; a missing marker afterwards means another writer changed those triples first.
"""

from __future__ import annotations

import http.client
import io
import json
import os
import re
import shutil
import time
import urllib.error
import urllib.parse
import urllib.request
import uuid
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, BinaryIO, Protocol, TypeVar

import pyoxigraph as ox
from rdflib import BNode, Literal, URIRef
from rdflib.term import Identifier, Node

from ..errors import AgrikbError, ConflictError, InputError, StoreUnavailableError, StoreWriteError
from . import feed
from .terms import OxTriple, Triple, from_oxigraph, literal

COMMITTED = URIRef("urn:agrikb:committed")
PENDING = URIRef("urn:agrikb:pending")  # within one request: its guards held
# The change feed (see agrikb.kb.feed): a commit's number and what it removed and added (N-Quads),
# beside its marker; the highest number given so far, on the counter.
SEQUENCE = URIRef("urn:agrikb:sequence")
ADDED, REMOVED = URIRef("urn:agrikb:added"), URIRef("urn:agrikb:removed")
WRITER = URIRef("urn:agrikb:writer")  # the view that made the commit: one view commits one at a time
COUNTER, LAST = URIRef("urn:agrikb:counter"), URIRef("urn:agrikb:last")
EPOCH = URIRef("urn:agrikb:epoch")  # on the counter: written when the dataset is emptied


class Backend(Protocol):
    """The quad store behind a mirror."""

    shared: bool
    timeout: float  # seconds a request may take (0: no limit)
    location: str  # where it is, for messages: a directory, a server's query URL

    def triples(self, graph: URIRef) -> Iterator[Triple]: ...
    def count(self, graphs: Sequence[URIRef]) -> int: ...
    def update(self, text: str, *, repeatable: bool = False) -> None: ...
    def ask(self, text: str) -> bool: ...
    def select(self, text: str, *, exact: bool = False) -> list[dict[str, Identifier]]: ...
    def read_graph(self, graph: URIRef, into: BinaryIO) -> bool: ...
    def close(self) -> None: ...


_NO_BLANK_NODES = "blank nodes cannot be shared through a backend; world files are skolemized on load"


def _n3(term: Node) -> str:
    if isinstance(term, BNode):
        raise AgrikbError(_NO_BLANK_NODES)
    return term.n3()


def ntriples(t: OxTriple) -> str:
    """A statement of pyoxigraph terms as a line of N-Triples (a :data:`Statement` to send)."""
    if isinstance(t[0], ox.BlankNode) or isinstance(t[2], ox.BlankNode):
        raise AgrikbError(_NO_BLANK_NODES)
    return f"{t[0]} {t[1]} {t[2]} ."


#: A statement to send: rdflib terms, or a line of N-Triples already written (a bulk import's).
Statement = Triple | str


def _block(graph: URIRef, triples: Iterable[Statement]) -> str:
    body = " ".join(t if isinstance(t, str) else f"{_n3(t[0])} {_n3(t[1])} {_n3(t[2])} ." for t in triples)
    return f"GRAPH {_n3(graph)} {{ {body} }}" if body else ""


def guarded_update(removes: Mapping[URIRef, Sequence[Triple]], adds: Mapping[URIRef, Sequence[Statement]],
                   marker: URIRef, commits: URIRef, absent: Sequence[str] = (), *, writer: URIRef | None = None) -> str:
    """One SPARQL update: delete ``removes`` and insert ``adds`` only if every removed triple is still
    there and no pattern of ``absent`` (SPARQL group graph patterns) has a match, and record
    ``marker`` in the ``commits`` graph when it happened, with its entry of the change feed (its
    number, its changes and its ``writer``: see :mod:`agrikb.kb.feed`). The variables
    ``?agrikb_given``, ``?agrikb_last``, ``?agrikb_next`` and ``?agrikb_clash`` are the update's own:
    ``absent`` must not use them."""
    deleted = " ".join(_block(g, ts) for g, ts in removes.items() if ts)
    inserted = " ".join(_block(g, ts) for g, ts in adds.items() if ts)
    c, m = _n3(commits), _n3(marker)
    added, removed = (str(ox.Literal(feed.encode(x))) for x in (adds, removes))
    inserted += (f" GRAPH {c} {{ {m} {_n3(COMMITTED)} true ; {_n3(SEQUENCE)} ?agrikb_next ; {_n3(ADDED)} {added} ; "
                 f"{_n3(REMOVED)} {removed} {'; ' + _n3(WRITER) + ' ' + _n3(writer) if writer else ''} . "
                 f"{_n3(COUNTER)} {_n3(LAST)} ?agrikb_next . }}")
    guards = none_of(absent)
    number = (f"{{ SELECT (MAX(?agrikb_given) AS ?agrikb_last) WHERE {{ GRAPH {c} {{ {_n3(COUNTER)} {_n3(LAST)} "
              "?agrikb_given } } } BIND (COALESCE(?agrikb_last, 0) + 1 AS ?agrikb_next)")
    return (f"DELETE {{ {deleted} GRAPH {c} {{ {_n3(COUNTER)} {_n3(LAST)} ?agrikb_last }} }} INSERT {{ {inserted} }} "
            f"WHERE {{ {deleted} {guards} {number} }}")


def none_of(patterns: Sequence[str]) -> str:
    """A part of a group graph pattern that holds where none of ``patterns`` (group graph patterns)
    has a match, or nothing for none: whether one matches is counted by a subquery (0 or 1). Not
    ``FILTER NOT EXISTS``, which Virtuoso 7.2 lets pass in a group with no triple pattern before it,
    and beside a subquery applies to that subquery instead of the group.

    >>> none_of(["<urn:s> <urn:p> ?o"]).split("WHERE")[-1]
    ' { { <urn:s> <urn:p> ?o } } LIMIT 1 } } } FILTER (?agrikb_clash = 0)'
    >>> none_of([])
    ''
    """
    if not patterns:
        return ""
    union = " UNION ".join(f"{{ {p} }}" for p in patterns)
    return (f"{{ SELECT (COUNT(*) AS ?agrikb_clash) WHERE {{ {{ SELECT * WHERE {{ {union} }} LIMIT 1 }} }} }} "
            "FILTER (?agrikb_clash = 0)")


def values_block(variables: Sequence[str], rows: Iterable[Sequence[Node]]) -> str:
    """A SPARQL ``VALUES`` block of ``rows`` (RDF terms, no blank nodes) for ``variables``."""
    body = " ".join("(" + " ".join(_n3(t) for t in row) + ")" for row in rows)
    return f"VALUES ({' '.join('?' + v for v in variables)}) {{ {body} }}"


def staged_update(removes: Mapping[URIRef, Sequence[Triple]], staging: dict[URIRef, URIRef], marker: URIRef,
                  commits: URIRef, absent: Sequence[str] = ()) -> str:
    """:func:`guarded_update` of a transaction whose additions were sent ahead into ``staging``
    graphs (target graph -> its staging graph), as one request: the guards are evaluated once (a
    pending mark), each staging graph is copied into place under that mark, the mark becomes the
    commit marker, and the staging graphs are dropped whether the guards held or not."""
    deleted = " ".join(_block(g, ts) for g, ts in removes.items() if ts)
    guards = none_of(absent)
    pending = f"GRAPH {_n3(commits)} {{ {_n3(marker)} {_n3(PENDING)} true . }}"
    done = f"GRAPH {_n3(commits)} {{ {_n3(marker)} {_n3(COMMITTED)} true . }}"
    ops = [f"INSERT {{ {pending} }} WHERE {{ {deleted} {guards} }}"]
    ops += [f"INSERT {{ GRAPH {_n3(g)} {{ ?s ?p ?o }} }} WHERE {{ {pending} GRAPH {_n3(st)} {{ ?s ?p ?o }} }}"
            for g, st in staging.items()]
    ops.append(f"DELETE {{ {deleted} {pending} }} INSERT {{ {done} }} WHERE {{ {pending} }}")
    ops += [f"DROP SILENT GRAPH {_n3(st)}" for st in staging.values()]
    return " ;\n".join(ops)


def commit(backend: Backend, removes: Mapping[URIRef, Sequence[Triple]], adds: Mapping[URIRef, Sequence[Statement]],
           commits: URIRef, absent: Sequence[str] = (), *, chunk: int | None = None, guards: int | None = None,
           writer: URIRef | None = None, marker: URIRef | None = None) -> tuple[URIRef, int | None]:
    """Apply one transaction to ``backend`` atomically, or raise :class:`ConflictError`: when a
    triple it removes is gone, or a pattern of ``absent`` has a match (another writer made first
    what this one makes).

    With ``chunk``, a shared backend gets additions of more than ``chunk`` triples ahead, ``chunk``
    triples a request, into staging graphs that no view reads (each request is repeatable, so it is
    sent again after a timeout); one last update then moves them into place under the same guards.
    The commit marker stays in the ``commits`` graph: their number only grows, so it tells other
    writers' views that something changed. Returns the marker and the commit's number in the change
    feed (None for one sent ahead in parts, which the feed does not hold: a view reads the whole
    world again after it).

    With ``guards``, an update carries at most that many patterns of ``absent``; with more, they
    are all asked ahead of it (that many a query), and the update carries none: a concurrent
    writer's creation between the question and the update is then found after the commit, as one
    that the engine let through is (see :mod:`agrikb.kb.repair`). ``marker`` names the commit
    (a new one by default)."""
    if guards is not None and len(absent) > guards:
        if any_match(backend, absent, per_query=guards):
            raise ConflictError("another writer made first what this transaction makes; it was not applied")
        absent = ()
    marker = marker or URIRef(f"urn:agrikb:commit:{uuid.uuid4()}")
    if chunk is not None and backend.shared and sum(len(ts) for ts in adds.values()) > chunk:
        staging = {g: URIRef(f"{commits}:staging:{uuid.uuid4()}") for g, ts in adds.items() if ts}
        _stage(backend, adds, staging, chunk)
        text = staged_update(removes, staging, marker, commits, absent)
    else:
        text = guarded_update(removes, adds, marker, commits, absent, writer=writer)
    size = sum(len(ts) for ts in adds.values()) + sum(len(ts) for ts in removes.values())
    if not _send_committing(backend, text, marker, commits, size):
        raise ConflictError("another writer changed the same facts first; the transaction was not applied")
    return marker, sequence_of(backend, marker, commits)


def any_match(backend: Backend, patterns: Sequence[str], *, per_query: int) -> bool:
    """Whether any of ``patterns`` (SPARQL group graph patterns) has a match, asked ``per_query``
    patterns a query."""
    for k in range(0, len(patterns), max(1, per_query)):
        part = patterns[k:k + max(1, per_query)]
        if backend.ask("ASK { " + " UNION ".join(f"{{ {p} }}" for p in part) + " }"):
            return True
    return False


def sequence_of(backend: Backend, marker: URIRef, commits: URIRef) -> int | None:
    """The number the change feed gave the commit ``marker``; None when it has none, or when the
    backend does not answer (the commit is applied all the same: its view then reads the whole
    world at its next refresh)."""
    try:
        rows = backend.select(f"SELECT ?n WHERE {{ GRAPH {_n3(commits)} {{ {_n3(marker)} {_n3(SEQUENCE)} ?n }} }}")
    except AgrikbError:
        return None
    return int(rows[0]["n"]) if rows else None


def sparql_term(term: Node) -> str:
    """``term`` as SPARQL writes it; a blank node, which a backend cannot share, is an error."""
    return _n3(term)


def _send_committing(backend: Backend, text: str, marker: URIRef, commits: URIRef, size: int, *,
                     repeatable: bool = False) -> bool:
    """Send an update that records ``marker`` in ``commits`` when it applies; whether it did. An
    update that may have reached the server unanswered is looked for by its marker for a while
    (longer for a large one, of ``size`` statements); a ``repeatable`` one is sent again first."""
    ask = f"ASK {{ GRAPH {_n3(commits)} {{ {_n3(marker)} ?p ?o }} }}"
    try:
        backend.update(text, repeatable=repeatable)
    except StoreUnavailableError as e:
        if not e.sent:
            raise  # it never reached the server: nothing was written
        # It may have been applied, or be being applied still (a large one): the marker says when.
        if _confirmed(backend, ask, wait=max(CONFIRM_TIMEOUTS * backend.timeout, size / CONFIRM_RATE)):
            return True
        raise StoreUnavailableError(f"{e}; its commit marker is not there yet, so it is not known whether it was "
                                    "applied: reopen the world model to see what was committed", sent=True) from None
    try:
        return backend.ask(ask)
    except StoreUnavailableError as e:
        raise StoreUnavailableError(f"the update was sent but could not be confirmed ({e}); reopen the world "
                                    "model to see what was committed", sent=True) from None


def import_in_place(backend: Backend, adds: Mapping[URIRef, Sequence[Statement]], commits: URIRef,
                    marks: URIRef, *, chunk: int) -> URIRef | None:
    """Write ``adds`` straight into place when their graphs hold nothing (the first import into a
    dataset), and return its commit marker; None, with nothing written, when they hold something
    or another import is on its way (the caller then commits another way).

    A mark of this import's own goes into the ``marks`` graph first, on condition that the graphs
    and the marks graph are empty. Then ``chunk`` statements a request go in, each on condition
    that the mark is still there (an import dropped meanwhile writes nothing more), and one last
    update, on the same condition, removes the mark and records a commit marker in ``commits``.
    While a mark is there the dataset holds no whole world: views refuse to open it. If a request
    fails, what was sent is dropped with the mark, or, if the server does not answer even that, the
    mark stays until the import is dropped (``agrikb load --drop-incomplete``)."""
    mark = URIRef(f"urn:agrikb:import:{uuid.uuid4()}")
    own = f"GRAPH {_n3(marks)} {{ {_n3(mark)} {_n3(PENDING)} true . }}"
    empty = none_of([f"GRAPH {_n3(g)} {{ ?s ?p ?o }}" for g in [*adds, marks]])
    backend.update(f"INSERT {{ {own} }} WHERE {{ {empty} }}", repeatable=True)  # once applied, a repeat finds a mark
    if not backend.ask(f"ASK {{ {own} }}"):
        return None
    try:
        for g, ts in adds.items():
            for start in range(0, len(ts), chunk):
                backend.update(f"INSERT {{ {_block(g, ts[start:start + chunk])} }} WHERE {{ {own} }}", repeatable=True)
    except BaseException as e:
        try:
            backend.update(" ; ".join(f"DROP SILENT GRAPH {_n3(g)}" for g in [*adds, marks]), repeatable=True)
            left = "nothing was written"
        except AgrikbError:
            left = ("what was sent stays, marked incomplete: `agrikb load --drop-incomplete` (with the same --store "
                    "and --dataset) drops it")
        if isinstance(e, AgrikbError):
            raise type(e)(f"{e}; {left}") from None
        raise
    marker = URIRef(f"urn:agrikb:commit:{uuid.uuid4()}")
    done = f"GRAPH {_n3(commits)} {{ {_n3(marker)} {_n3(COMMITTED)} true . }}"
    if not _send_committing(backend, f"DELETE {{ {own} }} INSERT {{ {done} }} WHERE {{ {own} }}", marker, commits,
                            sum(len(ts) for ts in adds.values()), repeatable=True):
        raise ConflictError("the import was dropped while it was sent (agrikb load --drop-incomplete); it is not "
                            "committed")
    return marker


#: How long to look for the commit marker of an update sent but not answered: this many of the
#: backend's timeouts at least, longer for a large update (a server applying this many triples a
#: second).
CONFIRM_TIMEOUTS, CONFIRM_RATE = 3, 5_000


def _confirmed(backend: Backend, ask: str, *, wait: float) -> bool:
    """Whether the commit marker ``ask`` looks for appears within ``wait`` seconds."""
    deadline = time.monotonic() + wait
    pause = 0.1
    while True:
        try:
            if backend.ask(ask):
                return True
        except StoreUnavailableError:
            pass
        if time.monotonic() + pause > deadline:
            return False
        time.sleep(pause)
        pause = min(2.0, pause * 2)


def _stage(backend: Backend, adds: Mapping[URIRef, Sequence[Statement]], staging: dict[URIRef, URIRef],
           chunk: int) -> None:
    """Send ``adds`` into their staging graphs, ``chunk`` triples a request; when the backend stops
    answering, drop what was staged (if it answers again) and say what is left."""
    try:
        for g, ts in adds.items():
            for start in range(0, len(ts), chunk):
                backend.update(f"INSERT DATA {{ {_block(staging[g], ts[start:start + chunk])} }}", repeatable=True)
    except StoreUnavailableError as e:
        drops = " ; ".join(f"DROP SILENT GRAPH {_n3(st)}" for st in staging.values())
        try:
            backend.update(drops, repeatable=True)
            left = "nothing was written"
        except StoreUnavailableError:
            graphs = ", ".join(map(str, staging.values()))
            left = f"the world model is as it was; what was sent ahead stays in {graphs}, which no view reads"
        raise StoreUnavailableError(f"{e}; {left}") from None


class OxigraphFile:
    """An Oxigraph database in a directory (RocksDB): persistent and transactional, one process.

    A missing directory is created only when ``create`` says so (a read of a mistyped path is an
    error, not a new empty store). A directory this process cannot write, or ``read_only``, is opened
    read-only: queries work, an update is an :class:`InputError`.
    """

    shared = False
    timeout = 0.0

    def __init__(self, path: str | Path, *, create: bool = False, read_only: bool = False) -> None:
        self.path = Path(path)
        self.location = str(self.path)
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

    def update(self, text: str, *, repeatable: bool = False) -> None:
        if self.read_only:
            raise InputError(f"{self.path}: the disk store is open read-only; nothing was written")
        try:
            self._store.update(text)  # one RocksDB transaction: committed whole or not at all
        except OSError as e:
            raise StoreWriteError(f"{self.path}: cannot write the disk store ({str(e).splitlines()[0]}); the "
                                  "transaction was not committed") from None

    def ask(self, text: str) -> bool:
        return bool(self._store.query(text))

    def select(self, text: str, *, exact: bool = False) -> list[dict[str, Identifier]]:
        import pyoxigraph as ox

        result = self._store.query(text)
        if not isinstance(result, ox.QuerySolutions):
            raise InputError(f"{self.path}: expected a SELECT query, got {text!r}")
        names = [v.value for v in result.variables]
        return [{n: from_oxigraph(row[n]) for n in names if row[n] is not None} for row in result]

    def read_graph(self, graph: URIRef, into: BinaryIO) -> bool:
        """Write the statements of ``graph`` to ``into`` as N-Triples, as they are stored; True."""
        self._store.dump(into, format=ox.RdfFormat.N_TRIPLES, from_graph=ox.NamedNode(str(graph)))
        return True

    def close(self) -> None:
        try:
            if not self.read_only:
                self._store.flush()
        finally:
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


#: SQLSTATE 40001 (a serialization failure or a deadlock: the transaction was rolled back), in a
#: server's error message, as Virtuoso gives it.
_SERIALIZATION_FAILURE = re.compile(r"^Virtuoso 40001 Error")

#: A server's error message in the text of an answer it broke off.
_SERVER_ERROR = re.compile(r"Virtuoso \w+ Error [^\n]*|\b[Ee]rror\b[^\n]*")

_R = TypeVar("_R")

#: A double that six significant digits do not write.
_PROBE = 1.2881847531554628

#: Values of each datatype agrikb writes, in the form it writes them, by a name: how a service gives
#: them back tells whether its answers keep every value exactly.
_VALUES = {"double": (repr(_PROBE), "double"), "small": ("1.5e-07", "double"),
           "time": ("2026-01-01T08:00:02.500000+00:00", "dateTime"), "yes": ("true", "boolean")}


def _values_probe() -> tuple[str, dict[str, ox.Literal]]:
    """A ``CONSTRUCT`` of :data:`_VALUES` as constants, and the terms Oxigraph makes of them."""
    xsd = "http://www.w3.org/2001/XMLSchema#"
    names = " ".join("?" + k for k in _VALUES)
    constants = " ".join(f'"{text}"^^<{xsd}{kind}>' for text, kind in _VALUES.values())
    template = " ; ".join(f"<urn:agrikb:probe:{k}> ?{k}" for k in _VALUES)
    expected = {k: ox.Literal(text, datatype=ox.NamedNode(xsd + kind)) for k, (text, kind) in _VALUES.items()}
    return f"CONSTRUCT {{ <urn:agrikb:probe> {template} }} WHERE {{ VALUES ({names}) {{ ({constants}) }} }}", expected


def same_values(given: Iterable[ox.Triple], expected: Mapping[str, ox.Literal]) -> bool:
    """Whether the probe's answer ``given`` holds each of ``expected`` as the same term once stored
    (Oxigraph stores a value in one canonical form: ``Z`` and ``+00:00`` are one time)."""
    scratch = ox.Store()
    scratch.extend(ox.Quad(t.subject, t.predicate, t.object) for t in given)
    return all(ox.Quad(ox.NamedNode("urn:agrikb:probe"), ox.NamedNode(f"urn:agrikb:probe:{k}"), v) in scratch
               for k, v in expected.items())

_RESULTS = "http://www.w3.org/2005/sparql-results#"
_SOLUTION, _BINDING = ox.NamedNode(_RESULTS + "solution"), ox.NamedNode(_RESULTS + "binding")
_VARIABLE, _VALUE = ox.NamedNode(_RESULTS + "variable"), ox.NamedNode(_RESULTS + "value")


def turtle_results(data: bytes) -> list[dict[str, Identifier]]:
    """The solutions of a SPARQL result set written in Turtle in the DAWG result-set vocabulary
    (``res:solution`` / ``res:binding`` / ``res:variable`` / ``res:value``), each a dict of its
    bound variables; SyntaxError if ``data`` is no Turtle. A binding is let go of as soon as its
    solution has it (Virtuoso writes each solution's bindings together), so that a large answer is
    held once, as its rows."""
    variable: dict[Any, str] = {}  # a binding node's, until its solution has it
    value: dict[Any, Any] = {}
    of: dict[Any, Any] = {}  # binding node -> its solution node
    rows: dict[Any, dict[str, Identifier]] = {}
    solutions: list[dict[str, Identifier]] = []

    def settle(b: Any) -> None:
        if b in of and b in variable and b in value:
            rows[of.pop(b)][variable.pop(b)] = from_oxigraph(value.pop(b))

    for t in ox.parse(data, format=ox.RdfFormat.TURTLE):  # SyntaxError if it does not parse
        if t.predicate == _VARIABLE:
            variable[t.subject] = str(t.object.value)
            settle(t.subject)
        elif t.predicate == _VALUE:
            value[t.subject] = t.object
            settle(t.subject)
        elif t.predicate == _BINDING:
            of[t.object] = t.subject
            rows.setdefault(t.subject, {})
            settle(t.object)
        elif t.predicate == _SOLUTION:
            solutions.append(rows.setdefault(t.object, {}))
    return solutions


def _refused(error: Exception | None) -> bool:
    """Whether a request failed before it reached the server whole: urllib wraps in a URLError what
    fails while it connects and sends (refused, unreachable, a connect that timed out), and raises
    what fails while it waits for the answer as it is."""
    return isinstance(error, urllib.error.URLError) and not isinstance(error, urllib.error.HTTPError)


class SparqlEndpoint:
    """Any SPARQL 1.1 Query/Update protocol endpoint, shared by several writers.

    ``url`` is the server's base URL, its query endpoint (``.../query``, the update endpoint being
    ``.../update`` beside it unless given) or one endpoint for both (``.../sparql``, as Virtuoso
    serves). Requests to a split endpoint carry the operation as the body; to one endpoint, as the
    ``query`` or ``update`` field of a form, which the SPARQL 1.1 Protocol (sections 2.1.2, 2.2.1)
    has every service accept. Each request has a timeout; connection failures and server errors
    are retried with exponential backoff, then reported as :class:`StoreUnavailableError`.

    A service whose JSON results round a double (Virtuoso's keep six digits) is asked for an exact
    read (:meth:`select` with ``exact``) as a Turtle result set instead (the
    ``http://www.w3.org/2005/sparql-results#`` vocabulary), which writes every digit; whether it
    rounds is asked once, with a constant.
    """

    shared = True

    def __init__(self, url: str, update_url: str | None = None, *, timeout: float = 5.0,
                 retries: int = 3, backoff: float = 0.2) -> None:
        parsed = urllib.parse.urlparse(url)
        if parsed.scheme not in ("http", "https") or not parsed.netloc:
            raise InputError(f"{url}: not an http(s) URL of a SPARQL endpoint")
        base = url.rstrip("/")
        #: Whether queries and updates go to one endpoint, as form fields.
        self.one_endpoint = base.endswith("/sparql") and update_url is None
        if base.endswith("/query"):
            self.query_url, root = base, base[: -len("/query")]
        elif base.endswith("/sparql"):
            self.query_url, root = base, base
        else:
            self.query_url, root = base + "/query", base
        self.update_url = update_url or (root if self.one_endpoint else root + "/update")
        self.location = self.query_url
        self.timeout, self.retries, self.backoff = timeout, retries, backoff
        self._rounds: bool | None = None  # whether JSON results round a double: asked at the first select
        #: Whether a CONSTRUCT's N-Triples answer keeps every value: asked at the first read_graph.
        self._exact_graphs: bool | None = None

    def _request(self, url: str, data: bytes, content_type: str, accept: str | None = None, *,
                 update: bool = False, sink: BinaryIO | None = None) -> bytes:
        """POST ``data``; a refused connection is retried (nothing reached the server), and so is a
        query that timed out or failed on the server; an update that may have reached the server is
        not sent again (it may be large, and may have been applied): :class:`StoreUnavailableError`
        with ``sent`` says so at once. With ``sink``, the answer is copied into it as it comes (from
        its start again at each try), and nothing is returned."""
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
                    if sink is None:
                        return resp.read()
                    sink.seek(0)
                    sink.truncate()
                    shutil.copyfileobj(resp, sink, 1 << 20)
                    return b""
            except urllib.error.HTTPError as e:
                detail = " ".join(e.read().decode("utf-8", "replace").split())[:300]
                if e.code < 500:
                    large = update and len(data) > 100_000
                    hint = ("; a server that refuses an update this large takes it in smaller parts: add "
                            "?chunk=STATEMENTS to the sparql: spec (Virtuoso: 1000)") if large else ""
                    raise AgrikbError(f"{url}: the server refused the request ({e.code}): {detail}{hint}") from None
                if update and _SERIALIZATION_FAILURE.search(detail):  # rolled back: nothing was applied
                    raise ConflictError(f"{url}: the server rolled the update back, as it met a concurrent "
                                        f"writer's ({detail[:160]}); nothing was written") from None
                last = e
                failed = f"the server failed the request ({e.code}: {detail or e.reason})"
            except (urllib.error.URLError, OSError, http.client.HTTPException) as e:  # refused, reset, timed out
                last = e
                failed = f"no answer within {self.timeout:g} s ({type(last).__name__}: {last})"
            if update and not _refused(last):
                raise StoreUnavailableError(f"{url}: {failed}; the update may have reached the server", sent=True)
        written = "; nothing was written" if update else ""
        raise StoreUnavailableError(f"{url}: no answer after {self.retries} tries ({type(last).__name__}: {last})"
                                    f"{written}")

    def _send(self, field: str, text: str, accept: str | None = None, *, update: bool = False,
              sink: BinaryIO | None = None) -> bytes:
        url = self.update_url if field == "update" else self.query_url
        if self.one_endpoint:
            body, kind = urllib.parse.urlencode({field: text}).encode(), "application/x-www-form-urlencoded"
        else:
            body, kind = text.encode(), f"application/sparql-{field}"
        return self._request(url, body, kind, accept, update=update, sink=sink)

    def _read(self, text: str, accept: str, parse: Callable[[bytes], _R]) -> _R:
        """The answer to the query ``text``, parsed. An answer that does not parse (a server that
        failed while it wrote it, as Virtuoso does on a deadlock, appending its error to what it
        sent) is asked again, as a failed query is."""
        why = "no answer"
        for attempt in range(self.retries):
            if attempt:
                time.sleep(self.backoff * 2 ** (attempt - 1))
            raw = self._send("query", text, accept)
            try:
                return parse(raw)
            except (ValueError, SyntaxError) as e:
                error = _SERVER_ERROR.search(raw.decode("utf-8", "replace"))
                why = error.group(0)[:200] if error else f"{type(e).__name__}: {str(e)[:200]}"
        raise StoreUnavailableError(f"{self.query_url}: the server's answer broke off {self.retries} times ({why})")

    def _query(self, text: str) -> dict:
        return self._read(text, "application/sparql-results+json", json.loads)

    def triples(self, graph: URIRef) -> Iterator[Triple]:
        for row in self.select(f"SELECT ?s ?p ?o WHERE {{ GRAPH {_n3(graph)} {{ ?s ?p ?o }} }}"):
            yield row["s"], row["p"], row["o"]

    def count(self, graphs: Sequence[URIRef]) -> int:
        total = 0
        for g in graphs:
            rows = self.select(f"SELECT (COUNT(*) AS ?n) WHERE {{ GRAPH {_n3(g)} {{ ?s ?p ?o }} }}")
            total += int(rows[0]["n"]) if rows else 0
        return total

    def update(self, text: str, *, repeatable: bool = False) -> None:
        """Send an update; one that is ``repeatable`` (applying it twice is applying it once, such as
        ``INSERT DATA``) is sent again after a timeout, as a query is."""
        self._send("update", text, update=not repeatable)

    def ask(self, text: str) -> bool:
        return bool(self._query(text)["boolean"])

    def select(self, text: str, *, exact: bool = False) -> list[dict[str, Identifier]]:
        """The solutions of a SELECT query, each a dict of its bound variables. With ``exact``, the
        values of stored statements come back with every digit, from a service that rounds them in
        JSON as a Turtle result set, whose numbers have the datatype their syntax gives (an
        integer, a decimal, a double): select ``DATATYPE`` beside a value whose datatype matters
        (see :func:`agrikb.kb.terms.written_form`). Only stored terms and ``DATATYPE`` go that way:
        Virtuoso's Turtle result sets leave out a computed string (an aggregate's)."""
        if exact and self._rounds is None:
            probe = self._query(f"SELECT ?x WHERE {{ BIND ({_PROBE!r}e0 AS ?x) }}")["results"]["bindings"]
            self._rounds = not probe or float(probe[0]["x"]["value"]) != _PROBE
        if exact and self._rounds:
            return self._read(text, "text/turtle", turtle_results)
        data = self._query(text)
        return [{k: _from_json(v) for k, v in b.items()} for b in data["results"]["bindings"]]

    def read_graph(self, graph: URIRef, into: BinaryIO) -> bool:
        """Write the statements of ``graph`` to ``into`` as N-Triples, the service's answer to a
        ``CONSTRUCT`` of them, copied as it comes (no statement of it is held in Python); True. False,
        and nothing written, from a service that does not give literals back in the form they were
        written in (Virtuoso's): read those with :meth:`select` and ``exact``."""
        if self._exact_graphs is None:
            text, expected = _values_probe()
            spool = io.BytesIO()
            try:
                self._send("query", text, "application/n-triples", sink=spool)
                given = [q.triple for q in ox.parse(spool.getvalue(), format=ox.RdfFormat.N_TRIPLES)]
            except StoreUnavailableError:
                raise
            except (SyntaxError, AgrikbError):  # no N-Triples, or the request refused (a 4xx): select exactly
                given = []
            self._exact_graphs = same_values(given, expected)
        if not self._exact_graphs:
            return False
        self._send("query", f"CONSTRUCT {{ ?s ?p ?o }} WHERE {{ GRAPH {_n3(graph)} {{ ?s ?p ?o }} }}",
                   "application/n-triples", sink=into)
        return True

    def close(self) -> None:
        pass
