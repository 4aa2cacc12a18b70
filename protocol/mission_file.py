"""The mission file (YAML): loading into typed, validated objects.

The keys are the contract of ``DESIGN.md``. Every user error raises
:class:`MissionFileError` whose message is one line naming the file and the
dotted key, e.g. ``missions/a.yaml: search.taboo_radius_m: must be >= 0, got -5``.

Two views: :func:`load_mission` gives the simulator everything, the
``world:`` truth included; :func:`load_plan` gives the ground station a
:class:`MissionPlan`, which has no world at all (blind search). Both
validate the whole file, so a file is accepted or refused alike by both.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, TypeVar

import yaml

from geometry.frames import GeoOrigin

STRATEGIES = ("paper", "adaptive", "lawnmower", "random")

#: Waypoint acceptance radius and primary-sensor scan radius a vehicle accepts, metres
#: (its ``WP_RADIUS_M`` and ``SCAN_RADIUS_M`` parameter ranges).
ACCEPTANCE_RADIUS_RANGE_M = (10.0, 2000.0)
SCAN_RADIUS_RANGE_M = (1.0, 2000.0)
#: System ids 1..250 are vehicles; the ground station is 255.
MAX_SWARM_SIZE = 250
#: Highest flight altitude above the origin, metres: above any Puma's ceiling (and the
#: linear model is trimmed at 1228.65 m).
MAX_ALTITUDE_M = 6000.0
#: Largest obstacle radius the vehicles' avoidance clears with a margin, metres: swept
#: head on and in random turning encounters (README, "Simulated vehicle"); larger circles
#: are hit (a 250 m one by 11 m head on), so the loader refuses them.
MAX_OBSTACLE_RADIUS_M = 120.0
#: Longest mission, simulated seconds: ``time_boot_ms`` is a uint32 of milliseconds,
#: which overflows after 49.7 days.
MAX_TIME_S = 1_000_000.0
#: How far from the origin a position flown or sent on the wire may lie, metres: the
#: local tangent plane is accurate to centimetres over a few kilometres, not a continent.
MAX_LOCAL_DISTANCE_M = 100_000.0

T = TypeVar("T")


class MissionFileError(ValueError):
    """A mission file that cannot be used; the message names the file and key."""


@dataclass(frozen=True)
class PointNE:
    """A point of the local NED frame, metres north and east of the origin."""

    north_m: float
    east_m: float


@dataclass(frozen=True)
class Area:
    """Rectangular search area in the local frame, (low, high) metres per axis."""

    north_m: tuple[float, float]
    east_m: tuple[float, float]

    @property
    def size_north_m(self) -> float:
        return self.north_m[1] - self.north_m[0]

    @property
    def size_east_m(self) -> float:
        return self.east_m[1] - self.east_m[0]

    @property
    def area_m2(self) -> float:
        return self.size_north_m * self.size_east_m

    def __post_init__(self) -> None:
        if not (self.north_m[0] < self.north_m[1] and self.east_m[0] < self.east_m[1]):
            raise ValueError(f"empty area {self.north_m} x {self.east_m}")

    def contains(self, north_m: float, east_m: float) -> bool:
        """Whether a point lies in the area (edges included)."""
        return (
            self.north_m[0] <= north_m <= self.north_m[1]
            and self.east_m[0] <= east_m <= self.east_m[1]
        )

    def nearest_inside(self, north_m: float, east_m: float, inset_m: float) -> tuple[float, float]:
        """The point of the area shrunk by `inset_m` that is nearest to a given point.

        The inset is capped at half the area's extent so the shrunk area never inverts.
        """
        inset_n = min(inset_m, 0.5 * self.size_north_m)
        inset_e = min(inset_m, 0.5 * self.size_east_m)
        return (
            min(max(north_m, self.north_m[0] + inset_n), self.north_m[1] - inset_n),
            min(max(east_m, self.east_m[0] + inset_e), self.east_m[1] - inset_e),
        )


@dataclass(frozen=True)
class Swarm:
    """The fleet: how many vehicles, where they enter, how far apart (metres)."""

    size: int
    entry: PointNE
    spacing_m: float

    def start_ne(self, system_id: int) -> tuple[float, float]:
        """Where vehicle ``system_id`` (1-based) starts: the entry, then ``spacing_m``
        apart east in id order; (north_m, east_m)."""
        return self.entry.north_m, self.entry.east_m + (system_id - 1) * self.spacing_m


@dataclass(frozen=True)
class SearchSpec:
    """Parameters of the central search (paper defaults)."""

    strategy: str
    bits_per_axis: int
    taboo_radius_m: float
    acceptance_radius_m: float
    pinpointers: int
    time_limit_s: float
    seed: int
    scan_radius_m: float
    target_radius_m: float


@dataclass(frozen=True)
class Target:
    """A true target: a circle on the ground."""

    north_m: float
    east_m: float
    radius_m: float


@dataclass(frozen=True)
class Obstacle:
    """A true obstacle: a circle, static or moving at constant velocity."""

    north_m: float
    east_m: float
    radius_m: float
    velocity_north_mps: float = 0.0
    velocity_east_mps: float = 0.0


@dataclass(frozen=True)
class RandomTargets:
    """Targets drawn uniformly inside the area from the run's seed."""

    count: int
    radius_m: float


