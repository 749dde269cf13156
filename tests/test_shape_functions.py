"""The shape functions of the 4- and 10-node tetrahedron, tested directly.

The reference nodes are written out here in the VTK order (not taken from the package), so a
wrong edge order, a wrong vertex or edge function, or a wrong derivative fails: the Kronecker
property at the nodes, partition of unity, exact reproduction of linear (P1) and quadratic (P2)
polynomials and of their gradients, and the gradients against central finite differences.
"""

import numpy as np
import pytest

from modalsuper.geometry.body import TET10_EDGES
from modalsuper.geometry.shape_functions import (dshape, shape, tet4_dshape, tet4_shape,
                                                 tet10_dshape, tet10_shape)

VERTICES = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
#: Edge nodes of the VTK 10-node tetrahedron: the midpoints of (0 1), (1 2), (0 2), (0 3),
#: (1 3), (2 3).
EDGE_NODES = np.array([[0.5, 0.0, 0.0], [0.5, 0.5, 0.0], [0.0, 0.5, 0.0],
                       [0.0, 0.0, 0.5], [0.5, 0.0, 0.5], [0.0, 0.5, 0.5]])
NODES = {1: VERTICES, 2: np.vstack([VERTICES, EDGE_NODES])}

RNG = np.random.default_rng(17)
#: Points inside the reference tetrahedron and outside it (the functions are polynomials).
POINTS = np.vstack([RNG.dirichlet(np.ones(4), size=20)[:, 1:], RNG.uniform(-0.5, 1.5, (10, 3))])


def _monomials(order, xi):
    """Every monomial of degree <= order at xi (..., 3), and their gradients."""
    x, y, z = xi[..., 0], xi[..., 1], xi[..., 2]
    one, zero = np.ones_like(x), np.zeros_like(x)
    vals = [one, x, y, z]
    grads = [(zero, zero, zero), (one, zero, zero), (zero, one, zero), (zero, zero, one)]
    if order == 2:
        vals += [x * x, y * y, z * z, x * y, x * z, y * z]
        grads += [(2 * x, zero, zero), (zero, 2 * y, zero), (zero, zero, 2 * z),
                  (y, x, zero), (z, zero, x), (zero, z, y)]
    return np.stack(vals, axis=-1), np.stack([np.stack(g, axis=-1) for g in grads], axis=-2)


def test_edge_nodes_are_the_midpoints_of_the_vtk_edges():
    # the table above and the package's edge table describe the same element
    np.testing.assert_array_equal(0.5 * VERTICES[TET10_EDGES].sum(axis=1), EDGE_NODES)


@pytest.mark.parametrize("order", [1, 2])
def test_kronecker_property_at_the_nodes(order):
    N = shape(order, NODES[order])
    np.testing.assert_allclose(N, np.eye(len(NODES[order])), rtol=0, atol=1e-15)
    assert N.shape == (len(NODES[order]),) * 2


@pytest.mark.parametrize("order", [1, 2])
def test_partition_of_unity_and_gradients_summing_to_zero(order):
    np.testing.assert_allclose(shape(order, POINTS).sum(axis=-1), 1.0, rtol=0, atol=1e-13)
    for xi in POINTS:
        np.testing.assert_allclose(dshape(order, xi).sum(axis=0), 0.0, rtol=0, atol=1e-13)


@pytest.mark.parametrize("order", [1, 2])
def test_exact_reproduction_of_polynomials_and_their_gradients(order):
    """sum_a N_a(xi) p(X_a) = p(xi) for every polynomial p of degree <= order, and the same
    for the gradients: the element holds the whole space exactly (degree 2: all 10)."""
    P_nodes, _ = _monomials(order, NODES[order])          # (n_nodes, n_mono)
    P, dP = _monomials(order, POINTS)                     # (k, n_mono), (k, n_mono, 3)
    np.testing.assert_allclose(shape(order, POINTS) @ P_nodes, P, rtol=0, atol=1e-13)
    for xi, dp in zip(POINTS, dP):
        np.testing.assert_allclose(dshape(order, xi).T @ P_nodes, dp.T, rtol=0, atol=1e-13)
    if order == 1:  # a P1 element cannot hold x^2: the test can tell the orders apart
        x2 = NODES[1][:, 0] ** 2
        assert np.abs(shape(1, POINTS) @ x2 - POINTS[:, 0] ** 2).max() > 0.1


@pytest.mark.parametrize("order", [1, 2])
def test_gradients_against_central_differences(order):
    h = 1e-6
    for xi in POINTS:
        fd = np.stack([(shape(order, xi + h * e) - shape(order, xi - h * e)) / (2 * h)
                       for e in np.eye(3)], axis=1)   # (n_nodes, 3)
        np.testing.assert_allclose(dshape(order, xi), fd, rtol=0, atol=1e-8)


def test_the_named_functions_and_batches():
    xi = POINTS.reshape(5, 6, 3)
    assert tet4_shape(xi).shape == (5, 6, 4) and tet10_shape(xi).shape == (5, 6, 10)
    np.testing.assert_array_equal(tet10_shape(xi)[2, 3], tet10_shape(xi[2, 3]))
    np.testing.assert_array_equal(shape(1, POINTS), tet4_shape(POINTS))
    np.testing.assert_array_equal(shape(2, POINTS), tet10_shape(POINTS))
    np.testing.assert_array_equal(dshape(1, POINTS[0]), tet4_dshape(POINTS[0]))
    np.testing.assert_array_equal(dshape(2, POINTS[0]), tet10_dshape(POINTS[0]))
    # the barycentrics: N of P1 at xi is (1 - xi1 - xi2 - xi3, xi1, xi2, xi3)
    np.testing.assert_allclose(tet4_shape(POINTS),
                               np.column_stack([1 - POINTS.sum(axis=1), POINTS]), atol=1e-15)
    # a returned gradient is a copy: changing it does not change the next one
    d = tet4_dshape(POINTS[0])
    d[:] = 0.0
    assert np.abs(tet4_dshape(POINTS[0])).sum() == 6.0
