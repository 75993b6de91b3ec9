"""The study tool on an analytic J: per-replicate ratios and their summary exact, held-out
seeds disjoint, the JSON's schema, resuming after a kill (between and inside replicates); the
baselines (asv_learner.baselines) lower a quadratic within their budget exactly."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from asv_learner.baselines import cma_es, random_search, theta_g_line
from asv_learner.experiment import evaluation_seeds
from asv_learner.learner_node_config import LearnerNodeConfig
from asv_learner.rollout import EpisodeOutcome, EpisodeSpec
from asv_learner.study import (
    SCHEMA,
    MethodContext,
    RecordingRunner,
    StudyConfig,
    main,
    replicate_path,
    run_study,
)
from asv_mpc_controller.theta import THETA, THETA_0, THETA_LOWER, THETA_UPPER, ThetaCoordinates

N = THETA.size
G = THETA.labels().index("theta_g")
COORDS = ThetaCoordinates()
TARGET = np.where(np.arange(N) == G, 1.0, 0.0)


class Stop(RuntimeError):
    pass


class AnalyticRunner:
    """J = 500 + 50 ||z - z*||^2 + (seed mod 7); unsafe (a collision) where z_g > ``unsafe``;
    ``fail_at``: raise on that call of run_many (a kill inside a replicate)."""

    def __init__(self, unsafe: float = np.inf, fail_at: int | None = None) -> None:
        self.unsafe, self.fail_at = unsafe, fail_at
        self.calls = 0
        self.specs: list[EpisodeSpec] = []

    @staticmethod
    def cost(theta: tuple[float, ...] | np.ndarray, seed: int) -> float:
        z = COORDS.to_normalized(np.asarray(theta, dtype=float))
        return 500.0 + 50.0 * float(np.sum((z - TARGET) ** 2)) + seed % 7

    def run_many(self, specs: list[EpisodeSpec]) -> list[EpisodeOutcome]:
        self.calls += 1
        if self.fail_at is not None and self.calls == self.fail_at:
            raise Stop("killed")
        self.specs += specs
        out = []
        for s in specs:
            z_g = COORDS.to_normalized(np.asarray(s.theta))[G]
            out.append(
                EpisodeOutcome(
                    spec=s,
                    cost=self.cost(s.theta, s.seed),
                    steps=100,
                    docked=True,
                    truncated=False,
                    min_clearance=0.9 if z_g > self.unsafe else 1.5,
                    docking_steps_outside_s=0,
                    solver_failures=0,
                    cost_terms={},
                    docking_steps=10,
                    wall_time=0.0,
                )
            )
        return out


def _study(**kw) -> StudyConfig:
    learner = LearnerNodeConfig(updates=3, perturbation_pairs=3, evaluation_episodes=2)
    return StudyConfig(**{"replicates": 3, "heldout_episodes": 4, "learner": learner, **kw})


def _results(result: dict) -> dict:
    """The study's results without what depends on the machine or the moment."""
    out = copy.deepcopy(result)
    out.pop("run")
    for r in out["replicates"]:
        r.pop("timing")
    return out


