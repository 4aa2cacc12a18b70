"""Reactive obstacle avoidance (paper section 2.4): turn away from what the sensors see.

An alert adds or subtracts 90 degrees to the line-of-sight heading command
(the smoothing filter downstream makes that a gradual turn); with no alert
the offset is zero and line of sight resumes.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from simfleet.jit import kernel, ufunc
from simfleet.sensors import ProximityReading

AVOIDANCE_OFFSET_RAD = math.pi / 2.0


def heading_offset_rad(reading: ProximityReading) -> NDArray[np.float64]:
    """Heading offset for each vehicle: +90 deg (turn starboard), -90 deg (port) or 0.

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
