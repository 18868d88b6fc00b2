"""Real-world conditions in the closed loop (docs/design.md part 3): the rotor model and its faults,
sensor errors, drag with wind and external loads, model mismatch, the e1'' low-pass, and the
trace fields these models add. Every model is off by default: the paper scenario with every
new section written out at its default runs bit for bit as before.

The in-process engine runs short scenarios (0.2 to 3 s) derived from config/paper.yaml; the
plant's air loads are checked on the derivative kernel itself. Statistical checks use fixed
seeds (deterministic); their tolerances are several standard errors of the estimate.
"""

import copy
import math

import numpy as np
import pytest

from conftest import scenario_with
from quav_controller.interface import E1_DDOT, E1_DOT
from quav_core.config import model_vehicle
from quav_core.state_layout import EULER, OMEGA, POS, STATE_SIZE, VEL
from quav_core.trace_layout import FIELDS, fields_for
from quav_sim.run.engine import fault_onsets_s, InProcessEngine
from quav_sim.world.plant import (AIR_SIZE, FORCE0, fleet_derivative_air, QuadrotorFleet, TORQUE0,
                            WIND0)
from quav_sim.world.rotors import allocation_matrix

PERIOD_S = 1e-3
COMPARED = ('pos_w_m', 'euler_rad', 'thrust_n', 'torque_b_nm', 'residual_norm')
AGENTS = ('quav1', 'quav2', 'quav3', 'quav4')


def healthy(raw: dict) -> dict:
    """A copy of ``raw`` without the paper's fault schedule."""
    raw = copy.deepcopy(raw)
    raw['faults'] = []
    return raw


def run(raw: dict, duration_s: float, controller: str | None = None):
    """Run the scenario of ``raw`` in-process for ``duration_s``; the RunResult."""
    return InProcessEngine(scenario_with(raw), controller).run(duration_s=duration_s)


def true_state(trace: dict) -> np.ndarray:
    """The plant's state (T, n, 12) of a trace."""
    return np.concatenate([trace['pos_w_m'], trace['vel_w_m_s'], trace['euler_rad'],
                           trace['omega_b_rad_s']], axis=-1)


def max_difference(a: dict, b: dict, name: str) -> float:
    return float(np.max(np.abs(a[name] - b[name])))


def first_differing_row(a: np.ndarray, b: np.ndarray) -> int | None:
    """The first row (axis 0) where ``a`` and ``b`` differ, None if they never do."""
    differs = np.any((a != b).reshape(a.shape[0], -1), axis=1)
    return int(np.argmax(differs)) if differs.any() else None


# -- 1. the rotor model ------------------------------------------------------------------------


def uniform_rotor_loss(raw: dict, factor: float, t0: float) -> dict:
    """Rotors on (ideal: no thrust limit, no lag), quav1 losing ``factor`` on all four
    rotors at ``t0``; no virtual-input faults."""
    raw = healthy(raw)
    raw['rotors'] = {'enabled': True, 'motor_time_constant_s': 0.0}
    raw['rotor_faults'] = [{'agent': 'quav1', 'rotor': j, 'kind': 'loss', 'factor': factor,
                            'time_s': t0} for j in (1, 2, 3, 4)]
    return raw


def uniform_wrench_fault(raw: dict, factor: float, t0: float) -> dict:
    """The paper's fault model: quav1's four virtual-input factors step to ``factor``."""
    raw = healthy(raw)
    raw['faults'] = [{'agent': 'quav1', 'time_s': t0, 'factors': [factor] * 4}]
    return raw


@pytest.mark.parametrize('factor', [0.6, 0.4])
def test_uniform_rotor_loss_is_the_papers_wrench_fault(paper_raw, factor):
    """A loss k on every rotor scales T and M by k: the same closed loop as the factors
    [k, k, k, k] on the virtual inputs, to rounding (B f and B^-1 w)."""
    t0 = 1.0
    rotor_raw = uniform_rotor_loss(paper_raw, factor, t0)
    wrench_raw = uniform_wrench_fault(paper_raw, factor, t0)
    rotor, wrench = run(rotor_raw, 3.0), run(wrench_raw, 3.0)
    assert rotor.diverged is None and wrench.diverged is None
    for name in COMPARED:
        assert max_difference(rotor.trace, wrench.trace, name) <= 1e-9, name
    # The fault acts (the comparison is not between two healthy runs) and the paper's
    # factors stay 1 under the rotor model: it faults the rotors, not the virtual inputs.
    healthy_run = run(healthy(paper_raw), 3.0)
    assert max_difference(rotor.trace, healthy_run.trace, 'thrust_n') > 1e-2
    assert np.all(rotor.trace['fault_k'] == 1.0)
    # The detection metrics come from the rotor fault's onset.
    assert fault_onsets_s(scenario_with(rotor_raw)) == [t0, None, None, None]
    assert fault_onsets_s(scenario_with(wrench_raw)) == [t0, None, None, None]
    q1_rotor, q1_wrench = rotor.agents['quav1'], wrench.agents['quav1']
    assert q1_rotor['fault_onset_s'] == t0
    assert q1_rotor['detected_s'] is not None and q1_rotor['detected_s'] >= t0
    assert q1_rotor['detected_s'] == pytest.approx(q1_wrench['detected_s'], abs=1e-12)
    assert q1_rotor['detection_delay_s'] == pytest.approx(q1_wrench['detection_delay_s'],
                                                          abs=1e-12)
    for name in AGENTS[1:]:
        assert rotor.agents[name]['fault_onset_s'] is None


