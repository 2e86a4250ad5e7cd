"""The errors agrikb raises on purpose: one hierarchy under :class:`AgrikbError`.

Each carries one message for a person, naming the file, line or term. Where a builtin exception
means the same, the error is also an instance of it, so code that knows nothing of agrikb can
catch it the usual way (an unknown term is a :class:`LookupError`, bad input a :class:`ValueError`).
The command line prints any of them on one line and exits 2.

>>> from agrikb import WorldModel
>>> try:
...     WorldModel().iri("nobody")
... except LookupError as e:
...     print(e)
unknown object 'nobody'
"""

from __future__ import annotations


class AgrikbError(Exception):
    """Base of every error agrikb raises on purpose."""


class InputError(AgrikbError, ValueError):
    """A file or text could not be read: malformed Turtle, TOML or SPARQL, a missing file."""


class UnknownTermError(AgrikbError, LookupError):
    """A name or IRI that the world model, the ontology or the skill library does not know."""


class IntegrityError(AgrikbError, ValueError):
    """A write that would break the world model: a bad vector, a relation to nothing, a cycle."""


class NotInvertibleError(AgrikbError, ValueError):
    """A physical relation was asked for backwards; physical models hold in one direction only."""


class ConflictError(AgrikbError):
    """Another writer of a shared store changed what this transaction read; nothing of it was written."""


class StoreUnavailableError(AgrikbError, ConnectionError):
    """A store's server did not answer within the bounded retries. ``sent`` says that a request may
    have reached it (a timeout, a dropped connection): an update may then have been applied."""

    def __init__(self, message: str, *, sent: bool = False) -> None:
        super().__init__(message)
        self.sent = sent


class StoreWriteError(AgrikbError, OSError):
    """A store could not take a write (a full disk, a file-size limit); the transaction was not
    committed."""


class MissingExtraError(AgrikbError, ImportError):
    """An optional extra (``agrikb[plot]``) that a command needs is not installed."""
