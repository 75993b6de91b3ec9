"""The results table (docs/results.md) and the README's results block, generated from records.

Every figure the project states as a result lives in one record, ``docs/results/<id>.json``:
what was measured, the figures, the exact command, the date, the commit, the machine's load
and where the record came from (a run folder, a study folder, or transcribed from a docs
page). ``docs/results.md`` and the block of README.md between ``<!-- results:begin -->`` and
``<!-- results:end -->`` are written from those records only, so that two pages cannot state
two figures for one result.

    ./asv run asv_bringup.results                      # regenerate docs/results.md + README block
    ./asv run asv_bringup.results --add runs/<run>     # a record from a mission run folder
    ./asv run asv_bringup.results --add DIR --readme   # from a study folder (study.json), shown
                                                       # in the README too
    ./asv run asv_bringup.results --check              # exit 1 if either file is stale (CI)

A learning result of one run is one draw of a seeded, branching process, not the method's
result: such a record must say ``"single_draw": true`` and is printed as "one draw"; a study
(``asv_learner.study``) gives the mean, the 95 % interval and the replicate count.

Exit status: 0 done (``--check``: both files are what the records give); 1 ``--check`` found a
stale file; 2 a bad record, folder or argument (named, nothing written).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import sys
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

RECORD_SCHEMA = "asv_bringup.results/1"
STUDY_SCHEMA = "asv_learner.study/1"
RECORDS_DIR = Path("docs/results")
RESULTS_MD = Path("docs/results.md")
README = Path("README.md")
BEGIN = "<!-- results:begin -->"
END = "<!-- results:end -->"
#: the sections of docs/results.md, in their order: topic -> heading
TOPICS: dict[str, str] = {
    "mission": "The main job over ROS (`./asv mission`)",
    "learning": "Learning: held-out ratio J(θ_final) / J(θ₀)",
    "estimators": "Gradient estimators against the finite-difference truth",
    "scaling": "Workers and ROS plumbing",
    "mpc": "The MPC",
    "simulator": "The simulator's scenarios",
    "ci": "Tests and CI",
}
SOURCE_PREFIXES = ("run folder ", "study folder ", "transcribed from ")
_ID = re.compile(r"^[a-z0-9][a-z0-9_-]{0,79}$")
_DATE = re.compile(r"^\d{4}-\d{2}-\d{2}( to \d{4}-\d{2}-\d{2})?$")
_COMMIT = re.compile(r"^[0-9a-f]{7,40}$")


class ResultsError(ValueError):
    """A record, folder or file the generator cannot use (the message names it)."""


@dataclass(frozen=True)
class ResultRecord:
    """One result row. ``figures`` is the text of the figures (for a record made with
    ``--add``, composed from the folder's numbers); ``values`` keeps those numbers."""

    id: str
    topic: str
    measured: str
    figures: str
    command: str
    date: str
    commit: str | None
    load: str
    source: str
    single_draw: bool = False
    replicates: int | None = None
    readme: bool = False
    link: str | None = None
    values: Mapping[str, Any] | None = None
    schema: str = RECORD_SCHEMA

    def __post_init__(self) -> None:
        if self.schema != RECORD_SCHEMA:
            raise ResultsError(f"schema: must be {RECORD_SCHEMA!r}, got {self.schema!r}")
        if not _ID.match(self.id):
            raise ResultsError(f"id: lower-case letters, digits, '-', '_' only, got {self.id!r}")
        if self.topic not in TOPICS:
            raise ResultsError(f"topic: must be one of {', '.join(TOPICS)}, got {self.topic!r}")
        for name in ("measured", "figures", "command", "load", "source"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value.strip():
                raise ResultsError(f"{name}: must be a non-empty string")
            if "\n" in value or "\r" in value:
                raise ResultsError(f"{name}: no line break (it is a table cell)")
        if not _DATE.match(self.date):
            raise ResultsError(
                f"date: YYYY-MM-DD (or 'YYYY-MM-DD to YYYY-MM-DD'), got {self.date!r}"
            )
        if self.commit is not None and not _COMMIT.match(self.commit):
            raise ResultsError(f"commit: 7-40 lower-case hex digits or null, got {self.commit!r}")
        if not self.source.startswith(SOURCE_PREFIXES):
            raise ResultsError(
                f"source: must start with one of {', '.join(repr(p) for p in SOURCE_PREFIXES)}"
            )
        if self.replicates is not None and self.replicates < 1:
            raise ResultsError("replicates: must be >= 1 or null")
        if self.topic == "learning" and (self.replicates or 1) < 2 and not self.single_draw:
            raise ResultsError(
                "single_draw: a learning result of one run must be marked as one draw "
                '("single_draw": true); a method\'s result needs replicates (asv_learner.study)'
            )
        if self.single_draw and (self.replicates or 1) > 1:
            raise ResultsError("single_draw: contradicts replicates > 1")

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str = "record") -> ResultRecord:
        if not isinstance(data, Mapping):
            raise ResultsError(f"{where}: a record is a JSON object")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ResultsError(f"{where}: unknown field(s) {', '.join(unknown)}")
        required = {"id", "topic", "measured", "figures", "command", "date", "commit"}
        required |= {"load", "source"}
        missing = sorted(required - set(data))
        if missing:
            raise ResultsError(f"{where}: missing field(s) {', '.join(missing)}")
        try:
            return cls(**data)
        except ResultsError as exc:
            raise ResultsError(f"{where}: {exc}") from None

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["values"] = None if self.values is None else dict(self.values)
        return {k: v for k, v in out.items() if v is not None or k == "commit"}

    def figures_cell(self) -> str:
        if self.single_draw:
            return f"**one draw** (a single run, not the method's result): {self.figures}"
        return self.figures


# --- reading and writing records ------------------------------------------------------------
def load_records(directory: Path) -> list[ResultRecord]:
    """Every ``*.json`` record of ``directory``, in the table's order (topic, newest first)."""
    if not directory.is_dir():
        raise ResultsError(f"{directory}: no such records folder")
    records = []
    for path in sorted(directory.glob("*.json")):
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ResultsError(f"{path}: not readable JSON: {exc}") from None
        record = ResultRecord.from_mapping(data, str(path))
        if record.id != path.stem:
            raise ResultsError(f"{path}: id {record.id!r} differs from the file name")
        records.append(record)
    order = list(TOPICS)
    records.sort(key=lambda r: r.id)
    records.sort(key=lambda r: r.date, reverse=True)
    records.sort(key=lambda r: order.index(r.topic))
    return records


def write_record(record: ResultRecord, directory: Path, *, replace: bool = False) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{record.id}.json"
    if path.exists() and not replace:
        raise ResultsError(f"{path}: a record of that id exists (--id NAME, or --replace)")
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(record.to_dict(), indent=2, ensure_ascii=False) + "\n")
    os.replace(tmp, path)
    return path


