"""The live view's side of a run: what the page is served, published by the run's own loop.

The run loop (``gcs serve``'s asyncio loop, or the lockstep loop of ``gcs run
--lockstep``) owns the station; the HTTP server runs in its own thread and
never touches it. :meth:`LiveView.publish` is called by the run loop as often
as it likes; at most every ``period_s`` wall seconds it builds the snapshot
(:func:`gcs.web.state.station_state`) and, when a client asked, the tracks,
and hands the finished bytes over. :meth:`LiveView.on_event` sees every event
the station logs, so the snapshot carries the newest ``events.jsonl`` records
and the page's feed the notable ones. Nothing here changes the mission.
"""

from __future__ import annotations

import contextlib
import json
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from typing import Any, TextIO

from gcs.fleet_view import SensorReading
from gcs.run_log import event_record
from gcs.searched_ground import SearchedGround
from gcs.station import EventSink, GroundStation
from gcs.web.state import EVENTS_KEPT, FEED_KINDS, station_state
from protocol.node import Address

#: Wall seconds between two snapshots (the stream's rate: 4 Hz).
PUBLISH_PERIOD_S = 0.25
#: Wall seconds between two pictures of the searched ground.
GROUND_PERIOD_S = 1.0
#: Feed records kept for a page that connects late.
FEED_KEPT = 500
#: Mission seconds of track a page that connects late gets per vehicle.
TRAIL_S = 300.0


class ViewError(Exception):
    """The view cannot be served (the address is taken, or not this machine's)."""


class LiveView:
    """The published picture of one running station; thread-safe readers, one writer.

    Parameters
    ----------
    station : GroundStation
        The station, read only in :meth:`publish` (the run loop's thread).
    period_s : float
        Wall seconds between two snapshots.
    wall : callable() -> seconds
        The wall clock.
    """

    replay = False

    def __init__(
        self,
        station: GroundStation,
        *,
        period_s: float = PUBLISH_PERIOD_S,
        wall: Callable[[], float] = time.monotonic,
    ) -> None:
        self.station = station
        self.period_s = period_s
        self._wall = wall
        plan = station.plan
        self._ground = SearchedGround(plan.area, plan.search.scan_radius_m)
        self._ground_changed = False
        # (t_s, event): turned into records only when a snapshot is built.
        self._events: deque[tuple[float, Any]] = deque(maxlen=EVENTS_KEPT)
        self._feed: deque[dict[str, Any]] = deque(maxlen=FEED_KEPT)
        self._feed_seq = 0
        self._next_s = -float("inf")
        self._next_ground_s = -float("inf")
        self._changed = threading.Condition()
        self.version = 0
        self._state = b"{}"
        self._ground_json = json.dumps(self._ground.to_json()).encode()
        self._tracks = b"{}"
        self._tracks_wanted = threading.Event()
        self._tracks_ready = threading.Event()
        self.closed = False

    # -- the run loop's side ------------------------------------------------------
    def tee(self, sink: EventSink | None) -> EventSink:
        """An event sink feeding this view, then ``sink`` (the run log)."""

        def both(t_s: float, event: Any) -> None:
            self.on_event(t_s, event)
            if sink is not None:
                sink(t_s, event)

        return both

    def on_event(self, t_s: float, event: Any) -> None:
        self._events.append((t_s, event))
        if isinstance(event, SensorReading):
            self._ground.mark(event.time_s, event.north_m, event.east_m, event.scan_radius_m)
            self._ground_changed = True
        elif type(event).__name__ in FEED_KINDS:
            self._feed_seq += 1
            self._feed.append({"seq": self._feed_seq, **event_record(t_s, event)})

    def publish(self, *, force: bool = False) -> None:
        """Build what the page is served, if ``period_s`` has passed (or ``force``)."""
        now = self._wall()
        if now < self._next_s and not force and not self._tracks_wanted.is_set():
            return
        self._next_s = now + self.period_s
        events = [event_record(t_s, event) for t_s, event in self._events]
        state = json.dumps(station_state(self.station, events)).encode()
        ground = None
        if self._ground_changed and (force or now >= self._next_ground_s):
            self._next_ground_s = now + GROUND_PERIOD_S
            self._ground_changed = False
            ground = json.dumps(self._ground.to_json()).encode()
        if self._tracks_wanted.is_set():
            self._tracks = json.dumps(self._station_tracks()).encode()
            self._tracks_wanted.clear()
            self._tracks_ready.set()
        with self._changed:
            self._state = state
            if ground is not None:
                self._ground_json = ground
            self.version += 1
            self._changed.notify_all()

    def close(self) -> None:
        """The run ended: publish the last picture and release the waiting streams."""
        self._tracks_wanted.set()
        self.publish(force=True)
        with self._changed:
            self.closed = True
            self._changed.notify_all()
        self._tracks_ready.set()

    def _station_tracks(self) -> dict[str, list[list[float]]]:
        t_now = self.station.sim_time_s
        return {
            str(sid): [
                [round(t, 1), round(n, 1), round(e, 1)]
                for t, n, e in view.track
                if t >= t_now - TRAIL_S
            ]
            for sid, view in sorted(self.station.fleet.vehicles.items())
        }

    # -- the server's side (any thread) -----------------------------------------------
    def info(self) -> bytes:
        return json.dumps({"replay": False, "truth": None}).encode()

    def state(self, t_s: float | None = None) -> bytes:
        with self._changed:
            return self._state

    def ground(self) -> bytes:
        with self._changed:
            return self._ground_json

    def feed(self, t_s: float | None = None) -> bytes:
        return self.feed_since(0)[0]

    def feed_since(self, seq: int) -> tuple[bytes, int]:
        """The feed records after ``seq``, and the newest seq."""
        with self._changed:
            records = [r for r in self._feed if r["seq"] > seq]
        newest = records[-1]["seq"] if records else seq
        return json.dumps(records).encode(), newest

    def tracks(self, timeout_s: float = 2.0) -> bytes:
        """The recent track of every vehicle, built by the run loop at its next publish."""
        if not self.closed:
            self._tracks_ready.clear()
            self._tracks_wanted.set()
            self._tracks_ready.wait(timeout_s)
        return self._tracks

    def wait(self, version: int, timeout_s: float) -> int:
        """Block until a snapshot newer than ``version`` (or the end); the newest version."""
        with self._changed:
            self._changed.wait_for(lambda: self.version > version or self.closed, timeout_s)
            return self.version


@contextlib.contextmanager
def serving(
    station: GroundStation, address: Address | None, announce: TextIO | None = sys.stdout
) -> Iterator[LiveView | None]:
    """Serve the live view of ``station`` on ``address`` for the ``with`` block (None: off).

    Prints ``view: http://HOST:PORT/`` to ``announce`` once listening; the
    station's event sink is wrapped so the view sees every event. At the end the
    last picture is published and the server stopped.
    """
    if address is None:
        yield None
        return
    from gcs.web.server import ViewServer  # only a run with a view needs the server

    live = LiveView(station)
    live.publish(force=True)  # a whole snapshot from the first request on
    try:
        server = ViewServer(live, address).start()
    except OSError as exc:
        raise ViewError(f"--http {address[0]}:{address[1]}: {exc.strerror or exc}") from None
    station.on_event = live.tee(station.on_event)
    if announce is not None:
        print(f"view: {server.url}", file=announce, flush=True)
    try:
        yield live
    finally:
        live.close()
        server.close()
