"""The ground station's search core: pure, seeded, no I/O.

Inputs (readings, lost/found vehicles, the simulated time and a seeded generator) go
in; waypoints, target estimates and decision events come out. See
:mod:`gcs.search.strategy` for the interface the ground station's loop drives
(``SearchStrategy``, ``SwarmSearch``, ``make_strategy``). It is imported from there, not
re-exported here: it brings in scipy's optimiser and the compiled planning kernels
(seconds of a process's start-up), which a command's argument checks, reading a
mission's search settings, do not need.
"""

from gcs.search.config import PinpointCriterion, SearchConfig
from gcs.search.records import SearchEvent, TargetEstimate, Waypoint

__all__ = [
    "PinpointCriterion",
    "SearchConfig",
    "SearchEvent",
    "TargetEstimate",
    "Waypoint",
]
