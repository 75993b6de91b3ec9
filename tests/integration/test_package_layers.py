"""The workspace's packages import only downward, and each package.xml declares its imports.

Pure Python (ast over the sources, no rclpy). The layers, bottom first:

1. ``asv_msgs`` (interfaces) and ``asv_common`` (plumbing every package uses);
2. ``asv_model`` (the ROS-free domain model: vessel, scenario, dynamics, stage cost), which
   imports ``asv_common`` only;
3. ``asv_sim``, ``asv_recording``, ``asv_live``, ``asv_mpc_controller``, ``asv_learner``;
4. ``asv_bringup`` (runner, replay, report: anything below).

``asv_sim``, ``asv_mpc_controller``, ``asv_learner`` and ``asv_bringup`` import
``asv_model`` (the one model the simulator and the controller share). Inside layer 3 the
imports that exist are allowed, in this order and never back: ``asv_mpc_controller`` imports
``asv_sim`` (the simulator as the plant of closed-loop runs, its Gymnasium env);
``asv_learner`` imports ``asv_sim``, ``asv_mpc_controller`` (θ, the policy, exploration) and
``asv_recording`` (the offline update reads episode files). ``asv_live`` (the live view)
imports ``asv_recording`` (the message definitions) only. ``asv_sim`` and ``asv_recording``
import nothing of layer 3. A package's tests may import what the package may import.
"""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "ros2_ws" / "src"

#: package -> the asv_* packages its sources (and tests) may import
ALLOWED: dict[str, set[str]] = {
    "asv_msgs": set(),
    "asv_common": {"asv_msgs"},
    "asv_model": {"asv_common"},
    "asv_sim": {"asv_msgs", "asv_common", "asv_model"},
    "asv_recording": {"asv_msgs", "asv_common"},
    "asv_live": {"asv_msgs", "asv_common", "asv_recording"},
    "asv_mpc_controller": {"asv_msgs", "asv_common", "asv_model", "asv_sim"},
    "asv_learner": {
        "asv_msgs",
        "asv_common",
        "asv_model",
        "asv_sim",
        "asv_mpc_controller",
        "asv_recording",
    },
    "asv_bringup": {
        "asv_msgs",
        "asv_common",
        "asv_model",
        "asv_sim",
        "asv_mpc_controller",
        "asv_learner",
        "asv_recording",
        "asv_live",
    },
}
#: package -> asv_* packages it needs at run time without importing them by name
RUNTIME_ONLY: dict[str, set[str]] = {
    "asv_recording": {"asv_msgs"},  # recorded types, by name
    "asv_live": {"asv_msgs"},  # forwarded types, by name
}
#: top-level module -> the package.xml key that provides it (anything else: extend this)
MODULE_KEYS = {
    "rclpy": "rclpy",
    "rcl_interfaces": "rcl_interfaces",
    "std_msgs": "std_msgs",
    "geometry_msgs": "geometry_msgs",
    "nav_msgs": "nav_msgs",
    "rosgraph_msgs": "rosgraph_msgs",
    "builtin_interfaces": "builtin_interfaces",
    "visualization_msgs": "visualization_msgs",
    "diagnostic_msgs": "diagnostic_msgs",
    "tf2_msgs": "tf2_msgs",
    "lifecycle_msgs": "lifecycle_msgs",
    "ament_index_python": "ament_index_python",
    "launch": "launch",
    "launch_ros": "launch_ros",
    "numpy": "python3-numpy",
    "yaml": "python3-yaml",
    "scipy": "python3-scipy",
    "matplotlib": "python3-matplotlib",
    "tqdm": "python3-tqdm",
    "cma": "cma",
    "pytest": "python3-pytest",
    "casadi": "casadi",
    "gymnasium": "gymnasium",
    "qdldl": "qdldl",
    "mcap": "mcap",
    "rosbags": "rosbags",
    "foxglove": "foxglove-sdk",
    "websockets": "websockets",
}
PYTHON_PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / "setup.py").is_file())


