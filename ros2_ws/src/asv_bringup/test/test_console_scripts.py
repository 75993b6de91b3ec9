"""Every package's console scripts (what ``ros2 run <pkg> <name>`` starts once colcon
installed them): each declared ``name = module:function`` names a function that exists and is
callable, each script lands where ``ros2 run`` looks (setup.cfg ``install_scripts``:
``lib/<pkg>``), the tools users run have one, and the editable install of this venv declares
the same entry points.

The console scripts are read from each setup.py with ``ast`` (setup.py is not run: it calls
``setup()``); tests/integration/test_colcon_build.py checks a real colcon install."""

from __future__ import annotations

import ast
import configparser
import importlib
import importlib.metadata
import inspect
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2]
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / "setup.py").is_file())

#: the tools a user runs by name (issue 26): with a console script each
TOOLS = {
    ("asv_bringup", "mission"),
    ("asv_bringup", "replay"),
    ("asv_bringup", "report"),
    ("asv_bringup", "results"),
    ("asv_bringup", "study"),
    ("asv_bringup", "scene_figure"),
    ("asv_bringup", "worker"),
    ("asv_learner", "learner_node"),
    ("asv_learner", "evaluate"),
    ("asv_learner", "gradient_truth"),
    ("asv_learner", "offline"),
    ("asv_mpc_controller", "check_sensitivity"),
}


def declared_console_scripts(package: str) -> dict[str, str]:
    """name -> "module:function" of the ``console_scripts`` in the package's setup.py."""
    tree = ast.parse((SRC / package / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "entry_points":
            entry_points = ast.literal_eval(node.value)
            out = {}
            for line in entry_points.get("console_scripts", []):
                name, _, target = (part.strip() for part in line.partition("="))
                assert name and target, f"{package}: malformed console script {line!r}"
                assert name not in out, f"{package}: {name} declared twice"
                out[name] = target
            return out
    return {}


ALL = [
    (pkg, name, target)
    for pkg in PACKAGES
    for name, target in declared_console_scripts(pkg).items()
]


def test_console_scripts__the_users_tools_are_declared():
    declared = {(pkg, name) for pkg, name, _ in ALL}
    assert TOOLS <= declared, sorted(TOOLS - declared)


@pytest.mark.parametrize(("package", "name", "target"), ALL, ids=[f"{p}:{n}" for p, n, _ in ALL])
def test_console_script__module_function_exists_and_is_callable(package, name, target):
    module_name, _, function = target.partition(":")
    assert module_name.split(".")[0] == package, f"{name}: {module_name} is not in {package}"
    module = importlib.import_module(module_name)
    main = getattr(module, function, None)
    assert callable(main), f"{package} {name}: {target} is not callable"
    # a console script calls it without arguments (sys.argv is the command line)
    variadic = (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)
    required = [
        p.name
        for p in inspect.signature(main).parameters.values()
        if p.default is inspect.Parameter.empty and p.kind not in variadic
    ]
    assert required == [], f"{target} needs {required}"


@pytest.mark.parametrize("package", PACKAGES)
def test_console_scripts__installed_where_ros2_run_looks(package):
    cfg = configparser.ConfigParser()
    cfg.read(SRC / package / "setup.cfg")
    assert cfg.get("install", "install_scripts") == f"$base/lib/{package}"
    assert cfg.get("develop", "script_dir") == f"$base/lib/{package}"


@pytest.mark.parametrize("package", PACKAGES)
def test_console_scripts__the_editable_install_declares_the_same(package):
    """This venv's install (``./asv setup`` reinstalls a package whose setup.py changed)."""
    try:
        dist = importlib.metadata.distribution(package)
    except importlib.metadata.PackageNotFoundError:
        pytest.skip(f"{package} is not installed in this interpreter (./asv setup installs it)")
    installed = {ep.name: ep.value for ep in dist.entry_points if ep.group == "console_scripts"}
    assert installed == declared_console_scripts(package)
