"""The neighbour inbox with the network model: defaults change nothing, and zero / hold / drop
do what docs/design.md 3.4 says (checked against hand computations)."""

import numpy as np
import pytest

from conftest import scenario_with
from quav_controller.controller_role import ControllerRole
from quav_controller.interface import E1, E1_DOT
from quav_controller.network_inbox import NetworkInbox
from quav_sim.run.engine import InProcessEngine

OMEGA1, OMEGA2 = 1.0, 0.5


def network_scenario(paper_raw, **network):
    raw = paper_raw
    raw['timing']['neighbour_delay_steps'] = 0
    raw['controller']['formation'].update(omega2=OMEGA2, omega4=OMEGA2)
    raw['network'] = {'enabled': True, **network}
    return scenario_with(raw)


def errors_of(step: int) -> np.ndarray:
    """Distinct errors (4, 5, 3) per agent and step."""
    e = np.zeros((4, 5, 3))
    for j in range(4):
        e[j] = (j + 1) * 10.0 + step + np.arange(15).reshape(5, 3) * 0.01
    return e


def test_an_enabled_network_without_impairments_is_the_perfect_exchange(paper_raw):
    perfect = InProcessEngine(scenario_with(paper_raw)).run(duration_s=0.5).trace
    raw = dict(paper_raw, network={'enabled': True})
    model = InProcessEngine(scenario_with(raw)).run(duration_s=0.5).trace
    for name, array in perfect.items():
        assert np.array_equal(array, model[name]), name
    assert np.all(model['neighbour_missed'] == 0) and np.all(model['neighbour_stale'] == 0)


@pytest.mark.parametrize('policy', ['zero', 'hold', 'drop'])
def test_policies_without_fresh_data(paper_raw, policy):
    """quav1 (index 0) hears quav2 (1) and quav4 (3) in the ring; the quav1-quav2 link is cut
    from step 3 on, delay 0: at step 5, quav2's errors of step 2 are the newest quav1 has."""
    sc = network_scenario(paper_raw, missing_data=policy,
                          cuts=[{'agents': ['quav1', 'quav2'], 'start_s': 0.003,
                                 'end_s': 1.0}])
    role = ControllerRole(sc, (0,))
    inbox = role.inbox
    for k in range(6):
        for j in (1, 3):
            inbox.put(j, k, errors_of(k)[j])
        nsum = inbox.sums(k)
    k = 5
    fresh_4 = -1.0 * errors_of(k)[3]          # L_14 e_4 with a_14 = 1
    held_2 = -1.0 * errors_of(2)[1]           # quav2's last errors before the cut
    if policy == 'zero':
        expected, degree = fresh_4, 2.0
    elif policy == 'hold':
        expected, degree = fresh_4 + held_2, 2.0
    else:
        expected, degree = fresh_4, 1.0
    np.testing.assert_array_equal(nsum[0], expected)
    assert inbox.degree[0] == degree
    slot_2 = list(inbox.index[0, :inbox.count[0]]).index(1)
    assert inbox.missed[0, slot_2] == 3                       # steps 3, 4, 5 lost
    assert inbox.stale[0, slot_2] == 3
    age = inbox.age_steps[0, slot_2]
    assert (age == 3) if policy == 'hold' else np.isnan(age)


def test_drop_renormalises_the_synchronisation_weights(paper_raw):
    """With quav2 dropped, quav1's X1 = omega1 + omega2 * 1 (one edge left) and E1 uses only
    quav4: the controller's weights for that step are those of a graph without the edge."""
    sc = network_scenario(paper_raw, missing_data='drop',
                          cuts=[{'agents': ['quav1', 'quav2'], 'start_s': 0.0, 'end_s': 1.0}])
    engine = InProcessEngine(sc)
    engine.run(duration_s=0.003)
    sync = engine.controllers.controller.sync_weights
    np.testing.assert_allclose(sync[:, 0], [OMEGA1 + OMEGA2 * 1, OMEGA1 + OMEGA2 * 1,
                                            OMEGA1 + OMEGA2 * 2, OMEGA1 + OMEGA2 * 2], rtol=0)
    # The synchronised error of eq 22 over the edges present, by hand for quav1:
    # E1 = X1 e1_1 + omega2 sum_j L_1j e1_j = (1 + 0.5) e1_1 - 0.5 e1_4.
    inbox = engine.controllers.inbox
    own = errors_of(7)
    inbox.put_all(7, own)        # (a step past the run: the inbox alone)
    nsum = inbox.sums(7)
    e_sync = sync[0, 0] * own[0, E1] + OMEGA2 * nsum[0, E1]
    np.testing.assert_allclose(e_sync, 1.5 * own[0, E1] - 0.5 * own[3, E1], rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose(nsum[0, E1_DOT], -own[3, E1_DOT], rtol=0)


def test_switching_graph_changes_the_weights_at_the_switch(paper_raw):
    line = [[0, 1, 0, 0], [1, 0, 1, 0], [0, 1, 0, 1], [0, 0, 1, 0]]
    sc = network_scenario(paper_raw, graphs=[{'time_s': 0.005, 'adjacency': line}])
    engine = InProcessEngine(sc)
    engine.run(duration_s=0.005)
    np.testing.assert_array_equal(engine.controllers.inbox.degree, [2, 2, 2, 2])
    engine = InProcessEngine(sc)
    engine.run(duration_s=0.006)
    np.testing.assert_array_equal(engine.controllers.inbox.degree, [1, 2, 2, 1])
    sync = engine.controllers.controller.sync_weights
    np.testing.assert_allclose(sync[:, 1], 1.0 + OMEGA2 * np.array([1, 2, 2, 1]), rtol=0)


FLEET_CASES = [
    dict(jitter_steps=3, reorder=False, loss={'model': 'independent', 'probability': 0.3}),
    dict(jitter_steps=4, reorder=True, missing_data='hold',
         loss={'model': 'gilbert_elliott', 'good': 0.05, 'bad': 0.9, 'good_to_bad': 0.1,
               'bad_to_good': 0.2}),
    dict(missing_data='drop', edges=[{'sender': 'quav2', 'receiver': 'quav1', 'delay_steps': 7,
                                      'jitter_steps': 2}],
         cuts=[{'agents': ['quav3', 'quav4'], 'start_s': 0.01, 'end_s': 0.03}]),
]


def _state(inbox):
    return (inbox.missed.copy(), inbox.stale.copy(), inbox.age_steps.copy(),
            inbox.degree.copy())


def _assert_same(a, b, step):
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y, err_msg=f'step {step}')


