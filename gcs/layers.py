"""Altitude layers: each vehicle of the fleet flies its own altitude, 110 m apart.

Vertical separation is the oldest deconfliction measure of air traffic
control (a flight level per aircraft): two vehicles on different layers
cannot come within the layer spacing of each other whatever their tracks,
and the reactive avoidance of the proximity sensors and the station's
conflict probe only have to keep vehicles that share a layer apart. The
spacing, 110 m, is the 100 m separation goal plus the few metres a layer is
held to. The layers stay within what the Puma's linear model handles: the
model's aerodynamics do not depend on altitude, and the vehicles climb and
descend to a new altitude at their climb-rate limit (``CLIMB_RATE_MPS``,
2.5 m/s by default), which keeps the velocity and attitude perturbations
small (a 300 m climb: pitch within 2.2 deg, bank within 3.5 deg). The
climb to the layers takes up to 66 s, and the swarm starts abreast in id
order, so ids alternate below and above the mission altitude (four
vehicles: -55, +55, -165, +165 m): neighbours move apart vertically at
twice the climb rate and are a layer apart after 22 s (in id order of the
layers, 1 and 2 took 44 s and came within 58 m, 46 s in, in a 100-seed
campaign). At most
four layers, -165 to +165 m around the mission altitude: more would take
the vehicles farther from it than the vehicles accept (they clamp an item's
altitude to the mission altitude +-200 m). In a fleet of more than four,
ids share the layers in turn (1 and 5, 2 and 6, ...), and vehicles on one
layer rely on horizontal deconfliction. The station knows only its
vehicles' system ids, so the layer is a function of the id.
"""

from __future__ import annotations

#: Vertical distance between neighbouring layers, metres: the 100 m separation goal
#: plus what the altitude loop holds a layer to.
LAYER_SPACING_M = 110.0
#: Number of layers: vehicle ids beyond share them in turn, so the highest layer
#: is never more than 1.5 spacings (165 m) from the mission altitude.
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
    offsets = [(slot - 0.5 * (layers - 1)) * LAYER_SPACING_M for slot in range(layers)]
    # Nearest the mission altitude first, below before above: neighbouring ids
    # (neighbours at the start too) climb and descend away from each other.
    offsets.sort(key=lambda offset_m: (abs(offset_m), offset_m))
    return offsets[(vehicle_id - 1) % layers]
