"""Command twins: every command answered (REQUEST_MESSAGE, intervals, mission current); retries."""

from __future__ import annotations

import math

from protocol.codec import Codec
from protocol.commands import (
    DEFAULT_CAPABILITIES,
    AutopilotInfo,
    CommandClient,
    CommandDone,
    CommandHandled,
    CommandOutcome,
    CommandProgress,
    CommandRequest,
    CommandResult,
    CommandServer,
)
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.links.lockstep import LinkProfile, LockstepNetwork
from protocol.node import Node
from protocol.streams import StreamScheduler

m = mavlink
GCS_ID, GCS_COMP = 255, 190


def from_gcs(msg: MAVLinkMessage) -> MAVLinkMessage:
    """``msg`` as the vehicle would decode it from a GCS (header filled in)."""
    (back,) = Codec(1, 1).decode_datagram(Codec(GCS_ID, GCS_COMP).encode(msg))
    return back


def from_vehicle(msg: MAVLinkMessage, system_id: int = 1) -> MAVLinkMessage:
    (back,) = Codec(GCS_ID, GCS_COMP).decode_datagram(Codec(system_id, 1).encode(msg))
    return back


def long(command: int, *params: float) -> MAVLinkMessage:
    p = [*params, *[0.0] * (7 - len(params))]
    return from_gcs(m.MAVLink_command_long_message(1, 1, command, 0, *p))


def cmd_int(command: int, *params: float, x: int = 0, y: int = 0, z: float = 0.0) -> MAVLinkMessage:
    p = [*params, *[0.0] * (4 - len(params))]
    return from_gcs(
        m.MAVLink_command_int_message(1, 1, m.MAV_FRAME_GLOBAL_INT, command, 0, 0, *p, x, y, z)
    )


def answer(server: CommandServer, msg: MAVLinkMessage, now_s: float = 0.0) -> list:
    server.handle_message(msg, now_s)
    return server.take_messages()


def test_unknown_command_answered_unsupported() -> None:
    server = CommandServer()
    for msg in (long(m.MAV_CMD_DO_FLIGHTTERMINATION, 1), cmd_int(m.MAV_CMD_DO_REPOSITION)):
        (ack,) = answer(server, msg)
        assert ack.get_type() == "COMMAND_ACK"
        assert ack.command == msg.command and ack.result == m.MAV_RESULT_UNSUPPORTED
        assert (ack.target_system, ack.target_component) == (GCS_ID, GCS_COMP)
    events = server.take_events()
    assert all(isinstance(e, CommandHandled) for e in events) and len(events) == 2


def test_request_message_autopilot_version_advertises_mission_int_command_int_mavlink2() -> None:
    server = CommandServer(AutopilotInfo(uid=1))
    ack, version = answer(server, long(m.MAV_CMD_REQUEST_MESSAGE, 148))
    assert ack.result == m.MAV_RESULT_ACCEPTED  # ACK first, then the message
    assert version.get_type() == "AUTOPILOT_VERSION" and version.uid == 1
    for bit in (
        m.MAV_PROTOCOL_CAPABILITY_MISSION_INT,
        m.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
        m.MAV_PROTOCOL_CAPABILITY_MAVLINK2,
    ):
        assert version.capabilities & bit
    assert not version.capabilities & m.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    assert version.capabilities == DEFAULT_CAPABILITIES


def test_legacy_request_autopilot_capabilities_sends_autopilot_version() -> None:
    ack, version = answer(CommandServer(), long(m.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1))
    assert ack.result == m.MAV_RESULT_ACCEPTED and version.get_type() == "AUTOPILOT_VERSION"


def test_command_int_request_message_is_answered_too() -> None:
    ack, version = answer(CommandServer(), cmd_int(m.MAV_CMD_REQUEST_MESSAGE, 148))
    assert ack.result == m.MAV_RESULT_ACCEPTED and version.get_type() == "AUTOPILOT_VERSION"


def home() -> MAVLinkMessage:
    return m.MAVLink_home_position_message(
        558721000, -42882000, 0, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0
    )


