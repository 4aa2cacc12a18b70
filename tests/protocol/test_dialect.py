"""The generated codec matches the dialect XML and speaks MAVLink 2."""

from __future__ import annotations

import math

from protocol.dialect_module import mavlink
from protocol.generate import GENERATED_PY, generate_source


def test_generated_module_is_not_stale_against_the_xml() -> None:
    assert GENERATED_PY.read_text() == generate_source(), (
        "protocol/generated is stale: run `python -m protocol.generate`"
    )


def test_custom_messages_round_trip_as_mavlink2_frames() -> None:
    codec = mavlink.MAVLink(None, 3, 1)
    sensor = mavlink.MAVLink_primary_sensor_message(
        1234, 558721000, -42882000, 10.5, -3.0, 0.25, 250.0
    )
    prox = mavlink.MAVLink_proximity_state_message(1234, 1, 0, 120.0, math.nan, 300.0, -90.0)
    for msg in (sensor, prox):
        frame = msg.pack(codec)
        assert frame[0] == mavlink.PROTOCOL_MARKER_V2
        (back,) = codec.parse_buffer(frame)
        assert back.get_type() == msg.get_type()
        assert back.get_srcSystem() == 3
    assert mavlink.MAVLINK_MSG_ID_PRIMARY_SENSOR == 61000
    assert mavlink.MAVLINK_MSG_ID_PROXIMITY_STATE == 61001
