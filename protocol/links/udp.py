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

Many nodes in one process (a simulated fleet): an ``EndpointGroup`` opens
one socket per node but runs no task per node. Its endpoints only receive
(and flush what a datagram's answer queued); the group's owner runs the one
timer loop: ``serve(until_s)`` serves every node's timers due by then, each
deadline at its own time (so a stream served late still yields every
message of its rate, with its own timestamp), flushes, and returns the
earliest next deadline; ``sleep(delay_wall_s)`` waits, cut short by
``wake()`` or by a datagram that moved a node's deadline earlier than the
planned wake-up. Catch-up is bounded: a deadline more than
``max_catch_up_wall_s`` (wall seconds, times ``time_scale`` in the clock's
seconds) before ``until_s`` is served at the edge of that window, so what is
older is dropped by the services' own no-burst rules.

A faulty link: with an ``impairment`` (:class:`~protocol.links.impairment.Impairment`
and its profile) every datagram the endpoint sends, and every one it
receives, meets its seeded fate: lost, or handed on once or twice, each copy
after its delay (wall seconds, as a real network's; held in the event loop's
timers). So one impaired side impairs both directions of each of its links.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import socket
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from types import TracebackType

from protocol.links.impairment import Impairment
from protocol.node import Address, Node

log = logging.getLogger(__name__)

DEFAULT_MAX_SLEEP_S = 0.05
#: An ``EndpointGroup`` catches up on deadlines at most this many wall seconds old.
DEFAULT_MAX_CATCH_UP_WALL_S = 0.25
#: Receive buffer asked of the kernel per socket, bytes (Linux grants up to rmem_max).
RECEIVE_BUFFER_BYTES = 4 * 1024 * 1024
#: Datagrams read in one go when the socket is readable (then other work gets its turn).
MAX_DATAGRAMS_PER_READ = 64
#: The largest UDP payload.
MAX_DATAGRAM_BYTES = 65_535


def free_port_block(count: int, host: str = "127.0.0.1") -> int:
    """A base port P with P+1..P+count free for UDP right now (best effort)."""
    for _ in range(100):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.bind((host, 0))
            base = probe.getsockname()[1]
        if base + count > 65535:
            continue
        sockets = []
        try:
            for i in range(1, count + 1):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                sockets.append(s)
                s.bind((host, base + i))
            return base
        except OSError:
            continue
        finally:
            for s in sockets:
                s.close()
    raise OSError(f"no block of {count} free UDP ports on {host}")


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
        endpoint = self.endpoint
        endpoint._received(data, addr)
        # The transport reads one datagram per wake-up of the event loop; a fleet's
        # telemetry comes in thousands a second, and the loop's round per datagram
        # cost the station as much as decoding it. What else is waiting is read now,
        # and the timers looked at once for the lot.
        sock = endpoint._sock
        try:
            for _ in range(MAX_DATAGRAMS_PER_READ - 1):
                if sock is None or endpoint._closed:
                    return
                try:
                    data, addr = sock.recvfrom(MAX_DATAGRAM_BYTES)
                except (BlockingIOError, InterruptedError):
                    return
                except OSError as exc:
                    self.error_received(exc)
                    return
                endpoint._received(data, addr)
        finally:
            endpoint._timers_changed()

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
        group: EndpointGroup | None = None,
        impairment: Impairment | None = None,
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
        self._sock: socket.socket | None = None
        self._task: asyncio.Task[None] | None = None
        self._sleeper = _Sleeper()
        self._closed = False
        self.group = group
        """The group serving this endpoint's timers (None: its own pump task)."""
        self.impairment = impairment
        """What the link does to each datagram sent and received (None: nothing)."""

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
        impairment: Impairment | None = None,
    ) -> UdpEndpoint:
        """Bind ``host:port`` and start serving ``node``."""
        self = cls(
            node,
            outputs=outputs,
            clock=clock,
            time_scale=time_scale,
            max_sleep_s=max_sleep_s,
            impairment=impairment,
        )
        await self._bind(host, port)
        self._task = asyncio.get_running_loop().create_task(
            self._pump(), name=f"udp-endpoint-{node.system_id}"
        )
        self.flush()
        return self

    async def _bind(self, host: str, port: int) -> None:
        loop = asyncio.get_running_loop()
        family, type_, proto, _, sockaddr = (
            await loop.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
        )[0]
        sock = socket.socket(family, type_, proto)
        try:
            sock.setblocking(False)
            # A fleet sends each step's telemetry as one burst (200 vehicles: about 2000
            # datagrams at once); the default receive buffer (208 KiB) overflowed and the
            # kernel dropped 5 % of the readings. The kernel caps the request at rmem_max.
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
            sock.bind(sockaddr)
            transport, _ = await loop.create_datagram_endpoint(lambda: _Protocol(self), sock=sock)
        except BaseException:
            sock.close()
            raise
        self._transport = transport
        # Sends go straight to the socket while the transport has nothing buffered
        # (the transport's own sendto checks cost a tenth of a send).
        self._sock = sock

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
        if not datagrams:
            return
        everyone: list[Address] | None = None
        send = self._sendto if self.impairment is None else self._send_impaired
        for data, dest in datagrams:
            if dest is None:
                if everyone is None:
                    everyone = self.node.broadcast_addresses(self.outputs, now)
                for addr in everyone:
                    send(data, addr)
            else:
                send(data, dest)

    def sendto(self, data: bytes, addr: Address) -> None:
        """Send raw bytes (already framed, or deliberately not) to ``addr``."""
        if self.impairment is None:
            self._sendto(data, addr)
        else:
            self._send_impaired(data, addr)

    def wake(self) -> None:
        """Re-read the node's timer (after its services changed from outside)."""
        self.flush()
        if self.group is not None:
            self.group._deadline_changed(self.node)
        else:
            self._sleeper.wake()

    def _send_impaired(self, data: bytes, addr: Address) -> None:
        self._impaired(self._sendto, data, addr)

    def _impaired(
        self, deliver: Callable[[bytes, Address], None], data: bytes, addr: Address
    ) -> None:
        """Hand ``data`` to ``deliver`` as the impairment says: never, now or later."""
        assert self.impairment is not None
        for delay_s in self.impairment.delays_s():
            if delay_s <= 0.0:
                deliver(data, addr)
            else:
                asyncio.get_running_loop().call_later(
                    delay_s, self._deliver_late, deliver, data, addr
                )

    def _deliver_late(
        self, deliver: Callable[[bytes, Address], None], data: bytes, addr: Address
    ) -> None:
        if not self._closed:
            deliver(data, addr)

    def _sendto(self, data: bytes, addr: Address) -> None:
        transport = self._transport
        assert transport is not None and self._sock is not None
        try:
            # (asyncio's datagram transports have it; typeshed's DatagramTransport not)
            if transport.get_write_buffer_size():  # type: ignore[attr-defined]
                transport.sendto(data, addr)  # keep the order behind what is buffered
            else:
                self._sock.sendto(data, addr)
            self.counters.datagrams_sent += 1
        except (BlockingIOError, InterruptedError):
            transport.sendto(data, addr)  # socket buffer full: the transport queues it
            self.counters.datagrams_sent += 1
        except OSError as exc:
            self.counters.send_errors += 1
            log.debug("sendto %s failed: %s", addr, exc)

    def _received(self, data: bytes, addr: tuple[str | bytes, int]) -> None:
        self.counters.datagrams_received += 1
        source = (str(addr[0]), int(addr[1]))
        if self.impairment is None:
            self._on_datagram(data, source)
        else:
            self._impaired(self._on_impaired_datagram, data, source)

    def _on_impaired_datagram(self, data: bytes, addr: Address) -> None:
        self._on_datagram(data, addr)
        self._timers_changed()  # (one delivered late comes alone)

    def _on_datagram(self, data: bytes, addr: Address) -> None:
        node = self.node
        frames = node.counters
        before_ok = frames.received + frames.dropped_by_target + frames.ignored
        before_bad = frames.bad
        try:
            node.receive_datagram(data, addr, self.clock())
        except Exception:
            self.counters.handler_errors += 1
            log.exception("service failed on a datagram from %s", addr)
        if (
            frames.received + frames.dropped_by_target + frames.ignored == before_ok
            and frames.bad > before_bad
        ):
            self.counters.bad_datagrams += 1
        self.flush()

    def _timers_changed(self) -> None:
        """Wake the timer loop if what came moved a deadline before the one it waits for.

        Only then: at a fleet's telemetry rate, waking it for every datagram cost a
        third of the station's time.
        """
        if self.group is not None:
            self.group._deadline_changed(self.node)
        elif self._sleeper.sleeping:
            self._sleeper.deadline_changed(self.node.get_timer())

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
            await self._sleeper.sleep(delay, deadline)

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