def test_home_position_comes_from_the_vehicles_provider() -> None:
    server = CommandServer(providers={m.MAVLINK_MSG_ID_HOME_POSITION: lambda req, now: home()})
    ack, msg = answer(server, long(m.MAV_CMD_REQUEST_MESSAGE, m.MAVLINK_MSG_ID_HOME_POSITION))
    assert ack.result == m.MAV_RESULT_ACCEPTED and msg.latitude == 558721000
    ack, msg = answer(server, long(m.MAV_CMD_GET_HOME_POSITION))
    assert ack.result == m.MAV_RESULT_ACCEPTED and msg.get_type() == "HOME_POSITION"


def test_request_of_a_message_nobody_provides_is_denied_and_none_is_failed() -> None:
    server = CommandServer()
    (ack,) = answer(server, long(m.MAV_CMD_REQUEST_MESSAGE, m.MAVLINK_MSG_ID_HOME_POSITION))
    assert ack.result == m.MAV_RESULT_DENIED
    (ack,) = answer(server, long(m.MAV_CMD_REQUEST_MESSAGE, math.nan))
    assert ack.result == m.MAV_RESULT_DENIED
    server.provide_message(m.MAVLINK_MSG_ID_HOME_POSITION, lambda req, now: None)
    (ack,) = answer(server, long(m.MAV_CMD_REQUEST_MESSAGE, m.MAVLINK_MSG_ID_HOME_POSITION))
    assert ack.result == m.MAV_RESULT_FAILED


def test_set_message_interval_changes_rate() -> None:
    streams = StreamScheduler({m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0})
    server = CommandServer(streams=streams)
    gpi = m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
    (ack,) = answer(server, long(m.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, 100_000))
    assert ack.result == m.MAV_RESULT_ACCEPTED and streams.rate_hz(gpi) == 10.0
    ack, interval = answer(server, long(m.MAV_CMD_GET_MESSAGE_INTERVAL, gpi))
    assert interval.get_type() == "MESSAGE_INTERVAL" and interval.interval_us == 100_000
    (ack,) = answer(server, long(m.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, -1))
    assert ack.result == m.MAV_RESULT_ACCEPTED and streams.rate_hz(gpi) == 0.0
    (ack,) = answer(server, long(m.MAV_CMD_SET_MESSAGE_INTERVAL, m.MAVLINK_MSG_ID_RAW_IMU, 1e5))
    assert ack.result == m.MAV_RESULT_DENIED


def test_message_interval_of_a_slow_stream_saturates_and_always_encodes() -> None:
    gpi = m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
    streams = StreamScheduler({gpi: 5.0})
    server = CommandServer(streams=streams)
    # 3000 s: above int32's 2147 s of microseconds; an SR_*_HZ of 0.0003 gives the same.
    for interval_us in (3e9, 3e30):
        (ack,) = answer(server, long(m.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, interval_us))
        assert ack.result == m.MAV_RESULT_ACCEPTED
        ack, interval = answer(server, long(m.MAV_CMD_GET_MESSAGE_INTERVAL, gpi))
        assert ack.result == m.MAV_RESULT_ACCEPTED and interval.interval_us == 2**31 - 1
        Codec(1, 1).encode(interval)
    assert streams.set_rate_hz(gpi, 0.0003, 0.0)
    assert streams.interval_us(gpi) == 2**31 - 1


def test_set_message_interval_faster_than_the_cap_runs_at_the_cap() -> None:
    gpi = m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
    streams = StreamScheduler({gpi: 5.0}, max_rate_hz=50.0)
    server = CommandServer(streams=streams)
    for interval_us in (1.0, 1e-12, 0.4, 19_999):
        (ack,) = answer(server, long(m.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, interval_us))
        assert ack.result == m.MAV_RESULT_ACCEPTED
        ack, interval = answer(server, long(m.MAV_CMD_GET_MESSAGE_INTERVAL, gpi))
        assert interval.interval_us == 20_000  # never 0 ("not available") for a running stream
        due = [t for t in range(1000) if gpi in streams.due(t * 0.001)]
        assert len(due) <= 51
    assert streams.set_rate_hz(gpi, 65535.0, 0.0)  # REQUEST_DATA_STREAM's uint16 rate
    assert streams.rate_hz(gpi) == 50.0


def test_set_message_interval_without_a_scheduler_is_unsupported() -> None:
    (ack,) = answer(CommandServer(), long(m.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 100_000))
    assert ack.result == m.MAV_RESULT_UNSUPPORTED


