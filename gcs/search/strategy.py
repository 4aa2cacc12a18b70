"""The swarm search the ground station drives: one interface, four search patterns.

:class:`SwarmSearch` holds what every strategy shares: migration into the area, the
searched-area bookkeeping, target detection and pinpointing, role allocation and each
vehicle's plan. The search pattern (the paper's taboo evolutionary search, or a
baseline) only says where a searching vehicle goes next, so strategies differ in their
search alone.

Plans. Each vehicle has a queue of waypoints, head first. The head is consumed as soon
as a reading is taken within its acceptance radius, so the strategy tracks progress
from the readings alone; :meth:`SwarmSearch.next_waypoints` returns the current queue
topped up to the requested length and may be called at any time (it only generates
what is missing). :meth:`SwarmSearch.replan_needed` names the vehicles whose queue was
replaced (role change, stale pinpoint passes) and must be uploaded again.

Confirmation. The sensor may err (miss a reading, read a false alarm), so a detection
starts unconfirmed and the swarm converges only once it is confirmed: one robust fit
explains ``config.confirmation.positive_readings`` of its positive readings
(:mod:`gcs.search.pinpoint`). A true target seen along a pass is confirmed by the
readings that follow within a second or two. One that is not, once no positive
reading has come for ``confirmation.wait_s``, is rejected at once if the zero readings
around its positive ones rule a target out (:meth:`TargetTrack.contradicted`: a false
alarm of fitness 0.5 between two zeros 8 m away), else it gets a second look: the
nearest searching vehicle (role ``confirm t<id>``) flies straight over its best reading
and on for the detection range. A look that brings no positive reading on it, or the
last look, rejects it: it claims no more readings, is no target, and its vehicle
returns to the search; the readings taken there still count as searched ground.

A detection whose estimate comes to lie within one target radius of a target already
pinpointed, its uncertainty included, is that target found again (a noisy reading far
from it started the detection, whose fit then drew the readings of the pinpointed
target): it is merged, dropped as a rejected one is. Two targets that close overlap over
most of their area, and the fitness, the best overlap, cannot tell them apart. Before,
such a twin held the pinpointers for minutes and was reported as a second target.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from gcs.search.adaptive import AdaptiveSearch
from gcs.search.baselines import LawnmowerSearch, RandomSearch
from gcs.search.chromosome import ChromosomeGrid
from gcs.search.config import SearchConfig
from gcs.search.conflicts import ConflictProbe, Track
from gcs.search.coverage import Coverage, TabooList
from gcs.search.entry import migration_point
from gcs.search.estimator import max_fitness_slope_per_m
from gcs.search.paper import TabooEvolutionarySearch
from gcs.search.pattern import IntentSource, PositionObserver, SearchPattern
from gcs.search.pinpoint import TargetTrack, adaptive_mutation, crossing_pass
from gcs.search.records import (
    AreaExhausted,
    Detection,
    DetectionConfirmed,
    DetectionMerged,
    DetectionRejected,
    EnteredArea,
    Pinpointed,
    PlanExtended,
    RoleChange,
    SearchEvent,
    TargetEstimate,
    TargetQueued,
    Waypoint,
)
from gcs.search.roles import HandoverDelay, choose_team, team_size

SEARCH = "search"
MIGRATE = "migrate"
#: Role of a vehicle taking a second look at an unconfirmed detection (``confirm t<id>``).
CONFIRM = "confirm"
LOST = "lost"
# Why of a point sent to ground no reading has seen once the pattern has nothing left.
SWEEP = "sweep"
#: What a detour point around a predicted conflict is for (:mod:`gcs.search.conflicts`).
DETOUR = "detour"

# Zero readings this recent seed a new target's constraints: about 100 s of a
# four-vehicle fleet at 5 Hz, enough to hold the detecting vehicle's approach.
_RECENT_READINGS = 2000


@dataclass
class _Look:
    """A second look at an unconfirmed detection, flown by one vehicle."""

    track: TargetTrack
    positives_at_start: int
    issued: bool = False


class SearchStrategy(Protocol):
    """What the ground station's loop calls; all times are simulated seconds."""

    def observe_reading(
        self, vehicle_id: int, now_s: float, north_m: float, east_m: float, fitness: float
    ) -> None:
        """A primary-sensor reading taken at a position."""
        ...

    def waypoint_reached(self, vehicle_id: int, waypoint: Waypoint, now_s: float) -> None:
        """The vehicle reports it reached one of the waypoints it was given."""
        ...

    def waypoint_unreachable(self, vehicle_id: int, waypoint: Waypoint, now_s: float) -> None:
        """The ground station gave up on a waypoint the vehicle made no progress to."""
        ...

    def vehicle_lost(self, vehicle_id: int, now_s: float) -> None:
        """A vehicle fell silent; its role is taken over unless it is heard again soon."""
        ...

    def vehicle_found(self, vehicle_id: int, now_s: float) -> None:
        """A lost vehicle is heard again."""
        ...

    def next_waypoints(self, vehicle_id: int, now_s: float, count: int) -> list[Waypoint]:
        """The vehicle's next `count` waypoints, head first (fewer if nothing is left)."""
        ...

    def replan_needed(self) -> set[int]:
        """Vehicles whose plan was replaced since the last call (the set is cleared)."""
        ...

    def plan(self, vehicle_id: int) -> list[Waypoint]:
        """The vehicle's waypoints as planned now, head first (nothing generated)."""
        ...

    def targets(self) -> list[TargetEstimate]:
        """Every target known, in order of detection."""
        ...

    def roles(self) -> dict[int, str]:
        """Each vehicle's role: migrate, search, pinpoint t<id> or lost."""
        ...

    def mode(self) -> str:
        """migration, search, pinpoint or complete."""
        ...

    def coverage_fraction(self) -> float:
        """Fraction of the area scanned so far, 0..1."""
        ...

    def done(self) -> bool:
        """Every known target pinpointed and the area fully searched (its ground covered)."""
        ...

    def take_events(self) -> list[SearchEvent]:
        """Decision events since the last call, oldest first (the list is cleared)."""
        ...