@pytest.mark.parametrize('case', range(len(FLEET_CASES)))
def test_the_fleet_exchange_equals_the_link_by_link_one(paper_raw, case):
    """put_all from step 0 steps every link at once; it gives what one put per sender (a
    controller node's path) gives, step by step: the sums, the counts, the ages and degrees;
    also after handing over to the per-link path mid-run, and with a step skipped."""
    raw = paper_raw
    raw['timing']['duration_s'] = 1.0
    sc = network_scenario(raw, **FLEET_CASES[case])
    indices = tuple(range(4))
    fleet = ControllerRole(sc, indices).inbox
    links = ControllerRole(sc, indices).inbox
    handed = ControllerRole(sc, indices).inbox
    skipped = ControllerRole(sc, indices).inbox
    skipped_links = ControllerRole(sc, indices).inbox
    early = ControllerRole(sc, indices).inbox
    early_links = ControllerRole(sc, indices).inbox
    for k in range(1050):               # past a chunk of 1000 steps
        e = errors_of(k)
        if k == 300:                    # sums before the step's errors, then on as before
            early.sums(k)
            early_links.sums(k)
        early.put_all(k, e)
        for j in range(4):
            early_links.put(j, k, e[j])
        np.testing.assert_array_equal(early.sums(k), early_links.sums(k), err_msg=f'step {k}')
        _assert_same(_state(early), _state(early_links), k)
        fleet.put_all(k, e)
        for j in range(4):
            links.put(j, k, e[j])
        if k < 600:
            handed.put_all(k, e)
        else:
            for j in range(4):
                handed.put(j, k, e[j])
        if k != 250:                    # step 250 never sent: its samples count as lost
            skipped.put_all(k, e)
            for j in range(4):
                skipped_links.put(j, k, e[j])
        expected = links.sums(k).copy()
        for inbox in (fleet, handed):
            np.testing.assert_array_equal(inbox.sums(k), expected, err_msg=f'step {k}')
            _assert_same(_state(inbox), _state(links), k)
        np.testing.assert_array_equal(skipped.sums(k), skipped_links.sums(k),
                                      err_msg=f'step {k}')
        _assert_same(_state(skipped), _state(skipped_links), k)
    assert fleet._fleet is not None and handed._fleet is None and skipped._fleet is None
    assert early._fleet is None
    assert links.missed.sum() > 0
    assert skipped.missed.sum() > fleet.missed.sum()     # the samples of step 250


@pytest.mark.parametrize('policy', ['zero', 'hold', 'drop'])
def test_a_sender_that_left_is_out_of_the_graph_whatever_the_policy(paper_raw, policy):
    """quav2 (1) leaves at step 3 (delay 0): from step 3 on quav1's sum has quav4 only and its
    degree is 1 under every policy (hold keeps no errors of a sender that left); the fleet's
    inbox (put_all with the mask) takes it out at the same step."""
    sc = network_scenario(paper_raw, missing_data=policy)
    node = ControllerRole(sc, (0,)).inbox
    fleet = ControllerRole(sc, tuple(range(4))).inbox
    for k in range(6):
        left = np.array([False, k >= 3, False, False])
        for j in (1, 3):
            node.put(j, k, errors_of(k)[j], bool(left[j]))
        fleet.put_all(k, errors_of(k), left)
        nsum, fsum = node.sums(k)[0].copy(), fleet.sums(k)[0]
        np.testing.assert_array_equal(nsum, fsum)
        assert node.degree[0] == fleet.degree[0]
        if k >= 3:
            np.testing.assert_array_equal(nsum, -1.0 * errors_of(k)[3])
            assert node.degree[0] == 1.0
        else:
            np.testing.assert_array_equal(nsum, -1.0 * errors_of(k)[1] + -1.0 * errors_of(k)[3])
            assert node.degree[0] == 2.0
    slot_2 = list(node.index[0, :node.count[0]]).index(1)
    assert node.stale[0, slot_2] == 0          # an edge out of the graph is not stale


