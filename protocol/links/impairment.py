"""What a faulty link does to each datagram: lost, duplicated, delayed (pure, seeded).

A ``LinkProfile`` names the impairments of one direction of a link; an
``Impairment`` draws, for each datagram put on such a link, how many copies
arrive and after what delay each: ``delays_s(profile)`` returns ``()`` for a
datagram lost, one delay or two (duplicated). A delay is the base latency
plus a uniform jitter in ``[0, jitter_s)``, plus, with probability
``reorder``, an extra uniform hold-back in ``[0, reorder_delay_s)``. Delays
are drawn per datagram, so jitter alone reorders: a datagram held longer is
overtaken by the next. All randomness comes from one seeded numpy
``Generator`` (nothing is drawn for an impairment that is off), so the fates
are a pure function of the seed and the sequence of calls.

Both adapters use it: the lockstep network (delays in its clock's seconds)
and the asyncio UDP endpoint (wall seconds, as a real network's).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The largest latency or jitter a profile takes, seconds: past it a MAVLink link is
#: gone rather than slow (every protocol timeout is a few seconds).
MAX_DELAY_S = 10.0


@dataclass(frozen=True)
class LinkProfile:
    """Impairments of one direction of a link (probabilities 0..1, times in seconds)."""

    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    latency_s: float = 0.0
    jitter_s: float = 0.0
    reorder_delay_s: float = 0.05

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate", "reorder"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be within [0, 1], got {value}")
        for name in ("latency_s", "jitter_s", "reorder_delay_s"):
            value = getattr(self, name)
            if not 0.0 <= value <= MAX_DELAY_S:
                raise ValueError(f"{name} must be within [0, {MAX_DELAY_S:g}] s, got {value}")

    @property
    def impaired(self) -> bool:
        """False for a perfect link (every datagram once, at once)."""
        return self != PERFECT


PERFECT = LinkProfile()


@dataclass
class ImpairmentCounters:
    """Datagrams put on impaired links, and what befell them."""

    sent: int = 0
    lost: int = 0
    duplicated: int = 0
    reordered: int = 0
    """Held back by the ``reorder`` draw (jitter's overtaking is not counted)."""


class Impairment:
    """Seeded fates of datagrams; see the module docstring.

    Parameters
    ----------
    rng : int or numpy Generator
        The seed, or the generator to draw from.
    profile : LinkProfile
        The profile ``delays_s`` applies when given none.
    counters : ImpairmentCounters, optional
        Where to count (default: a new one, ``self.counters``).
    """

    def __init__(
        self,
        rng: int | np.random.Generator = 0,
        profile: LinkProfile = PERFECT,
        counters: ImpairmentCounters | None = None,
    ) -> None:
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.profile = profile
        self.counters = ImpairmentCounters() if counters is None else counters

    def delays_s(self, profile: LinkProfile | None = None) -> tuple[float, ...]:
        """The delay of each copy of one datagram that arrives, seconds (``()``: lost)."""
        prof = self.profile if profile is None else profile
        counters = self.counters
        counters.sent += 1
        rng = self.rng
        if prof.loss and rng.random() < prof.loss:
            counters.lost += 1
            return ()
        copies = 1
        if prof.duplicate and rng.random() < prof.duplicate:
            copies = 2
            counters.duplicated += 1
        delays = []
        for _ in range(copies):
            delay = prof.latency_s
            if prof.jitter_s:
                delay += rng.random() * prof.jitter_s
            if prof.reorder and rng.random() < prof.reorder:
                delay += rng.random() * prof.reorder_delay_s
                counters.reordered += 1
            delays.append(delay)
        return tuple(delays)
