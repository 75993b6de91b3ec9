"""asv_learner.evaluate: a run's theta against theta_0 on held-out seeds (ROS-free)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from asv_learner.checkpoint import Checkpoint, save_checkpoint
from asv_learner.evaluate import main
from asv_learner.experiment import evaluation_seeds, heldout_seeds
from asv_learner.seeds import episode_seed
from asv_mpc_controller.theta import THETA_0


@pytest.mark.slow
def test_evaluate__a_run_folder_on_held_out_seeds(tmp_path, capsys) -> None:
    run = tmp_path / "run"
    (run / "inputs").mkdir(parents=True)
    scenario = run / "inputs" / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"step_cap": 12}))
    theta = THETA_0.copy()
    theta[-1] = 0.7
    save_checkpoint(run / "checkpoint.json", Checkpoint(theta=tuple(theta), update_index=3))
    params = {
        "asv_learner": {"ros__parameters": {"seed": 9}},
        "asv_simulator": {"ros__parameters": {"scenario_file": "inputs/scenario.yaml"}},
    }
    (run / "config.yaml").write_text(yaml.safe_dump(params))
    out_json = tmp_path / "heldout.json"
    assert main([str(run), "--seeds", "2", "--workers", "1", "--json", str(out_json)]) == 0
    text = capsys.readouterr().out
    assert "held-out seeds" in text and "J(learned) / J(theta_0)" in text
    doc = json.loads(out_json.read_text())
    assert doc["seeds"] == list(heldout_seeds(9, 2))
    # held-out seeds are neither evaluation nor training seeds of that run
    used = set(evaluation_seeds(9, 8)) | {
        episode_seed(9, u, i) for u in range(1, 14) for i in range(20)
    }
    assert not set(doc["seeds"]) & used
    for side in ("theta_0", "final"):
        assert len(doc[side]["J"]) == 2 and doc[side]["safe"] is False  # 12 steps: not docked
    assert np.isclose(doc["ratio"], doc["final"]["J_mean"] / doc["theta_0"]["J_mean"])


def test_evaluate__needs_a_run_or_a_theta(tmp_path, capsys) -> None:
    assert main([str(tmp_path / "missing")]) == 2
    assert "asv_learner.evaluate" in capsys.readouterr().err
