"""The mission runner end to end with a tiny preset (step cap 12; an evaluation of theta_0,
1 update = 1 antithetic pair + the evaluation of its theta, then the final policy's episode):
in one process, across OS processes, interrupted by SIGINT, with a node killed and with a
stalled node. Every run's folder is checked against its own MCAP files (read independently
with the ``rosbags`` library)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from rosbags.highlevel import AnyReader

from asv_bringup import mission, report
from asv_bringup.bag_reader import read_episode
from asv_bringup.figures import FILES
from asv_bringup.presets import read_params_file
from asv_bringup.run_folder import RunFolder

STEP_CAP = 12
# 12-step episodes never dock, so the safety check (which needs docking) is off
TINY_LEARNER = {"perturbation_pairs": 1, "evaluation_episodes": 1, "safe_updates": False}
EPISODES = 1 + 3 + 1  # evaluation of theta_0, (pair + evaluation) per update, final episode


def tiny_config(folder: Path, step_cap: int = STEP_CAP, updates: int = 1, **mission_params) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scenario.yaml").write_text(yaml.safe_dump({"step_cap": step_cap}))
    doc = {
        "asv_mission": {"ros__parameters": {"preset": "tiny", **mission_params}},
        "asv_simulator": {"ros__parameters": {"scenario_file": "scenario.yaml"}},
        "asv_mpc_controller": {"ros__parameters": {"scenario_file": "scenario.yaml"}},
        "asv_learner": {"ros__parameters": TINY_LEARNER | {"updates": updates}},
    }
    path = folder / "tiny.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def only_run(runs: Path) -> RunFolder:
    folders = sorted(p for p in runs.iterdir() if p.is_dir())
    assert len(folders) == 1, folders
    return RunFolder(folders[0])


def rosbags_counts(path: Path) -> dict[str, int]:
    """Messages per topic, decoded by an independent reader (every message deserialized)."""
    counts: dict[str, int] = {}
    with AnyReader([path]) as reader:
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
    return counts


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie (exited, not yet reaped by its parent) is not running
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def processes_using(config: Path) -> list[int]:
    """PIDs of processes whose command line names this run's config file."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmdline = (entry / "cmdline").read_bytes()
            except OSError:
                continue
            if str(config).encode() in cmdline and alive(int(entry.name)):
                found.append(int(entry.name))
    return found


def check_complete_folder(folder: RunFolder, episodes: int, updates: int) -> dict:
    for path in (folder.config, folder.status_file, folder.summary, folder.checkpoint):
        assert path.is_file(), path
    files = folder.episode_files()
    assert [p.name for p in files] == [f"episode_{k:04d}.mcap" for k in range(1, episodes + 1)]
    assert (folder.episodes / "learning.mcap").is_file()
    for name in FILES.values():
        assert (folder.figures / name).stat().st_size > 10_000, name
    summary = json.loads(folder.summary.read_text())
    assert summary["run"]["status"] == "completed", summary["run"]
    assert summary["totals"]["episodes"] == episodes
    assert summary["totals"]["updates"] == updates
    assert summary["problems"] == []
    totals: dict[str, int] = {}
    for path, entry in zip(files, summary["episodes"], strict=True):
        counts = rosbags_counts(path)
        assert entry["messages"] == counts
        for topic, n in counts.items():
            totals[topic] = totals.get(topic, 0) + n
        states = [m for _, m in read_episode(path)["/vessel_state"]]
        assert entry["steps"] == states[-1].step == STEP_CAP
        assert counts["/vessel_state"] == STEP_CAP + 1
        assert counts["/policy_sensitivity"] == counts["/thruster_command"] == STEP_CAP
        assert entry["truncated"] and not entry["success"]
        assert entry["J"] == pytest.approx(sum(m.stage_cost for m in states), rel=1e-12)
        assert entry["state_steps"] == {"missing": 0, "duplicated": 0}
    totals["/learning_update"] = rosbags_counts(folder.episodes / "learning.mcap")[
        "/learning_update"
    ]
    assert summary["totals"]["messages"] == totals
    assert totals["/learning_update"] == updates
    for u in summary["updates"]:
        assert u["J_consistent"], u
        assert len(u["episode_ids"]) == 2
        assert u["transitions_used"] + u["transitions_excluded"] == 2 * STEP_CAP
    assert summary["final_episode"]["evaluation"] is True
    assert summary["final_episode"]["episode"] == episodes
    assert summary["checkpoint"]["matches_last_update"] is True
    recording = summary["recording"]
    assert recording["lost_in_middleware"] == recording["late_not_written"] == 0
    return summary


