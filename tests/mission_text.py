"""Variants of the shipped missions for tests: one setting changed, checked to be there."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "missions" / "paper.yaml"


def paper_variant(**settings: object) -> str:
    """The text of ``missions/paper.yaml`` with each ``key: value`` setting given changed,
    e.g. ``paper_variant(strategy="adaptive", time_limit_s=400)``.

    Raises ValueError for a key that is not on exactly one line of the file, so that a
    variant never silently flies the paper's own setting.
    """
    return mission_variant(PAPER, **settings)


def mission_variant(path: Path, **settings: object) -> str:
    """The text of the mission file `path` with each ``key: value`` setting given changed
    (see :func:`paper_variant`)."""
    text = path.read_text()
    for key, value in settings.items():
        pattern = re.compile(rf"^(\s*{re.escape(key)}): [^\s#]+", re.MULTILINE)
        text, count = pattern.subn(rf"\g<1>: {value}", text)
        if count != 1:
            raise ValueError(f"{path}: `{key}:` is on {count} lines, not one")
    return text
