"""Role allocation (paper sec. 3): who pinpoints the target in hand and who keeps searching,
and when a silent vehicle's role moves to another."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence


def team_size(n_alive: int, pinpointers: int, search_open: bool) -> int:
    """How many vehicles pinpoint the target in hand.

    `pinpointers` of them (3 of 4 in the paper), but while the area is still open at
    least one vehicle keeps searching, unless it is the only one left (targets come
    first, the search resumes after). Once the area is fully searched everyone pinpoints.
    """
    if not search_open:
        return n_alive
    return min(pinpointers, max(1, n_alive - 1))


def choose_team(
    current: Sequence[int],
    alive: Sequence[int],
    positions: Mapping[int, tuple[float, float]],
    target: tuple[float, float],
    size: int,
) -> tuple[int, ...]:
    """The pinpointing team: the current members stay, the nearest others fill the gaps.

    Members that are no longer alive drop out; if the team is too large the members
    farthest from the target leave it, if too small the nearest other vehicles join.
    Vehicles whose position is unknown count as infinitely far; ties go to the lower id.

    Returns
    -------
    tuple of int
        The members, staying members first in their old order, then the newcomers.
    """

    def distance_m(vehicle_id: int) -> tuple[float, int]:
        p = positions.get(vehicle_id)
        return (math.inf if p is None else math.dist(p, target), vehicle_id)

    staying = [v for v in current if v in alive]
    if len(staying) > size:
        keep = set(sorted(staying, key=distance_m)[:size])
        return tuple(v for v in staying if v in keep)
    others = sorted((v for v in alive if v not in staying), key=distance_m)
    return (*staying, *others[: size - len(staying)])


class HandoverDelay:
    """Roles move off a silent vehicle only once it has been silent for `delay_s`.

    The link watchdog calls a vehicle lost after 3 s without a heartbeat; on a lossy link
    that happens to vehicles that are flying on fine, and moving a pinpointer's role at
    each such gap scatters the team. A vehicle heard again within the delay keeps its
    role and its plan.

    Parameters
    ----------
    delay_s : float
        Mission seconds from the loss to the hand-over (0: at once).
    """

    def __init__(self, delay_s: float) -> None:
        self.delay_s = delay_s
        self._silent_since_s: dict[int, float] = {}

    def silent(self, vehicle_id: int, now_s: float) -> None:
        """The vehicle was reported lost at `now_s` (a repeat keeps the first time)."""
        self._silent_since_s.setdefault(vehicle_id, now_s)

    def heard(self, vehicle_id: int) -> bool:
        """The vehicle is back; True if it was still within the delay (nothing moved)."""
        return self._silent_since_s.pop(vehicle_id, None) is not None

    def due(self, now_s: float) -> list[int]:
        """Vehicles silent for the whole delay by `now_s`, lowest id first; they are forgotten."""
        if not self._silent_since_s:
            return []
        due = sorted(
            v for v, since_s in self._silent_since_s.items() if now_s - since_s >= self.delay_s
        )
        for v in due:
            del self._silent_since_s[v]
        return due
