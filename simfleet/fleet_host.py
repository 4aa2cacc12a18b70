"""N MAVLink vehicles around one simulated fleet, stepped to a given time.

The host owns the :class:`~simfleet.sim.Fleet` and one
:class:`~simfleet.vehicle.MavlinkVehicle` per vehicle; it steps the
simulation in control periods up to the time it is asked for and hands
each vehicle its new state and the route items it reached. It also keeps
the truth the ground station never sees (``truth.json``): the true targets,
each vehicle's closest approach to each obstacle and the closest two of
its vehicles came to each other. No sockets, no
clock: the UDP runtime and the lockstep runner both drive it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from protocol.mission_file import Mission
from simfleet.scenario import area_centre, make_fleet, start_pose, true_targets, world_of
from simfleet.vehicle import MavlinkVehicle, VehicleSite

#: Steps are taken while the next one ends within this of the requested time.
_EPSILON_S = 1e-9
#: At most this many stream phases (see ``MavlinkVehicle``'s ``stream_phase``).
STREAM_PHASES = 10


class FleetHost:
    """The simulated fleet of a mission, as ``size`` MAVLink systems 1..size.

    Parameters
    ----------
    mission : Mission
        The mission (world included).
    size : int, optional
        Number of vehicles (default: the mission's swarm size).
    system_ids : sequence of int, optional
        Host only these vehicles (default 1..size): a fleet split over processes,
        each vehicle starting where it would in the whole swarm.
    seed : int, optional
        Run seed (default: the mission's); draws random targets and turbulence.
    board_serial : int, optional
        This host's "board serial", 0..2**55: each vehicle's AUTOPILOT_VERSION uid is
        ``board_serial * 256 + system_id``, so vehicles of two hosts (two `simfleet up`
        processes) differ even when they share a system id. 0 (the default): the uid is
        the system id, as before.
    """

    def __init__(
        self,
        mission: Mission,
        size: int | None = None,
        seed: int | None = None,
        system_ids: Sequence[int] | None = None,
        *,
        board_serial: int = 0,
    ) -> None:
        self.mission = mission
        self.seed = mission.search.seed if seed is None else seed
        n = mission.swarm.size if size is None else size
        ids = list(range(1, n + 1) if system_ids is None else system_ids)
        centre = area_centre(mission)
        self.fleet = make_fleet(
            mission, [start_pose(mission, s, centre) for s in ids], seed=self.seed, system_ids=ids
        )
        site = VehicleSite(mission.origin, mission.altitude_m)
        # A big fleet's streams start at staggered phases (up to ten, one per ten vehicles):
        # 200 vehicles' messages due at one instant made the last ones late; a few
        # vehicles stay in step (fewer wake-ups at a high speedup).
        phases = max(1, min(STREAM_PHASES, len(ids) // 10))
        self.vehicles = [
            MavlinkVehicle(
                self.fleet,
                i,
                site,
                s,
                stream_phase=(i % phases) / phases,
                uid=board_serial << 8 | s,
            )
            for i, s in enumerate(ids)
        ]
        self._obstacles = world_of(mission, self.seed).obstacles
        # One row per hosted vehicle: a process may host a few ids of a bigger swarm.
        self._clearance_m = np.full((len(ids), len(self._obstacles.radius_m)), np.inf)
        self._record_clearance()

    @property
    def time_s(self) -> float:
        """Simulated time, seconds."""
        return self.fleet.time_s

    @property
    def control_dt_s(self) -> float:
        return self.fleet.control_dt_s

    def step(self) -> None:
        """One control period for every vehicle."""
        reached = self.fleet.step()
        by_vehicle: dict[int, list[int]] = {}
        for event in reached:
            by_vehicle.setdefault(event.vehicle, []).append(event.index)
        states = self.fleet.snapshot().vehicles()
        for i, (vehicle, state) in enumerate(zip(self.vehicles, states, strict=True)):
            vehicle.after_step(state, by_vehicle.get(i, []))
        self._record_clearance()

    def advance_to(self, time_s: float) -> int:
        """Step while the next step ends by ``time_s``; returns the steps taken."""
        steps = 0
        dt = self.fleet.control_dt_s
        while self.fleet.time_s + dt <= time_s + _EPSILON_S:
            self.step()
            steps += 1
        return steps

    def _record_clearance(self) -> None:
        if not self._clearance_m.size:
            return
        pos = self.fleet.state.position_ned_m
        gap = self._obstacles.clearance_m(self.fleet.time_s, pos[:, 0], pos[:, 1])
        np.minimum(self._clearance_m, gap, out=self._clearance_m)

    def truth(self) -> dict[str, Any]:
        """The content of ``truth.json`` (see DESIGN.md)."""
        ids = [v.system_id for v in self.vehicles]
        per_vehicle = {
            str(sid): round(float(row.min()), 2) if row.size else None
            for sid, row in zip(ids, self._clearance_m, strict=True)
        }
        return {
            "mission": self.mission.name,
            "seed": self.seed,
            "sim_time_s": round(self.fleet.time_s, 3),
            "targets": [
                {"north_m": t.north_m, "east_m": t.east_m, "radius_m": t.radius_m}
                for t in true_targets(self.mission, self.seed)
            ],
            "obstacles": [
                {
                    "north_m": o.north_m,
                    "east_m": o.east_m,
                    "radius_m": o.radius_m,
                    "velocity_north_mps": o.velocity_north_mps,
                    "velocity_east_mps": o.velocity_east_mps,
                }
                for o in self.mission.world.obstacles
            ],
            "min_obstacle_clearance_m": per_vehicle,
            **self._separation_truth(ids),
            "obstacle_clearance_m": {
                str(sid): [round(float(c), 2) for c in row]
                for sid, row in zip(ids, self._clearance_m, strict=True)
            },
        }

    def _separation_truth(self, ids: list[int]) -> dict[str, Any]:
        """The closest approach of two hosted vehicles (None for fewer than two)."""
        sep = self.fleet.separation
        if sep.pair[0] < 0:
            return {
                "min_vehicle_separation_m": None,
                "min_vehicle_separation_pair": None,
                "min_vehicle_separation_time_s": None,
            }
        return {
            "min_vehicle_separation_m": round(sep.distance_m, 2),
            "min_vehicle_separation_pair": [ids[sep.pair[0]], ids[sep.pair[1]]],
            "min_vehicle_separation_time_s": round(sep.time_s, 2),
        }