class SwarmSearch:
    """The shared core of every strategy (see the module docstring).

    Parameters
    ----------
    config : SearchConfig
        The mission's search parameters.
    grid : ChromosomeGrid
        The chromosome grid over the area.
    coverage : Coverage
        Searched-area bookkeeping, shared with the pattern.
    pattern : SearchPattern
        Where searching vehicles go.
    rng : numpy.random.Generator
        Seeded generator for the adaptive algorithm's mutations.
    migration : bool
        Whether a searcher outside the area is first sent to a migration point (fanned
        toward the area's centre). False where the pattern's first points lead into the
        area themselves (the lawnmower's lane starts): a migration point would take the
        vehicle in and then back out to its lane.
    observers : sequence of PositionObserver
        Told every reading's position (a pattern that keeps its own searched ground).
    intents : IntentSource, optional
        Where a vehicle flying the pattern's points is going: the conflict probe projects
        it along that path instead of straight on.
    passes_at_once : bool
        Pinpointers fly crossing passes over the estimate from the detection on, instead
        of the paper's adaptive mutation until the fit is finer than the grid.
    """

    def __init__(
        self,
        config: SearchConfig,
        grid: ChromosomeGrid,
        coverage: Coverage,
        pattern: SearchPattern,
        rng: np.random.Generator,
        migration: bool = True,
        observers: Sequence[PositionObserver] = (),
        passes_at_once: bool = False,
        intents: IntentSource | None = None,
    ) -> None:
        self._config = config
        self._migration = migration
        self._grid = grid
        self._coverage = coverage
        self._pattern = pattern
        self._rng = rng
        self._observers = tuple(observers)
        self._intents = intents
        self._passes_at_once = passes_at_once
        self._alive = set(config.vehicle_ids)
        self._role = dict.fromkeys(config.vehicle_ids, SEARCH)
        self._entered: set[int] = set()
        self._migration_issued: set[int] = set()
        self._position: dict[int, tuple[float, float]] = {}
        self._plans: dict[int, deque[Waypoint]] = {v: deque() for v in config.vehicle_ids}
        self._pass_basis: dict[int, tuple[float, float]] = {}
        self._replan: set[int] = set()
        self._tracks: list[TargetTrack] = []
        self._active: TargetTrack | None = None
        self._todo: deque[TargetTrack] = deque()
        self._team: tuple[int, ...] = ()
        self._recent: deque[tuple[float, float, float]] = deque(maxlen=_RECENT_READINGS)
        self._events: list[SearchEvent] = []
        self._exhaustion_reported = False
        self._handover = HandoverDelay(config.role_handover_s)
        self._probe = ConflictProbe(dict(config.layers_m), config.climb_rate_mps)
        self._probed_s = -math.inf
        # Per vehicle on a detour, the vehicles its detour turns it away from.
        self._avoided: dict[int, set[int]] = {}
        self._last_reading: dict[int, tuple[float, float, float]] = {}
        self._looks: dict[int, _Look] = {}
        self._looks_flown: dict[int, int] = {}
        self._max_step_f_per_m = max_fitness_slope_per_m(
            config.scan_radius_m, config.target_radius_m
        )

    # --- inputs -------------------------------------------------------------------

    def observe_reading(
        self, vehicle_id: int, now_s: float, north_m: float, east_m: float, fitness: float
    ) -> None:
        """Record a reading: coverage, plan progress, migration, detection, estimates."""
        self._hand_over_silent(now_s)
        self._position[vehicle_id] = (north_m, east_m)
        self._coverage.mark_scan(north_m, east_m)
        for observer in self._observers:
            observer.observe(vehicle_id, now_s, north_m, east_m)
        if self._coverage.complete():
            self._note_exhaustion(now_s)
        plan = self._plans.setdefault(vehicle_id, deque())
        while plan and math.hypot(plan[0].north_m - north_m, plan[0].east_m - east_m) <= (
            plan[0].acceptance_radius_m
        ):
            self._consume_head(vehicle_id, now_s)
        if self._config.area.contains(north_m, east_m):
            self._enter(vehicle_id, now_s)
        previous = self._last_reading.get(vehicle_id)
        self._last_reading[vehicle_id] = (north_m, east_m, fitness)
        if fitness > self._config.detection_fitness:
            supported = previous is None or abs(fitness - previous[2]) <= (
                self._max_step_f_per_m * math.hypot(north_m - previous[0], east_m - previous[1])
                + self._config.outlier_fitness
            )
            self._observe_positive(vehicle_id, now_s, north_m, east_m, fitness, supported)
        else:
            for track in self._tracks:
                if (
                    track.pinpointed_s is None
                    and not track.rejected
                    and track.claims(north_m, east_m)
                ):
                    track.add_reading(now_s, vehicle_id, north_m, east_m, fitness)
                    self._refit(track, now_s)
        self._schedule_looks(now_s)
        self._recent.append((north_m, east_m, fitness))
        self._probe.report(vehicle_id, now_s, north_m, east_m)
        if now_s - self._probed_s >= 1.0:
            self._probed_s = now_s
            self._resolve_conflicts()

    def waypoint_reached(self, vehicle_id: int, waypoint: Waypoint, now_s: float) -> None:
        """Consume a waypoint the vehicle reports reached, and any planned before it.

        Readings usually consume it first (see the module docstring); then this is a
        no-op, as it is for a waypoint of a plan since replaced.
        """
        if waypoint not in self._plans.get(vehicle_id, ()):
            return
        while self._consume_head(vehicle_id, now_s) != waypoint:
            pass

    def waypoint_unreachable(self, vehicle_id: int, waypoint: Waypoint, now_s: float) -> None:
        """Drop a waypoint the vehicle could not get to (and any planned before it).

        A search or sweep point's ground counts as out of reach: the cells within the scan
        radius of it are given up and its grid points tabooed, so the search plans
        elsewhere and can still end. No more than that: a point can be missed for reasons
        other than an obstacle (inside the vehicle's turning circle), and ground farther
        out that is out of reach too is given up by the next points sent there.
        """
        plan = self._plans.get(vehicle_id, deque())
        if waypoint not in plan:
            return
        while plan.popleft() != waypoint:
            pass
        if waypoint.why in (SEARCH, SWEEP):
            self._coverage.mark_unreachable(
                waypoint.north_m, waypoint.east_m, self._coverage.scan_radius_m
            )
            # Sweep points planned into the ground just given up are moot.
            for v in self._alive:
                plan_v = self._plans[v]
                if any(
                    w.why == SWEEP and self._coverage.settled_at(w.north_m, w.east_m)
                    for w in plan_v
                ):
                    self._clear_plan(v)
                    self._replan.add(v)
            if self._coverage.complete():
                self._note_exhaustion(now_s)
        self._replan.add(vehicle_id)

    def vehicle_lost(self, vehicle_id: int, now_s: float) -> None:
        """A vehicle fell silent: once silent for ``config.role_handover_s`` it is dropped,
        its unflown search points go back and its role is taken over."""
        if vehicle_id in self._alive:
            self._handover.silent(vehicle_id, now_s)
            self._hand_over_silent(now_s)

    def _hand_over_silent(self, now_s: float) -> None:
        for vehicle_id in self._handover.due(now_s):
            self._alive.discard(vehicle_id)
            self._probe.forget(vehicle_id)
            self._set_role(vehicle_id, LOST, now_s, "vehicle lost")
            self._replan.discard(vehicle_id)
            self._assign(now_s, f"vehicle {vehicle_id} lost")

    def vehicle_found(self, vehicle_id: int, now_s: float) -> None:
        """Bring a vehicle back: within the hand-over delay nothing moved; after it, it
        searches and the roles are rebalanced."""
        if self._handover.heard(vehicle_id) or vehicle_id in self._alive:
            return
        self._alive.add(vehicle_id)
        self._plans.setdefault(vehicle_id, deque())
        self._set_role(vehicle_id, SEARCH, now_s, "vehicle found")
        self._assign(now_s, f"vehicle {vehicle_id} found")

    # --- outputs ------------------------------------------------------------------

    def next_waypoints(self, vehicle_id: int, now_s: float, count: int) -> list[Waypoint]:
        """The vehicle's plan topped up to `count` waypoints (empty for a lost vehicle).

        A call that changed the search says so with a :class:`PlanExtended` event.
        """
        told = len(self._events)
        self._hand_over_silent(now_s)
        if vehicle_id not in self._alive:
            if len(self._events) > told:
                self._events.append(PlanExtended(now_s, vehicle_id, count, ()))
            return []
        plan = self._plans[vehicle_id]
        generated: list[Waypoint] = []
        while len(plan) < count:
            more = self._generate(vehicle_id, now_s)
            if not more:
                break
            plan.extend(more)
            generated += more
        if generated or len(self._events) > told:
            self._events.append(PlanExtended(now_s, vehicle_id, count, tuple(generated)))
        return list(plan)[:count]

    def plan(self, vehicle_id: int) -> list[Waypoint]:
        """The vehicle's waypoints as planned now, head first (nothing generated)."""
        return list(self._plans.get(vehicle_id, ()))

    def replan_needed(self) -> set[int]:
        """Vehicles whose plan was replaced since the last call; clears the set."""
        stale = self._replan & self._alive
        self._replan = set()
        return stale

    def targets(self) -> list[TargetEstimate]:
        """Every target known, in order of detection (rejected false alarms left out)."""
        return [track.estimate() for track in self._tracks if not track.rejected]

    def roles(self) -> dict[int, str]:
        """Each vehicle's role; a searcher not yet in the area shows as ``migrate``."""
        return {
            v: MIGRATE if role == SEARCH and v not in self._entered else role
            for v, role in sorted(self._role.items())
        }

    def mode(self) -> str:
        """``complete``, else ``pinpoint`` while a target is in hand, else ``migration``
        while a vehicle has yet to reach the area, else ``search``."""
        if self.done():
            return "complete"
        if self._active is not None:
            return "pinpoint"
        if any(v not in self._entered for v in self._alive):
            return "migration"
        return SEARCH

    def coverage_fraction(self) -> float:
        """Fraction of the area within the scan radius of some reading, 0..1."""
        return self._coverage.fraction()

    def done(self) -> bool:
        """Every known target pinpointed and the area fully searched (its ground covered)."""
        return (
            self._active is None
            and not self._todo
            and all(track.pinpointed_s is not None or track.rejected for track in self._tracks)
            and self._area_searched()
        )

    def take_events(self) -> list[SearchEvent]:
        """Decision events since the last call, oldest first; clears the list."""
        events, self._events = self._events, []
        return events

    # --- detection and pinpointing --------------------------------------------------

    def _observe_positive(
        self,
        vehicle_id: int,
        now_s: float,
        north_m: float,
        east_m: float,
        fitness: float,
        supported: bool,
    ) -> None:
        # A positive reading belongs to the nearest target that claims it; one that no
        # target claims is a new, unconfirmed target.
        near = [t for t in self._tracks if not t.rejected and t.claims(north_m, east_m)]
        if near:
            track = min(near, key=lambda t: t.distance_m(north_m, east_m))
            update = track.add_reading(now_s, vehicle_id, north_m, east_m, fitness, supported)
            if update is not None:
                self._events.append(update)
            self._refit(track, now_s)
            return
        track = TargetTrack(
            len(self._tracks) + 1,
            now_s,
            north_m,
            east_m,
            fitness,
            self._grid,
            self._config,
            supported,
        )
        # The zero readings just before the detection (the detecting vehicle's approach
        # among them) say where the target is not.
        for n, e, f in self._recent:
            if f <= self._config.detection_fitness and track.claims(n, e):
                track.add_reading(now_s, vehicle_id, n, e, f)
        self._tracks.append(track)
        self._events.append(Detection(now_s, track.target_id, vehicle_id, north_m, east_m, fitness))

    def _confirm(self, track: TargetTrack, now_s: float) -> None:
        """A detection just confirmed: the swarm converges on it, or it joins the to-do list."""
        self._events.append(DetectionConfirmed(now_s, track.target_id, track.n_positive))
        for v, look in list(self._looks.items()):
            if look.track is track:
                del self._looks[v]
        reason = f"t{track.target_id} confirmed"
        if self._active is None:
            self._active = track
        else:
            self._todo.append(track)
            self._events.append(
                TargetQueued(now_s, track.target_id, tuple(t.target_id for t in self._todo))
            )
        self._assign(now_s, reason)

    def _refit(self, track: TargetTrack, now_s: float) -> None:
        was_confirmed = track.confirmed
        update = track.refit(now_s)
        if track.confirmed and not was_confirmed:
            self._confirm(track, now_s)
        if update is None:
            return
        self._events.append(update)
        if self._merge_twin(track, now_s):
            return
        if track.meets_pinpoint_criterion():
            track.pinpointed_s = now_s
            north_m, east_m = track.centre()
            self._events.append(
                Pinpointed(
                    now_s, track.target_id, north_m, east_m, track.sigma_m(), track.n_positive
                )
            )
            self._retire(track, now_s, f"t{track.target_id} pinpointed")
            self._note_exhaustion(now_s)
        elif track is self._active and (self._passes_at_once or track.good_for_passes()):
            self._drop_stale_passes(track)

    def _merge_twin(self, track: TargetTrack, now_s: float) -> bool:
        """Drop `track` if its estimate lies on a target already pinpointed (see the module
        docstring); whether it was."""
        centre, sigma_m = track.centre(), track.sigma_m()
        for other in self._tracks:
            if other is track or other.pinpointed_s is None:
                continue
            distance_m = math.dist(centre, other.centre())
            if distance_m + sigma_m <= self._config.target_radius_m:
                track.rejected = True
                self._events.append(
                    DetectionMerged(now_s, track.target_id, other.target_id, distance_m, sigma_m)
                )
                for v in [v for v, look in self._looks.items() if look.track is track]:
                    self._set_role(v, SEARCH, now_s, f"t{track.target_id} merged")
                self._retire(track, now_s, f"t{track.target_id} merged")
                return True
        return False

    def _retire(self, track: TargetTrack, now_s: float, reason: str) -> None:
        # A target no pinpointer needs any more (pinpointed, merged): off the to-do list,
        # and, were it the one flown to, its team goes to the next or back to the search.
        if track in self._todo:
            self._todo.remove(track)
        if track is self._active:
            self._active = None
            self._assign(now_s, reason)

    def _drop_stale_passes(self, track: TargetTrack) -> None:
        # Pinpoint points planned before the estimate was good, or from an estimate that
        # has since moved by more than half an acceptance radius, no longer cross the
        # centre: replan them.
        centre = track.centre()
        for v in self._team:
            plan = self._plans[v]
            if not plan:
                continue
            basis = self._pass_basis.get(v)
            if basis is None or math.dist(basis, centre) > 0.5 * self._config.acceptance_radius_m:
                self._clear_plan(v)
                self._replan.add(v)

    # --- second looks -------------------------------------------------------------------

    def _schedule_looks(self, now_s: float) -> None:
        # An unconfirmed detection nothing has read positive on for the wait gets the
        # nearest searching vehicle in the area (none free: it waits).
        wait_s = self._config.confirmation.wait_s
        for track in self._tracks:
            if (
                track.confirmed
                or track.rejected
                or now_s - track.last_positive_s < wait_s
                or any(look.track is track for look in self._looks.values())
            ):
                continue
            free = [
                v
                for v in sorted(self._alive)
                if self._role[v] == SEARCH and v in self._entered and v in self._position
            ]
            if track.contradicted(self._max_step_f_per_m):
                self._reject(track, now_s)
                continue
            if not free:
                continue
            where = (track.best.north_m, track.best.east_m)
            v = min(free, key=lambda u: math.dist(self._position[u], where))
            self._looks[v] = _Look(track, track.n_positive)
            self._set_role(
                v, f"{CONFIRM} t{track.target_id}", now_s, f"t{track.target_id} unconfirmed"
            )

    def _look_points(self, vehicle_id: int, start: tuple[float, float]) -> list[Waypoint]:
        # Straight from where the vehicle is over the best reading, and on for the
        # detection range: a pass the vehicle can fly whatever its heading, which reads
        # the target wherever it can be.
        look = self._looks[vehicle_id]
        look.issued = True
        best = look.track.best
        here = self._position.get(vehicle_id, start)
        heading_rad = math.atan2(best.east_m - here[1], best.north_m - here[0])
        range_m = self._config.detection_range_m
        why = f"{CONFIRM} t{look.track.target_id}"
        acceptance_m = self._config.acceptance_radius_m
        return [
            Waypoint(best.north_m, best.east_m, acceptance_m, why),
            Waypoint(
                best.north_m + range_m * math.cos(heading_rad),
                best.east_m + range_m * math.sin(heading_rad),
                acceptance_m,
                why,
            ),
        ]

    def _end_look(self, vehicle_id: int, now_s: float) -> None:
        """The look is flown: reject the detection if it brought nothing or was the last."""
        look = self._looks.pop(vehicle_id)
        track = look.track
        flown = self._looks_flown.get(track.target_id, 0) + 1
        self._looks_flown[track.target_id] = flown
        if (
            track.n_positive == look.positives_at_start
            or flown >= self._config.confirmation.max_looks
        ):
            self._reject(track, now_s)
        self._set_role(vehicle_id, SEARCH, now_s, f"t{track.target_id} look flown")

    def _reject(self, track: TargetTrack, now_s: float) -> None:
        track.rejected = True
        flown = self._looks_flown.get(track.target_id, 0)
        self._events.append(DetectionRejected(now_s, track.target_id, track.n_positive, flown))

    # --- roles ------------------------------------------------------------------------

    def _assign(self, now_s: float, reason: str) -> None:
        if self._active is None and self._todo:
            self._active = self._todo.popleft()
        alive = sorted(self._alive)
        # A vehicle on a second look keeps it.
        pool = [v for v in alive if v not in self._looks]
        if self._active is None:
            self._team = ()
        else:
            size = min(
                team_size(len(alive), self._config.pinpointers, not self._area_searched()),
                len(pool),
            )
            self._team = choose_team(self._team, pool, self._position, self._active.centre(), size)
        for v in pool:
            role = self._active.role if self._active is not None and v in self._team else SEARCH
            self._set_role(v, role, now_s, reason)

    def _set_role(self, vehicle_id: int, role: str, now_s: float, reason: str) -> None:
        old = self._role[vehicle_id]
        if old == role:
            return
        if old.startswith(CONFIRM):
            # Taken off its look (lost, say): the detection will get another vehicle.
            self._looks.pop(vehicle_id, None)
        self._role[vehicle_id] = role
        self._clear_plan(vehicle_id)
        self._replan.add(vehicle_id)
        self._events.append(RoleChange(now_s, vehicle_id, old, role, reason))

    def _clear_plan(self, vehicle_id: int) -> None:
        plan = self._plans[vehicle_id]
        self._pattern.release(
            vehicle_id,
            [(w.north_m, w.east_m) for w in plan if w.why == SEARCH],
            self._position.get(vehicle_id),
        )
        if any(w.why == MIGRATE for w in plan):
            self._migration_issued.discard(vehicle_id)
        plan.clear()
        self._pass_basis.pop(vehicle_id, None)

    def _consume_head(self, vehicle_id: int, now_s: float) -> Waypoint:
        head = self._plans[vehicle_id].popleft()
        if head.why == MIGRATE:
            self._enter(vehicle_id, now_s)
        elif head.why == SEARCH:
            self._note_exhaustion(now_s)
        return head

    def _note_exhaustion(self, now_s: float) -> None:
        # Reported once, when the area becomes searched: as the pattern runs dry, as the
        # last search point is flown, or as the pinpointing that held the plans ends
        # (whichever comes first; the search may be done before any plan is asked for).
        if not self._exhaustion_reported and self._area_searched():
            self._exhaustion_reported = True
            self._events.append(AreaExhausted(now_s, self._coverage.fraction()))

    def _enter(self, vehicle_id: int, now_s: float) -> None:
        if vehicle_id in self._entered:
            return
        self._entered.add(vehicle_id)
        self._events.append(EnteredArea(now_s, vehicle_id))
        # A migration point not yet reached has done its job once the vehicle is in
        # the area: flying on to it would only loop back toward the area's edge.
        plan = self._plans[vehicle_id]
        if any(w.why == MIGRATE for w in plan):
            kept = [w for w in plan if w.why != MIGRATE]
            plan.clear()
            plan.extend(kept)
            self._replan.add(vehicle_id)

    def _area_searched(self) -> bool:
        # Every cell of the area scanned (or out of reach), the pattern has nothing left
        # and no search point is still waiting to be flown. The grid alone is not enough:
        # one too coarse for the sensor leaves ground unseen when its points are all used.
        return (
            self._coverage.complete()
            and self._pattern.exhausted()
            and not any(w.why == SEARCH for v in self._alive for w in self._plans[v])
        )

    # --- plans ------------------------------------------------------------------------

    def _resolve_conflicts(self) -> None:
        # Both vehicles of a predicted conflict turn right (a detour point at the head of
        # the plan), or one gives way where a plan shows the conflict; one already on a
        # detour away from the other is left to fly it, until it is clear. A vehicle on a
        # detour from a third is turned again: flying it straight, two such vehicles met
        # 37 m apart. A vehicle flying toward a search point is projected along its
        # intent, if the pattern knows one.
        intents = {}
        if self._intents is not None:
            for v in self._alive:
                intent = self._intents.intent(v) if self._heads_for(v, SEARCH) else None
                if intent is not None:
                    intents[v] = intent
        for v in self._alive:
            if self._heads_for(v, DETOUR) and self._probe.clear(v, intents):
                self._plans[v].popleft()
                self._replan.add(v)
        for pair in self._probe.conflicts(intents):
            if pair[0] in intents or pair[1] in intents:
                self._give_way(pair, intents)
                continue
            for v, other in (pair, pair[::-1]):
                track = self._live_track(v)
                if track is not None and not self._avoids(v, other):
                    self._detour(v, track.detour(), other)

    def _give_way(self, pair: tuple[int, int], intents: Mapping[int, NDArray[np.float64]]) -> None:
        # A conflict a plan shows: one vehicle turns away from the other (the side its
        # closest approach would pass it on) and the other holds its plan, so abreast
        # vehicles open instead of both swinging right together. The one whose detour
        # point lies nearer the area gives way (a detour 1500 m ahead from near an edge
        # leaves the area); none if one is already on a detour away from the other.
        if self._avoids(*pair) or self._avoids(*pair[::-1]):
            return
        candidates = []
        for v, other in (pair, pair[::-1]):
            track = self._live_track(v)
            if track is None:
                continue
            point = track.detour(self._probe.turn_side(v, other, intents))
            outside_m = math.dist(point, self._config.area.nearest_inside(*point, 0.0))
            candidates.append((outside_m, v, other, point))
        if candidates:
            _, v, other, point = min(candidates)
            self._detour(v, point, other)

    def _avoids(self, vehicle_id: int, other: int) -> bool:
        # Whether the vehicle is on a detour that turns it away from `other`.
        return self._heads_for(vehicle_id, DETOUR) and other in self._avoided[vehicle_id]

    def _live_track(self, vehicle_id: int) -> Track | None:
        # The probe's track of a vehicle still flying, None for a lost or untracked one.
        return self._probe.track(vehicle_id) if vehicle_id in self._alive else None

    def _heads_for(self, vehicle_id: int, why: str) -> bool:
        plan = self._plans[vehicle_id]
        return bool(plan) and plan[0].why == why

    def _detour(self, vehicle_id: int, point: tuple[float, float], other: int) -> None:
        # A detour from `other` at the head of the plan, in place of one the vehicle is on
        # (whose vehicles it still avoids).
        north_m, east_m = point
        waypoint = Waypoint(north_m, east_m, self._config.acceptance_radius_m, DETOUR)
        if self._heads_for(vehicle_id, DETOUR):
            self._plans[vehicle_id].popleft()
            self._avoided[vehicle_id].add(other)
        else:
            self._avoided[vehicle_id] = {other}
        self._plans[vehicle_id].appendleft(waypoint)
        self._replan.add(vehicle_id)

    def _plan_end(self, vehicle_id: int) -> tuple[float, float]:
        plan = self._plans[vehicle_id]
        if plan:
            return plan[-1].north_m, plan[-1].east_m
        # Before any reading, assume the vehicle comes from the area's low corner.
        area = self._config.area
        return self._position.get(vehicle_id, (area.north_m[0], area.east_m[0]))

    def _generate(self, vehicle_id: int, now_s: float) -> list[Waypoint]:
        acceptance_m = self._config.acceptance_radius_m
        start = self._plan_end(vehicle_id)
        look = self._looks.get(vehicle_id)
        if look is not None:
            if not look.issued:
                return self._look_points(vehicle_id, start)
            if any(w.why.startswith(CONFIRM) for w in self._plans[vehicle_id]):
                return []  # the look is still being flown: nothing to add after it
            self._end_look(vehicle_id, now_s)
            return self._generate(vehicle_id, now_s)
        if self._role[vehicle_id] != SEARCH:
            return self._pinpoint_points(vehicle_id, start)
        if (
            self._migration
            and vehicle_id not in self._entered
            and vehicle_id not in self._migration_issued
        ):
            self._migration_issued.add(vehicle_id)
            config = self._config
            north_m, east_m = migration_point(
                config.area, config.vehicle_ids, acceptance_m, vehicle_id, start
            )
            return [Waypoint(north_m, east_m, acceptance_m, MIGRATE)]
        point = self._pattern.next_point(vehicle_id, *start)
        if point is not None:
            return [Waypoint(point[0], point[1], acceptance_m, SEARCH)]
        # The pattern has nothing left: sweep the nearest ground no reading has seen at
        # least a leg's length away (a point nearer may lie inside the turning circle),
        # passing over what this or another vehicle is already headed for.
        claimed = [
            (w.north_m, w.east_m) for v in self._alive for w in self._plans[v] if w.why == SWEEP
        ]
        point = self._coverage.nearest_unsearched(*start, claimed, self._config.sweep_leg_m)
        if point is not None:
            return [Waypoint(point[0], point[1], acceptance_m, SWEEP)]
        if not self._area_searched():
            return []
        self._note_exhaustion(now_s)
        if self._active is None:
            return []
        # Nothing left to search: everyone joins the pinpointing.
        self._assign(now_s, "area exhausted")
        if self._role[vehicle_id] == SEARCH:
            return []
        return self._generate(vehicle_id, now_s)

    def _pinpoint_points(self, vehicle_id: int, start: tuple[float, float]) -> list[Waypoint]:
        track = self._active
        if track is None:
            raise RuntimeError(f"vehicle {vehicle_id} pinpoints, but no target is in hand")
        acceptance_m = self._config.acceptance_radius_m
        if self._passes_at_once or track.good_for_passes():
            centre = track.centre()
            range_m = self._config.detection_range_m
            entry, leave = crossing_pass(
                centre, track.next_pass_direction_rad(), start, range_m + acceptance_m, range_m
            )
            self._pass_basis[vehicle_id] = centre
            why = f"{track.role} pass"
            return [
                Waypoint(entry[0], entry[1], acceptance_m, why),
                Waypoint(leave[0], leave[1], acceptance_m, why),
            ]
        code = adaptive_mutation(
            track.best,
            self._grid,
            self._config.scan_radius_m,
            self._config.target_radius_m,
            self._rng,
        )
        north_m, east_m = self._grid.decode(code)
        return [Waypoint(north_m, east_m, acceptance_m, track.role)]


