"""Reading an RDF file's text and parsing it with rdflib, a syntax error as one line with its number."""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

from rdflib import Dataset

from ...errors import InputError

FORMATS = {".ttl": "turtle", ".turtle": "turtle", ".trig": "trig", ".nt": "nt", ".nq": "nquads",
           ".jsonld": "json-ld", ".rdf": "xml", ".owl": "xml"}
QUAD_FORMATS = {"trig", "nquads"}


def _line_of(error: Exception) -> int | None:
    text, pos = getattr(error, "_str", None), getattr(error, "_i", None)  # rdflib's Turtle parser keeps them
    if text is None or pos is None:
        return getattr(error, "lines", None)
    if isinstance(text, bytes):
        text = text.decode("utf-8", "replace")
    return text[:pos].count("\n") + 1


def remote_contexts(document: object) -> list[str]:
    """The contexts a JSON-LD document would fetch: every ``@context`` (or ``@import``) given as an
    IRI (``http:``, ``file:`` or relative) rather than inline."""
    found: list[str] = []
    todo = [document]
    while todo:
        node = todo.pop()
        if isinstance(node, dict):
            for key, value in node.items():
                if key in ("@context", "@import"):
                    found += [v for v in (value if isinstance(value, list) else [value]) if isinstance(v, str)]
                todo.append(value)
        elif isinstance(node, list):
            todo.extend(node)
    return found


#: The most characters an XML entity of an RDF/XML file may expand to (a "billion laughs" file
#: of a kilobyte expands to gigabytes); ``parse(..., entity_limit=...)`` raises it.
ENTITY_LIMIT = 1 << 20


class _Prolog(Exception):  # noqa: N818 - not an error: the prolog has been read
    pass


def entity_sizes(text: str) -> dict[str, int]:
    """The number of characters each internal entity an XML document declares expands to (an
    external entity counts as the length of its declaration: expat reads none here)."""
    import pyexpat

    declared: dict[str, str] = {}

    def decl(name: str, _param: int, value: str | None, *_: object) -> None:
        declared[name] = value if value is not None else ""

    def start(*_: object) -> None:
        raise _Prolog

    parser = pyexpat.ParserCreate()
    parser.EntityDeclHandler = decl
    parser.StartElementHandler = start
    with contextlib.suppress(_Prolog, pyexpat.ExpatError):  # the parser below reports a malformed file
        parser.Parse(text, True)
    sizes: dict[str, int] = {}

    def size(name: str, seen: frozenset[str]) -> int:
        if name in sizes:
            return sizes[name]
        if name not in declared or name in seen:
            return len(name) + 2  # a predefined entity (&amp;) or a loop expat refuses anyway
        value = declared[name]
        total, i = 0, 0
        while (j := value.find("&", i)) >= 0:
            end = value.find(";", j)
            if end < 0:
                break
            total += j - i + size(value[j + 1:end], seen | {name})
            i = end + 1
        sizes[name] = total + len(value) - i
        return sizes[name]

    for name in declared:
        size(name, frozenset())
    return sizes


#: The longest term (a literal or an IRI, in bytes) a world file may hold: what Oxigraph's parser
#: takes (it stops with a MemoryError beyond), for every loader alike.
TERM_LIMIT = 16 * 1024 * 1024


def too_long(label: str) -> str:
    """The message for a file with a term longer than :data:`TERM_LIMIT`."""
    return (f"{label}: a term (a literal or an IRI) longer than the limit of {TERM_LIMIT:,} bytes; a world "
            "file's names and numbers are far shorter")


def parse(label: str, text: str, fmt: str, *, fetch_contexts: bool = False,
          entity_limit: int = ENTITY_LIMIT) -> Dataset:
    """Parse ``text`` into a dataset; a syntax error becomes one :class:`InputError` with the line. A
    JSON-LD document whose contexts would be fetched (from the network or a local file) is refused
    unless ``fetch_contexts``; an RDF/XML document with an entity that expands to more than
    ``entity_limit`` characters is refused before it is expanded."""
    if fmt == "xml" and "<!ENTITY" in text:
        huge = {n: s for n, s in entity_sizes(text).items() if s > entity_limit}
        if huge:
            name = max(huge, key=lambda n: huge[n])
            raise InputError(f"{label}: the XML entity &{name}; expands to {huge[name]:,} characters, more than the "
                             f"limit of {entity_limit:,} (entity_limit raises it)")
    if fmt == "json-ld" and not fetch_contexts:
        try:
            fetched = remote_contexts(json.loads(text))
        except (ValueError, RecursionError):
            fetched = []  # malformed: the parser below says where
        if fetched:
            raise InputError(f"{label}: its JSON-LD @context {fetched[0]!r} would be fetched; contexts are read "
                             "only from the file itself (give the context inline)")
    ds = Dataset()
    try:
        if fmt in QUAD_FORMATS:
            ds.parse(data=text, format=fmt)
        else:
            ds.default_graph.parse(data=text, format=fmt)
    except Exception as e:  # rdflib's parsers raise many types; each becomes one message
        line = _line_of(e)
        why = getattr(e, "_why", None) or str(e).strip().splitlines()[0]
        where = f"{label}, line {line}" if line else label
        raise InputError(f"{where}: malformed {fmt}: {why}") from None
    if len(text) > TERM_LIMIT // 4 and any(len(str(t).encode("utf-8")) > TERM_LIMIT
                                           for q in ds.quads() for t in q[:3]):
        raise InputError(too_long(label))
    return ds


def read(source: str | Path, data: str | None, fmt: str | None) -> tuple[str, str, str]:
    """The label, text and format of a file, or of inline ``data`` labelled ``source``."""
    label = Path(source).name if data is None else str(source)
    if data is None:
        path = Path(source)
        if not path.is_file():
            raise InputError(f"{source}: no such file")
        try:
            data = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise InputError(f"{source}: cannot read: {e}") from None
        fmt = fmt or FORMATS.get(path.suffix.lower())
        if fmt is None:
            raise InputError(f"{source}: unknown file type {path.suffix!r}; expected one of "
                             f"{', '.join(sorted(FORMATS))}")
    return label, data, fmt or "turtle"