def inbox_scenario(paper_raw, policy='hold'):
    raw = paper_raw
    raw['timing']['neighbour_delay_steps'] = 1
    raw['network'] = {'enabled': True, 'missing_data': policy}
    return scenario_with(raw)


def real_inbox(paper_raw, policy):
    """quav1's inbox (it hears quav2 and quav4) on real arrivals, one step late (d = 1: a
    sample of step k - 1 is fresh at k)."""
    return NetworkInbox(inbox_scenario(paper_raw, policy), (0,), arrivals='real')


@pytest.mark.parametrize('policy', ['zero', 'hold', 'drop'])
def test_real_arrivals_use_what_has_arrived_and_count_the_gaps(paper_raw, policy):
    """What was put before a step is used at it, whatever its step: quav2's samples of steps 2
    and 3 have not come by step 4, so its newest is of step 1, age 3 (stale: zero leaves it
    out, hold keeps it, drop takes the edge out of the degree); quav4 ran ahead (its step 4 in
    before quav1's step 4: age 0). Once quav2's step 4 comes, 2 and 3 are lost (counted at
    step 5, when both are due). No step waits."""
    inbox = real_inbox(paper_raw, policy)
    assert list(inbox.index[0, :2]) == [1, 3]
    for j in (1, 3):
        inbox.put(j, 0, errors_of(0)[j])
    assert inbox.missing(1) == []
    np.testing.assert_array_equal(inbox.sums(1)[0], -(errors_of(0)[1] + errors_of(0)[3]))
    np.testing.assert_array_equal(inbox.age_steps[0, :2], [1, 1])
    inbox.put(1, 1, errors_of(1)[1])
    for k in (1, 2, 3, 4):
        inbox.put(3, k, errors_of(k)[3])
    nsum = inbox.sums(4)[0]
    fresh_4 = -errors_of(4)[3]
    if policy == 'hold':
        np.testing.assert_array_equal(nsum, fresh_4 - errors_of(1)[1])
        np.testing.assert_array_equal(inbox.age_steps[0, :2], [3, 0])
    else:
        np.testing.assert_array_equal(nsum, fresh_4)
        assert np.isnan(inbox.age_steps[0, 0]) and inbox.age_steps[0, 1] == 0
    assert inbox.degree[0] == (1.0 if policy == 'drop' else 2.0)
    assert list(inbox.stale[0, :2]) == [1, 0] and list(inbox.missed[0, :2]) == [0, 0]
    assert inbox.accepts(1, 4, 5) and not inbox.accepts(1, 1, 5)
    inbox.put(1, 4, errors_of(4)[1])
    inbox.sums(5)
    assert list(inbox.missed[0, :2]) == [2, 0]
    np.testing.assert_array_equal(inbox.age_steps[0, :2], [1, 1])


def test_real_arrivals_are_a_nodes_only(paper_raw):
    inbox = real_inbox(paper_raw, 'hold')
    with pytest.raises(ValueError, match='put_all'):
        inbox.put_all(0, errors_of(0))
    with pytest.raises(ValueError, match='not after its last step'):
        inbox.put(1, 0, errors_of(0)[1])
        inbox.put(1, 0, errors_of(0)[1])
    with pytest.raises(ValueError, match='arrivals'):
        NetworkInbox(inbox_scenario(paper_raw), (0,), arrivals='wall')


def test_real_arrivals_without_the_network_model_hold_the_newest_errors(paper_raw):
    """Real time with network.enabled false (the paper's exchange on the wall clock): the
    controller role takes its neighbours' newest errors, whatever their age, over the graph's
    own weights, and the same sums as the perfect inbox when every sample came in time."""
    raw = paper_raw
    raw['timing']['neighbour_delay_steps'] = 1
    sc = scenario_with(raw)
    role = ControllerRole(sc, (0,), arrivals='real')
    assert role.network and role.inbox.policy == 'hold'
    perfect = ControllerRole(sc, (0,))
    assert not perfect.network
    for k in range(3):
        for j in (1, 3):
            role.inbox.put(j, k, errors_of(k)[j])
            perfect.inbox.put(j, k, errors_of(k)[j])
        np.testing.assert_array_equal(role.inbox.sums(k + 1), perfect.inbox.sums(k + 1))
    # quav2 silent for three steps: its step-2 errors are still used, age 4.
    role.inbox.put(3, 3, errors_of(3)[3])
    role.inbox.put(3, 4, errors_of(4)[3])
    np.testing.assert_array_equal(role.inbox.sums(6)[0], -(errors_of(2)[1] + errors_of(4)[3]))
    np.testing.assert_array_equal(role.inbox.age_steps[0, :2], [4, 2])
    assert role.inbox.degree[0] == 2.0