def test_healthy_ideal_rotors_are_the_papers_plant(paper_raw):
    """Rotors on, no faults, no limit, no lag: the plant gets B B^-1 [T, M], i.e. the paper's
    plant to rounding."""
    with_rotors = healthy(paper_raw)
    with_rotors['rotors'] = {'enabled': True}
    a, b = run(with_rotors, 3.0), run(healthy(paper_raw), 3.0)
    for name in COMPARED:
        assert max_difference(a.trace, b.trace, name) <= 1e-9, name
    assert fault_onsets_s(scenario_with(with_rotors)) == [None] * 4


# -- 2. defaults ---------------------------------------------------------------------------------


def _zero_channel() -> dict:
    return {'white_std': [0.0, 0.0, 0.0], 'noise_density': [0.0, 0.0, 0.0],
            'bias': [0.0, 0.0, 0.0], 'bias_walk': [0.0, 0.0, 0.0]}


def explicit_defaults(raw: dict) -> dict:
    """``raw`` with every section beyond the paper written out at its default (and a seed)."""
    raw = copy.deepcopy(raw)
    raw['seed'] = 123
    raw['sensors'] = {'position': _zero_channel(), 'velocity': _zero_channel(),
                      'attitude': _zero_channel(), 'body_rate': _zero_channel(),
                      # an override without errors is no error either
                      'agents': [{'agent': 'quav2', 'velocity': _zero_channel()}]}
    raw['wind'] = {'mean_w_m_s': [0.0, 0.0, 0.0], 'drag_n_s_m': [0.0, 0.0, 0.0],
                   'turbulence': {'enabled': False, 'sigma_m_s': None, 'scale_length_m': None,
                                  'altitude_m': 10.0, 'wind_speed_6m_m_s': None,
                                  'airspeed_m_s': None}}
    raw['disturbances'] = []
    raw['model_mismatch'] = {'mass_factor': 1.0, 'inertia_factor': [1.0, 1.0, 1.0]}
    raw['rotors'] = {'enabled': False, 'layout': 'x', 'arm_length_m': 0.225,
                     'drag_torque_m': 0.016, 'max_thrust_n': None, 'motor_time_constant_s': 0.0}
    raw['rotor_faults'] = []
    raw['controller']['e1_ddot_cutoff_hz'] = None
    return raw


def test_default_conditions_change_nothing(paper, paper_raw):
    explicit = scenario_with(explicit_defaults(paper_raw))
    assert explicit.seed == 123
    assert fields_for(paper) == FIELDS and fields_for(explicit) == FIELDS
    assert model_vehicle(paper) is paper.vehicle
    assert model_vehicle(explicit) == paper.vehicle
    a = InProcessEngine(paper).run(duration_s=0.5)
    b = InProcessEngine(explicit).run(duration_s=0.5)
    assert a.trace.keys() == b.trace.keys()
    for name in a.trace:
        assert np.array_equal(a.trace[name], b.trace[name]), name
    assert a.agents == b.agents


# -- 3. sensors ----------------------------------------------------------------------------------


POSITION_STD_M = 0.01
BODY_RATE_DENSITY = 3.39e-4            # [rad/s / sqrt(Hz)]: 0.0107 rad/s per sample at 1 kHz


def noisy(raw: dict, seed: int = 5) -> dict:
    raw = healthy(raw)
    raw['seed'] = seed
    raw['sensors'] = {'position': {'white_std': [POSITION_STD_M] * 3},
                      'body_rate': {'noise_density': [BODY_RATE_DENSITY] * 3}}
    return raw


