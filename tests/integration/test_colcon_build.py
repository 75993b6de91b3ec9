"""colcon builds the workspace from the venv, and the result is usable the ROS way.

The workspace is built into a temporary build/install base with the venv as the underlay
(AMENT_PREFIX_PATH, CMAKE_PREFIX_PATH). Checked: the console scripts land where ``ros2 run``
looks (install/<pkg>/lib/<pkg>/), the ament index and package.xml are installed, asv_msgs'
generated python module is in its install space, asv_model's vessel and scenario YAML files
are installed with its python package (where its loaders look) and in share/asv_model/config,
and after ``source install/setup.bash`` the installed ``simulator_node`` runs (importing
asv_msgs from the install space), and so does the installed ``bring_up``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # a full colcon build: about a minute on 2 cores

REPO_ROOT = Path(__file__).resolve().parents[2]

EXECUTABLES = {
    "asv_common": [],  # a library: no console scripts, but indexed and installed
    "asv_model": [],  # the domain model, a library too
    "asv_sim": ["simulator_node"],
    "asv_mpc_controller": ["mpc_controller_node", "check_sensitivity"],
    "asv_learner": ["learner_node", "evaluate", "gradient_truth", "offline"],
    "asv_recording": ["recorder_node"],
    "asv_live": ["foxglove_bridge"],
    "asv_bringup": [
        "bring_up",
        "mission",
        "replay",
        "report",
        "results",
        "scene_figure",
        "study",
        "worker",
    ],
}


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("colcon")
    venv = sys.prefix
    env = {
        **os.environ,
        "AMENT_PREFIX_PATH": venv,
        "CMAKE_PREFIX_PATH": venv,
        "VIRTUAL_ENV": venv,
        "PATH": os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]),
    }
    command = [
        str(Path(sys.executable).parent / "colcon"),
        "--log-base",
        str(base / "log"),
        "build",
        "--base-paths",
        str(REPO_ROOT / "ros2_ws" / "src"),
        "--build-base",
        str(base / "build"),
        "--install-base",
        str(base / "install"),
        "--cmake-args",
        "-DBUILD_TESTING=OFF",
        f"-DPython3_EXECUTABLE={sys.executable}",
    ]
    result = subprocess.run(
        command, cwd=base, env=env, capture_output=True, text=True, timeout=600, check=False
    )
    assert result.returncode == 0, f"colcon build failed:\n{result.stdout[-6000:]}{result.stderr}"
    return base / "install"


def _site_packages(prefix: Path) -> Path:
    relative = Path(sysconfig.get_path("purelib")).relative_to(sys.prefix)
    return prefix / relative


@pytest.mark.parametrize("package", EXECUTABLES)
def test_console_scripts_where_ros2_run_looks(colcon_install, package):
    lib = colcon_install / package / "lib" / package
    for executable in EXECUTABLES[package]:
        script = lib / executable
        assert script.is_file(), (
            f"{script} missing; {lib} has {sorted(p.name for p in lib.iterdir())}"
        )
        assert script.stat().st_mode & 0o111, f"{script} is not executable"
    share = colcon_install / package / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / package).is_file()
    assert (share / package / "package.xml").is_file()


def test_asv_msgs_python_module_installed(colcon_install):
    package = _site_packages(colcon_install / "asv_msgs") / "asv_msgs"
    assert (package / "msg" / "_vessel_state.py").is_file()
    assert (package / "srv" / "_reset_episode.py").is_file()
    assert list(package.glob("asv_msgs_s__rosidl_typesupport_c*.so"))
    assert (
        colcon_install / "asv_msgs" / "share" / "asv_msgs" / "msg" / "VesselState.msg"
    ).is_file()


def test_model_configs_installed_where_the_loaders_look(colcon_install, subprocess_env):
    shipped = sorted(
        p.name for p in (REPO_ROOT / "ros2_ws/src/asv_model/asv_model/config").glob("*.yaml")
    )
    assert "vessel_default.yaml" in shipped and "scenario_default.yaml" in shipped
    package = _site_packages(colcon_install / "asv_model") / "asv_model"
    assert sorted(p.name for p in (package / "config").glob("*.yaml")) == shipped
    share = colcon_install / "asv_model" / "share" / "asv_model" / "config"
    assert sorted(p.name for p in share.glob("*.yaml")) == shipped
    # after sourcing, asv_model is the installed one and its defaults load from its config/
    script = f"""
set -e
export AMENT_PREFIX_PATH="{sys.prefix}"
source "{colcon_install}/setup.bash"
python -c 'from asv_model import scenario, vessel
vessel.load_vessel(); scenario.load_scenario_config()
print("asv_model config in", vessel.PACKAGE_DIR / "config", scenario.PACKAGE_DIR / "config")'
"""
    result = subprocess.run(
        ["bash", "-c", script],
        env=subprocess_env(),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    output = result.stdout + result.stderr
    assert result.returncode == 0, output
    config = (package / "config").resolve()
    assert f"asv_model config in {config} {config}" in output


def test_installed_workspace_runs_after_sourcing(colcon_install, subprocess_env):
    script = f"""
set -e
export AMENT_PREFIX_PATH="{sys.prefix}"
source "{colcon_install}/setup.bash"
python -c 'import asv_msgs.msg, sys; print("asv_msgs from", asv_msgs.__file__)'
status=0
timeout --preserve-status -s INT 8 "{colcon_install}/asv_sim/lib/asv_sim/simulator_node" \
    --ros-args -p auto_start:=true || status=$?
echo "simulator_node exit status $status"
status=0
"{colcon_install}/asv_bringup/lib/asv_bringup/bring_up" --timeout 1 /nobody || status=$?
echo "bring_up exit status $status"
"""
    result = subprocess.run(
        ["bash", "-c", script],
        env=subprocess_env(),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    output = result.stdout + result.stderr
    assert result.returncode == 0, output
    assert f"asv_msgs from {colcon_install}" in output
    # the installed node ran: it started an episode (publishing asv_msgs/VesselState)
    assert "episode 1 started" in output
    assert "simulator_node exit status 0" in output
    # the installed bring-up (what the launch file runs) ran: it waited, then failed naming why
    assert "asv_bring_up: startup: still waiting for /nobody's lifecycle services" in output
    assert "bring_up exit status 1" in output
