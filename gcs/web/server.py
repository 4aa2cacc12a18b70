"""The view's HTTP server: a thin adapter, stdlib only, in its own thread.

Serves one :class:`ViewSource` (the live run's :class:`~gcs.web.live.LiveView`
or a replay) read-only; nothing it answers can change the mission.

====================  =====================================================
``GET /``             the page (``page.html``, package data; no other host)
``GET /api/state``    one snapshot (``?t=S``: at mission time S, replay only)
``GET /api/stream``   Server-Sent Events: ``state`` (the snapshot, 4 Hz),
                      ``feed`` (new notable events), ``ground`` (the
                      searched ground, when it changed, at most 1 Hz);
                      live runs only
``GET /api/feed``     the notable events (``?t=S``: up to S)
``GET /api/ground``   the searched ground: per cell, when first searched
``GET /api/tracks``   each vehicle's recent track ``[t_s, north_m, east_m]``
``GET /api/info``     ``replay`` (bool), ``start_s``/``end_s``, ``truth``
====================  =====================================================
"""

from __future__ import annotations

import contextlib
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Protocol
from urllib.parse import parse_qs, urlsplit

from protocol.node import Address

#: Wall seconds a stream waits for a new snapshot before it sends a keep-alive.
STREAM_IDLE_S = 1.0


class ViewSource(Protocol):
    """What the server serves; every method returns finished JSON bytes."""

    replay: bool

    def info(self) -> bytes: ...

    def state(self, t_s: float | None = None) -> bytes: ...

    def ground(self) -> bytes: ...

    def feed(self, t_s: float | None = None) -> bytes: ...

    def tracks(self) -> bytes: ...


class LiveSource(ViewSource, Protocol):
    closed: bool

    def wait(self, version: int, timeout_s: float) -> int: ...

    def feed_since(self, seq: int) -> tuple[bytes, int]: ...


def page() -> bytes:
    """The one self-contained page, from the package."""
    return resources.files("gcs.web").joinpath("page.html").read_bytes()


class ViewServer:
    """``ThreadingHTTPServer`` on ``address`` serving ``source``; ``start()``, ``close()``.

    Port 0 picks a free port; ``url`` is where the page is.
    """

    def __init__(self, source: ViewSource, address: Address) -> None:
        self.source = source
        handler = _handler_for(source, page())
        self._httpd = ThreadingHTTPServer(address, handler)
        self._httpd.daemon_threads = True
        self._thread = threading.Thread(
            target=self._httpd.serve_forever, name="gcs-view", daemon=True
        )

    @property
    def address(self) -> Address:
        host, port = self._httpd.server_address[:2]
        return str(host), int(port)

    @property
    def url(self) -> str:
        host, port = self.address
        return f"http://{host}:{port}/"

    def start(self) -> ViewServer:
        self._thread.start()
        return self

    def close(self) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()
        self._thread.join(5.0)


def _handler_for(source: ViewSource, page_bytes: bytes) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        protocol_version = "HTTP/1.1"

        def log_message(self, format: str, *args: object) -> None:
            pass  # the run's stderr is the status line's

        def do_GET(self) -> None:
            url = urlsplit(self.path)
            query = parse_qs(url.query)
            t_s = _float(query.get("t"))
            route = url.path
            if route == "/":
                self._send(page_bytes, "text/html; charset=utf-8")
            elif route == "/api/state":
                self._send(source.state(t_s))
            elif route == "/api/feed":
                self._send(source.feed(t_s))
            elif route == "/api/ground":
                self._send(source.ground())
            elif route == "/api/tracks":
                self._send(source.tracks())
            elif route == "/api/info":
                self._send(source.info())
            elif route == "/api/stream" and not source.replay:
                self._stream(source)  # type: ignore[arg-type]
            else:
                self.send_error(HTTPStatus.NOT_FOUND)

        def _send(self, body: bytes, content_type: str = "application/json") -> None:
            self.send_response(HTTPStatus.OK)
            self.send_header("Content-Type", content_type)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def _stream(self, live: LiveSource) -> None:
            self.send_response(HTTPStatus.OK)
            self.send_header("Content-Type", "text/event-stream")
            self.send_header("Cache-Control", "no-store")
            self.send_header("Connection", "close")
            self.end_headers()
            self.close_connection = True
            version, seq, ground = -1, 0, b""
            with contextlib.suppress(OSError):
                while True:
                    version = live.wait(version, STREAM_IDLE_S)
                    parts = [b"event: state\ndata: ", live.state(), b"\n\n"]
                    feed, newest = live.feed_since(seq)
                    if newest > seq:
                        seq = newest
                        parts += [b"event: feed\ndata: ", feed, b"\n\n"]
                    now_ground = live.ground()
                    if now_ground is not ground:
                        ground = now_ground
                        parts += [b"event: ground\ndata: ", ground, b"\n\n"]
                    self.wfile.write(b"".join(parts))
                    self.wfile.flush()
                    if live.closed:
                        return

    return Handler


def _float(values: list[str] | None) -> float | None:
    if not values:
        return None
    try:
        return float(values[0])
    except ValueError:
        return None