def test_sensor_noise_statistics_and_the_true_state(paper_raw):
    """The trace keeps the true state (the plant's) and the measured one; their difference
    has the configured statistics on the noisy channels and is exactly 0 on the others."""
    result = run(noisy(paper_raw), 2.0)
    assert result.diverged is None
    trace = result.trace
    true, measured = true_state(trace), trace['state_measured']
    error = measured - true
    samples = error[..., POS].size                        # 2000 steps x 4 agents x 3 axes
    for cols, std in ((POS, POSITION_STD_M), (OMEGA, BODY_RATE_DENSITY / math.sqrt(PERIOD_S))):
        block = error[..., cols]
        assert block.std() == pytest.approx(std, rel=5.0 / math.sqrt(2 * samples))
        assert abs(block.mean()) < 5.0 * std / math.sqrt(samples)
        for axis in range(3):                             # each axis has its own noise
            assert block[..., axis].std() == pytest.approx(std, rel=0.05)
    assert np.array_equal(measured[..., VEL], true[..., VEL])
    assert np.array_equal(measured[..., EULER], true[..., EULER])
    # The true state fields are the plant's: one plant step from row k with the recorded
    # command and factors gives row k + 1 (all rows at once: a fleet of (T - 1) n bodies).
    scenario = scenario_with(noisy(paper_raw))
    veh = scenario.vehicle
    plant = QuadrotorFleet(veh.mass_kg, veh.gravity_m_s2, np.array(veh.inertia_kg_m2))
    n = scenario.n_agents
    stepped = plant.step(true[:-1].reshape(-1, STATE_SIZE), trace['thrust_n'][:-1].reshape(-1),
                         trace['torque_b_nm'][:-1].reshape(-1, 3),
                         trace['fault_k'][:-1].reshape(-1, 4), PERIOD_S)
    assert np.array_equal(stepped.reshape(-1, n, STATE_SIZE), true[1:])


def test_controllers_and_detectors_see_the_measured_state(paper_raw):
    engine = InProcessEngine(scenario_with(noisy(paper_raw)))
    seen = {'errors': [], 'command': [], 'detector': []}
    ctrl, det = engine.controllers, engine.detectors
    errors, command, detect = ctrl.shared_errors_arrays, ctrl.command_arrays, det.step_arrays

    def spy(name, method):
        def wrapped(k, state, *args):
            seen[name].append(state.copy())
            return method(k, state, *args)
        return wrapped
    ctrl.shared_errors_arrays = spy('errors', errors)
    ctrl.command_arrays = spy('command', command)
    det.step_arrays = spy('detector', detect)
    trace = engine.run(duration_s=0.2).trace
    assert not np.array_equal(trace['state_measured'], true_state(trace))
    for name, states in seen.items():
        assert np.array_equal(np.array(states), trace['state_measured']), name


def test_sensor_noise_is_reproducible_from_the_seed(paper_raw):
    a, b = run(noisy(paper_raw, seed=5), 0.3), run(noisy(paper_raw, seed=5), 0.3)
    for name in a.trace:
        assert np.array_equal(a.trace[name], b.trace[name]), name
    c = run(noisy(paper_raw, seed=6), 0.3)
    assert not np.array_equal(a.trace['state_measured'], c.trace['state_measured'])
    assert not np.array_equal(a.trace['pos_w_m'], c.trace['pos_w_m'])
    # Another draw of small noise moves the trajectory only a little.
    assert max_difference(a.trace, c.trace, 'pos_w_m') < 1e-2


