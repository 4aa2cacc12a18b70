"""The interface of a search pattern: where a searching vehicle goes next."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np
from numpy.typing import NDArray


class SearchPattern(Protocol):
    """Generates search points; the swarm core (strategy.py) does everything else.

    Roles, migration, pinpointing and coverage are common to every strategy, so the
    comparison between strategies is about the search alone.
    """

    def next_point(
        self, vehicle_id: int, from_north_m: float, from_east_m: float
    ) -> tuple[float, float] | None:
        """The next search point for a vehicle whose plan ends at the given point.

        Returns None when the pattern has nothing left to search.
        """
        ...

    def release(
        self,
        vehicle_id: int,
        points: Sequence[tuple[float, float]],
        last_position: tuple[float, float] | None,
    ) -> None:
        """Give back search points a vehicle will not fly (lost, or its role changed).

        `last_position` is where the vehicle was last seen, if known.
        """
        ...

    def exhausted(self) -> bool:
        """Whether the pattern has nothing left to search."""
        ...


class PositionObserver(Protocol):
    """A pattern that also wants every reading's position (the swarm core passes it on)."""

    def observe(self, vehicle_id: int, now_s: float, north_m: float, east_m: float) -> None:
        """A primary-sensor reading was taken at this position."""
        ...


class IntentSource(Protocol):
    """A pattern that knows the path its plans make a vehicle fly (the conflict probe
    projects the vehicle along it instead of straight on)."""

    def intent(self, vehicle_id: int) -> NDArray[np.float64] | None:
        """Where the vehicle's planned path puts it every INTENT_STEP_S over the conflict
        probe's horizon from its last reading (:mod:`gcs.search.conflicts`: rows north,
        east, INTENT_SAMPLES of them), or None where the vehicle is not on a planned path
        or the plan ends sooner."""
        ...
