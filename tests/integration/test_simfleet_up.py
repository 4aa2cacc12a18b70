"""`simfleet up` as a process on loopback UDP, driven with our own codec over a plain socket.

One fleet of three vehicles at speedup 20 serves most tests (vehicle 1 is only
watched, vehicle 2 has its parameters and rates changed, vehicle 3 flies a
mission); the stop and error paths start processes of their own, in parallel.
"""

from __future__ import annotations

import json
import math
import re
import signal
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from geometry.circles import fitness
from geometry.frames import GeoOrigin
from protocol.dialect_module import mavlink
from simfleet.cli import main
from tests.fleet_process import (
    LOOPBACK,
    NEAR_TARGET_MISSION,
    FleetProcess,
    Link,
    free_udp_port,
    kill_all,
    waypoint,
    write_mission,
)

pytestmark = pytest.mark.integration
m = mavlink
SPEEDUP = 20.0
ORIGIN = GeoOrigin(55.8721, -4.2882)
TRIM_MPS = 42.08


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> Iterator[FleetProcess]:
    folder = tmp_path_factory.mktemp("fleet")
    with FleetProcess.start(write_mission(folder), n=3, speedup=SPEEDUP) as f:
        yield f


def link_to(fleet: FleetProcess, sysid: int) -> Link:
    link = Link(fleet.port(sysid))
    link.wait("HEARTBEAT", resend=link.hello)
    return link


def test_heartbeat_time_and_position_follow_the_speedup(fleet: FleetProcess) -> None:
    with link_to(fleet, 1) as link:
        hb = link.wait("HEARTBEAT")
        assert (hb.type, hb.autopilot) == (m.MAV_TYPE_HELICOPTER, m.MAV_AUTOPILOT_GENERIC)
        got = [(t, msg) for t, msg in link.collect(1.5) if msg.get_type() == "GLOBAL_POSITION_INT"]
        assert all(msg.get_srcSystem() == 1 for _, msg in got)
        (t0, a), (t1, b) = got[0], got[-1]
        wall_s, sim_s = t1 - t0, (b.time_boot_ms - a.time_boot_ms) / 1000.0
        assert sim_s / wall_s == pytest.approx(SPEEDUP, rel=0.25)
        # 10 Hz of simulated time.
        assert len(got) / sim_s == pytest.approx(10.0, rel=0.15)
        # Path length (it orbits: chords, not one straight line) over simulated time.
        ne = np.array([ORIGIN.from_degE7(msg.lat, msg.lon) for _, msg in got])
        path_m = float(np.hypot(*np.diff(ne, axis=0).T).sum())
        assert path_m / sim_s == pytest.approx(TRIM_MPS, rel=0.05)
        assert math.hypot(b.vx, b.vy) / 100 == pytest.approx(TRIM_MPS, rel=0.05)
        assert b.relative_alt / 1000 == pytest.approx(1228.65, abs=20.0)


def test_reported_fitness_is_the_circle_overlap_at_the_reported_position(
    fleet: FleetProcess,
) -> None:
    # The mission's one target: north 0, east 0, radius 250, 424 m from vehicle 1's start;
    # its orbit (800 m around the start) passes within 376 m, so fitness > 0 once a lap.
    with link_to(fleet, 1) as link:
        link.wait("PRIMARY_SENSOR", lambda r: r.fitness > 0, timeout_s=10.0)
        readings = [msg for _, msg in link.collect(1.0) if msg.get_type() == "PRIMARY_SENSOR"]
    assert len(readings) >= 10
    readings += [msg for _, msg in link.received if msg.get_type() == "PRIMARY_SENSOR"]
    assert any(r.fitness > 0 for r in readings)
    for r in readings:
        expected = fitness(math.hypot(r.north, r.east), r.scan_radius, 250.0)
        assert r.fitness == pytest.approx(float(expected), abs=1e-6)
        north_m, east_m = ORIGIN.from_degE7(r.lat, r.lon)
        assert (north_m, east_m) == pytest.approx((r.north, r.east), abs=0.05)
        assert r.scan_radius == pytest.approx(250.0)


