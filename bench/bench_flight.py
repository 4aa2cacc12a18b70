"""Headless flight speed: real-time factor (simulated s per wall s) of the simulated fleet.

Flies 4 and 1000 Pumas on routes past obstacles and prints the real-time
factor next to a bare baseline run in the same process: nothing but
``x = Ad x + Bd u`` for the same vehicles over the same simulated time, once
per physics step (100 Hz by default, what the simulator integrates) and once per
simulation step (0.2 s, one matrix step per ``Fleet.step``). The ratio is the cost of
control, guidance, sensing and the Euler transformation on top of bare matrix steps.

Run: ``python bench/bench_flight.py`` (``--quick`` for a short smoke run,
``--control-hz 5`` to time another control rate; physics runs at 50 Hz or the
control rate if faster).
"""

from __future__ import annotations

import argparse
import os
import time

# The fleet's matrices are small: BLAS threads cost more than they gain on two
# shared cores (measured: 1000 vehicles 24x threaded, 62x single-threaded).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from simfleet.guidance import Waypoint
from simfleet.model import DiscreteModel, discretise, puma_model
from simfleet.puma_data import load_puma_tables
from simfleet.sim import (
    DEFAULT_CONTROL_DT_S,
    DEFAULT_CONTROL_SUBSTEPS,
    Fleet,
    StartPose,
    VehicleConfig,
)
from simfleet.world import Obstacles, Targets, World


def make_fleet(dm: DiscreteModel, n: int) -> Fleet:
    """`n` vehicles in a row, each flying a square of 3 km legs past obstacles."""
    rng = np.random.default_rng(1)
    world = World(
        targets=Targets(np.array([2000.0]), np.array([2000.0]), np.array([250.0])),
        obstacles=Obstacles(
            north_m=rng.uniform(0, 3000, 8),
            east_m=rng.uniform(0, 3000 + 50 * n, 8),
            radius_m=np.full(8, 30.0),
            velocity_north_mps=np.zeros(8),
            velocity_east_mps=np.r_[np.zeros(6), -5.0, 5.0],
        ),
    )
    starts = [StartPose(-300.0, 50.0 * i, 1228.65, 0.0) for i in range(n)]
    fleet = Fleet(dm, world, starts, VehicleConfig(), np.random.default_rng(2))
    for i in range(n):
        e = 50.0 * i
        fleet.set_route(
            i, [Waypoint(3000.0, e), Waypoint(3000.0, e + 3000.0), Waypoint(0.0, e + 3000.0)]
        )
    return fleet


def time_fleet(dm: DiscreteModel, n: int, sim_s: float) -> tuple[float, float]:
    """(wall-clock, process-CPU) real-time factors: on a shared machine the
    second is what the run would get with a core to itself."""
    fleet = make_fleet(dm, n)
    steps = round(sim_s / dm.control_dt_s)
    start, cpu = time.perf_counter(), time.process_time()
    for _ in range(steps):
        fleet.step()
    return sim_s / (time.perf_counter() - start), sim_s / (time.process_time() - cpu)


def time_baseline(dm: DiscreteModel, n: int, sim_s: float, per_physics_step: bool) -> float:
    ad, bd = (dm.ad, dm.bd) if per_physics_step else (dm.phi_sub[:, -9:].T, dm.gamma_sub[:, -9:].T)
    dt = dm.physics_dt_s if per_physics_step else dm.control_dt_s
    x = np.zeros((n, 9))
    u = np.full((n, 4), 1e-3)
    adt, bdt = ad.T, bd.T
    steps = round(sim_s / dt)
    start = time.perf_counter()
    for _ in range(steps):
        x = x @ adt + u @ bdt
    return sim_s / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    parser.add_argument(
        "--control-hz",
        type=float,
        default=DEFAULT_CONTROL_SUBSTEPS / DEFAULT_CONTROL_DT_S,
        help="control rate (default the simulator's); physics runs at 50 Hz or this if faster",
    )
    args = parser.parse_args()
    control_substeps = max(1, round(DEFAULT_CONTROL_DT_S * args.control_hz))
    physics_per_control = max(1, round(50.0 / args.control_hz))
    dm = discretise(
        puma_model(load_puma_tables()),
        DEFAULT_CONTROL_DT_S,
        control_substeps * physics_per_control,
        control_substeps,
    )
    # Compile (or load from the cache) before timing.
    make_fleet(dm, 1).step()
    cases = [(4, 600.0, 2000.0), (1000, 60.0, 50.0)]
    print(
        f"load average {os.getloadavg()[0]:.1f}, "
        f"control {1 / dm.controller_dt_s:.0f} Hz, physics {1 / dm.physics_dt_s:.0f} Hz, "
        f"step {dm.control_dt_s} s, "
        f"cores {os.cpu_count()}"
    )
    print(
        f"{'vehicles':>8} {'sim s':>6} {'RTF':>9} {'CPU RTF':>9} {'target':>7} "
        f"{'bare phys':>10} {'ratio':>6} {'bare step':>10} {'ratio':>6}"
    )
    for n, sim_s, target in cases:
        if args.quick:
            sim_s /= 20
        rtf, cpu_rtf = time_fleet(dm, n, sim_s)
        bare_phys = time_baseline(dm, n, sim_s, per_physics_step=True)
        bare_ctrl = time_baseline(dm, n, sim_s, per_physics_step=False)
        print(
            f"{n:>8} {sim_s:>6.0f} {rtf:>8.0f}x {cpu_rtf:>8.0f}x {target:>6.0f}x "
            f"{bare_phys:>9.0f}x {bare_phys / rtf:>6.1f} {bare_ctrl:>9.0f}x {bare_ctrl / rtf:>6.1f}"
        )


if __name__ == "__main__":
    main()
