"""The ground station's search core: pure, seeded, no I/O.

Inputs (readings, lost/found vehicles, the simulated time and a seeded generator) go
in; waypoints, target estimates and decision events come out. See
:mod:`gcs.search.strategy` for the interface the ground station's loop drives.
"""

from gcs.search.config import PinpointCriterion, SearchConfig
from gcs.search.records import SearchEvent, TargetEstimate, Waypoint
from gcs.search.strategy import SearchStrategy, SwarmSearch, make_strategy

__all__ = [
    "PinpointCriterion",
    "SearchConfig",
    "SearchEvent",
    "SearchStrategy",
    "SwarmSearch",
    "TargetEstimate",
    "Waypoint",
    "make_strategy",
]
