"""Rotor model: allocation and its signs, saturation, motor lag, rotor fault schedule."""

import math

import numpy as np
import pytest

from quav_sim.world.rotors import (allocation_matrix, inverse_allocation, px4_rotor_index, RotorFault,
                             RotorFaultSchedule, RotorModel)

ARM_M, C_TAU_M, PERIOD_S = 0.25, 0.016, 1e-3
D_M = ARM_M / math.sqrt(2.0)
# PX4 rotors 1..4 written out independently of the module: body FLU positions (x, y) [m].
POSITIONS_B_M = {'x': [(D_M, -D_M), (-D_M, D_M), (D_M, D_M), (-D_M, -D_M)],
                 '+': [(0.0, -ARM_M), (0.0, ARM_M), (ARM_M, 0.0), (-ARM_M, 0.0)]}
CCW = [0, 1]                                  # 0-based indices of PX4 rotors 1 and 2
LEFT = {'x': [1, 2], '+': [1]}                # rear-left and front-left; left
FRONT = {'x': [0, 2], '+': [2]}               # front-right and front-left; front
LAYOUTS = ('x', '+')


def model(n=4, layout='x', max_thrust_n=None, tau_s=0.0) -> RotorModel:
    return RotorModel(n, layout, ARM_M, C_TAU_M, max_thrust_n, tau_s, PERIOD_S)


def wrench_of(layout: str, f: np.ndarray) -> np.ndarray:
    """[T, Mx, My, Mz] of rotor thrusts ``f`` from r x F and the rotor drag torques."""
    torque = np.zeros(3)
    for j, (x, y) in enumerate(POSITIONS_B_M[layout]):
        torque += np.cross([x, y, 0.0], [0.0, 0.0, f[j]])
        torque[2] += (-1.0 if j in CCW else 1.0) * C_TAU_M * f[j]   # CCW rotor: body torque CW
    return np.concatenate(([f.sum()], torque))


