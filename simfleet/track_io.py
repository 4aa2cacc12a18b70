"""Write recorded tracks as CSV files, one per vehicle."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from simfleet.flight import TRACK_COLUMNS

# Columns written as integers.
_INTEGER_COLUMNS = {"alert"}


def write_track_csv(path: Path, track: NDArray[np.float64]) -> None:
    """Write one vehicle's track (shape (samples, len(TRACK_COLUMNS))) to `path`."""
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(TRACK_COLUMNS)
        for row in track:
            writer.writerow(
                str(int(value)) if name in _INTEGER_COLUMNS else f"{value:.3f}"
                for name, value in zip(TRACK_COLUMNS, row, strict=True)
            )
