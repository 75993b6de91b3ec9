"""The Foxglove layout of the mission (``layouts/asv_mission.json``), and its copy for W workers.

The shipped layout names the single stack's topics (``/odom``, ``/thruster_command``, ...; a
W = 1 run, or a recorded episode of one). With W > 1 the worker topics live in
``/worker_i/``: ``for_workers`` turns every worker topic of the layout's 3D panels into one
entry per worker and every plot series of one into one series per worker (labelled with the
worker); the learner's topics stay as they are. ``./asv mission --live`` writes that copy into
the run folder (``foxglove_layout.json``). ROS-free.

    python -m asv_live.layout --workers 2 -o layout.json   # the layout of a 2-worker run
"""

from __future__ import annotations

import argparse
import copy
import json
import re
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from asv_common.workers import ROOT, join_name, mission_namespaces, worker_label
from asv_live.bridge_config import DEFAULT_WORKER_TOPICS

LAYOUT_FILE = Path(__file__).resolve().parent / "layouts" / "asv_mission.json"
LAYOUT_NAME = "foxglove_layout.json"  # the run folder's copy
_PATH_TOPIC = re.compile(r"(/[A-Za-z0-9_/]+)(.*)\Z", re.DOTALL)


def load_layout(path: str | Path = LAYOUT_FILE) -> dict[str, Any]:
    """A layout file's JSON."""
    return json.loads(Path(path).read_text(encoding="utf-8"))


def split_path(value: str) -> tuple[str, str]:
    """A plot's message path -> (topic, the rest): ``/thruster_command.force[0]`` ->
    (``/thruster_command``, ``.force[0]``)."""
    match = _PATH_TOPIC.match(value)
    if match is None:
        raise ValueError(f"{value!r} is no message path (/topic.field)")
    return match.group(1), match.group(2)


def panels(layout: dict[str, Any], kind: str) -> dict[str, dict[str, Any]]:
    """The configs of the layout's panels of ``kind`` (``3D``, ``Plot``) by panel id."""
    return {
        pid: config
        for pid, config in layout.get("configById", {}).items()
        if pid.split("!", 1)[0] == kind
    }


def layout_topics(layout: dict[str, Any]) -> list[str]:
    """Every topic the layout shows (3D panel topics, plot series), in order, once each."""
    found: list[str] = []
    for config in panels(layout, "3D").values():
        found += list(config.get("topics", {}))
    for config in panels(layout, "Plot").values():
        found += [split_path(p["value"])[0] for p in config.get("paths", [])]
    return list(dict.fromkeys(found))


def for_workers(
    layout: dict[str, Any],
    namespaces: Sequence[str],
    worker_topics: Iterable[str] = DEFAULT_WORKER_TOPICS,
) -> dict[str, Any]:
    """``layout`` for the workers in ``namespaces`` (see the module docstring); the layout
    itself for the single stack (``("/",)``)."""
    out = copy.deepcopy(layout)
    if tuple(namespaces) == (ROOT,):
        return out
    per_worker = {t.strip("/") for t in worker_topics}

    def of_worker(topic: str) -> bool:
        return topic.strip("/") in per_worker

    for config in panels(out, "3D").values():
        topics: dict[str, Any] = {}
        for topic, settings in config.get("topics", {}).items():
            if not of_worker(topic):
                topics[topic] = settings
                continue
            for ns in namespaces:
                topics[join_name(ns, topic.strip("/"))] = copy.deepcopy(settings)
        config["topics"] = topics
    for config in panels(out, "Plot").values():
        series: list[dict[str, Any]] = []
        for path in config.get("paths", []):
            topic, rest = split_path(path["value"])
            if not of_worker(topic):
                series.append(path)
                continue
            for ns in namespaces:
                entry = copy.deepcopy(path)
                entry["value"] = join_name(ns, topic.strip("/")) + rest
                label = path.get("label") or path["value"]
                entry["label"] = f"{label} ({worker_label(ns)})"
                series.append(entry)
        config["paths"] = series
    return out


def write_layout(path: Path, namespaces: Sequence[str], worker_topics: Iterable[str]) -> Path:
    """The shipped layout for ``namespaces``, written to ``path``."""
    layout = for_workers(load_layout(), namespaces, worker_topics)
    path.write_text(json.dumps(layout, indent=2) + "\n", encoding="utf-8")
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m asv_live.layout",
        description="Print (or write) the Foxglove layout of a run with W workers.",
    )
    parser.add_argument(
        "--workers", type=int, default=1, help="W (1: the single stack's topics, as shipped)"
    )
    parser.add_argument("-o", "--output", type=Path, help="file to write (default: stdout)")
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error("--workers must be >= 1")
    namespaces = mission_namespaces(args.workers)
    if args.output is not None:
        write_layout(args.output, namespaces, DEFAULT_WORKER_TOPICS)
    else:
        json.dump(for_workers(load_layout(), namespaces), sys.stdout, indent=2)
        sys.stdout.write("\n")
    return 0


__all__ = [
    "LAYOUT_FILE",
    "LAYOUT_NAME",
    "for_workers",
    "layout_topics",
    "load_layout",
    "panels",
    "split_path",
    "write_layout",
]

if __name__ == "__main__":
    sys.exit(main())
