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


def test_a_sender_that_left_is_out_from_its_flagged_errors_on():
    """Agent 0 leaves at step 5 (its errors of step 5 carry the flag): with d = 1 its
    neighbours 1 and 3 still use its errors of step 4 at step 5, none from step 6 on, and
    their degree drops to 1; agent 2 (not a neighbour) is untouched."""
    inbox = NeighbourInbox(RING, tuple(range(4)), 1)
    np.testing.assert_array_equal(inbox.degree, [2, 2, 2, 2])
    left = np.array([True, False, False, False])
    for k in range(8):
        inbox.put_all(k, errors_of(k), left if k >= 5 else None)
        sums = inbox.sums(k).copy()
        if k < 1:
            continue
        e = errors_of(k - 1)
        if k <= 5:
            assert inbox.left_slots(k) is None or not inbox.left_slots(k).any()
            np.testing.assert_array_equal(sums[1], (0.0 + -1.0 * e[0]) + -1.0 * e[2])
            np.testing.assert_array_equal(inbox.degree, [2, 2, 2, 2])
        else:
            np.testing.assert_array_equal(sums[1], 0.0 + -1.0 * e[2])
            np.testing.assert_array_equal(sums[3], 0.0 + -1.0 * e[2])
            np.testing.assert_array_equal(sums[2], (0.0 + -1.0 * e[1]) + -1.0 * e[3])
            np.testing.assert_array_equal(inbox.degree, [2, 1, 2, 1])
            assert inbox.errors_for(1, 0, k) is None
    assert inbox.left_from[0] == 5


def test_one_agent_fed_message_by_message_takes_the_sender_out_at_the_same_step():
    """A controller node's inbox (one receiver, put per message with the flag) and the
    fleet's (put_all with the mask) give the same sums and degree, bit for bit."""
    fleet = NeighbourInbox(RING, tuple(range(4)), 1)
    node = NeighbourInbox(RING, (1,), 1)
    for k in range(8):
        left = np.array([k >= 3, False, False, False])
        fleet.put_all(k, errors_of(k), left)
        for j in node.senders:
            node.put(j, k, errors_of(k)[j], bool(left[j]))
        np.testing.assert_array_equal(node.sums(k)[0], fleet.sums(k)[1])
        assert node.degree[0] == fleet.degree[1]


def test_a_gone_sender_is_not_waited_for():
    """leave(..., gone=True) (a dead node, the simulator's notice): no step waits for it, and
    it is out of the sum from the notice's step on."""
    inbox = NeighbourInbox(RING, (0,), 1)
    for k in range(3):
        inbox.put(1, k, errors_of(k)[1])
        inbox.put(3, k, errors_of(k)[3])
    inbox.put(1, 3, errors_of(3)[1])
    assert inbox.missing(4) == [3]
    inbox.leave(3, 3, gone=True)
    assert inbox.missing(4) == []
    np.testing.assert_array_equal(inbox.sums(4)[0], 0.0 + -1.0 * errors_of(3)[1])
    assert inbox.degree[0] == 1
    # Its errors of step 2, used at step 3, are still in.
    np.testing.assert_array_equal(inbox.sums(3)[0],
                                  (0.0 + -1.0 * errors_of(2)[1]) + -1.0 * errors_of(2)[3])