# --- rendering ------------------------------------------------------------------------------
def _cell(text: str) -> str:
    """A table cell's text: '|' escaped (GitHub's tables split on it, even inside code)."""
    return text.replace("|", "\\|")


def _commit_cell(commit: str | None) -> str:
    return "not recorded" if commit is None else f"`{commit[:7]}`"


def render_results_md(records: Sequence[ResultRecord]) -> str:
    lines = [
        "# Results",
        "",
        "<!-- generated by `./asv run asv_bringup.results` from docs/results/*.json: edit the",
        "records, not this file (`--check` fails on a hand edit) -->",
        "",
        "Every result the project states, one row each, written from the records in",
        "[docs/results/](results/) by `./asv run asv_bringup.results` (`--add <run or study "
        "folder>`",
        "adds one). Measured on the 2-core x86_64 development VM, whose speed varies with what",
        "else runs on its host: the load column says what the machine was doing. A learning",
        "result of one run is one draw of a seeded process whose closed-loop cost J is",
        "piecewise (tiny numerical differences send the learner down another path), so it is",
        "marked as such; a method's result is a study's mean and 95 % interval",
        "([learning.md](learning.md#replicated-results-the-study-tool)).",
        "",
    ]
    for topic, heading in TOPICS.items():
        rows = [r for r in records if r.topic == topic]
        if not rows:
            continue
        lines += [
            f"## {heading}",
            "",
            "| what was measured | figures | command | date | commit | load | source |",
            "| --- | --- | --- | --- | --- | --- | --- |",
        ]
        for r in rows:
            what = r.measured if r.link is None else f"{r.measured} ([details]({r.link}))"
            cells = (what, r.figures_cell(), f"`{r.command}`", r.date)
            cells += (_commit_cell(r.commit), r.load, f"{r.source} (`{r.id}`)")
            lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _readme_link(link: str | None) -> str | None:
    return None if link is None else f"docs/{link}"


