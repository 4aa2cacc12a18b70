"""What the search core hands out: waypoints, target estimates and decision events.

Every event is a frozen dataclass with a ``kind`` and the simulated time ``now_s`` at
which the decision was taken; the ground station appends it to ``events.jsonl`` with
:func:`gcs.run_log.event_record`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar


@dataclass(frozen=True)
class Waypoint:
    """A point for one vehicle to pass within `acceptance_radius_m` of.

    Parameters
    ----------
    north_m, east_m : float
        Position in the local NED frame, metres.
    acceptance_radius_m : float
        The vehicle may move on once within this distance, metres.
    why : str
        What the point is for: ``"migrate"``, ``"search"``, ``"pinpoint t<id>"`` (adaptive
        evolutionary point) or ``"pinpoint t<id> pass"`` (a pass across the estimated centre).
    """

    north_m: float
    east_m: float
    acceptance_radius_m: float
    why: str


@dataclass(frozen=True)
class TargetEstimate:
    """What the ground station knows of one target.

    Parameters
    ----------
    target_id : int
        1, 2, ... in order of detection.
    north_m, east_m : float
        Estimated centre, metres: the least-squares estimate once there is one, before
        that the position of the best reading.
    estimate_sigma_m : float
        1-sigma error of the estimate along its worst direction, metres (the detection
        range, scan plus target radius, until a fit exists).
    first_detected_s : float
        Simulated time of the first positive reading.
    pinpointed_s : float or None
        Simulated time the estimate met the pinpoint criterion, None while it has not.
    best_fitness : float
        Highest fitness read on this target.
    best_code : int
        The adaptive algorithm's best guess: nearest chromosome of the best reading.
    n_readings : int
        Positive readings attributed to this target.
    """

    target_id: int
    north_m: float
    east_m: float
    estimate_sigma_m: float
    first_detected_s: float
    pinpointed_s: float | None
    best_fitness: float
    best_code: int
    n_readings: int


class _Event:
    """Mixin of the decision events: a short kind to filter them by."""

    kind: ClassVar[str]


@dataclass(frozen=True)
class Detection(_Event):
    """A positive reading far from every known target: a new target."""

    kind: ClassVar[str] = "detection"
    now_s: float
    target_id: int
    vehicle_id: int
    north_m: float
    east_m: float
    fitness: float


@dataclass(frozen=True)
class DetectionConfirmed(_Event):
    """A robust fit explains enough of a detection's readings: it is a target."""

    kind: ClassVar[str] = "detection_confirmed"
    now_s: float
    target_id: int
    n_readings: int


@dataclass(frozen=True)
class DetectionRejected(_Event):
    """A detection no look confirmed: a false alarm, dropped (its readings kept as ground
    searched)."""

    kind: ClassVar[str] = "detection_rejected"
    now_s: float
    target_id: int
    n_readings: int
    looks: int


@dataclass(frozen=True)
class DetectionMerged(_Event):
    """A detection whose estimate came to lie on a target already pinpointed: the same
    target found again, dropped as :class:`DetectionRejected` is (``distance_m`` between
    the two estimates, ``sigma_m`` this one's uncertainty, metres)."""

    kind: ClassVar[str] = "detection_merged"
    now_s: float
    target_id: int
    into_target_id: int
    distance_m: float
    sigma_m: float


@dataclass(frozen=True)
class TargetQueued(_Event):
    """A target detected while the pinpointers are busy goes on the to-do list."""

    kind: ClassVar[str] = "target_queued"
    now_s: float
    target_id: int
    queue: tuple[int, ...]


@dataclass(frozen=True)
class BestGuessUpdate(_Event):
    """A higher fitness moved the adaptive algorithm's best guess to another chromosome."""

    kind: ClassVar[str] = "best_guess"
    now_s: float
    target_id: int
    vehicle_id: int
    code: int
    fitness: float


@dataclass(frozen=True)
class EstimateUpdate(_Event):
    """A new least-squares estimate of a target's centre."""

    kind: ClassVar[str] = "estimate"
    now_s: float
    target_id: int
    north_m: float
    east_m: float
    sigma_m: float
    n_readings: int


@dataclass(frozen=True)
class Pinpointed(_Event):
    """A target's estimate met the pinpoint criterion."""

    kind: ClassVar[str] = "pinpointed"
    now_s: float
    target_id: int
    north_m: float
    east_m: float
    sigma_m: float
    n_readings: int


@dataclass(frozen=True)
class RoleChange(_Event):
    """A vehicle's role changed (``search``, ``pinpoint t<id>``, ``lost``)."""

    kind: ClassVar[str] = "role_change"
    now_s: float
    vehicle_id: int
    old_role: str
    new_role: str
    reason: str


@dataclass(frozen=True)
class EnteredArea(_Event):
    """A vehicle reached the search area: its migration is over."""

    kind: ClassVar[str] = "entered_area"
    now_s: float
    vehicle_id: int


@dataclass(frozen=True)
class AreaExhausted(_Event):
    """The area is fully searched: every cell seen or out of reach, the pattern done."""

    kind: ClassVar[str] = "area_exhausted"
    now_s: float
    coverage_fraction: float


@dataclass(frozen=True)
class PlanExtended(_Event):
    """A vehicle's plan was asked for and the search changed on the way: new points were
    generated (or a hand-over, or the area found exhausted, decided then).

    It records the call, so that a restarted station can make it again (:mod:`gcs.resume`):
    the same calls in the same order draw the same points from the seeded generator.
    ``count`` is how many waypoints were asked for, ``waypoints`` the new ones in order.
    """

    kind: ClassVar[str] = "plan_extended"
    now_s: float
    vehicle_id: int
    count: int
    waypoints: tuple[Waypoint, ...]


SearchEvent = (
    Detection
    | DetectionConfirmed
    | DetectionRejected
    | DetectionMerged
    | TargetQueued
    | BestGuessUpdate
    | EstimateUpdate
    | Pinpointed
    | RoleChange
    | EnteredArea
    | AreaExhausted
    | PlanExtended
)
