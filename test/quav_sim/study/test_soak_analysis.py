"""The soak's statistics: memory growth after the first minute, step wall per window, drift."""

import numpy as np
import pytest

from quav_sim.study.soak_analysis import memory_growth, step_wall_windows


def test_memory_growth_after_the_first_minute():
    t = np.arange(0.0, 600.0, 5.0)
    rss = np.where(t < 60.0, 20.0 + t, 100.0)        # start-up growth, then flat
    rss[-10] = 108.0                                   # one peak
    g = memory_growth(t, rss, 'simulator')
    assert g.rss_at_settle_mb == 100.0 and g.rss_peak_after_mb == 108.0
    assert g.growth == pytest.approx(0.08)
    assert memory_growth(t[:5], rss[:5], 'short') is None


def test_step_wall_windows_and_drift():
    period_s, n = 0.001, 300_000                      # 300 s of steps
    rng = np.random.default_rng(1)
    flat = rng.exponential(0.5e-3, n)
    w = step_wall_windows(flat, period_s, 30.0)
    assert w.start_s.tolist() == [30.0 * k for k in range(10)]
    assert np.all(w.p99_ms > w.p50_ms)
    assert abs(w.p99_drift()) < 0.05
    rising = flat * np.linspace(1.0, 1.5, n)
    assert step_wall_windows(rising, period_s, 30.0).p99_drift() == pytest.approx(0.45, abs=0.1)
