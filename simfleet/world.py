"""The simulated world: target circles and obstacle circles, the truth only the simulator knows."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray


def _empty() -> NDArray[np.float64]:
    return np.zeros(0)


@dataclass(frozen=True)
class Targets:
    """Target circles on the ground, local NED metres; arrays of equal length."""

    north_m: NDArray[np.float64] = field(default_factory=_empty)
    east_m: NDArray[np.float64] = field(default_factory=_empty)
    radius_m: NDArray[np.float64] = field(default_factory=_empty)


@dataclass(frozen=True)
class Obstacles:
    """Obstacle circles (trees, masts, a flock of birds) at time 0, moving at constant velocity.

    Attributes
    ----------
    north_m, east_m, radius_m : ndarray, shape (m,)
        Centre at t = 0 and radius, metres.
    velocity_north_mps, velocity_east_mps : ndarray, shape (m,)
        Constant ground velocity, m/s (zero for a static obstacle).
    """

    north_m: NDArray[np.float64] = field(default_factory=_empty)
    east_m: NDArray[np.float64] = field(default_factory=_empty)
    radius_m: NDArray[np.float64] = field(default_factory=_empty)
    velocity_north_mps: NDArray[np.float64] = field(default_factory=_empty)
    velocity_east_mps: NDArray[np.float64] = field(default_factory=_empty)

    def centres_at(self, time_s: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Centres (north_m, east_m) at `time_s` seconds."""
        return (
            self.north_m + self.velocity_north_mps * time_s,
            self.east_m + self.velocity_east_mps * time_s,
        )

    def clearance_m(
        self, time_s: float, north_m: NDArray[np.float64], east_m: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Distance from each point to each obstacle's edge at `time_s`, metres.

        Shape (points, obstacles); negative inside an obstacle (a collision).
        """
        centre_north, centre_east = self.centres_at(time_s)
        gap = np.hypot(north_m[:, None] - centre_north[None, :], east_m[:, None] - centre_east)
        return np.asarray(gap - self.radius_m[None, :])


@dataclass(frozen=True)
class World:
    """Everything the vehicles' sensors can see."""

    targets: Targets = field(default_factory=Targets)
    obstacles: Obstacles = field(default_factory=Obstacles)
