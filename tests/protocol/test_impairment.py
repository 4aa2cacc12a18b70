"""The seeded impairment model both links share: determinism, rates, delay bounds, options."""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.links.impairment import MAX_DELAY_S, PERFECT, Impairment, LinkProfile
from protocol.links.options import (
    LinkOptionError,
    add_link_options,
    link_arguments,
    link_profile,
)

probabilities = st.floats(0.0, 1.0)
delays_s = st.floats(0.0, MAX_DELAY_S)
profiles = st.builds(
    LinkProfile,
    loss=probabilities,
    duplicate=probabilities,
    reorder=probabilities,
    latency_s=delays_s,
    jitter_s=delays_s,
    reorder_delay_s=delays_s,
)


@given(profiles, st.integers(0, 2**32 - 1))
@settings(max_examples=50)
def test_the_same_seed_gives_every_datagram_the_same_fate(profile: LinkProfile, seed: int) -> None:
    a, b = Impairment(seed, profile), Impairment(seed, profile)
    assert [a.delays_s() for _ in range(200)] == [b.delays_s() for _ in range(200)]
    assert a.counters == b.counters


@given(profiles, st.integers(0, 2**32 - 1))
@settings(max_examples=50)
def test_each_copy_arrives_between_the_latency_and_the_largest_extra_delay(
    profile: LinkProfile, seed: int
) -> None:
    imp = Impairment(seed, profile)
    most_s = profile.latency_s + profile.jitter_s + profile.reorder_delay_s
    for _ in range(200):
        fate = imp.delays_s()
        assert len(fate) <= 2
        assert all(profile.latency_s <= d <= most_s for d in fate)
    c = imp.counters
    assert c.sent == 200 and c.lost <= c.sent and c.duplicated <= c.sent - c.lost


@pytest.mark.parametrize(("loss", "duplicate"), [(0.2, 0.0), (0.05, 0.3), (0.5, 0.5)])
def test_loss_and_duplication_happen_at_their_rates(loss: float, duplicate: float) -> None:
    n = 20_000
    imp = Impairment(7, LinkProfile(loss=loss, duplicate=duplicate))
    copies = [len(imp.delays_s()) for _ in range(n)]
    lost, twice = copies.count(0), copies.count(2)
    # Five standard deviations of a binomial count: a correct model fails ~1 in 10^6.
    assert abs(lost - n * loss) <= 5 * math.sqrt(n * loss * (1 - loss))
    kept = n - lost
    assert abs(twice - kept * duplicate) <= 5 * math.sqrt(kept * duplicate * (1 - duplicate)) + 1
    assert (imp.counters.lost, imp.counters.duplicated) == (lost, twice)


def test_jitter_alone_lets_later_datagrams_overtake_earlier_ones() -> None:
    imp = Impairment(3, LinkProfile(latency_s=0.05, jitter_s=0.02))
    # Datagrams sent 1 ms apart: arrival order is not send order.
    arrivals = [i * 0.001 + imp.delays_s()[0] for i in range(100)]
    assert arrivals != sorted(arrivals)
    assert imp.counters.reordered == 0  # only the reorder draw counts as reordered


def test_a_perfect_link_draws_nothing_and_delivers_every_datagram_at_once() -> None:
    rng = np.random.default_rng(5)
    before = rng.bit_generator.state
    imp = Impairment(rng)
    assert [imp.delays_s(PERFECT) for _ in range(10)] == [(0.0,)] * 10
    assert rng.bit_generator.state == before


@pytest.mark.parametrize(
    "kwargs",
    [{"loss": 1.5}, {"duplicate": -0.1}, {"loss": math.nan}, {"latency_s": -1.0},
     {"jitter_s": MAX_DELAY_S + 1}, {"latency_s": math.inf}],
)  # fmt: skip
def test_a_profile_out_of_range_is_refused(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        LinkProfile(**kwargs)


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_link_options(parser, "every datagram")
    return parser.parse_args(argv)


@pytest.mark.parametrize(
    ("argv", "option"),
    [(["--link-loss", "1.2"], "--link-loss"), (["--link-duplicate", "nan"], "--link-duplicate"),
     (["--link-latency-ms", "-5"], "--link-latency-ms"),
     (["--link-jitter-ms", "1e9"], "--link-jitter-ms"), (["--link-seed", "-1"], "--link-seed")],
)  # fmt: skip
def test_a_bad_link_option_is_named_in_one_line(argv: list[str], option: str) -> None:
    with pytest.raises(LinkOptionError) as caught:
        link_profile(parse(*argv))
    message = str(caught.value)
    assert message.startswith(f"{option}: ") and "\n" not in message


def test_the_options_written_for_a_child_ask_for_the_same_profile() -> None:
    args = parse("--link-loss", "0.2", "--link-latency-ms", "50", "--link-jitter-ms", "20")
    profile = link_profile(args)
    assert profile == LinkProfile(loss=0.2, latency_s=0.05, jitter_s=0.02)
    again = parse(*link_arguments(profile, 9))
    assert link_profile(again) == profile and again.link_seed == 9
    assert link_arguments(PERFECT, 9) == []
