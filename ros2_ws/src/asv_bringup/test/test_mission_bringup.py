"""Managed bring-up (``asv_bringup.managed``): the order of the transitions on their outcomes,
and a node that fails to configure stopping the run with its reason, in one process and
across OS processes."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

from asv_bringup import mission
from asv_bringup.managed import BringUp
from asv_bringup.presets import MANAGED_NODES, NODE_BY_ROLE, NODES
from asv_bringup.run_folder import RunFolder
from asv_model.vessel import PACKAGE_DIR

BAD_FIELD = "radius"


class FakeClient:
    """A node's lifecycle as BringUp sees it: offered or not; outcomes set by the test."""

    log: list[tuple[str, str]] = []  # (transition, target) in request order, all clients

    def __init__(self, node: Any, target: str) -> None:
        self.target = target
        self.offered = False
        self.outcomes: dict[str, bool | None] = {}

    def ready(self) -> bool:
        return self.offered

    def request(self, transition: str) -> str:
        FakeClient.log.append((transition, self.target))
        self.outcomes.setdefault(transition, None)
        return transition

    def result(self, requested: str) -> bool | None:
        return self.outcomes[requested]

    def destroy(self) -> None:
        pass


def fake_bring_up(targets: list[str]) -> tuple[BringUp, dict[str, FakeClient], list[str]]:
    FakeClient.log = []
    lines: list[str] = []
    bring_up = BringUp(
        None,
        targets,
        lambda target, transition: f"{target} says no",
        lines.append,
        client=FakeClient,
    )
    return bring_up, bring_up.clients, lines


def test_bring_up__configures_every_node_then_activates_every_node_on_their_outcomes():
    targets = ["/worker_0/asv_simulator", "/worker_0/asv_mpc_controller", "/worker_1/x"]
    bring_up, clients, lines = fake_bring_up(targets)
    clients[targets[0]].offered = True
    assert bring_up.step() is None and FakeClient.log == []  # not every node is up yet
    assert bring_up.waiting_for() == [f"{t}'s lifecycle services" for t in targets[1:]]
    for c in clients.values():
        c.offered = True
    assert bring_up.step() is None
    assert FakeClient.log == [("configure", t) for t in targets]  # all at once
    clients[targets[1]].outcomes["configure"] = True
    clients[targets[0]].outcomes["configure"] = True
    assert bring_up.step() is None and len(FakeClient.log) == 3  # one is still configuring
    assert bring_up.waiting_for() == [f"{targets[2]} to configure"]
    clients[targets[2]].outcomes["configure"] = True
    assert bring_up.step() is None
    assert FakeClient.log[3:] == [("activate", t) for t in targets]
    for c in clients.values():
        c.outcomes["activate"] = True
    assert bring_up.step() is None and bring_up.done
    assert bring_up.order == [(t, n) for t in ("configure", "activate") for n in targets]
    assert lines[0].startswith("configured ") and lines[1].startswith("activated ")


def test_bring_up__a_configure_failure_stops_it_with_the_nodes_reason():
    targets = ["/asv_simulator", "/asv_mpc_controller"]
    bring_up, clients, _ = fake_bring_up(targets)
    for c in clients.values():
        c.offered = True
    bring_up.step()
    clients[targets[1]].outcomes["configure"] = False
    failure = bring_up.step()
    assert failure is not None
    assert failure.reason == (
        "bring-up stopped: /asv_mpc_controller failed to configure: /asv_mpc_controller says no"
    )
    assert not bring_up.done and all(t == "configure" for t, _ in FakeClient.log)
    clients[targets[0]].outcomes["configure"] = True
    assert bring_up.step() is None and FakeClient.log[2:] == []  # never activated


def test_presets__managed_nodes_start_unconfigured_the_others_as_before(tmp_path):
    assert {n.role for n in MANAGED_NODES} == {"simulator", "controller"}
    config = tmp_path / "config.yaml"
    for spec in NODES:
        argv = spec.command("python", config, "/worker_2")
        assert ("autostart:=false" in argv) == spec.managed, argv
        assert argv[-2:] == ["-r", "__ns:=/worker_2"]


