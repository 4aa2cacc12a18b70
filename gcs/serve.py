"""``gcs serve``: the ground station on real UDP against whatever fleet speaks to it.

The :class:`~gcs.station.GroundStation` node is pumped by the protocol
package's asyncio UDP endpoint on the listen address (the vehicles send
there: ``simfleet up --out``); the run ends when the station says so (every
known target pinpointed and the area searched, or the mission's time limit
in the vehicles' clock). It also ends, with what the station knows and an
``end_reason``, when every vehicle has been silent for ``wait_s`` ("fleet
silent"), when the fleet process the caller started exits ("fleet exited") or
when stopped ("interrupted"). Only a fleet never heard at all is an error
(:class:`NoFleet`; :class:`FleetDied` when its process exited first).
"""

from __future__ import annotations

import asyncio
import contextlib
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from gcs.run_folder import copy_mission
from gcs.run_log import EVENTS_NAME, EventLog, read_events
from gcs.station import GroundStation
from gcs.tlog import open_tlog, wall_stamp
from gcs.web.live import serving
from protocol.links.udp import UdpEndpoint
from protocol.mission_file import MissionPlan
from protocol.node import Address
from protocol.signing import SigningKey, SigningSession

#: Wall seconds between two status lines.
STATUS_PERIOD_S = 2.0


class NoFleet(Exception):
    """No vehicle was heard on the listen address in time."""


class FleetDied(NoFleet):
    """The fleet process exited before any vehicle was heard."""


#: Reasons a run ends early; the run folder is written all the same.
FLEET_SILENT = "fleet silent"
FLEET_EXITED = "fleet exited"
INTERRUPTED = "interrupted"


@dataclass
class ServeResult:
    station: GroundStation
    wall_time_s: float


async def serve(
    plan: MissionPlan,
    listen: Address,
    out_dir: Path,
    *,
    wait_s: float = 60.0,
    status: TextIO | None = sys.stderr,
    on_listening: Callable[[Address], None] | None = None,
    stop: asyncio.Event | None = None,
    fleet_exit_status: Callable[[], int | None] | None = None,
    view: Address | None = None,
    signing_key: SigningKey | None = None,
    resume: bool = False,
) -> ServeResult:
    """Run the search over UDP until the mission ends; writes ``events.jsonl`` and
    ``flight.tlog``.

    Parameters
    ----------
    plan : MissionPlan
        The mission as the GCS may know it.
    listen : (host, port)
        Where to listen; port 0 picks a free one (see ``on_listening``).
    out_dir : Path
        The run folder (created).
    wait_s : float
        Give up (:class:`NoFleet`) when no vehicle is heard for this many wall seconds,
        end the run ("fleet silent") when every vehicle heard has been silent that long.
    status : text stream or None
        Where the live status line goes.
    on_listening : callable, optional
        Called with the bound address once listening.
    stop : asyncio.Event, optional
        Ends the run early when set (Ctrl-C).
    fleet_exit_status : callable, optional
        For a fleet process the caller started: its exit status once it has exited
        (``Popen.poll``), else None. Its exit ends the run at once.
    view : (host, port), optional
        Serve the live view there (:func:`gcs.web.live.serving`); None: no view.
    signing_key : SigningKey, optional
        Sign everything and obey only what is signed with it; a vehicle whose
        messages are refused is not heard (:class:`NoFleet` names it).
    resume : bool
        Go on with the killed run in ``out_dir`` (:meth:`GroundStation.resume`): its
        ``events.jsonl`` is read (``ValueError`` for a bad one) and appended to, as is
        its ``flight.tlog``.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    events_path = out_dir / EVENTS_NAME
    records = read_events(events_path) if resume else []
    if not resume:
        copy_mission(out_dir, plan)
    stop = stop or asyncio.Event()
    with (
        EventLog(events_path, append=resume) as log,
        open_tlog(out_dir, wall_stamp, append=resume) as tlog,
        contextlib.ExitStack() as views,
    ):
        signing = None if signing_key is None else SigningSession(signing_key)
        if status is not None and plan.search.strategy == "adaptive":
            # Building the station plans the start (seconds; half a minute for sixteen).
            print(
                f"gcs: planning the adaptive search's start for {plan.swarm.size} vehicles"
                " before the fleet flies",
                file=status,
                flush=True,
            )
        station = GroundStation(plan, on_event=log.write, signing=signing, wall_clock=time.time)
        if resume:
            station.resume(records, log.torn_bytes)
        station.packet_log = tlog
        live = views.enter_context(serving(station, view))
        start = time.monotonic()
        async with await UdpEndpoint.open(station, listen[0], listen[1]) as endpoint:
            if on_listening is not None:
                on_listening(endpoint.local_address)
            next_status = start
            try:
                while not station.finished:
                    if stop.is_set():
                        station.stop(INTERRUPTED)
                        break
                    now = time.monotonic()
                    exit_status = None if fleet_exit_status is None else fleet_exit_status()
                    if exit_status is not None:
                        if not station.fleet.vehicles:
                            raise FleetDied(
                                f"the fleet process exited with status {exit_status} "
                                f"before any vehicle was heard{_refusals(station)}"
                            )
                        station.stop(FLEET_EXITED)
                        break
                    if not station.fleet.vehicles and now - start > wait_s:
                        host, port = endpoint.local_address
                        raise NoFleet(
                            f"no vehicle heard on {host}:{port} within {wait_s:g} s"
                            f"{_refusals(station)}"
                        )
                    last_heard_s = station.fleet.last_heard_s()
                    if (
                        last_heard_s is not None
                        and not station.fleet.online()
                        and now - last_heard_s > wait_s
                    ):
                        station.stop(FLEET_SILENT)
                        break
                    if status is not None and now >= next_status:
                        next_status = now + STATUS_PERIOD_S
                        print(station.status_line(), file=status, flush=True)
                    if live is not None:
                        live.publish()
                    with contextlib.suppress(TimeoutError):
                        await asyncio.wait_for(stop.wait(), 0.1)
            finally:
                # The last status at any end, an error's too: a refusal that came after
                # the previous status line is shown there, not only in the error.
                if status is not None:
                    print(station.status_line(), file=status, flush=True)
    return ServeResult(station, time.monotonic() - start)


def _refusals(station: GroundStation) -> str:
    """``: unsigned messages from system 1 refused (...)`` when signing kept vehicles out."""
    notices = station.refusal_notices()
    if not notices:
        return ""
    return f": {', '.join(notices)} (is the fleet keyed with the same --signing-key-file?)"
