"""Local NED frame <-> geodetic coordinates.

The mission gives a geodetic origin; north/east metres are measured on the
local tangent plane with the WGS-84 meridian and prime-vertical radii of
curvature at the origin. Over a few kilometres this is accurate to
centimetres, far below a waypoint acceptance radius, and it is its own
exact inverse, so a round trip through degE7 loses only the quantisation
(about 1 cm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

_WGS84_A_M = 6378137.0
_WGS84_E2 = 6.69437999014e-3


@dataclass(frozen=True)
class GeoOrigin:
    """Geodetic origin of a local NED frame (degrees, WGS-84)."""

    lat_deg: float
    lon_deg: float

    @property
    def _radii_m(self) -> tuple[float, float]:
        s = math.sin(math.radians(self.lat_deg))
        w = math.sqrt(1.0 - _WGS84_E2 * s * s)
        meridian = _WGS84_A_M * (1.0 - _WGS84_E2) / (w * w * w)
        prime_vertical = _WGS84_A_M / w
        return meridian, prime_vertical * math.cos(math.radians(self.lat_deg))

    def to_geodetic(self, north_m: float, east_m: float) -> tuple[float, float]:
        """Local (north_m, east_m) to (lat_deg, lon_deg)."""
        m, p = self._radii_m
        return (
            self.lat_deg + math.degrees(north_m / m),
            self.lon_deg + math.degrees(east_m / p),
        )

    def to_local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(lat_deg, lon_deg) to local (north_m, east_m)."""
        m, p = self._radii_m
        return (
            math.radians(lat_deg - self.lat_deg) * m,
            math.radians(lon_deg - self.lon_deg) * p,
        )

    def to_degE7(self, north_m: float, east_m: float) -> tuple[int, int]:
        """Local (north_m, east_m) to wire (lat, lon) in degE7, rounded."""
        lat, lon = self.to_geodetic(north_m, east_m)
        return round(lat * 1e7), round(lon * 1e7)

    def from_degE7(self, lat_e7: int, lon_e7: int) -> tuple[float, float]:
        """Wire (lat, lon) in degE7 to local (north_m, east_m)."""
        return self.to_local(lat_e7 * 1e-7, lon_e7 * 1e-7)