@pytest.mark.parametrize('layout', LAYOUTS)
def test_allocation_round_trip_and_physics(layout):
    b = allocation_matrix(layout, ARM_M, C_TAU_M)
    b_inv = inverse_allocation(layout, ARM_M, C_TAU_M)
    np.testing.assert_allclose(b @ b_inv, np.eye(4), atol=1e-14)
    np.testing.assert_allclose(b_inv @ b, np.eye(4), atol=1e-14)
    rng = np.random.default_rng(1)
    for f in rng.uniform(0.0, 5.0, (5, 4)):
        np.testing.assert_allclose(b @ f, wrench_of(layout, f), rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize('layout', LAYOUTS)
def test_allocation_signs(layout):
    b = allocation_matrix(layout, ARM_M, C_TAU_M)
    hover = np.full(4, 3.5)
    np.testing.assert_allclose(b @ hover, [14.0, 0.0, 0.0, 0.0], atol=1e-15)   # no torque

    def more_on(rotors):
        f = hover.copy()
        f[rotors] += 0.5
        return b @ f
    assert more_on(LEFT[layout])[1] > 0.0          # left side up: positive roll (FLU)
    assert more_on(FRONT[layout])[2] < 0.0         # nose up: negative pitch torque
    assert more_on(CCW)[3] < 0.0                   # CCW rotors: clockwise reaction (yaw < 0)
    right = [j for j in range(4) if POSITIONS_B_M[layout][j][1] < 0.0]
    rear = [j for j in range(4) if POSITIONS_B_M[layout][j][0] < 0.0]
    assert more_on(right)[1] < 0.0 and more_on(rear)[2] > 0.0 and more_on([2, 3])[3] > 0.0


@pytest.mark.parametrize('layout', LAYOUTS)
def test_hover_thrust_splits_equally(layout):
    np.testing.assert_allclose(inverse_allocation(layout, ARM_M, C_TAU_M) @ [14.0, 0, 0, 0],
                               np.full(4, 3.5), rtol=1e-15)


def test_allocation_rejects_bad_geometry():
    for args in (('h', ARM_M, C_TAU_M), ('x', 0.0, C_TAU_M), ('x', ARM_M, 0.0),
                 ('+', -1.0, C_TAU_M), ('x', ARM_M, math.nan)):
        with pytest.raises(ValueError):
            allocation_matrix(*args)


def test_px4_rotor_numbers_convert():
    assert [px4_rotor_index(k) for k in (1, 2, 3, 4)] == [0, 1, 2, 3]
    for bad in (0, 5, 1.5, True):
        with pytest.raises(ValueError, match='PX4'):
            px4_rotor_index(bad)


def random_wrench(n, rng, scale_nm=0.3):
    return rng.uniform(8.0, 20.0, n), rng.uniform(-scale_nm, scale_nm, (n, 3))


@pytest.mark.parametrize('layout', LAYOUTS)
def test_ideal_rotors_round_trip(layout):
    rng = np.random.default_rng(2)
    rotors = model(layout=layout)
    for k in range(20):
        thrust, torque = random_wrench(4, rng, scale_nm=2.0 if k % 2 else 0.3)
        t_out, m_out = rotors.step(k * PERIOD_S, thrust, torque, None)
        assert t_out.shape == (4,) and m_out.shape == (4, 3)
        assert t_out.flags.c_contiguous and m_out.flags.c_contiguous
        np.testing.assert_allclose(t_out, thrust, rtol=1e-12)
        np.testing.assert_allclose(m_out, torque, rtol=1e-12)
    assert not rotors.saturated.any()
    # Large torques need negative rotor thrusts: an unlimited rotor gives them.
    t_out, m_out = rotors.step(1.0, np.array([1.0] * 4), np.full((4, 3), 1.0))
    assert (rotors.rotor_thrust_n < 0.0).any()
    np.testing.assert_allclose(m_out, 1.0, rtol=1e-12)


@pytest.mark.parametrize('layout', LAYOUTS)
def test_uniform_loss_scales_the_wrench(layout):
    lam = 0.37
    faults = RotorFaultSchedule(4, [RotorFault(2, r, 'loss', lam, 'step', 5.0)
                                    for r in range(4)])
    rotors = model(layout=layout)
    thrust, torque = random_wrench(4, np.random.default_rng(3))
    t_out, m_out = rotors.step(5.0, thrust, torque, faults)
    scale = np.array([1.0, 1.0, lam, 1.0])
    np.testing.assert_allclose(t_out, scale * thrust, rtol=1e-12)
    np.testing.assert_allclose(m_out, scale[:, None] * torque, rtol=1e-12)


def test_saturation_clips_and_flags():
    rotors = model(n=2, max_thrust_n=5.0)
    b = rotors.allocation
    f_cmd = np.array([[6.0, -1.0, 3.0, 2.0], [3.0, 3.0, 3.0, 3.0]])
    wrench = f_cmd @ b.T
    t_out, m_out = rotors.step(0.0, wrench[:, 0], wrench[:, 1:])
    np.testing.assert_allclose(rotors.rotor_thrust_n, [[5.0, 0.0, 3.0, 2.0], [3.0] * 4],
                               atol=1e-12)
    assert rotors.saturated.tolist() == [[True, True, False, False], [False] * 4]
    np.testing.assert_allclose(np.column_stack((t_out, m_out)), rotors.rotor_thrust_n @ b.T,
                               atol=1e-12)
    rotors.step(PERIOD_S, wrench[1:].repeat(2, 0)[:, 0], wrench[1:].repeat(2, 0)[:, 1:])
    assert not rotors.saturated.any()                     # flags are per step


def test_motor_lag_is_the_exact_first_order_response():
    tau_s = 0.05
    rotors = model(n=1, tau_s=tau_s)
    hover, high = 3.0, 4.0
    zero = np.zeros((1, 3))
    rotors.step(0.0, np.array([4 * hover]), zero)
    np.testing.assert_allclose(rotors.rotor_thrust_n, hover, rtol=1e-14)   # no transient
    fraction, expected = [], []
    f = hover
    for k in range(1, 201):
        rotors.step(k * PERIOD_S, np.array([4 * high]), zero)
        f = high + (f - high) * math.exp(-PERIOD_S / tau_s)
        np.testing.assert_allclose(rotors.rotor_thrust_n, f, rtol=1e-13)
        fraction.append((rotors.rotor_thrust_n[0, 0] - hover) / (high - hover))
        expected.append(1.0 - math.exp(-k * PERIOD_S / tau_s))
    np.testing.assert_allclose(fraction, expected, rtol=1e-12)
    m = round(tau_s / PERIOD_S)                        # after tau: 1 - 1/e
    assert fraction[m - 1] == pytest.approx(1.0 - math.exp(-1.0), rel=1e-12)
    assert fraction[m - 2] < 1.0 - math.exp(-1.0) < fraction[m]
    rotors.reset()
    rotors.step(1.0, np.array([4 * hover]), zero)
    np.testing.assert_allclose(rotors.rotor_thrust_n, hover, rtol=1e-14)


def test_lag_acts_on_saturated_commands():
    rotors = model(n=1, max_thrust_n=5.0, tau_s=0.02)
    zero = np.zeros((1, 3))
    rotors.step(0.0, np.array([8.0]), zero)
    rotors.step(PERIOD_S, np.array([40.0]), zero)      # 10 N per rotor, clipped to 5 N
    decay = math.exp(-PERIOD_S / 0.02)
    np.testing.assert_allclose(rotors.rotor_thrust_n, 5.0 + (2.0 - 5.0) * decay, rtol=1e-14)
    assert rotors.saturated.all()


F_N, LAMBDA, STUCK_N = 2.0, 0.25, 3.0
FULL = {'loss': LAMBDA * F_N, 'stuck': STUCK_N, 'failed': 0.0}
VALUE = {'loss': LAMBDA, 'stuck': STUCK_N, 'failed': 0.0}
# (profile, event timing, [(t_s, weight of the full fault)])
CASES = [
    ('step', {}, [(9.999, 0.0), (10000 * PERIOD_S, 1.0), (10.0 - 4e-10, 1.0), (30.0, 1.0)]),
    ('ramp', {'end_s': 12.0}, [(9.999, 0.0), (10.0, 0.0), (10.5, 0.25), (11.0, 0.5),
                               (12.0, 1.0), (20.0, 1.0)]),
    ('intermittent', {'on_s': 0.5, 'off_s': 1.0, 'end_s': 13.2},
     [(9.999, 0.0), (10.0, 1.0), (10.25, 1.0), (10500 * PERIOD_S, 0.0), (11.0, 0.0),
      (11.5, 1.0), (11.999, 1.0), (12.0, 0.0), (13.1, 1.0), (13.3, 0.0), (14.5, 0.0)]),
]


@pytest.mark.parametrize('kind', ['loss', 'stuck', 'failed'])
@pytest.mark.parametrize('profile,timing,checks', CASES, ids=[c[0] for c in CASES])
def test_fault_kinds_and_profiles(kind, profile, timing, checks):
    faults = RotorFaultSchedule(2, [RotorFault(1, 2, kind, VALUE[kind], profile, 10.0,
                                               **timing)])
    f = np.full((2, 4), F_N)
    for t_s, a in checks:
        out = faults.apply(t_s, f)
        expected = np.full((2, 4), F_N)
        expected[1, 2] = (1.0 - a) * F_N + a * FULL[kind]
        np.testing.assert_allclose(out, expected, rtol=1e-12, err_msg=f't = {t_s}')
        assert faults.any_active(t_s) == (a > 0.0)
        assert (out is f) == (a == 0.0)               # f itself when nothing acts
    np.testing.assert_array_equal(f, F_N)            # apply never modifies its input


def test_loss_ramp_factor_goes_linearly_to_lambda():
    faults = RotorFaultSchedule(1, [RotorFault(0, 0, 'loss', 0.4, 'ramp', 1.0, end_s=3.0)])
    f = np.ones((1, 4))
    for t_s, factor in ((1.0, 1.0), (1.5, 0.85), (2.0, 0.7), (3.0, 0.4), (9.0, 0.4)):
        assert faults.apply(t_s, f)[0, 0] == pytest.approx(factor, rel=1e-12)


def test_faults_compose_in_time_order():
    stuck_then_loss = [RotorFault(0, 1, 'loss', 0.5, 'step', 2.0),
                       RotorFault(0, 1, 'stuck', 3.0, 'step', 1.0)]      # listed out of order
    faults = RotorFaultSchedule(1, stuck_then_loss)
    f = np.full((1, 4), 2.0)
    assert faults.apply(1.5, f)[0, 1] == pytest.approx(3.0)
    assert faults.apply(2.5, f)[0, 1] == pytest.approx(1.5)
    loss_then_failed = RotorFaultSchedule(1, [RotorFault(0, 1, 'loss', 0.5, 'step', 1.0),
                                              RotorFault(0, 1, 'failed', 0.0, 'step', 2.0)])
    assert loss_then_failed.apply(1.5, f)[0, 1] == pytest.approx(1.0)
    assert loss_then_failed.apply(2.5, f)[0, 1] == 0.0


def test_schedule_onsets_and_fast_path():
    faults = RotorFaultSchedule(3, [RotorFault(2, 0, 'failed', 0.0, 'step', 7.0),
                                    RotorFault(0, 3, 'loss', 0.5, 'step', 12.0),
                                    RotorFault(0, 1, 'loss', 0.5, 'step', 4.0)])
    assert [faults.onset_s(i) for i in range(3)] == [4.0, None, 7.0]
    f = np.ones((3, 4))
    assert faults.apply(3.9, f) is f and not faults.any_active(3.9)
    assert faults.any_active(4.0)
    empty = RotorFaultSchedule(3, [])
    assert empty.apply(100.0, f) is f and empty.onset_s(0) is None


def test_rotor_model_applies_faults_after_lag():
    faults = RotorFaultSchedule(2, [RotorFault(0, 3, 'failed', 0.0, 'step', 2 * PERIOD_S)])
    rotors = model(n=2, tau_s=0.03)
    thrust, torque = np.array([14.0, 14.0]), np.zeros((2, 3))
    for k in range(3):
        t_out, m_out = rotors.step(k * PERIOD_S, thrust, torque, faults)
    np.testing.assert_allclose(rotors.rotor_thrust_n, [[3.5, 3.5, 3.5, 0.0], [3.5] * 4])
    np.testing.assert_allclose(np.column_stack((t_out, m_out)),
                               rotors.rotor_thrust_n @ rotors.allocation.T, atol=1e-14)
    assert t_out[0] == pytest.approx(10.5) and m_out[0, 2] < 0.0    # CW rotor lost: yaw < 0


@pytest.mark.parametrize('event,match', [
    (dict(rotor=4), 'rotor'), (dict(rotor=-1), 'rotor'), (dict(agent=2), 'agent'),
    (dict(kind='broken'), 'kind'), (dict(profile='sine'), 'profile'),
    (dict(value=1.5), r'\[0, 1\]'), (dict(value=-0.1), r'\[0, 1\]'),
    (dict(kind='stuck', value=-1.0), '>= 0'), (dict(start_s=-1.0), 'start_s'),
    (dict(end_s=3.0), 'step fault has no end_s'),
    (dict(profile='ramp'), 'ramp needs end_s'), (dict(profile='ramp', end_s=1.0), 'end_s'),
    (dict(profile='ramp', end_s=0.5), 'end_s'),
    (dict(profile='intermittent', off_s=1.0), 'on_s'),
    (dict(profile='intermittent', on_s=1.0), 'off_s'),
    (dict(profile='intermittent', on_s=0.0, off_s=1.0), 'on_s'),
    (dict(on_s=1.0, off_s=1.0), 'intermittent faults only'),
])
def test_bad_events_are_rejected(event, match):
    fields = dict(agent=0, rotor=0, kind='loss', value=0.5, profile='step', start_s=1.0)
    fields.update(event)
    with pytest.raises(ValueError, match=match):
        RotorFaultSchedule(2, [RotorFault(**fields)])


def test_bad_model_parameters_are_rejected():
    for kwargs in (dict(max_thrust_n=0.0), dict(tau_s=-0.1), dict(layout='y'), dict(n=0)):
        with pytest.raises(ValueError):
            model(**kwargs)
    faults = RotorFaultSchedule(3, [])
    with pytest.raises(ValueError, match='3 agents for 4 agents'):
        model().step(0.0, np.full(4, 14.0), np.zeros((4, 3)), faults)