def test_turn_on_bias_is_drawn_per_agent_and_seed_on_top_of_the_fixed_bias(paper_raw):
    """sensors.velocity.bias_std: the measured velocity of step 0 (no white noise, no walk) is
    the true one plus bias + a draw that differs between agents and seeds; the same seed gives
    the same draws; without bias_std the fixed bias alone, for every agent alike."""
    def first_error(seed, bias_std):
        raw = healthy(paper_raw)
        raw['seed'] = seed
        raw['sensors'] = {'velocity': {'bias': [0.01, 0.0, 0.0], 'bias_std': bias_std}}
        trace = run(raw, 0.01).trace
        return (trace['state_measured'] - true_state(trace))[0][:, VEL]
    fixed = first_error(5, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(fixed, np.tile([0.01, 0.0, 0.0], (4, 1)))
    drawn = first_error(5, [0.002, 0.002, 0.0])
    assert np.array_equal(drawn, first_error(5, [0.002, 0.002, 0.0]))
    offset = drawn - fixed
    assert np.all(offset[:, 2] == 0.0) and np.all(offset[:, :2] != 0.0)
    assert len({tuple(row) for row in offset[:, :2]}) == 4           # every agent its own
    assert np.all(np.abs(offset[:, :2]) < 5 * 0.002)
    assert not np.any(first_error(6, [0.002, 0.002, 0.0])[:, :2] == drawn[:, :2])


def test_guard_checks_the_true_state_not_the_measured_one(paper_raw):
    """Every agent starts 0.1 m from its reference (Table 3 vs Table 2)."""
    cancel = {'quav1': [0.1, 0.0, 0.0], 'quav2': [0.0, 0.1, 0.0], 'quav3': [-0.1, 0.0, 0.0],
              'quav4': [0.0, -0.1, 0.0]}
    raw = healthy(paper_raw)
    raw['guard']['max_position_error_m'] = 0.05
    # Per-agent biases that put each measured position on its reference.
    raw['sensors'] = {'agents': [{'agent': name, 'position': {'bias': bias}}
                                 for name, bias in cancel.items()]}
    result = run(raw, 0.2)
    assert result.diverged is not None and result.steps_done == 0
    assert result.diverged.agent == 'quav1' and 'position error' in str(result.diverged)
    # The biases were applied per agent (and the measured error was zero).
    engine = InProcessEngine(scenario_with(raw))
    measured = engine.simulator.sensors.measure(0, engine.simulator.state)
    ref = engine.controllers.reference_w_m(0)
    np.testing.assert_allclose(measured[:, POS], ref, atol=1e-15)
    # A bias that puts the measured error beyond the bound stops nothing: the true state stays
    # within it (the controller chases the bias, slowly). (Horizontal: a 0.5 m vertical error,
    # measured or true, makes the Nussbaum controller's Uz change sign within 0.1 s.)
    raw = healthy(paper_raw)
    raw['guard']['max_position_error_m'] = 0.3
    raw['sensors'] = {'position': {'bias': [0.3, 0.3, 0.0]}}
    result = run(raw, 0.2)
    assert result.diverged is None
    trace = result.trace
    measured_error = np.linalg.norm(trace['state_measured'][..., POS] - trace['pos_ref_w_m'],
                                    axis=-1)
    true_error = np.linalg.norm(trace['pos_w_m'] - trace['pos_ref_w_m'], axis=-1)
    assert measured_error.min() > 0.3 and true_error.max() < 0.3


# -- 4. drag, wind and external loads on the plant --------------------------------------------


MASS_KG, GRAVITY, INERTIA = 1.4, 9.8, np.array([0.0211, 0.0219, 0.0366])
DRAG = np.array([0.3, 0.45, 0.8])                  # distinct per body axis [N s/m]


def euler_to_matrix(roll, pitch, yaw) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), body to world (written out independently)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def derivative_air(fleet, state, thrust, torque, air) -> np.ndarray:
    n = state.shape[0]
    out = np.empty((n, STATE_SIZE))
    fleet_derivative_air(np.ascontiguousarray(state, dtype=float),
                         np.ascontiguousarray(thrust, dtype=float),
                         np.ascontiguousarray(torque, dtype=float), np.ones((n, 4)),
                         fleet.params, np.ascontiguousarray(air, dtype=float), out)
    return out


def test_hovering_vehicle_accelerates_downwind_at_drag_over_mass():
    fleet = QuadrotorFleet(MASS_KG, GRAVITY, INERTIA, DRAG)
    wind = np.array([3.0, -1.0, 0.0])
    state, air = np.zeros((1, STATE_SIZE)), np.zeros((1, AIR_SIZE))
    air[0, WIND0:WIND0 + 3] = wind
    thrust, torque = np.array([MASS_KG * GRAVITY]), np.zeros((1, 3))
    xdot = derivative_air(fleet, state, thrust, torque, air)
    np.testing.assert_allclose(xdot[0, VEL], DRAG * wind / MASS_KG, rtol=1e-14, atol=1e-15)
    np.testing.assert_array_equal(xdot[0, OMEGA], 0.0)
    # The integrated plant: initially (v still ~ 0) the same acceleration.
    dt = 1e-3
    x1 = fleet.step_arrays(state, thrust, torque, np.ones((1, 4)), dt, 1, air)
    np.testing.assert_allclose(x1[0, VEL] / dt, DRAG * wind / MASS_KG, rtol=1e-3)
    # Moving with the air: no drag at all.
    state[0, VEL] = wind
    xdot = derivative_air(fleet, state, thrust, torque, air)
    np.testing.assert_allclose(xdot[0, VEL], 0.0, atol=1e-15)


@pytest.mark.parametrize('euler', [(math.pi / 2 - 1e-3, 0.0, 0.0), (0.4, -0.3, 1.1),
                                   (-0.2, 0.6, -2.5)])
