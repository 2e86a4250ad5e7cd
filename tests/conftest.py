"""Shared fixtures: real SPARQL servers on free loopback ports (see :mod:`bench.servers`).

``oxigraph_server`` is Oxigraph's; ``sparql_server`` is each engine of :data:`bench.servers.ENGINES`
in turn, for the tests every engine of the fleet mode must pass. Virtuoso's tests are skipped
where Debian's ``virtuoso-opensource`` is not installed, unless ``AGRIKB_REQUIRE_VIRTUOSO`` is set
(CI sets it): then its absence fails them.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

from bench.servers import ENGINES, OxigraphServer, Server, VirtuosoServer, free_port, server

__all__ = ["ENGINES", "OxigraphServer", "Server", "VirtuosoServer", "free_port", "require_engine", "server"]


def require_engine(engine: str) -> None:
    """Skip the test when ``engine`` is not installed here and CI does not require it."""
    if engine == "virtuoso" and not VirtuosoServer.installed():
        if os.environ.get("AGRIKB_REQUIRE_VIRTUOSO"):
            pytest.fail("Virtuoso is required (AGRIKB_REQUIRE_VIRTUOSO) but not installed: "
                        "apt-get install virtuoso-opensource")
        pytest.skip("Virtuoso is not installed (apt-get install virtuoso-opensource)")


@pytest.fixture(scope="session")
def oxigraph_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[OxigraphServer]:
    running = OxigraphServer(tmp_path_factory.mktemp("oxigraph")).start()
    yield running
    running.stop()


@pytest.fixture(scope="session")
def virtuoso_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[VirtuosoServer]:
    require_engine("virtuoso")
    running = VirtuosoServer(tmp_path_factory.mktemp("virtuoso")).start()
    yield running
    running.stop()


@pytest.fixture(scope="session", params=ENGINES)
def sparql_server(request: pytest.FixtureRequest) -> Server:
    """A running server of each engine in turn (the session's ``oxigraph_server`` and
    ``virtuoso_server``)."""
    return request.getfixturevalue(f"{request.param}_server")