def test_set_mission_current_goes_to_the_mission_servers_hook() -> None:
    calls = []

    def hook(seq: int, now_s: float) -> bool:
        calls.append((seq, now_s))
        return seq < 5

    server = CommandServer(set_mission_current=hook)
    (ack,) = answer(server, long(m.MAV_CMD_DO_SET_MISSION_CURRENT, 3), 2.0)
    assert ack.result == m.MAV_RESULT_ACCEPTED
    (ack,) = answer(server, long(m.MAV_CMD_DO_SET_MISSION_CURRENT, 9), 2.5)
    assert ack.result == m.MAV_RESULT_DENIED
    (ack,) = answer(server, long(m.MAV_CMD_DO_SET_MISSION_CURRENT, -1))
    assert ack.result == m.MAV_RESULT_DENIED
    assert calls == [(3, 2.0), (9, 2.5)]
    (ack,) = answer(CommandServer(), long(m.MAV_CMD_DO_SET_MISSION_CURRENT, 3))
    assert ack.result == m.MAV_RESULT_UNSUPPORTED


def test_registered_handler_decides_the_result() -> None:
    seen: list[CommandRequest] = []

    def reposition(req: CommandRequest, now_s: float) -> CommandOutcome | bool:
        seen.append(req)
        return req.is_int

    server = CommandServer()
    server.register_command(m.MAV_CMD_DO_REPOSITION, reposition)
    (ack,) = answer(server, cmd_int(m.MAV_CMD_DO_REPOSITION, -1, x=558721000, y=-42882000, z=50))
    assert ack.result == m.MAV_RESULT_ACCEPTED
    (ack,) = answer(server, long(m.MAV_CMD_DO_REPOSITION))
    assert ack.result == m.MAV_RESULT_DENIED
    assert seen[0].param(5) == 558721000 and seen[0].frame == m.MAV_FRAME_GLOBAL_INT


# -- client -----------------------------------------------------------------------


def ack_from_vehicle(command: int, result: int, progress: int = 0) -> MAVLinkMessage:
    return from_vehicle(
        m.MAVLink_command_ack_message(command, result, progress, 0, GCS_ID, GCS_COMP)
    )


def test_client_resends_with_rising_confirmation_until_acked() -> None:
    client = CommandClient(timeout_s=1.0, retries=3)
    token = client.send_long(1, 1, m.MAV_CMD_REQUEST_MESSAGE, [148], now_s=0.0)
    (first,) = client.take_messages()
    assert first.confirmation == 0 and client.get_timer() == 1.0
    client.handle_timer(1.0)
    (second,) = client.take_messages()
    assert second.confirmation == 1
    client.handle_message(ack_from_vehicle(m.MAV_CMD_REQUEST_MESSAGE, 0), 1.2)
    (done,) = client.take_events()
    assert isinstance(done, CommandDone) and done.token == token and done.accepted
    assert done.attempts == 2 and client.get_timer() is None


def test_client_gives_up_after_its_retries_with_timeout() -> None:
    client = CommandClient(timeout_s=0.5, retries=2)
    client.send_long(1, 1, m.MAV_CMD_REQUEST_MESSAGE, [148], now_s=0.0)
    t, sends = 0.0, 0
    while client.get_timer() is not None:
        t = client.get_timer() or t
        client.handle_timer(t)
        sends += len(client.take_messages())
    (done,) = client.take_events()
    assert (
        done.result is CommandResult.TIMEOUT and done.attempts == 3 and sends == 3
    )  # 1 + 2 re-sends
    assert t == 1.5


def test_client_waits_on_in_progress_without_resending() -> None:
    client = CommandClient(timeout_s=0.5, retries=3, in_progress_timeout_s=5.0)
    client.send_long(1, 1, m.MAV_CMD_NAV_TAKEOFF, now_s=0.0)
    client.take_messages()
    client.handle_message(
        ack_from_vehicle(m.MAV_CMD_NAV_TAKEOFF, m.MAV_RESULT_IN_PROGRESS, 40), 0.2
    )
    (progress,) = client.take_events()
    assert isinstance(progress, CommandProgress) and progress.progress == 40
    client.handle_timer(3.0)
    assert client.take_messages() == []
    client.handle_message(ack_from_vehicle(m.MAV_CMD_NAV_TAKEOFF, m.MAV_RESULT_ACCEPTED), 4.0)
    (done,) = client.take_events()
    assert done.result is CommandResult.ACCEPTED


