"""The typed mission item shared by the mission client and server, and the vehicle's rules.

A :class:`MissionItem` is one ``MISSION_ITEM_INT`` without its addressing:
``x``/``y`` are latitude/longitude in degE7 (integers, as on the wire) for
the global frames, ``z`` is the altitude in metres, ``param1..param4`` are the
command's own parameters. Floats are rounded to float32 on construction, the
precision they have on the wire, so an item survives a round trip over
MAVLink exactly and two items compare equal bit for bit (NaN equals NaN).

:class:`ItemRules` says which items the vehicle can fly; ``check`` answers
with the ``MAV_MISSION_RESULT`` the mission server puts in its ``MISSION_ACK``.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import Any

from protocol.dialect_module import MAVLinkMessage, mavlink

_F32 = struct.Struct("<f")
_F32X5 = struct.Struct("<5f")
_FLOAT_FIELDS = ("param1", "param2", "param3", "param4", "z")
_INT_FIELDS = ("seq", "frame", "command", "current", "autocontinue", "x", "y", "mission_type")

#: Global frames whose x/y are latitude/longitude, and their ``_INT`` twin.
GLOBAL_FRAMES_INT: dict[int, int] = {
    mavlink.MAV_FRAME_GLOBAL: mavlink.MAV_FRAME_GLOBAL_INT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT: mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_INT: mavlink.MAV_FRAME_GLOBAL_INT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
}

DEG_E7 = 10_000_000
"""Degrees to the wire's degE7 integers."""


def float32(value: float) -> float:
    """``value`` rounded to the nearest float32, the precision of a MAVLink float field."""
    try:
        return float(_F32.unpack(_F32.pack(value))[0])
    except OverflowError:
        return math.copysign(math.inf, value)


def _bits(value: float) -> bytes:
    return _F32.pack(value)


@dataclass(frozen=True, eq=False, slots=True)
class MissionItem:
    """One mission item, as ``MISSION_ITEM_INT`` carries it (addressing aside).

    ``x``/``y``: latitude/longitude in degE7 for global frames (else the
    command's param5/param6 as integers); ``z``: altitude in metres (param7).
    """

    seq: int
    frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    command: int = mavlink.MAV_CMD_NAV_WAYPOINT
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION

    def __post_init__(self) -> None:
        raw = (self.param1, self.param2, self.param3, self.param4, self.z)
        try:
            rounded = _F32X5.unpack(_F32X5.pack(*raw))
        except OverflowError:
            rounded = tuple(float32(float(v)) for v in raw)
        setattr_ = object.__setattr__
        for name, value in zip(_FLOAT_FIELDS, rounded, strict=True):
            setattr_(self, name, value)
        for name in _INT_FIELDS:
            value = getattr(self, name)
            if type(value) is not int:
                setattr_(self, name, int(value))

    # -- identity: bit-exact on the float32 fields, so NaN == NaN -------------
    def _key(self) -> tuple[Any, ...]:
        return (
            self.seq,
            self.frame,
            self.command,
            self.current,
            self.autocontinue,
            _bits(self.param1),
            _bits(self.param2),
            _bits(self.param3),
            _bits(self.param4),
            self.x,
            self.y,
            _bits(self.z),
            self.mission_type,
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MissionItem):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    # -- convenience ----------------------------------------------------------
    @classmethod
    def waypoint(
        cls,
        seq: int,
        lat_deg: float,
        lon_deg: float,
        alt_m: float,
        *,
        acceptance_radius_m: float = 0.0,
        hold_s: float = 0.0,
        current: bool = False,
        frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    ) -> MissionItem:
        """A ``MAV_CMD_NAV_WAYPOINT``: param1 hold time (s), param2 acceptance radius (m),
        yaw (param4) NaN (the vehicle chooses), altitude ``alt_m`` in ``frame``."""
        return cls(
            seq=seq,
            frame=frame,
            command=mavlink.MAV_CMD_NAV_WAYPOINT,
            current=int(current),
            autocontinue=1,
            param1=hold_s,
            param2=acceptance_radius_m,
            param3=0.0,
            param4=math.nan,
            x=round(lat_deg * DEG_E7),
            y=round(lon_deg * DEG_E7),
            z=alt_m,
        )

    @property
    def lat_deg(self) -> float:
        """Latitude in degrees (meaningful for global frames)."""
        return self.x / DEG_E7

    @property
    def lon_deg(self) -> float:
        """Longitude in degrees (meaningful for global frames)."""
        return self.y / DEG_E7

    def with_seq(self, seq: int, *, current: bool | None = None) -> MissionItem:
        """A copy renumbered to ``seq`` (and with ``current`` set, if given)."""
        if current is None:
            return replace(self, seq=seq)
        return replace(self, seq=seq, current=int(current))

    # -- wire ---------------------------------------------------------------------
    def to_message(
        self, target_system: int, target_component: int
    ) -> mavlink.MAVLink_mission_item_int_message:
        """The ``MISSION_ITEM_INT`` carrying this item to ``target_system/target_component``."""
        return mavlink.MAVLink_mission_item_int_message(
            target_system,
            target_component,
            self.seq,
            self.frame,
            self.command,
            self.current,
            self.autocontinue,
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.x,
            self.y,
            self.z,
            self.mission_type,
        )

    @classmethod
    def from_message(cls, msg: MAVLinkMessage) -> MissionItem:
        """The item a ``MISSION_ITEM_INT`` (or legacy ``MISSION_ITEM``) carries.

        A legacy ``MISSION_ITEM`` holds latitude/longitude as float degrees;
        for global frames they are converted to degE7 and the frame to its
        ``_INT`` twin, so the stored item is what ``MISSION_ITEM_INT`` says.
        """
        frame, x, y = msg.frame, msg.x, msg.y
        if msg.get_type() == "MISSION_ITEM":
            frame = int(frame)
            if frame in GLOBAL_FRAMES_INT:
                x, y = _deg_to_e7(x), _deg_to_e7(y)
                frame = GLOBAL_FRAMES_INT[frame]
            else:
                x, y = _float_to_int(x), _float_to_int(y)
        return cls(
            seq=msg.seq,
            frame=frame,
            command=msg.command,
            current=msg.current,
            autocontinue=msg.autocontinue,
            param1=msg.param1,
            param2=msg.param2,
            param3=msg.param3,
            param4=msg.param4,
            x=x,
            y=y,
            z=msg.z,
            mission_type=getattr(msg, "mission_type", 0),
        )


