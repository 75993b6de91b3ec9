"""The study's statistics on known draws: mean, sample SD and the Student-t interval."""

from __future__ import annotations

import math

import pytest

from asv_learner.study_stats import summarize


def test_summarize__three_known_draws() -> None:
    s = summarize([0.8, 0.9, 1.0])
    assert s.n == 3 and s.mean == pytest.approx(0.9, abs=1e-15)
    assert s.sd == pytest.approx(0.1, abs=1e-15)
    assert s.t_quantile == pytest.approx(4.302653, abs=1e-6)  # t_{0.975, 2} (tables: 4.303)
    half = s.t_quantile * 0.1 / math.sqrt(3)
    assert (s.low, s.high) == pytest.approx((0.9 - half, 0.9 + half), abs=1e-15)
    assert s.high - s.low == pytest.approx(2 * 0.248414, abs=1e-6)
    d = s.to_dict()
    assert d["interval"] == [s.low, s.high] and d["method"] == "t" and d["confidence"] == 0.95
    assert "[0.652, 1.148]" in s.text()


def test_summarize__five_draws_and_other_confidence() -> None:
    s = summarize([0.7, 0.75, 0.8, 0.85, 0.9])
    assert s.mean == pytest.approx(0.8) and s.sd == pytest.approx(math.sqrt(0.025 / 4))
    assert s.t_quantile == pytest.approx(2.776445, abs=1e-6)  # t_{0.975, 4}
    assert s.high - s.mean == pytest.approx(2.776445 * math.sqrt(0.00625 / 5), abs=1e-6)
    wider = summarize([0.7, 0.75, 0.8, 0.85, 0.9], confidence=0.99)
    assert wider.t_quantile == pytest.approx(4.604095, abs=1e-6)  # t_{0.995, 4}
    assert wider.low < s.low and wider.high > s.high


def test_summarize__degenerate_and_bad_input() -> None:
    one = summarize([0.8])
    assert one.mean == 0.8 and math.isnan(one.sd) and math.isnan(one.low)
    assert one.to_dict()["interval"] == [None, None] and "no interval" in one.text()
    assert summarize([]).n == 0
    same = summarize([0.5, 0.5])
    assert same.sd == 0.0 and same.low == same.high == 0.5
    with pytest.raises(ValueError, match="finite"):
        summarize([0.5, float("nan")])
    with pytest.raises(ValueError, match="confidence"):
        summarize([0.5, 0.6], confidence=1.0)
