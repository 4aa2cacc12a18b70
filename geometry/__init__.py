"""Pure geometry shared by every side: circle overlap (the sensor's fitness law),
angle wrapping and the local NED <-> geodetic conversion."""
