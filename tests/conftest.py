"""Test-session wiring: the tests that run in real time go to two workers, one at a time
on each.

The suite runs on ``pytest-xdist`` workers (``-n auto --dist loadgroup`` in
``pyproject.toml``). Integration and peer tests start fleets and stations as processes
that fly at a speedup of wall-clock time; several of them side by side on a small
machine would fall behind real time. Each goes to one of two groups, each group to one
worker, one test at a time: the modules that fly whole missions over UDP (a core's worth
of CPU for a minute each) in one, the rest in the other. The pure and lockstep tests
(whose time is injected) fill the workers around them.
"""

from __future__ import annotations

import pytest

REAL_TIME_MARKERS = ("integration", "peer")
#: Modules whose tests fly whole missions over UDP: about 460 s of the real-time tests'
#: 750 s on 2 cores.
WHOLE_MISSION_MODULES = ("test_gcs_run.py", "test_signing_cli.py")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if any(item.get_closest_marker(name) for name in REAL_TIME_MARKERS):
            whole = item.path.name in WHOLE_MISSION_MODULES
            group = "real-time-missions" if whole else "real-time"
            item.add_marker(pytest.mark.xdist_group(group))