# --- a node that fails to configure ------------------------------------------------------------
def bad_vessel_config(folder: Path) -> tuple[Path, Path]:
    """A tiny run whose controller gets a vessel YAML without ``radius``: the run's
    resolution only checks that the file exists, so it fails in the controller's configure."""
    folder.mkdir(parents=True, exist_ok=True)
    vessel = yaml.safe_load((PACKAGE_DIR / "config" / "vessel_default.yaml").read_text())
    del vessel[BAD_FIELD]
    bad = folder / "bad_vessel.yaml"
    bad.write_text(yaml.safe_dump(vessel))
    (folder / "scenario.yaml").write_text(yaml.safe_dump({"step_cap": 12}))
    doc = {
        "asv_mission": {"ros__parameters": {"preset": "tiny", "workers": 1}},
        "asv_simulator": {"ros__parameters": {"scenario_file": "scenario.yaml"}},
        "asv_mpc_controller": {
            "ros__parameters": {"scenario_file": "scenario.yaml", "vessel_file": bad.name}
        },
        "asv_learner": {"ros__parameters": {"updates": 1, "perturbation_pairs": 1}},
    }
    path = folder / "tiny.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path, bad


def only_run(runs: Path) -> RunFolder:
    (folder,) = [p for p in runs.iterdir() if p.is_dir()]
    return RunFolder(folder)


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie (exited, not yet reaped by its parent) is not running
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def check_failed_folder(folder: RunFolder) -> dict:
    status = folder.read_status()
    assert status["status"] == "failed", status
    reason = status["reason"]
    assert reason.startswith("bring-up stopped: /asv_mpc_controller failed to configure: ")
    assert "bad_vessel.yaml" in reason and BAD_FIELD in reason, reason
    assert NODE_BY_ROLE["learner"].name not in status["nodes"]  # never started
    assert json.loads(folder.summary.read_text())["run"]["status"] == "failed"
    assert folder.episode_files() == []
    return status


def test_mission__in_process__configure_failure_stops_the_run_with_the_reason(tmp_path, capsys):
    config, _ = bad_vessel_config(tmp_path)
    runs = tmp_path / "runs"
    started = time.monotonic()
    code = mission.main(
        ["--config", str(config), "--runs-dir", str(runs), "--in-process", "--no-figures"]
    )
    took = time.monotonic() - started
    out = capsys.readouterr()
    assert code == 1, out.out + out.err
    status = check_failed_folder(only_run(runs))
    assert status["reason"] in out.out  # the summary's "run failed: <reason>"
    assert took < 60.0, took  # on the configure's answer, not after a timeout


def test_mission__processes__configure_failure_stops_the_run_with_the_reason(ros_process, tmp_path):
    config, _ = bad_vessel_config(tmp_path)
    runs = tmp_path / "runs"
    log = tmp_path / "runner.log"
    with log.open("w") as out:
        process = ros_process(
            "-m", "asv_bringup.mission", "--config", str(config), "--runs-dir", str(runs),
            "--no-figures", "--no-progress", stdout=out, stderr=subprocess.STDOUT,
        )  # fmt: skip
        try:
            assert process.wait(timeout=120) == 1, log.read_text()
        finally:
            if process.poll() is None:
                process.send_signal(signal.SIGKILL)
    text = log.read_text()
    folder = only_run(runs)
    status = check_failed_folder(folder)
    assert f"run failed: {status['reason']}" in text
    assert "last lines of" in text and "asv_mpc_controller.log" in text
    pids = {name: info["pid"] for name, info in status["nodes"].items()}
    assert sorted(pids) == ["asv_mpc_controller", "asv_recorder", "asv_simulator"]
    assert not [p for p in pids.values() if alive(p)], pids
    # the bring-up stopped before any activate: the simulator never became ready
    assert "simulator ready" not in (folder.logs / "asv_simulator.log").read_text()
    controller_log = (folder.logs / "asv_mpc_controller.log").read_text()
    assert f"configure failed: {status['reason'].split(': ', 2)[2]}" in controller_log


# --- a malformed simulator input: the run fails, the report says why (issue 26, item 1) -------
#: what the simulator loads, made malformed: the vessel without three required fields (the
#: message names them) and a scenario that is no valid YAML (given to both nodes)
MISSING_VESSEL_FIELDS = ("name", "radius", "thrusters")


