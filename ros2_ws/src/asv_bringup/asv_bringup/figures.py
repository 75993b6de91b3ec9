"""The run's PNG figures (matplotlib, Agg backend), after the paper's Figs. 2-7.

Plain arrays in, files out; ``asv_bringup.report`` extracts the arrays from a run folder.
Map axes: east (y) to the right, north (x) up, metres, equal scale — the NED frame seen from
above.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

DPI = 120
FILES = {
    "paths": "fig2_paths.png",
    "theta": "fig3_theta.png",
    "learning": "fig4_learning.png",
    "pose_error": "fig5_pose_error.png",
    "velocities": "fig6_velocities.png",
    "thrusters": "fig7_thrusters.png",
}


@dataclass(frozen=True)
class MapGeometry:
    """What the map shows (NED x, y in metres)."""

    path: np.ndarray  # (n, 2) reference path points
    obstacle_centers: np.ndarray  # (N_o, 2)
    obstacle_radii: np.ndarray  # (N_o,)
    vessel_radius: float  # r0
    safe_region_a: np.ndarray  # (rows, 2): S = {p | A p <= b}
    safe_region_b: np.ndarray
    start: np.ndarray  # eta_0 (3,)
    dock: np.ndarray  # eta_d (3,)


@dataclass(frozen=True)
class PathTrace:
    xy: np.ndarray  # (K+1, 2) NED positions
    update: int  # 0-based index of the policy (theta after `update` updates)
    evaluation: bool = False  # exploration-free episode


@dataclass(frozen=True)
class FinalEpisode:
    """Time series of one episode; forces/angles are those applied in each transition."""

    t: np.ndarray  # (K+1,) s
    pose_error: np.ndarray  # (K+1, 3): eta - eta_d, heading wrapped
    nu: np.ndarray  # (K+1, 3)
    t_input: np.ndarray  # (K,) s, start of each transition
    force: np.ndarray  # (K, n_thrusters) N
    azimuth: np.ndarray  # (K, n_thrusters) rad
    f_min: np.ndarray
    f_max: np.ndarray
    alpha_min: np.ndarray
    alpha_max: np.ndarray
    thruster_names: tuple[str, ...]
    fixed_angle: tuple[bool, ...]  # the thruster's angle cannot move (tunnel)
    title: str
    t_switch: float | None = None  # first state in docking mode


def halfplane_polygon(a: np.ndarray, b: np.ndarray, box: float = 1e3) -> np.ndarray:
    """Vertices of {p | A p <= b} clipped to a square of half-width ``box`` (Sutherland-
    Hodgman); an (0, 2) array when empty."""
    poly = [np.array(v, dtype=float) for v in ((-box, -box), (box, -box), (box, box), (-box, box))]
    for row, limit in zip(np.asarray(a, float), np.asarray(b, float), strict=True):
        out: list[np.ndarray] = []
        for i, p in enumerate(poly):
            q = poly[(i + 1) % len(poly)]
            fp, fq = row @ p - limit, row @ q - limit
            if fp <= 0:
                out.append(p)
            if fp * fq < 0:
                out.append(p + (q - p) * fp / (fp - fq))
        poly = out
        if not poly:
            return np.zeros((0, 2))
    return np.array(poly)


def _save(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return path


def _en(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(east, north) for plotting NED (x north, y east)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    return xy[:, 1], xy[:, 0]


def plot_paths(
    geometry: MapGeometry, traces: Sequence[PathTrace], updates: int, path: Path
) -> Path:
    """Fig. 2: every episode's path over the map, coloured by the policy's update index."""
    fig, ax = plt.subplots(figsize=(7.5, 7.5))
    region = halfplane_polygon(geometry.safe_region_a, geometry.safe_region_b)
    if len(region):
        e, n = _en(region)
        ax.fill(e, n, color="tab:green", alpha=0.12, label="safe docking region S")
    e, n = _en(geometry.path)
    ax.plot(e, n, "k--", lw=1.2, label="reference path")
    for k, (c, r) in enumerate(
        zip(geometry.obstacle_centers, geometry.obstacle_radii, strict=True)
    ):
        ax.add_patch(plt.Circle((c[1], c[0]), r, color="0.35", alpha=0.8, lw=0))
        ax.add_patch(
            plt.Circle(
                (c[1], c[0]),
                r + geometry.vessel_radius,
                fill=False,
                ls=":",
                color="tab:red",
                lw=1.2,
                label="safety circle r_n + r0" if k == 0 else None,
            )
        )
    cmap = plt.get_cmap("viridis")
    shown: set[int] = set()
    for trace in traces:
        e, n = _en(trace.xy)
        if trace.evaluation:
            ax.plot(e, n, color="tab:red", lw=2.2, label="final policy (no exploration)", zorder=4)
            continue
        color = cmap(trace.update / max(updates, 1))
        label = (
            f"episodes with theta after {trace.update} update(s)"
            if trace.update not in shown
            else None
        )
        shown.add(trace.update)
        ax.plot(e, n, color=color, lw=1.0, alpha=0.8, label=label)
    for pose, name, marker in (
        (geometry.start, "A (start)", "o"),
        (geometry.dock, "B (dock)", "s"),
    ):
        ax.plot(pose[1], pose[0], marker, color="k", ms=7, zorder=5)
        ax.annotate(name, (pose[1], pose[0]), xytext=(6, -12), textcoords="offset points")
        ax.arrow(
            pose[1], pose[0], 1.5 * math.sin(pose[2]), 1.5 * math.cos(pose[2]),
            width=0.08, color="k", zorder=5,
        )  # fmt: skip
    pts = np.vstack([geometry.path, *(t.xy for t in traces)] if traces else [geometry.path])
    e, n = _en(pts)
    pad = 3.0
    ax.set_xlim(e.min() - pad, e.max() + pad)
    ax.set_ylim(n.min() - pad, n.max() + pad)
    ax.set_aspect("equal")
    _dock_inset(ax, geometry)
    ax.set_xlabel("east y (m)")
    ax.set_ylabel("north x (m)")
    ax.set_title("Paths of every update (colour: policy after that many updates)")
    ax.grid(alpha=0.3)
    # outside the map, right of it: with one entry per update it would cover obstacles
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=8)
    return _save(fig, path)


def _dock_inset(ax: plt.Axes, geometry: MapGeometry, half_width: float = 3.0) -> None:
    """A zoom on the dock B (lower right): the docking manoeuvres differ by centimetres."""
    inset = ax.inset_axes((0.62, 0.03, 0.36, 0.36))
    for line in ax.get_lines():
        inset.plot(*line.get_data(), color=line.get_color(), lw=line.get_linewidth(),
                   ls=line.get_linestyle(), marker=line.get_marker(), ms=4)  # fmt: skip
    region = halfplane_polygon(geometry.safe_region_a, geometry.safe_region_b)
    if len(region):
        inset.fill(*_en(region), color="tab:green", alpha=0.12)
    east, north = geometry.dock[1], geometry.dock[0]
    inset.set_xlim(east - half_width, east + half_width)
    inset.set_ylim(north - half_width, north + half_width)
    inset.set_aspect("equal")
    inset.tick_params(labelsize=7)
    inset.set_title("around B", fontsize=8)
    inset.grid(alpha=0.3)
    ax.indicate_inset_zoom(inset, edgecolor="0.4")


def plot_theta(
    theta: np.ndarray, labels: Sequence[str], blocks: dict[str, slice], path: Path
) -> Path:
    """Fig. 3: theta over the updates (row u = theta after u updates), one panel per block."""
    theta = np.atleast_2d(np.asarray(theta, dtype=float))
    x = np.arange(theta.shape[0])
    cols = 4
    rows = math.ceil(len(blocks) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 2.7 * rows), squeeze=False)
    for ax, (name, sl) in zip(axes.flat, blocks.items(), strict=False):
        for i in range(sl.start, sl.stop):
            ax.plot(x, theta[:, i], marker="o", ms=3, label=labels[i])
        ax.set_title(name)
        ax.set_xlabel("update")
        ax.grid(alpha=0.3)
        if sl.stop - sl.start > 1:
            ax.legend(fontsize=7)
        ax.ticklabel_format(axis="y", useOffset=False, style="sci", scilimits=(-3, 4))
    for ax in list(axes.flat)[len(blocks) :]:
        ax.axis("off")
    fig.suptitle("MPC parameters θ over the updates (θ after u updates)")
    fig.tight_layout()
    return _save(fig, path)


def plot_learning(
    updates: np.ndarray,
    j: np.ndarray,
    grad_norm: np.ndarray,
    path: Path,
    final_j: float | None,
    episode_costs: Sequence[Sequence[float]] = (),
    evaluation: Sequence[float] | None = None,
    clearance: Sequence[float] | None = None,
) -> Path:
    """Fig. 4: J -- the exploration-free evaluation of theta after u updates (u = 0: theta_0)
    beside the batch's noisy mean and each batch episode's --, the gradient norm, and the
    evaluation's min obstacle clearance per update (with r_n + r0 and the RL safe distance)."""
    rows = 3 if clearance is not None else 2
    fig, axes = plt.subplots(rows, 1, figsize=(7, 2.75 * rows), sharex=True)
    ax1, ax2 = axes[0], axes[1]
    for k, (u, costs) in enumerate(zip(updates, episode_costs, strict=False)):
        ax1.plot([u] * len(costs), costs, ".", color="0.5", label="episodes" if k == 0 else None)
    ax1.plot(updates, j, "o-", alpha=0.6, label="Ĵ (batch mean, perturbed θ)")
    if evaluation is not None and np.isfinite(np.asarray(evaluation, dtype=float)).any():
        ax1.plot(
            np.arange(len(evaluation)),
            np.asarray(evaluation, dtype=float),
            "D-",
            color="tab:green",
            label="J of θ after u updates (evaluation seeds)",
        )
    if final_j is not None and len(updates):
        ax1.plot(
            [updates[-1] + 1], [final_j], "r*", ms=11, label="final policy (evaluation episode)"
        )
    ax1.set_ylabel("J")
    ax1.grid(alpha=0.3)
    ax1.legend(fontsize=8)
    ax2.semilogy(updates, np.maximum(grad_norm, 1e-300), "s-", color="tab:orange")
    ax2.set_ylabel("‖dJ/dz‖ (normalised θ)")
    ax2.grid(alpha=0.3, which="both")
    if clearance is not None:
        ax3 = axes[2]
        c = np.asarray(clearance, dtype=float)
        ax3.plot(np.arange(len(c)), c, "D-", color="tab:green", label="evaluation (min over seeds)")
        ax3.axhline(1.0, color="tab:red", lw=1, label="r_n + r0 (collision)")
        ax3.axhline(math.sqrt(2.0), color="0.4", lw=1, ls="--", label="RL safe distance")
        ax3.set_ylabel("clearance / (r_n + r0)")
        ax3.grid(alpha=0.3)
        ax3.legend(fontsize=7)
    axes[-1].set_xlabel("update u (its batch ran θ after u - 1 updates)")
    axes[-1].xaxis.get_major_locator().set_params(integer=True)
    fig.suptitle("Closed-loop cost and gradient-estimate norm per update")
    fig.tight_layout()
    return _save(fig, path)


