"""Altitude layers: each vehicle of the fleet flies its own altitude, a few tens of metres apart.

Vertical separation is the oldest deconfliction measure of air traffic
control (a flight level per aircraft): two vehicles on different layers
cannot collide whatever their tracks, and the reactive avoidance of the
proximity sensors only has to add horizontal room. The layers stay within
the range the Puma's linear model and its altitude loop handle: the model is
linearised about trim at the mission altitude, and a climb of 45 m settles in
under ten seconds with the pitch within about 10 deg (a step of 100 m
already drives the loop far past the small perturbations the model means).
The station knows only its vehicles' system ids, so the layer is a function
of the id.
"""

from __future__ import annotations

#: Vertical distance between neighbouring layers, metres.
LAYER_SPACING_M = 30.0
#: Number of layers: vehicle ids beyond share them in turn, so the highest layer
#: is never more than 1.5 spacings (45 m) from the mission altitude.
LAYERS = 4


def layer_offset_m(vehicle_id: int, fleet_size: int) -> float:
    """Altitude of a vehicle's layer above the mission altitude, metres (negative: below).

    Parameters
    ----------
    vehicle_id : int
        MAVLink system id, 1-based.
    fleet_size : int
        Number of vehicles in the fleet; the layers in use are centred on the
        mission altitude.
    """
    layers = max(1, min(LAYERS, fleet_size))
    slot = (vehicle_id - 1) % layers
    return (slot - 0.5 * (layers - 1)) * LAYER_SPACING_M