def bad_simulator_input(folder: Path, which: str) -> tuple[Path, list[str], str]:
    """A tiny run whose simulator (``which`` = "vessel") or simulator and controller
    (``which`` = "scenario", as ``--scenario`` gives it) get a malformed file; the runner's
    extra arguments and the text the failure's reason must hold."""
    config, _ = bad_vessel_config(folder)  # the tiny run; its controller's file replaced below
    doc = yaml.safe_load(config.read_text())
    del doc["asv_mpc_controller"]["ros__parameters"]["vessel_file"]
    config.write_text(yaml.safe_dump(doc))
    if which == "vessel":
        vessel = yaml.safe_load((PACKAGE_DIR / "config" / "vessel_default.yaml").read_text())
        for key in MISSING_VESSEL_FIELDS:
            del vessel[key]
        bad = folder / "sim_vessel.yaml"
        bad.write_text(yaml.safe_dump(vessel))
        extra = ["--set", f"asv_simulator.vessel_file={bad}"]
        return config, extra, f"missing required field(s) {list(MISSING_VESSEL_FIELDS)}"
    bad = folder / "bad_scenario.yaml"
    bad.write_text("step_cap: [12\n")  # an unclosed list
    return config, ["--scenario", str(bad)], "bad_scenario.yaml: not valid YAML"


def check_bring_up_failed(folder: RunFolder, node_names: tuple[str, ...], expected: str) -> str:
    status = folder.read_status()
    assert status["status"] == "failed", status
    reason = status["reason"]
    assert reason.startswith(
        tuple(f"bring-up stopped: /{n} failed to configure: " for n in node_names)
    ), reason
    assert expected in reason, reason
    summary = json.loads(folder.summary.read_text())
    assert summary["run"]["status"] == "failed"
    assert any("inputs cannot be loaded" in p for p in summary["problems"]), summary["problems"]
    return reason


@pytest.mark.parametrize("which", ["vessel", "scenario"])
def test_mission__in_process__malformed_simulator_input__run_failed_line_no_traceback(
    which, tmp_path, capsys
):
    config, extra, expected = bad_simulator_input(tmp_path, which)
    runs = tmp_path / "runs"
    started = time.monotonic()
    code = mission.main(
        ["--config", str(config), "--runs-dir", str(runs), "--in-process", "--no-figures", *extra]
    )
    took = time.monotonic() - started
    out = capsys.readouterr()
    assert code == 1, out.out + out.err
    nodes = ("asv_simulator",) if which == "vessel" else ("asv_simulator", "asv_mpc_controller")
    reason = check_bring_up_failed(only_run(runs), nodes, expected)
    assert f"run failed: {reason}" in out.out
    assert "Traceback" not in out.out + out.err
    assert took < 60.0, took


def test_mission__processes__malformed_simulator_vessel__run_failed_line_and_report_exit_1(
    ros_process, tmp_path
):
    config, extra, expected = bad_simulator_input(tmp_path, "vessel")
    runs = tmp_path / "runs"
    out_path, err_path = tmp_path / "runner.out", tmp_path / "runner.err"
    with out_path.open("w") as out, err_path.open("w") as err:
        process = ros_process(
            "-m", "asv_bringup.mission", "--config", str(config), "--runs-dir", str(runs),
            "--no-figures", "--no-progress", *extra, stdout=out, stderr=err,
        )  # fmt: skip
        try:
            code = process.wait(timeout=120)
        finally:
            if process.poll() is None:
                process.send_signal(signal.SIGKILL)
    stdout, stderr = out_path.read_text(), err_path.read_text()
    assert code == 1, stdout + stderr
    folder = only_run(runs)
    reason = check_bring_up_failed(folder, ("asv_simulator",), expected)
    assert f"run failed: {reason}" in stdout
    # the node's own log tail may hold its traceback; none comes from the runner or its report
    assert re.search(r'File ".*asv_bringup', stderr) is None, stderr
    # the report of that folder: exit 1 (the folder has problems), the reason, no traceback
    report = ros_process(
        "-m", "asv_bringup.report", str(folder.path), "--no-figures",
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    rep_out, rep_err = report.communicate(timeout=60)
    assert report.returncode == 1, rep_out + rep_err
    assert f"run failed: {reason}" in rep_out
    assert f"problem: the simulator's inputs cannot be loaded: {folder.inputs}" in rep_out
    assert "Traceback" not in rep_out + rep_err and "1 problem in" in rep_err
