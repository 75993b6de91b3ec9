"""Per-worker step times of recorded runs, from their episode MCAP files.

For each run folder and each worker: episodes, steps, the controller's own time per step
(``solve_time + sensitivity_time`` of every PolicySensitivity, median and mean) and the wall
time per step through the nodes (an episode's span of state log times over its steps), plus
the run's wall time from ``run.json``. Compare a W = 1 and a W = 2 run of the same preset,
measured back to back:

    .venv/bin/python benchmarks/worker_step_times.py runs/<W=1 run> runs/<W=2 run>
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from asv_common import names
from asv_recording.bag_reader import BagReadError, episode_worker, messages_of, read_episode


def run_figures(folder: Path) -> dict:
    compute: dict[str, list[float]] = defaultdict(list)
    wall_per_step: dict[str, list[float]] = defaultdict(list)
    episodes: dict[str, int] = defaultdict(int)
    damaged: list[str] = []
    for path in sorted((folder / "episodes").rglob("episode_*.mcap")):
        try:
            topics = read_episode(path)
        except BagReadError as exc:
            damaged.append(f"{path.name}: {exc}")
            continue
        worker = episode_worker(topics)
        states = messages_of(topics, names.VESSEL_STATE)
        outputs = messages_of(topics, names.POLICY_SENSITIVITY)
        if len(states) < 2 or not outputs:
            continue
        episodes[worker] += 1
        compute[worker] += [m.solve_time + m.sensitivity_time for _, m in outputs]
        steps = max(m.step for _, m in states)
        span = (states[-1][0] - states[0][0]) * 1e-9
        wall_per_step[worker].append(span / max(steps, 1))
    run = json.loads((folder / "run.json").read_text())
    return {
        "run": folder.name,
        "status": run.get("status"),
        "wall_s": run.get("wall_time_s", run.get("wall_time")),
        "workers": {
            w: {
                "episodes": episodes[w],
                "steps": len(compute[w]),
                "controller_ms_median": float(np.median(compute[w])) * 1e3,
                "controller_ms_mean": float(np.mean(compute[w])) * 1e3,
                "wall_ms_per_step_median": float(np.median(wall_per_step[w])) * 1e3,
            }
            for w in sorted(episodes)
        },
        "damaged": damaged,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+", help="run folders")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    rows = []
    for folder in args.runs:
        if not (folder / "run.json").is_file():
            print(f"{folder}: no run.json: not a run folder", file=sys.stderr)
            return 2
        row = run_figures(folder)
        rows.append(row)
        print(f"{row['run']}: {row['status']}, wall {row['wall_s']} s")
        for w, f in row["workers"].items():
            print(
                f"  {w}: {f['episodes']} episodes, {f['steps']} steps; controller solve + "
                f"sensitivity median {f['controller_ms_median']:.1f} ms (mean "
                f"{f['controller_ms_mean']:.1f}); wall per step median "
                f"{f['wall_ms_per_step_median']:.1f} ms"
            )
        for d in row["damaged"]:
            print(f"  damaged: {d}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