@dataclass(frozen=True)
class SensorModel:
    """How the simulated primary sensor errs (absent from a mission: it is exact).

    Parameters
    ----------
    fitness_noise_sd : float
        Standard deviation of the Gaussian noise added to a reading that sees a target
        (the result clipped to [0, 1]).
    detection_probability : float
        Chance that a reading that sees a target reports it (else it reads 0), 0..1.
    false_alarm_rate_per_s : float
        False positives per second per vehicle where no target is in view.
    """

    fitness_noise_sd: float = 0.0
    detection_probability: float = 1.0
    false_alarm_rate_per_s: float = 0.0


@dataclass(frozen=True)
class World:
    """The truth only the simulator reads."""

    targets: tuple[Target, ...]
    obstacles: tuple[Obstacle, ...]
    random_targets: RandomTargets | None = None
    sensor: SensorModel | None = None


@dataclass(frozen=True)
class MissionPlan:
    """What the ground station may know of a mission: everything but the world."""

    source: Path
    name: str
    origin: GeoOrigin
    altitude_m: float
    area: Area
    swarm: Swarm
    search: SearchSpec


@dataclass(frozen=True)
class Mission(MissionPlan):
    """The whole mission, truth included: for the simulator and the launcher."""

    world: World
    waypoints: Mapping[int, tuple[PointNE, ...]]

    def plan(self) -> MissionPlan:
        """The ground station's view: the same mission without its world."""
        return MissionPlan(**{f.name: getattr(self, f.name) for f in fields(MissionPlan)})


def load_mission(path: str | Path) -> Mission:
    """Read and validate a mission file, world included.

    Raises
    ------
    MissionFileError
        On a missing or unreadable file, a YAML syntax error, an unknown key,
        a wrong type or an impossible value; the message names file and key.
    """
    source = Path(path)
    try:
        text = source.read_text()
    except FileNotFoundError:
        raise MissionFileError(f"{source}: no such mission file") from None
    except OSError as exc:
        raise MissionFileError(f"{source}: cannot read: {exc.strerror}") from None
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or "not valid YAML"
        raise MissionFileError(f"{source}: {where}YAML syntax error: {problem}") from None
    return _Reader(source).mission(raw)


def load_plan(path: str | Path) -> MissionPlan:
    """Read and validate a mission file and return only what a GCS may know."""
    return load_mission(path).plan()


