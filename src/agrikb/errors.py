"""The errors agrikb raises. Each carries one message for a person, naming the file, line or term."""

from __future__ import annotations


class AgrikbError(Exception):
    """Base of every error agrikb raises on purpose; the command line prints it and exits 2."""


class InputError(AgrikbError):
    """A file or text could not be read: malformed Turtle, TOML or SPARQL, a missing file."""


class UnknownTermError(AgrikbError):
    """A name or IRI that the world model, the ontology or the skill library does not know."""


class IntegrityError(AgrikbError):
    """A write that would break the world model: a bad vector, a relation to nothing, a cycle."""


class NotInvertibleError(AgrikbError):
    """A physical relation was asked for backwards; physical models hold in one direction only."""
