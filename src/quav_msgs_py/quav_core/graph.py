"""The undirected communication graph of the formation and its Laplacian (docs/design.md 1.3)."""

from dataclasses import dataclass

import numpy as np


def laplacian(adjacency: np.ndarray) -> np.ndarray:
    """L = B - C for an adjacency matrix C with zero diagonal; B is the degree matrix."""
    c = np.asarray(adjacency, dtype=float)
    return np.diag(c.sum(axis=1)) - c


def is_connected(adjacency: np.ndarray) -> bool:
    """True when every node can reach every other over edges of positive weight."""
    c = np.asarray(adjacency) > 0
    n = c.shape[0]
    seen = {0}
    frontier = [0]
    while frontier:
        i = frontier.pop()
        for j in np.flatnonzero(c[i]):
            if int(j) not in seen:
                seen.add(int(j))
                frontier.append(int(j))
    return len(seen) == n


def components(adjacency: np.ndarray, keep=None) -> list[list[int]]:
    """The connected parts of the graph over the nodes ``keep`` (bool (n,); default all):
    lists of node indices, each ascending, in the order of their first node."""
    c = np.asarray(adjacency) > 0
    n = c.shape[0]
    keep = np.ones(n, dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
    seen = ~keep
    parts = []
    for start in range(n):
        if seen[start]:
            continue
        seen[start] = True
        part, frontier = [start], [start]
        while frontier:
            i = frontier.pop()
            for j in np.flatnonzero(c[i] & ~seen):
                seen[j] = True
                part.append(int(j))
                frontier.append(int(j))
        parts.append(sorted(part))
    return parts


@dataclass(frozen=True)
class CommunicationGraph:
    """Who talks to whom, and with what weight.

    Attributes
    ----------
    adjacency : (n, n) array
        Symmetric weights c_ij >= 0 with c_ii = 0.
    """

    adjacency: np.ndarray

    @property
    def laplacian(self) -> np.ndarray:
        """(n, n) Laplacian L = B - C."""
        return laplacian(self.adjacency)

    def neighbours(self, i: int) -> tuple[int, ...]:
        """Indices j != i with c_ij > 0, ascending."""
        return tuple(int(j) for j in np.flatnonzero(self.adjacency[i] > 0))

    def neighbour_weights(self, i: int) -> dict[int, float]:
        """Laplacian entries L_ij (= -c_ij) of agent i's neighbours."""
        lap = self.laplacian
        return {j: float(lap[i, j]) for j in self.neighbours(i)}
