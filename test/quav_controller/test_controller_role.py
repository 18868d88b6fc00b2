"""The controller role's part in a lost agent: the flag it shares, and the sync weights of the
receivers whose neighbour left (X1 = omega1 + omega2 deg, X2 = omega3 + omega4 deg over the
neighbours still in, eqs 22 and 35)."""

import numpy as np

from conftest import scenario_with
from quav_controller.controller_role import ControllerRole
from quav_sim.world.simulator_role import SimulatorRole


def test_the_receivers_of_a_sender_that_left_get_the_weights_of_their_live_degree(paper_raw):
    raw = paper_raw
    raw['timing']['neighbour_delay_steps'] = 1
    raw['controller']['formation'].update(omega2=0.5, omega4=0.25)
    sc = scenario_with(raw)
    role = ControllerRole(sc, tuple(range(4)))
    sim = SimulatorRole(sc)
    w = sc.controller.formation
    built = role.controller.sync_weights.copy()
    np.testing.assert_array_equal(built[:, 0], w.omega1 + w.omega2 * 2.0)
    for k in range(6):
        x = sim.observe(k)
        own = role.shared_errors(k, x)
        left = np.array([k >= 3, False, False, False])     # quav1 leaves at step 3
        role.inbox.put_all(k, own, left)
        cmd = role.command(k, x, own)
        sim.accept(k, cmd.thrust_n, cmd.torque_b_nm)
        sim.integrate()
        sync = role.controller.sync_weights
        if k <= 3:                  # errors of step k - 1 <= 2: not flagged yet
            np.testing.assert_array_equal(sync, built)
        else:
            for i in (1, 3):        # quav2 and quav4 hear quav1
                assert sync[i, 0] == w.omega1 + w.omega2 * 1.0
                assert sync[i, 1] == w.omega3 + w.omega4 * 1.0
            for i in (0, 2):        # the others keep the weights they were built with
                np.testing.assert_array_equal(sync[i], built[i])

