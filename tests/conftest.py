"""Test-session wiring: the tests that run in real time share one worker, and find the
compiled kernels on disk.

The suite runs on ``pytest-xdist`` workers (``-n auto --dist loadgroup`` in
``pyproject.toml``). Integration and peer tests start fleets and stations as processes
that fly at a speedup of wall-clock time; two of them side by side on a small machine
would each fall behind real time. They go to one worker, one at a time, while the pure
and lockstep tests (whose time is injected) share the others; so do the integration tests
marked ``wall_clock_free`` (lockstep runs and usage errors of the commands), which would
only lengthen the real-time worker's queue, the longest of the suite.

Every station and fleet the tests start is a new Python process, and it loads the
project's modules from their bytecode if ``__pycache__`` has it. Under
``PYTHONDONTWRITEBYTECODE`` (set on some machines) none is ever written, and each process
compiled them again, the 1.6 MB generated dialect alone in 0.5 to 0.7 s: before the
workers start, the session writes it (``compileall``, which writes whatever that
variable says; a no-op when it is up to date).

The numba kernels are compiled on first use and cached on disk. In a fresh clone the
first station or fleet to need one compiles it, 20 s in all: a real-time test that did
it stalled its station and fleet for seconds (the `adaptive` UDP run missed its target
on CI so). Before the tests are handed to the workers (or, without workers, before the
first real-time test), short lockstep flights of the strategies compile every kernel a
station or fleet uses (5 s once they are cached), if any real-time test was collected.
"""

from __future__ import annotations

import compileall
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from tests.mission_text import paper_variant

REAL_TIME_MARKERS = ("integration", "peer")
#: Where the tests with those markers are.
REAL_TIME_PATHS = ("tests/integration/", "tests/peer/")
ROOT = Path(__file__).resolve().parents[1]
#: (strategy, swarm size) flown to compile the kernels: `paper` has the fleet's and the
#: shared ones, `adaptive` its own (one vehicle: its start plan is one evolution).
WARM_UP_FLIGHTS = (("paper", 4), ("adaptive", 1))
_kernels_compiled = False


#: The project's packages, byte-compiled before the workers start.
PACKAGES = ("geometry", "protocol", "simfleet", "gcs")


def pytest_configure(config: pytest.Config) -> None:
    if hasattr(config, "workerinput"):
        return  # an xdist worker: the controller has done it
    for package in PACKAGES:
        compileall.compile_dir(ROOT / package, quiet=1)


def _real_time(item: pytest.Item) -> bool:
    if item.get_closest_marker("wall_clock_free"):
        return False
    return any(item.get_closest_marker(name) for name in REAL_TIME_MARKERS)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if _real_time(item):
            item.add_marker(pytest.mark.xdist_group("real-time"))


@pytest.hookimpl(optionalhook=True)  # xdist's hook: unknown without it (-p no:xdist)
def pytest_xdist_node_collection_finished(node: Any, ids: list[str]) -> None:
    # On the controller, as the first worker reports what it collected: the tests are
    # scheduled once every worker has, so the workers wait here and then all find the
    # kernels cached (each compiled them for itself before, side by side with the
    # warm-up: 50 s of a fresh clone's run instead of 25 s).
    if any(i.startswith(REAL_TIME_PATHS) for i in ids):
        _compile_kernels_once(node.config)


def pytest_runtest_setup(item: pytest.Item) -> None:
    # Without workers (-n 0), before the first real-time test.
    if not hasattr(item.config, "workerinput") and _real_time(item):
        _compile_kernels_once(item.config)


def _compile_kernels_once(config: pytest.Config) -> None:
    global _kernels_compiled
    if not _kernels_compiled:
        _kernels_compiled = True
        compile_kernels(config.cache.mkdir("warm-up"))


def compile_kernels(folder: Path) -> None:
    """Fly :data:`WARM_UP_FLIGHTS` in lockstep, side by side, for 20 s of mission time."""
    flights = []
    for strategy, size in WARM_UP_FLIGHTS:
        text = paper_variant(
            strategy=strategy, size=size, pinpointers=min(size, 3), time_limit_s=20
        )
        mission = folder / f"{strategy}.yaml"
        mission.write_text(text)
        command = [sys.executable, "-m", "gcs", "run", str(mission), "--lockstep"]
        command += ["--out", str(folder / strategy)]
        with (folder / f"{strategy}.log").open("w") as log:
            flights.append(
                subprocess.Popen(
                    command, cwd=ROOT, stdin=subprocess.DEVNULL, stdout=log, stderr=log
                )
            )
    for (strategy, _), flight in zip(WARM_UP_FLIGHTS, flights, strict=True):
        if flight.wait(timeout=600) != 0:
            log_text = (folder / f"{strategy}.log").read_text()
            raise RuntimeError(f"warm-up flight `{strategy}` failed: {log_text[-2000:]}")
