"""The report's summary as types: totals counted from the metrics, the JSON keys of
summary.json, non-finite floats and numpy scalars made JSON-safe."""

from __future__ import annotations

import json
import math

import numpy as np

from asv_bringup.report_summary import RunInfo, RunSummary, Totals, finite

KEYS = [
    "run",
    "config",
    "updates",
    "learning_curve",
    "episodes",
    "final_episode",
    "totals",
    "workers",
    "recording",
    "files",
    "checkpoint",
    "software",
    "problems",
]


def _metric(success: bool, outside: int) -> dict:
    return {
        "success": success,
        "truncated": not success,
        "collision": False,
        "solver_failures": 1,
        "sensitivity_invalid": 0,
        "docking_steps_outside_S": outside,
        "state_steps": {"missing": 0, "duplicated": 1},
        "messages": {"/vessel_state": 10},
    }


def test_totals__counted_from_the_episode_metrics_and_the_updates():
    metrics = [_metric(True, 0), _metric(False, 3)]
    updates = [{"transitions_used": 7, "transitions_excluded": 1, "J_consistent": True}]
    t = Totals.of(metrics, updates, {"learning_update": 1})
    assert (t.episodes, t.updates, t.docked, t.truncated) == (2, 1, 1, 1)
    assert (t.solver_failures, t.docking_steps_outside_S, t.state_steps_duplicated) == (2, 3, 2)
    assert (t.transitions_used, t.transitions_excluded, t.J_consistent) == (7, 1, True)
    assert t.messages == {"/vessel_state": 20, "learning_update": 1}
    bad = [{**updates[0], "J_consistent": False}]
    assert Totals.of(metrics, updates + bad, {}).J_consistent is False


def test_run_summary__to_dict_is_the_json_of_summary_json():
    s = RunSummary(
        run=RunInfo.of("/runs/x", {"status": "completed", "wall_time_s": 1.5, "other": 1}),
        config={"updates": 1},
        updates=[],
        learning_curve={"J": [float("nan"), np.float64(2.0)]},
        episodes=[],
        final_episode=None,
        totals=Totals.of([], [], {}),
        workers={},
        recording=None,
        files={},
        checkpoint=None,
        software={},
    )
    out = s.to_dict()
    assert list(out) == KEYS  # no figures key until figures were written
    assert out["run"]["status"] == "completed" and out["run"]["preset"] is None
    assert "other" not in out["run"]
    assert out["learning_curve"]["J"] == ["nan", 2.0]
    json.dumps(out, allow_nan=False)  # strictly valid JSON
    assert s.consistent
    s.problems.append("x.mcap: damaged")
    s.figures = ["figures/paths.png"]
    out = s.to_dict()
    assert not s.consistent and list(out) == [*KEYS, "figures"]


def test_finite__recurses_and_keeps_finite_values():
    value = {"a": [1.0, math.inf, (-math.inf, np.int64(3))], "b": np.float32(0.5), "c": "s"}
    assert finite(value) == {"a": [1.0, "inf", ["-inf", 3]], "b": 0.5, "c": "s"}
