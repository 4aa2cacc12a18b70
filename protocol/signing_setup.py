"""SETUP_SIGNING on a vehicle: change the key, disable signing, or (if allowed) take a first key.

A keyed node hands its services only frames signed with its current key, so
a SETUP_SIGNING that reaches ``SigningSetupServer`` on a keyed node was signed
with that key: it is obeyed. A new key replaces the session (its stamps
continue above both the old session's last stamp and the message's
``initial_timestamp``); an all-zero key with a zero timestamp switches
signing off (the spec's way to disable it). An unkeyed node refuses the
message unless ``accept_unkeyed`` (``simfleet up --accept-signing-setup``):
trust on first use, the operator's explicit choice. Refusals are counted
(``refused``). Events carry no key.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from protocol.dialect_module import MAVLinkMessage
from protocol.node import Node
from protocol.service import Microservice
from protocol.signing import KEY_LEN, SigningKey, SigningSession


@dataclass(frozen=True)
class SigningSetUp:
    """Event: signing was switched on with a new key (``enabled``) or off, by ``system_id``."""

    by_system_id: int
    enabled: bool
    now_s: float


class SigningSetupServer(Microservice):
    """Applies SETUP_SIGNING to ``node`` (see the module docstring).

    Parameters
    ----------
    node
        The node whose signing the message changes.
    wall_clock
        Unix seconds for the new session's stamps (``time.time`` on UDP).
    accept_unkeyed
        Whether an unkeyed node takes a first key from an unsigned message.
    """

    def __init__(
        self,
        node: Node,
        wall_clock: Callable[[], float] | None,
        *,
        accept_unkeyed: bool = False,
    ) -> None:
        super().__init__()
        self.node = node
        self.wall_clock = wall_clock
        self.accept_unkeyed = accept_unkeyed
        self.refused = 0

    def handle_setup_signing(self, msg: MAVLinkMessage, now_s: float) -> None:
        current = self.node.signing
        if current is None and not self.accept_unkeyed:
            self.refused += 1
            return
        secret = bytes(msg.secret_key)
        stamp = int(msg.initial_timestamp)
        if len(secret) != KEY_LEN:
            self.refused += 1
            return
        if stamp == 0 and not any(secret):
            self.node.use_signing(None)
            self._emit(SigningSetUp(msg.get_srcSystem(), False, now_s))
            return
        last = max(stamp, 0 if current is None else current.last_stamp)
        session = SigningSession(SigningKey(secret), last_stamp=last)
        self.node.use_signing(session, self.wall_clock)
        self._emit(SigningSetUp(msg.get_srcSystem(), True, now_s))