def test_autopilot_version_advertises_mission_int_and_mavlink2(fleet: FleetProcess) -> None:
    with link_to(fleet, 1) as link:
        version = link.wait(
            "AUTOPILOT_VERSION",
            resend=lambda: link.send(
                m.MAVLink_command_long_message(
                    1,
                    1,
                    m.MAV_CMD_REQUEST_MESSAGE,
                    0,
                    m.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                    0,
                    0,
                    0,
                    0,
                    0,
                    0,
                )
            ),
        )
    caps = version.capabilities
    assert caps & m.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert caps & m.MAV_PROTOCOL_CAPABILITY_MAVLINK2


def _param(link: Link, name: str, send: object = None) -> float:
    def read() -> None:
        link.send(m.MAVLink_param_request_read_message(2, 1, name.encode(), -1))

    msg = link.wait(
        "PARAM_VALUE",
        lambda p: p.param_id == name and p.get_srcSystem() == 2,
        resend=read if send is None else send,  # type: ignore[arg-type]
    )
    return float(msg.param_value)


def test_params_are_settable_with_range_checks(fleet: FleetProcess) -> None:
    real32 = m.MAV_PARAM_TYPE_REAL32
    with link_to(fleet, 2) as link:
        kp = _param(link, "PID_ALT_KP")
        assert kp > 0
        for name in ("WP_RADIUS_M", "PRX_RANGE_M", "SCAN_RADIUS_M", "SR_POSITION_HZ"):
            _param(link, name)

        def set_to(value: float) -> None:
            link.send(m.MAVLink_param_set_message(2, 1, b"PID_ALT_KP", value, real32))

        new = kp * 1.5
        assert _param(link, "PID_ALT_KP", lambda: set_to(new)) == pytest.approx(new, rel=1e-6)
        # Out of range (gains are >= 0): refused, the old value broadcast.
        link.collect(0.2)
        set_to(-1.0)
        refused = link.wait("PARAM_VALUE", lambda p: p.param_id == "PID_ALT_KP")
        assert refused.param_value == pytest.approx(new, rel=1e-6)
        assert _param(link, "PID_ALT_KP") == pytest.approx(new, rel=1e-6)
        set_to(kp)
        # A stream-rate parameter changes the stream.
        link.send(m.MAVLink_param_set_message(2, 1, b"SR_POSITION_HZ", 2.0, real32))
        link.wait("PARAM_VALUE", lambda p: p.param_id == "SR_POSITION_HZ")
        counts = _rate_ratio(link, "GLOBAL_POSITION_INT", "HEARTBEAT", 1.5)
        assert counts == pytest.approx(2.0, abs=0.5)
        link.send(m.MAVLink_param_set_message(2, 1, b"SR_POSITION_HZ", 10.0, real32))
        link.wait("PARAM_VALUE", lambda p: p.param_id == "SR_POSITION_HZ")


def _rate_ratio(link: Link, numerator: str, denominator: str, wall_s: float) -> float:
    """Received ``numerator`` per ``denominator`` message over ``wall_s`` (from sysid 2)."""
    link.collect(0.3)  # let an old schedule drain
    got = [msg.get_type() for _, msg in link.collect(wall_s) if msg.get_srcSystem() == 2]
    return got.count(numerator) / max(got.count(denominator), 1)


