"""Parameter twins: list, read by id or index, set with range check and broadcast; 16-char ids."""

from __future__ import annotations

import math

import pytest

from protocol.codec import Codec
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.links.lockstep import LinkProfile, LockstepNetwork
from protocol.node import Node
from protocol.params import (
    ParamChanged,
    ParamClient,
    ParamEncoding,
    ParamListDone,
    ParamReadDone,
    ParamServer,
    ParamSetDone,
    ParamSetRefused,
    ParamSetResult,
    ParamStore,
    decode_value,
    encode_value,
)

m = mavlink
INT32 = m.MAV_PARAM_TYPE_INT32


def from_gcs(msg: MAVLinkMessage) -> MAVLinkMessage:
    (back,) = Codec(1, 1).decode_datagram(Codec(255, 190).encode(msg))
    return back


def from_vehicle(msg: MAVLinkMessage) -> MAVLinkMessage:
    (back,) = Codec(255, 190).decode_datagram(Codec(1, 1).encode(msg))
    return back


def store(changes: list | None = None) -> ParamStore:
    s = ParamStore()
    s.add("ACCEPT_RADIUS_M", 200.0, min_value=10.0, max_value=1000.0)
    s.add("SCAN_RADIUS_M", 250.0, min_value=0.0)
    s.add("SYSID_THISMAV", 1, param_type=INT32, min_value=1, max_value=254)
    s.add(
        "AVOID_FILTER_T_S",  # exactly 16 characters
        12.0,
        min_value=0.5,
        max_value=60.0,
        on_change=(lambda name, v: changes.append((name, v))) if changes is not None else None,
    )
    return s


def serve(server: ParamServer, msg: MAVLinkMessage, now_s: float = 0.0) -> list:
    server.handle_message(from_gcs(msg), now_s)
    return [from_vehicle(out) for out in server.take_messages()]


def test_request_list_streams_every_param_value() -> None:
    values = serve(ParamServer(store()), m.MAVLink_param_request_list_message(1, 1))
    assert [v.param_id for v in values] == [
        "ACCEPT_RADIUS_M", "SCAN_RADIUS_M", "SYSID_THISMAV", "AVOID_FILTER_T_S",
    ]  # fmt: skip
    assert [v.param_index for v in values] == [0, 1, 2, 3]
    assert {v.param_count for v in values} == {4}
    assert values[0].param_type == m.MAV_PARAM_TYPE_REAL32 and values[0].param_value == 200.0


def test_read_by_id_and_by_index() -> None:
    server = ParamServer(store())
    read_id = m.MAVLink_param_request_read_message(1, 1, b"SCAN_RADIUS_M", -1)
    (by_id,) = serve(server, read_id)
    assert by_id.param_id == "SCAN_RADIUS_M" and by_id.param_index == 1
    (by_index,) = serve(server, m.MAVLink_param_request_read_message(1, 1, b"", 3))
    assert by_index.param_id == "AVOID_FILTER_T_S"
    (text,) = serve(server, m.MAVLink_param_request_read_message(1, 1, b"NOPE", -1))
    assert text.get_type() == "STATUSTEXT" and "NOPE" in text.text
    (text,) = serve(server, m.MAVLink_param_request_read_message(1, 1, b"", 99))
    assert text.get_type() == "STATUSTEXT" and "99" in text.text


def test_sixteen_character_id_travels_without_a_nul() -> None:
    server = ParamServer(store())
    server.handle_message(from_gcs(m.MAVLink_param_request_read_message(1, 1, b"", 3)), 0.0)
    (msg,) = server.take_messages()
    frame = Codec(1, 1).encode(msg)
    assert b"AVOID_FILTER_T_S" in frame  # 16 bytes, no terminator
    set_msg = m.MAVLink_param_set_message(1, 1, b"AVOID_FILTER_T_S", 20.0, 9)
    (value,) = serve(server, set_msg)
    assert value.param_id == "AVOID_FILTER_T_S" and value.param_value == 20.0


