"""Statistics of a replicated study (asv_learner.study): mean, SD and a Student-t interval.

Pure: no file, no clock, no random numbers. The interval is the two-sided t interval of the
mean, mean +- t_{1 - alpha/2, n - 1} SD / sqrt(n), with the sample SD (ddof 1); it needs at
least two values (one value has no spread: SD and interval are NaN then).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from scipy import stats

DEFAULT_CONFIDENCE = 0.95


@dataclass(frozen=True)
class Summary:
    """Mean, SD and the t interval of ``n`` values at ``confidence``."""

    n: int
    mean: float
    sd: float
    low: float
    high: float
    confidence: float = DEFAULT_CONFIDENCE
    t_quantile: float = float("nan")

    def to_dict(self) -> dict[str, Any]:
        def num(v: float) -> float | None:
            return None if math.isnan(v) else v

        return {
            "n": self.n,
            "mean": num(self.mean),
            "sd": num(self.sd),
            "interval": [num(self.low), num(self.high)],
            "confidence": self.confidence,
            "t_quantile": num(self.t_quantile),
            "method": "t",
        }

    def text(self, digits: int = 3) -> str:
        if self.n == 0:
            return "no values"
        if self.n == 1:
            return f"{self.mean:.{digits}f} (n = 1: no interval)"
        pct = round(100 * self.confidence)
        return (
            f"{self.mean:.{digits}f} +- SD {self.sd:.{digits}f}, {pct} % t interval "
            f"[{self.low:.{digits}f}, {self.high:.{digits}f}] (n = {self.n})"
        )


def summarize(values: Sequence[float], confidence: float = DEFAULT_CONFIDENCE) -> Summary:
    """Mean, sample SD (ddof 1) and the two-sided t interval of the mean of ``values``."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence: must be in (0, 1), got {confidence}")
    xs = [float(v) for v in values]
    if not all(math.isfinite(v) for v in xs):
        raise ValueError(f"summarize: values must be finite, got {xs}")
    n = len(xs)
    nan = float("nan")
    if n == 0:
        return Summary(0, nan, nan, nan, nan, confidence)
    mean = math.fsum(xs) / n
    if n == 1:
        return Summary(1, mean, nan, nan, nan, confidence)
    sd = math.sqrt(math.fsum((v - mean) ** 2 for v in xs) / (n - 1))
    q = float(stats.t.ppf(0.5 + confidence / 2.0, n - 1))
    half = q * sd / math.sqrt(n)
    return Summary(n, mean, sd, mean - half, mean + half, confidence, q)


__all__ = ["DEFAULT_CONFIDENCE", "Summary", "summarize"]
