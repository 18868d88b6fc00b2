"""Laplacian and connectivity of the communication graph."""

import numpy as np

from quav_core.graph import CommunicationGraph, is_connected, laplacian

RING4 = np.array([[0, 1, 0, 1], [1, 0, 1, 0], [0, 1, 0, 1], [1, 0, 1, 0]], dtype=float)


def test_laplacian_of_ring():
    lap = laplacian(RING4)
    np.testing.assert_array_equal(np.diag(lap), [2, 2, 2, 2])
    np.testing.assert_array_equal(lap.sum(axis=1), 0.0)
    eig = np.linalg.eigvalsh(lap)
    np.testing.assert_allclose(eig, [0, 2, 2, 4], atol=1e-12)  # semidefinite, not definite


def test_weighted_omega_matrix_is_definite():
    """Lemma 3 needs w1 I + w2 L, not L, to be positive definite."""
    eig = np.linalg.eigvalsh(1.0 * np.eye(4) + 0.001 * laplacian(RING4))
    assert eig.min() > 0.0


def test_connectivity():
    assert is_connected(RING4)
    split = np.array([[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]])
    assert not is_connected(split)


def test_neighbours_and_weights():
    graph = CommunicationGraph(RING4)
    assert graph.neighbours(0) == (1, 3)
    assert graph.neighbour_weights(2) == {1: -1.0, 3: -1.0}


def test_components_of_the_graph_without_some_nodes():
    from quav_core.graph import components
    assert components(RING4) == [[0, 1, 2, 3]]
    assert components(RING4, [False, True, True, True]) == [[1, 2, 3]]      # a path: whole
    assert components(RING4, [False, True, False, True]) == [[1], [3]]      # fell apart
    path = np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]])
    assert components(path, [True, False, True]) == [[0], [2]]
    assert components(path, [False, False, False]) == []