def make_strategy(config: SearchConfig, rng: np.random.Generator) -> SearchStrategy:
    """Build the strategy a mission names (``config.strategy``).

    Parameters
    ----------
    config : SearchConfig
        The mission's search parameters.
    rng : numpy.random.Generator
        Seeded generator (e.g. ``numpy.random.default_rng(config.seed)``); the strategy
        draws every random choice from it, so a run is reproducible.
    """
    grid = ChromosomeGrid(config.area, config.bits_per_axis)
    coverage = Coverage(grid, config.scan_radius_m, config.taboo_radius_m)
    pattern: SearchPattern
    if config.strategy == "adaptive":
        adaptive = AdaptiveSearch(config, coverage, rng)
        return SwarmSearch(
            config,
            grid,
            coverage,
            adaptive,
            rng,
            observers=(adaptive,),
            passes_at_once=True,
            intents=adaptive,
        )
    if config.strategy == "paper":
        pattern = TabooEvolutionarySearch(
            grid, TabooList(grid, coverage, config.taboo_radius_m), rng
        )
    elif config.strategy == "lawnmower":
        pattern = LawnmowerSearch(
            config.area,
            config.vehicle_ids,
            config.sweep_width_m,
            config.acceptance_radius_m,
            config.turn_radius_m,
        )
    else:
        pattern = RandomSearch(config.area, coverage, rng)
    return SwarmSearch(
        config, grid, coverage, pattern, rng, migration=config.strategy != "lawnmower"
    )