def _float_to_int(value: float) -> int:
    if not math.isfinite(value):
        return 0x7FFFFFFF  # out of any valid range: the rules reject it
    return max(-(2**31), min(2**31 - 1, round(value)))


def _deg_to_e7(value_deg: float) -> int:
    if not math.isfinite(value_deg):
        return 0x7FFFFFFF
    return _float_to_int(value_deg * DEG_E7)


def numbered(items: Iterable[MissionItem], *, current: int = 0) -> list[MissionItem]:
    """``items`` renumbered 0..n-1 with exactly item ``current`` flagged current."""
    return [item.with_seq(i, current=(i == current)) for i, item in enumerate(items)]


@dataclass(frozen=True)
class ItemRules:
    """What the vehicle can fly: the commands and, per command, the frames it accepts.

    The defaults are a Puma flying waypoints: ``MAV_CMD_NAV_WAYPOINT`` in
    ``MAV_FRAME_GLOBAL_RELATIVE_ALT_INT`` (the wire convention) or
    ``MAV_FRAME_GLOBAL_INT`` (AMSL). The non-``_INT`` twins
    ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` and ``MAV_FRAME_GLOBAL`` are accepted in
    ``MISSION_ITEM_INT`` too, with x/y read as degE7 as PX4 and ArduPilot do
    (MAVProxy sends file waypoints that way); a legacy ``MISSION_ITEM`` in
    those frames is converted to the ``_INT`` frame on arrival.
    """

    frames: dict[int, frozenset[int]] = field(
        default_factory=lambda: {
            mavlink.MAV_CMD_NAV_WAYPOINT: frozenset(
                {
                    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                    mavlink.MAV_FRAME_GLOBAL_INT,
                    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                    mavlink.MAV_FRAME_GLOBAL,
                }
            )
        }
    )

    def check(self, item: MissionItem) -> int:
        """``MAV_MISSION_ACCEPTED`` or the ``MAV_MISSION_RESULT`` that says what is wrong."""
        if item.mission_type != mavlink.MAV_MISSION_TYPE_MISSION:
            return mavlink.MAV_MISSION_UNSUPPORTED
        frames = self.frames.get(item.command)
        if frames is None:
            return mavlink.MAV_MISSION_UNSUPPORTED
        if item.frame not in frames:
            return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
        if item.command == mavlink.MAV_CMD_NAV_WAYPOINT:
            return _check_waypoint(item)
        return mavlink.MAV_MISSION_ACCEPTED


def _check_waypoint(item: MissionItem) -> int:
    # param1 hold time (s) and param2 acceptance radius (m): finite, not negative.
    if not (math.isfinite(item.param1) and item.param1 >= 0.0):
        return mavlink.MAV_MISSION_INVALID_PARAM1
    if not (math.isfinite(item.param2) and item.param2 >= 0.0):
        return mavlink.MAV_MISSION_INVALID_PARAM2
    # param3 pass radius (m): finite. param4 yaw (deg): NaN means "vehicle's choice".
    if not math.isfinite(item.param3):
        return mavlink.MAV_MISSION_INVALID_PARAM3
    if math.isinf(item.param4):
        return mavlink.MAV_MISSION_INVALID_PARAM4
    if item.frame in GLOBAL_FRAMES_INT:
        if not -90 * DEG_E7 <= item.x <= 90 * DEG_E7:
            return mavlink.MAV_MISSION_INVALID_PARAM5_X
        if not -180 * DEG_E7 <= item.y <= 180 * DEG_E7:
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y
    if not math.isfinite(item.z):
        return mavlink.MAV_MISSION_INVALID_PARAM7
    return mavlink.MAV_MISSION_ACCEPTED
