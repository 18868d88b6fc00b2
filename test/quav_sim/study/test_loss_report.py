"""The agent-loss section of a campaign report: runs paired by scenario, controller and sample,
the shape ratio of the run with a lost agent to the run without a fault."""

import numpy as np

from quav_sim.study.loss_report import loss_pairs, markdown


def _cols(rows):
    keys = ('run', 'scenario', 'controller', 'sample', 'three_rotors_s', 'faulty', 'shape_rms_m',
            'completed')
    return {k: np.array([r[i] for r in rows], dtype=object if k in ('three_rotors_s',
                                                                    'shape_rms_m') else None)
            for i, k in enumerate(keys)}


def test_pairs_and_ratios():
    rows = [
        # run, scenario, controller, sample, three_rotors_s, faulty, shape, completed
        (0, 'realistic', 'pid', 0, 10.02, True, 0.09, True),
        (0, 'realistic', 'pid', 0, None, False, 0.09, True),
        (1, 'realistic', 'pid', 0, None, False, 0.06, True),      # the fault-free run
        (2, 'realistic', 'pid', 1, 10.03, True, 0.25, True),
        (3, 'realistic', 'pid', 1, None, False, 0.10, True),
        (4, 'realistic', 'afo', 1, 10.03, True, 0.05, False),     # diverged: no pair
        (5, 'realistic', 'afo', 1, None, False, 0.05, True),
    ]
    (g,) = loss_pairs(_cols(rows))
    assert (g['scenario'], g['controller'], g['pairs']) == ('realistic', 'pid', 2)
    assert g['ratio_max'] == 2.5 and g['ratio_p50'] == (1.5 + 2.5) / 2
    assert g['within_bound'] == 1
    assert g['free_shape_rms_p50_m'] == 0.08
    assert '| realistic | pid | 2 | 2.00 / 2.50 | 1 of 2 | 80.0 |' in markdown([g])
