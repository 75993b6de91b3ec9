"""asv_msgs end to end: every custom type crosses between two OS processes intact.

A child process (this file run as a script) publishes one sample of each message type and
serves ResetEpisode; the test subscribes, compares every field with the same samples, and calls
the service, whose request the child checks field by field as well. Each type also round-trips
through rclpy.serialization.
"""

from __future__ import annotations

import math
import signal
import subprocess
import sys
from pathlib import Path

import pytest

MESSAGE_TYPES = ("VesselState", "ThrusterCommand", "PolicySensitivity", "LearningUpdate")


def _header(sec: int, nanosec: int, frame_id: str):
    from std_msgs.msg import Header

    header = Header()
    header.stamp.sec = sec
    header.stamp.nanosec = nanosec
    header.frame_id = frame_id
    return header


def sample_vessel_state(episode: int = 4_000_000_001):
    from asv_msgs.msg import VesselState

    msg = VesselState()
    msg.header = _header(1_234_567, 890_123_456, "ned")
    msg.episode = episode
    msg.step = 417
    msg.eta = [12.5, -3.25, -math.pi + 1e-9]
    msg.nu = [0.731, -0.044, 1.5e-3]
    msg.stage_cost = 27.182818
    msg.mode = VesselState.MODE_DOCKING
    msg.clearance = 1.379
    msg.in_safe_region = True
    msg.done = True
    msg.terminated = True
    msg.truncated = True
    msg.watchdog_active = True
    msg.command_rejected = True
    msg.command_clipped = True
    msg.applied_force = [-1.5, 2.25, 3.125]
    msg.applied_azimuth = [math.pi / 2, -0.75, 0.875]
    return msg


def sample_thruster_command():
    from asv_msgs.msg import ThrusterCommand

    msg = ThrusterCommand()
    msg.header = _header(42, 999_999_999, "base_link")
    msg.episode = 7
    msg.step = 4_294_967_295
    msg.force = [0.5, -4.75, 4.0e-3]
    msg.azimuth = [math.pi / 2, 2.5, -2.5]
    msg.source = ThrusterCommand.SOURCE_SHIFTED_PLAN
    return msg


def sample_policy_sensitivity():
    from asv_msgs.msg import PolicySensitivity, ThrusterCommand

    rows, cols = 14, 5
    msg = PolicySensitivity()
    msg.header = _header(3, 14, "ned")
    msg.episode = 12
    msg.step = 99
    msg.action_coordinates = "cartesian"
    msg.policy_action = [0.1, -0.2, 0.3, -0.4, 0.5]
    msg.applied_action = [0.15, -0.25, 0.35, -0.45, 0.55]
    msg.policy_sensitivity = [((i * 37) % 11 - 5) * 0.125 + i * 1e-6 for i in range(rows * cols)]
    msg.rows = rows
    msg.cols = cols
    msg.sensitivity_valid = True
    msg.theta = [float(i) - 6.5 for i in range(rows)]
    msg.theta_version = 31
    msg.solver_status = PolicySensitivity.STATUS_NOT_CONVERGED
    msg.solver_message = "Maximum_Iterations_Exceeded"
    msg.iterations = 3000
    msg.solve_time = 0.0123
    msg.sensitivity_time = 0.00456
    msg.command_source = ThrusterCommand.SOURCE_ZERO_THRUST
    return msg


def sample_learning_update():
    from asv_msgs.msg import LearningUpdate

    msg = LearningUpdate()
    msg.header = _header(86_400, 1, "learner")
    msg.update_index = 3
    msg.estimator = "parameter_space"
    msg.episodes = 4
    msg.episode_costs = [812.5, 790.25, 1.0e4, 655.125]
    msg.j_estimate = 3064.46875
    msg.gradient = [1e-3, -2e-3, 3.5, -4.25e2]
    msg.gradient_norm = 425.0144
    msg.gradient_normalized = [5e-4, -6e-3, 10.5, -2.125]
    msg.theta_before = [1.0, 2.0, 3.0, 4.0]
    msg.theta_after = [0.999, 2.002, 2.9965, 4.425]
    msg.learning_rate = 1e-3
    msg.step_scale = 0.5
    msg.safety = "shortened: x1: seed 7: clearance 0.950 x (r_n + r0)"
    msg.evaluation_costs = [701.5, 688.25]
    msg.evaluation_j = 694.875
    msg.evaluation_min_clearance = 1.25
    msg.evaluation_docking_steps_outside_s = 2
    msg.transitions_used = 1600
    msg.transitions_excluded = 12
    msg.critic_v_condition = 1.5e6
    msg.critic_w_condition = 2.5e9
    return msg


