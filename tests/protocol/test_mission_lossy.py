"""Mission upload and download over the in-memory lockstep link with loss, duplication,
reordering and latency: 200 items, 50 seeds, exact items at the end.

At 20 % loss each way a request/answer round trip fails 36 % of the time, so
the client's default 5 retries per item (6 tries) are spent on one of 200
items in roughly a third of the transfers (measured: 27 of 50 seeds fail with
the defaults). The exactness test therefore gives the client 15 retries (the
vehicle waits 5 s of silence of the GCS before it gives up, whatever the number
of re-sends); the defaults are held to the weaker promise that every transfer
ends, once, and never leaves a partial mission on the vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass

import pytest
from test_mission_harness import make_items

from protocol.links.lockstep import LinkProfile, LockstepNetwork
from protocol.mission_client import MissionClient, MissionResult, TransferDone
from protocol.mission_items import MissionItem
from protocol.mission_server import MissionServer
from protocol.node import Node

GCS_ADDR = ("127.0.0.1", 14550)
VEHICLE_ADDR = ("127.0.0.1", 14601)
LOSSY = LinkProfile(
    loss=0.2, duplicate=0.1, reorder=0.1, latency_s=0.005, jitter_s=0.005, reorder_delay_s=0.05
)
ITEMS = make_items(200)


@dataclass
class Rig:
    net: LockstepNetwork
    client: MissionClient
    server: MissionServer
    done: list[TransferDone]

    def run(self, start: int, limit_s: float = 900.0) -> TransferDone:
        """Run until the operation ``start`` returned ends; return its TransferDone."""

        def finished() -> bool:
            self.done.extend(e for e in self.client.take_events() if isinstance(e, TransferDone))
            return any(d.token == start for d in self.done)

        assert self.net.run_until(finished, self.net.now_s + limit_s, step_s=0.5)
        (result,) = [d for d in self.done if d.token == start]
        return result


def rig(seed: int, retries: int, profile: LinkProfile = LOSSY) -> Rig:
    net = LockstepNetwork(seed)
    client = MissionClient(1, 1, own_system_id=245, own_component_id=190, retries=retries)
    server = MissionServer(1, 1)
    net.attach(Node(245, 190, [client]), GCS_ADDR, outputs=[VEHICLE_ADDR])
    net.attach(Node(1, 1, [server]), VEHICLE_ADDR)
    net.set_profile(GCS_ADDR, VEHICLE_ADDR, profile)
    return Rig(net, client, server, [])


@pytest.mark.parametrize("seed", range(50))
def test_200_item_mission_round_trips_exactly_over_a_lossy_reordering_link(seed: int) -> None:
    r = rig(seed, retries=15)
    up = r.run(r.client.upload(ITEMS, r.net.now_s))
    assert up.result is MissionResult.SUCCESS
    assert r.server.items == tuple(ITEMS)
    down = r.run(r.client.download(r.net.now_s))
    assert down.result is MissionResult.SUCCESS
    assert down.items == tuple(ITEMS)
    counters = r.net.counters
    assert counters.lost > 0 and counters.duplicated > 0 and counters.reordered > 0


@pytest.mark.parametrize("seed", range(10))
def test_with_default_retries_every_transfer_ends_once_and_never_half_stores(seed: int) -> None:
    r = rig(seed, retries=5)
    old = tuple(make_items(3))
    assert r.server.load(old) == 0
    up = r.run(r.client.upload(ITEMS, r.net.now_s))
    r.net.run_for(r.server.upload_timeout_s + 1.0)  # the vehicle gives up too, if it will
    assert r.server.items in (old, tuple(ITEMS))  # never a partial mission
    if up.ok:
        assert r.server.items == tuple(ITEMS)
    assert not r.server.uploading
    down = r.run(r.client.download(r.net.now_s))
    if down.ok:
        assert down.items == r.server.items
    assert [d.token for d in r.done] == [up.token, down.token]


def test_upload_and_download_over_a_clean_link_need_no_resends() -> None:
    r = rig(0, retries=5, profile=LinkProfile(latency_s=0.01))
    up = r.run(r.client.upload(ITEMS, 0.0))
    down = r.run(r.client.download(r.net.now_s))
    assert up.ok and down.ok and down.items == tuple(ITEMS)
    assert up.resends == down.resends == 0 and r.server.stats["requests_resent"] == 0
    # Two transfers of 201 round trips of 20 ms, plus the 0.5 s steps of the run.
    assert r.net.now_s <= 2 * 201 * 0.02 + 2 * 0.5


def test_items_keep_their_exact_bits_through_the_link() -> None:
    odd = [
        MissionItem(0, current=1, param1=1e-30, param3=-0.0, param4=float("nan"), x=1, y=-1, z=3.3),
        MissionItem(1, param2=123456.789, x=-900000000, y=1800000000, z=-1e10),
    ]
    r = rig(7, retries=15)
    assert r.run(r.client.upload(odd, 0.0)).ok
    down = r.run(r.client.download(r.net.now_s))
    assert down.ok and down.items == tuple(odd)
