"""`simfleet up` on the wire: is every vehicle's 10 Hz position stream on time?

Part 1: `simfleet up --n N --speedup 1 --out 127.0.0.1:<ours>` for growing N;
a listener bound here receives everything for ``--seconds`` wall seconds
(after a warm-up) and, per vehicle, counts GLOBAL_POSITION_INT (achieved
rate) and the lag: receive wall time minus ``time_boot_ms``, relative to the
smallest such offset of that vehicle (so a constant clock offset drops out;
what remains is how late a message arrives against the vehicle's own
schedule; `simfleet up` stamps each message with its scheduled time, so
this is all of its lateness). A stream is on time when its rate is >= 9.5 Hz
and its p99 lag is under one period (100 ms).

Part 2: 4 vehicles at growing speedups: the achieved speedup is the span of
``time_boot_ms`` over the wall span at the listener.

Baseline in the same run: the same FleetHost stepped in-process with no
network (simulated seconds per wall second).

Run: ``python bench/bench_fleet_up.py [--sizes 1,50,100,200] [--speedups 10,50,100,200,400]``.
Exit status 1 if a target is missed (200 vehicles on time at speedup 1; 4 at >= 100x).
"""

from __future__ import annotations

import argparse
import socket
import struct
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from protocol.mission_file import load_mission  # noqa: E402
from simfleet.fleet_host import FleetHost  # noqa: E402
from tests.fleet_process import FleetProcess, write_mission  # noqa: E402

GPI = 33  # GLOBAL_POSITION_INT
MISSION = ROOT / "missions" / "paper.yaml"


def listen(sock: socket.socket, seconds: float) -> list[tuple[int, float, int]]:
    """(sysid, receive wall s, time_boot_ms) of every GLOBAL_POSITION_INT for ``seconds``."""
    out: list[tuple[int, float, int]] = []
    deadline = time.monotonic() + seconds
    sock.settimeout(0.05)
    while time.monotonic() < deadline:
        try:
            data = sock.recv(2048)
        except TimeoutError:
            continue
        now = time.monotonic()
        # MAVLink 2: 0xFD len incompat compat seq sysid compid msgid(3) payload...
        if len(data) >= 14 and data[0] == 0xFD and data[7] == GPI and data[8] == 0 == data[9]:
            out.append((data[5], now, struct.unpack_from("<I", data, 10)[0]))
    return out


def open_listener() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    sock.bind(("127.0.0.1", 0))
    return sock


def run_fleet(
    mission: Path, n: int, speedup: float, warmup_s: float, seconds: float
) -> list[tuple[int, float, int]]:
    sock = open_listener()
    try:
        out = f"127.0.0.1:{sock.getsockname()[1]}"
        with FleetProcess.start(mission, n=n, speedup=speedup, outs=[out], timeout_s=60) as fleet:
            listen(sock, warmup_s)
            got = listen(sock, seconds)
            fleet.stop()
        return got
    finally:
        sock.close()


def stream_stats(got: list[tuple[int, float, int]], n: int, seconds: float) -> dict[str, float]:
    rates, p99s, maxes = [], [], []
    by: dict[int, list[tuple[float, int]]] = {}
    for sysid, wall, t_ms in got:
        by.setdefault(sysid, []).append((wall, t_ms))
    for sysid in range(1, n + 1):
        rows = by.get(sysid, [])
        rates.append(len(rows) / seconds)
        if not rows:
            p99s.append(np.inf)
            maxes.append(np.inf)
            continue
        arr = np.array(rows)
        offset = arr[:, 0] - arr[:, 1] / 1000.0
        lag = offset - offset.min()
        p99s.append(float(np.percentile(lag, 99)))
        maxes.append(float(lag.max()))
    on_time = sum(1 for r, p in zip(rates, p99s, strict=True) if r >= 9.5 and p < 0.1)
    return {
        "min_rate": min(rates), "mean_rate": float(np.mean(rates)),
        "p99_lag_ms": 1000 * max(p99s), "max_lag_ms": 1000 * max(maxes), "on_time": on_time,
    }  # fmt: skip


def baseline_rtf(mission: Path, n: int, sim_s: float) -> float:
    """Simulated s per wall s of the same FleetHost stepped with no network."""
    host = FleetHost(load_mission(mission), n)
    host.advance_to(2.0)  # warm-up (compiled kernels)
    t0, s0 = time.perf_counter(), host.time_s
    host.advance_to(s0 + sim_s)
    return (host.time_s - s0) / (time.perf_counter() - t0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="1,50,100,200")
    parser.add_argument("--speedups", default="10,50,100,200,400")
    parser.add_argument("--seconds", type=float, default=5.0)
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="bench-fleet-up-"))
    mission = write_mission(folder, MISSION.read_text())
    ok = True
    print("## speedup 1, growing N (10 Hz GLOBAL_POSITION_INT per vehicle)")
    print("| vehicles | on time | min rate Hz | mean rate Hz | worst p99 lag ms | max lag ms "
          "| no-network RTF |")  # fmt: skip
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for n in (int(x) for x in args.sizes.split(",")):
        got = run_fleet(mission, n, 1.0, 2.0, args.seconds)
        s = stream_stats(got, n, args.seconds)
        rtf = baseline_rtf(mission, n, 20.0)
        row = (f"| {n} | {s['on_time']}/{n} | {s['min_rate']:.1f} | {s['mean_rate']:.1f} | "
               f"{s['p99_lag_ms']:.0f} | {s['max_lag_ms']:.0f} | {rtf:.0f}x |")  # fmt: skip
        print(row, flush=True)
        if n >= 200 and s["on_time"] < n:
            ok = False
    print()
    print("## 4 vehicles, growing speedup")
    print("| requested | achieved (time_boot_ms / wall) | GPI rate per vehicle, msgs per wall s |")
    print("| ---: | ---: | ---: |")
    best = 0.0
    for k in (float(x) for x in args.speedups.split(",")):
        got = run_fleet(mission, 4, k, 1.0, 3.0)
        rows = [(w, t) for sysid, w, t in got if sysid == 1]
        achieved = 0.0
        if len(rows) > 1:
            achieved = (rows[-1][1] - rows[0][1]) / 1000.0 / (rows[-1][0] - rows[0][0])
        per_vehicle = len(got) / 4 / 3.0
        print(f"| {k:g}x | {achieved:.1f}x | {per_vehicle:.0f} |", flush=True)
        if achieved >= 0.95 * k:
            best = max(best, k)
    print(f"\nhighest speedup sustained (>= 95 % of requested) with 4 vehicles: {best:g}x; "
          f"no-network RTF of 4 vehicles: {baseline_rtf(mission, 4, 200.0):.0f}x")  # fmt: skip
    if best < 100:
        ok = False
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
