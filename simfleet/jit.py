"""Compilation of the vehicle code's scalar kernels (numba).

The simulator's equations are written once, as plain scalar functions of
floats (``math`` only). :func:`kernel` compiles one for use inside other
compiled code (the fleet step loops over vehicles calling them), and
:func:`ufunc` compiles the same function into a numpy ufunc for the array
API, so the per-vehicle step and the public vectorised functions share one
definition. Compiled code is cached on disk (``cache=True``): only the first
import on a machine pays the compile time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numba


def kernel(fn: Callable[..., Any]) -> Any:
    """`fn` compiled in nopython mode, callable from Python and from other kernels."""
    return numba.njit(cache=True)(fn)


def ufunc(signature: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    """`fn` (a scalar function) as a broadcasting numpy ufunc of `signature`, built on first call.

    Lazily, because building a ufunc (even from the cache) costs about 0.1 s,
    which every process importing the vehicle code would pay for ufuncs it may
    never call; and the plain numpy ufunc, not numba's dynamic wrapper, whose
    call costs a microsecond more (much of a 4-vehicle fleet's step).
    """
    compiled: Any = None

    def call(*args: Any) -> Any:
        nonlocal compiled
        if compiled is None:
            compiled = numba.vectorize([signature], cache=True)(fn).ufunc
        return compiled(*args)

    return call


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
