"""Simulated time and the TF tree per worker (issue 26): with W > 1 every worker's simulator
publishes its own time on its own ``clock`` (``/worker_i/clock``), not all of them onto one
``/clock``; a user's node of a worker with ``use_sim_time`` reads that worker's time after
remapping ``/clock``. The TF tree is the worker's own in the same way (``/worker_i/tf``)."""

from __future__ import annotations

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time
from tf2_msgs.msg import TFMessage

from asv_common import names
from asv_common.qos import reliable_qos
from asv_sim.simulator_node import SimulatorNode

WORKERS = ("/worker_1", "/worker_2")


def _simulators(ros_context) -> list[SimulatorNode]:
    quiet = [Parameter("diagnostics_period", value=0.0)]
    return [
        SimulatorNode(context=ros_context, namespace=ns, parameter_overrides=quiet)
        for ns in WORKERS
    ]


def test_clock__one_per_worker__a_use_sim_time_node_reads_its_workers_time(
    ros_context, spin, wait_until
):
    sims = _simulators(ros_context)
    # a user's node in worker_1's namespace on sim time: /clock remapped to the worker's clock
    user = Node(
        "user_node",
        context=ros_context,
        namespace=WORKERS[0],
        cli_args=["--ros-args", "-r", f"/clock:={WORKERS[0]}/clock"],
        parameter_overrides=[Parameter("use_sim_time", value=True)],
    )
    spin(*sims, user)

    def topics() -> set[str]:
        return {name for name, _ in user.get_topic_names_and_types()}

    assert wait_until(lambda: {f"{ns}/clock" for ns in WORKERS} <= topics(), timeout=10.0)
    # nobody publishes onto the shared absolute one (the user's remapped subscription is on
    # worker_1's)
    assert "/clock" not in topics()
    # each episode start moves a simulator's clock on by dt past its last state: worker_1 to
    # 1.0 s (3 episodes), worker_2 to 2.5 s (6)
    dt = sims[0].sim.dt
    expected = {WORKERS[0]: 2 * dt, WORKERS[1]: 5 * dt}

    def started(count: dict[str, int]) -> None:
        for sim in sims:
            for _ in range(count[sim.get_namespace()]):
                sim.start_episode()

    assert wait_until(lambda: sims[0]._clock_pub.get_subscription_count() >= 1, timeout=10.0), (
        "the user node's clock subscription did not match worker_1's clock"
    )
    started({WORKERS[0]: 3, WORKERS[1]: 6})
    want = Time(seconds=expected[WORKERS[0]]).nanoseconds
    assert wait_until(lambda: user.get_clock().now().nanoseconds == want, timeout=5.0), (
        user.get_clock().now(),
        want,
    )
    assert user.get_clock().ros_time_is_active
    # worker_2's later time never reached it
    assert user.get_clock().now().nanoseconds != Time(seconds=expected[WORKERS[1]]).nanoseconds


def test_tf__in_each_workers_namespace(ros_context, spin, wait_until):
    sims = _simulators(ros_context)
    probe = Node("probe", context=ros_context)
    got: dict[str, list[TFMessage]] = {f"{ns}/{names.TF}": [] for ns in WORKERS}
    static: dict[str, list[TFMessage]] = {f"{ns}/{names.TF_STATIC}": [] for ns in WORKERS}
    for topic, store in (*((t, got) for t in got), *((t, static) for t in static)):
        latched = store is static
        probe.create_subscription(
            TFMessage,
            topic,
            lambda m, t=topic, s=store: s[t].append(m),
            reliable_qos(1 if latched else 100, latched=latched),
        )
    spin(*sims, probe)
    assert wait_until(lambda: all(static.values()), timeout=10.0), static
    assert wait_until(
        lambda: all(s._standard._tf.get_subscription_count() >= 1 for s in sims), timeout=10.0
    )
    sims[1].start_episode(eta0=[4.0, -3.0, 0.0], nu0=[0.0, 0.0, 0.0])
    topic = f"{WORKERS[1]}/{names.TF}"
    assert wait_until(lambda: got[topic], timeout=5.0)
    (t,) = got[topic][0].transforms
    assert (t.transform.translation.x, t.transform.translation.y) == (-3.0, 4.0)  # ENU
    assert got[f"{WORKERS[0]}/{names.TF}"] == []  # worker_1 has no episode: nothing of it
    topics = {name for name, _ in probe.get_topic_names_and_types()}
    assert "/tf" not in topics and "/tf_static" not in topics