def render_readme_block(records: Sequence[ResultRecord]) -> str:
    """The README's block: the records marked ``readme``, one bullet each, between markers."""
    shown = [r for r in records if r.readme]
    if not shown:
        raise ResultsError('no record has "readme": true: the README block would be empty')
    lines = [BEGIN, "<!-- generated by ./asv run asv_bringup.results from docs/results/ -->"]
    for r in shown:
        link = _readme_link(r.link)
        more = "" if link is None else f" ([details]({link}))"
        commit = "" if r.commit is None else f" at {r.commit[:7]}"
        lines.append(
            f"- **{r.measured}**: {r.figures_cell()}. `{r.command}`; {r.date}{commit}; "
            f"machine load: {r.load}{more}."
        )
    lines.append(END)
    return "\n".join(lines)


def replace_block(text: str, block: str, where: str = "README.md") -> str:
    if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
        raise ResultsError(f"{where}: needs one {BEGIN} ... {END} block")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return head + block + tail


def readme_block_of(text: str, where: str = "README.md") -> str:
    if text.count(BEGIN) != 1 or text.count(END) != 1:
        raise ResultsError(f"{where}: needs one {BEGIN} ... {END} block")
    start = text.index(BEGIN)
    return text[start : text.index(END) + len(END)]


# --- records from folders -------------------------------------------------------------------
def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ResultsError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise ResultsError(f"{path}: not JSON: {exc}") from None
    if not isinstance(data, dict):
        raise ResultsError(f"{path}: not a JSON object")
    return data


def _load_text(
    start: Sequence[float] | None, end: Sequence[float] | None, cores: Any = None
) -> str | None:
    """The load averages a folder recorded (os.getloadavg() at its start and end)."""
    if not start or not end:
        return None
    on = "" if cores is None else f" on {int(cores)} cores"
    return f"1-min load {float(start[0]):.1f} at the start, {float(end[0]):.1f} at the end{on}"


def _date_of(utc: str | None, fallback: Path) -> str:
    if utc:
        return utc[:10]
    stamp = datetime.fromtimestamp(fallback.stat().st_mtime, tz=timezone.utc)
    return stamp.strftime("%Y-%m-%d")


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9_-]+", "-", text.lower()).strip("-")[:80] or "result"


def _num(value: Any) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ResultsError(f"expected a number, got {value!r}") from None
    return out


def record_from_run(
    folder: Path, *, load: str | None = None, readme: bool = False, record_id: str | None = None
) -> ResultRecord:
    """A mission run folder (run.json + summary.json, see asv_bringup.run_folder)."""
    run = _read_json(folder / "run.json")
    summary = _read_json(folder / "summary.json")
    if run.get("status") != "completed":
        raise ResultsError(
            f"{folder}: the run is {run.get('status')!r} ({run.get('reason')}), not completed"
        )
    curve = summary.get("learning_curve") or {}
    totals = summary.get("totals") or {}
    try:
        j = [_num(v) for v in curve["J"]]
        wall = _num(run["wall_time_s"])
        episodes, docked = int(totals["episodes"]), int(totals["docked"])
        collisions, updates = int(totals["collisions"]), int(totals["updates"])
    except (KeyError, TypeError, ResultsError) as exc:
        raise ResultsError(
            f"{folder}: summary.json/run.json lack a field the row needs: {exc}"
        ) from None
    outside = int(totals.get("docking_steps_outside_S") or 0)
    workers = len(run.get("workers") or []) or 1
    preset = str(run.get("preset") or "config")
    command = [str(a) for a in run.get("command") or []]
    if command[1:3] != ["-m", "asv_bringup.mission"]:
        raise ResultsError(f"{folder}: run.json has no mission command line")
    software = run.get("software") or summary.get("software") or {}
    commit = software.get("git_commit")
    dirty = software.get("git_dirty")
    load_text = load or _load_text(run.get("load_start"), run.get("load_end"), run.get("cpu_count"))
    if load_text is None:
        raise ResultsError(
            f"{folder}: run.json records no machine load (runs before it did): give --load TEXT"
        )
    figures = (
        f"run {wall:.1f} s with W = {workers}; evaluation J {j[0]:.1f} → {j[-1]:.1f} over "
        f"{updates} update(s); {docked} of {episodes} episodes docked, {collisions} "
        f"collisions, {outside} docking steps outside S"
    )
    source = f"run folder {folder.name} (run.json, summary.json)"
    if dirty:
        source += "; the tree had uncommitted changes"
    return ResultRecord(
        id=record_id or _slug(f"mission-{preset}-{_date_of(run.get('started_utc'), folder)}"),
        topic="mission",
        measured=f"`./asv mission` {preset} preset: one learning run over ROS, end to end",
        figures=figures,
        command=shlex.join(["./asv", "mission", *command[3:]]),
        date=_date_of(run.get("started_utc"), folder / "run.json"),
        commit=None if commit is None else str(commit),
        load=load_text,
        source=source,
        single_draw=True,  # its J is one learning run's
        readme=readme,
        link="mission.md",
        values={
            "wall_time_s": wall,
            "workers": workers,
            "evaluation_J": [j[0], j[-1]],
            "updates": updates,
            "episodes": episodes,
            "docked": docked,
            "collisions": collisions,
            "docking_steps_outside_S": outside,
        },
    )