def test_param_set_out_of_range_refused_and_old_value_broadcast() -> None:
    server = ParamServer(store())
    set_msg = m.MAVLink_param_set_message(1, 1, b"ACCEPT_RADIUS_M", 5000.0, 9)
    (value,) = serve(server, set_msg, 1.0)
    assert value.param_value == 200.0
    assert server.store["ACCEPT_RADIUS_M"] == 200.0
    (event,) = server.take_events()
    assert isinstance(event, ParamSetRefused) and event.requested == 5000.0
    (value,) = serve(server, m.MAVLink_param_set_message(1, 1, b"ACCEPT_RADIUS_M", math.nan, 9))
    assert value.param_value == 200.0


def test_param_set_in_range_broadcasts_the_new_value_and_calls_the_hook() -> None:
    changes: list = []
    server = ParamServer(store(changes))
    set_msg = m.MAVLink_param_set_message(1, 1, b"AVOID_FILTER_T_S", 8.0, 9)
    (value,) = serve(server, set_msg, 2.0)
    assert value.param_value == 8.0 and value.param_index == 3
    assert changes == [("AVOID_FILTER_T_S", 8.0)]
    assert server.take_events() == [ParamChanged("AVOID_FILTER_T_S", 12.0, 8.0, 255, 2.0)]


def test_param_set_of_an_unknown_id_gets_no_value_but_a_statustext_naming_it() -> None:
    server = ParamServer(store())
    (text,) = serve(server, m.MAVLink_param_set_message(1, 1, b"NO_SUCH", 1.0, 9))
    assert text.get_type() == "STATUSTEXT" and "NO_SUCH" in text.text
    assert text.severity == m.MAV_SEVERITY_WARNING


@pytest.mark.parametrize("ptype", [INT32, m.MAV_PARAM_TYPE_UINT32])
def test_store_refuses_integers_whose_bytes_are_a_signalling_nan(ptype: int) -> None:
    if ptype == INT32:
        signalling = [2139095041, 2143289343, -8388607, -4194305]
    else:
        signalling = [0x7F800001, 0x7FBFFFFF, 0xFF800001, 0xFFBFFFFF]
    s = ParamStore()
    for value in signalling:
        with pytest.raises(ValueError):
            s.add(f"P{value & 0xFFFFFFFF:x}", value, param_type=ptype)
    s.add("FINE", 0, param_type=ptype)
    for value in signalling:
        assert not s.set("FINE", value)
    # Neighbours (infinity, quiet NaNs) survive the float and are kept.
    for value in (0x7F800000, 0x7FC00000, 0x7FFFFFFF):
        assert s.set("FINE", value)
        wire = encode_value(value, ptype, ParamEncoding.BYTEWISE)
        assert decode_value(wire, ptype, ParamEncoding.BYTEWISE) == value


def test_int_params_are_bytewise_by_default() -> None:
    server = ParamServer(store())
    (value,) = serve(server, m.MAVLink_param_request_read_message(1, 1, b"SYSID_THISMAV", -1))
    assert value.param_type == INT32
    assert (
        value.param_value != 1.0
        and decode_value(value.param_value, INT32, ParamEncoding.BYTEWISE) == 1
    )
    wire = encode_value(7, INT32, ParamEncoding.BYTEWISE)
    (value,) = serve(server, m.MAVLink_param_set_message(1, 1, b"SYSID_THISMAV", wire, INT32))
    assert server.store["SYSID_THISMAV"] == 7
    # An int that is out of range, sent bytewise, is refused like any other.
    wire = encode_value(300, INT32, ParamEncoding.BYTEWISE)
    serve(server, m.MAVLink_param_set_message(1, 1, b"SYSID_THISMAV", wire, INT32))
    assert server.store["SYSID_THISMAV"] == 7


def test_int_params_can_use_the_c_cast_convention() -> None:
    server = ParamServer(store(), int_encoding=ParamEncoding.C_CAST)
    (value,) = serve(server, m.MAVLink_param_set_message(1, 1, b"SYSID_THISMAV", 9.0, INT32))
    assert value.param_value == 9.0 and server.store["SYSID_THISMAV"] == 9
    serve(server, m.MAVLink_param_set_message(1, 1, b"SYSID_THISMAV", 9.5, INT32))
    assert server.store["SYSID_THISMAV"] == 9


