"""What a long run shows over time: memory per process, step wall time per window, drift.

Pure numpy (``scripts/soak.py`` samples the processes and draws the figure): RSS samples per
process, taken every few seconds of wall time, and the simulator's wall time per control step.
"""

from dataclasses import dataclass

import numpy as np

SETTLE_S = 60.0         # [s wall] memory growth is measured after the first minute


@dataclass(frozen=True)
class MemoryGrowth:
    """One process's RSS after the first minute: its value then, its peak after, the growth."""

    process: str
    rss_at_settle_mb: float
    rss_peak_after_mb: float
    rss_last_mb: float

    @property
    def growth(self) -> float:
        """Peak after the first minute over the value at it, minus 1 (0.05 = 5 % more)."""
        return self.rss_peak_after_mb / self.rss_at_settle_mb - 1.0


def memory_growth(wall_s: np.ndarray, rss_mb: np.ndarray, process: str,
                  settle_s: float = SETTLE_S) -> MemoryGrowth | None:
    """Growth of one process's RSS samples (``wall_s`` (T,), ``rss_mb`` (T,)) after
    ``settle_s``; None when it has no sample at or after it."""
    wall_s, rss_mb = np.asarray(wall_s, float), np.asarray(rss_mb, float)
    after = wall_s >= settle_s
    if not after.any():
        return None
    first = int(np.argmax(after))
    return MemoryGrowth(process, float(rss_mb[first]), float(rss_mb[first:].max()),
                        float(rss_mb[-1]))


@dataclass(frozen=True)
class StepWallWindows:
    """Per window of sim time: its start [s sim] and the step wall time's p50 and p99 [ms]."""

    start_s: np.ndarray
    p50_ms: np.ndarray
    p99_ms: np.ndarray

    def p99_drift(self) -> float:
        """Slope of a straight line through the windows' p99 over the run, as the change from
        the first window to the last relative to the median p99 (0.1 = rose by 10 %)."""
        if self.start_s.size < 3:
            return 0.0
        slope, _ = np.polyfit(self.start_s, self.p99_ms, 1)
        span = self.start_s[-1] - self.start_s[0]
        return float(slope * span / np.median(self.p99_ms))


def step_wall_windows(step_wall_s: np.ndarray, period_s: float, window_s: float
                      ) -> StepWallWindows:
    """p50/p99 of the wall time per control step (``step_wall_s`` (K,), of steps 1..K) over
    windows of ``window_s`` of sim time (a last partial window is left out unless it is the
    only one)."""
    step_wall_s = np.asarray(step_wall_s, float)
    per = max(1, int(round(window_s / period_s)))
    n = max(1, step_wall_s.size // per)
    starts, p50, p99 = [], [], []
    for w in range(n):
        chunk = step_wall_s[w * per:(w + 1) * per]
        if chunk.size == 0:
            break
        starts.append(w * per * period_s)
        p50.append(np.percentile(chunk, 50) * 1e3)
        p99.append(np.percentile(chunk, 99) * 1e3)
    return StepWallWindows(np.asarray(starts), np.asarray(p50), np.asarray(p99))