def sample_reset_request():
    from asv_msgs.srv import ResetEpisode

    request = ResetEpisode.Request()
    request.use_default_initial_state = True
    request.eta0 = [-10.0, 20.5, 0.25]
    request.nu0 = [0.5, -0.125, 0.0625]
    request.seed = -123_456_789_012
    return request


def sample_reset_response():
    from asv_msgs.srv import ResetEpisode

    response = ResetEpisode.Response()
    response.success = True
    response.message = "episode started"
    response.episode = 9
    response.initial_state = sample_vessel_state(episode=9)
    return response


SAMPLES = {
    "VesselState": sample_vessel_state,
    "ThrusterCommand": sample_thruster_command,
    "PolicySensitivity": sample_policy_sensitivity,
    "LearningUpdate": sample_learning_update,
    "ResetEpisode.Request": sample_reset_request,
    "ResetEpisode.Response": sample_reset_response,
}


def _is_message(value: object) -> bool:
    return hasattr(type(value), "get_fields_and_field_types")


def field_differences(expected, actual, path: str = "") -> list[str]:
    """Every leaf field (recursing into nested messages) whose value differs."""
    if type(expected) is not type(actual):
        return [f"{path or '<msg>'}: type {type(actual).__name__}, expected {type(expected)}"]
    diffs = []
    for name in type(expected).get_fields_and_field_types():
        where = f"{path}.{name}" if path else name
        want, got = getattr(expected, name), getattr(actual, name)
        if _is_message(want):
            diffs += field_differences(want, got, where)
        elif isinstance(want, str | bool | int | float):
            if type(want) is not type(got) or want != got:
                diffs.append(f"{where}: {got!r} != expected {want!r}")
        elif list(want) != list(got):  # fixed arrays (numpy) and sequences (array.array)
            diffs.append(f"{where}: {list(got)!r} != expected {list(want)!r}")
    return diffs


def leaf_fields(msg, path: str = "") -> list[str]:
    """Dotted names of all non-message fields, recursing into nested messages."""
    names = []
    for name in type(msg).get_fields_and_field_types():
        value, where = getattr(msg, name), f"{path}.{name}" if path else name
        names += leaf_fields(value, where) if _is_message(value) else [where]
    return names


def _type_of(name: str):
    from asv_msgs import msg, srv

    if name.startswith("ResetEpisode."):
        return getattr(srv.ResetEpisode, name.split(".")[1])
    return getattr(msg, name)


# --- the child process ---------------------------------------------------------------------------


