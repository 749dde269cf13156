"""The structured box mesher: counts, volume, orientation, conformity, P2 midpoints."""

import numpy as np
import pytest

from modalsuper.geometry.body import TET10_EDGES
from modalsuper.geometry.structured import box_mesh, cells_in_box
from modalsuper.geometry.validate import check_body, face_components


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("n", [(1, 1, 1), (3, 2, 1)])
def test_counts_volume_orientation(order, n):
    L, b, c = 1.2, 0.7, 0.4
    body = box_mesh(L, b, c, n=n, order=order, origin=(1.0, -2.0, 0.5))
    nx, ny, nz = n
    assert body.order == order
    assert body.n_cells == 6 * nx * ny * nz
    n_pts = (nx + 1) * (ny + 1) * (nz + 1) if order == 1 else (2 * nx + 1) * (2 * ny + 1) * (2 * nz + 1)
    assert body.n_points == n_pts
    vol = body.signed_volumes()
    assert np.all(vol > 0)
    assert vol.sum() == pytest.approx(L * b * c, rel=1e-14)
    np.testing.assert_allclose(body.bounds, [[1.0, -2.0, 0.5], [2.2, -1.3, 0.9]], atol=1e-15)
    check_body(body)  # one piece, manifold, no orphans


def test_conforming_faces():
    body = box_mesh(1.0, 1.0, 1.0, n=3)
    n_pieces, _, max_use = face_components(body.cells)
    assert n_pieces == 1 and max_use == 2
    # a conforming closed box: boundary faces = 2 triangles per grid square
    faces = np.sort(body.cells[:, [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]].reshape(-1, 3), axis=1)
    _, counts = np.unique(faces, axis=0, return_counts=True)
    assert (counts == 1).sum() == 2 * 6 * 9


def test_p2_edge_nodes_are_midpoints_and_shared():
    body = box_mesh(1.0, 0.5, 0.5, n=2, order=2)
    X = body.points[body.cells]
    mid = 0.5 * (X[:, TET10_EDGES[:, 0]] + X[:, TET10_EDGES[:, 1]])
    np.testing.assert_allclose(X[:, 4:], mid, atol=1e-15)
    # the edge node of an edge is the same in every cell sharing it
    pairs = np.sort(body.cells[:, TET10_EDGES].reshape(-1, 2), axis=1)
    key = pairs[:, 0] * body.n_points + pairs[:, 1]
    enode = body.cells[:, 4:].ravel()
    order = np.argsort(key, kind="stable")
    k, e = key[order], enode[order]
    same = k[1:] == k[:-1]
    assert np.all(e[1:][same] == e[:-1][same])


def test_cells_in_box_and_errors():
    body = box_mesh(2.0, 1.0, 1.0, n=(4, 2, 2))
    idx = cells_in_box(body, (0.5, 0.0, 0.0), (1.5, 1.0, 1.0))
    assert idx.size == body.n_cells // 2
    with pytest.raises(ValueError, match="L must be a finite length"):
        box_mesh(0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="order must be 1 or 2"):
        box_mesh(1.0, 1.0, 1.0, order=3)
    with pytest.raises(ValueError, match="n must be"):
        box_mesh(1.0, 1.0, 1.0, n=(1, 0, 1))
    with pytest.raises(ValueError, match="lo <= hi"):
        cells_in_box(body, (1, 1, 1), (0, 0, 0))
