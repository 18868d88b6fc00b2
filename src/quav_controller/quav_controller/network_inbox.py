"""The neighbour inbox with the scenario's network model (docs/design.md 3.4, ``network``): what each
receiver has heard by step k, per directed edge j -> i.

The same interface as quav_controller.neighbour_inbox.NeighbourInbox (put, put_all, has,
accepts, missing, sums), so the controller role holds one or the other: NeighbourInbox for a
perfect network (the default, bit for bit today's exchange), this class when
``network.enabled``. Every sample a sender shares is handed to its links' models
(quav_controller.network_model) in step order: each decides whether the sample arrives and at
which step, from the scenario's seed, the edge and the step only, so the in-process engine (one
inbox for the fleet) and a controller node (one for its agent, fed by DDS, which delivers every
sample) decide alike.

At step k, for each edge present in the graph of step k (``network.graphs``), the receiver uses
the newest sample that has arrived (with ``reorder``: the one that arrived last), of age
k - k' steps. It is *fresh* when the age is at most ``network.max_age_steps`` (default: the
edge's delay plus its jitter). Without fresh data the policy ``network.missing_data`` decides:
``zero`` adds nothing for that neighbour (the paper's exchange before step d), ``hold`` adds the
newest errors it has, whatever their age (nothing if it never heard the neighbour), ``drop``
leaves the edge out: the sum and the degree that makes X1 = omega1 + omega2 deg and
X2 = omega3 + omega4 deg (eqs 22, 35) count only the fresh edges.

With ``arrivals='real'`` (a node on the wall clock, not in lockstep) there is no link model:
a sample is usable from the receiver's next step on, whenever ``put`` hands it over (what DDS
delivered by then), the gaps in a sender's steps are its lost samples (counted once due, at
``k' + d_ij``), ``missing`` is always empty (no step waits), and the rules above (fresh within
the max age, zero / hold / drop) apply to these real arrivals. A sample newer than the
receiver's step (its sender ran ahead) has a negative age and is fresh. Without the network
model (``network.enabled`` false) the rule is ``hold``: the newest errors that have arrived.

A sender that has left the formation (quav_controller.neighbour_inbox) is out of the graph for a
receiver from the step whose errors of ``k - d_ij`` carry the flag, whatever the policy: neither
in the sum nor in the degree. The flag is taken when the sample is put (every host puts every
sample), not when the link model delivers it.
"""

from collections import deque
import heapq

import numpy as np

from quav_controller.fleet_exchange import FleetExchange
from quav_controller.interface import ERROR_ROWS
from quav_controller.neighbour_inbox import LeavingSenders, store_errors
from quav_controller.network_model import Link, LinkModel
from quav_core.config import Scenario


def _step_of(t_s: float, period_s: float) -> int:
    return int(round(t_s / period_s))


def network_links(scenario: Scenario, receivers: tuple[int, ...]) -> list[Link]:
    """The links into ``receivers`` from every agent that is their neighbour in some graph of
    the run (graph.adjacency and network.graphs), in (receiver, sender) order."""
    sc, net = scenario, scenario.network
    h = sc.timing.control_period_s
    union = np.asarray(sc.graph.adjacency) > 0
    for g in net.graphs:
        union |= np.asarray(g.adjacency) > 0
    base_delay = int(sc.timing.neighbour_delay_steps)
    overrides = {(sc.agent_index(e.receiver), sc.agent_index(e.sender)): e for e in net.edges}
    cuts: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for c in net.cuts:
        a, b = (sc.agent_index(x) for x in c.agents)
        window = (_step_of(c.start_s, h), _step_of(c.end_s, h))
        pairs = [(b, a)] if c.direction == 'forward' else [(b, a), (a, b)]
        for pair in pairs:                       # (receiver, sender)
            cuts.setdefault(pair, []).append(window)
    links = []
    for i in receivers:
        for j in np.flatnonzero(union[i]):
            j = int(j)
            edge = overrides.get((i, j))
            loss = edge.loss if edge is not None and edge.loss is not None else net.loss
            delay = (edge.delay_steps if edge is not None and edge.delay_steps is not None
                     else base_delay)
            jitter = (edge.jitter_steps if edge is not None and edge.jitter_steps is not None
                      else net.jitter_steps)
            links.append(Link(receiver=i, sender=j, delay_steps=int(delay),
                              jitter_steps=int(jitter), reorder=net.reorder, loss=loss.model,
                              loss_probability=loss.probability, loss_good=loss.good,
                              loss_bad=loss.bad, good_to_bad=loss.good_to_bad,
                              bad_to_good=loss.bad_to_good,
                              cuts=tuple(sorted(cuts.get((i, j), ())))))
    return links


