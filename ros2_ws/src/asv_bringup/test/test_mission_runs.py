"""The mission runner end to end with a tiny preset (step cap 12; an evaluation of theta_0,
1 update = 1 antithetic pair + the evaluation of its theta, then the final policy's episode):
in one process, across OS processes, interrupted by SIGINT, with a node killed and with a
stalled node. Every run's folder is checked against its own MCAP files (read independently
with the ``rosbags`` library)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from rclpy.node import Node
from rosbags.highlevel import AnyReader

from asv_bringup import mission, mission_prepare, report
from asv_bringup.figures import FILES
from asv_bringup.params_file import read_params_file
from asv_bringup.run_folder import RunFolder
from asv_common.qos import reliable_qos
from asv_msgs.msg import VesselState
from asv_recording.bag_reader import read_episode

STEP_CAP = 12
# 12-step episodes never dock, so the safety check (which needs docking) is off
TINY_LEARNER = {"perturbation_pairs": 1, "evaluation_episodes": 1, "safe_updates": False}
EPISODES = 1 + 3 + 1  # evaluation of theta_0, (pair + evaluation) per update, final episode


def tiny_config(folder: Path, step_cap: int = STEP_CAP, updates: int = 1, **mission_params) -> Path:
    """The tiny run; one worker (the single stack in the root namespace) unless
    ``workers`` is given: the tests here check that layout (test_mission_workers: W > 1)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scenario.yaml").write_text(yaml.safe_dump({"step_cap": step_cap}))
    mission_params = {"workers": 1, **mission_params}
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


RECORD = {"vessel_state", "thruster_command", "policy_sensitivity"}  # the episode's record


