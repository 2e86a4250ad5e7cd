"""An HTTP proxy on 127.0.0.1 in front of a real SPARQL server, for the tests of what a link does to
a shared world model: slow answers, updates lost on the way, a server that dies under an update,
a link that drops (its port refuses connections) and comes back."""

from __future__ import annotations

import http.server
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Callable


class Proxy:
    """Passes each POST on to ``upstream`` (the server's base URL) and its answer back. An update
    (to ``/update``, or a form's ``update`` field) first calls ``on_update``; it is passed on only
    if ``apply``, and answered after ``delay`` seconds. An upstream that fails under a request
    leaves it unanswered. :meth:`down` cuts the link, :meth:`up` restores it on the same port."""

    def __init__(self, upstream: str, *, delay: float = 0.0, apply: bool = True,
                 on_update: Callable[[], None] | None = None) -> None:
        self.upstream, self.delay, self.apply, self.on_update = upstream, delay, apply, on_update
        self.updates = 0
        self.server: http.server.ThreadingHTTPServer | None = None
        self.port = 0
        self.up()
        self.url = f"http://127.0.0.1:{self.port}"

    def _handler(self) -> type[http.server.BaseHTTPRequestHandler]:
        proxy = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_POST(self) -> None:  # noqa: N802 - http.server's name
                body = self.rfile.read(int(self.headers["Content-Length"]))
                update = self.path.endswith("/update") or body.startswith(b"update=")
                answer, status = b"", 204
                if update:
                    proxy.updates += 1
                    if proxy.on_update is not None:
                        proxy.on_update()
                if not update or proxy.apply:
                    req = urllib.request.Request(proxy.upstream + self.path, data=body, method="POST",
                                                 headers={k: v for k, v in self.headers.items()
                                                          if k.lower() in ("content-type", "accept")})
                    try:
                        with urllib.request.urlopen(req, timeout=30) as resp:
                            answer, status = resp.read(), resp.status
                    except urllib.error.HTTPError as e:
                        answer, status = e.read(), e.code
                    except OSError:
                        return  # the server failed under it: no answer
                if update:
                    time.sleep(proxy.delay)
                try:
                    self.send_response(status)
                    self.send_header("Content-Type", "application/sparql-results+json")
                    self.send_header("Content-Length", str(len(answer)))
                    self.end_headers()
                    self.wfile.write(answer)
                except OSError:
                    pass  # the client gave up waiting

            def log_message(self, *args: object) -> None:
                pass

        return Handler

    def up(self) -> None:
        """Listen (again, on the same port)."""
        http.server.ThreadingHTTPServer.allow_reuse_address = True
        self.server = http.server.ThreadingHTTPServer(("127.0.0.1", self.port), self._handler())
        self.port = self.server.server_address[1]
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def down(self) -> None:
        """Stop listening: a connection is refused, as over a link that dropped."""
        if self.server is not None:
            self.server.shutdown()
            self.server.server_close()
            self.server = None

    close = down
