"""The one helper that starts `simfleet up` as a process on free loopback ports, for tests.

``FleetProcess.start(mission, n=..., speedup=...)`` runs
``python -m simfleet.cli up`` with a free ``--base-port`` (vehicle ``i`` on
``base_port + i``), waits for the ``vehicle i: udp host:port`` lines, and
keeps reading stdout and stderr in background threads. ``stop()`` sends
SIGTERM and waits; ``close()`` kills whatever is left (every process the
helper started is ended). ``Link`` is a small synchronous MAVLink 2 peer
(our own codec over a plain UDP socket) for the tests that need no
third-party tool, with a by-hand mission upload and download.
"""

from __future__ import annotations

import contextlib
import math
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from protocol.codec import Codec
from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.links.udp import free_port_block

m = mavlink
LOOPBACK = "127.0.0.1"
ROOT = Path(__file__).resolve().parents[1]

#: A mission whose only target is 424 m from vehicle 1's start: fitness > 0 at once.
NEAR_TARGET_MISSION = """\
name: near-target
origin: {lat: 55.8721, lon: -4.2882}
altitude_m: 1228.65
area: {north_m: [0, 4000], east_m: [0, 4000]}
swarm:
  size: 2
  entry: {north_m: -300, east_m: -300}
  spacing_m: 150
search:
  strategy: paper
  seed: 1
world:
  targets:
    - {north_m: 0, east_m: 0, radius_m: 250}
  obstacles:
    - {north_m: 3500, east_m: 3500, radius_m: 30}
"""