def record_counts(path: Path) -> dict[str, int]:
    """rosbags' counts of the record topics (the standard view topics beside them left out:
    docs/standard-topics.md); the file must hold the view topics too."""
    counts = rosbags_counts(path)
    view = {t for t in counts if t.rsplit("/", 1)[-1] not in RECORD}
    assert {t.rsplit("/", 1)[-1] for t in view} >= {"scenario_markers", "odom"}, counts
    return {t: n for t, n in counts.items() if t not in view}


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
        counts = record_counts(path)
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
    # learning.mcap: the updates and every node's /diagnostics (the run's health history)
    totals.update(rosbags_counts(folder.episodes / "learning.mcap"))
    assert totals.get("/diagnostics", 0) >= 1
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
    assert recording["lost_in_middleware"] == recording["late_written_apart"] == 0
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
    again, resolved = mission_prepare.prepare_run(config=folder.config, runs_dir=tmp_path)
    rerun = read_params_file(again.config)
    moved = {
        ("asv_recorder", "run_dir"),
        ("asv_learner", "checkpoint_path"),
        *((n, f) for n in ("asv_simulator", "asv_mpc_controller") for f in ("scenario_file",)),
        *((n, "vessel_file") for n in ("asv_simulator", "asv_mpc_controller", "asv_learner")),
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


@pytest.mark.parametrize("content", ["empty", "unrelated config.yaml", "episodes only"])
def test_report__not_a_run_folder__exit_2_and_nothing_written(content, tmp_path, capsys):
    folder = tmp_path / "folder"
    folder.mkdir()
    if content == "unrelated config.yaml":
        (folder / "config.yaml").write_text("server:\n  port: 80\n")
    elif content == "episodes only":
        (folder / "episodes").mkdir()
        (folder / "episodes" / "episode_0001.mcap").write_bytes(b"\x89MCAP0\r\n")
    before = sorted(p.relative_to(folder) for p in folder.rglob("*"))
    assert report.main([str(folder)]) == 2
    out = capsys.readouterr()
    assert "not a run folder" in out.err and out.out == ""
    assert sorted(p.relative_to(folder) for p in folder.rglob("*")) == before  # nothing written


def test_report__corrupted_episode__exit_1_names_it_and_counts_the_files(
    in_process_run, tmp_path, capsys
):
    _, original, _ = in_process_run
    folder = RunFolder(tmp_path / "run")
    shutil.copytree(original.path, folder.path)
    damaged = folder.episodes / "episode_0002.mcap"
    data = bytearray(damaged.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 8] = bytes(b ^ 0xFF for b in data[middle : middle + 8])
    damaged.write_bytes(bytes(data))
    assert report.main([str(folder.path), "--no-figures"]) == 1
    out = capsys.readouterr()
    assert "report: 1 problem in" in out.err
    assert "problem: episode_0002.mcap: " in out.out
    assert f"episodes/ ({EPISODES} episode MCAP files, 1 damaged: episode_0002.mcap)" in out.out
    summary = json.loads(folder.summary.read_text())
    assert summary["files"]["episode_files"] == EPISODES
    assert summary["files"]["episode_files_damaged"] == ["episode_0002.mcap"]
    assert [p for p in summary["problems"] if p.startswith("episode_0002.mcap: ")], summary
    # the undamaged folder: exit 0, every file that is listed exists
    good = shutil.copytree(original.path, tmp_path / "good")
    assert report.main([str(good), "--no-figures"]) == 0
    listed = capsys.readouterr().out.split("files: ", 1)[1]
    for name in ("config.yaml", "run.json", "checkpoint.json", "summary.json", "logs/"):
        assert name in listed and (good / name.rstrip("/")).exists(), name
    assert f"episodes/ ({EPISODES} episode MCAP files)" in listed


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
    # managed bring-up, on events: every node started, configured, activated, then the learner
    order = [
        "started asv_mpc_controller",
        "configured /asv_simulator, /asv_mpc_controller in",
        "activated /asv_simulator, /asv_mpc_controller in",
        "started asv_learner",
    ]
    at = [text.find(line) for line in order]
    assert -1 not in at and at == sorted(at), text


def _run_until_first_states(
    ros, ros_domain_id, tmp_path, cleanup_pids, *extra, config=None, topic="vessel_state", nodes=4
):
    """Start a runner (long episodes, or ``config``) and return once a watcher in this process
    has seen an episode on ``topic`` reach step 5, with the episode still running (on the
    runner's ROS domain; ``nodes``: how many node processes the run starts)."""
    ros_process, ros_context, spin = ros
    watcher = Node("mission_watcher", context=ros_context)
    steps: list[int] = []
    watcher.create_subscription(
        VesselState, topic, lambda m: steps.append(m.step), reliable_qos(1000)
    )
    spin(watcher)
    runs = tmp_path / "runs"
    if config is None:
        config = tiny_config(tmp_path, step_cap=400, updates=2, stop_timeout=2.0)
    process, log = start_runner(ros_process, config, runs, ros_domain_id, *extra)
    wait_for(lambda: runs.exists() and any(runs.iterdir()), 30, "the run folder")
    folder = only_run(runs)
    wait_for(lambda: len(node_pids(folder)) == nodes, 90, f"the learner: {log.read_text()}")
    cleanup_pids += node_pids(folder).values()
    wait_for(lambda: steps and steps[-1] >= 5, 120, f"steps on {topic}: {log.read_text()}")
    return process, log, folder


@pytest.fixture
def ros(ros_process, ros_context, spin):
    return ros_process, ros_context, spin


@pytest.mark.slow
def test_mission__sigint_to_runner__stops_every_node_and_leaves_a_readable_folder(
    ros, ros_domain_id, tmp_path, cleanup_pids
):
    process, log, folder = _run_until_first_states(ros, ros_domain_id, tmp_path, cleanup_pids)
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
    ros, ros_domain_id, tmp_path, cleanup_pids
):
    process, log, folder = _run_until_first_states(ros, ros_domain_id, tmp_path, cleanup_pids)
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
def test_mission__runner_killed_by_sigkill__no_node_outlives_it(
    ros, ros_domain_id, tmp_path, cleanup_pids
):
    """Nothing of the runner runs after SIGKILL: its nodes get SIGTERM from the kernel (parent
    death signal) and stop as on any SIGTERM (the recorder closes its files)."""
    process, log, folder = _run_until_first_states(ros, ros_domain_id, tmp_path, cleanup_pids)
    pids = node_pids(folder)
    assert all(alive(p) for p in pids.values()), pids
    process.kill()
    assert process.wait(timeout=10) == -signal.SIGKILL
    wait_for(lambda: not [p for p in pids.values() if alive(p)], 30, f"the nodes {pids} to exit")
    assert processes_using(folder.config) == []
    assert folder.read_status()["status"] == "running"  # what a killed runner leaves
    for path in folder.episode_files():  # closed by the recorder on its SIGTERM
        read_episode(path)


@pytest.mark.slow
def test_mission__a_stalled_node__is_reported_and_never_hangs(
    ros, ros_domain_id, tmp_path, cleanup_pids
):
    process, log, folder = _run_until_first_states(
        ros, ros_domain_id, tmp_path, cleanup_pids, "--stall-timeout", "3"
    )
    stopped_at = time.monotonic()
    os.kill(node_pids(folder)["asv_simulator"], signal.SIGSTOP)
    assert process.wait(timeout=60) == 1, log.read_text()
    assert time.monotonic() - stopped_at < 40
    assert not [p for p in node_pids(folder).values() if alive(p)]
    status = folder.read_status()
    assert status["status"] == "failed" and status["reason"].startswith("stall"), status
    assert "SIGKILL" in status["nodes"]["asv_simulator"]["exit"]


