"""Read the Puma HELISIM tables shipped with the package (the one I/O step of the model).

The numbers are G. D. Padfield, *Helicopter Flight Dynamics*, 2nd ed. (2007),
Appendix 4B.3; `simfleet/data/puma_helisim.json` carries the full citation.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class HelisimTable:
    """One trim point of Padfield's tables, in Padfield's order.

    Attributes
    ----------
    speed_kt : float
        Trim airspeed, knots (straight and level, sea level).
    a8 : ndarray, shape (8, 8)
        System matrix for states ``[u w q theta v p phi r]`` (SI: m/s, rad, rad/s).
    b8 : ndarray, shape (8, 4)
        Control matrix for inputs ``[theta0 theta1s theta1c theta0T]`` (per rad).
    """

    speed_kt: float
    a8: NDArray[np.float64]
    b8: NDArray[np.float64]


@dataclass(frozen=True)
class HelisimData:
    """All Puma trim points, ascending in speed, with their citation."""

    tables: tuple[HelisimTable, ...]
    citation: str


def load_puma_tables() -> HelisimData:
    """Load the Puma tables from the package data.

    Returns
    -------
    HelisimData
        Every tabulated trim point (0 to 140 kt), sorted by speed.
    """
    text = resources.files("simfleet").joinpath("data/puma_helisim.json").read_text("utf-8")
    raw = json.loads(text)
    tables = [
        HelisimTable(
            speed_kt=float(key.removesuffix("kt")),
            a8=np.array(entry["A8"], dtype=np.float64),
            b8=np.array(entry["B8"], dtype=np.float64),
        )
        for key, entry in raw["tables"].items()
    ]
    tables.sort(key=lambda t: t.speed_kt)
    return HelisimData(tables=tuple(tables), citation=str(raw["_citation"]))