def test_a_late_copy_of_an_ack_does_not_complete_the_next_queued_command() -> None:
    client = CommandClient(timeout_s=1.0, retries=3)
    vehicle = Codec(1, 1)
    gcs = Codec(GCS_ID, GCS_COMP)
    cmd = m.MAV_CMD_SET_MESSAGE_INTERVAL
    client.send_long(1, 1, cmd, (33, -1), now_s=0.0)
    second = client.send_long(1, 1, cmd, (33, 100_000), now_s=0.0)
    ack = m.MAVLink_command_ack_message(cmd, m.MAV_RESULT_ACCEPTED, 0, 0, GCS_ID, GCS_COMP)
    frame = vehicle.encode(ack)
    (first_ack,) = gcs.decode_datagram(frame)
    client.handle_message(first_ack, 0.1)
    assert [e.result for e in client.take_events()] == [CommandResult.ACCEPTED]
    other = vehicle.encode(m.MAVLink_heartbeat_message(13, 0, 0, 0, 4, 3))
    gcs.decode_datagram(other)
    (late_copy,) = gcs.decode_datagram(frame)  # the link duplicated it, behind a heartbeat
    client.handle_message(late_copy, 0.15)
    assert client.take_events() == [] and client.pending() == 1  # the second was lost
    (real,) = gcs.decode_datagram(vehicle.encode(ack))
    client.handle_message(real, 0.3)
    (done,) = client.take_events()
    assert done.token == second and done.result is CommandResult.ACCEPTED


def test_client_ignores_acks_from_other_systems_and_for_other_commands() -> None:
    client = CommandClient()
    client.send_long(1, 1, m.MAV_CMD_REQUEST_MESSAGE, [148], now_s=0.0)
    client.handle_message(
        from_vehicle(
            m.MAVLink_command_ack_message(m.MAV_CMD_REQUEST_MESSAGE, 0, 0, 0, 255, 190), 2
        ),
        0.1,
    )
    client.handle_message(ack_from_vehicle(m.MAV_CMD_DO_SET_MODE, 0), 0.1)
    assert client.take_events() == [] and client.pending() == 1


def test_same_command_to_same_target_is_queued_behind_the_first() -> None:
    client = CommandClient()
    a = client.send_long(1, 1, m.MAV_CMD_REQUEST_MESSAGE, [148], now_s=0.0)
    b = client.send_long(1, 1, m.MAV_CMD_REQUEST_MESSAGE, [242], now_s=0.0)
    c = client.send_long(2, 1, m.MAV_CMD_REQUEST_MESSAGE, [148], now_s=0.0)
    assert [msg.param1 for msg in client.take_messages()] == [148, 148]  # a, and c to system 2
    assert client.pending() == 3
    client.handle_message(ack_from_vehicle(m.MAV_CMD_REQUEST_MESSAGE, 0), 0.1)
    (msg,) = client.take_messages()
    assert msg.param1 == 242
    client.handle_message(ack_from_vehicle(m.MAV_CMD_REQUEST_MESSAGE, 2), 0.2)
    results = {e.token: e.result for e in client.take_events()}
    assert results == {a: CommandResult.ACCEPTED, b: CommandResult.DENIED}
    assert c in [p.token for p in client._active.values()]


def test_client_and_server_agree_over_a_lossy_lockstep_link() -> None:
    net = LockstepNetwork(seed=7, default_profile=LinkProfile(loss=0.3, latency_s=0.02))
    client = CommandClient(timeout_s=0.3, retries=10)
    gcs, vehicle = Node(GCS_ID, GCS_COMP, [client]), Node(1, 1, [CommandServer()])
    net.attach(vehicle, ("127.0.0.1", 14601))
    net.attach(gcs, ("127.0.0.1", 14550), outputs=[("127.0.0.1", 14601)])
    tokens = [
        client.send_long(1, 1, m.MAV_CMD_REQUEST_MESSAGE, [148], now_s=0.0),
        client.send_long(1, 1, m.MAV_CMD_DO_FLIGHTTERMINATION, [1], now_s=0.0),
    ]
    assert net.run_until(lambda: all(t in client.results for t in tokens), deadline_s=10.0)
    assert client.results[tokens[0]].result is CommandResult.ACCEPTED
    assert client.results[tokens[1]].result is CommandResult.UNSUPPORTED
