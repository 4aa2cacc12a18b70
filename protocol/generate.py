"""Generate the dialect's Python codec from protocol/dialect/puma_search.xml.

Run ``python -m protocol.generate`` after editing the XML. pymavlink's
generator resolves ``<include>`` next to the XML, so the dialect is copied
beside the copies of ``common.xml`` (and what it includes) that the pinned
pymavlink ships; the output therefore depends only on the XML and the
pymavlink version.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

import pymavlink
from pymavlink.generator import mavgen

DIALECT_XML = Path(__file__).parent / "dialect" / "puma_search.xml"
GENERATED_PY = Path(__file__).parent / "generated" / "puma_search.py"
_INCLUDED = ("common.xml", "standard.xml", "minimal.xml")


def generate_source() -> str:
    """Return the generated Python source of the dialect, MAVLink 2."""
    shipped = Path(pymavlink.__file__).parent / "dialects" / "v20"
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for name in _INCLUDED:
            shutil.copy(shipped / name, work / name)
        xml = work / DIALECT_XML.name
        shutil.copy(DIALECT_XML, xml)
        out = work / "puma_search"
        opts = mavgen.Opts(str(out), wire_protocol="2.0", language="Python3", validate=True)
        if not mavgen.mavgen(opts, [str(xml)]):
            raise RuntimeError(f"{DIALECT_XML}: mavgen failed")
        return (work / "puma_search.py").read_text()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m protocol.generate",
        description=f"Regenerate {GENERATED_PY.name} from {DIALECT_XML.name}.",
    )
    parser.parse_args(argv)
    GENERATED_PY.write_text(generate_source())
    print(f"wrote {GENERATED_PY}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