def test_study__ratios_and_summary_exact_on_an_analytic_j(tmp_path: Path) -> None:
    study = _study()
    runner = AnalyticRunner()
    logged: list[str] = []
    result = run_study(study, tmp_path, runner, COORDS, progress=False, log=logged.append)
    assert result["schema"] == SCHEMA
    reps = result["replicates"]
    assert [r["base_seed"] for r in reps] == [0, 1, 2]
    ratios = []
    for r in reps:
        theta_0 = np.array(study.theta_0)
        held = r["heldout_seeds"]
        want = np.mean([runner.cost(r["theta_final"], s) for s in held]) / np.mean(
            [runner.cost(theta_0, s) for s in held]
        )
        assert r["ratio"] == pytest.approx(want, rel=1e-12)
        ratios.append(want)
        assert r["ratio"] < 0.99  # the learner went downhill on every replicate
        # held-out seeds: disjoint from the replicate's own and every other one's seeds
        assert len(held) == 4 and r["evaluation_seeds"] == list(evaluation_seeds(r["base_seed"], 2))
        for other in reps:
            assert not set(held) & (set(other["training_seeds"]) | set(other["evaluation_seeds"]))
        assert r["episodes_used"] == 2 + 3 * (6 + 2)  # no step shortened
        assert r["unsafe_deployed"] == {
            "episodes": 0,
            "collided": 0,
            "outside_S": 0,
            "not_docked": 0,
        }
        assert r["details"]["refusals"] == 0 and len(r["details"]["curve"]) == 4
        assert set(r["timing"]) == {"wall_s", "cpu_s", "load_start", "load_end"}
    # every episode ran was the study's: training, evaluation or held-out
    assert len(runner.specs) == sum(r["episodes_used"] for r in reps) + 3 * 2 * 4
    s = result["summary"]["ratio"]
    mean, sd = float(np.mean(ratios)), float(np.std(ratios, ddof=1))
    half = stats.t.ppf(0.975, 2) * sd / math.sqrt(3)
    assert s["mean"] == pytest.approx(mean, rel=1e-12) and s["sd"] == pytest.approx(sd, rel=1e-9)
    assert s["interval"] == pytest.approx([mean - half, mean + half], rel=1e-9)
    assert result["summary"]["overlaps"] == [] and result["summary"]["unsafe_deployed"] == 0
    run = result["run"]
    assert (
        len(run["load_start"]) == 3 and "commit" in run["git"] and run["resumed_replicates"] == []
    )
    on_disk = json.loads((tmp_path / "study.json").read_text())
    assert on_disk == json.loads(json.dumps(result))
    assert any("held-out ratio" in line for line in logged)


def test_study__unsafe_episodes_deployed_are_counted(tmp_path: Path) -> None:
    result = run_study(
        _study(replicates=2),
        tmp_path,
        AnalyticRunner(unsafe=0.1),
        COORDS,
        progress=False,
        log=lambda _: None,
    )
    for r in result["replicates"]:
        u = r["unsafe_deployed"]
        # perturbed batch episodes and refused candidates beyond z_g 0.1 collide
        assert u["episodes"] == u["collided"] > 0 and u["not_docked"] == 0
        assert COORDS.to_normalized(np.array(r["theta_final"]))[G] <= 0.1
        assert r["details"]["refusals"] > 0
        assert r["heldout"]["final"]["unsafe"]["episodes"] == 0
    assert result["summary"]["unsafe_deployed"] == sum(
        r["unsafe_deployed"]["episodes"] for r in result["replicates"]
    )


def _kill_after_replicate_0(study: StudyConfig, out: Path) -> None:
    """Run ``study`` into ``out`` and stop it (as a kill would) once replicate 0 is written."""

    def stop_after_first(i: int) -> None:
        if i == 0:
            raise Stop("killed after replicate 0")

    with pytest.raises(Stop):
        run_study(
            study,
            out,
            AnalyticRunner(),
            COORDS,
            progress=False,
            after_replicate=stop_after_first,
            log=lambda _: None,
        )


def test_study__resume_after_a_kill_between_replicates(tmp_path: Path) -> None:
    study = _study()
    whole = run_study(
        study, tmp_path / "whole", AnalyticRunner(), COORDS, progress=False, log=lambda _: None
    )

    out = tmp_path / "resumed"
    _kill_after_replicate_0(study, out)
    assert replicate_path(out, 0).is_file() and not replicate_path(out, 1).is_file()
    assert not (out / "study.json").exists()
    second = AnalyticRunner()
    logged: list[str] = []
    resumed = run_study(study, out, second, COORDS, progress=False, log=logged.append)
    assert "resuming: replicate(s) [0] finished earlier, skipped" in logged
    first_eval = set(evaluation_seeds(0, 2))
    assert not first_eval & {s.seed for s in second.specs}  # replicate 0 did not run again
    assert resumed["run"]["resumed_replicates"] == [0]
    assert _results(resumed) == _results(whole)