class EndpointGroup:
    """UDP endpoints of many nodes, their timers served by one loop; see the module docstring.

    ``clock``, ``time_scale`` and ``impairment`` as for ``UdpEndpoint`` (shared by
    every member: one seeded draw sequence for the whole group).
    """

    def __init__(
        self,
        *,
        clock: Callable[[], float] = time.monotonic,
        time_scale: float = 1.0,
        max_catch_up_wall_s: float = DEFAULT_MAX_CATCH_UP_WALL_S,
        max_rounds: int = 1000,
        impairment: Impairment | None = None,
    ) -> None:
        if time_scale <= 0:
            raise ValueError("time_scale must be positive")
        self.impairment = impairment
        self.clock = clock
        self.time_scale = time_scale
        self.catch_up_s = max_catch_up_wall_s * time_scale
        self.max_rounds = max_rounds
        self.endpoints: list[UdpEndpoint] = []
        self._sleeper = _Sleeper()
        self._closed = False

    async def open(
        self, node: Node, host: str = "127.0.0.1", port: int = 0, *, outputs: Iterable[Address] = ()
    ) -> UdpEndpoint:
        """Bind ``host:port`` for ``node``; its timers are served by ``serve``."""
        ep = UdpEndpoint(
            node,
            outputs=outputs,
            clock=self.clock,
            time_scale=self.time_scale,
            group=self,
            impairment=self.impairment,
        )
        await ep._bind(host, port)
        self.endpoints.append(ep)
        ep.flush()
        return ep

    # -- the one timer loop's steps ------------------------------------------------
    def serve(self, until_s: float, *, before: bool = False) -> float | None:
        """Serve every deadline ``<= until_s`` (``< until_s`` if ``before``), each at its time.

        Flushes each node served; returns the earliest deadline left (None: none).
        """
        floor_s = until_s - self.catch_up_s
        best: float | None = None
        for ep in self.endpoints:
            node = ep.node
            deadline = node.get_timer()
            served = 0
            while (
                deadline is not None
                and (deadline < until_s if before else deadline <= until_s)
                and served < self.max_rounds
            ):
                try:
                    node.handle_timer(max(deadline, floor_s))
                except Exception:
                    ep.counters.handler_errors += 1
                    log.exception("service failed on a timer")
                    break
                served += 1
                deadline = node.get_timer()
            if served:
                ep.flush()
            if deadline is not None and (best is None or deadline < best):
                best = deadline
        return best

    def flush(self) -> None:
        """Send everything every node has queued (after a change from outside)."""
        for ep in self.endpoints:
            ep.flush()

    async def sleep(self, delay_wall_s: float, until_s: float | None = None) -> None:
        """Wait ``delay_wall_s`` wall seconds, or less if woken.

        ``until_s`` is the deadline (clock seconds) the wait is for: a datagram that
        moves a node's deadline earlier than that ends the wait.
        """
        if not self._closed:
            await self._sleeper.sleep(delay_wall_s, until_s)

    def wake(self) -> None:
        """End the current ``sleep`` now."""
        self._sleeper.wake()

    def _deadline_changed(self, node: Node) -> None:
        if self._sleeper.sleeping:
            self._sleeper.deadline_changed(node.get_timer())

    async def close(self) -> None:
        """Close every endpoint (idempotent)."""
        self._closed = True
        self.wake()
        for ep in self.endpoints:
            await ep.close()