def test_set_message_interval_and_request_data_stream_change_rates(fleet: FleetProcess) -> None:
    with link_to(fleet, 2) as link:
        # ATTITUDE every 0.5 s of simulated time (2 Hz) instead of 10 Hz.
        link.send(
            m.MAVLink_command_long_message(
                2,
                1,
                m.MAV_CMD_SET_MESSAGE_INTERVAL,
                0,
                m.MAVLINK_MSG_ID_ATTITUDE,
                500_000,
                0,
                0,
                0,
                0,
                0,
            )
        )
        ack = link.wait("COMMAND_ACK", lambda a: a.command == m.MAV_CMD_SET_MESSAGE_INTERVAL)
        assert ack.result == m.MAV_RESULT_ACCEPTED
        # VFR_HUD (the legacy EXTRA2 group) at 5 Hz, as MAVProxy would ask.
        link.send(m.MAVLink_request_data_stream_message(2, 1, m.MAV_DATA_STREAM_EXTRA2, 5, 1))
        ratio_att = _rate_ratio(link, "ATTITUDE", "GLOBAL_POSITION_INT", 1.5)
        link.send(m.MAVLink_request_data_stream_message(2, 1, m.MAV_DATA_STREAM_EXTRA2, 5, 1))
        ratio_hud = _rate_ratio(link, "VFR_HUD", "GLOBAL_POSITION_INT", 1.5)
        assert ratio_att == pytest.approx(0.2, abs=0.06)
        assert ratio_hud == pytest.approx(0.5, abs=0.1)
        # Interval 0 restores the default; stop VFR_HUD altogether.
        link.send(
            m.MAVLink_command_long_message(
                2,
                1,
                m.MAV_CMD_SET_MESSAGE_INTERVAL,
                0,
                m.MAVLINK_MSG_ID_ATTITUDE,
                0,
                0,
                0,
                0,
                0,
                0,
            )
        )
        link.send(m.MAVLink_request_data_stream_message(2, 1, m.MAV_DATA_STREAM_EXTRA2, 0, 0))
        link.collect(0.3)
        got = [msg.get_type() for _, msg in link.collect(1.0) if msg.get_srcSystem() == 2]
        assert got.count("ATTITUDE") == pytest.approx(got.count("GLOBAL_POSITION_INT"), rel=0.2)
        assert got.count("VFR_HUD") == 0


def _route(target: int, points_ne: list[tuple[float, float]]) -> list[object]:
    return [
        waypoint(target, seq, *ORIGIN.to_degE7(north, east))
        for seq, (north, east) in enumerate(points_ne)
    ]


def test_mission_upload_under_garbage_completes_and_the_vehicle_flies_it(
    fleet: FleetProcess,
) -> None:
    port = fleet.port(3)
    stop = threading.Event()
    sent = [0]

    def spray() -> None:
        rng = np.random.default_rng(4)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            while not stop.is_set():
                # A few hundred datagrams a second: random bytes, and a MAVLink 2 start byte
                # followed by junk (the harder case for the frame scanner).
                for _ in range(10):
                    junk = rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8)
                    data = junk.tobytes()
                    if sent[0] % 2:
                        data = b"\xfd" + data
                    s.sendto(data, (LOOPBACK, port))
                    sent[0] += 1
                time.sleep(0.02)

    sprayer = threading.Thread(target=spray, daemon=True)
    sprayer.start()
    try:
        with link_to(fleet, 3) as link:
            first = link.wait("GLOBAL_POSITION_INT")
            north0, east0 = ORIGIN.from_degE7(first.lat, first.lon)
            # Items ahead along the current track, so no turn is needed to reach them.
            track = math.atan2(first.vy, first.vx)
            ahead = [(north0 + d * math.cos(track), east0 + d * math.sin(track))
                     for d in (800.0, 1400.0, 2000.0)]  # fmt: skip
            items = _route(3, ahead)
            while sent[0] < 10:  # the spray is on when the upload starts
                time.sleep(0.01)
            t_upload = time.monotonic()
            assert link.upload(3, items) == m.MAV_MISSION_ACCEPTED
            upload_s = time.monotonic() - t_upload
            reached = link.wait("MISSION_ITEM_REACHED", lambda r: r.seq == 0, timeout_s=10.0)
            assert reached.get_srcSystem() == 3
            link.wait("MISSION_CURRENT", lambda c: c.seq == 1, timeout_s=3.0)
            last = link.wait("GLOBAL_POSITION_INT")
            north1, east1 = ORIGIN.from_degE7(last.lat, last.lon)
            assert math.hypot(north1 - north0, east1 - east0) > 200.0  # still flying
            got = link.download(3)
            assert [(i.x, i.y) for i in got] == [(i.x, i.y) for i in items]  # type: ignore[attr-defined]
    finally:
        stop.set()
        sprayer.join(2.0)
        sprayed = len(fleet.stdout)
    assert upload_s < 5.0
    # The spray ran through the test (a few hundred datagrams a second on a quiet machine,
    # fewer when the sprayer thread is starved on a loaded one), and the fleet counted the
    # garbage: a status line printed once the spray is over holds all of it (a false start
    # byte can hold a few datagrams as the tail of a cut frame, so the first line holds
    # little).
    assert sent[0] > 100, sent[0]
    line = fleet.wait_for_line(r"bad=[1-9]", timeout_s=8.0, after=sprayed)
    assert int(re.search(r"bad=(\d+)", line)[1]) > 100  # type: ignore[index]


