"""Role allocation (paper sec. 3): who pinpoints the target in hand and who keeps searching."""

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