def _files(package: str, part: str) -> list[Path]:
    """The python files of a package's sources (its module and launch files) or tests."""
    root = SRC / package
    if part == "test":
        return sorted((root / "test").rglob("*.py"))
    return sorted((root / package).rglob("*.py")) + sorted((root / "launch").glob("*.py"))


def _imports(path: Path) -> Iterator[tuple[str, int]]:
    """(top-level module, line) of every absolute import in ``path``, lazy ones included."""
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name.split(".")[0], node.lineno
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.module.split(".")[0], node.lineno


def imported(package: str, part: str) -> dict[str, list[str]]:
    """Top-level module -> where (``file:line``) the package's sources or tests import it;
    the standard library and the package itself left out."""
    out: dict[str, list[str]] = {}
    for path in _files(package, part):
        for module, line in _imports(path):
            if module in sys.stdlib_module_names or module in ("__future__", package):
                continue
            out.setdefault(module, []).append(f"{path.relative_to(SRC)}:{line}")
    return out


def declared(package: str) -> dict[str, set[str]]:
    """The package.xml dependencies by kind: ``run`` (exec_depend, depend) and ``test``."""
    root = ET.parse(SRC / package / "package.xml").getroot()
    run = {e.text.strip() for tag in ("exec_depend", "depend") for e in root.iter(tag) if e.text}
    test = {e.text.strip() for e in root.iter("test_depend") if e.text}
    return {"run": run, "test": test}


def _asv(modules: dict[str, list[str]]) -> set[str]:
    return {m for m in modules if m.startswith("asv_")}


def test_allowed_order_has_no_cycles_and_names_every_package():
    assert set(ALLOWED) == {*PYTHON_PACKAGES, "asv_msgs"}
    done: set[str] = set()
    while len(done) < len(ALLOWED):  # peel off the packages whose dependencies are done
        ready = {p for p, deps in ALLOWED.items() if p not in done and deps <= done}
        assert ready, f"cycle among {sorted(set(ALLOWED) - done)}"
        done |= ready


@pytest.mark.parametrize("part", ["source", "test"])
@pytest.mark.parametrize("package", PYTHON_PACKAGES)
def test_imports_only_downward(package, part):
    modules = imported(package, part)
    wrong = {m: modules[m] for m in sorted(_asv(modules) - ALLOWED[package])}
    assert not wrong, f"{package} ({part}) imports against the layer order: {wrong}"


@pytest.mark.parametrize("package", PYTHON_PACKAGES)
def test_package_xml_declares_every_import(package):
    deps = declared(package)
    source, tests = imported(package, "source"), imported(package, "test")
    unknown = sorted((set(source) | set(tests)) - set(MODULE_KEYS) - _asv(source) - _asv(tests))
    assert not unknown, f"no package.xml key known for {unknown}: add them to MODULE_KEYS"
    key = {**MODULE_KEYS, **{m: m for m in _asv(source) | _asv(tests)}}
    missing_run = sorted(key[m] for m in source if key[m] not in deps["run"])
    assert not missing_run, f"{package}/package.xml lacks exec_depend {missing_run}"
    missing_test = sorted(key[m] for m in tests if key[m] not in deps["run"] | deps["test"])
    assert not missing_test, f"{package}/package.xml lacks test_depend {missing_test}"


@pytest.mark.parametrize("package", PYTHON_PACKAGES)
def test_package_xml_declares_no_asv_package_it_does_not_use(package):
    used = _asv(imported(package, "source")) | RUNTIME_ONLY.get(package, set())
    unused = sorted(d for d in declared(package)["run"] if d.startswith("asv_") and d not in used)
    assert not unused, f"{package}/package.xml declares {unused}, which it does not import"


def test_asv_model_is_ros_free():
    """The domain model (sources and tests) imports no ROS module: plain Python and CasADi."""
    ros = {"rclpy", "rcl_interfaces", "builtin_interfaces", "ament_index_python", "launch"}
    for part in ("source", "test"):
        modules = imported("asv_model", part)
        found = {m: modules[m] for m in modules if m in ros or m.startswith(("launch", "rosidl"))}
        found |= {m: modules[m] for m in modules if m.endswith("_msgs")}
        assert not found, f"asv_model ({part}) imports ROS modules: {found}"