def test_each_vehicle_answers_only_for_its_own_system_id(fleet: FleetProcess) -> None:
    with link_to(fleet, 1) as one:
        # Addressed to system 3 but sent to vehicle 1's port: nobody answers.
        for _ in range(3):
            one.send(m.MAVLink_mission_request_list_message(3, 1, 0))
            one.send(m.MAVLink_param_request_read_message(3, 1, b"PID_ALT_KP", -1))
        got = one.collect(1.0)
        assert {msg.get_srcSystem() for _, msg in got} == {1}
        kinds = {msg.get_type() for _, msg in got}
        assert "MISSION_COUNT" not in kinds
        assert "PARAM_VALUE" not in kinds
        # Vehicle 1 has no mission, whatever vehicle 3 was given.
        assert one.download(1) == []
        assert all(msg.get_type() != "MISSION_ITEM_INT" for _, msg in one.received)


def test_no_mission_orbits_near_the_start(fleet: FleetProcess) -> None:
    with link_to(fleet, 1) as link:
        got = [msg for _, msg in link.collect(2.0) if msg.get_type() == "GLOBAL_POSITION_INT"]
    # Vehicle 1 started at (-300, -300); orbit radius 800 m, plus the swing of the first
    # turn onto the circle (it starts at the centre at trim speed).
    for msg in got:
        north_m, east_m = ORIGIN.from_degE7(msg.lat, msg.lon)
        assert math.hypot(north_m + 300, east_m + 300) < 800.0 + 400.0


def test_status_line_reports_the_achieved_speedup(fleet: FleetProcess) -> None:
    line = fleet.wait_for_line(r"speedup\s+[\d.]+x of 20x", timeout_s=8.0)
    achieved = float(re.search(r"speedup\s+([\d.]+)x", line)[1])  # type: ignore[index]
    assert achieved == pytest.approx(SPEEDUP, rel=0.15)
    assert re.search(r"t=\s*[\d.]+s .* peers=\d+ in=\d+ out=\d+ bad=\d+", line)


# -- processes of their own, all started at once (each takes ~3.5 s of imports) ---------


@pytest.fixture(scope="module")
def own_processes(
    tmp_path_factory: pytest.TempPathFactory,
) -> Iterator[tuple[Path, dict[str, FleetProcess]]]:
    folder = tmp_path_factory.mktemp("own")
    good = write_mission(folder)
    four = write_mission(folder, NEAR_TARGET_MISSION.replace("size: 2", "size: 4"), "four.yaml")
    bad = write_mission(folder, "name: x\nswarm: {size: 2}\nbogus_key: 1\n", "bad.yaml")
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind((LOOPBACK, 0))
    base = taken.getsockname()[1] - 1
    sink = f"{LOOPBACK}:{free_udp_port()}"
    cases = {
        "malformed mission": ["--mission", str(bad)],
        "port in use": ["--mission", str(good), "--n", "1", "--base-port", str(base),
                        "--out", sink],
        "bad --out": ["--mission", str(good), "--out", "nowhere"],
    }  # fmt: skip
    procs = {name: FleetProcess.launch(args) for name, args in cases.items()}
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            truth = folder / f"truth-{int(sig)}.json"
            procs[f"signal {int(sig)}"] = FleetProcess.start(
                good, n=2, speedup=5, extra=["--truth-out", str(truth)]
            )
        for ids in ((1, 2, 3), (4,)):
            name = ",".join(map(str, ids))
            procs[f"ids {name}"] = FleetProcess.start(
                four,
                ids=ids,
                speedup=5,
                extra=["--truth-out", str(folder / f"truth-{name}.json")],
                timeout_s=60.0,
            )
        yield folder, procs
    finally:
        kill_all(procs.values())
        taken.close()


