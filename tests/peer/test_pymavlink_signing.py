"""pymavlink's own signing against a keyed `simfleet up`: only the key's signed commands count."""

from __future__ import annotations

import hashlib
import socket
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as pymav

from tests.fleet_process import LOOPBACK, FleetProcess, write_mission

pytestmark = pytest.mark.peer

PASSPHRASE = "correct horse battery staple"
KEY = hashlib.sha256(PASSPHRASE.encode()).digest()  # MAVProxy's `signing key PASS`
WRONG_KEY = hashlib.sha256(b"a guess").digest()


@pytest.fixture
def keyed_fleet(tmp_path: Path) -> Iterator[FleetProcess]:
    key_file = tmp_path / "fleet.key"
    key_file.write_text(PASSPHRASE + "\n")
    key_file.chmod(0o600)
    extra = ["--signing-key-file", str(key_file)]
    with FleetProcess.start(write_mission(tmp_path), n=1, speedup=5, extra=extra) as f:
        yield f


class Peer:
    """A pymavlink MAVLink object (signing as its users set it up) on a UDP socket."""

    def __init__(self, port: int, key: bytes | None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((LOOPBACK, 0))
        self.dest = (LOOPBACK, port)
        self.mav = self.signer(key)
        self.reader = pymav.MAVLink(None, 255, 190)
        self.reader.signing.secret_key = KEY  # to judge what comes back
        self.reader.robust_parsing = True

    @staticmethod
    def signer(key: bytes | None) -> pymav.MAVLink:
        mav = pymav.MAVLink(None, 255, 190)
        if key is not None:
            mav.signing.secret_key = key
            mav.signing.timestamp = int((time.time() - 1_420_070_400) * 100_000)
            mav.signing.sign_outgoing = True
        return mav

    def frame(self, msg: pymav.MAVLink_message, mav: pymav.MAVLink | None = None) -> bytes:
        mav = mav or self.mav
        data = msg.pack(mav)
        mav.seq = (mav.seq + 1) & 0xFF
        return data

    def send(self, data: bytes) -> None:
        self.sock.sendto(data, self.dest)

    def command(self, command: int, param1: float = 0) -> pymav.MAVLink_message:
        return pymav.MAVLink_command_long_message(1, 1, command, 0, param1, 0, 0, 0, 0, 0, 0)

    def until(self, wanted: str, timeout_s: float) -> list[pymav.MAVLink_message]:
        """Every decodable message until one of type ``wanted`` (or the time-out)."""
        got: list[pymav.MAVLink_message] = []
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.sock.settimeout(max(deadline - time.monotonic(), 0.01))
            try:
                data = self.sock.recv(65535)
            except TimeoutError:
                break
            try:
                msg = self.reader.decode(bytearray(data))
            except pymav.MAVError:
                continue
            got.append(msg)
            if msg.get_type() == wanted:
                break
        return got

    def close(self) -> None:
        self.sock.close()


def acks(msgs: list[pymav.MAVLink_message]) -> list[int]:
    return [msg.command for msg in msgs if msg.get_type() == "COMMAND_ACK"]


def mission_count(peer: Peer) -> int:
    peer.send(peer.frame(pymav.MAVLink_mission_request_list_message(1, 1, 0)))
    got = peer.until("MISSION_COUNT", 10.0)
    (count,) = [msg.count for msg in got if msg.get_type() == "MISSION_COUNT"]
    return int(count)


def test_only_commands_signed_with_the_key_are_answered(keyed_fleet: FleetProcess) -> None:
    peer = Peer(keyed_fleet.port(1), KEY)
    try:
        peer.send(peer.frame(pymav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)))
        assert mission_count(peer) == 0
        # Each refused case sends a command of its own: ACKs say which were obeyed.
        unsigned, wrong, v1 = Peer.signer(None), Peer.signer(WRONG_KEY), Peer.signer(None)
        peer.send(peer.frame(peer.command(pymav.MAV_CMD_GET_HOME_POSITION), unsigned))
        peer.send(peer.frame(peer.command(pymav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES), wrong))
        cmd = peer.command(pymav.MAV_CMD_GET_MESSAGE_INTERVAL, 33)
        peer.send(cmd.pack(v1, force_mavlink1=True))
        signed = peer.frame(peer.command(pymav.MAV_CMD_SET_MESSAGE_INTERVAL, 0))
        peer.send(signed)
        peer.send(signed)  # a replay of a captured frame
        flipped = bytearray(peer.frame(peer.command(pymav.MAV_CMD_REQUEST_PROTOCOL_VERSION)))
        flipped[-1] ^= 0x01
        peer.send(bytes(flipped))
        items = pymav.MAVLink_mission_count_message(1, 1, 1, 0)
        peer.send(peer.frame(items, unsigned))  # an unsigned upload: no MISSION_REQUEST
        peer.send(peer.frame(peer.command(pymav.MAV_CMD_REQUEST_MESSAGE, 148)))
        got = peer.until("AUTOPILOT_VERSION", 10.0)
        assert acks(got) == [pymav.MAV_CMD_SET_MESSAGE_INTERVAL, pymav.MAV_CMD_REQUEST_MESSAGE]
        assert not [m for m in got if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST")]
        # Signed with the key, every one (the project's own messages are unknown to
        # pymavlink's common dialect, which then checks no signature: flagged at least).
        assert all(
            msg.get_msgbuf()[2] & 1 if isinstance(msg, pymav.MAVLink_unknown) else msg.get_signed()
            for msg in got
        )
        assert mission_count(peer) == 0
    finally:
        peer.close()
    keyed_fleet.stop()
    text = "".join(keyed_fleet.stdout + keyed_fleet.stderr)
    assert PASSPHRASE not in text and KEY.hex() not in text
    assert PASSPHRASE not in " ".join(keyed_fleet.proc.args)  # type: ignore[arg-type]


def test_an_unkeyed_pymavlink_is_answered_nothing_but_still_receives_signed_telemetry(
    keyed_fleet: FleetProcess,
) -> None:
    peer = Peer(keyed_fleet.port(1), None)
    keyed = Peer.signer(KEY)
    try:
        peer.send(peer.frame(pymav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)))
        peer.send(peer.frame(peer.command(pymav.MAV_CMD_REQUEST_MESSAGE, 148)))
        # Heard by its heartbeat: sent position telemetry, signed.
        got = peer.until("GLOBAL_POSITION_INT", 10.0)
        assert got and got[-1].get_type() == "GLOBAL_POSITION_INT" and got[-1].get_signed()
        # A keyed command after it is answered: the unsigned one was read and refused.
        peer.send(peer.frame(peer.command(pymav.MAV_CMD_SET_MESSAGE_INTERVAL, 0), keyed))
        got += peer.until("COMMAND_ACK", 10.0)
        assert acks(got) == [pymav.MAV_CMD_SET_MESSAGE_INTERVAL]
        assert "AUTOPILOT_VERSION" not in [m.get_type() for m in got]
    finally:
        peer.close()


