"""The neighbours' shared errors of a set of agents, by sender and step: one class for the
in-process engine (the whole fleet, every sender at once) and for a controller node (one agent,
one message per neighbour).

Agent i at step k uses neighbour j's errors of step ``k - d_ij`` (``d_ij`` per directed edge
j -> i, docs/design.md 2.2 and 3.4). Errors that did not arrive (before step ``d_ij``, or lost) add
nothing to the sum ``sum_j L_ij e_j`` (eq 22 over the neighbours heard), which is the paper's
exchange with zeros before step d. The sum adds the neighbours in ascending index order, the
same floating-point operations in every host.

An agent that leaves the formation (lost: it flies on three rotors,
quav_controller.controller_role) says so with its errors: ``put(..., left=True)`` from the step
it left on. A receiver takes it out of its consensus from the step whose errors of ``k - d_ij``
carry the flag: the sum skips it and ``degree`` (the weights of the neighbours still in, for
X1 = omega1 + omega2 deg and X2 = omega3 + omega4 deg, eqs 22, 35) drops its weight, the drop
renormalisation of the network model (docs/design.md 4.9). Every host decides alike: it holds
the errors of ``k - d_ij`` before it computes step k. A sender can also be taken out from a
step on by ``leave(sender, step)`` (a controller node that died, ``gone``: the simulator's
notice; no step waits for it then).
"""

import numpy as np

from quav_controller.interface import ERROR_ROWS
from quav_core.errors import ConfigError
from quav_core.graph import laplacian
from quav_core.jit import kernel

# ``left_from`` of a sender still in the formation.
NEVER = np.iinfo(np.int64).max


class LeavingSenders:
    """Which senders have left the formation (module docstring), for both inboxes: from which
    of their steps (``left_from``), which are gone for good (no step waits for them:
    ``gone_from``), and whether anyone has (``anyone_left``, the hot path's test). A subclass
    calls ``_init_leaving(n, slot_delay)`` with the delay ``(m, width)`` of each of its slots."""

    def _init_leaving(self, n: int, slot_delay: np.ndarray) -> None:
        self.left_from = np.full(n, NEVER, dtype=np.int64)
        self.gone_from = np.full(n, NEVER, dtype=np.int64)
        self.anyone_left = False
        self._slot_delay = slot_delay

    def _mark_left(self, step: int, left) -> None:
        """The agents with ``left`` ``(n,)`` (or None) left by their errors of ``step``."""
        if left is not None and left.any():
            self.left_from[left] = np.minimum(self.left_from[left], step)
            self.anyone_left = True

    def leave(self, sender: int, step: int, gone: bool = False) -> None:
        """Take ``sender`` out of the receivers' consensus from its errors of ``step`` on;
        ``gone``: it sends nothing from then on (its node died), so no step waits for it."""
        self.left_from[sender] = min(int(self.left_from[sender]), step)
        self.anyone_left = True
        if gone:
            self.gone_from[sender] = min(int(self.gone_from[sender]), step)

    def left_slots(self, step: int) -> np.ndarray | None:
        """``(m, width)`` bool: the slots whose sender has left by the errors a receiver uses
        at ``step`` (those of ``step - d_ij``); None while every sender is in."""
        if not self.anyone_left:
            return None
        return self._live & (step - self._slot_delay >= self.left_from[self.index])