class _Reader:
    """Walks the parsed YAML, building typed objects; knows the file for errors."""

    def __init__(self, source: Path) -> None:
        self.source = source

    def fail(self, key: str, problem: str) -> MissionFileError:
        return MissionFileError(f"{self.source}: {key}: {problem}")

    # -- leaves -----------------------------------------------------------------
    def mapping(self, value: Any, key: str, allowed: tuple[str, ...]) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(key or "(top level)", f"must be a mapping, got {_kind(value)}")
        for name in value:
            if name not in allowed:
                where = f"{key}.{name}" if key else str(name)
                raise self.fail(where, f"unknown key (expected one of: {', '.join(allowed)})")
        return value

    def required(self, section: dict[str, Any], name: str, key: str) -> Any:
        if name not in section or section[name] is None:
            raise self.fail(_join(key, name), "missing")
        return section[name]

    def number(
        self,
        value: Any,
        key: str,
        *,
        minimum: float | None = None,
        exclusive: bool = False,
        maximum: float | None = None,
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, f"must be a number, got {_kind(value)}")
        number = float(value)
        if not math.isfinite(number):
            raise self.fail(key, f"must be finite, got {value}")
        if minimum is not None:
            if exclusive and number <= minimum:
                raise self.fail(key, f"must be > {minimum:g}, got {value}")
            if not exclusive and number < minimum:
                raise self.fail(key, f"must be >= {minimum:g}, got {value}")
        if maximum is not None and number > maximum:
            raise self.fail(key, f"must be <= {maximum:g}, got {value}")
        return number

    def integer(self, value: Any, key: str, *, minimum: int, maximum: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"must be an integer, got {_kind(value)}")
        if value < minimum or (maximum is not None and value > maximum):
            bound = f"between {minimum} and {maximum}" if maximum is not None else f">= {minimum}"
            raise self.fail(key, f"must be {bound}, got {value}")
        return value

    def optional(
        self,
        section: dict[str, Any],
        name: str,
        key: str,
        read: Callable[[Any, str], T],
        default: T,
    ) -> T:
        if section.get(name) is None:
            return default
        return read(section[name], _join(key, name))

    def span(self, value: Any, key: str) -> tuple[float, float]:
        if not isinstance(value, list) or len(value) != 2:
            raise self.fail(key, f"must be a list [low, high], got {_kind(value)}")
        low = self.number(value[0], f"{key}[0]")
        high = self.number(value[1], f"{key}[1]")
        if high <= low:
            raise self.fail(key, f"empty: high ({high:g}) must exceed low ({low:g})")
        return low, high

    def point(self, value: Any, key: str) -> PointNE:
        section = self.mapping(value, key, ("north_m", "east_m"))
        return PointNE(
            north_m=self.number(self.required(section, "north_m", key), f"{key}.north_m"),
            east_m=self.number(self.required(section, "east_m", key), f"{key}.east_m"),
        )

    def items(self, value: Any, key: str) -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(key, f"must be a list, got {_kind(value)}")
        return value

    # -- sections ---------------------------------------------------------------
    def mission(self, raw: Any) -> Mission:
        top = self.mapping(
            {} if raw is None else raw,
            "",
            ("name", "origin", "altitude_m", "area", "swarm", "search", "world", "waypoints"),
        )
        name = self.required(top, "name", "")
        if not isinstance(name, str) or not name.strip():
            raise self.fail("name", f"must be a non-empty string, got {_kind(name)}")
        swarm = self.swarm(self.required(top, "swarm", ""))
        area = self.area(self.required(top, "area", ""))
        origin = self.origin(self.required(top, "origin", ""))
        waypoints = self.waypoints(top.get("waypoints") or {}, swarm)
        self.on_the_globe(origin, area, swarm, waypoints)
        return Mission(
            source=self.source,
            name=name,
            origin=origin,
            altitude_m=self.optional(
                top,
                "altitude_m",
                "",
                lambda v, k: self.number(v, k, minimum=0.0, exclusive=True, maximum=MAX_ALTITUDE_M),
                1228.65,
            ),
            area=area,
            swarm=swarm,
            search=self.search(top.get("search") or {}, swarm),
            world=self.world(top.get("world") or {}),
            waypoints=waypoints,
        )

    def on_the_globe(
        self,
        origin: GeoOrigin,
        area: Area,
        swarm: Swarm,
        waypoints: Mapping[int, tuple[PointNE, ...]],
    ) -> None:
        """Every position the vehicles fly or report must be a latitude and longitude."""
        points = [
            ("area", area.north_m[0], area.east_m[0]),
            ("area", area.north_m[1], area.east_m[1]),
            ("area", area.north_m[0], area.east_m[1]),
            ("area", area.north_m[1], area.east_m[0]),
            ("swarm.entry", swarm.entry.north_m, swarm.entry.east_m),
            ("swarm.spacing_m", *swarm.start_ne(swarm.size)),
        ]
        for sysid, route in waypoints.items():
            points += [
                (f"waypoints.{sysid}[{i}]", p.north_m, p.east_m) for i, p in enumerate(route)
            ]
        for key, north_m, east_m in points:
            distance_m = math.hypot(north_m, east_m)
            if distance_m > MAX_LOCAL_DISTANCE_M:
                raise self.fail(
                    key,
                    f"({north_m:g}, {east_m:g}) m is {distance_m / 1000:.0f} km from the "
                    f"origin, more than {MAX_LOCAL_DISTANCE_M / 1000:g} km (the local frame)",
                )
            lat, lon = origin.to_geodetic(north_m, east_m)
            if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
                raise self.fail(
                    key,
                    f"({north_m:g}, {east_m:g}) m lies at latitude {lat:.4f}, longitude "
                    f"{lon:.4f}, off the globe (the local frame does not wrap past the "
                    "poles or +-180 deg)",
                )

    def origin(self, value: Any) -> GeoOrigin:
        section = self.mapping(value, "origin", ("lat", "lon"))
        return GeoOrigin(
            lat_deg=self.number(
                self.required(section, "lat", "origin"), "origin.lat", minimum=-90, maximum=90
            ),
            lon_deg=self.number(
                self.required(section, "lon", "origin"), "origin.lon", minimum=-180, maximum=180
            ),
        )

    def area(self, value: Any) -> Area:
        section = self.mapping(value, "area", ("north_m", "east_m"))
        return Area(
            north_m=self.span(self.required(section, "north_m", "area"), "area.north_m"),
            east_m=self.span(self.required(section, "east_m", "area"), "area.east_m"),
        )

    def swarm(self, value: Any) -> Swarm:
        section = self.mapping(value, "swarm", ("size", "entry", "spacing_m"))
        return Swarm(
            size=self.integer(
                self.required(section, "size", "swarm"),
                "swarm.size",
                minimum=1,
                maximum=MAX_SWARM_SIZE,
            ),
            entry=self.point(self.required(section, "entry", "swarm"), "swarm.entry"),
            spacing_m=self.optional(
                section,
                "spacing_m",
                "swarm",
                lambda v, k: self.number(v, k, minimum=0.0, exclusive=True),
                150.0,
            ),
        )

    def search(self, value: Any, swarm: Swarm) -> SearchSpec:
        key = "search"
        section = self.mapping(
            value,
            key,
            tuple(f.name for f in fields(SearchSpec)),
        )
        strategy = section.get("strategy", "paper")
        if strategy not in STRATEGIES:
            raise self.fail(
                "search.strategy", f"must be one of {', '.join(STRATEGIES)}, got {strategy!r}"
            )

        def positive(v: Any, k: str) -> float:
            return self.number(v, k, minimum=0.0, exclusive=True)

        def non_negative(v: Any, k: str) -> float:
            return self.number(v, k, minimum=0.0)

        def within(limits: tuple[float, float]) -> Callable[[Any, str], float]:
            return lambda v, k: self.number(v, k, minimum=limits[0], maximum=limits[1])

        # One vehicle keeps searching while the others pinpoint (paper section 3), unless
        # it is the only one: the search never puts more on a target.
        most_pinpointers = max(1, swarm.size - 1)

        return SearchSpec(
            strategy=strategy,
            bits_per_axis=self.optional(
                section,
                "bits_per_axis",
                key,
                lambda v, k: self.integer(v, k, minimum=1, maximum=8),
                4,
            ),
            taboo_radius_m=self.optional(section, "taboo_radius_m", key, non_negative, 200.0),
            acceptance_radius_m=self.optional(
                section, "acceptance_radius_m", key, within(ACCEPTANCE_RADIUS_RANGE_M), 200.0
            ),
            pinpointers=self.optional(
                section,
                "pinpointers",
                key,
                lambda v, k: self.integer(v, k, minimum=1, maximum=most_pinpointers),
                min(3, most_pinpointers),
            ),
            time_limit_s=self.optional(
                section,
                "time_limit_s",
                key,
                lambda v, k: self.number(v, k, minimum=0.0, exclusive=True, maximum=MAX_TIME_S),
                3600.0,
            ),
            seed=self.optional(section, "seed", key, lambda v, k: self.integer(v, k, minimum=0), 1),
            scan_radius_m=self.optional(
                section, "scan_radius_m", key, within(SCAN_RADIUS_RANGE_M), 250.0
            ),
            target_radius_m=self.optional(section, "target_radius_m", key, positive, 250.0),
        )

    def world(self, value: Any) -> World:
        section = self.mapping(value, "world", ("targets", "obstacles", "random_targets", "sensor"))
        targets = tuple(
            self.target(item, f"world.targets[{i}]")
            for i, item in enumerate(self.items(section.get("targets") or [], "world.targets"))
        )
        obstacles = tuple(
            self.obstacle(item, f"world.obstacles[{i}]")
            for i, item in enumerate(self.items(section.get("obstacles") or [], "world.obstacles"))
        )
        random_targets = None
        if section.get("random_targets") is not None:
            key = "world.random_targets"
            rt = self.mapping(section["random_targets"], key, ("count", "radius_m"))
            random_targets = RandomTargets(
                count=self.integer(self.required(rt, "count", key), f"{key}.count", minimum=1),
                radius_m=self.optional(
                    rt,
                    "radius_m",
                    key,
                    lambda v, k: self.number(v, k, minimum=0, exclusive=True),
                    250.0,
                ),
            )
        sensor = None
        if section.get("sensor") is not None:
            sensor = self.sensor(section["sensor"], "world.sensor")
        return World(
            targets=targets, obstacles=obstacles, random_targets=random_targets, sensor=sensor
        )

    def sensor(self, value: Any, key: str) -> SensorModel:
        section = self.mapping(
            value, key, ("fitness_noise_sd", "detection_probability", "false_alarm_rate_per_s")
        )
        return SensorModel(
            fitness_noise_sd=self.optional(
                section, "fitness_noise_sd", key, lambda v, k: self.number(v, k, minimum=0), 0.0
            ),
            detection_probability=self.optional(
                section,
                "detection_probability",
                key,
                lambda v, k: self.number(v, k, minimum=0, maximum=1),
                1.0,
            ),
            false_alarm_rate_per_s=self.optional(
                section,
                "false_alarm_rate_per_s",
                key,
                lambda v, k: self.number(v, k, minimum=0),
                0.0,
            ),
        )

    def target(self, value: Any, key: str) -> Target:
        section = self.mapping(value, key, ("north_m", "east_m", "radius_m"))
        return Target(
            north_m=self.number(self.required(section, "north_m", key), f"{key}.north_m"),
            east_m=self.number(self.required(section, "east_m", key), f"{key}.east_m"),
            radius_m=self.number(
                self.required(section, "radius_m", key),
                f"{key}.radius_m",
                minimum=0,
                exclusive=True,
            ),
        )

    def obstacle(self, value: Any, key: str) -> Obstacle:
        section = self.mapping(value, key, ("north_m", "east_m", "radius_m", "velocity_mps"))
        vn = ve = 0.0
        if section.get("velocity_mps") is not None:
            vkey = f"{key}.velocity_mps"
            velocity = self.mapping(section["velocity_mps"], vkey, ("north", "east"))
            vn = self.optional(velocity, "north", vkey, self.number, 0.0)
            ve = self.optional(velocity, "east", vkey, self.number, 0.0)
        radius_m = self.number(
            self.required(section, "radius_m", key), f"{key}.radius_m", minimum=0, exclusive=True
        )
        if radius_m > MAX_OBSTACLE_RADIUS_M:
            raise self.fail(
                f"{key}.radius_m",
                f"must be <= {MAX_OBSTACLE_RADIUS_M:g} m, the largest obstacle the vehicles' "
                f"avoidance clears, got {radius_m:g}",
            )
        return Obstacle(
            north_m=self.number(self.required(section, "north_m", key), f"{key}.north_m"),
            east_m=self.number(self.required(section, "east_m", key), f"{key}.east_m"),
            radius_m=radius_m,
            velocity_north_mps=vn,
            velocity_east_mps=ve,
        )

    def waypoints(self, value: Any, swarm: Swarm) -> dict[int, tuple[PointNE, ...]]:
        if not isinstance(value, dict):
            raise self.fail(
                "waypoints", f"must be a mapping of vehicle id to a list, got {_kind(value)}"
            )
        routes: dict[int, tuple[PointNE, ...]] = {}
        for sysid, route in value.items():
            key = f"waypoints.{sysid}"
            vehicle = self.integer(sysid, key, minimum=1, maximum=swarm.size)
            routes[vehicle] = tuple(
                self.point(item, f"{key}[{i}]") for i, item in enumerate(self.items(route, key))
            )
        return routes


def _join(key: str, name: str) -> str:
    return f"{key}.{name}" if key else name


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, bool):
        return f"a boolean ({value})"
    if isinstance(value, str):
        return f"a string ({value!r})"
    return f"{type(value).__name__} ({value!r})"
