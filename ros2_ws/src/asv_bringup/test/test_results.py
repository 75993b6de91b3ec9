"""asv_bringup.results: docs/results.md and the README's results block from the records.

Fixture records in a temporary repository root (a run record from a run folder's run.json /
summary.json, a study record from a real study.json written by asv_learner.study on an
analytic J), ``--add``, ``--check`` on a stale and a regenerated file; on the repository
itself the drift guard: the README is under 8 KB and its block is what docs/results/ gives.
ROS-free, ~2 s."""

from __future__ import annotations

import ast
import json
import math
from pathlib import Path

import numpy as np
import pytest

from asv_bringup import results
from asv_bringup.results import BEGIN, END, ResultRecord, ResultsError
from asv_learner.learner_node_config import LearnerNodeConfig
from asv_learner.rollout import EpisodeOutcome, EpisodeSpec
from asv_learner.study import StudyConfig, run_study
from asv_mpc_controller.theta import THETA, ThetaCoordinates

REPO = Path(__file__).resolve().parents[4]
COORDS = ThetaCoordinates()
G = THETA.labels().index("theta_g")


def _readme(extra: str = "") -> str:
    return f"# title\n\nintro\n\n{BEGIN}\n{END}\n\nafter{extra}\n"


def _root(tmp_path: Path) -> Path:
    root = tmp_path / "repo"
    (root / "docs" / "results").mkdir(parents=True)
    (root / "README.md").write_text(_readme())
    return root


def _run_folder(tmp_path: Path, status: str = "completed") -> Path:
    folder = tmp_path / "20261222T000000Z-quick"
    folder.mkdir()
    run = {
        "status": status,
        "reason": "the learner completed every update",
        "preset": "quick",
        "workers": ["/worker_0", "/worker_1"],
        "command": ["/x/.venv/bin/python", "-m", "asv_bringup.mission", "--seed", "3"],
        "started_utc": "2026-12-22T06:15:12.602148Z",
        "wall_time_s": 98.765,
        "load_start": [1.25, 1.0, 0.5],
        "load_end": [3.5, 2.0, 1.0],
        "cpu_count": 2,
        "software": {"git_commit": "0123456789abcdef0123456789abcdef01234567", "git_dirty": False},
    }
    summary = {
        "learning_curve": {"J": [900.04, 880.0, 850.06]},
        "totals": {
            "episodes": 15,
            "docked": 14,
            "collisions": 0,
            "updates": 2,
            "docking_steps_outside_S": 1,
        },
    }
    (folder / "run.json").write_text(json.dumps(run))
    (folder / "summary.json").write_text(json.dumps(summary))
    return folder


class AnalyticRunner:
    """J = 500 + 40 (z_g - 1)^2 + (seed mod 5): every episode docked and safe."""

    def run_many(self, specs: list[EpisodeSpec]) -> list[EpisodeOutcome]:
        out = []
        for s in specs:
            z_g = COORDS.to_normalized(np.asarray(s.theta))[G]
            out.append(
                EpisodeOutcome(
                    spec=s,
                    cost=500.0 + 40.0 * (z_g - 1.0) ** 2 + s.seed % 5,
                    steps=100,
                    docked=True,
                    truncated=False,
                    min_clearance=1.5,
                    docking_steps_outside_s=0,
                    solver_failures=0,
                    cost_terms={},
                    docking_steps=10,
                    wall_time=0.0,
                )
            )
        return out


@pytest.fixture(scope="module")
def study_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("study") / "paper_sea"
    learner = LearnerNodeConfig(updates=2, perturbation_pairs=2, evaluation_episodes=2)
    study = StudyConfig(replicates=3, heldout_episodes=4, learner=learner)
    run_study(
        study,
        out,
        AnalyticRunner(),
        COORDS,
        progress=False,
        log=lambda _: None,
        argv=["benchmarks/study.py", "--preset", "paper", "--replicates", "3", "--out", "X"],
    )
    return out