def child_main(prefix: str) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, QoSReliabilityPolicy

    from asv_msgs.srv import ResetEpisode

    qos = QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE)
    rclpy.init()
    node = Node("msgs_smoke_child")
    publishers = [
        (node.create_publisher(_type_of(name), f"{prefix}/{name}", qos), SAMPLES[name]())
        for name in MESSAGE_TYPES
    ]

    def publish_all() -> None:
        for publisher, sample in publishers:
            publisher.publish(sample)

    def reset(request, response):
        diffs = field_differences(sample_reset_request(), request)
        if diffs:
            response.success = False
            response.message = "request arrived changed: " + "; ".join(diffs)
            return response
        return sample_reset_response()

    node.create_service(ResetEpisode, f"{prefix}/reset_episode", reset)
    node.create_timer(0.05, publish_all)
    print("child: publishing", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print("child: stopped", flush=True)
    return 0


# --- the tests -----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", SAMPLES)
def test_samples_set_every_field(name):
    """Guard for the tests below: a field left at its default would hide a broken field."""
    differs_from_default = {
        diff.split(":")[0] for diff in field_differences(SAMPLES[name](), _type_of(name)())
    }
    assert set(leaf_fields(SAMPLES[name]())) - differs_from_default == set()


def test_policy_enums_are_the_messages_constants():
    """The controller publishes int(SolveStatus) and int(CommandSource): same names, same values."""
    from asv_mpc_controller.policy import CommandSource, SolveStatus
    from asv_msgs.msg import PolicySensitivity, ThrusterCommand

    def constants(msg_type, prefix):
        return {
            k[len(prefix) :]: getattr(msg_type, k)
            for k in dir(msg_type)
            if k.startswith(prefix) and isinstance(getattr(msg_type, k), int)
        }

    assert constants(PolicySensitivity, "STATUS_") == {s.name: s.value for s in SolveStatus}
    assert constants(ThrusterCommand, "SOURCE_") == {s.name: s.value for s in CommandSource}


@pytest.mark.parametrize("name", SAMPLES)
def test_serialization_round_trip(name):
    from rclpy.serialization import deserialize_message, serialize_message

    sample = SAMPLES[name]()
    data = serialize_message(sample)
    assert isinstance(data, bytes) and len(data) > 0
    decoded = deserialize_message(data, _type_of(name))
    assert field_differences(sample, decoded) == []
    assert decoded == sample


def test_messages_and_service_cross_processes(ros_context, ros_process, spin, wait_until, tmp_path):
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, QoSReliabilityPolicy

    from asv_msgs.srv import ResetEpisode

    prefix = "msgs_smoke"
    log_path = tmp_path / "child.log"
    with open(log_path, "w") as log:
        child = ros_process(str(Path(__file__)), prefix, stdout=log, stderr=subprocess.STDOUT)

    node = Node("msgs_smoke_test", context=ros_context)
    received: dict[str, object] = {}
    qos = QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE)
    for name in MESSAGE_TYPES:
        node.create_subscription(
            _type_of(name), f"{prefix}/{name}", lambda m, n=name: received.setdefault(n, m), qos
        )
    client = node.create_client(ResetEpisode, f"{prefix}/reset_episode")
    spin(node)

    def child_log() -> str:
        return log_path.read_text()

    def all_heard_or_child_gone() -> bool:
        return len(received) == len(MESSAGE_TYPES) or child.poll() is not None

    wait_until(all_heard_or_child_gone, 30.0)
    assert child.poll() is None, f"child died:\n{child_log()}"
    assert sorted(received) == sorted(MESSAGE_TYPES), f"missing; child log:\n{child_log()}"
    for name in MESSAGE_TYPES:
        assert field_differences(SAMPLES[name](), received[name]) == [], name

    assert client.wait_for_service(timeout_sec=10.0), f"no service; child log:\n{child_log()}"
    future = client.call_async(sample_reset_request())
    assert wait_until(future.done, 10.0), "ResetEpisode call got no response"
    response = future.result()
    assert field_differences(sample_reset_response(), response) == [], response.message

    child.send_signal(signal.SIGINT)
    assert child.wait(timeout=10) == 0, child_log()
    assert "child: stopped" in child_log()


if __name__ == "__main__":
    sys.exit(child_main(sys.argv[1]))


def test_venv_python__one_blas_thread_unless_asked(subprocess_env):
    """./asv setup's .pth sets OMP/OPENBLAS_NUM_THREADS before any import; a caller's wins."""
    code = "import os; print(os.environ['OMP_NUM_THREADS'], os.environ['OPENBLAS_NUM_THREADS'])"
    env = {k: v for k, v in subprocess_env().items() if "NUM_THREADS" not in k}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.split() == ["1", "1"], out.stderr
    env["OMP_NUM_THREADS"] = "2"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.split() == ["2", "1"], out.stderr
