"""The main job's wall time with the standard topics on and off, back to back (A-B-A-B...).

"on" is the default; "off" switches off every standard topic, the diagnostics and their
recording:

    asv_simulator.standard_topics=false, asv_simulator.diagnostics_period=0,
    asv_mpc_controller.standard_topics=false, asv_mpc_controller.diagnostics_period=0,
    asv_learner.diagnostics_period=0, asv_recorder.record_view_topics=false

Each run is ``./asv mission`` (the quick preset unless ``--preset``) in a temp runs folder;
the figure is the command's wall time and the run's own (summary.json ``run.wall_time_s``). The
ratio is on / off of the medians, measured in one sitting so that both see the same machine.

    .venv/bin/python benchmarks/standard_topics_cost.py --repeats 2
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OFF = [
    "asv_simulator.standard_topics=false",
    "asv_simulator.diagnostics_period=0.0",
    "asv_mpc_controller.standard_topics=false",
    "asv_mpc_controller.diagnostics_period=0.0",
    "asv_learner.diagnostics_period=0.0",
    "asv_recorder.record_view_topics=false",
]


def one_run(runs_dir: Path, preset: str, off: bool) -> dict:
    cmd = [str(ROOT / "asv"), "mission", "--preset", preset, "--no-progress", "--no-figures"]
    cmd += ["--runs-dir", str(runs_dir)]
    for item in OFF if off else []:
        cmd += ["--set", item]
    started = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - started
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    (run,) = [p for p in runs_dir.iterdir() if p.is_dir()]
    summary = json.loads((run / "summary.json").read_text())
    run_s = (summary.get("run") or {}).get("wall_time_s")
    return {"off": off, "command_s": wall, "run_s": run_s, "run": str(run)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2, help="pairs of (on, off) runs")
    ap.add_argument("--preset", default="quick")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    rows = []
    for i in range(args.repeats):
        for off in (False, True):
            with tempfile.TemporaryDirectory(prefix="asv-std-cost-") as tmp:
                row = one_run(Path(tmp), args.preset, off)
            row["load_at_end"] = round(os.getloadavg()[0], 2)
            rows.append(row)
            print(
                f"pair {i + 1} {'off' if off else 'on '}: command {row['command_s']:.1f} s, "
                f"run {row['run_s']} s, load {row['load_at_end']}",
                flush=True,
            )
    on = statistics.median(r["command_s"] for r in rows if not r["off"])
    off = statistics.median(r["command_s"] for r in rows if r["off"])
    print(f"median command time: on {on:.1f} s, off {off:.1f} s, ratio on/off {on / off:.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "ratio": on / off}, indent=1))


if __name__ == "__main__":
    main()
