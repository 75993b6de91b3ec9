"""Checkpoint: atomic JSON save, round trip, and clear errors on bad files."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from asv_learner.checkpoint import Checkpoint, CheckpointError, load_checkpoint, save_checkpoint


def sample() -> Checkpoint:
    return Checkpoint(
        theta=tuple(np.linspace(0.1, 1.4, 14)),
        update_index=2,
        history=(
            {"update_index": 1, "gradient": np.arange(3.0), "cond": math.inf, "ok": True},
            {"update_index": 2, "gradient_norm": np.float64(0.25), "n": np.int64(7)},
        ),
        metadata={"config": {"gamma": 1.0}},
    )


def test_round_trip__theta_bit_exact_and_history_plain_json(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "checkpoint.json"
    save_checkpoint(path, sample())
    loaded = load_checkpoint(path, expected_theta_size=14)
    assert loaded.theta == sample().theta  # bit-exact floats through JSON
    assert loaded.update_index == 2
    assert loaded.history[0]["gradient"] == [0.0, 1.0, 2.0]
    assert loaded.history[0]["cond"] == "inf"  # strict JSON: non-finite stored as text
    assert loaded.history[1] == {"update_index": 2, "gradient_norm": 0.25, "n": 7}
    assert loaded.metadata == {"config": {"gamma": 1.0}}
    json.loads(path.read_text())  # strict JSON parser accepts it
    assert [p.name for p in path.parent.iterdir()] == ["checkpoint.json"]  # no temp left


def test_save__replaces_atomically_and_leaves_no_temp_on_failure(tmp_path: Path) -> None:
    path = tmp_path / "checkpoint.json"
    save_checkpoint(path, sample())
    before = path.read_text()
    bad = Checkpoint(theta=(1.0,), update_index=0, history=({"x": object()},))
    with pytest.raises(CheckpointError, match=r"history\[0\]\.x"):
        save_checkpoint(path, bad)
    assert path.read_text() == before
    assert sorted(os.listdir(tmp_path)) == ["checkpoint.json"]
    save_checkpoint(path, Checkpoint(theta=(2.0,), update_index=1))
    assert load_checkpoint(path).theta == (2.0,)


@pytest.mark.parametrize(
    "content, message",
    [
        ('{"format": "asv_learner.checkpoint", "version": 1, "theta": [1.0', "invalid JSON"),
        ("[]", "not a JSON object"),
        ('{"format": "other", "version": 1}', "format"),
        ('{"format": "asv_learner.checkpoint", "version": 9}', "version"),
        ('{"format": "asv_learner.checkpoint", "version": 1, "theta": [1.0]}', "missing"),
        (
            '{"format": "asv_learner.checkpoint", "version": 1, "theta": ["a"], '
            '"update_index": 0, "history": []}',
            "theta",
        ),
        (
            '{"format": "asv_learner.checkpoint", "version": 1, "theta": [1.0], '
            '"update_index": -1, "history": []}',
            "update_index",
        ),
        (
            '{"format": "asv_learner.checkpoint", "version": 1, "theta": [1.0], '
            '"update_index": 0, "history": [3]}',
            r"history\[0\]",
        ),
        (
            '{"format": "asv_learner.checkpoint", "version": 1, "theta": [NaN], '
            '"update_index": 0, "history": []}',
            "finite",
        ),
    ],
)
def test_load__corrupt_file__clear_error(tmp_path: Path, content: str, message: str) -> None:
    path = tmp_path / "checkpoint.json"
    path.write_text(content)
    with pytest.raises(CheckpointError, match=message) as info:
        load_checkpoint(path)
    assert str(path) in str(info.value)


def test_load__missing_file_and_wrong_size(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="no checkpoint file"):
        load_checkpoint(tmp_path / "none.json")
    path = tmp_path / "c.json"
    save_checkpoint(path, sample())
    with pytest.raises(CheckpointError, match="expected 5"):
        load_checkpoint(path, expected_theta_size=5)


def test_checkpoint__validates_on_construction() -> None:
    with pytest.raises(CheckpointError, match="theta"):
        Checkpoint(theta=(), update_index=0)
    with pytest.raises(CheckpointError, match="theta"):
        Checkpoint(theta=(math.nan,), update_index=0)
    with pytest.raises(CheckpointError, match="update_index"):
        Checkpoint(theta=(1.0,), update_index=True)  # type: ignore[arg-type]
