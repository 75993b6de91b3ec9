"""Child processes of the runner: logs, exits, stop escalation by PID, domain claims."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from asv_bringup.process_group import ProcessGroup, claim_domain_id, log_tail, ros_environment

STUBBORN = (
    "import signal, sys, time\n"
    "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
    "signal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
    "print('ignoring', flush=True)\n"
    "time.sleep(60)\n"
)
POLITE = (
    "import signal, sys, time\n"
    "signal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
    "print('ready', flush=True)\n"
    "try:\n    time.sleep(60)\nexcept KeyboardInterrupt:\n    print('bye', flush=True)\n"
)


def wait_for_line(path, text, timeout=30.0):
    deadline = time.monotonic() + timeout
    while text not in path.read_text():
        assert time.monotonic() < deadline, path.read_text()
        time.sleep(0.02)


@pytest.fixture
def group(tmp_path):
    # a grace period a loaded machine keeps: a polite child exits as soon as it gets the CPU
    # after SIGINT, so the margin costs nothing when all is well
    g = ProcessGroup(dict(os.environ), tmp_path / "logs", stop_timeout=15.0)
    yield g
    g.stop_all()


@pytest.fixture
def impatient_group(tmp_path):
    """Short grace periods, for a child that ignores SIGINT and SIGTERM."""
    g = ProcessGroup(dict(os.environ), tmp_path / "logs", stop_timeout=0.5)
    yield g
    g.stop_all()


def test_stop__sigint_is_enough_for_a_polite_child(group):
    child = group.start("polite", [sys.executable, "-c", POLITE])
    wait_for_line(child.log_path, "ready")
    group.stop("polite")
    assert child.returncode == 0 and child.stopped_by == "SIGINT"
    assert "bye" in child.log_path.read_text()
    assert child.describe_exit() == "exit code 0 after SIGINT"


def test_stop__escalates_to_sigkill(impatient_group):
    group = impatient_group
    child = group.start("stubborn", [sys.executable, "-c", STUBBORN])
    wait_for_line(child.log_path, "ignoring")
    started = time.monotonic()
    group.stop("stubborn")
    assert child.returncode == -9 and child.stopped_by == "SIGKILL"
    # two grace periods of 0.5 s, then SIGKILL (the bound: no third wait, also under load)
    assert 1.0 <= time.monotonic() - started < 20.0
    assert child.describe_exit() == "signal SIGKILL after SIGKILL"


def test_exited__reports_only_unexpected_exits(group):
    quick = group.start("quick", [sys.executable, "-c", "import sys; print('x'); sys.exit(3)"])
    slow = group.start("slow", [sys.executable, "-c", POLITE])
    quick.process.wait(10)
    wait_for_line(slow.log_path, "ready")
    assert [c.name for c in group.exited()] == ["quick"]
    assert quick.describe_exit() == "exit code 3"
    group.stop("slow")
    assert [c.name for c in group.exited()] == ["quick"]
    assert group.running() == []
    with pytest.raises(ValueError):
        group.start("quick", [sys.executable, "-c", "pass"])


BUSY_THEN_POLITE = (
    "import time\n"
    "end = time.process_time() + 0.4\n"
    "while time.process_time() < end:\n    pass\n"
    "print('ready', flush=True)\n"
    "try:\n    time.sleep(60)\nexcept KeyboardInterrupt:\n    pass\n"
)


def test_cpu_time__of_a_stopped_child_and_of_one_that_exited(group):
    """The runner reaps its children with their CPU time (run.json ``cpu_s``): a child that
    burnt 0.4 s of CPU and then slept reports 0.4 s and more, not its wall time."""
    busy = group.start("busy", [sys.executable, "-c", BUSY_THEN_POLITE])
    sleeper = group.start("sleeper", [sys.executable, "-c", "import time; time.sleep(0.5)"])
    wait_for_line(busy.log_path, "ready")
    time.sleep(1.0)  # wall time that costs no CPU
    group.stop("busy")
    assert busy.returncode == 0 and busy.cpu_s is not None
    assert 0.4 <= busy.cpu_s < 0.4 + (time.monotonic() - busy.started) - 1.0
    assert sleeper.wait(30.0) == 0  # exited on its own: reaped by the poll, CPU time known
    assert sleeper.cpu_s is not None and sleeper.cpu_s < 0.5
    assert group.exited() == [sleeper]


IGNORING_RUNNER = """
import os, signal, sys
from pathlib import Path
from asv_bringup.process_group import ProcessGroup
signal.signal(signal.SIGINT, signal.SIG_IGN)  # as under nohup or `runner &` in a script
group = ProcessGroup(dict(os.environ), Path(sys.argv[1]), stop_timeout=15.0)
child = group.start("polite", [sys.executable, "-c", sys.argv[2]])
while "ready" not in child.log_path.read_text():
    pass
