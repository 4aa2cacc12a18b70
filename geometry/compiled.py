"""Compilation of scalar laws (numba), shared by the simulator and the ground station.

A law is written once, as a plain scalar function of floats (``math`` only).
:func:`kernel` compiles it for use inside other compiled code (the fleet step
loops over vehicles calling them), and :func:`ufunc` compiles the same
function into a numpy ufunc for the array API, so the per-vehicle step and the
public vectorised functions share one definition. Compiled code is cached on
disk (``cache=True``): only the first import on a machine pays the compile time.
"""

from __future__ import annotations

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
