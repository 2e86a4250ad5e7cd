"""The store seam: where the world model's quads live and how they are read, written and queried.

The world model talks only to a :class:`Store`; which one is chosen by a spec string
(:func:`agrikb.kb.specs.open_store`): ``memory`` (Oxigraph in memory, the default), ``memory:rdflib`` (rdflib, the
reference), ``disk:PATH`` (an Oxigraph database) or ``sparql:URL`` (a SPARQL 1.1 server shared by
several robots). Writes are grouped in
transactions: if anything inside raises, every quad written since the transaction began is undone,
and a persistent store receives each transaction whole or not at all.
"""

from __future__ import annotations

import gc
import io
import tempfile
import time
import uuid
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import AbstractContextManager, contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, Protocol, TypeVar, runtime_checkable
from urllib.parse import quote

import pyoxigraph as ox
from rdflib import RDF, Dataset, Graph, Literal, URIRef, Variable
from rdflib.plugins.sparql import prepareQuery
from rdflib.plugins.sparql.sparql import Query
from rdflib.query import Result
from rdflib.term import Identifier, Node

from ..errors import AgrikbError, ConflictError, InputError, StoreUnavailableError
from . import feed
from .backends import (
    ADDED,
    COMMITTED,
    COUNTER,
    EPOCH,
    REMOVED,
    SEQUENCE,
    WRITER,
    Backend,
    any_match,
    commit,
    import_in_place,
    ntriples,
    sparql_term,
    values_block,
)
from .feed import Change, Located
from .namespace import AGK, GRAPH
from .outbox import Outbox
from .relations import RelationKind, kind_class
from .rendering import bound, inline
from .terms import OxTriple, Pattern, Triple, from_oxigraph, quad, to_oxigraph, triple, written_form

WORLD_GRAPHS = (GRAPH.asserted, GRAPH.inferred, GRAPH.provenance)
# What a persistent or shared store keeps; the rest is derived again by each process.
SHARED_GRAPHS = (GRAPH.asserted, GRAPH.provenance)
# Who made a stored world model (see Store.claim), kept in a graph of its own beside it.
OWNER = URIRef("urn:agrikb:owner")


class Store(Protocol):
    """What the world model needs from a quad store."""

    def graph(self, name: URIRef) -> Graph: ...
    def triples(self, names: Iterable[URIRef], pattern: Pattern
                ) -> Iterator[Triple]: ...
    def add(self, name: URIRef, triples: Iterable[Triple]) -> None: ...
    def remove(self, name: URIRef, triples: Iterable[Triple]) -> None: ...
    def replace(self, name: URIRef, triples: Iterable[Triple]) -> None: ...
    def query(self, text: str, bindings: dict[str, Node] | None = None, *, prepared: bool = False) -> Result: ...
    def transaction(self) -> AbstractContextManager[None]: ...
    @property
    def in_transaction(self) -> bool: ...
    def dataset(self) -> Dataset: ...
    def refresh(self) -> bool: ...
    def refreshed(self) -> Refreshed: ...
    def link_report(self) -> dict[str, Any] | None: ...
    def pending(self) -> list[tuple[str, URIRef, Triple]]: ...
    def unsettled(self) -> bool: ...
    def settled(self) -> None: ...
    def clear(self) -> None: ...
    def owner(self) -> str | None: ...
    def claim(self, owner: str) -> None: ...
    def close(self) -> None: ...


@runtime_checkable
class BoundedMemory(Protocol):
    """A store that may keep its quads out of memory (a shared view's copy on disk): whether it
    does, and what to call after writing many of them (it hands what it buffered to its files)."""

    @property
    def memory_bound(self) -> bool: ...
    def written(self) -> None: ...


@runtime_checkable
class KeepsClosure(Protocol):
    """A persistent store that keeps the inferred graph between openings, and a record of whether
    it is the closure of the world as stored (:class:`~agrikb.kb.disk.DiskStore`)."""

    def closure_fingerprint(self) -> str | None:
        """The fingerprint (:func:`agrikb.kb.reasoning.fingerprint`) of what the stored closure was
        computed from; None when no closure is known to be whole and current."""
        ...

    def keep_closure(self, fingerprint: str) -> None:
        """Record that the inferred graph is the closure of the stored world, computed from what
        ``fingerprint`` names; the store forgets it at the next write of the asserted statements or
        the ontology."""
        ...

    def forget_closure(self) -> None:
        """Record that no stored closure is known to be current (it is about to be rewritten)."""
        ...

    def ontology_fingerprint(self) -> str | None:
        """The fingerprint (:func:`agrikb.resources.ontology_fingerprint`) of the stored ontology."""
        ...

    def set_ontology(self, triples: Iterable[Triple], fingerprint: str) -> None:
        """Make the stored ontology ``triples``, whose fingerprint is ``fingerprint``, in one
        transaction."""
        ...