# --- W > 1 workers ---------------------------------------------------------------------------
def test_mission__in_process__two_workers__consistent_folder_per_worker_files(tmp_path):
    config = tiny_config(tmp_path, workers=2)
    runs = tmp_path / "runs"
    code = mission.main(["--config", str(config), "--runs-dir", str(runs), "--in-process"])
    assert code == 0
    folder = only_run(runs)
    params = read_params_file(folder.config)
    assert params["asv_mission"]["workers"] == 2
    assert params["asv_learner"]["workers"] == params["asv_recorder"]["workers"]
    assert params["asv_learner"]["workers"] == ["/worker_0", "/worker_1"]
    summary = json.loads(folder.summary.read_text())
    assert summary["run"]["status"] == "completed" and summary["problems"] == []
    assert summary["totals"]["episodes"] == EPISODES and summary["totals"]["J_consistent"]
    files = [str(p.relative_to(folder.episodes)) for p in folder.episode_files()]
    assert len(files) == EPISODES and all(f.startswith(("worker_0/", "worker_1/")) for f in files)
    per = summary["workers"]["per_worker"]
    assert sorted(per) == ["/worker_0", "/worker_1"], per
    assert sum(w["episodes"] for w in per.values()) == EPISODES
    for entry in summary["episodes"]:  # real topic names, the worker from them
        assert entry["messages"] == record_counts(folder.episodes / entry["file"])
        assert set(entry["messages"]) == {
            f"{entry['worker']}/{t}"
            for t in ("vessel_state", "thruster_command", "policy_sensitivity")
        }
    (u,) = summary["updates"]
    assert u["J_consistent"] and len(u["episode_ids"]) == 2
    assert summary["final_episode"]["evaluation"] is True
    ckpt = json.loads(folder.checkpoint.read_text())
    final = ckpt["metadata"]["final_evaluation"]
    assert (summary["final_episode"]["worker"], summary["final_episode"]["episode"]) == (
        final["worker"],
        final["episode"],
    )
    assert mission.main(["--config", str(folder.config), "--runs-dir", str(tmp_path / "again"),
                         "--in-process", "--no-figures"]) == 0  # fmt: skip
    rerun = json.loads(only_run(tmp_path / "again").checkpoint.read_text())
    assert rerun["theta"] == ckpt["theta"]  # the config reruns the run: the same theta


@pytest.mark.slow
def test_mission__processes__a_worker_killed_mid_run__the_run_completes_and_names_it(
    ros, ros_domain_id, tmp_path, cleanup_pids
):
    config = tiny_config(tmp_path, step_cap=60, workers=2, stop_timeout=2.0)
    doc = yaml.safe_load(config.read_text())
    doc["asv_learner"]["ros__parameters"]["worker_stall_timeout"] = 3.0
    config.write_text(yaml.safe_dump(doc))
    process, log, folder = _run_until_first_states(
        ros, ros_domain_id, tmp_path, cleanup_pids,
        config=config, topic="/worker_1/vessel_state", nodes=6,
    )  # fmt: skip
    pids = node_pids(folder)
    os.kill(pids["worker_1/asv_simulator"], signal.SIGKILL)
    assert process.wait(timeout=240) == 0, log.read_text()
    assert not [p for p in pids.values() if alive(p)]
    status = folder.read_status()
    assert status["status"] == "completed", status
    (lost,) = status["workers_lost"]
    assert lost["worker"] == "/worker_1" and "SIGKILL" in lost["reason"]
    assert "SIGKILL" in status["nodes"]["worker_1/asv_simulator"]["exit"]
    assert "after SIGINT" in status["nodes"]["worker_1/asv_mpc_controller"]["exit"]
    summary = json.loads(folder.summary.read_text())
    assert [w["worker"] for w in summary["workers"]["lost"]] == ["/worker_1"]
    assert summary["totals"]["J_consistent"], summary["updates"]
    text = log.read_text()
    assert "worker /worker_1 lost" in text and "run completed" in text


@pytest.mark.slow
def test_mission__compose_workers__one_process_per_worker__a_killed_worker_is_named(
    ros, ros_domain_id, tmp_path, cleanup_pids
):
    """``--compose-workers``: each worker's simulator and controller in one process
    (asv_bringup.worker_process); the managed bring-up reaches both nodes in it, and a worker
    process killed mid-run is lost as a whole while the run completes on the other."""
    config = tiny_config(tmp_path, step_cap=60, workers=2, stop_timeout=2.0)
    doc = yaml.safe_load(config.read_text())
    doc["asv_learner"]["ros__parameters"]["worker_stall_timeout"] = 3.0
    config.write_text(yaml.safe_dump(doc))
    process, log, folder = _run_until_first_states(
        ros, ros_domain_id, tmp_path, cleanup_pids, "--compose-workers",
        config=config, topic="/worker_1/vessel_state", nodes=4,
    )  # fmt: skip
    pids = node_pids(folder)
    assert sorted(pids) == [
        "asv_learner",
        "asv_recorder",
        "worker_0/asv_worker",
        "worker_1/asv_worker",
    ]
    os.kill(pids["worker_1/asv_worker"], signal.SIGKILL)
    assert process.wait(timeout=240) == 0, log.read_text()
    assert not [p for p in node_pids(folder).values() if alive(p)]
    status = folder.read_status()
    assert status["status"] == "completed", status
    (lost,) = status["workers_lost"]
    assert lost["worker"] == "/worker_1" and "SIGKILL" in lost["reason"]
    assert "SIGKILL" in status["nodes"]["worker_1/asv_worker"]["exit"]
    summary = json.loads(folder.summary.read_text())
    assert summary["totals"]["J_consistent"], summary["updates"]
    text = log.read_text()
    assert "configured /worker_0/asv_simulator, /worker_0/asv_mpc_controller" in text, text
    assert "worker /worker_1 lost" in text and "run completed" in text