def test_study__one_written_before_the_step_fields_were_removed_resumes(tmp_path: Path) -> None:
    study = _study(replicates=2)
    out = tmp_path / "before"

    _kill_after_replicate_0(study, out)
    # the replicate as the version before wrote it: LearnerConfig with its test-only step
    path = replicate_path(out, 0)
    saved = json.loads(path.read_text(encoding="utf-8"))
    saved["definition"]["config"]["learner"]["learning"].update(
        learning_rate=0.001,
        trust_region=None,
        max_relative_change=None,
        relative_change_floor=1.0,
        theta_lower=[float(v) for v in THETA_LOWER],
        theta_upper=[float(v) for v in THETA_UPPER],
        allow_mixed_theta_versions=False,
    )
    path.write_text(json.dumps(saved), encoding="utf-8")
    logged: list[str] = []
    resumed = run_study(study, out, AnalyticRunner(), COORDS, progress=False, log=logged.append)
    assert "resuming: replicate(s) [0] finished earlier, skipped" in logged
    assert resumed["run"]["resumed_replicates"] == [0]
    assert "learning_rate" not in resumed["definition"]["config"]["learner"]["learning"]


def test_study__a_replicate_killed_mid_run_runs_again(tmp_path: Path) -> None:
    study = _study()
    whole = run_study(
        study, tmp_path / "whole", AnalyticRunner(), COORDS, progress=False, log=lambda _: None
    )
    out = tmp_path / "killed"
    per_replicate_calls = 1 + 3 * 2 + 2  # initial, per update batch + candidate, held-out x2
    with pytest.raises(Stop):
        run_study(
            study,
            out,
            AnalyticRunner(fail_at=per_replicate_calls + 3),
            COORDS,
            progress=False,
            log=lambda _: None,
        )
    assert replicate_path(out, 0).is_file() and not replicate_path(out, 1).is_file()
    assert not list(out.glob(".*.tmp"))  # the atomic write left nothing behind
    resumed = run_study(study, out, AnalyticRunner(), COORDS, progress=False, log=lambda _: None)
    assert _results(resumed) == _results(whole)


def test_study__another_definition_in_the_folder_is_refused(tmp_path: Path) -> None:
    run_study(
        _study(replicates=1), tmp_path, AnalyticRunner(), COORDS, progress=False, log=lambda _: None
    )
    with pytest.raises(ValueError, match="another study"):
        run_study(
            _study(replicates=1, heldout_episodes=5),
            tmp_path,
            AnalyticRunner(),
            COORDS,
            progress=False,
            log=lambda _: None,
        )


def test_study_definition__the_nodes_filter_only_when_on() -> None:
    learner = LearnerNodeConfig(updates=2)
    off = StudyConfig(learner=learner).definition(None)["config"]["learner"]
    assert "refuse_worse" not in off and "worse_z" not in off  # studies before it: same identity
    on = dataclasses.replace(learner, refuse_worse=True, worse_z=2.0)
    filtered = StudyConfig(learner=on).definition(None)["config"]["learner"]
    assert (filtered["refuse_worse"], filtered["worse_z"]) == (True, 2.0)
    exp = StudyConfig(learner=on).experiment_config(0, COORDS)
    assert (exp.refuse_worse, exp.worse_z) == (True, 2.0)
    assert "step_rule" not in off  # the trust region: the identity of the studies before it
    paper = dataclasses.replace(learner, step_rule="paper")
    assert StudyConfig(learner=paper).definition(None)["config"]["learner"]["step_rule"] == "paper"
    assert StudyConfig(learner=paper).experiment_config(0, COORDS).step.rule == "paper"