class MemoryStore:
    """rdflib's in-memory dataset; queries see the union of all named graphs as default graph."""

    shared = False

    def __init__(self) -> None:
        self._ds = Dataset(default_union=True)
        self._graphs: dict[URIRef, Graph] = {}
        self._journal: list[tuple[str, URIRef, Triple]] | None = None
        self._prepared: dict[str, Query] = {}
        self._owner: str | None = None

    def dataset(self) -> Dataset:
        return self._ds

    @property
    def in_transaction(self) -> bool:
        """Whether a transaction is open."""
        return self._journal is not None

    def graph(self, name: URIRef) -> Graph:
        found = self._graphs.get(name)
        if found is None or found.store is not self._ds.store:  # one view of each graph, made once
            found = self._graphs[name] = self._ds.graph(name)
        return found

    def triples(self, names: Iterable[URIRef], pattern: Pattern
                ) -> Iterator[Triple]:
        """The triples of the named graphs that match ``pattern`` (None: any term), graph by graph."""
        for name in names:
            yield from self._ds.graph(name).triples(pattern)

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

    def refresh(self) -> bool:
        """Bring the local view up to date with other writers; True if it changed."""
        return False

    def refreshed(self) -> Refreshed:
        """What the last :meth:`refresh` that changed the view did (here none does; a store whose
        refresh changes the view and says nothing more is taken to have read it whole)."""
        return Refreshed(whole=True)

    def link_report(self) -> dict[str, Any] | None:
        """What waited for a shared store's server since the last report (see
        :meth:`MirrorStore.link_report`); None: nothing did, or the store is not shared."""
        return None

    def pending(self) -> list[tuple[str, URIRef, Triple]]:
        """The writes of the open transaction so far, as (``add``/``remove``, graph, triple)."""
        return list(self._journal or [])

    def unsettled(self) -> bool:
        """Whether the last commit met a concurrent writer's and left relations to repair (never,
        here: one process writes)."""
        return False

    def settled(self) -> None:
        """Note that the world model repaired what :meth:`unsettled` reported."""

    def clear(self) -> None:
        """Remove every world graph (not the ontology nor the skills)."""
        for name in WORLD_GRAPHS:
            self.replace(name, [])

    def owner(self) -> str | None:
        """Who made the world model in this store, as :meth:`claim` recorded it (None: nobody said)."""
        return self._owner

    def claim(self, owner: str) -> None:
        """Record who made the world model in this store (``scenario thesis-1``), so that a later
        run can tell its own world model from someone else's before replacing it."""
        self._owner = owner

    def close(self) -> None:
        """Release the store."""

    def query(self, text: str, bindings: dict[str, Node] | None = None, *, prepared: bool = False) -> Result:
        """Run a SPARQL query over the union of the graphs, ``bindings`` as initial bindings."""
        parsed = self._prepared.get(text)
        if parsed is None:
            try:
                parsed = prepareQuery(text)
            except Exception as e:  # rdflib raises bare Exceptions for unknown prefixes and the like
                raise InputError(f"query: {e}") from None
            if len(self._prepared) < 256:
                self._prepared[text] = parsed
        try:
            result = self._ds.query(parsed, initBindings=_initial(bindings or {}))
            if result.type == "SELECT":
                result.bindings  # noqa: B018  (rdflib evaluates lazily; fail here, with a message)
        except AgrikbError:
            raise
        except Exception as e:  # rdflib's evaluation errors are of many types
            raise InputError(f"query: cannot evaluate it: {type(e).__name__}: {e}") from None
        return result

    @contextmanager
    def transaction(self) -> Iterator[None]:
        """Group writes; on an exception undo them all, so the store is as it was. A nested
        transaction that fails undoes its own writes (a savepoint) and lets the outer one go on."""
        outer = self._journal is None
        if self._journal is None:
            self._journal = []
        mark = len(self._journal)
        try:
            yield
        except BaseException:
            self._undo(mark)
            raise
        finally:
            if outer:
                self._journal = None

    def _undo(self, mark: int) -> None:
        journal = self._journal or []
        for op, name, t in reversed(journal[mark:]):
            g = self._ds.graph(name)
            if op == "add":
                g.remove(t)
            else:
                g.add(t)
        del journal[mark:]


def _initial(bindings: dict[str, Node]) -> dict[str, Identifier]:
    """``bindings`` as rdflib's initial bindings: RDF terms, or :class:`InputError` naming the variable."""
    out: dict[str, Identifier] = {}
    for var, term in bindings.items():
        if not isinstance(term, Identifier):
            raise InputError(f"cannot bind ?{var} to {term!r}")
        out[var] = term
    return out


_OxPattern = tuple[ox.NamedNode | ox.BlankNode | None, ox.NamedNode | None,
                   ox.NamedNode | ox.BlankNode | ox.Literal | None]


def _ox_pattern(pattern: Pattern) -> _OxPattern | None:
    """A triple pattern in pyoxigraph terms, or None if no quad can match it (a literal subject, a
    predicate that is no IRI, a term Oxigraph cannot hold such as text with a lone surrogate), where
    rdflib's own store finds nothing."""
    try:
        s, p, o = (None if t is None else to_oxigraph(t) for t in pattern)
    except (TypeError, ValueError):
        return None
    if isinstance(s, ox.Literal) or not (p is None or isinstance(p, ox.NamedNode)):
        return None
    return s, p, o


def rdflib_view(ox_store: Any) -> Any:
    """oxrdflib's rdflib store over ``ox_store``, reading literals as agrikb writes them (a simple
    literal comes back plain, not typed xsd:string)."""
    from oxrdflib import OxigraphStore
    from oxrdflib._converter import from_ox_graph_name, to_ox_quad_pattern

    class View(OxigraphStore):
        def triples(self, pattern: Any, context: Any = None) -> Iterator[Any]:
            try:
                found = self._inner.quads_for_pattern(*to_ox_quad_pattern(pattern, context))
            except (TypeError, ValueError):  # a pattern no quad can match (a literal subject)
                return iter(())
            return ((triple(q), iter((from_ox_graph_name(q.graph_name, self),))) for q in found)

    return View(store=ox_store)


