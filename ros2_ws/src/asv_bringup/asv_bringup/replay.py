"""Replay of a recorded MCAP file: republishes its messages as recorded (raw CDR bytes).

``python -m asv_bringup.replay FILE [--rate R | --fast] [--topics T ...]``: timed replay
follows the recorded log times scaled by 1/R; ``--fast`` publishes back to back. Both wait
(``--wait`` s) for every replayed topic to have a subscriber first, and for reliable
delivery to be acknowledged at the end. Publishers are reliable, volatile, keep-last with a
depth of at least the topic's message count, so a fast replay drops nothing. Topics keep
their recorded names (remap with ``--ros-args -r /vessel_state:=/other``). A damaged file
is reported on stderr (exit status 1), without a traceback.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable
from typing import Any

from asv_recording.bag_reader import (
    BagReadError,
    RawEpisode,
    matching_topics,
    message_classes,
    read_raw,
)


def select_topics(episode: RawEpisode, topics: Iterable[str] | None) -> RawEpisode:
    """A copy with only ``topics`` (an absolute name exactly; a relative one by its last
    segments, in whichever worker's namespace it was recorded: ``vessel_state`` is
    ``/vessel_state`` or ``/worker_3/vessel_state``)."""
    if topics is None:
        return episode
    names = list(topics)
    matches = {name: matching_topics(episode.topics, name) for name in names}
    unknown = sorted(name for name, found in matches.items() if not found)
    if unknown:
        raise BagReadError(episode.path, f"no topic {unknown} (has {sorted(episode.topics)})")
    wanted = {t for found in matches.values() for t in found}
    return RawEpisode(
        path=episode.path,
        topics={t: n for t, n in episode.topics.items() if t in wanted},
        definitions=episode.definitions,
        messages=[m for m in episode.messages if m.topic in wanted],
        metadata=episode.metadata,
        complete=episode.complete,
        problem=episode.problem,
    )


class Replayer:
    """Publishers for the topics of ``episode`` on ``node``; ``play()`` republishes."""

    def __init__(self, node: Any, episode: RawEpisode, qos_depth: int = 1000) -> None:
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        self.node, self.episode = node, episode
        classes = message_classes(episode)
        counts = episode.counts()
        self.publishers = {}
        for topic, type_name in episode.topics.items():
            if counts[topic] == 0:
                continue
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST,
                depth=max(qos_depth, counts[topic]),
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.VOLATILE,
            )
            self.publishers[topic] = node.create_publisher(classes[type_name], topic, qos)

    def unmatched(self) -> list[str]:
        """Replayed topics without a subscriber yet."""
        return sorted(t for t, p in self.publishers.items() if p.get_subscription_count() == 0)

    def wait_for_subscribers(self, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while self.unmatched():
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.02)
        return True

    def play(
        self, rate: float | None = None, should_stop: Callable[[], bool] = lambda: False
    ) -> Counter[str]:
        """Publish every message; ``rate`` None = as fast as possible, else the recorded
        timing scaled (2.0 = twice as fast). Returns the counts published per topic."""
        if rate is not None and not rate > 0.0:
            raise ValueError(f"rate must be > 0, got {rate}")
        published: Counter[str] = Counter()
        messages = [m for m in self.episode.messages if m.topic in self.publishers]
        start, first = time.monotonic(), messages[0].log_time_ns if messages else 0
        for m in messages:
            if should_stop():
                break
            if rate is not None:
                delay = start + (m.log_time_ns - first) / 1e9 / rate - time.monotonic()
                while delay > 0 and not should_stop():
                    time.sleep(min(delay, 0.05))
                    delay = start + (m.log_time_ns - first) / 1e9 / rate - time.monotonic()
            self.publishers[m.topic].publish(m.data)
            published[m.topic] += 1
        return published

    def wait_for_acked(self, timeout: float) -> bool:
        from rclpy.duration import Duration

        per = Duration(seconds=timeout)
        return all(p.wait_for_all_acked(per) for p in self.publishers.values())


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m asv_bringup.replay", description="Republish a recorded MCAP file."
    )
    parser.add_argument("file", help="an episode_NNNN.mcap (or learning.mcap) file")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--rate", type=float, default=1.0, help="time scale (default 1.0)")
    mode.add_argument("--fast", action="store_true", help="as fast as possible")
    parser.add_argument("--topics", nargs="+", help="replay only these recorded topics")
    parser.add_argument(
        "--wait", type=float, default=5.0, help="seconds to wait for subscribers (default 5)"
    )
    parser.add_argument(
        "--allow-truncated",
        action="store_true",
        help="replay the complete chunks of a file that ends early (a killed recorder)",
    )
    args = parser.parse_args(argv)
    if not args.fast and not args.rate > 0.0:
        parser.error("--rate must be > 0")
    return args


def main(argv: list[str] | None = None) -> int:
    from asv_common.ros_env import ensure_ros_env

    ensure_ros_env()
    import rclpy
    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(remove_ros_args(["replay", *argv])[1:])
    try:
        episode = select_topics(
            read_raw(args.file, allow_truncated=args.allow_truncated), args.topics
        )
    except BagReadError as exc:
        print(f"replay: error: {exc}", file=sys.stderr)
        return 1
    if episode.problem:
        print(f"replay: warning: {episode.path}: {episode.problem}", file=sys.stderr)
    rclpy.init(args=["replay", *argv])
    node = None
    try:
        node = rclpy.create_node("asv_replay")
        replayer = Replayer(node, episode)
        if not replayer.wait_for_subscribers(args.wait):
            print(f"replay: warning: no subscriber on {replayer.unmatched()}", file=sys.stderr)
        begin = time.monotonic()
        counts = replayer.play(None if args.fast else args.rate, lambda: not rclpy.ok())
        elapsed = time.monotonic() - begin
        if not rclpy.ok():
            return 130
        detail = ", ".join(f"{t} {n}" for t, n in sorted(counts.items()))
        print(f"replayed {sum(counts.values())} messages in {elapsed:.2f} s ({detail})")
        if not replayer.wait_for_acked(min(args.wait, 10.0)):
            print("replay: warning: not every message was acknowledged", file=sys.stderr)
        return 0
    except BagReadError as exc:
        print(f"replay: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except Exception:
        if not rclpy.ok():  # interrupted (SIGINT shut the context down mid-publish)
            return 130
        raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


__all__ = ["Replayer", "main", "parse_args", "select_topics"]

if __name__ == "__main__":
    sys.exit(main())