def test_run_record__the_row_from_run_json_and_summary_json(tmp_path: Path) -> None:
    rec = results.record_from_run(_run_folder(tmp_path))
    assert rec.id == "mission-quick-2026-12-22" and rec.topic == "mission"
    assert rec.command == "./asv mission --seed 3"
    assert rec.date == "2026-12-22" and rec.commit and rec.commit.startswith("0123456")
    assert rec.figures == (
        "run 98.8 s with W = 2; evaluation J 900.0 → 850.1 over 2 update(s); 14 of 15 "
        "episodes docked, 0 collisions, 1 docking steps outside S"
    )
    assert rec.load == "1-min load 1.2 at the start, 3.5 at the end on 2 cores"
    assert rec.single_draw  # one learning run's J
    assert rec.source.startswith("run folder 20261222T000000Z-quick")


def test_run_record__refused_when_failed_or_without_a_load(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    failed = _run_folder(tmp_path / "a", "failed")
    with pytest.raises(ResultsError, match="'failed'.*not completed"):
        results.record_from_run(failed)
    (tmp_path / "b").mkdir()
    folder = _run_folder(tmp_path / "b")
    run = json.loads((folder / "run.json").read_text())
    del run["load_start"]
    (folder / "run.json").write_text(json.dumps(run))
    with pytest.raises(ResultsError, match="--load"):
        results.record_from_run(folder)
    assert results.record_from_run(folder, load="idle").load == "idle"


def test_study_record__mean_interval_replicates_heldout_and_unsafe(study_folder: Path) -> None:
    study = json.loads((study_folder / "study.json").read_text())
    ratios = [r["ratio"] for r in study["replicates"]]
    low, high = study["summary"]["ratio"]["interval"]
    rec = results.record_from_study(study_folder)
    assert rec.topic == "learning" and rec.replicates == 3 and not rec.single_draw
    mean = sum(ratios) / 3
    assert math.isclose(rec.values["ratio_mean"], mean, rel_tol=1e-12)
    assert rec.figures.startswith(
        f"mean held-out ratio {mean:.3f}, 95 % t interval [{low:.3f}, {high:.3f}], SD "
    )
    assert "3 replicates × 4 held-out seeds" in rec.figures
    assert ", ".join(f"{r:.3f}" for r in ratios) in rec.figures
    assert "unsafe episodes: 0 deployed, 0 in the final held-out evaluations" in rec.figures
    assert rec.command == (
        ".venv/bin/python benchmarks/study.py --preset paper --replicates 3 --out X"
    )
    assert rec.commit == study["run"]["git"]["commit"]
    assert rec.load.startswith("1-min load ")
    assert rec.source == "study folder paper_sea (study.json)" or "uncommitted" in rec.source


def test_generator__rows_from_fixture_records(tmp_path: Path, study_folder: Path) -> None:
    root = _root(tmp_path)
    run_rec = results.record_from_run(_run_folder(tmp_path), readme=True)
    study_rec = results.record_from_study(study_folder)
    for rec in (run_rec, study_rec):
        results.write_record(rec, root / "docs" / "results")
    assert results.main(["--root", str(root)]) == 0
    md = (root / "docs" / "results.md").read_text()
    rows = [line for line in md.splitlines() if line.startswith("| ") and "---" not in line]
    rows = [r for r in rows if not r.startswith("| what was measured")]
    assert len(rows) == 2
    assert md.index("## The main job") < md.index("## Learning")
    mission_row, study_row = rows
    assert "**one draw**" in mission_row and "`./asv mission --seed 3`" in mission_row
    assert "| 2026-12-22 | `0123456` |" in mission_row and "on 2 cores" in mission_row
    assert "**one draw**" not in study_row and "3 replicates × 4 held-out seeds" in study_row
    readme = (root / "README.md").read_text()
    block = results.readme_block_of(readme)
    assert run_rec.figures in block and study_rec.figures not in block  # readme: run only
    assert readme.startswith("# title\n\nintro\n\n") and readme.endswith("\n\nafter\n")


def test_add__a_study_folder_makes_a_record_and_regenerates(
    tmp_path: Path, study_folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = _root(tmp_path)
    argv = ["--root", str(root), "--add", str(study_folder), "--readme", "--id", "sea-study"]
    assert results.main(argv) == 0
    data = json.loads((root / "docs" / "results" / "sea-study.json").read_text())
    rec = ResultRecord.from_mapping(data)
    assert rec.replicates == 3 and rec.readme
    assert rec.figures in (root / "docs" / "results.md").read_text()
    assert rec.figures in (root / "README.md").read_text()
    assert results.main(argv) == 2  # the id exists: refused, named
    assert "a record of that id exists" in capsys.readouterr().err
    assert results.main(["--root", str(root), "--add", str(tmp_path / "nothing")]) == 2


def test_check__fails_on_a_stale_file_and_passes_after_regeneration(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = _root(tmp_path)
    results.write_record(
        results.record_from_run(_run_folder(tmp_path), readme=True), root / "docs" / "results"
    )
    assert results.main(["--root", str(root), "--check"]) == 1  # never generated
    assert results.main(["--root", str(root)]) == 0
    assert results.main(["--root", str(root), "--check"]) == 0
    md = root / "docs" / "results.md"
    md.write_text(md.read_text().replace("98.8 s", "90.0 s"))  # a hand edit
    capsys.readouterr()
    assert results.main(["--root", str(root), "--check"]) == 1
    assert "docs/results.md: not what" in capsys.readouterr().err
    assert results.main(["--root", str(root)]) == 0
    readme = root / "README.md"
    readme.write_text(readme.read_text().replace("98.8 s", "90.0 s"))
    assert results.main(["--root", str(root), "--check"]) == 1
    assert results.main(["--root", str(root)]) == 0
    assert results.main(["--root", str(root), "--check"]) == 0


def test_records__bad_ones_are_refused_with_the_field_named(tmp_path: Path) -> None:
    good = results.record_from_run(_run_folder(tmp_path)).to_dict()
    with pytest.raises(ResultsError, match="single_draw"):
        ResultRecord.from_mapping({**good, "topic": "learning", "single_draw": False})
    with pytest.raises(ResultsError, match="missing field.*command"):
        ResultRecord.from_mapping({k: v for k, v in good.items() if k != "command"})
    with pytest.raises(ResultsError, match="unknown field.*figure"):
        ResultRecord.from_mapping({**good, "figure": "x"})
    with pytest.raises(ResultsError, match="date"):
        ResultRecord.from_mapping({**good, "date": "22.12.2026"})
    with pytest.raises(ResultsError, match="source"):
        ResultRecord.from_mapping({**good, "source": "memory"})
    root = _root(tmp_path)
    (root / "README.md").write_text("no markers\n")
    results.write_record(ResultRecord.from_mapping({**good, "readme": True}), root / "docs/results")
    with pytest.raises(ResultsError, match="needs one"):
        results.regenerate(root)


def test_repository__readme_under_8_kb_and_its_block_from_docs_results() -> None:
    """The drift guard: what README.md and docs/results.md state is what the records give."""
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    assert len(readme.encode("utf-8")) < 8 * 1024, "README.md must stay under 8 KB"
    records = results.load_records(REPO / "docs" / "results")
    assert readme.count(BEGIN) == 1 and readme.count(END) == 1
    assert results.readme_block_of(readme) == results.render_readme_block(records)
    assert results.stale(REPO) == [], "run ./asv run asv_bringup.results"


def test_console_script__declared_and_callable() -> None:
    tree = ast.parse((REPO / "ros2_ws/src/asv_bringup/setup.py").read_text())
    scripts = [
        ast.literal_eval(k.value)["console_scripts"]
        for k in ast.walk(tree)
        if isinstance(k, ast.keyword) and k.arg == "entry_points"
    ][0]
    assert "results = asv_bringup.results:main" in scripts
    assert callable(results.main)
