"""Command line of the ground station (`gcs`)."""

from __future__ import annotations

import argparse


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="gcs",
        description="MAVLink ground control station for the multi-UAV blind search.",
    )
    parser.parse_args(argv)
    print("gcs: the ground station is not built yet (see the issues 'gcs serve' and 'gcs run').")
    return 1


if __name__ == "__main__":
    raise SystemExit(main())
