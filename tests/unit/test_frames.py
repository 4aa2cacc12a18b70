"""Local NED <-> geodetic conversion."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from geometry.frames import GeoOrigin

ORIGIN = GeoOrigin(lat_deg=55.8721, lon_deg=-4.2882)


@given(st.floats(-20_000, 20_000), st.floats(-20_000, 20_000))
def test_degE7_round_trip_loses_only_quantisation(north_m: float, east_m: float) -> None:
    back_n, back_e = ORIGIN.from_degE7(*ORIGIN.to_degE7(north_m, east_m))
    assert abs(back_n - north_m) < 0.02
    assert abs(back_e - east_m) < 0.02


def test_one_kilometre_north_is_about_nine_thousandths_of_a_degree() -> None:
    lat, lon = ORIGIN.to_geodetic(1000.0, 0.0)
    # One degree of latitude is about 111.3 km at 56 N.
    assert abs((lat - ORIGIN.lat_deg) * 111_330 - 1000.0) < 5.0
    assert lon == ORIGIN.lon_deg
