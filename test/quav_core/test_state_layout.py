"""The named indices of the state layout (used by the kernels) agree with its slices."""

import numpy as np

from quav_core import state_layout as sl


def test_named_indices_match_the_slices():
    index = np.arange(sl.STATE_SIZE)
    assert [sl.PX, sl.PY, sl.PZ] == index[sl.POS].tolist()
    assert [sl.VX, sl.VY, sl.VZ] == index[sl.VEL].tolist()
    assert [sl.ROLL, sl.PITCH, sl.YAW] == index[sl.EULER].tolist()
    assert [sl.P, sl.Q, sl.R] == index[sl.OMEGA].tolist()
    assert (sl.POS0, sl.VEL0, sl.EULER0, sl.OMEGA0) == (sl.PX, sl.VX, sl.ROLL, sl.P)
    assert sorted(index[s].tolist() for s in (sl.POS, sl.VEL, sl.EULER, sl.OMEGA)) == \
        index.reshape(4, 3).tolist()
    assert [sl.K_THRUST, sl.K_TORQUE_X, sl.K_TORQUE_Y, sl.K_TORQUE_Z] == list(
        range(sl.FACTOR_SIZE))