class OxigraphMemoryStore(MemoryStore):
    """Oxigraph in memory, the default store: the quads in a pyoxigraph store (read through
    oxrdflib's rdflib API, written directly) and SPARQL answered by Oxigraph's engine, much faster
    than rdflib's on property paths (``python -m bench.queries`` compares the two)."""

    #: Whether many quads at once go in faster by Oxigraph's bulk loader than by its transactional
    #: load (:class:`~agrikb.kb.bulkwrite.QuadWriter`): not in memory, but on disk.
    bulk_loads = False

    def __init__(self) -> None:
        super().__init__()
        self._ox = ox.Store()
        self._ds = Dataset(store=rdflib_view(self._ox), default_union=True)

    @property
    def oxigraph(self) -> ox.Store:
        """The pyoxigraph store itself, for bulk loading and for rules run inside the engine."""
        return self._ox

    def release_database(self) -> None:
        """Drop every reference this store holds to its pyoxigraph store, so that a database on
        disk is closed (its lock released) now: the store is not used after this."""
        self._graphs.clear()
        del self._ox, self._ds
        gc.collect()  # rdflib's views of the database hold it in reference cycles: free them now

    def triples(self, names: Iterable[URIRef], pattern: Pattern
                ) -> Iterator[Triple]:
        # Straight to Oxigraph's indexes: the hot reads of a check, without rdflib's Graph API.
        terms = _ox_pattern(pattern)
        if terms is None:
            return
        s, p, o = terms
        for name in names:
            for q in self._ox.quads_for_pattern(s, p, o, to_oxigraph(name)):
                yield triple(q)

    def add(self, name: URIRef, triples: Iterable[Triple]) -> None:
        g = to_oxigraph(name)
        ox_store, journal = self._ox, self._journal
        for t in triples:
            q = quad(t, g)
            if q not in ox_store:
                ox_store.add(q)
                if journal is not None:
                    journal.append(("add", name, t))

    def remove(self, name: URIRef, triples: Iterable[Triple]) -> None:
        g = to_oxigraph(name)
        ox_store, journal = self._ox, self._journal
        for t in list(triples):
            q = quad(t, g)
            if q in ox_store:
                ox_store.remove(q)
                if journal is not None:
                    journal.append(("remove", name, t))

    def replace(self, name: URIRef, triples: Iterable[Triple]) -> None:
        if self._journal is not None:
            super().replace(name, triples)
            return
        g = to_oxigraph(name)
        self._ox.clear_graph(g)
        self._ox.extend(quad(t, g) for t in triples)

    def _undo(self, mark: int) -> None:
        journal = self._journal or []
        for op, name, t in reversed(journal[mark:]):
            q = quad(t, to_oxigraph(name))
            if op == "add":
                self._ox.remove(q)
            else:
                self._ox.add(q)
        del journal[mark:]

    def query(self, text: str, bindings: dict[str, Node] | None = None, *, prepared: bool = False) -> Result:
        """Run a query; ``prepared`` (agrikb's own queries) puts the bound terms in place of their
        variables, otherwise they come as a leading ``VALUES`` row, exactly as initial bindings."""
        return self.query_graphs(text, bindings, prepared=prepared)

    def query_graphs(self, text: str, bindings: dict[str, Node] | None = None, *, prepared: bool = False,
                     graphs: Iterable[URIRef] | None = None) -> Result:
        """:meth:`query` with ``graphs`` as the default graph (and the only named ones), or all of
        the store's named graphs (None)."""
        text = inline(text, bindings) if prepared else bound(text, bindings)
        try:  # pyoxigraph evaluates lazily: its errors come while the answer is read, too
            if graphs is None:
                answer = self._ox.query(text, use_default_graph_as_union=True)
            else:
                names: list[Any] = [to_oxigraph(g) for g in graphs]
                answer = self._ox.query(text, default_graph=names, named_graphs=names)
            return _result(answer)
        except (SyntaxError, ValueError, OSError) as e:  # pyoxigraph's parse and evaluation errors
            raise InputError(f"query: {type(e).__name__}: {str(e).splitlines()[0]}") from None


def _result(answer: Any) -> Result:
    """A pyoxigraph query answer read whole, as an rdflib result."""
    if isinstance(answer, bool | ox.QueryBoolean):
        result = Result("ASK")
        result.askAnswer = bool(answer)
        return result
    if isinstance(answer, ox.QueryTriples):
        result = Result("CONSTRUCT")
        g = Graph()
        for t in answer:
            g.add((from_oxigraph(t.subject), from_oxigraph(t.predicate), from_oxigraph(t.object)))
        result.graph = g
        return result
    variables = [Variable(v.value) for v in answer.variables]
    names = [v.value for v in answer.variables]
    result = Result("SELECT")
    result.vars = variables
    result.bindings = [{v: from_oxigraph(row[n]) for v, n in zip(variables, names, strict=True)
                        if row[n] is not None} for row in answer]
    return result


