"""Files agrikb writes: checked before the work that fills them, written whole or not at all."""

from __future__ import annotations

import io
import os
import re
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TextIO

from .errors import InputError

# Control characters but newline and tab (C0, DEL, C1): a name with ESC or an OSC sequence must not
# drive the terminal that shows it.
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def printable(text: str, *, one_line: bool = False) -> str:
    r"""``text`` with every control character written as a ``\uXXXX`` escape (which Turtle and JSON
    strings read back as the character itself); with ``one_line`` newlines and tabs too.

    >>> printable("leaf\x1b]0;owned\x07")
    'leaf\\u001b]0;owned\\u0007'
    """
    escaped = _CONTROL.sub(lambda m: f"\\u{ord(m.group(0)):04x}", text)
    return escaped.replace("\n", "\\n").replace("\t", "\\t") if one_line else escaped


class PrintableStream(io.TextIOBase):
    """A text stream that writes through :func:`printable` to ``stream``."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream

    def write(self, text: str) -> int:
        self.stream.write(printable(text))
        return len(text)

    def flush(self) -> None:
        self.stream.flush()

    def isatty(self) -> bool:
        return self.stream.isatty()


def check_writable(path: str | Path, what: str = "output file") -> Path:
    """``path`` as a file agrikb may write: a name, not a directory, in a directory that exists and
    can be written; otherwise :class:`InputError`, before anything is computed."""
    if not str(path).strip():
        raise InputError(f"{what}: give a file name, not an empty one")
    target = Path(path)
    if target.is_dir():
        raise InputError(f"{target}: is a directory; give a file name")
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{target}: cannot write: the directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError(f"{target}: cannot write: the directory {parent} is not writable")
    return target


@contextmanager
def atomic_text(path: str | Path) -> Iterator[TextIO]:
    """A text file to write ``path`` through: a temporary file beside it, renamed over ``path`` when
    the block ends, removed if it raises (or is interrupted), so ``path`` is never left half written."""
    target = check_writable(path)
    try:
        fd, temporary = tempfile.mkstemp(dir=target.parent if str(target.parent) else ".", prefix=f".{target.name}.",
                                         suffix=".part")
    except OSError as e:
        raise InputError(f"{target}: cannot write: {e.strerror or e}") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as out:
            yield out
        os.replace(temporary, target)
    except OSError as e:
        Path(temporary).unlink(missing_ok=True)
        raise InputError(f"{target}: cannot write: {e.strerror or e}") from None
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