# --- in one process ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def in_process_run(tmp_path_factory):
    base = tmp_path_factory.mktemp("in_process")
    config = tiny_config(base)
    started = time.monotonic()
    code = mission.main(["--config", str(config), "--runs-dir", str(base / "runs"), "--in-process"])
    return code, only_run(base / "runs"), time.monotonic() - started


def test_mission__in_process__completes_with_a_consistent_folder(in_process_run):
    code, folder, _ = in_process_run
    assert code == 0
    summary = check_complete_folder(folder, episodes=EPISODES, updates=1)
    status = folder.read_status()
    assert status["mode"] == "in_process" and status["consistent"] is True
    assert status["software"]["casadi"] and status["software"]["python"]
    assert summary["config"]["estimator"] == "parameter_space"
    assert summary["config"]["perturbation_pairs"] == 1
    assert summary["config"]["step_cap"] == STEP_CAP


def test_mission__config_yaml__is_the_exact_rerunnable_config(in_process_run, tmp_path):
    _, folder, _ = in_process_run
    params = read_params_file(folder.config)
    scenario = Path(params["asv_simulator"]["scenario_file"])
    assert scenario.parent == folder.inputs and yaml.safe_load(scenario.read_text()) == {
        "step_cap": STEP_CAP
    }
    assert params["asv_mpc_controller"]["scenario_file"] == str(scenario)
    assert params["asv_recorder"]["run_dir"] == str(folder.episodes)
    assert params["asv_learner"]["checkpoint_path"] == str(folder.checkpoint)
    again, resolved = mission.prepare_run(config=folder.config, runs_dir=tmp_path)
    rerun = read_params_file(again.config)
    moved = {
        ("asv_recorder", "run_dir"),
        ("asv_learner", "checkpoint_path"),
        *((n, f) for n in ("asv_simulator", "asv_mpc_controller") for f in ("scenario_file",)),
        *((n, "vessel_file") for n in ("asv_simulator", "asv_mpc_controller")),
        ("asv_mpc_controller", "mpc_file"),
    }
    for node, values in params.items():
        for name, value in values.items():
            if (node, name) not in moved:
                assert rerun[node][name] == value, (node, name)
    for copy in resolved.inputs:
        assert Path(copy).parent == again.inputs


