"""SPARQL servers on 127.0.0.1 for the tests and the benches: Oxigraph's ``oxigraph serve`` and
Virtuoso Open Source (Debian's ``virtuoso-opensource``), each over a scratch directory, started,
killed and restarted by its process id.

    >>> ENGINES
    ('oxigraph', 'virtuoso')

Each server gives the URL a ``sparql:`` store spec takes (``server.spec``); what the fleet mode
needs of an engine, and how Virtuoso is configured for it, is in ``docs/design.md`` (Stores).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import socket
import subprocess
import time
import urllib.parse
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Protocol

#: The engines a fleet runs on, in the order the benches report them.
ENGINES = ("oxigraph", "virtuoso")

#: Where Debian's package puts Virtuoso's sample configuration.
VIRTUOSO_INI = Path("/usr/share/virtuoso-opensource-7/virtuoso.ini")


def free_port() -> int:
    """A TCP port of 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server(Protocol):
    """A SPARQL server process over a directory that outlives it."""

    engine: str
    root: str  # the base URL
    path: str  # the endpoint's path under it, if a spec names one
    process: subprocess.Popen | None

    @property
    def url(self) -> str: ...  # the endpoint's URL
    @property
    def spec(self) -> str: ...
    def store_spec(self, **settings: object) -> str: ...

    def start(self) -> Server: ...
    def stop(self) -> None: ...
    def kill(self) -> None: ...


class _Process:
    """Start, wait for, stop and kill one server process; subclasses say how to start and ask it."""

    engine = ""
    root = ""  # the server's base URL
    path = ""  # the endpoint's path under it, if a spec names one
    ready_within = 20.0

    def __init__(self, location: Path) -> None:
        self.location = Path(location)
        self.process: subprocess.Popen | None = None

    @property
    def url(self) -> str:
        """What follows ``sparql:`` in a store spec of this server."""
        return self.root + self.path

    #: What a store spec of this engine sets (see :func:`agrikb.kb.specs.open_store`).
    settings: dict[str, str] = {}

    @property
    def spec(self) -> str:
        """The store spec of this server."""
        return self.store_spec()

    def store_spec(self, **settings: object) -> str:
        """The store spec of this server with ``settings`` (``timeout``, ``chunk``) beside the engine's."""
        given = {**self.settings, **{k: str(v) for k, v in settings.items()}}
        return f"sparql:{self.url}" + (f"?{urllib.parse.urlencode(given)}" if given else "")

    def command(self) -> list[str]:
        raise NotImplementedError

    def ask(self) -> None:
        """Raise OSError unless the server answers a query."""
        raise NotImplementedError

    def ready(self) -> None:
        """Run once the server answers, before it is used."""

    def start(self) -> _Process:
        self.location.mkdir(parents=True, exist_ok=True)
        self.process = subprocess.Popen(self.command(), cwd=self.location, stdout=subprocess.DEVNULL,
                                        stderr=subprocess.DEVNULL, start_new_session=True)
        deadline = time.monotonic() + self.ready_within
        while True:
            try:
                self.ask()
                break
            except OSError:
                if self.process.poll() is not None:
                    raise RuntimeError(f"{self.engine}: the server exited at start ({self.process.returncode})") \
                        from None
                if time.monotonic() > deadline:
                    self.kill()
                    raise RuntimeError(f"{self.engine}: the server did not answer within {self.ready_within:g} s") \
                        from None
                time.sleep(0.1)
        self.ready()
        return self

    def stop(self) -> None:
        """Stop the server as an operator does (SIGTERM, then SIGKILL after 30 s)."""
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self.process = None

    def kill(self) -> None:
        """Kill the server at once (SIGKILL): what a crash or a power cut does to it."""
        if self.process is not None and self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()
        self.process = None


class OxigraphServer(_Process):
    """``oxigraph serve`` (the ``oxigraph`` package of the test extra) over a database in ``location``."""

    engine = "oxigraph"

    def __init__(self, location: Path, port: int | None = None) -> None:
        super().__init__(location)
        self.port = port or free_port()
        self.root = f"http://127.0.0.1:{self.port}"

    def command(self) -> list[str]:
        exe = shutil.which("oxigraph")
        if exe is None:
            raise RuntimeError("the oxigraph server is not installed (pip install oxigraph, part of the test extra)")
        return [exe, "serve", "--location", str(self.location), "--bind", f"127.0.0.1:{self.port}"]

    def ask(self) -> None:
        request = urllib.request.Request(f"{self.url}/query", data=b"ASK {}",
                                         headers={"Content-Type": "application/sparql-query"})
        with urllib.request.urlopen(request, timeout=1):
            pass