def _link_model(link: Link, seed: int, streams: list[tuple[int, int]] | None) -> LinkModel:
    """The decisions of ``link``: drawn from the scenario's seed and the link's agent indices,
    or, with ``streams`` (each agent's (seed, index) in its own run: a batch of runs stepped as
    one fleet, quav_sim.study.batch), from its run's seed and indices."""
    if streams is None:
        return LinkModel(link, seed)
    (seed_i, i), (seed_j, j) = streams[link.receiver], streams[link.sender]
    if seed_i != seed_j:
        raise ValueError(f'link {link.sender} -> {link.receiver} joins two runs (seeds '
                         f'{seed_j} and {seed_i})')
    return LinkModel(link, seed_i, stream=(i, j))


class NetworkInbox(LeavingSenders):
    """Neighbour errors of ``receivers`` through the network model of ``scenario``.

    ``streams``: each agent's (seed, index) of its random streams when the fleet is a batch of
    runs (default: the scenario's seed and the fleet's indices). ``arrivals``: ``'modelled'``
    (the link models decide) or ``'real'`` (what was put has arrived: module docstring).

    Attributes
    ----------
    senders : tuple of int
        Every agent some receiver may hear (the neighbours in any graph of the run).
    index, count : (m, width) int, (m,) int
        Receiver r's senders in ascending order (slots), and how many.
    degree : (m,) array
        The degree the last ``sums`` used for X1, X2 (all edges of the step's graph, or the
        fresh ones with ``drop``).
    age_steps : (m, width) array
        Age of the errors used at the last step per slot (NaN: none used).
    missed, stale : (m, width) int arrays
        Samples lost on each link (loss, cuts, never received) among those sent by step
        k - d_ij; steps without fresh data so far.
    """

    def __init__(self, scenario: Scenario, receivers: tuple[int, ...],
                 streams: list[tuple[int, int]] | None = None, arrivals: str = 'modelled'):
        if arrivals not in ('modelled', 'real'):
            raise ValueError(f"arrivals: got {arrivals!r}, expected 'modelled' or 'real'")
        self.real_arrivals = arrivals == 'real'
        sc, net = scenario, scenario.network
        self.receivers = tuple(int(i) for i in receivers)
        self.period_s = sc.timing.control_period_s
        # Real arrivals without the network model: a neighbour's newest errors, whatever
        # their age (hold); with it, the model's rule.
        self.policy = net.missing_data if net.enabled or not self.real_arrivals else 'hold'
        n = sc.n_agents
        links = network_links(sc, self.receivers)
        self.links = links
        self.models = [_link_model(link, sc.seed, streams) for link in links]
        m = len(self.receivers)
        per = [[e for e, link in enumerate(links) if link.receiver == i] for i in self.receivers]
        width = max((len(v) for v in per), default=0)
        self.count = np.array([len(v) for v in per], dtype=np.int64)
        self.index = np.zeros((m, width), dtype=np.int64)
        self._edge = np.full((m, width), -1, dtype=np.int64)
        for r, edges in enumerate(per):
            for s, e in enumerate(edges):
                self.index[r, s] = links[e].sender
                self._edge[r, s] = e
        self.senders = tuple(sorted({link.sender for link in links}))
        self._edges_of = {j: [e for e, link in enumerate(links) if link.sender == j]
                          for j in self.senders}
        self._d_min = {j: min(links[e].delay_steps for e in es)
                       for j, es in self._edges_of.items()}
        reach = max((lk.delay_steps + lk.jitter_steps for lk in links), default=0)
        self.max_delay = max((lk.delay_steps for lk in links), default=0)
        self._reach = reach
        self.depth = reach + 2
        self.max_age = np.array([net.max_age_steps if net.max_age_steps is not None
                                 else lk.delay_steps + lk.jitter_steps for lk in links])
        # The graphs of the run: (first step, adjacency) in time order.
        h = self.period_s
        self._graphs = [(0, np.asarray(sc.graph.adjacency, dtype=float))] + [
            (_step_of(g.time_s, h), np.asarray(g.adjacency, dtype=float)) for g in net.graphs]
        self.errors = np.zeros((self.depth, n, ERROR_ROWS, 3))
        self.stamp = np.full((self.depth, n), -1, dtype=np.int64)
        self.last_put = {j: -1 for j in self.senders}
        self._pending: list[list] = [[] for _ in links]       # heaps of (arrival, k', seq)
        # Steps of the lost samples, counted in ``missed`` once the receiver is at the step
        # they would have arrived by (k' + d_ij): the same count in every host, whenever the
        # inbox learnt of them.
        self._lost: list[deque] = [deque() for _ in links]
        self._delay = np.array([lk.delay_steps for lk in links], dtype=np.int64)
        self._seq = 0
        self._current_step = np.full(len(links), -1, dtype=np.int64)
        self._current = np.zeros((len(links), ERROR_ROWS, 3))
        self.missed = np.zeros((m, width), dtype=np.int64)
        self.stale = np.zeros((m, width), dtype=np.int64)
        self.age_steps = np.full((m, width), np.nan)
        self.degree = np.zeros(m)
        self._sums = np.zeros((m, ERROR_ROWS, 3))
        self._last_step: int | None = None
        self._slot_of = {e: (r, s) for r in range(m) for s in range(int(self.count[r]))
                         for e in [int(self._edge[r, s])]}
        # Slot views for the vectorised step: which slots hold an edge, their receivers' graph
        # rows, edges (0 for an empty slot, masked by ``_live``), and the step's weights a_ij.
        self._live = np.arange(width)[None, :] < self.count[:, None]
        self._rows = np.array(self.receivers, dtype=np.int64)[:, None]
        self._edge_safe = np.where(self._live, self._edge, 0)
        self._max_age_slot = self.max_age[self._edge_safe]
        self._adj = None
        self._weight = np.zeros((m, width))
        self.live_rows, self.live_cols = np.nonzero(self._live)
        self.live_senders = self.index[self.live_rows, self.live_cols]
        self._init_leaving(n, self._delay[self._edge_safe])
        self._fleet: FleetExchange | None = None

    # -- receiving ------------------------------------------------------------------------------

    def _send(self, j: int, step: int) -> None:
        """Hand ``j``'s sample of ``step`` (and any step skipped before it) to its links."""
        for k in range(self.last_put[j] + 1, step + 1):
            for e in self._edges_of[j]:
                arrival = self.models[e].send(k)
                if arrival < 0 or k < step:          # lost, or never received (skipped)
                    self._lost[e].append(k)
                else:
                    heapq.heappush(self._pending[e], (arrival, k, self._seq))
                    self._seq += 1
        self.last_put[j] = step

    def put(self, sender: int, step: int, errors: np.ndarray, left: bool = False) -> None:
        """The errors ``(5, 3)`` ``sender`` shared for ``step`` (steps of a sender in order);
        ``left``: it has left the formation."""
        self._leave_fleet()
        if sender not in self.last_put or step <= self.last_put[sender]:
            raise ValueError(f'errors of {sender} for step {step}: not a sender here, or not '
                             'after its last step')
        if self.real_arrivals:
            if left:
                self.leave(sender, step)
            self._receive(sender, step, errors)
            return
        store_errors(self.errors, self.stamp, step, errors, sender)
        if left:
            self.leave(sender, step)
        self._send(sender, step)

    def _receive(self, j: int, step: int, errors: np.ndarray) -> None:
        """Real arrivals: ``j``'s sample of ``step`` is on every link of ``j`` now; the steps
        it skipped since its last are lost."""
        for e in self._edges_of[j]:
            self._lost[e].extend(range(self.last_put[j] + 1, step))
            self._current_step[e] = step
            self._current[e] = errors
        self.last_put[j] = step

    def put_all(self, step: int, errors: np.ndarray, left=None) -> None:
        """Every agent's errors ``(n, 5, 3)`` of ``step`` (the in-process exchange); ``left``
        ``(n,)`` bool: the agents that have left the formation (or None). From step 0 on, one
        step after the other, every link is stepped at once (``FleetExchange``); otherwise
        link by link, with the same decisions."""
        if self.real_arrivals:
            raise ValueError("put_all: the fleet's exchange in process has no real arrivals "
                             "(arrivals='real' is a node's, on the wall clock)")
        store_errors(self.errors, self.stamp, step, errors)
        self._mark_left(step, left)
        fleet = self._fleet
        if fleet is None and step == 0 and all(v < 0 for v in self.last_put.values()):
            fleet = self._fleet = FleetExchange(self)
        if fleet is not None:
            if fleet.sends(step):
                fleet.send(step)
                return
            self._leave_fleet()
        for j in self.senders:
            self._send(j, step)

    def _leave_fleet(self) -> None:
        """Hand the state of the vectorised exchange to the per-link one (a put, or a step
        out of sequence)."""
        fleet, self._fleet = self._fleet, None
        if fleet is None:
            return
        fleet.hand_over()

    def has(self, sender: int, step: int) -> bool:
        """True when ``sender``'s errors of ``step`` were handed to the inbox."""
        if self._fleet is not None and sender in self.last_put:
            return 0 <= step <= self._fleet.last_step
        return 0 <= step <= self.last_put.get(sender, -1)

    def accepts(self, sender: int, step: int, next_step: int) -> bool:
        """True when ``sender``'s errors of ``step`` come after its last ones and fit without
        overwriting errors still on their way to a receiver whose next step is
        ``next_step``."""
        if sender not in self.last_put:
            return False
        if self.real_arrivals:                  # copied on arrival: any newer step fits
            return self.last_put[sender] < step
        last = self._fleet.last_step if self._fleet is not None else self.last_put[sender]
        return last < step < next_step - self._reach + self.depth

    def missing(self, step: int) -> list[int]:
        """Senders whose samples up to ``step - d_ij`` (any of which may have arrived by
        ``step``) are not all in (none with real arrivals: no step waits)."""
        if self.real_arrivals:
            return []
        fleet = self._fleet
        return [j for j in self.senders if 0 <= step - self._d_min[j] < self.gone_from[j] and
                (fleet.last_step if fleet is not None else self.last_put[j])
                < step - self._d_min[j]]

    # -- using --------------------------------------------------------------------------------

    def adjacency_at(self, step: int) -> np.ndarray:
        """The graph of ``step`` (n, n)."""
        adj = self._graphs[0][1]
        for first, a in self._graphs[1:]:
            if step >= first:
                adj = a
        return adj

    def _arrive(self, step: int) -> None:
        fleet = self._fleet
        if fleet is not None:
            if fleet.arrives(step):
                fleet.arrive(step)
                return
            if step == fleet.arrived:
                return
            self._leave_fleet()
        for e, lost in enumerate(self._lost):
            due = step - self._delay[e]
            while lost and lost[0] <= due:
                lost.popleft()
                self.missed[self._slot_of[e]] += 1
        for e, heap in enumerate(self._pending):
            while heap and heap[0][0] <= step:
                _, k, _ = heapq.heappop(heap)
                self._current_step[e] = k
                self._current[e] = self.errors[k % self.depth, self.links[e].sender]

    def sums(self, step: int) -> np.ndarray:
        """``(m, 5, 3)``: ``sum_j L_ij(step) e_j`` over the edges the policy uses at ``step``
        (slot by slot in ascending sender order: the same floating-point sequence for a
        receiver in every host); sets ``degree``, ``age_steps`` and the counters. Once per
        step; the array is reused at the next."""
        if step == self._last_step:
            return self._sums
        self._last_step = step
        self._arrive(step)
        adj = self.adjacency_at(step)
        if adj is not self._adj:
            # What depends on the step's graph only: its weights a_ij per slot, the edges
            # present, the degree over them and -a_ij.
            self._adj = adj
            self._weight = np.where(self._live, adj[self._rows, self.index], 0.0)
            self._present = self._weight > 0.0
            self._present_degree = np.sum(self._weight * self._present, axis=1)
            self._minus_weight = -self._weight
        edge = self._edge_safe
        used_step = self._current_step[edge]
        age = step - used_step
        present = self._present
        left = self.left_slots(step)
        if left is not None:
            present = present & ~left
        heard = used_step >= 0
        fresh = heard & (age <= self._max_age_slot) & present
        self.stale += present & ~fresh
        use = present & heard if self.policy == 'hold' else fresh
        self.age_steps[...] = np.where(use, age, np.nan)
        self.degree[...] = (np.sum(self._weight * fresh, axis=1) if self.policy == 'drop'
                            else self._present_degree if left is None
                            else np.sum(self._weight * present, axis=1))
        w = np.where(use, self._minus_weight, 0.0)
        acc = self._sums
        acc[:] = 0.0
        current = self._current
        for slot in range(w.shape[1]):
            acc += w[:, slot, None, None] * current[edge[:, slot]]
        return acc

    def write_counts(self, rows: dict, r: int, src=None, dest=None) -> None:
        """Write the last step's age of the errors used, samples lost and steps without fresh
        data into row ``r`` of the trace fields ``neighbour_age_steps``, ``neighbour_missed``
        and ``neighbour_stale`` of ``rows`` (one column per sender; NaN or 0 where no edge):
        the slots ``src`` (default: every live slot) at ``(receiver, sender)`` ``dest``
        (default: the fleet's indices)."""
        if src is None:
            src = (self.live_rows, self.live_cols)
            dest = (self.live_rows, self.live_senders)
        for q, name, empty in ((self.age_steps, 'neighbour_age_steps', np.nan),
                               (self.missed, 'neighbour_missed', 0),
                               (self.stale, 'neighbour_stale', 0)):
            row = rows[name][r]
            row[...] = empty
            row[dest] = q[src]

    def errors_for(self, receiver: int, sender: int, step: int) -> np.ndarray | None:
        """The errors ``(5, 3)`` of ``sender`` that ``receiver`` (an index into
        ``receivers``) used at ``step`` (the last step ``sums`` was called for), or None."""
        if step != self._last_step:
            raise ValueError(f'errors_for: step {step} is not the last step computed '
                             f'({self._last_step})')
        slots = np.flatnonzero(self.index[receiver, :self.count[receiver]] == sender)
        if slots.size == 0:
            raise ValueError(f'agent {sender} is not a neighbour of agent '
                             f'{self.receivers[receiver]}')
        if np.isnan(self.age_steps[receiver, slots[0]]):
            return None
        return self._current[int(self._edge[receiver, slots[0]])].copy()
