"""docker/ read as Docker would (no Docker engine here): the image compiles the MPC's C code
where the nodes look for it, and compose runs the main job (the mission runner), not bare
nodes."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import yaml

from asv_bringup import mission
from asv_bringup.presets import preset_names

DOCKER = Path(__file__).resolve().parents[4] / "docker"


def _dockerfile_runs() -> list[str]:
    """The RUN instructions of the Dockerfile, continuation lines joined."""
    text = (DOCKER / "Dockerfile").read_text().replace("\\\n", " ")
    return [line[4:] for line in text.splitlines() if line.startswith("RUN ")]


def test_dockerfile__prebuilds_the_mpc_code_after_the_build_into_the_cache_the_nodes_read():
    runs = _dockerfile_runs()
    (build,) = [i for i, r in enumerate(runs) if "colcon build" in r]
    (prebuild,) = [i for i, r in enumerate(runs) if "-m asv_mpc_controller.prebuild" in r]
    assert prebuild > build and "source /ws/install/setup.bash" in runs[prebuild]
    assert callable(importlib.import_module("asv_mpc_controller.prebuild").main)
    codegen = Path(importlib.import_module("asv_mpc_controller.codegen").__file__).read_text()
    (variable,) = re.findall(r'os\.environ\.get\("(\w+)"', codegen.split("def cache_dir")[1])[:1]
    env = re.search(rf"{variable}=(\S+)", (DOCKER / "Dockerfile").read_text())
    assert env is not None, f"the image sets no {variable}"
    assert env.group(1).startswith("/ws/")


def test_compose__runs_the_main_job_not_bare_nodes():
    services = yaml.safe_load((DOCKER / "compose.yaml").read_text())["services"]
    assert list(services) == ["mission"]
    command = services["mission"]["command"]
    assert command[:3] == ["python3", "-m", "asv_bringup.mission"]
    preset = command[command.index("--preset") + 1]
    assert re.fullmatch(r"\$\{ASV_PRESET:-(\w+)\}", preset).group(1) in preset_names()
    runs = command[command.index("--runs-dir") + 1]
    assert f"../runs:{runs}" in services["mission"]["volumes"]
    # the arguments are the runner's own (variables as their defaults)
    args = [re.sub(r"\$\{\w+:-(\w+)\}", r"\1", a) for a in command[3:]]
    parsed = mission.parse_args(args)
    assert parsed.preset == "quick" and parsed.domain_id == 42
