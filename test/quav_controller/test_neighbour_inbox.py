"""The neighbour inbox: delays per edge, nothing-arrived, and the same sums for a fleet and for
one agent fed message by message."""

import numpy as np

from quav_controller.neighbour_inbox import NeighbourInbox

RING = [[0, 1, 0, 1], [1, 0, 1, 0], [0, 1, 0, 1], [1, 0, 1, 0]]


def errors_of(step: int) -> np.ndarray:
    rng = np.random.default_rng(step)
    return rng.normal(size=(4, 5, 3))


def test_delay_d_uses_step_k_minus_d_and_nothing_before_step_d():
    inbox = NeighbourInbox(RING, tuple(range(4)), 2)
    for k in range(6):
        inbox.put_all(k, errors_of(k))
        sums = inbox.sums(k).copy()
        if k < 2:
            np.testing.assert_array_equal(sums, 0.0)
            continue
        e = errors_of(k - 2)
        np.testing.assert_array_equal(sums[0], (0.0 + -1.0 * e[1]) + -1.0 * e[3])
        np.testing.assert_array_equal(sums[1], (0.0 + -1.0 * e[0]) + -1.0 * e[2])


def test_per_edge_delays_and_a_missing_message():
    delay = np.zeros((4, 4), dtype=int)
    delay[0, 3] = 1                      # 3 -> 0 one step late, 1 -> 0 at once
    inbox = NeighbourInbox(RING, (0,), delay)
    assert inbox.senders == (1, 3)
    inbox.put(1, 0, errors_of(0)[1])
    assert inbox.missing(0) == []        # 3's errors of step -1 are not needed
    np.testing.assert_array_equal(inbox.sums(0)[0], 0.0 + -1.0 * errors_of(0)[1])
    inbox.put(3, 0, errors_of(0)[3])
    assert inbox.missing(1) == [1]       # 1's errors of step 1 have not arrived
    # Nothing arrived from 1: its edge adds nothing (a lost message).
    np.testing.assert_array_equal(inbox.sums(1)[0], 0.0 + -1.0 * errors_of(0)[3])
    assert inbox.errors_for(0, 1, 1) is None              # nothing arrived
    np.testing.assert_array_equal(inbox.errors_for(0, 3, 1), errors_of(0)[3])   # k - d_ij
    assert inbox.errors_for(0, 3, 0) is None              # before step d_ij
    inbox.put(1, 1, errors_of(1)[1])
    np.testing.assert_array_equal(inbox.errors_for(0, 1, 1), errors_of(1)[1])
    assert inbox.missing(1) == []
    np.testing.assert_array_equal(inbox.sums(1)[0],
                                  (0.0 + -1.0 * errors_of(1)[1]) + -1.0 * errors_of(0)[3])


def test_accepts_only_steps_still_needed_that_fit():
    inbox = NeighbourInbox(RING, (0,), 1)
    assert inbox.depth == 3
    assert not inbox.accepts(2, 5, 5)    # 2 is not a neighbour of 0
    assert not inbox.accepts(1, 3, 5)    # step 3 is no longer needed at step 5 (d = 1)
    assert inbox.accepts(1, 4, 5) and inbox.accepts(1, 5, 5) and inbox.accepts(1, 6, 5)
    assert not inbox.accepts(1, 7, 5)    # would overwrite step 4, still needed


def test_fleet_and_single_agent_inboxes_give_the_same_sums():
    fleet = NeighbourInbox(RING, tuple(range(4)), 1)
    singles = [NeighbourInbox(RING, (i,), 1) for i in range(4)]
    for k in range(8):
        e = errors_of(k)
        fleet.put_all(k, e)
        for i, single in enumerate(singles):
            for j in single.senders:
                single.put(j, k, e[j])
            np.testing.assert_array_equal(single.sums(k)[0], fleet.sums(k)[i])
