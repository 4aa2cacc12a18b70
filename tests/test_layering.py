"""Imports run one way (DESIGN.md): gcs -> protocol <- simfleet, and the vehicle core is pure."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# The composition root behind `gcs run` may start the fleet in-process (DESIGN.md).
GCS_MAY_IMPORT_SIMFLEET = {"gcs.launcher"}

# simfleet's pure core: dynamics, control, guidance, avoidance, sensors, world, sim.
PURE_SIMFLEET = {
    "simfleet.model",
    "simfleet.flight_control",
    "simfleet.guidance",
    "simfleet.avoidance",
    "simfleet.sensors",
    "simfleet.world",
    "simfleet.sim",
    "simfleet.flight",
}

# Anything that does I/O, keeps time or talks to the outside.
IO_MODULES = {
    "protocol",
    "socket",
    "asyncio",
    "selectors",
    "time",
    "datetime",
    "os",
    "sys",
    "io",
    "pathlib",
    "json",
    "csv",
    "yaml",
    "subprocess",
    "threading",
    "multiprocessing",
    "importlib",
    "matplotlib",
    "pymavlink",
    "random",
    "urllib",
    "http",
    "logging",
}


def modules(package: str) -> dict[str, set[str]]:
    """Each module of `package` and the top-level-qualified names it imports."""
    found: dict[str, set[str]] = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        if "generated" in path.parts:
            continue
        name = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        imported: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                imported.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                imported.add(node.module)
        found[name] = imported
    return found


def test_gcs_never_imports_simfleet() -> None:
    offenders = {
        name: sorted(i for i in imported if i.split(".")[0] == "simfleet")
        for name, imported in modules("gcs").items()
        if name not in GCS_MAY_IMPORT_SIMFLEET
    }
    assert not {k: v for k, v in offenders.items() if v}


def test_simfleet_core_imports_no_protocol_and_no_io() -> None:
    found = modules("simfleet")
    assert set(found) >= PURE_SIMFLEET, "a pure module was renamed: update this test"
    offenders = {
        name: sorted(i for i in found[name] if i.split(".")[0] in IO_MODULES)
        for name in PURE_SIMFLEET
    }
    assert not {k: v for k, v in offenders.items() if v}


def test_only_the_cli_of_simfleet_imports_protocol() -> None:
    users = {
        name
        for name, imported in modules("simfleet").items()
        if any(i.split(".")[0] == "protocol" for i in imported)
    }
    assert users <= {"simfleet.cli"}
