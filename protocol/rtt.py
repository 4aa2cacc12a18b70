"""How long to wait for an answer before sending again: the retransmission timeout (pure).

The estimator of RFC 6298 (TCP's): each round trip measured on a message
sent once (Karn's rule: an answer to a message sent twice could answer
either) updates a smoothed round-trip time ``srtt_s`` and its variation
``rttvar_s``; the timeout is ``srtt_s + 4 rttvar_s`` within
``[min_s, max_s]``, and ``initial_s`` (default ``max_s``) until the first
measurement. Each
re-send of the same message doubles the wait (``timeout_s(attempt)``),
again at most ``max_s``, so a link that slowed down is not flooded.

A protocol's fixed timeout (the mission protocol's 1.5 s) suits a slow
radio; over a fast lossy one it leaves the transfer idle for most of that
time after each loss. With this, a loss costs a few round trips.
"""

from __future__ import annotations

#: Never wait less than this for an answer, seconds (a peer's own processing, a busy host).
DEFAULT_MIN_TIMEOUT_S = 0.2


class RetransmitTimeout:
    """Smoothed round-trip time and the timeout it gives; see the module docstring.

    Parameters
    ----------
    max_s : float
        The longest wait, and the wait before any round trip was measured, seconds.
    min_s : float
        The shortest wait, seconds.
    initial_s : float, optional
        The wait before any round trip was measured (default ``max_s``), seconds.
    """

    def __init__(
        self, max_s: float, min_s: float = DEFAULT_MIN_TIMEOUT_S, initial_s: float | None = None
    ) -> None:
        if not 0.0 < min_s <= max_s:
            raise ValueError(f"need 0 < min_s <= max_s, got {min_s}, {max_s}")
        self.min_s = min_s
        self.max_s = max_s
        self.initial_s = max_s if initial_s is None else initial_s
        self.srtt_s: float | None = None
        self.rttvar_s = 0.0

    def sample(self, rtt_s: float) -> None:
        """A round trip measured on a message sent once, seconds."""
        rtt_s = max(0.0, rtt_s)
        if self.srtt_s is None:
            self.srtt_s, self.rttvar_s = rtt_s, rtt_s / 2.0
        else:
            self.rttvar_s = 0.75 * self.rttvar_s + 0.25 * abs(self.srtt_s - rtt_s)
            self.srtt_s = 0.875 * self.srtt_s + 0.125 * rtt_s

    def timeout_s(self, attempt: int = 1) -> float:
        """The wait after the ``attempt``-th send of a message (1: the first), seconds."""
        if self.srtt_s is None:
            return self.initial_s
        base = min(max(self.srtt_s + 4.0 * self.rttvar_s, self.min_s), self.max_s)
        return min(base * 2.0 ** max(0, attempt - 1), self.max_s)
