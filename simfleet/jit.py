"""Compiled kernels of the vehicle code that are the simulator's own.

The laws are written once as scalar functions and compiled with the helpers
of :mod:`geometry.compiled` (``kernel`` for compiled callers, ``ufunc`` for
the array API).
"""

from __future__ import annotations

import math

from geometry.compiled import kernel

_TWO_PI = 2.0 * math.pi


@kernel
def wrap_pi(angle_rad: float) -> float:
    """One angle wrapped to [-pi, pi), as :func:`geometry.angles.wrap_pi` does for arrays.

    An angle already in range is returned as it is, and the rest through floor
    rather than float modulo (numba's fmod costs about 8 ns, this 1 ns); the
    result is the same to rounding.
    """
    if -math.pi <= angle_rad < math.pi:
        return angle_rad
    wrapped = angle_rad - _TWO_PI * math.floor((angle_rad + math.pi) / _TWO_PI)
    return wrapped - _TWO_PI if wrapped >= math.pi else wrapped