class VirtuosoServer(_Process):
    """Virtuoso Open Source (``virtuoso-t``, Debian's ``virtuoso-opensource``) over a database in
    ``location``, its SQL and HTTP ports bound to 127.0.0.1.

    The configuration is Debian's sample with these changes: the files in ``location``; no useful
    cap on a result's rows (the sample's 10,000 would cut a world model's read short) nor on a
    query's time; no refusal by estimated cost (Virtuoso estimates a guarded update of a few hundred
    statements to exceed its 400 s limit); ``buffers`` pages of 8 KiB of cache. SPARQL update is
    granted to the ``SPARQL`` account that the ``/sparql`` endpoint runs as. Its store spec sends
    a transaction of more than 1,000 statements in parts (``?chunk=1000``).
    """

    engine = "virtuoso"
    ready_within = 60.0
    #: Virtuoso's SPARQL compiler refuses an update template of a few thousand statements.
    settings = {"chunk": "1000"}

    def __init__(self, location: Path, *, buffers: int = 20_000) -> None:
        super().__init__(location)
        self.sql_port, self.http_port = free_port(), free_port()
        self.root, self.path = f"http://127.0.0.1:{self.http_port}", "/sparql"
        self.buffers = buffers

    @staticmethod
    def installed() -> bool:
        """Whether Virtuoso's server, its SQL client and its sample configuration are there."""
        return all(shutil.which(x) for x in ("virtuoso-t", "isql-vt")) and VIRTUOSO_INI.is_file()

    def configuration(self) -> str:
        """The configuration file's text."""
        text = VIRTUOSO_INI.read_text(encoding="utf-8")
        text = text.replace("/var/lib/virtuoso-opensource-7/db/", f"{self.location}/")
        settings = {"ServerPort": None, "ResultSetMaxRows": "1000000000", "MaxQueryExecutionTime": "0",
                    "MaxQueryCostEstimationTime": "0", "NumberOfBuffers": str(self.buffers),
                    "MaxDirtyBuffers": str(self.buffers * 3 // 4), "MaxClientConnections": "64",
                    "ServerThreads": "64"}
        ports = iter((self.sql_port, self.http_port))  # [Parameters] comes before [HTTPServer]

        def setting(match: re.Match[str]) -> str:
            key = match.group(1)
            value = f"127.0.0.1:{next(ports)}" if key == "ServerPort" else settings[key]
            return f"{key} = {value}"

        return re.sub(rf"(?m)^({'|'.join(settings)})\s*=.*$", setting, text)

    def command(self) -> list[str]:
        if not self.installed():
            raise RuntimeError("Virtuoso is not installed (apt-get install virtuoso-opensource)")
        ini = self.location / "virtuoso.ini"
        ini.write_text(self.configuration(), encoding="utf-8")
        (self.location / "virtuoso.lck").unlink(missing_ok=True)  # a killed server leaves it
        return ["virtuoso-t", "-f", "-c", str(ini)]

    def ask(self) -> None:
        body = urllib.parse.urlencode({"query": "ASK {}"}).encode()
        with urllib.request.urlopen(urllib.request.Request(self.url, data=body), timeout=1):
            pass

    def ready(self) -> None:
        self.sql('GRANT SPARQL_UPDATE TO "SPARQL";')

    def sql(self, statement: str) -> str:
        """Run one SQL statement as the administrator; its output."""
        done = subprocess.run(["isql-vt", f"127.0.0.1:{self.sql_port}", "dba", "dba", f"exec={statement}"],
                              capture_output=True, text=True, timeout=60, check=False)
        if done.returncode != 0 or "Error" in done.stdout:
            raise RuntimeError(f"virtuoso: {statement!r} failed: {(done.stdout + done.stderr).strip()[-500:]}")
        return done.stdout


def server(engine: str, location: Path) -> Server:
    """A server of ``engine`` (one of :data:`ENGINES`) over ``location``, not started."""
    if engine == "oxigraph":
        return OxigraphServer(location)
    if engine == "virtuoso":
        return VirtuosoServer(location)
    raise ValueError(f"unknown engine {engine!r}; expected one of {', '.join(ENGINES)}")


@contextlib.contextmanager
def serving(engine: str, location: Path) -> Iterator[Server]:
    """A server of ``engine`` over ``location``, running while the block runs."""
    running = server(engine, location).start()
    try:
        yield running
    finally:
        running.stop()