def test_report__regenerated_from_the_folder_is_identical(in_process_run):
    _, folder, _ = in_process_run
    before = json.loads(folder.summary.read_text())
    folder.summary.unlink()
    for png in folder.figures.glob("*.png"):
        png.unlink()
    out = subprocess.run(
        [sys.executable, "-m", "asv_bringup.report", str(folder.path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert f"final policy: episode {EPISODES}" in out.stdout
    assert json.loads(folder.summary.read_text()) == before
    assert sorted(p.name for p in folder.figures.glob("*.png")) == sorted(FILES.values())


def test_report__missing_folder_is_an_error(tmp_path, capsys):
    assert report.main([str(tmp_path / "nothing")]) == 2
    assert "no such run folder" in capsys.readouterr().err


# --- across OS processes -------------------------------------------------------------------
def start_runner(ros_process, config: Path, runs: Path, domain_id: int, *extra: str):
    log = open(runs.parent / "runner.log", "w")
    process = ros_process(
        "-m",
        "asv_bringup.mission",
        "--config",
        str(config),
        "--runs-dir",
        str(runs),
        "--domain-id",
        str(domain_id),
        *extra,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    return process, runs.parent / "runner.log"


def wait_for(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)


def node_pids(folder: RunFolder) -> dict[str, int]:
    return {name: info["pid"] for name, info in (folder.read_status().get("nodes") or {}).items()}


@pytest.fixture
def cleanup_pids():
    """Kill whatever node of a run a failed test left behind (by PID)."""
    pids: list[int] = []
    yield pids
    for pid in pids:
        if alive(pid):
            os.kill(pid, signal.SIGKILL)


@pytest.mark.slow
def test_mission__processes__completes_and_leaves_no_process(
    ros_process, ros_domain_id, tmp_path, cleanup_pids
):
    runs = tmp_path / "runs"
    process, log = start_runner(ros_process, tiny_config(tmp_path), runs, ros_domain_id)
    assert process.wait(timeout=240) == 0, log.read_text()
    folder = only_run(runs)
    check_complete_folder(folder, episodes=EPISODES, updates=1)
    pids = node_pids(folder)
    cleanup_pids += pids.values()
    assert sorted(pids) == ["asv_learner", "asv_mpc_controller", "asv_recorder", "asv_simulator"]
    assert not [p for p in pids.values() if alive(p)]
    assert processes_using(folder.config) == []
    for name in pids:
        assert (folder.logs / f"{name}.log").is_file()
    text = log.read_text()
    assert "run completed" in text and "wall time" in text and str(folder.path) in text


def _run_until_first_states(ros_process, ros_domain_id, tmp_path, cleanup_pids, *extra):
    runs = tmp_path / "runs"
    config = tiny_config(tmp_path, step_cap=400, updates=2, stop_timeout=2.0)
    process, log = start_runner(ros_process, config, runs, ros_domain_id, *extra)
    wait_for(lambda: runs.exists() and any(runs.iterdir()), 30, "the run folder")
    folder = only_run(runs)
    wait_for(lambda: len(node_pids(folder)) == 4, 90, f"the learner: {log.read_text()}")
    cleanup_pids += node_pids(folder).values()
    wait_for(lambda: (folder.episodes / "episode_0001.mcap").exists(), 60, "episode 1")
    time.sleep(3.0)  # some steps into episode 1
    return process, log, folder


@pytest.mark.slow
def test_mission__sigint_to_runner__stops_every_node_and_leaves_a_readable_folder(
    ros_process, ros_domain_id, tmp_path, cleanup_pids
):
    process, log, folder = _run_until_first_states(
        ros_process, ros_domain_id, tmp_path, cleanup_pids
    )
    assert process.poll() is None, log.read_text()
    process.send_signal(signal.SIGINT)
    assert process.wait(timeout=60) == 130, log.read_text()
    assert not [p for p in node_pids(folder).values() if alive(p)]
    assert processes_using(folder.config) == []
    status = folder.read_status()
    assert status["status"] == "interrupted" and "SIGINT" in status["reason"]
    assert status["consistent"] is True
    summary = json.loads(folder.summary.read_text())
    assert summary["run"]["status"] == "interrupted"
    assert summary["totals"]["episodes"] >= 1
    for path in folder.episode_files():
        assert rosbags_counts(path)["/vessel_state"] >= 1
        read_episode(path)  # complete: footer, CRCs, statistics
    assert "interrupted; every node stopped; run folder consistent" in log.read_text()


@pytest.mark.slow
def test_mission__a_node_dies__runner_stops_the_others_and_names_it(
    ros_process, ros_domain_id, tmp_path, cleanup_pids
):
    process, log, folder = _run_until_first_states(
        ros_process, ros_domain_id, tmp_path, cleanup_pids
    )
    os.kill(node_pids(folder)["asv_simulator"], signal.SIGKILL)
    assert process.wait(timeout=60) == 1, log.read_text()
    assert not [p for p in node_pids(folder).values() if alive(p)]
    status = folder.read_status()
    assert status["status"] == "failed"
    assert "asv_simulator" in status["reason"] and "SIGKILL" in status["reason"]
    text = log.read_text()
    assert "last lines of" in text and "asv_simulator.log" in text
    assert json.loads(folder.summary.read_text())["run"]["status"] == "failed"


@pytest.mark.slow
def test_mission__a_stalled_node__is_reported_and_never_hangs(
    ros_process, ros_domain_id, tmp_path, cleanup_pids
):
    process, log, folder = _run_until_first_states(
        ros_process, ros_domain_id, tmp_path, cleanup_pids, "--stall-timeout", "3"
    )
    stopped_at = time.monotonic()
    os.kill(node_pids(folder)["asv_simulator"], signal.SIGSTOP)
    assert process.wait(timeout=60) == 1, log.read_text()
    assert time.monotonic() - stopped_at < 40
    assert not [p for p in node_pids(folder).values() if alive(p)]
    status = folder.read_status()
    assert status["status"] == "failed" and status["reason"].startswith("stall"), status
    assert "SIGKILL" in status["nodes"]["asv_simulator"]["exit"]
