"""The bridge node in-process over DDS: parameters rejected with a reason, a latched topic
published before the bridge started reaches a client that connects later, workers found by
their reset service, a topic whose publishers disagree on the type is refused."""

from __future__ import annotations

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from asv_common.config_io import ConfigError
from asv_common.qos import reliable_qos
from asv_live.bridge_node import FoxgloveBridgeNode
from asv_msgs.msg import VesselState
from asv_msgs.srv import ResetEpisode


def make_bridge(ctx, **params) -> FoxgloveBridgeNode:
    params = {"port": 0, "discovery_period": 0.1, **params}
    return FoxgloveBridgeNode(
        context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]
    )


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"port": 70000}, "parameter port: .*out of range"),
        ({"host": "not a host"}, "host: must be a host name or address"),
        ({"worker_topics": ["/odom"]}, "worker_topics: must be relative"),
        ({"workers": ["bad ns"]}, "workers: 'bad ns' is no ROS namespace"),
        ({"prot": 1}, r"unknown parameter\(s\) \['prot'\]"),
    ],
)
def test_bad_parameters__rejected_with_the_reason(ros_context, params, message):
    with pytest.raises(ConfigError, match=message):
        make_bridge(ros_context, **params)


def test_parameters_are_read_only_at_run_time(ros_context):
    bridge = make_bridge(ros_context)
    try:
        (result,) = bridge.set_parameters([Parameter("port", value=9000)])
        assert not result.successful and "read-only" in result.reason
    finally:
        bridge.destroy_node()


def path_message(n: int) -> Path:
    msg = Path()
    msg.header.frame_id = "map"
    for i in range(n):
        pose = PoseStamped()
        pose.header.frame_id = "map"
        pose.pose.position.x, pose.pose.position.y = float(i), 2.0 * i
        msg.poses.append(pose)
    return msg


def test_latched_topic__published_before_the_bridge__reaches_a_later_client(
    ros_context, spin, wait_until, foxglove_client
):
    peer = Node("peer", context=ros_context)
    pub = peer.create_publisher(Path, "reference_path", reliable_qos(10, latched=True))
    pub.publish(path_message(5))  # before the bridge exists: only a latched subscription gets it
    bridge = make_bridge(ros_context)
    spin(bridge, peer)
    assert wait_until(lambda: bridge.server.logged["/reference_path"] == 1, timeout=20.0)
    client = foxglove_client(bridge.url)  # connects after the message went through
    assert client.pump(lambda: "/reference_path" in client.channels, timeout=10.0)
    assert client.channels["/reference_path"]["schemaName"] == "nav_msgs/msg/Path"
    client.subscribe("/reference_path")
    assert client.pump(lambda: client.messages("/reference_path"), timeout=10.0)
    (got,) = client.messages("/reference_path")
    decoded = deserialize_message(got.data, Path)
    assert [(p.pose.position.x, p.pose.position.y) for p in decoded.poses] == [
        (float(i), 2.0 * i) for i in range(5)
    ]


def test_workers__found_by_their_reset_service_and_forwarded_in_their_namespace(
    ros_context, spin, wait_until, foxglove_client
):
    worker = Node("fake_simulator", namespace="/worker_3", context=ros_context)
    worker.create_service(ResetEpisode, "reset_episode", lambda req, res: res)
    pub = worker.create_publisher(VesselState, "vessel_state", reliable_qos(100))
    bridge = make_bridge(ros_context, workers=["/worker_0"])  # /worker_3 by discovery
    spin(bridge, worker)
    assert wait_until(lambda: "/worker_3" in bridge.workers, timeout=20.0)
    assert bridge.workers == ["/worker_0", "/worker_3"]
    assert wait_until(lambda: "/worker_3/vessel_state" in bridge.subscriptions_by_topic, 20.0)
    sub = bridge.subscriptions_by_topic["/worker_3/vessel_state"]
    assert wait_until(lambda: sub.get_publisher_count() == 1, timeout=20.0)
    client = foxglove_client(bridge.url)
    assert client.pump(lambda: "/worker_3/vessel_state" in client.channels, timeout=10.0)
    client.subscribe("/worker_3/vessel_state")
    assert client.pump(lambda: bridge.server.subscribed("/worker_3/vessel_state") == 1, 10.0)
    pub.publish(VesselState(episode=4, step=2, eta=[1.0, 2.0, 0.5]))
    assert client.pump(lambda: client.messages("/worker_3/vessel_state"), timeout=10.0)
    (got,) = client.messages("/worker_3/vessel_state")
    state = deserialize_message(got.data, VesselState)
    assert (state.episode, state.step, list(state.eta)) == (4, 2, [1.0, 2.0, 0.5])


def test_a_topic_of_two_types_is_refused_with_the_reason(
    ros_context, ros_domain_id, spin, wait_until
):
    peer = Node("peer", context=ros_context)
    peer.create_publisher(String, "odom", 10)
    other_context = Context()  # one participant refuses a second type on a topic
    rclpy.init(context=other_context, domain_id=ros_domain_id)
    other = Node("other", context=other_context)
    try:
        other.create_publisher(PoseStamped, "odom", 10)

        def both_types() -> bool:
            return len(dict(peer.get_topic_names_and_types()).get("/odom", [])) == 2

        assert wait_until(both_types, timeout=20.0)  # in the graph before the bridge looks
        bridge = make_bridge(ros_context)
        spin(bridge, peer)
        assert wait_until(lambda: "/odom" in bridge.refused, timeout=20.0)
        assert "several types" in bridge.refused["/odom"]
        assert "/odom" not in bridge.subscriptions_by_topic
    finally:
        other.destroy_node()
        rclpy.try_shutdown(context=other_context)
