"""Sums of neighbours' shared errors, ``sum_j L_ij e_j``, computed the same way in every host.

A controller node adds its neighbours' messages in ascending agent order; the in-process
engine does the same additions, one neighbour slot at a time for the whole fleet, so both give
the same floating-point result.
"""

from typing import Sequence

import numpy as np

from quav_controller.interface import ERROR_ROWS
from quav_core.graph import laplacian
from quav_core.jit import kernel


def neighbour_sum(weights: Sequence[float], errors: Sequence[np.ndarray]) -> np.ndarray:
    """``sum_j w_j e_j`` for one agent, in the order given; each ``e_j`` is ``(5, 3)``."""
    acc = np.zeros((ERROR_ROWS, 3))
    for w, err in zip(weights, errors):
        acc = acc + w * err
    return acc


class NeighbourTable:
    """Neighbour indices and Laplacian weights of every agent, padded to the largest degree."""

    def __init__(self, adjacency: np.ndarray):
        adj = np.asarray(adjacency, dtype=float)
        lap = laplacian(adj)
        n = adj.shape[0]
        nbrs = [np.flatnonzero(adj[i] > 0) for i in range(n)]
        width = max((len(v) for v in nbrs), default=0)
        self.index = np.zeros((n, width), dtype=int)
        self.weight = np.zeros((n, width))
        for i, v in enumerate(nbrs):
            self.index[i, :len(v)] = v
            self.weight[i, :len(v)] = lap[i, v]
        self.count = np.array([len(v) for v in nbrs])

    def sums(self, errors: np.ndarray) -> np.ndarray:
        """``(n, 5, 3)`` neighbour sums of the fleet's errors ``(n, 5, 3)``."""
        acc = np.zeros(errors.shape)
        _table_sums(np.ascontiguousarray(errors, dtype=float), self.index, self.weight,
                    self.count, acc)
        return acc


@kernel
def _table_sums(errors, index, weight, count, acc):
    """``acc_i = (((0 + w_i0 e_i0) + w_i1 e_i1) + ...)``, as ``neighbour_sum`` adds."""
    for i in range(errors.shape[0]):
        for slot in range(count[i]):
            j, w = index[i, slot], weight[i, slot]
            for row in range(errors.shape[1]):
                for c in range(errors.shape[2]):
                    acc[i, row, c] = acc[i, row, c] + w * errors[j, row, c]
