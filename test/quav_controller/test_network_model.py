"""The network model: delays, jitter, in-order delivery, losses (independent and
Gilbert-Elliott), cuts, and decisions that depend only on (seed, edge, step), not on the other
links nor on the chunk size."""

import math

import numpy as np
import pytest

from quav_controller.network_model import (NETWORK_STREAM, Link, LinkModel, NetworkModel,
                                           mean_burst_steps, stationary_loss)

LONG = 100_000


def arrivals(link: Link, steps: int, seed: int = 5, chunk_steps: int = 1000) -> np.ndarray:
    """Answers of ``LinkModel.send`` for steps 0 .. steps - 1, int64 (steps,)."""
    model = LinkModel(link, seed, chunk_steps)
    return np.array([model.send(k) for k in range(steps)], dtype=np.int64)


def reference(link: Link, steps: int, seed: int = 5) -> np.ndarray:
    """The documented model, one sample at a time with scalar draws (the specification)."""
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(
        seed, spawn_key=(NETWORK_STREAM, link.receiver, link.sender))))
    q, r = link.good_to_bad, link.bad_to_good
    u0 = rng.random()
    bad = q + r > 0 and u0 < q / (q + r)
    last = -1

    def down(step):
        return any(start <= step < end for start, end in link.cuts)

    out = []
    for k in range(steps):
        u_transition, u_loss, u_jitter = rng.random(), rng.random(), rng.random()
        bad = (u_transition >= r) if bad else (u_transition < q)
        if link.loss == 'independent':
            lost = u_loss < link.loss_probability
        elif link.loss == 'gilbert_elliott':
            lost = u_loss < (link.loss_bad if bad else link.loss_good)
        else:
            lost = False
        jitter = min(int(u_jitter * (link.jitter_steps + 1)), link.jitter_steps)
        arrival = k + link.delay_steps + jitter
        if not link.reorder:
            arrival = max(arrival, last)
        if lost or down(k) or down(arrival):
            out.append(-1)
            continue
        if not link.reorder:
            last = arrival
        out.append(arrival)
    return np.array(out, dtype=np.int64)