def test_study_config__validation() -> None:
    with pytest.raises(ValueError, match="method"):
        StudyConfig(method="magic")
    with pytest.raises(ValueError, match="replicates"):
        StudyConfig(replicates=0)
    with pytest.raises(ValueError, match="heldout"):
        StudyConfig(heldout_episodes=0)
    with pytest.raises(ValueError, match="budget"):
        StudyConfig(method="random_search", budget=3)
    paper = StudyConfig(learner=LearnerNodeConfig(updates=13))
    assert paper.nominal_learner_budget() == 4 + 13 * (12 + 4) == paper.episode_budget()


def test_study_cli__bad_arguments_fail_clearly(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["--replicates", "2"])  # --out missing
    assert "--out" in capsys.readouterr().err


# --- baselines -------------------------------------------------------------------------
E = 2


def _ctx(budget: int, **kw) -> MethodContext:
    learner = LearnerNodeConfig(updates=3, perturbation_pairs=3, evaluation_episodes=E)
    study = StudyConfig(method="random_search", budget=budget, learner=learner, **kw)
    return MethodContext(study, 4, COORDS, evaluation_seeds(4, E))


def _j(theta: np.ndarray) -> float:
    return float(np.mean([AnalyticRunner.cost(theta, s) for s in evaluation_seeds(4, E)]))


@pytest.mark.parametrize("method", [theta_g_line, random_search, cma_es])
def test_baseline__lowers_a_quadratic_within_the_budget_exactly(method) -> None:
    if method is cma_es:
        pytest.importorskip("cma", reason="CMA-ES needs the cma package (requirements.txt)")
    runner = RecordingRunner(AnalyticRunner(), budget=61)
    res = method(runner, THETA_0.copy(), _ctx(61))
    assert runner.used == 60  # 30 candidates of 2 episodes; the odd episode left unused
    assert res.details["candidates"] == 30
    assert _j(res.theta) < _j(THETA_0) - 10.0  # J(theta_0) - J* = 50 on this bowl
    assert res.details["best_J_evaluation"] == pytest.approx(_j(res.theta))
    if method is theta_g_line:  # theta_g alone moved, to the grid point nearest z_g* = 1
        moved = np.flatnonzero(res.theta != THETA_0)
        assert moved.tolist() == [G]
        assert COORDS.to_normalized(res.theta)[G] == pytest.approx(TARGET[G], abs=0.06)


@pytest.mark.parametrize("method", [theta_g_line, random_search, cma_es])
def test_baseline__never_returns_an_unsafe_theta(method) -> None:
    if method is cma_es:
        pytest.importorskip("cma", reason="CMA-ES needs the cma package (requirements.txt)")
    runner = RecordingRunner(AnalyticRunner(unsafe=0.3), budget=40)
    res = method(runner, THETA_0.copy(), _ctx(40))
    assert COORDS.to_normalized(res.theta)[G] <= 0.3
    assert runner.used == 40


def test_baselines__in_the_study_with_the_held_out_protocol(tmp_path: Path) -> None:
    pytest.importorskip("cma", reason="CMA-ES needs the cma package (requirements.txt)")
    learner = LearnerNodeConfig(updates=3, perturbation_pairs=3, evaluation_episodes=E)
    budget = StudyConfig(learner=learner).nominal_learner_budget()
    for name in ("theta_g_line", "random_search", "cma_es"):
        study = StudyConfig(method=name, replicates=2, heldout_episodes=3, learner=learner)
        result = run_study(
            study, tmp_path / name, AnalyticRunner(), COORDS, progress=False, log=lambda _: None
        )
        for r in result["replicates"]:
            assert r["budget"] == budget == 26 and r["episodes_used"] == 26
            assert r["ratio"] < 1.0 and len(r["heldout_seeds"]) == 3
            assert not set(r["heldout_seeds"]) & set(r["evaluation_seeds"])
        assert result["summary"]["ratio"]["n"] == 2