def _study_command(argv: Sequence[str]) -> str:
    if not argv:
        raise ResultsError("study.json records no command line (run.argv)")
    first, rest = str(argv[0]), [str(a) for a in argv[1:]]
    if first == "asv_bringup.study":
        return shlex.join(["./asv", "run", "asv_bringup.study", *rest])
    if first.endswith("benchmarks/study.py"):  # where the study lived before (earlier study.json)
        return shlex.join([".venv/bin/python", "benchmarks/study.py", *rest])
    if first.endswith("asv_learner/study.py") or first == "-m":
        return shlex.join(["./asv", "run", "asv_learner.study", *rest])
    return shlex.join([first, *rest])


def _interval(value: Any) -> tuple[float, float] | None:
    if not isinstance(value, list | tuple) or len(value) != 2 or None in value:
        return None
    return _num(value[0]), _num(value[1])


def record_from_study(
    folder: Path, *, load: str | None = None, readme: bool = False, record_id: str | None = None
) -> ResultRecord:
    """A study folder's ``study.json`` (asv_learner.study)."""
    path = folder / "study.json"
    study = _read_json(path)
    if study.get("schema") != STUDY_SCHEMA:
        raise ResultsError(f"{path}: schema {study.get('schema')!r}, expected {STUDY_SCHEMA!r}")
    try:
        config = study["definition"]["config"]
        setup = study["definition"].get("setup") or {}
        summary, run, replicates = study["summary"], study["run"], study["replicates"]
        ratio = summary["ratio"]
        n, mean = int(ratio["n"]), _num(ratio["mean"])
        method, heldout = str(config["method"]), int(config["heldout_episodes"])
        confidence = _num(ratio.get("confidence", config["confidence"]))
        unsafe_deployed = int(summary["unsafe_deployed"])
        unsafe_heldout = int(summary["unsafe_heldout_final"])
        episodes = [int(e) for e in summary["episodes_used"]]
        ratios = [_num(r["ratio"]) for r in replicates]
    except (KeyError, TypeError, ResultsError) as exc:
        raise ResultsError(f"{path}: lacks a field the row needs: {exc}") from None
    if len(ratios) != n:
        raise ResultsError(f"{path}: {len(ratios)} replicates but the summary counts {n}")
    interval = _interval(ratio.get("interval"))
    pct = round(100 * confidence)
    if interval is None:
        spread = "no interval (one replicate)"
    else:
        spread = (
            f"{pct} % t interval [{interval[0]:.3f}, {interval[1]:.3f}], SD {_num(ratio['sd']):.3f}"
        )
    scenario = Path(str(setup.get("scenario_file") or "the default scenario")).stem
    learner = config.get("learner") or {}
    estimator = learner.get("estimator", "?") if method == "learner" else method
    figures = (
        f"mean held-out ratio {mean:.3f}, {spread}; {n} replicates × {heldout} held-out "
        f"seeds (replicate ratios {', '.join(f'{r:.3f}' for r in ratios)}); unsafe episodes: "
        f"{unsafe_deployed} deployed, {unsafe_heldout} in the final held-out evaluations; "
        f"episodes per replicate {min(episodes)}–{max(episodes)}"
    )
    git = run.get("git") or {}
    commit = git.get("commit")
    load_text = load or _load_text(run.get("load_start"), run.get("load_end"), run.get("cpu_count"))
    if load_text is None:
        raise ResultsError(f"{path}: records no machine load: give --load TEXT")
    date = _date_of(None, path)
    source = f"study folder {folder.name} (study.json)"
    if git.get("dirty"):
        source += "; the tree had uncommitted changes"
    updates = learner.get("updates")
    what = f"{method} ({estimator}"
    what += "" if updates is None else f", {updates} updates"
    what += f") on {scenario}: {n} replicates, ROS-free"
    return ResultRecord(
        id=record_id or _slug(f"study-{method}-{scenario}-{date}"),
        topic="learning",
        measured=what,
        figures=figures,
        command=_study_command(run.get("argv") or []),
        date=date,
        commit=None if commit is None else str(commit),
        load=load_text,
        source=source,
        single_draw=n < 2,
        replicates=n,
        readme=readme,
        link="learning.md#replicated-results-the-study-tool",
        values={
            "ratio_mean": mean,
            "ratio_interval": None if interval is None else list(interval),
            "confidence": confidence,
            "replicates": n,
            "heldout_seeds": heldout,
            "replicate_ratios": ratios,
            "unsafe_deployed": unsafe_deployed,
            "unsafe_heldout_final": unsafe_heldout,
            "episodes_used": episodes,
            "wall_s": run.get("wall_s"),
        },
    )


