"""The faulty-link options of the command lines (``simfleet up``, ``gcs run``).

``--link-loss P --link-duplicate P --link-latency-ms M --link-jitter-ms J
[--link-seed S]``: :func:`add_link_options` declares them,
:func:`link_profile` checks them and builds the
:class:`~protocol.links.impairment.LinkProfile` (a bad value raises
:class:`LinkOptionError` with one line naming the option), and
:func:`link_arguments` writes them again for a child process.
"""

from __future__ import annotations

import argparse

from protocol.links.impairment import MAX_DELAY_S, LinkProfile


class LinkOptionError(ValueError):
    """A faulty-link option out of range; the message names it."""


def add_link_options(parser: argparse.ArgumentParser, where: str) -> None:
    """Declare the options; ``where`` says which datagrams they impair (for ``--help``)."""
    group = parser.add_argument_group(
        "faulty link",
        f"Impair {where}, each datagram on its own: lost, duplicated, "
        "delayed by the latency plus a uniform jitter (wall-clock milliseconds over UDP; "
        "jitter reorders). Seeded.",
    )
    group.add_argument(
        "--link-loss", type=float, default=0.0, metavar="P",
        help="probability a datagram is lost, each way (0..1; default 0)",
    )  # fmt: skip
    group.add_argument(
        "--link-duplicate", type=float, default=0.0, metavar="P",
        help="probability a datagram arrives twice (0..1; default 0)",
    )  # fmt: skip
    group.add_argument(
        "--link-latency-ms", type=float, default=0.0, metavar="M",
        help=f"delay of every datagram, ms (0..{1000 * MAX_DELAY_S:g}; default 0)",
    )  # fmt: skip
    group.add_argument(
        "--link-jitter-ms", type=float, default=0.0, metavar="J",
        help=f"extra uniform delay 0..J ms per datagram (0..{1000 * MAX_DELAY_S:g}; default 0)",
    )  # fmt: skip
    group.add_argument(
        "--link-seed", type=int, metavar="S",
        help="seed of the link's draws (default: the run seed)",
    )  # fmt: skip


def link_profile(args: argparse.Namespace) -> LinkProfile:
    """The profile the options ask for; raises LinkOptionError naming a bad option."""
    for option, value in (
        ("--link-loss", args.link_loss),
        ("--link-duplicate", args.link_duplicate),
    ):
        if not 0.0 <= value <= 1.0:
            raise LinkOptionError(f"{option}: must be between 0 and 1, got {value:g}")
    max_ms = 1000 * MAX_DELAY_S
    for option, value in (
        ("--link-latency-ms", args.link_latency_ms),
        ("--link-jitter-ms", args.link_jitter_ms),
    ):
        if not 0.0 <= value <= max_ms:
            raise LinkOptionError(f"{option}: must be between 0 and {max_ms:g} ms, got {value:g}")
    if args.link_seed is not None and args.link_seed < 0:
        raise LinkOptionError(f"--link-seed: must be >= 0, got {args.link_seed}")
    return LinkProfile(
        loss=args.link_loss,
        duplicate=args.link_duplicate,
        latency_s=args.link_latency_ms / 1000.0,
        jitter_s=args.link_jitter_ms / 1000.0,
    )


def link_arguments(profile: LinkProfile, seed: int | None) -> list[str]:
    """The options that ask for ``profile`` (and ``seed``), for a child's command line."""
    if not profile.impaired:
        return []
    args = [
        "--link-loss", repr(profile.loss),
        "--link-duplicate", repr(profile.duplicate),
        "--link-latency-ms", repr(1000.0 * profile.latency_s),
        "--link-jitter-ms", repr(1000.0 * profile.jitter_s),
    ]  # fmt: skip
    return args if seed is None else [*args, "--link-seed", str(seed)]