def test_drag_acts_along_the_body_axes(euler):
    """F = -R diag(c) R^T (v - w): on a vehicle rolled ~90 deg the drag against a world-y
    velocity is the body z coefficient's, not body y's."""
    fleet = QuadrotorFleet(MASS_KG, GRAVITY, INERTIA, DRAG)
    calm = QuadrotorFleet(MASS_KG, GRAVITY, INERTIA)
    state = np.zeros((1, STATE_SIZE))
    state[0, EULER] = euler
    state[0, VEL] = [0.7, -1.3, 0.4]
    state[0, OMEGA] = [0.3, -0.2, 0.1]
    air = np.zeros((1, AIR_SIZE))
    air[0, WIND0:WIND0 + 3] = [1.5, 0.5, -0.2]
    thrust, torque = np.array([12.0]), np.array([[0.01, -0.02, 0.003]])
    drag = derivative_air(fleet, state, thrust, torque, air) - calm.derivative(
        state, thrust, torque, np.ones((1, 4)))
    rot = euler_to_matrix(*euler)
    relative = state[0, VEL] - air[0, WIND0:WIND0 + 3]
    expected = -rot @ np.diag(DRAG) @ rot.T @ relative / MASS_KG
    np.testing.assert_allclose(drag[0, VEL], expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(drag[0, [0, 1, 2, 6, 7, 8, 9, 10, 11]], 0.0)
    if abs(euler[0] - math.pi / 2) < 1e-2:
        # rolled 90 deg: world y is body -z, world z is body y
        np.testing.assert_allclose(expected, -np.array([DRAG[0] * relative[0],
                                                        DRAG[2] * relative[1],
                                                        DRAG[1] * relative[2]]) / MASS_KG,
                                   rtol=5e-3, atol=5e-5)


def test_external_force_is_world_and_torque_is_body():
    fleet = QuadrotorFleet(MASS_KG, GRAVITY, INERTIA)          # no drag: loads only
    state = np.zeros((2, STATE_SIZE))
    state[:, EULER] = [[0.3, -0.2, 0.9], [0.0, 0.0, 0.0]]
    state[:, OMEGA] = [[0.5, -0.4, 0.2], [0.0, 0.0, 0.0]]
    thrust, torque = np.array([14.0, 13.0]), np.array([[0.01, 0.0, -0.01], [0.0, 0.0, 0.0]])
    force, moment = np.array([0.7, -0.35, 1.4]), np.array([0.002, -0.004, 0.001])
    air = np.zeros((2, AIR_SIZE))
    air[0, FORCE0:FORCE0 + 3] = force
    air[0, TORQUE0:TORQUE0 + 3] = moment
    base = fleet.derivative(state, thrust, torque, np.ones((2, 4)))
    loaded = derivative_air(fleet, state, thrust, torque, air)
    delta = loaded - base
    np.testing.assert_allclose(delta[0, VEL], force / MASS_KG, rtol=1e-12)   # whatever the tilt
    np.testing.assert_allclose(delta[0, OMEGA], moment / INERTIA, rtol=1e-12)
    np.testing.assert_array_equal(delta[0, [0, 1, 2, 6, 7, 8]], 0.0)
    np.testing.assert_array_equal(delta[1], 0.0)                 # only the loaded agent


def test_still_air_is_the_papers_plant_bit_for_bit():
    fleet = QuadrotorFleet(MASS_KG, GRAVITY, INERTIA)
    rng = np.random.default_rng(3)
    state = rng.normal(0.0, 0.3, (5, STATE_SIZE))
    thrust, torque = rng.uniform(5.0, 20.0, 5), rng.normal(0.0, 0.02, (5, 3))
    factors = rng.uniform(0.3, 1.0, (5, 4))
    for substeps in (1, 3):
        paper_step = fleet.step_arrays(state, thrust, torque, factors, 1e-3, substeps)
        air_step = fleet.step_arrays(state, thrust, torque, factors, 1e-3, substeps,
                                     np.zeros((5, AIR_SIZE)))
        assert np.array_equal(paper_step, air_step)
    out = derivative_air(fleet, state, thrust, np.ascontiguousarray(torque),
                         np.zeros((5, AIR_SIZE)))
    # (factors 1 in derivative_air)
    assert np.array_equal(out, fleet.derivative(state, thrust, torque, np.ones((5, 4))))


# -- 5. model mismatch ----------------------------------------------------------------------------


def mismatched(raw: dict, mass_factor: float, inertia_factor=(1.0, 1.0, 1.0)) -> dict:
    raw = healthy(raw)
    raw['model_mismatch'] = {'mass_factor': mass_factor, 'inertia_factor': list(inertia_factor)}
    return raw


@pytest.mark.parametrize('kind', ['nussbaum', 'pid', 'afo'])
def test_controllers_and_observer_believe_the_model_vehicle(paper_raw, kind):
    factors = (1.1, 0.9, 1.05)
    scenario = scenario_with(mismatched(paper_raw, 0.95, factors))
    veh = scenario.vehicle
    model = model_vehicle(scenario)
    assert model.mass_kg == pytest.approx(0.95 * veh.mass_kg, rel=1e-15)
    np.testing.assert_allclose(model.inertia_kg_m2, np.multiply(veh.inertia_kg_m2, factors),
                               rtol=1e-15)
    assert model.gravity_m_s2 == veh.gravity_m_s2
    engine = InProcessEngine(scenario, kind)
    ctrl = engine.controller
    assert ctrl.mass_kg == model.mass_kg
    np.testing.assert_array_equal(ctrl.inertia_kg_m2, model.inertia_kg_m2)
    observer = engine.detectors.detector.observer
    assert observer.mass_kg == model.mass_kg
    np.testing.assert_array_equal(observer.inertia_kg_m2, model.inertia_kg_m2)
    if kind == 'afo':
        assert ctrl.observer.mass_kg == model.mass_kg
        np.testing.assert_array_equal(ctrl.observer.inertia_kg_m2, model.inertia_kg_m2)
    plant = engine.simulator.plant
    assert plant.mass_kg == veh.mass_kg
    np.testing.assert_array_equal(plant.inertia_kg_m2, veh.inertia_kg_m2)


def test_mass_mismatch_reaches_the_observer(paper_raw):
    """The controller commands T = m_model |U| and the observer predicts T / m_model: the
    plant gets 0.95 of the predicted specific thrust. Near hover (0.95 |U| ~ g) the velocity
    residual settles at 0.05 g / 0.95 / q1 ~ 0.013 m/s, against ~1e-5 for the exact model."""
    q1 = paper_raw['detector']['q1'][2]
    g = paper_raw['vehicle']['gravity_m_s2']
    exact = run(mismatched(paper_raw, 1.0), 3.0)
    wrong = run(mismatched(paper_raw, 0.95), 3.0)
    assert exact.diverged is None and wrong.diverged is None
    tail_exact = exact.trace['residual_norm'][-500:]
    tail_wrong = wrong.trace['residual_norm'][-500:]
    assert tail_exact.max() < 1e-4
    expected = 0.05 * g / 0.95 / q1
    np.testing.assert_allclose(tail_wrong.mean(axis=0), expected, rtol=0.1)
    assert tail_wrong.min() > 100 * tail_exact.max()


# -- 6. the e1'' low-pass -------------------------------------------------------------------------


VEL_STD = 0.002                         # [m/s] per sample at 1 kHz
CUTOFF_HZ = 5.0


def record_e1_rows(raw: dict, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The e1' and e1'' rows (T, n, 3) every agent shared at each step of a run."""
    engine = InProcessEngine(scenario_with(raw))
    rows = []
    ctrl = engine.controllers
    shared = ctrl.shared_errors_arrays

    def recording(k, state):
        own = shared(k, state)
        rows.append(own[:, [E1_DOT, E1_DDOT]].copy())
        return own
    ctrl.shared_errors_arrays = recording
    result = engine.run(duration_s=duration_s)
    assert result.diverged is None
    rows = np.array(rows)
    return rows[:, :, 0], rows[:, :, 1]


def e1_scenario(raw: dict, noise: bool, cutoff_hz: float | None) -> dict:
    raw = healthy(raw)
    if noise:
        raw['sensors'] = {'velocity': {'white_std': [VEL_STD] * 3}}
    if cutoff_hz is not None:
        raw['controller']['e1_ddot_cutoff_hz'] = cutoff_hz
    return raw


def test_e1_ddot_low_pass_filters_the_velocity_noise(paper_raw):
    """e1'' is the backward difference of the measured e1', d = (n_k - n_{k-1}) / h for white
    velocity noise n: std sqrt(2) sigma / h = 2.83 m/s^2. The first-order low-pass
    y_k = y_{k-1} + a (d_k - y_{k-1}), a = 1 - exp(-2 pi fc h), of this differenced white
    noise has the variance ratio a^2 / (2 - a) (a / (2 - a) is that of white noise; the
    difference's negative lag-1 correlation takes another factor a): 0.022 in std at 5 Hz.
    The noise part of e1'' is the noisy run's e1'' minus the noise-free run's (the noise
    barely moves the trajectory)."""
    h = PERIOD_S
    dot_raw, ddot_raw = record_e1_rows(e1_scenario(paper_raw, True, None), 2.0)
    _, ddot_raw_clean = record_e1_rows(e1_scenario(paper_raw, False, None), 2.0)
    dot_f, ddot_f = record_e1_rows(e1_scenario(paper_raw, True, CUTOFF_HZ), 2.0)
    _, ddot_f_clean = record_e1_rows(e1_scenario(paper_raw, False, CUTOFF_HZ), 2.0)
    # Without a cut-off: exactly the backward difference (0 at the first step).
    assert np.array_equal(ddot_raw[0], np.zeros_like(ddot_raw[0]))
    assert np.array_equal(ddot_raw[1:], (dot_raw[1:] - dot_raw[:-1]) / h)
    # With one: exactly the recursion on the backward difference (y = 0 at the first step).
    a = 1.0 - math.exp(-2.0 * math.pi * CUTOFF_HZ * h)
    y = np.zeros_like(ddot_f)
    for k in range(1, len(y)):
        y[k] = y[k - 1] + a * ((dot_f[k] - dot_f[k - 1]) / h - y[k - 1])
    np.testing.assert_allclose(ddot_f, y, rtol=0.0, atol=1e-9)
    # The noise part: its std, per horizontal axis (the vertical loop's thrust feeds the
    # noise back into the acceleration itself, a little).
    raw_std = math.sqrt(2.0) * VEL_STD / h
    noise_raw = (ddot_raw - ddot_raw_clean)[1:]
    noise_f = (ddot_f - ddot_f_clean)[200:]           # after the filter's settling (~6 tau)
    assert noise_raw.std() == pytest.approx(raw_std, rel=0.03)
    expected = raw_std * math.sqrt(a * a / (2.0 - a))
    for axis in (0, 1):
        assert noise_f[..., axis].std() == pytest.approx(expected, rel=0.1)
    assert noise_f.std() < raw_std / 20.0


def test_without_cutoff_the_controller_runs_as_before(paper_raw):
    """An explicit null cut-off is the paper's raw difference (bit for bit), a cut-off is
    not."""
    base = e1_scenario(paper_raw, True, None)
    explicit = copy.deepcopy(base)
    explicit['controller']['e1_ddot_cutoff_hz'] = None
    a, b = run(base, 0.5), run(explicit, 0.5)
    for name in a.trace:
        assert np.array_equal(a.trace[name], b.trace[name]), name
    c = run(e1_scenario(paper_raw, True, CUTOFF_HZ), 0.5)
    assert not np.array_equal(a.trace['thrust_n'], c.trace['thrust_n'])


# -- 7. disturbances --------------------------------------------------------------------------


def disturbed(raw: dict, start_s: float, end_s: float | None, agent: str | None = 'quav2',
              force=(0.5, 0.0, 0.0), torque=(0.0, 0.0, 0.0)) -> dict:
    raw = healthy(raw)
    item = {'start_s': start_s, 'force_w_n': list(force), 'torque_b_nm': list(torque)}
    if end_s is not None:
        item['end_s'] = end_s
    if agent is not None:
        item['agent'] = agent
    raw['disturbances'] = [item]
    return raw


def test_disturbance_acts_from_its_start_on_its_agent(paper_raw):
    """A force on quav2 from t1: quav2's state differs from the undisturbed run from step
    k1 + 1 on (the force acts over step k1), its neighbours' (quav1, quav3: they read its
    errors) from k1 + 2, quav4's (two hops) from k1 + 3; before, the runs agree bit for bit
    (the plant with zero loads is the paper's)."""
    t1, t2, force = 0.5, 0.8, np.array([0.5, 0.0, 0.0])
    k1, k2 = round(t1 / PERIOD_S), round(t2 / PERIOD_S)
    base = run(healthy(paper_raw), 1.2).trace
    loaded = run(disturbed(paper_raw, t1, t2, force=force), 1.2).trace
    state_a, state_b = true_state(base), true_state(loaded)
    first = {name: first_differing_row(state_a[:, i], state_b[:, i])
             for i, name in enumerate(AGENTS)}
    assert first == {'quav1': k1 + 2, 'quav2': k1 + 1, 'quav3': k1 + 2, 'quav4': k1 + 3}
    # Over step k1 the commands were the same: the velocity changed by F / m h.
    dv = state_b[k1 + 1, 1, VEL] - state_a[k1 + 1, 1, VEL]
    np.testing.assert_allclose(dv, force / paper_raw['vehicle']['mass_kg'] * PERIOD_S,
                               rtol=1e-6, atol=1e-15)
    # The force stops at t2 (exclusive): against an endless one, quav2 differs from k2 + 1.
    endless = run(disturbed(paper_raw, t1, None, force=force), 1.2).trace
    assert first_differing_row(true_state(endless)[:, 1], state_b[:, 1]) == k2 + 1
    # A body torque acts on the rotation: the body rate jumps by M / J h over step k1.
    moment = np.array([0.0, 0.0, 0.01])
    twisted = true_state(run(disturbed(paper_raw, t1, t2, force=(0.0, 0.0, 0.0),
                                       torque=moment), 0.6).trace)
    dw = twisted[k1 + 1, 1, OMEGA] - state_a[k1 + 1, 1, OMEGA]
    inertia = np.array(paper_raw['vehicle']['inertia_kg_m2'])
    np.testing.assert_allclose(dw, moment / inertia * PERIOD_S, rtol=1e-3, atol=1e-7)


def test_disturbance_without_agent_acts_on_every_agent(paper_raw):
    t1 = 0.3
    k1 = round(t1 / PERIOD_S)
    base = true_state(run(healthy(paper_raw), 0.5).trace)
    loaded = true_state(run(disturbed(paper_raw, t1, None, agent=None), 0.5).trace)
    for i in range(len(AGENTS)):
        assert first_differing_row(base[:, i], loaded[:, i]) == k1 + 1


# -- 8. trace fields of the models -------------------------------------------------------------


def test_rotor_thrusts_give_back_the_applied_wrench(paper_raw):
    """rotor_thrust_n is (T, n, 4); B f is the commanded wrench for healthy rotors, and the
    faulty wrench B diag(alpha) B^-1 [T, M] for quav1 from its rotor fault on, which is what
    the plant integrates."""
    t0, factor = 0.3, 0.7
    raw = healthy(paper_raw)
    raw['rotors'] = {'enabled': True}
    raw['rotor_faults'] = [{'agent': 'quav1', 'rotor': 2, 'kind': 'loss', 'factor': factor,
                            'time_s': t0}]
    scenario = scenario_with(raw)
    result = InProcessEngine(scenario).run(duration_s=0.6)
    assert result.diverged is None
    trace = result.trace
    steps, n = trace['t_s'].shape[0], scenario.n_agents
    assert trace['rotor_thrust_n'].shape == (steps, n, 4)
    b = allocation_matrix(scenario.rotors.layout, scenario.rotors.arm_length_m,
                          scenario.rotors.drag_torque_m)
    produced = trace['rotor_thrust_n'] @ b.T                       # (T, n, 4) [T, Mx, My, Mz]
    command = np.concatenate([trace['thrust_n'][..., None], trace['torque_b_nm']], axis=-1)
    k0 = round(t0 / PERIOD_S)
    alpha = np.diag([1.0, factor, 1.0, 1.0])
    faulty = command[k0:, 0] @ (b @ alpha @ np.linalg.inv(b)).T
    np.testing.assert_allclose(produced[:, 1:], command[:, 1:], rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(produced[:k0, 0], command[:k0, 0], rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(produced[k0:, 0], faulty, rtol=0.0, atol=1e-9)
    assert np.max(np.abs(produced[k0:, 0] - command[k0:, 0])) > 1e-3
    np.testing.assert_allclose(trace['rotor_thrust_n'][k0:, 0, 1],
                               factor * (command[k0:, 0] @ np.linalg.inv(b).T)[:, 1],
                               rtol=0.0, atol=1e-9)
    # The plant integrates the produced wrench: one plant step from row k gives row k + 1.
    veh = scenario.vehicle
    plant = QuadrotorFleet(veh.mass_kg, veh.gravity_m_s2, np.array(veh.inertia_kg_m2))
    true = true_state(trace)
    stepped = plant.step(true[:-1].reshape(-1, STATE_SIZE), produced[:-1, :, 0].reshape(-1),
                         produced[:-1, :, 1:].reshape(-1, 3), np.ones(((steps - 1) * n, 4)),
                         PERIOD_S)
    np.testing.assert_allclose(stepped.reshape(-1, n, STATE_SIZE), true[1:], rtol=0.0,
                               atol=1e-12)


def test_wind_field_is_the_mean_wind_without_turbulence(paper_raw):
    raw = healthy(paper_raw)
    mean = [2.0, -1.0, 0.25]
    raw['wind'] = {'mean_w_m_s': mean, 'drag_n_s_m': [0.35, 0.35, 0.5]}
    scenario = scenario_with(raw)
    assert [f.name for f in fields_for(scenario)[len(FIELDS):]] == ['wind_w_m_s']
    trace = InProcessEngine(scenario).run(duration_s=0.3).trace
    assert trace['wind_w_m_s'].shape == (300, 4, 3)
    assert np.array_equal(trace['wind_w_m_s'], np.broadcast_to(mean, (300, 4, 3)))
    assert 'state_measured' not in trace and 'rotor_thrust_n' not in trace
    # With turbulence the wind varies about the mean, the same for the same seed.
    raw['wind']['turbulence'] = {'enabled': True, 'altitude_m': 3.0, 'wind_speed_6m_m_s': 2.0}
    a = run(raw, 0.3).trace['wind_w_m_s']
    b = run(raw, 0.3).trace['wind_w_m_s']
    assert np.array_equal(a, b)
    assert not np.array_equal(a, np.broadcast_to(mean, a.shape))
    assert np.all(np.abs(a - mean) < 3.0)
