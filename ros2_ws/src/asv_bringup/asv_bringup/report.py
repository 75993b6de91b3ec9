"""A run folder's report: ``summary.json``, the figures and a one-screen text summary.

    python -m asv_bringup.report RUN_DIR [--no-figures]

Exit status: 0 the folder is consistent; 1 it has problems (a damaged or unreadable episode,
recorded J differing from the learner's, the simulator's scenario or vessel file that cannot
be loaded -- a failed bring-up's reason --, ...: listed, summary.json still written); 2 it is
no run folder (nothing is written).

Sources (see ``asv_bringup.run_folder``): the episode MCAPs (read with
``bag_reader.read_episode``), the LearningUpdate messages in ``learning.mcap`` (the learning
history; the learner's checkpoint is cross-checked against it), ``recording.json`` (the
recorder's counts), ``config.yaml`` (scenario and vessel files, m, updates) and ``run.json``
(status, wall time, software versions). Everything is recomputed from the files, so the
report of an interrupted or failed run shows what was recorded up to then.

Parts: ``report_episodes`` (the inputs, each episode as arrays and its metrics),
``report_learning`` (the LearningUpdate history, its cross-checks, the curve); this module
builds the summary, writes it and the figures, and formats the text.

Episodes are named by (worker, episode id): the worker is the namespace of the recorded
topics (``/`` for the single stack, ``/worker_3`` for ``/worker_3/vessel_state``), matched
against the worker the learner's records name. An episode belongs to policy ``u`` (theta
after ``u`` updates) when it started after ``u`` LearningUpdate messages had been recorded
(recorder receive times). Its J is the sum of the
stage costs of its states (gamma = 1, truncation cost included), which must equal the
learner's ``episode_costs`` for the batch of update ``u + 1``.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import platform
import subprocess
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from asv_bringup.report_episodes import (
    Episode,
    RunInputs,
    episode_metrics,
    load_inputs,
    read_episode_file,
)
from asv_bringup.report_learning import (
    checkpoint_info,
    final_episode,
    learning_curve,
    learning_updates,
    read_checkpoint,
    read_updates,
)
from asv_bringup.report_summary import RunInfo, RunSummary, Totals
from asv_bringup.run_folder import NotARunFolder, RunFolder, write_json

FOLDER_FILES = ("config.yaml", "run.json", "checkpoint.json")  # listed when they exist
PACKAGES = (
    "ros-jazzy-rclpy",
    "casadi",
    "numpy",
    "scipy",
    "matplotlib",
    "mcap",
    "rosbags",
    "tqdm",
    "foxglove-sdk",  # the live view's bridge
)


# --- software --------------------------------------------------------------------------------
def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(
            ["git", *args],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


def software_versions() -> dict[str, Any]:
    """Python, the key packages and the git commit of the code (with a dirty flag)."""
    versions: dict[str, Any] = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = None
    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no")
    versions["git_commit"] = commit
    versions["git_dirty"] = None if status is None else bool(status)
    return versions


# --- the summary -----------------------------------------------------------------------------
@dataclass
class Report:
    summary: RunSummary
    episodes: list[Episode]
    inputs: RunInputs


def build_report(run_dir: str | Path) -> Report:
    """The report of a run folder (raises NotARunFolder for any other folder)."""
    folder = RunFolder(Path(run_dir).resolve())
    folder.check()
    inputs = load_inputs(folder)
    problems: list[str] = []
    episodes = []
    unreadable = []
    episode_files = folder.episode_files()
    if not inputs.loaded:  # nothing to measure the episodes against: counted, not read
        problems.append(str(inputs.problem))
        if episode_files:
            problems.append(
                f"{len(episode_files)} episode file(s) not measured: no scenario and vessel"
            )
    for path in episode_files if inputs.loaded else []:
        name = str(path.relative_to(folder.episodes))
        try:
            episodes.append(read_episode_file(path, folder.episodes))
        except Exception as exc:  # an unreadable file is reported, the others still count
            problems.append(f"{name}: {exc}")
            unreadable.append(name)
    episodes.sort(key=lambda e: (e.start_ns, e.file))  # recording order (ids can repeat)
    update_msgs, learning_counts, learning_problems = read_updates(folder)
    problems += learning_problems
    update_times = sorted(t for t, _ in update_msgs)
    metrics = []
    for ep in episodes:
        m = episode_metrics(ep, inputs)
        m["policy_index"] = int(np.searchsorted(update_times, ep.start_ns))
        metrics.append(m)
        if ep.problem:
            problems.append(f"{ep.file}: {ep.problem}")
    checkpoint = read_checkpoint(folder)
    updates = learning_updates(update_msgs, checkpoint, metrics)
    for u in updates:  # the learner's own batch membership wins over the receive times
        for m in metrics:
            if m["file"] in u["episode_files"]:
                m["policy_index"] = u["update"] - 1
            elif m["file"] in u["evaluation_files"]:  # theta after the update, evaluated
                m["policy_index"] = u["update"]
    final = final_episode(metrics, checkpoint, len(updates))
    status = folder.read_status()
    recording = _read_json(folder.recording)
    summary = RunSummary(
        run=RunInfo.of(str(folder.path), status),
        config=_config_summary(inputs),
        updates=updates,
        learning_curve=learning_curve(checkpoint, updates),
        episodes=metrics,
        final_episode=final,
        totals=Totals.of(metrics, updates, learning_counts),
        workers=worker_summary(metrics, checkpoint, status),
        recording=_recording_summary(recording),
        files={
            **{name: (folder.path / name).is_file() for name in FOLDER_FILES},
            "episode_files": len(episode_files),
            "episode_files_damaged": sorted(
                {e.file for e in episodes if not e.complete} | set(unreadable)
            ),
            "episode_files_unreadable": unreadable,
            "learning_files": len(folder.learning_files()),
        },
        checkpoint=checkpoint_info(checkpoint, updates),
        software=status.get("software") or {**software_versions(), "at": "report time"},
        problems=problems,
    )
    return Report(summary, episodes, inputs)


def worker_summary(
    metrics: list[dict[str, Any]], checkpoint: dict[str, Any] | None, status: dict[str, Any]
) -> dict[str, Any]:
    """Per worker (namespace) from the recording: episodes, steps, recorded wall time and its
    mean per step (first to last state of each episode); the workers the learner lost."""
    per: dict[str, dict[str, Any]] = {}
    for m in metrics:
        w = per.setdefault(m["worker"], {"episodes": 0, "steps": 0, "wall_s": 0.0})
        w["episodes"] += 1
        w["steps"] += m["steps"]
        w["wall_s"] += m["wall_s"]
    for w in per.values():
        w["s_per_step"] = w["wall_s"] / w["steps"] if w["steps"] else None
    meta = (checkpoint or {}).get("metadata") or {}
    return {
        "count": len(per),
        "per_worker": dict(sorted(per.items())),
        "lost": meta.get("workers_lost") or [],
        "runner_lost": status.get("workers_lost") or [],
    }


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _config_summary(inputs: RunInputs) -> dict[str, Any]:
    learner = inputs.params.get("asv_learner", {})
    keys = (
        "estimator",
        "perturbation_pairs",
        "difference_pairs",
        "episodes_per_update",
        "evaluation_episodes",
        "updates",
        "step_rule",
        "learning_rate",
        "trust_region",
        "safe_updates",
        "final_evaluation",
        "seed",
    )
    cfg = inputs.scenario.config if inputs.loaded else None
    return {
        **{k: learner.get(k) for k in keys},
        "scenario": cfg.name if cfg is not None else None,
        "step_cap": cfg.step_cap if cfg is not None else None,
        "vessel": inputs.vessel.name if inputs.loaded else None,
        "scenario_file": inputs.params.get("asv_simulator", {}).get("scenario_file"),
    }


def _recording_summary(recording: dict[str, Any] | None) -> dict[str, Any] | None:
    if recording is None:
        return None
    episodes = recording.get("episodes") or {}

    def total(key: str) -> int:
        return sum(sum((e.get(key) or {}).values()) for e in episodes.values())

    return {
        "episode_files": len(episodes),
        "closed": recording.get("closed"),
        "step_gaps": total("step_gaps"),
        "step_repeats": total("step_repeats"),
        "late_written_apart": sum((recording.get("late_written_apart") or {}).values()),
        "lost_in_middleware": sum((recording.get("lost_in_middleware") or {}).values()),
        "errors": recording.get("errors") or {},
        "received": recording.get("received") or {},
    }


# --- figures ---------------------------------------------------------------------------------
def write_figures(report: Report, folder: Path) -> list[Path]:
    from asv_bringup import figures
    from asv_mpc_controller.theta import THETA

    s, scenario, vessel = report.summary, report.inputs.scenario, report.inputs.vessel
    geometry = figures.MapGeometry(
        path=scenario.path.points,
        obstacle_centers=scenario.obstacle_centers,
        obstacle_radii=scenario.obstacle_radii,
        vessel_radius=scenario.vessel_radius,
        safe_region_a=scenario.safe_region_a,
        safe_region_b=scenario.safe_region_b,
        start=np.array(scenario.config.start_pose),
        dock=scenario.dock_pose,
    )
    final = s.final_episode
    by_file = {m["file"]: m for m in s.episodes}
    traces = [
        figures.PathTrace(
            ep.eta[:, :2],
            by_file[ep.file]["policy_index"],
            final is not None and ep.file == final["file"] and final["evaluation"],
        )
        for ep in report.episodes
        if ep.eta.size
    ]
    out = [figures.plot_paths(geometry, traces, len(s.updates), folder / figures.FILES["paths"])]
    if s.updates:
        theta = [s.updates[0]["theta_before"]] + [u["theta_after"] for u in s.updates]
        out.append(
            figures.plot_theta(
                np.array(theta), THETA.labels(), THETA.slices(), folder / figures.FILES["theta"]
            )
        )
        out.append(
            figures.plot_learning(
                np.array([u["update"] for u in s.updates]),
                np.array([u["j_estimate"] for u in s.updates], dtype=float),
                np.array([u["gradient_normalized_norm"] for u in s.updates], dtype=float),
                folder / figures.FILES["learning"],
                final["J"] if final is not None and final["evaluation"] else None,
                [u["episode_costs"] for u in s.updates],
                evaluation=s.learning_curve.get("J"),
                clearance=s.learning_curve.get("min_clearance"),
            )
        )
    if final is not None:
        ep = next(e for e in report.episodes if e.file == final["file"])
        dt = scenario.config.dt
        kind = "final policy, no exploration" if final["evaluation"] else "last recorded episode"
        errors = np.array([scenario.pose_error(eta) for eta in ep.eta])
        out += figures.plot_final_episode(
            figures.FinalEpisode(
                t=ep.steps * dt,
                pose_error=errors,
                nu=ep.nu,
                t_input=(ep.steps[1:] - 1) * dt,
                force=ep.applied_force[1:, : vessel.n_thrusters],
                azimuth=ep.applied_azimuth[1:, : vessel.n_thrusters],
                f_min=vessel.f_min,
                f_max=vessel.f_max,
                alpha_min=vessel.alpha_min,
                alpha_max=vessel.alpha_max,
                thruster_names=tuple(t.name for t in vessel.thrusters),
                fixed_angle=tuple(t.kind == "tunnel" for t in vessel.thrusters),
                title=f"episode {ep.episode} ({kind}), K = {final['steps']}",
                t_switch=float(ep.steps[ep.mode == 1][0] * dt) if (ep.mode == 1).any() else None,
            ),
            folder,
        )
    return out


def write_report(run_dir: str | Path, *, figures: bool = True) -> RunSummary:
    """Build and write ``summary.json`` (and the figures); returns the summary."""
    folder = RunFolder(Path(run_dir).resolve())
    report = build_report(folder.path)
    if figures and report.inputs.loaded:  # the map needs the scenario
        try:
            paths = write_figures(report, folder.figures)
            report.summary.figures = [str(p.relative_to(folder.path)) for p in paths]
        except Exception as exc:  # a figure problem must not lose the summary
            report.summary.problems.append(f"figures: {type(exc).__name__}: {exc}")
            report.summary.figures = []
    write_json(folder.summary, report.summary.to_dict())
    return report.summary


# --- text ------------------------------------------------------------------------------------
def _g(value: Any, spec: str = ".4g") -> str:
    return format(value, spec) if isinstance(value, int | float) else str(value)


def format_summary(s: RunSummary) -> str:
    """The one-screen summary printed after a run."""
    run, totals = s.run, s.totals
    status = run.status or "status unknown (no run.json)"
    wall = run.wall_time_s
    lines = [
        f"run {status}: {run.reason or ''}".rstrip(": "),
        f"  {totals.episodes} episodes, {totals.updates} updates"
        + (f", wall time {_g(wall, '.1f')} s" if isinstance(wall, int | float) else ""),
    ]
    curve = s.learning_curve
    if curve.get("initial_J") is not None:
        lines.append(
            f"  evaluation of theta_0 on the evaluation seeds: J = {_g(curve['initial_J'], '.5g')}"
        )
    if s.updates:
        lines.append(
            "  update   J_batch  J_evaluation  clearance  outside S  |dtheta|  step  docked"
        )
        for u in s.updates:
            lines.append(
                f"  {u['update']:>6}  {_g(u['j_estimate'], '8.5g')}  "
                f"{_g(u['evaluation_j'], '12.5g')}  {_g(u['evaluation_min_clearance'], '9.3f')}"
                f"  {u['evaluation_docking_steps_outside_S']:>9}  "
                f"{_g(u['theta_change_norm'], '8.3g')}  "
                f"x{_g(u['step_scale'], 'g'):<4} {sum(u['success'])}/{len(u['success'])}"
            )
            if u["safety"] not in ("passed", "off", ""):
                lines.append(f"          safety: {u['safety'][:150]}")
    final = s.final_episode
    if final is not None:
        kind = "final policy" if final["evaluation"] else "last episode (with exploration)"
        lines.append(
            f"  {kind}: episode {final['episode']}, K = {final['steps']}, "
            f"docked {final['terminated']}, J = {_g(final['J'], '.5g')}"
        )
        lines.append(
            f"    min clearance {_g(final['min_clearance_ratio'], '.3f')} x (r_n + r0), "
            f"docking steps outside S {final['docking_steps_outside_S']}, "
            f"solver failures {final['solver_failures']}, "
            f"terminal speed {_g(final['terminal_speed'], '.3f')} m/s"
        )
    lines.append(
        f"  all episodes: docked {totals.docked}, truncated {totals.truncated}, "
        f"collisions {totals.collisions}, solver failures {totals.solver_failures}, "
        f"invalid sensitivities {totals.sensitivity_invalid}"
    )
    lines.append(
        f"    missing/duplicated states {totals.state_steps_missing}/"
        f"{totals.state_steps_duplicated}, recorded J = learner's J: {totals.J_consistent}"
    )
    excluded: Counter[str] = Counter()
    for u in s.updates:
        excluded.update(u.get("transitions_excluded_by_reason") or {})
    learner = (s.checkpoint or {}).get("learner_message_counts") or {}
    rec = s.recording or {}
    lines.append(
        f"  transitions used {totals.transitions_used}, excluded "
        f"{totals.transitions_excluded} {dict(excluded) or ''}"
    )
    lines.append(
        f"    learner: gaps {learner.get('gaps', '-')}, duplicates "
        f"{learner.get('duplicates', '-')}; recorder: step gaps {rec.get('step_gaps', '-')}, "
        f"repeats {rec.get('step_repeats', '-')}, lost {rec.get('lost_in_middleware', '-')}, "
        f"late {rec.get('late_written_apart', '-')}"
    )
    workers = s.workers
    per = workers.get("per_worker") or {}
    if len(per) > 1:
        lines.append(
            f"  {len(per)} workers: "
            + ", ".join(
                f"{ns} {w['episodes']} episodes {_g(w['s_per_step'] * 1e3, '.1f')} ms/step"
                for ns, w in per.items()
                if w["s_per_step"] is not None
            )
        )
    for lost in workers.get("lost") or []:
        lines.append(
            f"  worker {lost.get('worker')} lost in update {lost.get('update')}: "
            f"{lost.get('reason')} ({lost.get('spec')} ran again on another worker)"
        )
    for lost in workers.get("runner_lost") or []:
        lines.append(f"  runner: {lost}")
    lines += _files_lines(Path(run.folder), s)
    for problem in s.problems[:5]:
        lines.append(f"  problem: {problem}")
    if len(s.problems) > 5:
        lines.append(f"  ... {len(s.problems) - 5} more problems in summary.json")
    return "\n".join(lines)


def _files_lines(folder: Path, s: RunSummary) -> list[str]:
    """Where the files are: only those that exist, the MCAP files counted on disk."""
    files = s.files
    rerun = {"config.yaml": "config.yaml (rerun: ./asv mission --config <it>)"}
    names = [rerun.get(n, n) for n in FOLDER_FILES if files.get(n)]
    names.append("summary.json")
    count = files.get("episode_files", len(s.episodes))
    episodes = f"episodes/ ({count} episode MCAP file{'s' if count != 1 else ''}"
    damaged = files.get("episode_files_damaged") or []
    episodes += f", {len(damaged)} damaged: {', '.join(damaged)})" if damaged else ")"
    names.append(episodes)
    if (folder / "logs").is_dir():
        names.append("logs/")
    if s.figures:
        names.append(f"figures/ ({len(s.figures)} PNG)")
    return [f"  files: {folder}", *(f"    {n}" for n in names)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m asv_bringup.report",
        description="Rebuild summary.json and the figures of a mission run folder.",
    )
    parser.add_argument("run_dir", type=Path, help="the run folder (runs/<timestamp>-<preset>)")
    parser.add_argument("--no-figures", action="store_true", help="only write summary.json")
    args = parser.parse_args(argv)
    try:
        summary = write_report(args.run_dir, figures=not args.no_figures)
    except NotARunFolder as exc:
        print(f"report: {exc}", file=sys.stderr)
        return 2
    print(format_summary(summary))
    if summary.problems:
        count = len(summary.problems)
        print(
            f"report: {count} problem{'s' if count != 1 else ''} in {summary.run.folder}"
            " (see above and summary.json)",
            file=sys.stderr,
        )
        return 1
    return 0


__all__ = [
    "build_report",
    "format_summary",
    "main",
    "software_versions",
    "write_figures",
    "write_report",
]

if __name__ == "__main__":
    sys.exit(main())