@pytest.mark.parametrize("ptype", [1, 2, 3, 4, 5, 6])
@pytest.mark.parametrize("encoding", list(ParamEncoding))
def test_int_encodings_round_trip(ptype: int, encoding: ParamEncoding) -> None:
    for value in (0, 1, 100, -1, -100, 65535, 2**31 - 1):
        wire = encode_value(value, ptype, encoding) if _fits(value, ptype) else None
        if wire is not None and not (math.isnan(wire) and encoding is ParamEncoding.BYTEWISE):
            assert decode_value(wire, ptype, encoding) == value


def _fits(value: int, ptype: int) -> bool:
    lo, hi = {1: (0, 255), 2: (-128, 127), 3: (0, 65535), 4: (-32768, 32767),
              5: (0, 2**32 - 1), 6: (-(2**31), 2**31 - 1)}[ptype]  # fmt: skip
    return lo <= value <= hi


def test_store_refuses_bad_names_and_defaults() -> None:
    s = ParamStore()
    with pytest.raises(ValueError, match="16"):
        s.add("SEVENTEEN_CHARS_X", 1.0)
    with pytest.raises(ValueError, match="outside"):
        s.add("X", 5.0, min_value=0.0, max_value=1.0)
    s.add("X", 0.5)
    with pytest.raises(ValueError, match="duplicate"):
        s.add("X", 0.5)


# -- client over the lockstep network -------------------------------------------------

VEHICLE, GCS = ("127.0.0.1", 14601), ("127.0.0.1", 14550)


def pair(profile: LinkProfile, seed: int = 1, n_params: int = 40) -> tuple:
    s = store()
    for i in range(n_params - len(s)):
        s.add(f"EXTRA_{i:03d}", float(i))
    server = ParamServer(s)
    client = ParamClient(1, 1, timeout_s=0.3, retries=5)
    net = LockstepNetwork(seed, default_profile=profile)
    net.attach(Node(1, 1, [server]), VEHICLE)
    gcs = Node(255, 190, [client])
    net.attach(gcs, GCS, outputs=[VEHICLE])
    return net, gcs, client, server


def run_for_event(net: LockstepNetwork, node: Node, kind: type, deadline_s: float) -> object:
    events: list = []

    def got() -> bool:
        events.extend(node.take_events())
        return any(isinstance(e, kind) for e in events)

    assert net.run_until(got, deadline_s=deadline_s), f"no {kind.__name__} by {deadline_s}"
    return next(e for e in events if isinstance(e, kind))


@pytest.mark.parametrize("seed", range(5))
def test_client_lists_everything_over_a_lossy_link_by_re_requesting_missing_indices(
    seed: int,
) -> None:
    profile = LinkProfile(loss=0.25, duplicate=0.1, reorder=0.2, latency_s=0.01)
    net, gcs, client, server = pair(profile, seed)
    client.request_list(net.now_s)
    done = run_for_event(net, gcs, ParamListDone, 30.0)
    assert isinstance(done, ParamListDone) and done.complete
    assert done.params == {p.name: p.value for p in server.store}


def test_client_reads_and_sets_with_retries() -> None:
    net, gcs, client, server = pair(LinkProfile(loss=0.3, latency_s=0.01), seed=3)
    client.read("SYSID_THISMAV", net.now_s)
    read = run_for_event(net, gcs, ParamReadDone, 10.0)
    assert isinstance(read, ParamReadDone) and read.info is not None and read.info.value == 1
    client.set("SYSID_THISMAV", 42, net.now_s)  # type learnt from the read: INT32, bytewise
    done = run_for_event(net, gcs, ParamSetDone, 20.0)
    assert isinstance(done, ParamSetDone) and done.result is ParamSetResult.ACCEPTED
    assert server.store["SYSID_THISMAV"] == 42
    client.set("ACCEPT_RADIUS_M", 1e6, net.now_s)
    done = run_for_event(net, gcs, ParamSetDone, 30.0)
    assert isinstance(done, ParamSetDone) and done.result is ParamSetResult.REFUSED
    assert done.value == 200.0


def test_client_set_times_out_when_nobody_answers() -> None:
    client = ParamClient(9, 1, timeout_s=0.5, retries=2)
    client.set("ANY", 1.0, 0.0)
    t = 0.0
    while (timer := client.get_timer()) is not None:
        t = timer
        client.handle_timer(t)
    sent = client.take_messages()
    (done,) = client.take_events()
    assert len(sent) == 3 and done.result is ParamSetResult.TIMEOUT and t == 1.5
