"""The benchmarks' one figure of a timing: its median, 99th percentile and mean."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Percentiles:
    """Median, 99th percentile and mean of a timing, ms (the mean counts the rare long ones in full: what a
    periodic load costs on average)."""

    median_ms: float
    p99_ms: float
    mean_ms: float

    @staticmethod
    def of(seconds: np.ndarray | list[float]) -> Percentiles:
        ms = np.asarray(seconds, float) * 1e3
        if ms.size == 0:
            raise ValueError("no samples to take percentiles of")
        return Percentiles(float(np.median(ms)), float(np.percentile(ms, 99)), float(ms.mean()))

    def to_json(self) -> dict[str, float]:
        return {"p50": round(self.median_ms, 4), "p99": round(self.p99_ms, 4), "mean": round(self.mean_ms, 4)}

    def __str__(self) -> str:
        return f"median {self.median_ms:.3f} ms, p99 {self.p99_ms:.3f} ms"