def runs_of(mask: np.ndarray) -> np.ndarray:
    """Lengths of the runs of True in a bool array."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)


GE = dict(loss='gilbert_elliott', loss_good=0.02, loss_bad=0.7, good_to_bad=0.03,
          bad_to_good=0.25)
CASES = [
    Link(0, 1, 2),
    Link(0, 1, 1, jitter_steps=4),
    Link(0, 1, 1, jitter_steps=4, reorder=True, loss='independent', loss_probability=0.2),
    Link(2, 0, 3, jitter_steps=6, cuts=((40, 90), (85, 120), (700, 701), (1500, 1600)), **GE),
    Link(2, 0, 0, jitter_steps=6, reorder=True, cuts=((10, 30), (999, 1002)), **GE),
    Link(1, 3, 1, loss='gilbert_elliott', loss_good=0.0, loss_bad=1.0, good_to_bad=0.5,
         bad_to_good=0.6),               # q + r > 1: steps that flip the state
]


@pytest.mark.parametrize('link', CASES)
def test_matches_the_step_by_step_reference_for_every_chunk_size(link):
    expected = reference(link, 3000)
    for chunk in (1, 7, 1000):
        np.testing.assert_array_equal(arrivals(link, 3000, chunk_steps=chunk), expected)


def test_without_jitter_and_loss_sample_k_arrives_at_k_plus_d():
    for d in (0, 1, 5):
        np.testing.assert_array_equal(arrivals(Link(0, 1, d), 2500), np.arange(2500) + d)


def test_jitter_is_never_early_and_within_the_bound_and_in_order_by_default():
    d, jitter = 2, 5
    got = arrivals(Link(0, 1, d, jitter_steps=jitter, reorder=True), 20_000)
    late = got - np.arange(20_000) - d
    assert late.min() == 0 and late.max() == jitter             # within [k + d, k + d + J]
    assert np.all(np.bincount(late, minlength=jitter + 1) > 20_000 / (jitter + 1) * 0.9)
    assert np.any(np.diff(got) < 0)                             # reordering happens
    in_order = arrivals(Link(0, 1, d, jitter_steps=jitter), 20_000)
    assert np.all(in_order >= np.arange(20_000) + d)
    assert np.all(np.diff(in_order) >= 0)
    # The same draws: in-order is the running max of the reordering arrivals.
    np.testing.assert_array_equal(in_order, np.maximum.accumulate(got))


def test_in_order_delivery_with_losses_orders_the_delivered_samples():
    link = Link(0, 1, 1, jitter_steps=8, cuts=((300, 340),), **GE)
    got = arrivals(link, 20_000)
    delivered = got[got >= 0]
    assert 0 < delivered.size < got.size
    assert np.all(np.diff(delivered) >= 0)
    assert np.all(got[got >= 0] >= np.flatnonzero(got >= 0) + 1)


def test_independent_loss_rate_matches_p():
    p = 0.1
    got = arrivals(Link(0, 1, 1, loss='independent', loss_probability=p), LONG)
    # Binomial: std of the rate sqrt(p (1 - p) / N) ~ 0.00095; 5 sigma.
    assert abs(np.mean(got < 0) - p) < 5 * math.sqrt(p * (1 - p) / LONG)
    assert stationary_loss(Link(0, 1, 1, loss='independent', loss_probability=p)) == p


def markov_rate_std(pi: float, lam: float, n: int) -> float:
    """Std of the mean of n samples of a stationary two-state chain's indicator (pi: P(1),
    lam = 1 - q - r: the chain's second eigenvalue):
    sqrt(pi (1 - pi) (1 + lam) / (1 - lam) / n)."""
    return math.sqrt(pi * (1 - pi) * (1 + lam) / (1 - lam) / n)


def test_gilbert_elliott_loss_rate_matches_the_stationary_value():
    link = Link(0, 1, 1, **GE)
    q, r, pg, pb = 0.03, 0.25, 0.02, 0.7
    expected = (pg * r + pb * q) / (q + r)
    assert stationary_loss(link) == pytest.approx(expected)
    got = arrivals(link, LONG)
    # The loss indicator = the state's Bernoulli: variance of the rate at most the state
    # chain's (scaled by (pB - pG)^2) plus the per-sample Bernoulli part; about 0.0017, 5 sigma.
    pi = q / (q + r)
    std = math.hypot((pb - pg) * markov_rate_std(pi, 1 - q - r, LONG),
                     math.sqrt(((1 - pi) * pg * (1 - pg) + pi * pb * (1 - pb)) / LONG))
    assert abs(np.mean(got < 0) - expected) < 5 * std


def test_gilbert_elliott_bursts_are_the_bad_sojourns():
    q, r = 0.02, 0.2
    link = Link(0, 1, 1, loss='gilbert_elliott', loss_good=0.0, loss_bad=1.0, good_to_bad=q,
                bad_to_good=r)
    assert mean_burst_steps(link) == pytest.approx(1 / r)
    lost = arrivals(link, LONG) < 0
    pi = q / (q + r)
    assert abs(lost.mean() - pi) < 5 * markov_rate_std(pi, 1 - q - r, LONG)   # ~0.013
    bursts = runs_of(lost)
    # Geometric sojourns, mean 1/r = 5, std sqrt(1 - r)/r ~ 4.5, over ~N pi r ~ 1800 bursts:
    # the std of the mean is ~0.1; 5 sigma.
    assert bursts.size > 1000
    tol = 5 * math.sqrt(1 - r) / r / math.sqrt(bursts.size)
    assert abs(bursts.mean() - 1 / r) < tol
    # The good sojourns are geometric with mean 1/q.
    gaps = runs_of(~lost)
    assert abs(gaps.mean() - 1 / q) < 5 * math.sqrt(1 - q) / q / math.sqrt(gaps.size)


def test_gilbert_elliott_starts_in_the_stationary_distribution():
    link = Link(0, 1, 0, loss='gilbert_elliott', loss_good=0.0, loss_bad=1.0,
                good_to_bad=0.1, bad_to_good=0.3)
    # P(lost at step 0) = P(bad at step 0) = q / (q + r) = 0.25 over 2000 seeds: std ~0.0097.
    first = [LinkModel(link, seed, chunk_steps=1).send(0) < 0 for seed in range(2000)]
    assert abs(np.mean(first) - 0.25) < 5 * math.sqrt(0.25 * 0.75 / 2000)
    never = Link(0, 1, 0, loss='gilbert_elliott', loss_good=0.0, good_to_bad=0.0,
                 bad_to_good=0.0)
    assert np.all(arrivals(never, 500) >= 0)            # q + r == 0: starts good, stays good
    assert stationary_loss(never) == 0.0
    assert mean_burst_steps(never) == math.inf


@pytest.mark.parametrize('jitter', [0, 4])
def test_a_cut_delivers_nothing_sent_or_arriving_in_it_and_everything_after(jitter):
    d, start, end = 3, 1000, 1200
    got = arrivals(Link(0, 1, d, jitter_steps=jitter, cuts=((start, end),)), 3000)
    k = np.arange(3000)
    delivered = got >= 0
    assert not np.any(delivered[start:end])                             # sent in the window
    assert not np.any((got[delivered] >= start) & (got[delivered] < end))  # arriving in it
    assert np.all(delivered[end:])                                      # everything after
    assert np.all(delivered[:start - d - jitter])                       # everything before
    if jitter == 0:
        np.testing.assert_array_equal(delivered, (k < start - d) | (k >= end))
        np.testing.assert_array_equal(got[delivered], k[delivered] + d)


def test_cuts_and_loss_probabilities_do_not_shift_the_other_draws():
    base = dict(receiver=0, sender=1, delay_steps=1, jitter_steps=5, reorder=True)
    free = arrivals(Link(**base), 5000)
    cut = arrivals(Link(**base, cuts=((100, 400),)), 5000)
    lossy = arrivals(Link(**base, loss='independent', loss_probability=0.3), 5000)
    lossier = arrivals(Link(**base, loss='independent', loss_probability=0.6), 5000)
    for got in (cut, lossy, lossier):
        kept = got >= 0
        np.testing.assert_array_equal(got[kept], free[kept])        # same jitter draws
    assert np.all(lossier[lossy < 0] < 0)       # u < 0.3 implies u < 0.6: nested losses


def test_same_seed_same_decisions_another_seed_differs():
    link = Link(0, 1, 2, jitter_steps=3, **GE)
    first = arrivals(link, 5000, seed=11)
    np.testing.assert_array_equal(arrivals(link, 5000, seed=11), first)
    assert not np.array_equal(arrivals(link, 5000, seed=12), first)
    # Another edge is another stream.
    assert not np.array_equal(arrivals(Link(1, 0, 2, jitter_steps=3, **GE), 5000, seed=11),
                              first)


def test_a_link_does_not_depend_on_the_other_links_nor_on_the_chunk_size():
    a = Link(0, 1, 1, jitter_steps=2, loss='independent', loss_probability=0.2)
    b = Link(1, 0, 2, jitter_steps=5, cuts=((50, 80),), **GE)
    c = Link(2, 1, 0, reorder=True, jitter_steps=3, **GE)
    alone = arrivals(b, 2500, seed=9)
    for links, edge, chunk in (([b], 0, 1000), ([a, b], 1, 7), ([c, b, a], 1, 1),
                               ([a, c, b], 2, 333)):
        net = NetworkModel(links, 9, chunk_steps=chunk)
        assert net.links == tuple(links)
        got = []
        for k in range(2500):
            for e in range(len(links)):        # interleaved as an engine calls them
                answer = net.send(e, k)
                if e == edge:
                    got.append(answer)
        np.testing.assert_array_equal(got, alone)


def test_steps_go_in_order_and_a_repeat_gives_the_same_answer():
    model = LinkModel(Link(0, 1, 1, jitter_steps=3, loss='independent', loss_probability=0.5),
                      3, chunk_steps=4)
    answers = []
    for k in range(10):
        answers.append(model.send(k))
        assert model.send(k) == answers[-1]
        assert model.send(np.int64(k)) == answers[-1]
    np.testing.assert_array_equal(answers, reference(model.link, 10, seed=3))
    with pytest.raises(ValueError, match='in order'):
        model.send(12)
    with pytest.raises(ValueError, match='in order'):
        model.send(3)
    with pytest.raises(ValueError, match='step must be an integer'):
        model.send(10.0)
    with pytest.raises(ValueError, match='in order'):
        LinkModel(Link(0, 1, 1), 0).send(1)


@pytest.mark.parametrize('fields, message', [
    (dict(delay_steps=-1), 'delay_steps must be >= 0'),
    (dict(delay_steps=1.5), 'delay_steps must be an integer'),
    (dict(delay_steps=True), 'delay_steps must be an integer'),
    (dict(jitter_steps=-2), 'jitter_steps must be >= 0'),
    (dict(receiver=-1), 'receiver must be >= 0'),
    (dict(sender='1'), 'sender must be an integer'),
    (dict(reorder=1), 'reorder must be a bool'),
    (dict(loss='bursty'), 'loss must be one of'),
    (dict(loss_probability=1.5), r'loss_probability must be in \[0, 1\]'),
    (dict(loss_good=-0.1), r'loss_good must be in \[0, 1\]'),
    (dict(loss_bad=float('nan')), r'loss_bad must be in \[0, 1\]'),
    (dict(good_to_bad=2), r'good_to_bad must be in \[0, 1\]'),
    (dict(bad_to_good='0.5'), 'bad_to_good must be a probability'),
    (dict(cuts=((5, 5),)), r'cuts\[0\] must have end_step > start_step'),
    (dict(cuts=((0, 4), (9, 3))), r'cuts\[1\] must have end_step > start_step'),
    (dict(cuts=((-1, 3),)), r'cuts\[0\] start_step must be >= 0'),
    (dict(cuts=((0.5, 3),)), r'cuts\[0\] start_step must be an integer'),
    (dict(cuts=((1, 2, 3),)), r'cuts\[0\] must be a \(start_step, end_step\) pair'),
    (dict(cuts=5), 'cuts must be a sequence'),
])
def test_link_validation_names_the_field(fields, message):
    with pytest.raises(ValueError, match=message):
        Link(**{**dict(receiver=0, sender=1, delay_steps=1), **fields})


def test_model_validation():
    link = Link(0, 1, np.int64(2), cuts=[[3, 5]])
    assert link.delay_steps == 2 and type(link.delay_steps) is int
    assert link.cuts == ((3, 5),) and hash(link) == hash(Link(0, 1, 2, cuts=((3, 5),)))
    with pytest.raises(ValueError, match='seed must be >= 0'):
        LinkModel(link, -1)
    with pytest.raises(ValueError, match='chunk_steps must be >= 1'):
        LinkModel(link, 0, chunk_steps=0)
    with pytest.raises(ValueError, match='link must be a Link'):
        LinkModel((0, 1, 2), 0)
    with pytest.raises(ValueError, match='given twice'):
        NetworkModel([link, Link(0, 1, 3)], 0)
    with pytest.raises(ValueError, match=r'links\[1\] must be a Link'):
        NetworkModel([link, None], 0)
    net = NetworkModel([link], 0)
    for edge in (1, -1, 'a'):
        with pytest.raises(ValueError, match='edge must be an index'):
            net.send(edge, 0)
    with pytest.raises(ValueError, match='mean_burst_steps'):
        mean_burst_steps(link)