def _mark_switch(axes: Sequence[plt.Axes], ep: FinalEpisode) -> None:
    if ep.t_switch is None:
        return
    for k, ax in enumerate(axes):
        ax.axvline(
            ep.t_switch, color="0.4", ls=":", lw=1.0, label="docking mode" if k == 0 else None
        )
    axes[0].legend(fontsize=7, loc="best")


def _three_panels(
    ep: FinalEpisode, series: np.ndarray, names: tuple[str, str, str], title: str, path: Path
) -> Path:
    """Three stacked panels of ``series[:, i]`` over time, the switch marked (Figs. 5 and 6)."""
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 6.5), sharex=True)
    for i, name in enumerate(names):
        ax = axes[i]
        ax.plot(ep.t, series[:, i])
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    _mark_switch(axes, ep)
    fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)


def plot_final_episode(ep: FinalEpisode, folder: Path) -> list[Path]:
    """Figs. 5-7: pose error, velocities, thruster forces and angles with their bounds."""
    out = [
        _three_panels(
            ep,
            ep.pose_error,
            ("x - x_d (m)", "y - y_d (m)", "psi - psi_d (rad)"),
            f"Pose error eta - eta_d: {ep.title}",
            folder / FILES["pose_error"],
        ),
        _three_panels(
            ep,
            ep.nu,
            ("u (m/s)", "v (m/s)", "r (rad/s)"),
            f"Velocities nu: {ep.title}",
            folder / FILES["velocities"],
        ),
    ]

    n = ep.force.shape[1] if ep.force.ndim == 2 else 0
    fig, axes = plt.subplots(n, 2, figsize=(11, 2.3 * max(n, 1)), sharex=True, squeeze=False)
    for i in range(n):
        name = ep.thruster_names[i] if i < len(ep.thruster_names) else f"thruster {i + 1}"
        rows = (
            (axes[i, 0], ep.force[:, i], ep.f_min[i], ep.f_max[i], f"f{i + 1} (N)"),
            (axes[i, 1], ep.azimuth[:, i], ep.alpha_min[i], ep.alpha_max[i], f"alpha{i + 1} (rad)"),
        )
        for col, (ax, values, lo, hi, label) in enumerate(rows):
            if col == 1 and i < len(ep.fixed_angle) and ep.fixed_angle[i]:
                ax.text(0.5, 0.5, f"fixed at {lo:.4f} rad", ha="center", va="center",
                        transform=ax.transAxes)  # fmt: skip
                ax.set_yticks([])
                ax.set_title(f"{name}", fontsize=9)
                continue
            ax.step(ep.t_input, values, where="post", lw=1.0)
            for bound in (lo, hi):
                ax.axhline(bound, color="tab:red", ls="--", lw=0.8)
            span = max(hi - lo, 1e-3)
            ax.set_ylim(lo - 0.08 * span, hi + 0.08 * span)
            ax.set_ylabel(label)
            ax.set_title(f"{name}", fontsize=9)
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    _mark_switch(list(axes[:, 0]), ep)
    fig.suptitle(f"Thruster forces and angles (bounds dashed): {ep.title}")
    fig.tight_layout()
    out.append(_save(fig, folder / FILES["thrusters"]))
    return out


__all__ = [
    "FILES",
    "FinalEpisode",
    "MapGeometry",
    "PathTrace",
    "halfplane_polygon",
    "plot_final_episode",
    "plot_learning",
    "plot_paths",
    "plot_theta",
]