class MirrorStore(OxigraphMemoryStore):
    """A local copy (in memory, or on disk in ``view``) of the world graphs kept in a
    :class:`~agrikb.kb.backends.Backend`.

    Reads and queries run on the copy; each transaction goes to the backend as one guarded update
    (see :func:`agrikb.kb.backends.commit`). The ontology, the skills and the inferred facts stay
    local: every process derives them the same way. ``dataset`` names the graphs remotely, so that
    one server can hold several world models.
    """

    def __init__(self, backend: Backend, dataset: str | None = None, *, drop_incomplete: bool = False,
                 outbox: Outbox | None = None, chunk: int | None = None, view: str | Path | None = None) -> None:
        super().__init__()
        #: The directory the copy is kept in (an Oxigraph database, emptied at open), so that a
        #: robot process holds in memory only what its queries read; None: the copy is in memory.
        self.view = None if view is None else Path(view).expanduser()
        if self.view is not None:
            self._ox = open_view(self.view)
            self._ds = Dataset(store=rdflib_view(self._ox), default_union=True)
        self._flushed = time.monotonic()
        try:
            self._open(backend, dataset, drop_incomplete, outbox, chunk)
        except BaseException:
            self._release()  # a copy on disk is not left locked by a view that never opened
            raise

    def _open(self, backend: Backend, dataset: str | None, drop_incomplete: bool, outbox: Outbox | None,
              chunk: int | None) -> None:
        self.backend = backend
        self.shared = backend.shared
        prefix = f"urn:agrikb:dataset:{quote(dataset, safe='')}:" if dataset else str(GRAPH)
        self._remote = {g: URIRef(prefix + str(g)[len(str(GRAPH)):]) for g in SHARED_GRAPHS}
        self._commits = URIRef(prefix + "commits")
        self._owner_graph = URIRef(prefix + "owner")
        self._marks = URIRef(prefix + "marks")  # an import written in place that is not whole yet
        self._local = {remote: local for local, remote in self._remote.items()}
        self._writer = URIRef(f"urn:agrikb:writer:{uuid.uuid4()}")  # this view, in the change feed
        self._known: dict[URIRef, int | None] = {}  # the commits the view reflects: marker -> number
        self._applied: deque[Change] = deque(maxlen=feed.WINDOW)  # since the last whole read
        self._horizon: int | None = None  # the highest number of an applied commit no longer kept
        self._epoch: str | None = None  # the dataset's, as the view last read it (see clear)
        self._unplaced: str | None = None  # why the view's own last commit cannot be placed in the feed
        self._refreshed = Refreshed(whole=True, reason="the view was opened")
        self._unsettled = False
        #: Where transactions wait while the backend does not answer (see :mod:`agrikb.kb.outbox`);
        #: None: a transaction the backend does not take fails instead.
        self.outbox = outbox
        self._offline_until = 0.0  # while the backend did not answer: when to ask it again
        self._pause = 0.0
        self._waited: list[float] = []  # seconds each transaction committed from the outbox waited
        #: The most triples one request to a shared backend carries; a larger transaction is sent
        #: ahead in parts and committed by one last update (see :func:`agrikb.kb.backends.commit`).
        self.chunk = chunk or 20_000
        self._guards = max(1, chunk // 500) if chunk else None
        self._rows = GUARD_ROWS if chunk else None  # relations a guard pattern names
        #: Called once the backend applied a commit, before the transaction returns, with the number
        #: of commits the view knows, that one included (for tracing, and for tests that stop a
        #: process inside a commit); :attr:`last_sequence` is the commit's number in the feed.
        self.commit_hooks: list[Callable[[int], None]] = []
        #: The number the change feed gave this view's last commit: the order the server applied
        #: it in, where no other commit has the same (see :mod:`agrikb.kb.feed`); None: none yet,
        #: or one not in the feed.
        self.last_sequence: int | None = None
        if self.shared and self.import_unfinished():
            if not drop_incomplete:
                named, which = (f" --dataset {dataset}", f", dataset {dataset}") if dataset else ("", "")
                raise InputError(f"{backend.location}{which}: an import to this dataset is "
                                 "under way or did not finish, so it holds no whole world; `agrikb load --store "
                                 f"sparql:{backend.location}{named} --drop-incomplete FILE` drops it and imports again")
            self.backend.update(" ; ".join(f"DROP SILENT GRAPH <{g}>" for g in [*self._remote.values(), self._marks]))
        if self.outbox is not None and self.outbox.entries and not self._flush():  # a restarted robot's, first
            raise StoreUnavailableError(f"{backend.location}: no answer; {len(self.outbox.entries)} transactions "
                                        f"wait in {self.outbox.path}")
        self.refresh(force=True)

    @property
    def remote_graphs(self) -> Mapping[URIRef, URIRef]:
        """Each world graph this view shares (by its local name), by the name the backend has it under."""
        return dict(self._remote)

    @property
    def memory_bound(self) -> bool:
        """Whether the copy is on disk, and what reads it should hold little in memory at once (the
        reasoner closes it in parts; see :class:`agrikb.kb.reasoning.RuleReasoner`)."""
        return self.view is not None

    @property
    def guards(self) -> int | None:
        """The most guard patterns (of :data:`GUARD_ROWS` relations each) one update carries: one
        for each 500 statements of a ``chunk`` given when the store was made, no limit without
        one. A transaction with more has them asked ahead of its update (see
        :func:`agrikb.kb.backends.commit`)."""
        return self._guards

    def import_unfinished(self) -> bool:
        """Whether an import written in place into this dataset (its first) is not whole yet."""
        return self.backend.ask(f"ASK {{ GRAPH <{self._marks}> {{ ?s ?p ?o }} }}")

    def refresh(self, force: bool = False) -> bool:
        """Apply what other writers committed since the view last looked, from the change feed
        (:mod:`agrikb.kb.feed`), or, where the feed cannot be replayed (or ``force``), read the
        whole world again; :meth:`refreshed` says which, and why. True if the view changed."""
        if self._journal is not None:  # the reload would go out as this transaction's own writes
            raise AgrikbError("a shared view cannot be refreshed inside a transaction; refresh before it "
                              "(WorldModel.transact does, before each attempt)")
        if not force and not self.shared:
            return False
        if force or self.outbox is None:
            return self._refresh(force)
        if time.monotonic() < self._offline_until or not self._flush():
            return False  # the link is down: the view decides on what it holds
        try:
            return self._refresh(force)
        except StoreUnavailableError as e:  # raised before the view changed (see _read_whole)
            if e.sent:
                raise
            self._went_offline()
            return False

    def _refresh(self, force: bool) -> bool:
        reason = "asked to read the whole world" if force else None
        if not force:
            count, epoch = self._head()
            if epoch == self._epoch and count == len(self._known):
                self._unplaced = None  # nothing came between: the view's own commits are where they are
                return False
            if self.import_unfinished():
                return False  # another writer's first import is on its way: the view keeps what it holds
            if epoch != self._epoch:
                reason = "the dataset was emptied and written again, or the view lost track of it"
            elif self._unplaced is not None:
                reason = self._unplaced
            else:
                found = self._settled_feed((count, epoch))
                if isinstance(found, str):
                    reason = found
                else:
                    self._replay(found)
                    return True
        self._read_whole(reason or "")
        return True

    def _settled_feed(self, head: tuple[int, str | None]) -> list[Change] | str:
        """:meth:`_feed`, read again until the dataset's head (``head`` before it) is the same after
        it: a store that does not answer a query from one snapshot (Virtuoso reads what is
        committed as it goes) may show a commit applied meanwhile in part."""
        for _ in range(SETTLE):
            if head[1] != self._epoch:
                return "the dataset was emptied and written again, or the view lost track of it"
            found = self._feed()
            after = self._head()
            if after == head:
                return found
            head = after
        return "the dataset kept changing while the view read its change feed"

    def refreshed(self) -> Refreshed:
        """What the last :meth:`refresh` that changed the view did."""
        return self._refreshed

    def _head(self) -> tuple[int, str | None]:
        """How many commits the dataset holds, and its epoch."""
        rows = self.backend.select(
            f"SELECT ?n ?epoch WHERE {{ {{ SELECT (COUNT(?m) AS ?n) WHERE {{ GRAPH <{self._commits}> "
            f"{{ ?m <{COMMITTED}> true }} }} }} {{ SELECT (MAX(STR(?e)) AS ?epoch) WHERE {{ GRAPH <{self._commits}> "
            f"{{ <{COUNTER}> <{EPOCH}> ?e }} }} }} }}")
        row = rows[0] if rows else {}
        epoch = row.get("epoch")
        return int(row.get("n", 0)), None if epoch is None else str(epoch)

    def _feed(self) -> list[Change] | str:
        """The commits the view has not applied, in the order to apply them, or why the feed cannot
        be replayed. One query: the count of every commit comes from the same snapshot as the new
        ones, so a commit the view neither knows nor is given is one older than what it asked for."""
        low = max((n for n in self._known.values() if n is not None), default=0) - feed.WINDOW
        known = ", ".join(f"<{m}>" for m, n in self._known.items() if n is None or n > low)
        # NOT IN, not NOT EXISTS over VALUES (Virtuoso's compiler fails on that); none, no filter
        # (Oxigraph takes NOT IN () for false)
        unknown = f"FILTER (?m NOT IN ({known}))" if known else ""
        rows = self.backend.select(
            f"SELECT ?m ?n ?added ?removed ?w ?total WHERE {{ {{ SELECT (COUNT(?x) AS ?total) WHERE {{ "
            f"GRAPH <{self._commits}> {{ ?x <{COMMITTED}> true }} }} }} UNION {{ "
            f"GRAPH <{self._commits}> {{ ?m <{COMMITTED}> true "
            f"OPTIONAL {{ ?m <{SEQUENCE}> ?n ; <{ADDED}> ?added ; <{REMOVED}> ?removed }} "
            f"OPTIONAL {{ ?m <{WRITER}> ?w }} }} "
            f"FILTER (!BOUND(?n) || ?n > {low}) {unknown} }} }}")
        count = next((int(r["total"]) for r in rows if "total" in r), 0)
        rows = [r for r in rows if "m" in r]
        if len(self._known) + len(rows) != count:
            return f"{count - len(self._known) - len(rows)} commits are older than the part of the feed this view reads"
        if any("n" not in r for r in rows):
            return "a commit too large for the change feed (an import, or one sent ahead in parts)"
        if any("added" not in r or "removed" not in r for r in rows):
            return "a commit read in part"
        new = [Change(URIRef(str(r["m"])), int(r["n"]), feed.decode(str(r["removed"]), self._local),
                      feed.decode(str(r["added"]), self._local), URIRef(str(r["w"])) if "w" in r else None)
               for r in rows]
        return feed.replay_order(list(self._applied), new, horizon=self._horizon,
                                 numbers=[n for n in self._known.values() if n is not None])

    def _replay(self, changes: list[Change]) -> None:
        """Apply ``changes`` (in their order) to the local copy."""
        before: dict[Located, bool] = {}
        for c in changes:
            for graph, t in (*c.removed, *c.added):
                before.setdefault((graph, t), quad(t, to_oxigraph(graph)) in self._ox)
            for graph, t in c.removed:  # straight into the copy: nothing here is this view's to commit
                q = quad(t, to_oxigraph(graph))
                if q in self._ox:
                    self._ox.remove(q)
            for graph, t in c.added:
                self._ox.add(quad(t, to_oxigraph(graph)))
            self._keep(c)
        now = {key: quad(key[1], to_oxigraph(key[0])) in self._ox for key in before}
        self.written()
        self._refreshed = Refreshed(whole=False, commits=len(changes),
                                    added=tuple(k for k, was in before.items() if not was and now[k]),
                                    removed=tuple(k for k, was in before.items() if was and not now[k]))

    def _keep(self, change: Change) -> None:
        """Count ``change`` as applied, and keep it to check later commits against."""
        if len(self._applied) == self._applied.maxlen:
            oldest = self._applied[0].sequence
            self._horizon = oldest if self._horizon is None else max(self._horizon, oldest)
        self._applied.append(change)
        self._known[change.marker] = change.sequence

    def _read_whole(self, reason: str) -> None:
        """Read the commits, the epoch and the world graphs (see :meth:`_read_all`). When the
        commits made meanwhile cannot be replayed, the view reads the whole world again (a few
        times, then at its next refresh). A backend that stops answering before every graph of
        the first attempt came in leaves the view as it was; one that stops later leaves it to be
        read whole at the next refresh."""
        for _ in range(SETTLE):
            head = self._head()
            if self._read_all(head):
                break
        else:
            self._epoch = _LOST
        self._refreshed = Refreshed(whole=True, reason=reason)

    def _read_all(self, head: tuple[int, str | None]) -> bool:
        """:meth:`_read_whole`'s one attempt, the dataset's head ``head`` before it; whether the
        view is settled after it.

        The commits and the epoch are read first, then each world graph, each in a request of its
        own (no snapshot spans them); the view changes only once every graph came in whole. Every
        commit read first is in the graphs read after it, so what a commit applied meanwhile did
        is made whole by replaying the feed from the commits read first, however many there are:
        replaying a commit already there changes nothing."""
        rows = self.backend.select(
            f"SELECT ?s ?o ?g WHERE {{ {{ GRAPH <{self._commits}> {{ ?s <{COMMITTED}> true "
            f"OPTIONAL {{ ?s <{SEQUENCE}> ?o }} }} }} UNION {{ GRAPH <{self._commits}> {{ <{COUNTER}> <{EPOCH}> ?o }} "
            f"BIND (<{COUNTER}> AS ?g) }} }}")
        known: dict[URIRef, int | None] = {}
        epoch: str | None = None
        for r in rows:
            if "g" in r:  # two writers emptying it at once leave two: the greatest counts, as in _head
                epoch = max(epoch or "", str(r.get("o")))
            else:
                known[URIRef(str(r["s"]))] = int(r["o"]) if "o" in r else None
        spooled: dict[URIRef, BinaryIO] = {}
        selected: dict[URIRef, list[Triple]] = {}
        try:
            for local, remote in self._remote.items():
                spool = self._spool()
                try:
                    streamed = self.backend.read_graph(remote, spool)
                except BaseException:
                    spool.close()
                    raise
                if streamed:
                    spooled[local] = spool
                else:
                    spool.close()
                    selected[local] = self._select_graph(remote)
            # nothing above changed the view, and nothing below asks the backend
            try:
                for local in self._remote:
                    if local in spooled:
                        self._load_graph(local, spooled[local])
                    else:
                        self.replace(local, selected.pop(local))
            except BaseException as e:  # a graph replaced in part: the next refresh reads the whole world
                self._epoch = _LOST
                if isinstance(e, SyntaxError):
                    raise StoreUnavailableError(f"{self.backend.location}: the server's answer broke off "
                                                f"({str(e).splitlines()[0][:200]}); the view is read whole at its "
                                                "next refresh", sent=True) from None
                raise
        finally:
            for spool in spooled.values():
                spool.close()
        self._known, self._epoch, self._horizon, self._unplaced = known, epoch, None, None
        self._applied.clear()
        try:
            after = self._head()
            if after == head == (len(known), epoch):
                return True  # nothing was committed during the read: it saw one state
            found = self._settled_feed(after)
            if isinstance(found, str):
                return False
            self._replay(found)
            return True
        except StoreUnavailableError:
            self._epoch = _LOST
            return True

    def _select_graph(self, remote: URIRef) -> list[Triple]:
        """The statements of the backend's graph ``remote``, each literal as this view would have
        written it, whatever form the server gives it in."""
        rows = self.backend.select(f"SELECT ?s ?p ?o ?t WHERE {{ GRAPH <{remote}> {{ ?s ?p ?o }} "
                                   "BIND (DATATYPE(?o) AS ?t) }", exact=True)
        return [(r["s"], r["p"], written_form(r["o"], str(r["t"]) if "t" in r else None)
                 if isinstance(r["o"], Literal) else r["o"]) for r in rows]

    def _spool(self) -> BinaryIO:
        """Where a graph read whole waits until the others came in: beside the view on disk, or
        in memory."""
        return tempfile.TemporaryFile(dir=self.view) if self.view is not None else io.BytesIO()

    def _load_graph(self, local: URIRef, spool: BinaryIO) -> None:
        """Put the N-Triples in ``spool`` in place of the view's graph ``local``."""
        g = to_oxigraph(local)
        self._ox.clear_graph(g)
        spool.seek(0)
        batch: list[ox.Quad] = []
        for q in ox.parse(spool, format=ox.RdfFormat.N_TRIPLES):
            batch.append(ox.Quad(q.subject, q.predicate, q.object, g))
            if len(batch) == LOAD_BATCH:
                self._ox.extend(batch)
                batch = []
                self.written()
        self._ox.extend(batch)
        self.written()

    def add(self, name: URIRef, triples: Iterable[Triple]) -> None:
        with self.transaction():
            super().add(name, triples)

    def remove(self, name: URIRef, triples: Iterable[Triple]) -> None:
        with self.transaction():
            super().remove(name, triples)

    @contextmanager
    def transaction(self) -> Iterator[None]:
        outer = self._journal is None
        with super().transaction():
            yield
            if outer:
                self._push(self._journal or [])
        if outer:
            self.written()

    def _push(self, journal: list[tuple[str, URIRef, Triple]]) -> None:
        merged = self._unsettled and self.outbox is not None  # an outbox transaction still to repair
        self._unsettled = False
        first: dict[tuple[URIRef, Triple], bool] = {}
        last: dict[tuple[URIRef, Triple], bool] = {}
        for op, name, t in journal:
            if name not in self._remote:
                continue
            first.setdefault((name, t), op == "remove")  # present before the transaction?
            last[(name, t)] = op == "add"
        removes: dict[URIRef, list[Triple]] = {}
        adds: dict[URIRef, list[Triple]] = {}
        for key, was in first.items():
            name, t = key
            if was and not last[key]:
                removes.setdefault(self._remote[name], []).append(t)
            elif not was and last[key]:
                adds.setdefault(self._remote[name], []).append(t)
        if removes or adds:
            if self.outbox is not None and (time.monotonic() < self._offline_until or not self._flush()):
                self.outbox.append(removes, adds)  # behind the others: they are committed in order
                self._unsettled = self._unsettled or merged
                return
            remote = self._remote[GRAPH.asserted]
            try:
                guards = creation_guards(remote, adds.get(remote, []), removes.get(remote, []), rows=self._rows)
                marker, number = commit(self.backend, removes, adds, self._commits, guards,
                                        chunk=self.chunk, guards=self.guards, writer=self._writer)
            except StoreUnavailableError as e:
                if e.sent:  # it may still be applied, after this view's next commit: no longer "in order"
                    self._writer = URIRef(f"urn:agrikb:writer:{uuid.uuid4()}")
                elif self.outbox is not None:  # nothing reached the server: it waits in the outbox
                    self._went_offline()
                    self.outbox.append(removes, adds)
                    return
                raise
            self._committed(adds.get(remote, []), marker, number, removes, adds)
        self._unsettled = self._unsettled or merged

    def _went_offline(self) -> None:
        """The backend did not answer: ask it again after a pause (half a second, doubling to eight)."""
        self._pause = min(8.0, max(0.5, self._pause * 2))
        self._offline_until = time.monotonic() + self._pause

    def _flush(self) -> bool:
        """Commit the outbox's transactions, oldest first; whether it is empty then. One whose
        removed statements another writer changed meanwhile is merged: it removes what is still
        there, adds what it added, and a relation left with two current values is repaired by the
        world model as a race is (the newest value kept). A backend that does not answer leaves the
        rest queued."""
        assert self.outbox is not None
        remote = self._remote[GRAPH.asserted]
        unsettled = False
        while self.outbox.entries:
            entry = self.outbox.entries[0]
            removes, adds = dict(entry.removes), dict(entry.adds)
            created = list(adds.get(remote, []))
            absent = creation_guards(remote, created, list(removes.get(remote, [])), rows=self._rows)
            marker = URIRef(f"urn:agrikb:commit:{entry.id}")  # the entry's own: sent twice, applied once
            try:
                if self.backend.ask(f"ASK {{ GRAPH <{self._commits}> {{ <{marker}> <{COMMITTED}> true }} }}"):
                    self.outbox.drop_first()  # applied, but its answer or the entry's removal was lost
                    continue
                for _ in range(SETTLE):
                    try:
                        marker, number = commit(self.backend, removes, adds, self._commits, absent, chunk=self.chunk,
                                                guards=self.guards, writer=self._writer, marker=marker)
                        break
                    except ConflictError:  # merge: what is still there, and no guard
                        removes = {g: [t for t in ts if self.backend.ask(
                            f"ASK {{ GRAPH {sparql_term(g)} {{ {' '.join(sparql_term(x) for x in t)} }} }}")]
                                   for g, ts in removes.items()}
                        absent = []
                else:
                    self._went_offline()  # other writers kept changing the same facts: later, again
                    return False
            except StoreUnavailableError as e:
                if e.sent:
                    self._writer = URIRef(f"urn:agrikb:writer:{uuid.uuid4()}")
                self._went_offline()
                return False
            self._committed(created, marker, number, removes, adds)
            unsettled = unsettled or self._unsettled
            self.outbox.drop_first()
            self._waited.append(time.time() - entry.queued_at)
        self._unsettled, self._pause, self._offline_until = unsettled, 0.0, 0.0
        return True

    def link_report(self) -> dict[str, Any] | None:
        """What waited for the backend since the last report: ``queued`` (transactions in the
        outbox now), ``committed`` (taken from it since) and ``waited_s`` (the longest wait of
        those); None when nothing waited."""
        if self.outbox is None or (not self.outbox.entries and not self._waited):
            return None
        out: dict[str, Any] = {"queued": len(self.outbox.entries), "committed": len(self._waited)}
        if self._waited:
            out["waited_s"] = round(max(self._waited), 3)
        self._waited = []
        return out

    def _committed(self, created: list[Triple], marker: URIRef, number: int | None,
                   removes: Mapping[URIRef, Sequence[Triple]], adds: Mapping[URIRef, Sequence[Triple]]) -> None:
        """Count a commit just applied (``marker``, its ``number`` in the feed, what it removed and
        added by remote graph), whose asserted additions are ``created`` (the statements of
        relations among them are enough), and check whether it met a concurrent writer's."""
        self.last_sequence = number
        for hook in self.commit_hooks:
            hook(len(self._known) + 1)
        if number is None:
            self._known[marker] = None
            self._unplaced = "this view's own commit is not in the change feed (an import, or one sent ahead in parts)"
        else:
            def local(changes: Mapping[URIRef, Sequence[Triple]]) -> frozenset[Located]:
                return frozenset((self._local[g], t) for g, ts in changes.items() for t in ts)
            self._keep(Change(marker, number, local(removes), local(adds), self._writer))
        found = doubles(self._remote[GRAPH.asserted], created, rows=self._rows) if self.shared else []
        # Committed, but when the check cannot be made, not known to be doubled: `agrikb repair` finds it.
        with suppress(AgrikbError):
            self._unsettled = any_match(self.backend, found, per_query=self.guards or max(1, len(found)))

    def commit_import(self, added: Mapping[URIRef, Sequence[OxTriple]]) -> None:
        """Commit to the backend, as one transaction, what a bulk import wrote straight into the
        local copy: pyoxigraph triples by world graph (those of the graphs the backend keeps are
        sent), in chunks of :attr:`chunk` statements a request. Into a dataset that holds nothing
        they go straight into place under an *incomplete* mark that makes views refuse the dataset
        until the last update commits (:func:`agrikb.kb.backends.import_in_place`); into one that
        holds a world, ahead into staging graphs that no view reads, moved into place by one guarded
        update (:func:`agrikb.kb.backends.commit`). Raises what a transaction's commit raises; the
        caller removes the import from the local copy then."""
        if self._journal is not None:
            raise AgrikbError("a bulk import is committed outside a transaction")
        self._refuse_while_queued("an import")
        self._unsettled = False
        lines = {self._remote[g]: [ntriples(t) for t in ts] for g, ts in added.items() if g in self._remote and ts}
        if not lines:
            return
        remote = self._remote[GRAPH.asserted]
        created = [triple(t) for t in added.get(GRAPH.asserted, ()) if t[1] in _RELATIONAL]
        first = self.shared and not self.backend.ask(  # nothing to guard against: written in place
            "ASK { " + " UNION ".join(f"{{ GRAPH <{g}> {{ ?s ?p ?o }} }}" for g in self._remote.values()) + " }")
        try:
            placed = (import_in_place(self.backend, lines, self._commits, self._marks, chunk=self.chunk)
                      if first else None)
            if placed is not None:
                self._committed(created, placed, None, {}, {})
                return
            marker, number = commit(self.backend, {}, lines, self._commits,
                                    creation_guards(remote, created, [], rows=self._rows),
                                    chunk=self.chunk, guards=self.guards, writer=self._writer)
            self._committed(created, marker, number, {}, {self._remote[g]: [triple(t) for t in ts]
                                                         for g, ts in added.items() if g in self._remote})
        except ConflictError:
            raise  # nothing was written
        except BaseException as e:
            if not isinstance(e, StoreUnavailableError) or e.sent:
                self._epoch = _LOST  # the backend may hold the import the caller takes out of the view: read it again
            raise

    def unsettled(self) -> bool:
        """Whether the last commit met a concurrent writer's: a relation it gave a current value has
        two, or a relation it created has a twin between the same objects. The engine applied both
        updates (each guard held on its snapshot), or a transaction from the outbox was merged;
        the world model then repairs them (and says so with :meth:`settled`)."""
        return self._unsettled

    def settled(self) -> None:
        self._unsettled = False

    def commits(self) -> int:
        """How many transactions the store has committed, by every writer (its commit markers)."""
        return self._head()[0]

    def _refuse_while_queued(self, what: str) -> None:
        if self.outbox is not None and self.outbox.entries and not self._flush():
            raise StoreUnavailableError(f"{self.backend.location}: {len(self.outbox.entries)} transactions wait in "
                                        f"{self.outbox.path} for the server; {what} goes after them, once it "
                                        "answers; nothing was written")

    def clear(self) -> None:
        """Empty the dataset, its commits with it; a new epoch tells every other view to read it again."""
        self._refuse_while_queued("emptying the dataset")
        graphs = [*self._remote.values(), self._commits, self._marks]
        epoch = Literal(str(uuid.uuid4()))
        self.backend.update(" ; ".join(f"DROP SILENT GRAPH <{g}>" for g in graphs) +
                            f" ; INSERT DATA {{ GRAPH <{self._commits}> {{ <{COUNTER}> <{EPOCH}> {epoch.n3()} }} }}")
        for local in self._remote:
            self.replace(local, [])
        self._known, self._epoch, self._horizon, self._unplaced = {}, str(epoch), None, None
        self._applied.clear()

    def owner(self) -> str | None:
        rows = self.backend.select(f"SELECT ?who WHERE {{ GRAPH <{self._owner_graph}> {{ <{OWNER}> ?p ?who }} }}")
        return str(rows[0]["who"]) if rows else None

    def claim(self, owner: str) -> None:
        self.backend.update(f"DROP SILENT GRAPH <{self._owner_graph}> ; INSERT DATA {{ GRAPH <{self._owner_graph}> "
                            f"{{ <{OWNER}> <{OWNER}By> {Literal(owner).n3()} }} }}")

    def close(self) -> None:
        """Let go of the backend, and of a copy on disk (its lock with it): the store is not used
        after this."""
        try:
            self.backend.close()
        finally:
            self._release()

    def _release(self) -> None:
        if self.view is not None and hasattr(self, "_ds"):
            self.release_database()

    def written(self) -> None:
        """Hand what a copy on disk holds in memory (RocksDB's write buffers, which grow to gigabytes
        under a load) to its files, at most every :data:`FLUSH_EVERY` seconds; nothing for a copy
        in memory. The view calls it after it writes; the reasoner between parts of a closure."""
        if self.view is not None and time.monotonic() - self._flushed >= FLUSH_EVERY:
            self._ox.flush()
            self._flushed = time.monotonic()


#: The file that marks a directory as a view's copy (see :func:`open_view`), which may be emptied.
VIEW_MARK = "agrikb-view"


def open_view(path: Path) -> ox.Store:
    """An empty Oxigraph database in ``path`` for a view's copy: a new directory, an empty one, or
    a view's copy left by an earlier process (emptied). Any other directory is refused with an
    :class:`InputError`, and nothing in it is touched: it may be a disk store."""
    if path.exists() and not path.is_dir():
        raise InputError(f"{path}: not a directory, so it cannot hold a view's copy")
    if path.exists() and any(path.iterdir()) and not (path / VIEW_MARK).is_file():
        raise InputError(f"{path}: a directory that is neither empty nor a view's copy (a disk store?); nothing "
                         "in it was touched; give the view a directory of its own (view=DIR in the sparql: spec)")
    try:
        path.mkdir(parents=True, exist_ok=True)
        if not (path / VIEW_MARK).is_file():
            (path / VIEW_MARK).write_text("a copy of a shared world model, emptied whenever a view opens it\n",
                                          encoding="utf-8")
        store = ox.Store(str(path))
    except OSError as e:
        why = str(e).splitlines()[0]
        held = "; another process has it open" if "lock" in why.lower() else ""
        raise InputError(f"{path}: cannot open a view's copy there ({why}){held}") from None
    store.clear()
    return store


#: How many times a view reads the change feed again while the dataset changes under the read.
SETTLE = 5

#: Statements a view puts in its copy at once, when it reads a graph whole.
LOAD_BATCH = 50_000

#: Seconds between two flushes of a copy on disk (see :meth:`MirrorStore.written`).
FLUSH_EVERY = 2.0

#: An epoch no dataset has: the view reads the whole world at its next refresh.
_LOST = "urn:agrikb:epoch:lost"


@dataclass(frozen=True)
class Refreshed:
    """What a shared view's refresh did: applied ``commits`` from the change feed, which ``added``
    and ``removed`` these statements (by local graph), or read the ``whole`` world again, and why."""

    whole: bool
    reason: str = ""
    commits: int = 0
    added: tuple[Located, ...] = ()
    removed: tuple[Located, ...] = ()


_RELATION_CLASSES = frozenset(kind_class(k) for k in RelationKind)
#: The predicates :func:`creation_guards` and :func:`doubles` read of what a transaction adds.
_RELATIONAL = frozenset(to_oxigraph(p) for p in (RDF.type, AGK.currentValue, AGK.source, AGK.target))


def creation_guards(graph: URIRef, added: list[Triple], removed: list[Triple], *,
                    rows: int | None = None) -> list[str]:
    """What another writer must not have made meanwhile for a transaction that adds ``added`` to
    ``graph`` and removes ``removed``, as SPARQL patterns (see :func:`agrikb.kb.backends.commit`).

    Removed triples are guarded by the update itself; what is new needs these: a relation that gains
    a current value without losing one must still have none (two writers creating the same
    relation), and a new relation must not meet another of its kind between the same objects, in
    either direction (two writers creating it from opposite ends).
    With ``rows``, each pattern covers at most that many relations' ends or values, so that a
    server compiles each one in bounded space; without, one pattern covers them all.
    """
    losing = {s for s, p, _ in removed if p == AGK.currentValue}
    gaining = sorted({s for s, p, _ in added if p == AGK.currentValue and s not in losing}, key=str)
    pairs = _pairs(added, {s for s, p, o in removed if p == RDF.type and o in _RELATION_CLASSES})
    return ([_union([f"GRAPH <{graph}> {{ {sparql_term(s)} <{AGK.currentValue}> ?any }}" for s in part])
             for part in _parts(gaining, rows)] + [_twin(graph, part) for part in _parts(pairs, rows)])


def doubles(graph: URIRef, added: list[Triple], *, rows: int | None = None) -> list[str]:
    """SPARQL patterns that match, after a commit that added ``added`` to ``graph``, when a
    concurrent commit made the same as it did: a relation it gave a current value has two, or a
    relation it created has a twin of its kind between the same objects; ``rows`` as
    :func:`creation_guards` has it."""
    gaining = sorted({s for s, p, _ in added if p == AGK.currentValue}, key=str)
    return ([f"{values_block(['new'], ([s] for s in part))} GRAPH <{graph}> {{ ?new "
             f"<{AGK.currentValue}> ?one , ?two }} FILTER (?one != ?two)" for part in _parts(gaining, rows)] +
            [_twin(graph, part) for part in _parts(_pairs(added, set()), rows)])


_T = TypeVar("_T")

#: The most relations (or values) one guard pattern of :func:`creation_guards` or :func:`doubles`
#: names on a store given a chunk: Virtuoso's SPARQL compiler refuses a pattern of a few hundred.
GUARD_ROWS = 50


def _parts(rows: Sequence[_T], size: int | None) -> list[Sequence[_T]]:
    if size is None:
        return [rows] if rows else []
    return [rows[k:k + size] for k in range(0, len(rows), size)]


def _pairs(added: list[Triple], unmade: set[Node]) -> list[tuple[Node, ...]]:
    """For each relation that ``added`` creates (and that is not in ``unmade``): its IRI, kind and
    ends, once in each direction."""
    kinds = {s: o for s, p, o in added if p == RDF.type and o in _RELATION_CLASSES and s not in unmade}
    ends: dict[Node, dict[Node, Node]] = {}
    for s, p, o in added:
        if s in kinds and p in (AGK.source, AGK.target):
            ends.setdefault(s, {})[p] = o
    rows: list[tuple[Node, ...]] = []
    for rel in sorted(kinds, key=str):
        a, b = ends.get(rel, {}).get(AGK.source), ends.get(rel, {}).get(AGK.target)
        if a is not None and b is not None:
            rows += [(rel, kinds[rel], a, b), (rel, kinds[rel], b, a)]
    return rows


def _twin(graph: URIRef, rows: Sequence[tuple[Node, ...]]) -> str:
    # Each row's terms written in place, not bound by VALUES: inside an update's FILTER NOT EXISTS,
    # Oxigraph walks the pattern before it joins a VALUES block (every relation of the world).
    t = sparql_term
    return _union([f"GRAPH <{graph}> {{ ?other <{AGK.source}> {t(a)} ; <{AGK.target}> {t(b)} ; a {t(kind)} }} "
                   f"FILTER (?other != {t(new)})" for new, kind, a, b in rows])


def _union(patterns: Sequence[str]) -> str:
    """The SPARQL union of group graph patterns, nested as a balanced tree: a flat chain of many
    (an import's thousands of relations) is as deep as it is long, and overflows a server's stack."""
    if len(patterns) == 1:
        return patterns[0]
    half = len(patterns) // 2
    return f"{{ {_union(patterns[:half])} }} UNION {{ {_union(patterns[half:])} }}"