def record_from_folder(folder: Path, **kw: Any) -> ResultRecord:
    if (folder / "study.json").is_file():
        return record_from_study(folder, **kw)
    if (folder / "run.json").is_file():
        return record_from_run(folder, **kw)
    if not folder.is_dir():
        raise ResultsError(f"{folder}: no such folder")
    raise ResultsError(f"{folder}: neither a study folder (study.json) nor a run folder (run.json)")


# --- the two generated files ----------------------------------------------------------------
@dataclass(frozen=True)
class Outputs:
    results_md: str
    readme: str


def expected_outputs(root: Path) -> Outputs:
    records = load_records(root / RECORDS_DIR)
    readme_path = root / README
    try:
        readme = readme_path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ResultsError(f"{readme_path}: cannot read: {exc.strerror or exc}") from None
    return Outputs(render_results_md(records), replace_block(readme, render_readme_block(records)))


def regenerate(root: Path) -> list[Path]:
    """Write docs/results.md and the README's block; returns the files that changed."""
    out = expected_outputs(root)
    changed = []
    for rel, text in ((RESULTS_MD, out.results_md), (README, out.readme)):
        path = root / rel
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
            changed.append(path)
    return changed


def stale(root: Path) -> list[str]:
    """What is not what the records give (empty: both files are current)."""
    out = expected_outputs(root)
    problems = []
    md = root / RESULTS_MD
    if not md.is_file() or md.read_text(encoding="utf-8") != out.results_md:
        problems.append(f"{md}: not what docs/results/*.json give")
    readme = (root / README).read_text(encoding="utf-8")
    if readme != out.readme:
        problems.append(f"{root / README}: its results block is not what the records give")
    return problems


def find_root(start: Path) -> Path:
    """The repository root: ``start`` or its nearest parent holding docs/results/."""
    for path in (start, *start.parents):
        if (path / RECORDS_DIR).is_dir() and (path / README).is_file():
            return path
    source_root = Path(__file__).resolve().parents[4]
    if (source_root / RECORDS_DIR).is_dir():
        return source_root
    raise ResultsError(f"{start}: no docs/results/ here or above (give --root)")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="asv_bringup.results",
        description="Regenerate docs/results.md and README.md's results block from "
        "docs/results/*.json; --add a run or study folder; --check for CI.",
    )
    ap.add_argument("--root", type=Path, default=None, help="repository root (default: found)")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--add", type=Path, metavar="PATH", help="a run folder or a study folder")
    mode.add_argument("--check", action="store_true", help="exit 1 if a file is stale")
    ap.add_argument("--id", dest="record_id", default=None, help="--add: the record's id")
    ap.add_argument("--load", default=None, help="--add: the machine load, if not recorded")
    ap.add_argument("--readme", action="store_true", help="--add: show it in the README too")
    ap.add_argument("--replace", action="store_true", help="--add: replace a record of that id")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.add is None and (args.record_id or args.load or args.readme or args.replace):
            raise ResultsError("--id, --load, --readme and --replace go with --add")
        root = (args.root or find_root(Path.cwd())).resolve()
        if args.check:
            problems = stale(root)
            for line in problems:
                print(f"results: stale: {line}", file=sys.stderr)
            if problems:
                print("results: run ./asv run asv_bringup.results", file=sys.stderr)
                return 1
            print("results: docs/results.md and the README block are current")
            return 0
        if args.add is not None:
            record = record_from_folder(
                args.add.resolve(), load=args.load, readme=args.readme, record_id=args.record_id
            )
            path = write_record(record, root / RECORDS_DIR, replace=args.replace)
            print(f"results: wrote {path}: {record.figures_cell()}")
        changed = regenerate(root)
        for path in changed:
            print(f"results: wrote {path}")
        if not changed:
            print("results: docs/results.md and the README block were current")
        return 0
    except ResultsError as exc:
        print(f"results: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
