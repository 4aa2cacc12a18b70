"""One :class:`~protocol.mission_client.MissionClient` per vehicle, hosted as one service.

A ground station with a client per vehicle of a big fleet, each a service of its node,
pays for all of them on every datagram: the node asks every service for its timer and
its outbox, and gives each a look at every mission message (MISSION_CURRENT comes from
every vehicle once a second). :class:`MissionClientPool` is one service in their place:
a mission message goes to the client of the system that sent it (the only one that
acts on it), and only the clients with an operation in progress are asked for their
timers. What the clients send is queued in the pool's outbox, and what they raise in
its events as ``(system_id, event)``, in the order it arose.
"""

from __future__ import annotations

from collections.abc import Sequence

from protocol.dialect_module import MAVLinkMessage, mavlink
from protocol.mission_client import MISSION, MissionClient
from protocol.mission_items import MissionItem
from protocol.service import Microservice


class MissionClientPool(Microservice):
    """The mission clients of a station, one per target system (component 1).

    Parameters
    ----------
    own_system_id, own_component_id : int
        The station's ids, which the clients address their messages from.
    """

    def __init__(self, own_system_id: int, own_component_id: int) -> None:
        super().__init__()
        self.own_system_id = own_system_id
        self.own_component_id = own_component_id
        self.clients: dict[int, MissionClient] = {}
        #: The clients with an operation in progress (a timer), by system id.
        self._busy: dict[int, MissionClient] = {}
        # The node dispatches by ``handle_<type>``: the pool takes the types a client does.
        for name in dir(MissionClient):
            if name.startswith("handle_mission_"):
                setattr(self, name, self._to_client)

    def add(self, system_id: int) -> MissionClient:
        """A client for vehicle ``system_id`` (the one there is, if added before)."""
        client = self.clients.get(system_id)
        if client is None:
            client = self.clients[system_id] = MissionClient(
                system_id,
                own_system_id=self.own_system_id,
                own_component_id=self.own_component_id,
            )
        return client

    def upload(
        self,
        system_id: int,
        items: Sequence[MissionItem],
        now_s: float,
        *,
        mission_type: int = MISSION,
    ) -> int:
        """Queue an upload to vehicle ``system_id``; returns its TransferDone's token."""
        client = self.clients[system_id]
        token = client.upload(items, now_s, mission_type=mission_type)
        self._after(system_id, client)
        return token

    def download(self, system_id: int, now_s: float, *, mission_type: int = MISSION) -> int:
        """Queue a download from vehicle ``system_id``; returns its TransferDone's token."""
        client = self.clients[system_id]
        token = client.download(now_s, mission_type=mission_type)
        self._after(system_id, client)
        return token

    def _to_client(self, msg: MAVLinkMessage, now_s: float) -> None:
        if msg.get_srcComponent() != mavlink.MAV_COMP_ID_AUTOPILOT1:
            return
        system_id = msg.get_srcSystem()
        client = self.clients.get(system_id)
        if client is not None:
            client.handle_message(msg, now_s)
            self._after(system_id, client)

    def get_timer(self) -> float | None:
        deadlines = [d for c in self._busy.values() if (d := c.get_timer()) is not None]
        return min(deadlines, default=None)

    def handle_timer(self, now_s: float) -> None:
        for system_id, client in list(self._busy.items()):
            deadline = client.get_timer()
            if deadline is not None and deadline <= now_s:
                client.handle_timer(now_s)
            self._after(system_id, client)

    def _after(self, system_id: int, client: MissionClient) -> None:
        """Take what the client queued and raised; note whether it waits on a timer."""
        self._outbox += client.take_messages()
        if client.has_events:
            self._events += [(system_id, event) for event in client.take_events()]
        if client.get_timer() is None:
            self._busy.pop(system_id, None)
        else:
            self._busy[system_id] = client
