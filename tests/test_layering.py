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


# simfleet's I/O shell: the CLI, the mission-file translation and the MAVLink vehicle
# (with its link-loss failsafe, a service of its node) with its host and UDP runtime.
# Nothing else of simfleet may speak MAVLink.
SIMFLEET_SHELL = {
    "simfleet.cli",
    "simfleet.__main__",
    "simfleet.scenario",
    "simfleet.vehicle",
    "simfleet.failsafe",
    "simfleet.fleet_host",
    "simfleet.runtime",
}


def test_only_the_shell_of_simfleet_imports_protocol() -> None:
    users = {
        name
        for name, imported in modules("simfleet").items()
        if any(i.split(".")[0] == "protocol" for i in imported)
    }
    assert users <= SIMFLEET_SHELL


def test_gcs_reads_missions_only_through_the_plan_outside_the_launcher() -> None:
    # The GCS is blind: only `gcs run` (launcher, and the CLI that calls it) may load a
    # whole mission, world included, or touch a `.world`.
    offenders = {}
    for path in sorted((ROOT / "gcs").rglob("*.py")):
        name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        if name in GCS_MAY_IMPORT_SIMFLEET | {"gcs.cli"}:
            continue
        tree = ast.parse(path.read_text())
        hits = [
            node.lineno
            for node in ast.walk(tree)
            if (isinstance(node, ast.Name) and node.id == "load_mission")
            or (isinstance(node, ast.Attribute) and node.attr in ("world", "load_mission"))
            or (isinstance(node, ast.alias) and node.name == "load_mission")
        ]
        if hits:
            offenders[name] = hits
    assert not offenders
