"""Reactive obstacle avoidance (paper section 2.4): turn away from what the sensors see.

An alert adds or subtracts 90 degrees to the heading command (the smoothing
filter downstream makes that a gradual turn); once the sensors are clear
again line of sight resumes. Reacting only to the instant's reading is not
enough when vehicles meet obstacles from every angle, often while turning,
so the fleet step (:mod:`simfleet.sim`) keeps a little state per vehicle
(:func:`avoidance_step`):

- the turn side is chosen when an alert starts (:func:`heading_offset_rad`,
  the paper's rule) and kept while the obstacle stays on the side it was
  seen on, or in both sectors: a circle straddling the nose does not flip
  the turn from one side to the other as the nearer edge changes. It changes
  only when the sector on the side being turned to alerts alone (something
  new there, or a moving obstacle crossing ahead to that side);
- an alert starts an avoidance only while a sector's range closes fast
  enough to close within :data:`AVOIDANCE_TAU_S` (range over closing rate,
  the "range tau" of airborne collision avoidance, TCAS): what holds its
  range, closes slowly or falls behind (another aircraft flying alongside, an
  obstacle passing well abeam) is no threat, and turning away from it only
  sends the vehicle toward a third. Before the first reading there is no
  range to compare (NaN), so nothing already in view at the start sets off a
  turn. For the same reason a turn toward a sector that closes, away from one
  that no longer does, is reversed;
- after the sensors clear, the avoidance heading is held a little longer:
  half the last alert range (the largest distance still to go, along the
  track, before anything seen within a 60 deg sector is abeam) plus
  :data:`HOLD_MARGIN_M`. Turning back at once would swing the nose back into
  an obstacle still ahead of the beam, which the sectors no longer see.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from geometry.compiled import kernel, ufunc
from simfleet.sensors import ProximityReading

AVOIDANCE_OFFSET_RAD = math.pi / 2.0

#: An alert starts an avoidance when range / closing rate is under this, seconds.
#: An obstacle dead ahead at the 300 m range closes in 7 s; one that would pass
#: 260 m abeam, seen 60 deg off the nose, in 14 s.
AVOIDANCE_TAU_S = 10.0

#: Distance flown on the avoidance heading after the sensors clear, beyond half
#: the last alert range, metres.
HOLD_MARGIN_M = 100.0


def heading_offset_rad(reading: ProximityReading) -> NDArray[np.float64]:
    """Offset for each vehicle as an alert starts: +90 deg (turn starboard), -90 (port) or 0.

    Obstacle to starboard -> turn port, and the reverse. When both sectors
    alert, turn away from the nearer edge; on an exact tie (an obstacle dead
    ahead) turn starboard, as the rules of the air have head-on aircraft do.
    """
    return np.asarray(_offset_ufunc(reading.port_range_m, reading.starboard_range_m))


def _offset(port_range_m: float, starboard_range_m: float) -> float:
    if math.isinf(min(port_range_m, starboard_range_m)):
        return 0.0
    return -AVOIDANCE_OFFSET_RAD if starboard_range_m < port_range_m else AVOIDANCE_OFFSET_RAD


#: The same rule for one vehicle, for the fleet step.
offset_kernel = kernel(_offset)
_offset_ufunc = ufunc("float64(float64, float64)", _offset)


@kernel
def _closes(range_m: float, previous_m: float, period_s: float) -> bool:
    """Whether a sector's range closes within :data:`AVOIDANCE_TAU_S` (False for a NaN
    previous range: no reading yet; True for something newly in view)."""
    return range_m * period_s < AVOIDANCE_TAU_S * (previous_m - range_m)


def _avoidance_step(
    side: float,
    hold_m: float,
    port_range_m: float,
    starboard_range_m: float,
    previous_port_m: float,
    previous_starboard_m: float,
    period_s: float,
    distance_flown_m: float,
) -> tuple[float, float]:
    """(side, hold_m) after one control period: side +1 turns starboard, -1 port, 0 none.

    `hold_m` is the distance still to fly on the avoidance heading once the
    sensors are clear; `previous_port_m` and `previous_starboard_m` are the
    ranges at the last call, `period_s` seconds ago (inf when clear, NaN
    before any reading); `distance_flown_m` is what the vehicle flew since the
    last call.
    """
    nearest = min(port_range_m, starboard_range_m)
    if math.isinf(nearest):
        if side == 0.0:
            return 0.0, 0.0
        hold_m -= distance_flown_m
        return (side, hold_m) if hold_m > 0.0 else (0.0, 0.0)
    closes_port = _closes(port_range_m, previous_port_m, period_s)
    closes_starboard = _closes(starboard_range_m, previous_starboard_m, period_s)
    if side == 0.0 and not (closes_port or closes_starboard):
        return 0.0, 0.0
    only_port = math.isinf(starboard_range_m)
    only_starboard = math.isinf(port_range_m)
    if side == 0.0 or (side > 0.0 and only_starboard) or (side < 0.0 and only_port):
        side = 1.0 if offset_kernel(port_range_m, starboard_range_m) > 0.0 else -1.0
    elif (side > 0.0 and closes_starboard and not closes_port) or (
        side < 0.0 and closes_port and not closes_starboard
    ):
        # Turning toward something that closes, away from something that no longer
        # does (another vehicle already turning off): turn the other way.
        side = -side
    return side, 0.5 * nearest + HOLD_MARGIN_M


avoidance_kernel = kernel(_avoidance_step)


def avoidance_step(
    side: NDArray[np.float64],
    hold_m: NDArray[np.float64],
    reading: ProximityReading,
    previous: ProximityReading,
    period_s: float,
    distance_flown_m: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Advance every vehicle's avoidance state (side, hold_m) by one reading (array form);
    `previous` is the reading `period_s` seconds before it."""
    out_side = np.empty(side.shape)
    out_hold = np.empty(side.shape)
    for i in range(side.shape[0]):
        out_side[i], out_hold[i] = avoidance_kernel(
            float(side[i]),
            float(hold_m[i]),
            float(reading.port_range_m[i]),
            float(reading.starboard_range_m[i]),
            float(previous.port_range_m[i]),
            float(previous.starboard_range_m[i]),
            period_s,
            float(distance_flown_m[i]),
        )
    return out_side, out_hold
