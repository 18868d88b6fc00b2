"""The blended reference of controller.reference_shaping: a start at the initial state, the
circle from blend_s on, derivatives that are those of its position."""

import numpy as np
import pytest

from quav_controller.reference import BlendedReference, make_reference, smoothstep5
from quav_core.config import load_scenario

from conftest import PAPER_YAML


def _blended(blend_s=2.0):
    sc = load_scenario(PAPER_YAML, [f'controller.reference_shaping.blend_s={blend_s}'])
    return sc, make_reference(sc)


def test_off_by_default_is_the_circle():
    sc = load_scenario(PAPER_YAML)
    assert not isinstance(make_reference(sc), BlendedReference)


def test_starts_at_the_initial_state_at_rest():
    sc, ref = _blended()
    pos, vel, acc = ref.at(0.0)
    np.testing.assert_array_equal(pos, [a.initial.position_w_m for a in sc.agents])
    np.testing.assert_allclose(vel, 0.0, atol=1e-15)
    np.testing.assert_allclose(acc, 0.0, atol=1e-15)
    np.testing.assert_array_equal(ref.yaw_at(0.0), [a.initial.euler_rad[2] for a in sc.agents])


def test_is_the_circle_from_blend_s_on():
    sc, ref = _blended()
    for t in (2.0, 2.5, 30.0):
        for got, want in zip(ref.at(t), ref.circle.at(t)):
            np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(ref.yaw_at(t), ref.circle.yaw_rad)


@pytest.mark.parametrize('t', [0.3, 1.0, 1.7])
def test_derivatives_are_those_of_the_position(t):
    _, ref = _blended()
    dt = 1e-5
    (p0, v0, _), (p1, v1, a1), (p2, v2, _) = ref.at(t - dt), ref.at(t), ref.at(t + dt)
    np.testing.assert_allclose((p2 - p0) / (2 * dt), v1, atol=1e-7)
    np.testing.assert_allclose((v2 - v0) / (2 * dt), a1, atol=1e-6)


def test_smoothstep_ends():
    assert smoothstep5(0.0) == (0.0, 0.0, 0.0)
    assert smoothstep5(1.0) == (1.0, 0.0, 0.0)
    assert smoothstep5(0.5)[0] == pytest.approx(0.5)