group.stop("polite")
print(child.stopped_by, child.returncode, flush=True)
"""


def test_stop__sigint_works_when_the_runner_ignores_it(tmp_path):
    """A runner that inherited SIGINT ignored (nohup, a background job of a script) does not
    pass that on: its children stop on SIGINT (measured: before, they ignored it too and were
    escalated to SIGKILL)."""
    out = subprocess.run(
        [sys.executable, "-c", IGNORING_RUNNER, str(tmp_path / "logs"), POLITE],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    assert out.stdout.split() == ["SIGINT", "0"], out.stdout + out.stderr
    assert "bye" in (tmp_path / "logs" / "polite.log").read_text()


def test_children_run_in_their_own_session(group):
    child = group.start("polite", [sys.executable, "-c", POLITE])
    wait_for_line(child.log_path, "ready")
    assert os.getsid(child.pid) == child.pid != os.getsid(0)


def test_log_tail(tmp_path):
    path = tmp_path / "x.log"
    assert log_tail(path) == ""
    path.write_text("".join(f"line {i}\n" for i in range(50)))
    assert log_tail(path, 3) == "line 47\nline 48\nline 49"


def test_ros_environment__localhost_domain_and_log_dir(tmp_path):
    env = ros_environment(42, tmp_path, {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "KEEP": "1"})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_DOMAIN_ID"] == "42" and env["ROS_LOG_DIR"] == str(tmp_path)
    assert env["KEEP"] == "1"
    # only when asked for (a multi-host run, README "Workers"; never used by the tests)
    wide = ros_environment(42, tmp_path, {}, discovery_range="SUBNET")
    assert wide["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    with pytest.raises(ValueError, match="discovery range"):
        ros_environment(42, tmp_path, {}, discovery_range="EVERYWHERE")


def test_claim_domain_id__two_claims_differ_and_release():
    first, lock_a = claim_domain_id()
    second, lock_b = claim_domain_id()
    try:
        assert first != second
    finally:
        lock_a.close()
        lock_b.close()
    chosen, lock = claim_domain_id(7)
    lock.close()
    assert chosen == 7
    with pytest.raises(ValueError):
        claim_domain_id(999)


RUNNER = """
import os, sys, time
from pathlib import Path
from asv_bringup.process_group import ProcessGroup
group = ProcessGroup(dict(os.environ), Path(sys.argv[1]), stop_timeout=0.5)
child = group.start("node", [sys.executable, "-c", sys.argv[2]])
print(child.pid, flush=True)
time.sleep(60)
"""
NODE = (
    "import signal, sys, time\n"
    "def bye(signum, frame):\n"
    "    print('got', signal.Signals(signum).name, flush=True)\n"
    "    sys.exit(0)\n"
    "signal.signal(signal.SIGTERM, bye)\n"
    "print('ready', flush=True)\n"
    "time.sleep(60)\n"
)


def test_child__never_outlives_its_runner_killed_by_sigkill(ros_process, tmp_path):
    """Nothing of a runner killed by SIGKILL can stop its children: the kernel sends them
    SIGTERM (parent-death signal), and they shut down as on any SIGTERM."""
    runner = ros_process(
        "-c", RUNNER, str(tmp_path / "logs"), NODE, stdout=subprocess.PIPE, text=True
    )
    child_pid = int(runner.stdout.readline())
    log = tmp_path / "logs" / "node.log"
    wait_for_line(log, "ready")
    assert alive(child_pid)
    runner.kill()
    assert runner.wait(timeout=10) == -signal.SIGKILL
    deadline = time.monotonic() + 10.0
    while alive(child_pid):
        assert time.monotonic() < deadline, f"child {child_pid} outlived its runner"
        time.sleep(0.05)
    wait_for_line(log, "got SIGTERM")


def alive(pid: int) -> bool:
    """Running (a zombie, exited but not yet reaped, is not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False
