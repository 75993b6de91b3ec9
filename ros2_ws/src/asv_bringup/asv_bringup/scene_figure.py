"""A recorded episode's scene as a PNG, drawn from its standard topics only (what RViz or
Foxglove's 3-D panel shows of the same file, seen from above in the ENU ``map`` frame):

    python -m asv_bringup.scene_figure runs/<run>/episodes/episode_0003.mcap [-o scene.png]
        [--step K]

Markers are drawn by type (LINE_STRIP: a line through its points, CYLINDER: a disc, CUBE: a
rotated rectangle, ARROW:
an arrow between its two points) in their own colours, the paths as lines: the reference
path, the travelled path (its last message), and at step K (default: the last step with a
plan) the MPC's predicted horizon and the thruster forces. Nothing is read from the custom
topics: a file without the standard topics is refused (exit 2), since there is nothing to
draw.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
from matplotlib.axes import Axes
from matplotlib.patches import Circle, FancyArrow, Polygon

from asv_common import names
from asv_recording.bag_reader import BagReadError, messages_of, read_episode

VIEW = tuple(names.STANDARD_TOPICS)
DPI = 120


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 10**9 + int(header.stamp.nanosec)


def _rgba(marker: Any) -> tuple[float, float, float, float]:
    c = marker.color
    return (c.r, c.g, c.b, max(c.a, 0.2))


def draw_markers(ax: Axes, markers: Any, zorder: int = 2) -> int:
    """Draw a MarkerArray's markers after their last DELETEALL; returns how many."""
    shown = list(markers.markers)
    for i, m in enumerate(shown):
        if m.action == m.DELETEALL:
            shown = shown[i + 1 :] if i + 1 <= len(shown) else []
    count = 0
    for m in shown:
        if m.action != m.ADD:
            continue
        colour = _rgba(m)
        if m.type == m.LINE_STRIP:
            ax.plot([p.x for p in m.points], [p.y for p in m.points], color=colour, lw=1.2,
                    zorder=zorder)  # fmt: skip
        elif m.type == m.CUBE:
            q = m.pose.orientation
            yaw = 2.0 * math.atan2(q.z, q.w)
            c, s = math.cos(yaw), math.sin(yaw)
            hx, hy = m.scale.x / 2.0, m.scale.y / 2.0
            corners = [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)]
            xy = [(m.pose.position.x + c * a - s * b, m.pose.position.y + s * a + c * b)
                  for a, b in corners]  # fmt: skip
            ax.add_patch(Polygon(xy, closed=True, color=colour, zorder=zorder))
        elif m.type == m.CYLINDER:
            centre = (m.pose.position.x, m.pose.position.y)
            ax.add_patch(Circle(centre, m.scale.x / 2.0, color=colour, zorder=zorder))
        elif m.type == m.ARROW and len(m.points) == 2:
            a, b = m.points
            if (b.x - a.x) ** 2 + (b.y - a.y) ** 2 > 1e-12:
                ax.add_patch(
                    FancyArrow(a.x, a.y, b.x - a.x, b.y - a.y, width=m.scale.x / 2,
                               length_includes_head=True, color=colour, zorder=zorder + 1)
                )  # fmt: skip
        else:
            continue
        count += 1
    return count


def _xy(path: Any) -> tuple[list[float], list[float]]:
    return [p.pose.position.x for p in path.poses], [p.pose.position.y for p in path.poses]


def scene_figure(file: str | Path, out: str | Path, step: int | None = None) -> dict[str, int]:
    """Draw the scene of one episode file; returns what was drawn (counts per topic)."""
    topics = read_episode(file, matching=VIEW)
    view = {name: [m for _, m in messages_of(topics, name)] for name in VIEW}
    if not any(view.values()):
        raise ValueError(f"{file}: no standard topics in this file (recorded without them?)")
    fig, ax = plt.subplots(figsize=(7.5, 7.5))
    drawn: dict[str, int] = {}
    for name in (names.SCENARIO_MARKERS, names.MPC_MARKERS):
        if view[name]:
            drawn[name] = draw_markers(ax, view[name][-1])
    if view[names.REFERENCE_PATH]:
        x, y = _xy(view[names.REFERENCE_PATH][-1])
        ax.plot(x, y, "k--", lw=1.0, label="reference path", zorder=3)
        drawn[names.REFERENCE_PATH] = len(x)
    travelled = view[names.TRAVELLED_PATH]
    if travelled:
        x, y = _xy(travelled[-1])
        ax.plot(x, y, color="tab:blue", lw=1.8, label="travelled path", zorder=4)
        drawn[names.TRAVELLED_PATH] = len(x)
    elif view[names.ODOMETRY]:
        odom = view[names.ODOMETRY]
        ax.plot([o.pose.pose.position.x for o in odom], [o.pose.pose.position.y for o in odom],
                color="tab:blue", lw=1.8, label="travelled (odom)", zorder=4)  # fmt: skip
        drawn[names.ODOMETRY] = len(odom)
    horizons = [h for h in view[names.MPC_HORIZON] if h.poses]
    chosen = horizons[-1] if horizons else None
    if step is not None and horizons:
        # a plan's stamp is the stamp of the state it answers: step k is the k-th odometry
        stamps = [_stamp_ns(o.header) for o in view[names.ODOMETRY]]
        if not 0 <= step < len(stamps):
            raise ValueError(f"--step {step}: the file has odometry of steps 0..{len(stamps) - 1}")
        chosen = next((h for h in horizons if _stamp_ns(h.header) == stamps[step]), None)
        if chosen is None:
            raise ValueError(f"--step {step}: no plan recorded for that step")
    if chosen is not None:
        x, y = _xy(chosen)
        ax.plot(x, y, "o-", color="tab:green", ms=2.5, lw=1.2, label="MPC horizon", zorder=5)
        drawn[names.MPC_HORIZON] = len(x)
        at = _stamp_ns(chosen.header)
        forces = [m for m in view[names.THRUSTER_MARKERS] if _stamp_ns(m.markers[0].header) == at]
        if forces:
            drawn[names.THRUSTER_MARKERS] = draw_markers(ax, forces[-1], zorder=6)
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)  [map frame, ENU]")
    ax.set_ylabel("north (m)")
    ax.set_title(f"{Path(file).name}: the standard topics, as a 3-D viewer shows them from above")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=DPI)
    plt.close(fig)
    return drawn


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("file", help="an episode file (episode_NNNN.mcap)")
    parser.add_argument("-o", "--out", default=None, help="PNG (default: <file>.scene.png)")
    parser.add_argument("--step", type=int, default=None, help="the step of horizon and forces")
    args = parser.parse_args(argv)
    out = args.out or str(Path(args.file).with_suffix(".scene.png"))
    try:
        drawn = scene_figure(args.file, out, args.step)
    except (BagReadError, ValueError, OSError) as exc:
        print(f"scene_figure: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out}: " + ", ".join(f"{t} {n}" for t, n in drawn.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