def test_sigint_and_sigterm_stop_within_a_second_and_write_truth(
    own_processes: tuple[Path, dict[str, FleetProcess]],
) -> None:
    folder, procs = own_processes
    for sig in (signal.SIGINT, signal.SIGTERM):
        proc = procs[f"signal {int(sig)}"]
        t0 = time.monotonic()
        proc.proc.send_signal(sig)
        # Serving stops, truth.json is written ("stopped at" on stderr) and the process
        # is gone within a second (it skips the interpreter's 0.5-1.8 s teardown).
        while not any(line.startswith("stopped at") for line in proc.stderr):
            assert time.monotonic() - t0 < 1.0, proc.stderr
            time.sleep(0.01)
        rc = proc.proc.wait(10.0)
        exit_s = time.monotonic() - t0
        proc.stop()
        assert rc == 0, proc.stderr
        assert exit_s < 1.0, exit_s
        data = json.loads((folder / f"truth-{int(sig)}.json").read_text())
        assert data["targets"] == [{"north_m": 0.0, "east_m": 0.0, "radius_m": 250.0}]
        assert set(data["min_obstacle_clearance_m"]) == {"1", "2"}
        assert data["sim_time_s"] > 0


def test_a_fleet_split_by_ids_without_n_serves_and_writes_truth_for_its_own_vehicles(
    own_processes: tuple[Path, dict[str, FleetProcess]],
) -> None:
    # The swarm (4) comes from the mission; each process hosts some of its ids.
    folder, procs = own_processes
    for name, hosted in (("1,2,3", {"1", "2", "3"}), ("4", {"4"})):
        proc = procs[f"ids {name}"]
        assert set(proc.endpoints) == {int(i) for i in hosted}
        with Link(proc.port(max(proc.endpoints))) as link:
            link.wait("GLOBAL_POSITION_INT", resend=link.hello)
        assert proc.stop() == 0, proc.stderr
        truth = json.loads((folder / f"truth-{name}.json").read_text())
        assert set(truth["min_obstacle_clearance_m"]) == hosted
        assert set(truth["obstacle_clearance_m"]) == hosted


@pytest.mark.wall_clock_free
def test_ids_outside_the_swarm_are_a_usage_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # The mission's swarm has 2 vehicles: id 3 is none of them. (The base port is out of
    # range too, so that a fleet taking these ids stops at that error instead of serving.)
    mission = str(write_mission(tmp_path))
    assert main(["up", "--mission", mission, "--ids", "1,3", "--base-port", "65535"]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("simfleet: --ids: ") and "swarm size 2" in line


def test_usage_errors_are_one_line_and_exit_2(
    own_processes: tuple[Path, dict[str, FleetProcess]],
) -> None:
    _, procs = own_processes
    for name in ("malformed mission", "port in use", "bad --out"):
        proc = procs[name]
        rc = proc.proc.wait(30.0)
        proc.close()
        lines = [line for line in proc.stderr if line.strip()]
        assert rc == 2, (name, proc.stderr)
        assert len(lines) == 1, (name, lines)
        assert lines[0].startswith("simfleet: "), (name, lines)
    assert "bad.yaml" in procs["malformed mission"].stderr[0]
    assert "bogus_key" in procs["malformed mission"].stderr[0]
    assert "cannot open UDP" in procs["port in use"].stderr[0]
    assert "--out nowhere" in procs["bad --out"].stderr[0]


@pytest.mark.wall_clock_free
@pytest.mark.parametrize(
    ("option", "value"),
    [("--link-loss", "1.5"), ("--link-duplicate", "-0.1"), ("--link-latency-ms", "nan"),
     ("--link-jitter-ms", "20000"), ("--link-seed", "-3")],
)  # fmt: skip
def test_a_faulty_link_option_out_of_range_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], option: str, value: str
) -> None:
    # (The base port is out of range too: a fleet that took the value stops there.)
    mission = str(write_mission(tmp_path))
    assert main(["up", "--mission", mission, option, value, "--base-port", "65535"]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"simfleet: {option}: ")
