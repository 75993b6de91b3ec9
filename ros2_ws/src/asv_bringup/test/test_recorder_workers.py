"""The recorder with workers (in-process over DDS): one MCAP per (worker, episode) with the
worker in its metadata and the real topic names, a worker found in the graph recorded from
when it appears, and the readers (report, replay topic selection) match by the topic's name
in whichever namespace it was recorded."""

from __future__ import annotations

import json

from rclpy.node import Node
from rclpy.parameter import Parameter
from rosbags.highlevel import AnyReader

from asv_bringup.replay import select_topics
from asv_bringup.report_episodes import read_episode_file
from asv_common.qos import reliable_qos
from asv_msgs.msg import PolicySensitivity, ThrusterCommand, VesselState
from asv_msgs.srv import ResetEpisode
from asv_recording.bag_reader import episode_worker, messages_of, read_episode, read_raw
from asv_recording.recorder_node import RecorderNode

TOPICS = {
    "vessel_state": VesselState,
    "thruster_command": ThrusterCommand,
    "policy_sensitivity": PolicySensitivity,
}


def publish_episode(pubs: dict, episode: int, steps: int, cost: float) -> None:
    for k in range(steps + 1):
        s = VesselState(episode=episode, step=k, stage_cost=cost)
        s.done = s.truncated = k == steps
        pubs["vessel_state"].publish(s)
        if k < steps:
            pubs["thruster_command"].publish(ThrusterCommand(episode=episode, step=k))
            pubs["policy_sensitivity"].publish(PolicySensitivity(episode=episode, step=k))


def test_recorder__one_file_per_worker_episode_and_a_worker_found_in_the_graph(
    ros_context, spin, wait_until, tmp_path
):
    run_dir = tmp_path / "run"
    recorder = RecorderNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("run_dir", value=str(run_dir)),
            Parameter("grace_period", value=0.2),
            Parameter("workers", value=["/worker_0"]),
        ],
    )
    first = Node("peer", namespace="/worker_0", context=ros_context)
    late = Node("peer", namespace="/worker_5", context=ros_context)
    qos = reliable_qos(1000)
    pubs = {
        ns: {t: n.create_publisher(c, t, qos) for t, c in TOPICS.items()}
        for ns, n in (("/worker_0", first), ("/worker_5", late))
    }
    spin(recorder, first, late)
    assert wait_until(
        lambda: all(p.get_subscription_count() == 1 for p in pubs["/worker_0"].values())
    )
    assert all(p.get_subscription_count() == 0 for p in pubs["/worker_5"].values())
    # worker_5 becomes a worker (offers reset_episode): the recorder finds it
    late.create_service(ResetEpisode, "reset_episode", lambda req, res: res)
    assert wait_until(
        lambda: all(p.get_subscription_count() == 1 for p in pubs["/worker_5"].values()),
        timeout=10.0,
    )
    # the same episode id on both workers, different contents
    publish_episode(pubs["/worker_0"], 1, 4, cost=1.0)
    publish_episode(pubs["/worker_5"], 1, 6, cost=2.0)

    def closed() -> bool:
        eps = recorder.stats["episodes"]
        return len(eps) == 2 and all(e["closed"] for e in eps.values())

    assert wait_until(closed, timeout=10.0), recorder.summary()
    recorder.close()
    stats = json.loads((run_dir / "recording.json").read_text())
    assert sorted(stats["episodes"]) == ["worker_0/1", "worker_5/1"]
    for key, ns, steps in (("worker_0/1", "/worker_0", 4), ("worker_5/1", "/worker_5", 6)):
        entry = stats["episodes"][key]
        assert entry["file"] == f"{ns.strip('/')}/episode_0001.mcap" and entry["worker"] == ns
        assert entry["done_recorded"] and entry["step_gaps"] == {}
        path = run_dir / entry["file"]
        raw = read_raw(path)
        assert raw.metadata["asv_recording"]["worker"] == ns
        assert sorted(raw.topics) == sorted(f"{ns}/{t}" for t in TOPICS)  # real names only
        with AnyReader([path]) as reader:  # an independent reader agrees
            assert {c.topic for c in reader.connections} == set(raw.topics)
        topics = read_episode(path)
        assert episode_worker(topics) == ns
        states = [m for _, m in messages_of(topics, "vessel_state")]
        assert [m.step for m in states] == list(range(steps + 1))
        ep = read_episode_file(path, run_dir)
        assert ep.worker == ns and ep.file == entry["file"] and int(ep.steps.max()) == steps
        assert sorted(select_topics(raw, ["vessel_state"]).topics) == [f"{ns}/vessel_state"]
