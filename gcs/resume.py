"""Rebuild a killed station's search from its ``events.jsonl`` (``gcs serve --resume``).

The search core is pure: its state is what the calls made into it made of it, from
the mission's seed. The station logs every input it hands the search (the readings,
vehicles found and lost, waypoints reached or given up) and every call for a plan that
changed the search (:class:`~gcs.search.records.PlanExtended`), in the order it made
them, with exact numbers (:mod:`gcs.run_log`). Replaying those records into a fresh
strategy built from the same mission therefore rebuilds the one the killed station
held: the searched ground and the taboo list, detections, estimates, roles and
pinpointed targets, each vehicle's plan, and the seeded generator's state, which goes
on where the killed run's stopped. Nothing is serialised beside the log.

:func:`replay_search` mirrors, record by record, what the station does with each event
(:class:`~gcs.station.GroundStation`); the two change together. The events only a
resumed station logs are defined here: :class:`WaypointDone`, :class:`Resumed` and
:class:`MissionDownloaded`.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from gcs.search import Waypoint
from gcs.search.records import PlanExtended
from gcs.search.strategy import SearchStrategy

#: ``WaypointDone.outcome`` of a waypoint the vehicle reached, and of one given up.
REACHED = "reached"
UNREACHABLE = "unreachable"


@dataclass(frozen=True)
class WaypointDone:
    """The station told the search that a vehicle reached a waypoint, or never will.

    Parameters
    ----------
    system_id : int
        The vehicle.
    outcome : str
        ``"reached"`` (its MISSION_ITEM_REACHED, or a restarted station's download
        showing it flew past) or ``"unreachable"`` (the progress watchdog gave up).
    north_m, east_m, acceptance_radius_m : float
        The waypoint, metres.
    why : str
        What the waypoint was for (:class:`~gcs.search.records.Waypoint`).
    """

    system_id: int
    outcome: str
    north_m: float
    east_m: float
    acceptance_radius_m: float
    why: str

    @classmethod
    def of(cls, system_id: int, outcome: str, point: Waypoint) -> WaypointDone:
        return cls(
            system_id, outcome, point.north_m, point.east_m, point.acceptance_radius_m, point.why
        )


@dataclass(frozen=True)
class Resumed:
    """A restarted station rebuilt the search from the records before this one.

    Parameters
    ----------
    records : int
        Records replayed.
    torn_bytes : int
        Bytes of a torn last line cut off the log (0: none).
    plans_diverged : int
        Replayed plan calls that drew other points than the log says (0 for a log
        this version wrote; the search goes on from what the replay drew). A log
        with no :class:`~gcs.search.records.PlanExtended` at all (an older version's)
        rebuilds the searched ground, detections and estimates, not the plans.
    """

    records: int
    torn_bytes: int
    plans_diverged: int


@dataclass(frozen=True)
class MissionDownloaded:
    """A restarted station read the mission a vehicle holds, to go on from it.

    ``result`` is the transfer's (``SUCCESS`` or why not); ``current_seq`` the item the
    vehicle flies to; ``waypoints_ne`` the items, north/east metres.
    """

    system_id: int
    result: str
    current_seq: int
    waypoints_ne: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class Rebuilt:
    """What :func:`replay_search` rebuilt, beside the strategy itself.

    Parameters
    ----------
    records : int
        Records replayed.
    last_t_s : float
        The newest mission time in them, seconds (0 for none).
    plans_diverged : int
        See :class:`Resumed`.
    """

    records: int
    last_t_s: float
    plans_diverged: int


def replay_search(
    records: Iterable[Mapping[str, Any]],
    strategy: SearchStrategy,
    expected_ids: Collection[int],
) -> Rebuilt:
    """Feed a log's records into a fresh ``strategy`` as the station fed them.

    Parameters
    ----------
    records : iterable of dict
        ``events.jsonl`` records, oldest first (:func:`gcs.run_log.read_events`).
    strategy : SearchStrategy
        Built from the run's mission and seed, nothing fed yet; its decision events
        are taken (dropped: the log holds them already).
    expected_ids : collection of int
        The mission's vehicles (the station tasks no other).

    Returns
    -------
    Rebuilt
    """
    # The vehicles the station had a mission client for: it feeds their readings only.
    # A restarted station has none until each is heard again.
    tasked: set[int] = set()
    count, last_t_s, diverged = 0, 0.0, 0
    for record in records:
        count += 1
        t_s = float(record.get("t_s") or 0.0)
        last_t_s = max(last_t_s, t_s)
        kind = record.get("kind")
        sid: int = record.get("system_id", 0)
        if kind == "SensorReading":
            if sid in tasked:
                strategy.observe_reading(
                    sid, record["time_s"], record["north_m"], record["east_m"], record["fitness"]
                )
        elif kind == "VehicleDiscovered":
            if sid in expected_ids:
                tasked.add(sid)
                strategy.vehicle_found(sid, t_s)
        elif kind == "VehicleFound":
            if sid in tasked:
                strategy.vehicle_found(sid, t_s)
        elif kind == "VehicleLost":
            # The roll call loses vehicles never heard (so never tasked) too; a lost
            # vehicle the station did not task is not the search's.
            strategy.vehicle_lost(sid, t_s)
        elif kind == WaypointDone.__name__:
            point = Waypoint(
                record["north_m"], record["east_m"], record["acceptance_radius_m"], record["why"]
            )
            if record["outcome"] == REACHED:
                strategy.waypoint_reached(sid, point, t_s)
            else:
                strategy.waypoint_unreachable(sid, point, t_s)
        elif kind == PlanExtended.__name__:
            vid = record["vehicle_id"]
            strategy.next_waypoints(vid, record["now_s"], record["count"])
            drawn = [
                e.waypoints
                for e in strategy.take_events()
                if isinstance(e, PlanExtended) and e.vehicle_id == vid
            ]
            logged = tuple(
                Waypoint(w["north_m"], w["east_m"], w["acceptance_radius_m"], w["why"])
                for w in record["waypoints"]
            )
            if drawn != [logged]:
                diverged += 1
        elif kind == Resumed.__name__:
            tasked.clear()
        strategy.take_events()
    return Rebuilt(count, last_t_s, diverged)
