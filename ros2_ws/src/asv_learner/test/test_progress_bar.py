"""Progress of the ROS-free tools (``asv_learner.progress_bar``): the runners report each
finished episode (``on_episode``; ParallelRunner in the order they finish, results still in
the order of the specs), the bar goes to stderr with the episodes' J, ``--no-progress``
prints nothing, and stdout is the same either way."""

from __future__ import annotations

import io
from types import SimpleNamespace

import pytest
import yaml

from asv_learner import evaluate
from asv_learner.progress_bar import counting_bar, episode_progress
from asv_learner.rollout import ClosedLoopRunner, EpisodeSpec, ParallelRunner, RolloutSetup
from asv_mpc_controller.theta import THETA_0

STEP_CAP = 12


class FakeRunner:
    """A runner that calls ``on_episode`` as the real ones do."""

    def __init__(self) -> None:
        self.on_episode = None

    def run_many(self, specs: list) -> list:
        out = []
        for i, _ in enumerate(specs):
            out.append(SimpleNamespace(cost=100.0 + i, docked=i % 2 == 0))
            if self.on_episode is not None:
                self.on_episode(out[-1])
        return out


def test_episode_progress__counts_each_episode_on_the_stream_and_restores_the_runner():
    runner, stream = FakeRunner(), io.StringIO()
    with episode_progress(runner, 3, "held-out", stream=stream) as bar:
        runner.run_many([0, 1, 2])
        assert bar.n == 3
    assert runner.on_episode is None  # the runner as it was
    text = stream.getvalue()
    assert "held-out" in text and "3/3" in text and "J 102.0, docked 2" in text


def test_progress__disabled__prints_nothing():
    runner, stream = FakeRunner(), io.StringIO()
    with episode_progress(runner, 3, "held-out", stream=stream, enabled=False):
        runner.run_many([0, 1, 2])
    with counting_bar(2, "reading episodes", "file", stream=stream, enabled=False) as bar:
        bar.update(2)
    assert stream.getvalue() == ""


def _specs(n: int) -> list[EpisodeSpec]:
    return [EpisodeSpec(tuple(THETA_0), seed, tag=f"seed {seed}") for seed in range(n)]


@pytest.mark.slow
def test_parallel_runner__reports_every_episode_results_in_spec_order():
    setup = RolloutSetup(scenario_overrides=(("step_cap", STEP_CAP),))
    seen: list = []
    with ParallelRunner(setup, workers=2) as runner:
        runner.on_episode = seen.append
        outcomes = runner.run_many(_specs(3))
    assert [o.spec.seed for o in outcomes] == [0, 1, 2]
    assert sorted(o.spec.seed for o in seen) == [0, 1, 2]
    local = ClosedLoopRunner(setup)
    local_seen: list = []
    local.on_episode = local_seen.append
    assert [o.cost for o in local.run_many(_specs(3))] == [o.cost for o in outcomes]
    assert [o.spec.seed for o in local_seen] == [0, 1, 2]


def test_evaluate_cli__a_bar_on_stderr__none_with_no_progress(tmp_path, capsys):
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"step_cap": STEP_CAP}))
    argv = ["--theta", *map(str, THETA_0), "--seeds", "1", "--workers", "1"]
    argv += ["--scenario", str(scenario)]
    assert evaluate.main(argv) == 0
    with_bar = capsys.readouterr()
    assert "held-out theta_0 and learned" in with_bar.err and "2/2" in with_bar.err
    assert evaluate.main([*argv, "--no-progress"]) == 0
    without = capsys.readouterr()
    assert without.err == "" and without.out == with_bar.out and "held-out" in without.out
