"""Test-session wiring: the tests that run in real time share one worker.

The suite runs on ``pytest-xdist`` workers (``-n auto --dist loadgroup`` in
``pyproject.toml``). Integration and peer tests start fleets and stations as processes
that fly at a speedup of wall-clock time; two of them side by side on a small machine
would each fall behind real time. They go to one worker, one at a time, while the pure
and lockstep tests (whose time is injected) share the others.
"""

from __future__ import annotations

import pytest

REAL_TIME_MARKERS = ("integration", "peer")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if any(item.get_closest_marker(name) for name in REAL_TIME_MARKERS):
            item.add_marker(pytest.mark.xdist_group("real-time"))
