"""The retransmission timeout (RFC 6298 estimator, Karn's rule, doubling on re-sends)."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from protocol.rtt import RetransmitTimeout


def test_before_any_round_trip_the_wait_is_the_protocols_timeout() -> None:
    assert RetransmitTimeout(max_s=1.5).timeout_s() == 1.5


def test_a_steady_round_trip_gives_a_wait_a_little_above_it_doubled_per_resend() -> None:
    rto = RetransmitTimeout(max_s=1.5)
    for _ in range(50):
        rto.sample(0.12)
    assert rto.timeout_s() == pytest.approx(0.2)  # the floor: 0.12 plus a vanishing spread
    rto.sample(0.3)
    first = rto.timeout_s()
    assert 0.3 < first < 1.5
    assert rto.timeout_s(2) == pytest.approx(2 * first)
    assert rto.timeout_s(10) == 1.5


@given(st.lists(st.floats(0.0, 30.0), min_size=1, max_size=50), st.integers(1, 10))
def test_the_wait_stays_within_its_bounds_whatever_is_measured(
    samples: list[float], attempt: int
) -> None:
    rto = RetransmitTimeout(max_s=1.5, min_s=0.2)
    for rtt_s in samples:
        rto.sample(rtt_s)
        assert 0.2 <= rto.timeout_s(attempt) <= 1.5
        assert rto.timeout_s(attempt) <= rto.timeout_s(attempt + 1)


def test_bounds_out_of_order_are_refused() -> None:
    with pytest.raises(ValueError, match="min_s"):
        RetransmitTimeout(max_s=0.1, min_s=0.2)