class _Sleeper:
    """A timer loop's wait: ended early by ``wake()``, or by a deadline earlier than its own."""

    def __init__(self) -> None:
        self._waiter: asyncio.Future[None] | None = None
        self._until_s: float | None = None

    @property
    def sleeping(self) -> bool:
        return self._waiter is not None

    async def sleep(self, delay_wall_s: float, until_s: float | None) -> None:
        """Wait ``delay_wall_s`` wall seconds for the deadline ``until_s`` (None: no deadline)."""
        loop = asyncio.get_running_loop()
        waiter: asyncio.Future[None] = loop.create_future()
        self._waiter, self._until_s = waiter, until_s
        handle = loop.call_later(max(0.0, delay_wall_s), _resolve, waiter)
        try:
            await waiter
        finally:
            handle.cancel()
            self._waiter = self._until_s = None

    def wake(self) -> None:
        if self._waiter is not None:
            _resolve(self._waiter)

    def deadline_changed(self, deadline_s: float | None) -> None:
        """A node's deadline is now ``deadline_s``: wake if it comes before the wait's."""
        if (
            self._waiter is not None
            and deadline_s is not None
            and (self._until_s is None or deadline_s < self._until_s)
        ):
            _resolve(self._waiter)


def _resolve(waiter: asyncio.Future[None]) -> None:
    if not waiter.done():
        waiter.set_result(None)
