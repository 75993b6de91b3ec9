"""`.ci/run` from fresh clones, N times in a row, with every core saturated by a CPU hog.

Each repetition clones the repository's committed HEAD into a new directory (no `.venv`, no
caches: setup runs in full, pip served from its own cache as on any machine that installed
before), starts one busy-looping process per core (bounded in time, stopped by PID), runs
`CI=true bash .ci/run` there and records its exit status, wall time and the load average.
Prints one line per repetition and a summary; `--json FILE` writes the rows.

    .venv/bin/python benchmarks/ci_under_load.py --repeats 5 --json .cache/ci_under_load.json

Exit status 0 only if every repetition passed.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# a busy loop that ends by itself after argv[1] s
HOG = "import sys, time\nt = time.monotonic() + float(sys.argv[1])\nwhile time.monotonic() < t: 0\n"


def start_hog(seconds: float) -> list[subprocess.Popen[bytes]]:
    """One busy-looping process per core, each ending by itself after ``seconds``."""
    return [
        subprocess.Popen([sys.executable, "-c", HOG, str(seconds)], stdin=subprocess.DEVNULL)
        for _ in range(os.cpu_count() or 1)
    ]


def stop_hog(procs: list[subprocess.Popen[bytes]]) -> bool:
    """Stop the hog; whether it was still running (it must outlast the CI run)."""
    running = all(p.poll() is None for p in procs)
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.wait(timeout=10.0)
    return running


def one_run(index: int, workdir: Path, hog_limit: float, timeout: float) -> dict:
    clone = workdir / f"clone_{index}"
    subprocess.run(["git", "clone", "-q", str(REPO), str(clone)], check=True)
    commit = subprocess.run(
        ["git", "-C", str(clone), "rev-parse", "--short", "HEAD"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    log = workdir / f"ci_{index}.log"
    env = {k: v for k, v in os.environ.items() if not k.startswith(("VIRTUAL_ENV", "PYTHON"))}
    env["CI"] = "true"
    hog = start_hog(hog_limit)
    started = time.monotonic()
    try:
        try:
            with log.open("w") as out:
                proc = subprocess.run(
                    ["bash", ".ci/run"],
                    cwd=clone,
                    env=env,
                    stdout=out,
                    stderr=subprocess.STDOUT,
                    timeout=timeout,
                    check=False,
                    # as a CI job runs: this script may run in the background (SIGINT ignored)
                    preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
                )
            rc = proc.returncode
        except subprocess.TimeoutExpired:
            rc = -1
        wall = time.monotonic() - started
        load = os.getloadavg()
    finally:  # the hog stops with this script, also when it is interrupted
        hog_held = stop_hog(hog)
    tail = log.read_text(errors="replace").splitlines()[-3:]
    return {
        "run": index,
        "commit": commit,
        "exit": rc,
        "wall_s": round(wall, 1),
        "load_at_end": [round(x, 2) for x in load],
        "hog_ran_throughout": hog_held,
        "log": str(log),
        "tail": tail,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--workdir", type=Path, help="where the clones go (default: a temp dir)")
    parser.add_argument("--timeout", type=float, default=5400.0, help="s per CI run (CI: 90 min)")
    parser.add_argument("--keep", action="store_true", help="keep the clones")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    workdir = args.workdir or Path(tempfile.mkdtemp(prefix="ci_under_load_"))
    workdir.mkdir(parents=True, exist_ok=True)
    rows = []
    for i in range(1, args.repeats + 1):
        row = one_run(i, workdir, hog_limit=args.timeout + 60.0, timeout=args.timeout)
        rows.append(row)
        verdict = "passed" if row["exit"] == 0 else f"FAILED (exit {row['exit']})"
        print(
            f"run {i}/{args.repeats} at {row['commit']}: {verdict} in {row['wall_s']} s, "
            f"load average at end {row['load_at_end']}, hog throughout {row['hog_ran_throughout']}"
            f"; log {row['log']}",
            flush=True,
        )
        if not args.keep:
            shutil.rmtree(workdir / f"clone_{i}", ignore_errors=True)
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(rows, indent=2))
    passed = sum(r["exit"] == 0 for r in rows)
    walls = [r["wall_s"] for r in rows]
    print(
        f"{passed}/{len(rows)} passed in a row: {passed == len(rows)}; wall {min(walls)}–"
        f"{max(walls)} s; {os.cpu_count()} cores, hog of {os.cpu_count()} busy processes"
    )
    return 0 if passed == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