class NeighbourInbox(LeavingSenders):
    """Errors ``(5, 3)`` of the neighbours of ``receivers`` (indices into the graph).

    Parameters
    ----------
    adjacency : (n, n) array
        Symmetric, non-negative weights c_ij.
    receivers : tuple of int
        The agents whose neighbours' errors this inbox holds (m of them).
    delay_steps : int or (n, n) int array
        ``d_ij``: receiver i uses sender j's errors of step ``k - d_ij``.
    """

    def __init__(self, adjacency, receivers: tuple[int, ...], delay_steps):
        adj = np.asarray(adjacency, dtype=float)
        n = adj.shape[0]
        lap = laplacian(adj)
        delay = np.broadcast_to(np.asarray(delay_steps, dtype=np.int64), (n, n))
        if np.any(delay < 0):
            raise ConfigError('timing.neighbour_delay_steps', delay_steps, 'steps >= 0')
        self.receivers = tuple(int(i) for i in receivers)
        nbrs = [np.flatnonzero(adj[i] > 0) for i in self.receivers]
        width = max((len(v) for v in nbrs), default=0)
        m = len(self.receivers)
        self.index = np.zeros((m, width), dtype=np.int64)
        self.weight = np.zeros((m, width))
        self.delay = np.zeros((m, width), dtype=np.int64)
        self.count = np.array([len(v) for v in nbrs], dtype=np.int64)
        for r, (i, v) in enumerate(zip(self.receivers, nbrs)):
            self.index[r, :len(v)] = v
            self.weight[r, :len(v)] = lap[i, v]
            self.delay[r, :len(v)] = delay[i, v]
        self.senders = tuple(sorted({int(j) for v in nbrs for j in v}))
        # (sender, delay) of every edge, and each sender's delay range: looked up per message.
        self._edges = [(int(self.index[r, s]), int(self.delay[r, s]))
                       for r in range(m) for s in range(int(self.count[r]))]
        self._delay_range = {j: (min(d for i, d in self._edges if i == j),
                                 max(d for i, d in self._edges if i == j))
                             for j in self.senders}
        self.max_delay = int(self.delay.max()) if self.delay.size else 0
        # A slot is overwritten only by a step ``depth`` later, when no receiver needs it.
        self.depth = self.max_delay + 2
        self.errors = np.zeros((self.depth, n, ERROR_ROWS, 3))
        self.stamp = np.full((self.depth, n), -1, dtype=np.int64)
        self._sums = np.zeros((m, ERROR_ROWS, 3))
        # The degree over the neighbours still in (all of them until one leaves).
        self.degree = -np.sum(self.weight, axis=1)
        self._live = np.arange(width)[None, :] < self.count[:, None]
        self._init_leaving(n, self.delay)

    def put(self, sender: int, step: int, errors: np.ndarray, left: bool = False) -> None:
        """The errors ``(5, 3)`` ``sender`` shared for ``step``; ``left``: it has left the
        formation (module docstring)."""
        store_errors(self.errors, self.stamp, step, errors, sender)
        if left:
            self.leave(sender, step)

    def put_all(self, step: int, errors: np.ndarray, left=None) -> None:
        """Every agent's errors ``(n, 5, 3)`` of ``step`` (the in-process exchange);
        ``left`` ``(n,)`` bool: the agents that have left the formation (or None)."""
        store_errors(self.errors, self.stamp, step, errors)
        self._mark_left(step, left)

    def has(self, sender: int, step: int) -> bool:
        """True when ``sender``'s errors of ``step`` are held."""
        return step >= 0 and int(self.stamp[step % self.depth, sender]) == step

    def errors_for(self, receiver: int, sender: int, step: int) -> np.ndarray | None:
        """The errors ``(5, 3)`` of ``sender`` that ``receiver`` (an index into ``receivers``)
        uses at ``step``, those of step ``step - d_ij``; None when nothing arrived (before
        step ``d_ij``, or not received). ``sender`` must be a neighbour of ``receiver``."""
        slots = np.flatnonzero(self.index[receiver, :self.count[receiver]] == sender)
        if slots.size == 0:
            raise ValueError(f'agent {sender} is not a neighbour of agent '
                             f'{self.receivers[receiver]}')
        used = step - int(self.delay[receiver, slots[0]])
        if not self.has(sender, used) or used >= self.left_from[sender]:
            return None
        return self.errors[used % self.depth, sender].copy()

    def accepts(self, sender: int, step: int, next_step: int) -> bool:
        """True when ``sender``'s errors of ``step`` may still be used by a receiver whose next
        step is ``next_step`` and fit without overwriting errors still needed."""
        if sender not in self._delay_range:
            return False
        d_min, d_max = self._delay_range[sender]
        return next_step - d_max <= step < next_step - d_min + self.depth

    def missing(self, step: int) -> list[int]:
        """Senders whose errors the receivers need for ``step`` and that have not arrived."""
        out = []
        depth, stamp = self.depth, self.stamp
        gone_from = self.gone_from
        for j, d in self._edges:
            s = step - d
            if 0 <= s < gone_from[j] and stamp[s % depth, j] != s and j not in out:
                out.append(j)
        return out

    def sums(self, step: int) -> np.ndarray:
        """``(m, 5, 3)``: ``sum_j L_ij e_j(step - d_ij)`` over the neighbours j heard and
        still in the formation; sets ``degree``.

        The array is reused at the next call."""
        _inbox_sums(self.errors, self.stamp, step, self.index, self.weight, self.delay,
                    self.count, self.left_from, self._sums)
        if self.anyone_left:
            self.degree[...] = -np.sum(np.where(self.left_slots(step), 0.0, self.weight),
                                       axis=1)
        return self._sums


def store_errors(ring: np.ndarray, stamp: np.ndarray, step: int, errors,
                 sender: int | None = None) -> None:
    """Copy ``errors`` of ``step`` into the ring buffer ``ring`` (depth, n, 5, 3) and its
    ``stamp`` (depth, n): one sender's ``(5, 3)``, or every agent's ``(n, 5, 3)`` when
    ``sender`` is None (ValueError for another shape)."""
    errors = np.asarray(errors)
    shape = ring.shape[2:] if sender is not None else ring.shape[1:]
    if errors.shape != shape:
        who = f'errors of {sender}' if sender is not None else 'errors'
        raise ValueError(f'{who}: expected shape {shape}, got {errors.shape}')
    slot = step % ring.shape[0]
    if sender is None:
        ring[slot] = errors                      # a copy into float64 storage
        stamp[slot] = step
    else:
        ring[slot, sender] = errors
        stamp[slot, sender] = step


@kernel
def _inbox_sums(errors, stamp, step, index, weight, delay, count, left_from, acc):
    """``acc_r = (((0 + w_r0 e_r0) + w_r1 e_r1) + ...)`` over the neighbours whose errors of
    ``step - d`` are held and that had not left the formation by then."""
    depth = errors.shape[0]
    for r in range(index.shape[0]):
        for row in range(acc.shape[1]):
            for c in range(acc.shape[2]):
                acc[r, row, c] = 0.0
        for slot in range(count[r]):
            s = step - delay[r, slot]
            if s < 0:
                continue
            j = index[r, slot]
            b = s % depth
            if stamp[b, j] != s or s >= left_from[j]:
                continue
            w = weight[r, slot]
            for row in range(acc.shape[1]):
                for c in range(acc.shape[2]):
                    acc[r, row, c] = acc[r, row, c] + w * errors[b, j, row, c]
