"""The Nussbaum function and the initial values docs/design.md 1.6 chooses."""

import numpy as np
import pytest

from quav_controller.nussbaum import nussbaum, nussbaum_slope


def test_values_and_slope():
    s = np.linspace(-10, 10, 2001)
    np.testing.assert_allclose(nussbaum(s), s ** 2 * np.cos(s))
    h = 1e-6
    numeric = (nussbaum(s + h) - nussbaum(s - h)) / (2 * h)
    np.testing.assert_allclose(nussbaum_slope(s), numeric, rtol=1e-6, atol=1e-6)


def test_nussbaum_property_running_average_is_unbounded_both_ways():
    """sup and inf of (1/s) int_0^s Y grow without bound (Definition 1)."""
    s = np.linspace(0.0, 400.0, 400001)
    integral = np.concatenate(([0.0], np.cumsum(0.5 * (nussbaum(s[1:]) + nussbaum(s[:-1]))
                                                * np.diff(s))))
    avg = integral[1:] / s[1:]   # ~ s sin(s): swings grow linearly both ways
    half = avg.size // 2
    assert avg.max() > 350.0 and avg.min() < -350.0
    assert avg[:half].max() < 210.0 and avg[:half].min() > -210.0


def test_first_lobe_cannot_hold_hover():
    s = np.linspace(-np.pi / 2, np.pi / 2, 10001)
    assert nussbaum(s).max() == pytest.approx(0.55, abs=0.01)


@pytest.mark.parametrize('start', [-4.756601769629111, 7.837702110928064])
def test_paper_start_is_unit_gain_on_descending_branch(paper, start):
    assert nussbaum(np.array(start)) == pytest.approx(1.0, abs=1e-12)
    assert nussbaum_slope(np.array(start)) < 0.0
    assert paper.controller.nussbaum.xi0[0] == pytest.approx(-4.756601769629111)
