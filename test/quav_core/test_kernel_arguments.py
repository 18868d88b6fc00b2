"""Kernels never compute silently wrong numbers from a strided view, an int array or a wrong
shape: every array from outside reaches the kernels through one guarantee
(quav_core.jit.float_array), at the roles' entries and the public methods of the core
classes. Each kernel family gets a non-contiguous view and an int array and must give exactly
what it gives for the same values as C-contiguous float64; a wrong shape raises."""

import numpy as np
import pytest

from quav_controller.controller_role import ControllerRole
from quav_controller.factory import CONTROLLERS
from quav_controller.neighbour_inbox import NeighbourInbox
from quav_core.jit import float_array
from quav_fault_detector.detector_role import DetectorRole
from quav_sim.world.plant import initial_state
from quav_sim.world.simulator_role import SimulatorRole


def strided(values: np.ndarray) -> np.ndarray:
    """The same values as a non-contiguous view (every other column of a wider array)."""
    wide = np.zeros(values.shape[:-1] + (2 * values.shape[-1],), dtype=values.dtype)
    wide[..., ::2] = values
    view = wide[..., ::2]
    assert not view.flags.c_contiguous
    return view


def near_hover(paper, seed=1) -> np.ndarray:
    x = initial_state(paper.agents)
    x[:, 3:] += np.random.default_rng(seed).normal(scale=0.05, size=(paper.n_agents, 9))
    return x


def integer_valued(shape, seed=2) -> np.ndarray:
    return np.random.default_rng(seed).integers(1, 5, size=shape)


@pytest.fixture
def paper(paper):
    """The paper scenario with its delay resolved as in-process runs resolve it."""
    from quav_core.config import resolve_delay
    return resolve_delay(paper, distributed=False)


def test_float_array_passes_good_arrays_through_and_refuses_wrong_shapes():
    good = np.zeros((4, 12))
    assert float_array(good, (4, 12), 'state') is good
    assert float_array(strided(good), (4, 12), 'state').flags.c_contiguous
    assert float_array(np.zeros((4, 12), dtype=np.int64), (4, 12), 'state').dtype == np.float64
    with pytest.raises(ValueError, match='state: expected shape'):
        float_array(np.zeros((4, 11)), (4, 12), 'state')
    with pytest.raises(ValueError, match='thrust'):
        float_array('abc', (4,), 'thrust')


def simulate_one_step(paper, thrust, torque):
    sim = SimulatorRole(paper)
    sim.observe(0)
    sim.accept(0, thrust, torque)
    return sim.integrate().copy()


def test_simulator_family_plant_and_guard(paper):
    thrust = np.full(4, 14.0)
    torque = np.array([[0.01, -0.02, 0.0]] * 4)
    want = simulate_one_step(paper, thrust, torque)
    np.testing.assert_array_equal(simulate_one_step(paper, strided(thrust[:, None])[:, 0],
                                                    strided(torque)), want)
    ints = integer_valued((4,)) + 12
    np.testing.assert_array_equal(simulate_one_step(paper, ints, np.zeros((4, 3), int)),
                                  simulate_one_step(paper, ints.astype(float), np.zeros((4, 3))))
    with pytest.raises(ValueError, match='torque_b_nm'):
        simulate_one_step(paper, thrust, torque[:, :2])


@pytest.mark.parametrize('kind', sorted(CONTROLLERS))
def test_controller_family(paper, kind):
    x = near_hover(paper)

    def run(state_of):
        role = ControllerRole(paper, tuple(range(4)), kind)
        out = []
        for k in range(3):
            own = role.shared_errors(k, state_of(x))
            role.inbox.put_all(k, own)
            cmd = role.command(k, state_of(x), own)
            out.append((own.copy(), cmd.thrust_n.copy(), cmd.torque_b_nm.copy()))
        return out

    want = run(lambda a: a)
    for got in (run(strided), ):
        for (o1, t1, m1), (o2, t2, m2) in zip(got, want):
            np.testing.assert_array_equal(o1, o2)
            np.testing.assert_array_equal(t1, t2)
            np.testing.assert_array_equal(m1, m2)
    ints = integer_valued((4, 12)) * 0       # an int state: all zeros, a level hover
    ints[:, 2] = 1
    role_i, role_f = (ControllerRole(paper, tuple(range(4)), kind) for _ in range(2))
    np.testing.assert_array_equal(role_i.shared_errors(0, ints),
                                  role_f.shared_errors(0, ints.astype(float)))
    with pytest.raises(ValueError, match='state'):
        ControllerRole(paper, (0,), kind).shared_errors(0, x)     # 4 states for one agent


def test_detector_family_observer_and_threshold(paper):
    x = near_hover(paper)
    thrust = np.full(4, 13.7)
    torque = np.array([[0.001, 0.002, -0.001]] * 4)

    def run(state, thr, tor):
        role = DetectorRole(paper, tuple(range(4)))
        samples = [role.step(k, state, thr, tor) for k in range(3)]
        return np.array([s.residual for s in samples]), np.array([s.threshold for s in samples])

    want = run(x, thrust, torque)
    for got in (run(strided(x), strided(thrust[:, None])[:, 0], strided(torque)),):
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
    ints = integer_valued((4,)) + 12
    np.testing.assert_array_equal(run(x, ints, torque)[0], run(x, ints.astype(float), torque)[0])
    with pytest.raises(ValueError, match='thrust_n'):
        run(x, thrust[:3], torque)


def test_inbox_family_neighbour_sums(paper):
    errors = np.random.default_rng(4).normal(size=(4, 5, 3))
    sums = {}
    for name, value in (('float', errors), ('strided', strided(errors)),
                        ('int', np.round(errors * 10).astype(int))):
        inbox = NeighbourInbox(paper.graph.adjacency, tuple(range(4)), 0)
        inbox.put_all(0, value)
        sums[name] = inbox.sums(0).copy()
    np.testing.assert_array_equal(sums['strided'], sums['float'])
    inbox = NeighbourInbox(paper.graph.adjacency, tuple(range(4)), 0)
    inbox.put_all(0, np.round(errors * 10))
    np.testing.assert_array_equal(sums['int'], inbox.sums(0))
    with pytest.raises(ValueError, match='expected shape'):
        inbox.put(1, 1, errors[0, :4])


def test_core_classes_called_directly(paper):
    """The public methods the roles call guarantee their arrays too (a strided or int array
    once gave wrong numbers from the kernels built ahead of time)."""
    from quav_controller.factory import make_controller
    from quav_fault_detector.detector import FaultDetector
    from quav_sim.world.guard import check_state
    x = near_hover(paper, seed=7)
    thrust, torque = np.full(4, 13.7), np.array([[0.001, 0.002, -0.001]] * 4)

    def detector_residuals(state, thr):
        det = FaultDetector(paper, tuple(range(4)))
        return np.array([det.step(k * 1e-3, state, thr, torque).residual for k in range(3)])
    np.testing.assert_array_equal(detector_residuals(strided(x), thrust),
                                  detector_residuals(x, thrust))
    ints = integer_valued((4,)) + 12
    np.testing.assert_array_equal(detector_residuals(x, ints),
                                  detector_residuals(x, ints.astype(float)))

    def controller_errors(state):
        return make_controller(paper, tuple(range(4))).local_errors(0.0, state)
    np.testing.assert_array_equal(controller_errors(strided(x)), controller_errors(x))
    check_state(paper.agent_names, 0.0, strided(x), strided(x[:, :3]), paper.guard)
    with pytest.raises(ValueError, match='state'):
        check_state(paper.agent_names, 0.0, x[:3], x[:3, :3], paper.guard)