NEW_KEY = hashlib.sha256(b"rotated").digest()


def setup_signing(key: bytes) -> pymav.MAVLink_message:
    stamp = int((time.time() - 1_420_070_400) * 100_000)
    return pymav.MAVLink_setup_signing_message(1, 1, list(key), stamp)


def test_a_setup_signing_signed_with_the_key_rotates_it(keyed_fleet: FleetProcess) -> None:
    peer = Peer(keyed_fleet.port(1), KEY)
    try:
        peer.send(peer.frame(pymav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)))
        peer.send(peer.frame(setup_signing(NEW_KEY), Peer.signer(None)))  # unsigned: refused
        peer.send(peer.frame(peer.command(pymav.MAV_CMD_GET_HOME_POSITION)))
        assert acks(peer.until("COMMAND_ACK", 10.0)) == [pymav.MAV_CMD_GET_HOME_POSITION]
        peer.send(peer.frame(setup_signing(NEW_KEY)))
        peer.send(peer.frame(peer.command(pymav.MAV_CMD_SET_MESSAGE_INTERVAL, 0)))  # old key
        peer.reader.signing.secret_key = NEW_KEY
        new = Peer.signer(NEW_KEY)
        peer.send(peer.frame(peer.command(pymav.MAV_CMD_REQUEST_MESSAGE, 148), new))
        got = peer.until("AUTOPILOT_VERSION", 10.0)
        assert acks(got) == [pymav.MAV_CMD_REQUEST_MESSAGE]
    finally:
        peer.close()


@pytest.mark.parametrize("accept", [False, True])
def test_an_unkeyed_fleet_takes_a_first_key_only_with_accept_signing_setup(
    tmp_path: Path, accept: bool
) -> None:
    extra = ["--accept-signing-setup"] if accept else []
    with FleetProcess.start(write_mission(tmp_path), n=1, speedup=5, extra=extra) as fleet:
        peer = Peer(fleet.port(1), None)
        if not accept:
            peer.reader.signing.secret_key = None  # unsigned answers: nothing to judge
        try:
            peer.send(peer.frame(pymav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)))
            peer.send(peer.frame(setup_signing(KEY)))
            # Unsigned after it: obeyed only by a vehicle still unkeyed.
            peer.send(peer.frame(peer.command(pymav.MAV_CMD_GET_HOME_POSITION)))
            keyed = Peer.signer(KEY)
            peer.send(peer.frame(peer.command(pymav.MAV_CMD_REQUEST_MESSAGE, 148), keyed))
            got = peer.until("AUTOPILOT_VERSION", 10.0)
            expected = [pymav.MAV_CMD_REQUEST_MESSAGE]
            if not accept:
                expected.insert(0, pymav.MAV_CMD_GET_HOME_POSITION)
            assert acks(got) == expected
            answers = [m for m in got if m.get_type() in ("COMMAND_ACK", "AUTOPILOT_VERSION")]
            assert answers and all(msg.get_signed() is accept for msg in answers)
        finally:
            peer.close()