def write_mission(folder: Path, text: str = NEAR_TARGET_MISSION, name: str = "m.yaml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((LOOPBACK, 0))
        return int(s.getsockname()[1])


_ENDPOINT = re.compile(r"^vehicle (\d+): udp ([^:]+):(\d+)$")


@dataclass
class FleetProcess:
    """A running `simfleet up`; see the module docstring."""

    proc: subprocess.Popen[str]
    n: int
    base_port: int = 0
    stdout: list[str] = field(default_factory=list)
    stderr: list[str] = field(default_factory=list)
    endpoints: dict[int, tuple[str, int]] = field(default_factory=dict)
    args: list[str] = field(default_factory=list)
    _threads: list[threading.Thread] = field(default_factory=list)

    @classmethod
    def launch(cls, args: Sequence[str], n: int = 1) -> FleetProcess:
        """Start ``python -m simfleet.cli up ARGS`` (no waiting, no port chosen)."""
        proc = subprocess.Popen(
            [sys.executable, "-u", "-m", "simfleet.cli", "up", *args],
            cwd=ROOT,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self = cls(proc, n, args=list(args))
        for stream, sink in ((proc.stdout, self.stdout), (proc.stderr, self.stderr)):
            t = threading.Thread(target=_drain, args=(stream, sink), daemon=True)
            t.start()
            self._threads.append(t)
        return self

    @classmethod
    def start(
        cls,
        mission: Path,
        *,
        n: int = 1,
        speedup: float = 1.0,
        outs: Iterable[str] | None = None,
        extra: Sequence[str] = (),
        timeout_s: float = 30.0,
        ids: Sequence[int] | None = None,
    ) -> FleetProcess:
        """Start the fleet on free ports and wait until every vehicle's endpoint is printed.

        With ``ids`` the process hosts only those system ids of the mission's swarm
        (``--ids``, no ``--n``), as one part of a fleet split over processes.
        """
        out_args: list[str] = []
        # By default telemetry goes to a port nobody listens on, never to 14550.
        for out in outs if outs is not None else [f"{LOOPBACK}:{free_udp_port()}"]:
            out_args += ["--out", out]
        if ids is None:
            size_args, hosted, highest = ["--n", str(n)], n, n
        else:
            size_args = ["--ids", ",".join(str(i) for i in ids)]
            hosted, highest = len(ids), max(ids)
        for _attempt in range(5):
            base = free_port_block(highest, LOOPBACK)
            args = [
                "--mission", str(mission), *size_args, "--speedup", f"{speedup:g}",
                "--base-port", str(base), "--bind", LOOPBACK, *out_args, *extra,
            ]  # fmt: skip
            self = cls.launch(args, hosted)
            self.base_port = base
            try:
                self.wait_for_endpoints(timeout_s)
                return self
            except _PortTaken:
                self.close()
            except BaseException:
                self.close()
                raise
        raise RuntimeError("could not start simfleet up on free ports")

    def wait_for_endpoints(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while len(self.endpoints) < self.n:
            for line in list(self.stdout):
                match = _ENDPOINT.match(line)
                if match:
                    self.endpoints[int(match[1])] = (match[2], int(match[3]))
            if self.proc.poll() is not None:
                err = "".join(self.stderr)
                if "cannot open UDP" in err:
                    raise _PortTaken(err)
                raise AssertionError(f"simfleet up exited {self.proc.returncode}: {err}")
            if time.monotonic() > deadline:
                raise AssertionError(f"no endpoints in {timeout_s} s: {self.stdout} {self.stderr}")
            time.sleep(0.02)

    def restart(self, timeout_s: float = 30.0) -> FleetProcess:
        """Kill the process (SIGKILL: it says no goodbye) and start it again with the same
        arguments, so on the same ports; returns the new one, its endpoints printed."""
        self.stop(signal.SIGKILL)
        again = FleetProcess.launch(self.args, self.n)
        again.base_port = self.base_port
        try:
            again.wait_for_endpoints(timeout_s)
        except BaseException:
            again.close()
            raise
        return again

    def port(self, sysid: int) -> int:
        return self.endpoints[sysid][1]

    def wait_for_line(self, pattern: str, timeout_s: float, after: int = 0) -> str:
        """The first stdout line from index ``after`` on matching the regex ``pattern``."""
        regex = re.compile(pattern)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for line in self.stdout[after:]:
                if regex.search(line):
                    return line
            time.sleep(0.05)
        raise AssertionError(f"no line matching {pattern!r} in {timeout_s} s: {self.stdout}")

    def stop(self, sig: int = signal.SIGTERM, timeout_s: float = 10.0) -> int:
        """Send ``sig`` and wait for the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        rc = self.proc.wait(timeout_s)
        for t in self._threads:
            t.join(2.0)
        return rc

    def close(self) -> None:
        """End the process whatever its state (idempotent)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(5.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5.0)
        for t in self._threads:
            t.join(2.0)

    def __enter__(self) -> FleetProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _PortTaken(Exception):
    pass


def _drain(stream: Any, sink: list[str]) -> None:
    for line in stream:
        sink.append(line.rstrip("\n"))


class Link:
    """A synchronous MAVLink 2 peer (system 255, component 190) talking to one UDP port."""

    def __init__(self, port: int, system_id: int = 255, component_id: int = 190) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((LOOPBACK, 0))
        self.dest = (LOOPBACK, port)
        self.codec = Codec(system_id, component_id)
        self.received: list[tuple[float, MAVLinkMessage]] = []

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> Link:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def send(self, msg: MAVLinkMessage) -> None:
        self.sock.sendto(self.codec.encode(msg), self.dest)

    def hello(self) -> None:
        """A GCS heartbeat, so the vehicle starts answering us."""
        self.send(m.MAVLink_heartbeat_message(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))

    def poll(self, timeout_s: float) -> list[MAVLinkMessage]:
        """Messages received within ``timeout_s`` (at least one datagram waited for)."""
        self.sock.settimeout(max(timeout_s, 1e-3))
        out: list[MAVLinkMessage] = []
        try:
            data = self.sock.recv(65535)
        except (TimeoutError, ConnectionRefusedError):
            return out
        now = time.monotonic()
        out.extend(self.codec.decode_datagram(data))
        self.sock.setblocking(False)
        while True:
            try:
                data = self.sock.recv(65535)
            except (BlockingIOError, ConnectionRefusedError):
                break
            out.extend(self.codec.decode_datagram(data))
        self.received.extend((now, msg) for msg in out)
        return out

    def wait(
        self,
        msg_type: str,
        pred: Callable[[Any], bool] = lambda _msg: True,
        timeout_s: float = 5.0,
        resend: Callable[[], None] | None = None,
    ) -> Any:
        """The first ``msg_type`` message satisfying ``pred``; ``resend`` is called every 0.5 s."""
        deadline = time.monotonic() + timeout_s
        next_resend = 0.0
        while True:
            now = time.monotonic()
            if now > deadline:
                raise AssertionError(f"no {msg_type} in {timeout_s} s")
            if resend is not None and now >= next_resend:
                resend()
                next_resend = now + 0.5
            for msg in self.poll(min(0.1, deadline - now)):
                if msg.get_type() == msg_type and pred(msg):
                    return msg

    def collect(self, duration_s: float) -> list[tuple[float, MAVLinkMessage]]:
        """Everything received for ``duration_s`` wall seconds, with receive times."""
        start = len(self.received)
        deadline = time.monotonic() + duration_s
        while (left := deadline - time.monotonic()) > 0:
            self.poll(min(left, 0.1))
        return self.received[start:]

    # -- mission transfer by hand ------------------------------------------------------
    def upload(self, target: int, items: Sequence[MAVLinkMessage], timeout_s: float = 10.0) -> int:
        """Upload MISSION_ITEM_INTs; returns the MISSION_ACK type."""
        count = m.MAVLink_mission_count_message(target, 1, len(items), 0)
        self.send(count)
        deadline = time.monotonic() + timeout_s
        last_sent = time.monotonic()
        while time.monotonic() < deadline:
            for msg in self.poll(0.1):
                kind = msg.get_type()
                if getattr(msg, "target_system", self.codec.system_id) != self.codec.system_id:
                    continue
                if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                    self.send(items[msg.seq])
                    last_sent = time.monotonic()
                elif kind == "MISSION_ACK":
                    return int(msg.type)
            if time.monotonic() - last_sent > 1.5:
                self.send(count)
                last_sent = time.monotonic()
        raise AssertionError("mission upload did not finish")

    def download(self, target: int, timeout_s: float = 10.0) -> list[Any]:
        """Download the mission: the list of MISSION_ITEM_INT messages."""
        deadline = time.monotonic() + timeout_s

        def request_list() -> None:
            self.send(m.MAVLink_mission_request_list_message(target, 1, 0))

        count = self.wait("MISSION_COUNT", timeout_s=timeout_s, resend=request_list).count
        items: list[Any] = []
        while len(items) < count:
            seq = len(items)

            def request(seq: int = seq) -> None:
                self.send(m.MAVLink_mission_request_int_message(target, 1, seq, 0))

            left = deadline - time.monotonic()
            items.append(
                self.wait("MISSION_ITEM_INT", lambda msg, s=seq: msg.seq == s, left, request)
            )
        self.send(m.MAVLink_mission_ack_message(target, 1, m.MAV_MISSION_ACCEPTED, 0))
        return items


def waypoint(target: int, seq: int, lat_e7: int, lon_e7: int, alt_m: float = 1228.65) -> Any:
    """A NAV_WAYPOINT item in GLOBAL_RELATIVE_ALT_INT, acceptance radius 200 m."""
    return m.MAVLink_mission_item_int_message(
        target, 1, seq, m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, m.MAV_CMD_NAV_WAYPOINT,
        int(seq == 0), 1, 0.0, 200.0, 0.0, math.nan, lat_e7, lon_e7, alt_m, 0,
    )  # fmt: skip


def kill_all(procs: Iterable[FleetProcess]) -> None:
    for p in procs:
        with contextlib.suppress(Exception):
            p.close()
