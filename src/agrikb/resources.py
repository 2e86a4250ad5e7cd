"""Where the packaged data lives: the ontology, the shapes, the scenarios and the SPARQL queries.

In a wheel the top-level ``ontology/``, ``shapes/`` and ``scenarios/`` directories are installed as
``agrikb/data/<name>`` and reached through :mod:`importlib.resources`; in a source checkout (an
editable install, tests run from the tree) they are read where they stand, so that an edit is
seen at once rather than a copy made at install time.
"""

from __future__ import annotations

from functools import cache
from importlib.resources import files
from importlib.resources.abc import Traversable
from pathlib import Path

DATA_KINDS = ("ontology", "shapes", "scenarios")


def data_dir(kind: str) -> Traversable:
    """The directory of one kind of packaged data (``ontology``, ``shapes`` or ``scenarios``)."""
    if kind not in DATA_KINDS:
        raise ValueError(f"unknown data kind {kind!r}; expected one of {', '.join(DATA_KINDS)}")
    checkout = Path(__file__).resolve().parents[2]
    if (checkout / "pyproject.toml").is_file() and (checkout / kind).is_dir():
        return checkout / kind  # a source checkout or editable install: the files as they stand
    return files("agrikb") / "data" / kind


def data_files(kind: str, suffix: str) -> list[Traversable]:
    """The files of one kind of data with the given suffix, sorted by name (recursively)."""
    found: list[Traversable] = []

    def walk(node: Traversable) -> None:
        for child in sorted(node.iterdir(), key=lambda c: c.name):
            if child.is_dir():
                walk(child)
            elif child.name.endswith(suffix):
                found.append(child)

    walk(data_dir(kind))
    return found


def query_names() -> list[str]:
    """The names of the packaged SPARQL queries (``queries/<name>.rq``), sorted."""
    return sorted(f.name[:-3] for f in (files("agrikb") / "queries").iterdir() if f.name.endswith(".rq"))


def query_text(name: str) -> str:
    """The text of a packaged SPARQL query, ``queries/<name>.rq``."""
    resource = files("agrikb") / "queries" / f"{name}.rq"
    if not resource.is_file():
        from .errors import UnknownTermError

        raise UnknownTermError(f"no packaged query named {name!r}")
    return resource.read_text(encoding="utf-8")



@cache
def ontology_triples() -> frozenset[tuple]:
    """The packaged ontology's statements, parsed once a process (every world model starts with them)."""
    from rdflib import Graph

    g = Graph()
    for f in data_files("ontology", ".ttl"):
        g.parse(data=f.read_text(encoding="utf-8"), format="turtle")
    return frozenset(g)


@cache
def ontology_fingerprint() -> str:
    """A hash of the packaged ontology's files (their names and text): the same ontology gives the
    same fingerprint in every process (its statements' blank nodes do not)."""
    import hashlib

    digest = hashlib.sha256()
    for f in data_files("ontology", ".ttl"):
        digest.update(f.name.encode() + b"\0" + f.read_text(encoding="utf-8").encode() + b"\0")
    return digest.hexdigest()
