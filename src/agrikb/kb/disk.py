"""A world model on disk, used in place: the Oxigraph database (RocksDB) in a directory is the
store itself, read and queried where it lies, with no copy of the world in memory.

Each write goes to the database as it is made, so that the transaction's own reads (a query, the
integrity check, the reasoner) see it. What makes a transaction whole on disk is its undo log,
kept in the database beside the world: before the first write of a transaction an *open* mark is
written, and before each statement is first touched, whether it was there before the transaction
(graph ``urn:agrikb:undo:present:G``) or not (``urn:agrikb:undo:absent:G``). The transaction
commits when the mark is removed (one atomic write); the log is then cleared. A store opened with
the mark still there was left inside a transaction (the process killed, the disk full): the log
puts every statement it touched back as it was, and :attr:`DiskStore.recovered` says so.

The closure is kept too: :meth:`DiskStore.keep_closure` records the fingerprint of what it was
computed from once the world model has brought it up to date, and the first write to the asserted
statements or the ontology after that removes the record, outside the undo log (a rolled-back
transaction does not make a closure it may have changed valid again).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

import pyoxigraph as ox
from rdflib import Dataset, URIRef
from rdflib.query import Result
from rdflib.term import Node

from ..errors import InputError, StoreWriteError
from .backends import OxigraphFile
from .namespace import GRAPH, VALUE_PREDICATES
from .store import WORLD_GRAPHS, MemoryStore, OxigraphMemoryStore, rdflib_view
from .terms import Triple, quad, to_oxigraph, triple

_META = ox.NamedNode("urn:agrikb:meta")
_IMPORT = ox.Quad(ox.NamedNode("urn:agrikb:import"), ox.NamedNode("urn:agrikb:state"), ox.Literal("open"), _META)
_INTEGER = ox.NamedNode("http://www.w3.org/2001/XMLSchema#integer")
_OPEN = ox.Quad(ox.NamedNode("urn:agrikb:transaction"), ox.NamedNode("urn:agrikb:state"), ox.Literal("open"), _META)
_COMMITS = (ox.NamedNode("urn:agrikb:commits"), ox.NamedNode("urn:agrikb:count"))
_CLOSURE = (ox.NamedNode("urn:agrikb:closure"), ox.NamedNode("urn:agrikb:fingerprint"))
_ONTOLOGY = (ox.NamedNode("urn:agrikb:ontology"), ox.NamedNode("urn:agrikb:fingerprint"))
_OWNER = (ox.NamedNode("urn:agrikb:owner"), ox.NamedNode("urn:agrikb:ownerBy"))
#: The graphs whose change can change the closure, and the predicates none of it reads.
_CLOSURE_INPUTS = frozenset(to_oxigraph(g) for g in (GRAPH.asserted, GRAPH.ontology))
_VALUES = frozenset(to_oxigraph(p) for p in VALUE_PREDICATES)
#: What a query of the world sees (not the undo log, nor the store's own records).
_QUERIED = (GRAPH.ontology, GRAPH.asserted, GRAPH.inferred, GRAPH.provenance, GRAPH.skills)


def refuse_unfinished(store: ox.Store, path: Path) -> None:
    """An :class:`InputError` for a database (opened for reading only) that a transaction or an
    import left unfinished: what it holds is not a whole world."""
    if _IMPORT in store:
        raise InputError(f"{path}: an import into this disk store did not finish, so it holds no whole world; "
                         f"`agrikb load --store disk:{path} --drop-incomplete FILE` drops it and imports again")
    if _OPEN in store:
        raise InputError(f"{path}: the last transaction on this disk store never finished; open it once for "
                         "writing to roll it back")


def _undo_graph(state: str, graph: Any) -> ox.NamedNode:
    return ox.NamedNode(f"urn:agrikb:undo:{state}:{graph.value}")


class BulkImport:
    """What :meth:`DiskStore.bulk_import` hands the bulk loader: where to log what it adds to the
    store (``logged``: the store held a world before)."""

    def __init__(self, *, logged: bool) -> None:
        self.logged = logged

    def log(self, graph: ox.NamedNode) -> ox.NamedNode:
        """The graph of the undo log that must hold each statement a ``logged`` import adds to
        ``graph`` (an import into an empty store logs nothing: it is dropped whole if it does not
        finish)."""
        return _undo_graph("absent", graph)


class DiskStore(OxigraphMemoryStore):
    """The world model in an Oxigraph database in ``path``, in place (see the module's docstring).
    ``create``: make the directory if it does not exist; ``read_only``: open it for reading only (a
    directory this process cannot write is opened so anyway), where a write is an
    :class:`InputError` and nothing is written."""

    shared = False
    bulk_loads = True

    def __init__(self, path: str | Path, *, create: bool = False, read_only: bool = False,
                 drop_incomplete: bool = False) -> None:
        MemoryStore.__init__(self)
        self.path = Path(path)
        self.file = OxigraphFile(self.path, create=create, read_only=read_only)
        self._drop_incomplete = drop_incomplete
        self._ox = self.file.store
        self._ds = Dataset(store=rdflib_view(self._ox), default_union=True)
        self._first: dict[ox.Quad, bool] = {}  # each statement the open transaction touched: was it there?
        #: Called with a commit's number once it is durable, before the transaction returns (for
        #: tracing, and for tests that stop a process inside a commit).
        self.commit_hooks: list[Callable[[int], None]] = []
        #: How many statements the open of this store put back as they were before a transaction
        #: that never finished (0: the last one finished).
        self.recovered = 0
        self._broken = False  # a transaction neither committed nor undone: no more writes here
        self._stale_log = False  # an undo log left by a transaction that is over
        try:
            self._open()
        except BaseException:
            self.close()
            raise

    def _open(self) -> None:
        """Refuse a store an import never finished (or drop it), roll back a transaction that never
        finished, and clear an undo log a finished one left."""
        if self.file.read_only or _IMPORT in self._ox and not self._drop_incomplete:
            refuse_unfinished(self._ox, self.path)
        if _IMPORT in self._ox:
            self._drop_import()
        if _OPEN in self._ox:
            self.recovered = self._roll_back()
        elif not self.file.read_only and self._undo_graphs():
            self._clear_log()  # the process died after a commit point, before its log was cleared

    # ------------------------------------------------------------------ transactions

    @property
    def read_only(self) -> bool:
        """Whether the store was opened for reading only."""
        return self.file.read_only

    def _writable(self) -> None:
        if self.file.read_only:
            raise InputError(f"{self.path}: the disk store is open read-only; nothing was written")

    @contextmanager
    def _writing(self) -> Iterator[None]:
        """Writes to the database: an I/O error becomes one clear :class:`StoreWriteError`."""
        try:
            yield
        except OSError as e:
            raise StoreWriteError(f"{self.path}: cannot write the disk store ({str(e).splitlines()[0]}); the "
                                  "transaction was not committed") from None

    def _write(self, action: Callable[[], Any]) -> None:
        with self._writing():
            action()

    def _touch(self, graph: ox.NamedNode, quads: list[ox.Quad], present: bool) -> None:
        """Log, before they are written, the statements of ``quads`` this transaction touches first."""
        if not quads:
            return
        if graph in _CLOSURE_INPUTS and any(q.predicate not in _VALUES for q in quads):
            self.forget_closure()
        if not self._first:
            if self._stale_log:  # a log an I/O error left behind: not this transaction's
                self._clear_log()
                if self._stale_log:
                    raise StoreWriteError(f"{self.path}: cannot clear the disk store's undo log; the transaction "
                                          "was not committed")
            self._write(lambda: self._ox.add(_OPEN))
        fresh = [q for q in quads if q not in self._first]
        if fresh:
            undo = _undo_graph("present" if present else "absent", graph)
            self._write(lambda: self._ox.extend(ox.Quad(q.subject, q.predicate, q.object, undo) for q in fresh))
            for q in fresh:
                self._first[q] = present

    def add(self, name: URIRef, triples: Iterable[Triple]) -> None:
        self._writable()
        with self.transaction():
            g = to_oxigraph(name)
            new = list(dict.fromkeys(q for q in (quad(t, g) for t in triples) if q not in self._ox))
            if not new:
                return
            self._touch(g, new, present=False)
            self._write(lambda: self._ox.extend(new))
            assert self._journal is not None
            self._journal += [("add", name, t) for t in map(triple, new)]

    def remove(self, name: URIRef, triples: Iterable[Triple]) -> None:
        self._writable()
        with self.transaction():
            g = to_oxigraph(name)
            gone = list(dict.fromkeys(q for q in (quad(t, g) for t in triples) if q in self._ox))
            if not gone:
                return
            self._touch(g, gone, present=True)
            for q in gone:
                with self._writing():
                    self._ox.remove(q)
            assert self._journal is not None
            self._journal += [("remove", name, t) for t in map(triple, gone)]

    def replace(self, name: URIRef, triples: Iterable[Triple]) -> None:
        with self.transaction():
            MemoryStore.replace(self, name, triples)

    @contextmanager
    def transaction(self) -> Iterator[None]:
        if self._journal is not None:  # a savepoint: the journal undoes its writes on an exception
            with super().transaction():
                yield
            return
        self._usable()
        try:
            with super().transaction():
                yield
                count = self._count_commit() if self._first else 0
        except BaseException:
            self._abandon()
            raise
        touched, self._first = self._first, {}
        if not touched:
            return
        try:
            with self._writing():
                self._ox.remove(_OPEN)  # the commit point: one atomic write
        except StoreWriteError:
            self._broken = True  # the writes are here, the mark too: the next open rolls them back
            raise
        self._clear_log()
        for hook in self.commit_hooks:
            hook(count)

    def _usable(self) -> None:
        if self._broken:
            raise StoreWriteError(f"{self.path}: a transaction on this disk store could be neither committed nor "
                                  "undone; open the store again to roll it back")

    def _abandon(self) -> None:
        """After a transaction raised: put back every statement it touched as its undo log has it
        (the journal's undo may have missed the store's own records), then close the log; if the
        disk cannot take even that, the mark stays, the store takes no more writes, and the next
        open rolls the transaction back."""
        touched, self._first = self._first, {}
        if not touched:
            return
        try:
            for q, present in touched.items():
                if present and q not in self._ox:
                    self._ox.add(q)
                elif not present and q in self._ox:
                    self._ox.remove(q)
            self._ox.remove(_OPEN)
        except OSError:
            self._broken = True
            return
        self._clear_log()

    def _undo_graphs(self) -> list[ox.NamedNode]:
        return [g for g in self._ox.named_graphs() if isinstance(g, ox.NamedNode)
                and g.value.startswith("urn:agrikb:undo:")]

    def _clear_log(self) -> None:
        """Clear the undo log of a transaction that is over (committed or put back). What an I/O
        error leaves is cleared before the next transaction opens, or by the next open."""
        try:
            for graph in self._undo_graphs():
                self._ox.remove_graph(graph)
            self._stale_log = False
        except OSError:
            self._stale_log = True

    def _undo(self, mark: int) -> None:
        with suppress(OSError):  # a disk too full to undo: the undo log stays for the next open
            super()._undo(mark)

    def _roll_back(self) -> int:
        """Put back what an unfinished transaction touched, as its undo log says; clear the log,
        then remove the mark (a crash meanwhile rolls back again, to the same state)."""
        undo = self._undo_graphs()
        changed = 0
        with self._writing():
            for graph in undo:
                state, _, target = graph.value[len("urn:agrikb:undo:"):].partition(":")
                into = ox.NamedNode(target)
                for q in list(self._ox.quads_for_pattern(None, None, None, graph)):
                    back = ox.Quad(q.subject, q.predicate, q.object, into)
                    if state == "present" and back not in self._ox:
                        self._ox.add(back)
                        changed += 1
                    elif state == "absent" and back in self._ox:
                        self._ox.remove(back)
                        changed += 1
            self.forget_closure()  # the reasoner's own writes are in no log
            for graph in undo:
                self._ox.remove_graph(graph)
            self._ox.remove(_OPEN)
        return changed

    def query(self, text: str, bindings: dict[str, Node] | None = None, *, prepared: bool = False) -> Result:
        """A query over the world's graphs only: not the undo log nor the store's own records."""
        return self.query_graphs(text, bindings, prepared=prepared, graphs=_QUERIED)

    # ------------------------------------------------------------------ bulk imports

    def empty(self) -> bool:
        """Whether the store holds no world (no asserted statement, no provenance)."""
        return not any(True for g in (GRAPH.asserted, GRAPH.provenance)
                       for _ in self._ox.quads_for_pattern(None, None, None, to_oxigraph(g)))

    @contextmanager
    def bulk_import(self) -> Iterator[BulkImport]:
        """Write a world straight into the database (the bulk loader's writer, not this store's
        transactions), what it adds logged by :meth:`BulkImport.log`:

        - into an empty store, an *import* mark is written first and nothing is logged: a store
          opened with the mark still there (the process killed) is refused until it is dropped
          (``drop_incomplete``), which empties it again;
        - into a store that holds a world, the import is a transaction: its open mark first, then
          each statement it adds logged as absent before (see the module's docstring), so that a
          store opened with the mark still there is rolled back to the world it held. The closure is
          forgotten, so it is computed again then.

        The mark's removal is the commit. If the import raises, what it wrote must be removed by
        the caller (the bulk loader does on a refusal); a store that held a world is rolled back
        from its log as well."""
        self._writable()
        if self._journal is not None:
            raise InputError(f"{self.path}: a bulk import cannot run inside a transaction")
        self._usable()
        empty = self.empty()
        mark = _IMPORT if empty else _OPEN
        if not empty and self._stale_log:  # a log an I/O error left behind: not this import's
            self._clear_log()
            if self._stale_log:
                raise StoreWriteError(f"{self.path}: cannot clear the disk store's undo log; nothing was imported")
        with self._writing():
            self.forget_closure()
            self._ox.add(mark)
        try:
            yield BulkImport(logged=not empty)
            with self._writing():
                count = self._count_commit() if empty else self._count_logged_commit()
                self._ox.remove(mark)  # the commit point
        except BaseException:
            self._undo_import(empty)
            raise
        if not empty:
            self._clear_log()
        with suppress(OSError):  # committed already: the compaction only makes reads faster
            self._ox.optimize()  # the bulk loader's files compacted: reads as fast as after ordinary writes
        for hook in self.commit_hooks:
            hook(count)

    def _count_logged_commit(self) -> int:
        """:meth:`_count_commit` for an import into a store that held a world: the count's old and new
        statements go to the undo log first, so that a roll-back puts the old count back."""
        old = list(self._ox.quads_for_pattern(_COMMITS[0], _COMMITS[1], None, _META))
        count = self.commits() + 1
        new = ox.Quad(_COMMITS[0], _COMMITS[1], ox.Literal(str(count), datatype=_INTEGER), _META)
        present, absent = _undo_graph("present", _META), _undo_graph("absent", _META)
        self._ox.extend([ox.Quad(q.subject, q.predicate, q.object, present) for q in old]
                        + [ox.Quad(new.subject, new.predicate, new.object, absent)])
        for q in old:
            self._ox.remove(q)
        self._ox.add(new)
        return count

    def _undo_import(self, empty: bool) -> None:
        """After an import raised: roll a store that held a world back from the log, or take the mark
        off an empty store the caller emptied again. If the disk cannot take even that, the mark
        stays, the store takes no more writes, and the next open rolls it back or refuses it."""
        try:
            if not empty:
                self._roll_back()
            elif self.empty():
                self._ox.remove(_IMPORT)
        except OSError:  # StoreWriteError too
            self._broken = True

    def _drop_import(self) -> None:
        """Empty the store of an import that never finished (it was empty before the import)."""
        with self._writing():
            for name in WORLD_GRAPHS:
                self._ox.clear_graph(to_oxigraph(name))
            self.forget_closure()
            self._ox.remove(_IMPORT)

    # ------------------------------------------------------------------ what is kept beside the world

    def _get(self, key: tuple[ox.NamedNode, ox.NamedNode]) -> ox.Literal | None:
        for q in self._ox.quads_for_pattern(key[0], key[1], None, _META):
            return q.object if isinstance(q.object, ox.Literal) else None
        return None

    def _text(self, key: tuple[ox.NamedNode, ox.NamedNode]) -> str | None:
        found = self._get(key)
        return found.value if found is not None else None

    def _set(self, key: tuple[ox.NamedNode, ox.NamedNode], value: ox.Literal | None, *, logged: bool = True) -> None:
        """Set (None: remove) a record of the store's own: inside the open transaction, logged
        with it unless ``logged`` is False; outside one, alone."""
        old = [q for q in self._ox.quads_for_pattern(key[0], key[1], None, _META)]
        new = [] if value is None else [ox.Quad(key[0], key[1], value, _META)]
        if self._journal is not None and logged:
            if old:
                self._touch(_META, old, present=True)
            if new:
                self._touch(_META, [q for q in new if q not in self._ox], present=False)
        for q in old:
            with self._writing():
                self._ox.remove(q)
        if new:
            self._write(lambda: self._ox.extend(new))

    def _count_commit(self) -> int:
        """One more commit counted (in the open transaction's log, if one is open); its number."""
        count = self.commits() + 1
        self._set(_COMMITS, ox.Literal(str(count), datatype=_INTEGER))
        return count

    def commits(self) -> int:
        """How many transactions the store has committed."""
        found = self._get(_COMMITS)
        return int(found.value) if found is not None else 0

    def closure_fingerprint(self) -> str | None:
        """The fingerprint the stored closure was computed from (None: none is valid)."""
        return self._text(_CLOSURE)

    def keep_closure(self, fingerprint: str) -> None:
        """Record that the inferred graph is the closure of the world as it is now, computed from
        what ``fingerprint`` names (a no-op on a read-only store)."""
        if not self.file.read_only and self.closure_fingerprint() != fingerprint:
            self._set(_CLOSURE, ox.Literal(fingerprint), logged=False)

    def forget_closure(self) -> None:
        """Record that no stored closure is known to be current (outside any undo log)."""
        self._set(_CLOSURE, None, logged=False)

    def ontology_fingerprint(self) -> str | None:
        return self._text(_ONTOLOGY)

    def set_ontology(self, triples: Iterable[Triple], fingerprint: str) -> None:
        self._writable()
        self.forget_closure()  # computed from another ontology, or from none
        with self.transaction():
            self.replace(GRAPH.ontology, triples)
            self._set(_ONTOLOGY, ox.Literal(fingerprint))

    def owner(self) -> str | None:
        return self._text(_OWNER)

    def claim(self, owner: str) -> None:
        self._writable()
        with self.transaction():
            self._set(_OWNER, ox.Literal(owner))

    def clear(self) -> None:
        self._writable()
        with self.transaction():
            for name in WORLD_GRAPHS:
                g = to_oxigraph(name)
                self.remove(name, map(triple, self._ox.quads_for_pattern(None, None, None, g)))
            self._set(_COMMITS, None)

    def refresh(self, force: bool = False) -> bool:
        return False

    def close(self) -> None:
        """Flush and release the database (its lock with it): the store is not used after this. A
        flush the disk cannot take is let go: what was not committed is rolled back at the next open."""
        with suppress(OSError):
            self.file.close()
        self.release_database()



__all__ = ["BulkImport", "DiskStore", "refuse_unfinished"]
