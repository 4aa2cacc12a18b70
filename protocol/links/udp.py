"""Asyncio UDP endpoint pumping a ``Node``: the thin I/O adapter over the sans-I/O node.

``UdpEndpoint.open(node, host, port, outputs=...)`` binds a datagram socket
(port 0 picks a free one; see ``local_address``). Every datagram received is
fed to ``node.receive_datagram`` with the source address and the clock's
time; the node's timers are served; what the node wants sent goes out at
once: unicast datagrams to their address, unaddressed ones to every peer
heard from within the node's ``peer_timeout_s`` and to every configured
output (``--out HOST:PORT``). Datagrams that do not parse are counted
(``counters.bad_datagrams``, plus the node's frame counters) and dropped; a
service raising on some input is counted (``handler_errors``) and logged,
and the endpoint keeps serving.

The clock is injectable: ``clock`` returns seconds (default
``time.monotonic``); for a simulated fleet running ``time_scale`` times
faster than the wall clock, pass a clock giving simulated seconds and that
scale, so a deadline ``d`` seconds away is slept for ``d / time_scale``
wall seconds (at most ``max_sleep_s``, so a clock that jumps is noticed).
Whoever changes the node's services outside a datagram or timer (e.g. a
vehicle step queueing telemetry) calls ``flush()`` or ``wake()``.
``close()`` (or ``async with``) stops the pump and closes the socket.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from types import TracebackType

from protocol.node import Address, Node

log = logging.getLogger(__name__)

DEFAULT_MAX_SLEEP_S = 0.05


def parse_host_port(text: str) -> Address:
    """``"127.0.0.1:14550"`` -> ``("127.0.0.1", 14550)``; raises ValueError with the text."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"expected HOST:PORT, got {text!r}")
    return host.strip("[]"), int(port)


@dataclass
class EndpointCounters:
    datagrams_received: int = 0
    datagrams_sent: int = 0
    bad_datagrams: int = 0
    """Datagrams with no usable frame (garbage, bad CRC, truncated, unknown id)."""
    send_errors: int = 0
    handler_errors: int = 0


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, endpoint: UdpEndpoint) -> None:
        self.endpoint = endpoint

    def datagram_received(self, data: bytes, addr: tuple[str | bytes, int]) -> None:
        self.endpoint._on_datagram(data, (str(addr[0]), int(addr[1])))

    def error_received(self, exc: Exception) -> None:
        self.endpoint.counters.send_errors += 1
        log.debug("udp error: %s", exc)


class UdpEndpoint:
    """One bound UDP socket serving one ``Node``; see the module docstring."""

    def __init__(
        self,
        node: Node,
        *,
        outputs: Iterable[Address] = (),
        clock: Callable[[], float] = time.monotonic,
        time_scale: float = 1.0,
        max_sleep_s: float = DEFAULT_MAX_SLEEP_S,
    ) -> None:
        if time_scale <= 0:
            raise ValueError("time_scale must be positive")
        self.node = node
        self.outputs: list[Address] = list(outputs)
        self.clock = clock
        self.time_scale = time_scale
        self.max_sleep_s = max_sleep_s
        self.counters = EndpointCounters()
        self._transport: asyncio.DatagramTransport | None = None
        self._task: asyncio.Task[None] | None = None
        self._wake = asyncio.Event()
        self._closed = False

    @classmethod
    async def open(
        cls,
        node: Node,
        host: str = "127.0.0.1",
        port: int = 0,
        *,
        outputs: Iterable[Address] = (),
        clock: Callable[[], float] = time.monotonic,
        time_scale: float = 1.0,
        max_sleep_s: float = DEFAULT_MAX_SLEEP_S,
    ) -> UdpEndpoint:
        """Bind ``host:port`` and start serving ``node``."""
        self = cls(
            node, outputs=outputs, clock=clock, time_scale=time_scale, max_sleep_s=max_sleep_s
        )
        loop = asyncio.get_running_loop()
        transport, _ = await loop.create_datagram_endpoint(
            lambda: _Protocol(self), local_addr=(host, port)
        )
        self._transport = transport
        self._task = loop.create_task(self._pump(), name=f"udp-endpoint-{node.system_id}")
        self.flush()
        return self

    @property
    def local_address(self) -> Address:
        assert self._transport is not None, "endpoint not open"
        host, port = self._transport.get_extra_info("sockname")[:2]
        return str(host), int(port)

    # -- pumping ---------------------------------------------------------------------
    def flush(self) -> None:
        """Send everything the node has queued now."""
        if self._transport is None or self._closed:
            return
        now = self.clock()
        try:
            datagrams = self.node.datagrams_to_send(now)
        except Exception:
            self.counters.handler_errors += 1
            log.exception("node failed to produce datagrams")
            return
        for data, dest in datagrams:
            if dest is None:
                for addr in self.node.broadcast_addresses(self.outputs, now):
                    self._sendto(data, addr)
            else:
                self._sendto(data, dest)

    def sendto(self, data: bytes, addr: Address) -> None:
        """Send raw bytes (already framed, or deliberately not) to ``addr``."""
        self._sendto(data, addr)

    def wake(self) -> None:
        """Re-read the node's timer (after its services changed from outside)."""
        self.flush()
        self._wake.set()

    def _sendto(self, data: bytes, addr: Address) -> None:
        assert self._transport is not None
        try:
            self._transport.sendto(data, addr)
            self.counters.datagrams_sent += 1
        except OSError as exc:
            self.counters.send_errors += 1
            log.debug("sendto %s failed: %s", addr, exc)

    def _on_datagram(self, data: bytes, addr: Address) -> None:
        self.counters.datagrams_received += 1
        node = self.node
        before_ok = node.counters.received + node.counters.dropped_by_target
        before_bad = node.counters.bad
        try:
            node.receive_datagram(data, addr, self.clock())
        except Exception:
            self.counters.handler_errors += 1
            log.exception("service failed on a datagram from %s", addr)
        if (
            node.counters.received + node.counters.dropped_by_target == before_ok
            and node.counters.bad > before_bad
        ):
            self.counters.bad_datagrams += 1
        self.flush()
        self._wake.set()

    async def _pump(self) -> None:
        while not self._closed:
            now = self.clock()
            deadline = self.node.get_timer()
            if deadline is not None and deadline <= now:
                try:
                    self.node.handle_timer(now)
                except Exception:
                    self.counters.handler_errors += 1
                    log.exception("service failed on a timer")
                self.flush()
                deadline = self.node.get_timer()
                if deadline is not None and deadline <= now:
                    await asyncio.sleep(0.001)  # a service that does not move its deadline
                    continue
            delay = self.max_sleep_s
            if deadline is not None:
                delay = min(delay, max(0.0, (deadline - now) / self.time_scale))
            self._wake.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), delay)

    # -- closing ----------------------------------------------------------------------
    async def close(self) -> None:
        """Stop the pump and close the socket (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        if self._transport is not None:
            self._transport.close()

    async def __aenter__(self) -> UdpEndpoint:
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.close()
