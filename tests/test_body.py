"""The Body value and the mesh checks."""

import numpy as np
import pytest

from modalsuper.geometry import Body, MeshError, check_body, face_components, orient_cells
from modalsuper.geometry.structured import box_mesh
from modalsuper.geometry.validate import p2_jacobian_min

UNIT_TET = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])


def test_body_is_frozen_and_read_only():
    b = box_mesh(1.0, 1.0, 1.0, n=(1, 1, 1))
    with pytest.raises(AttributeError):
        b.points = b.points
    with pytest.raises(ValueError):
        b.points[0, 0] = 5.0
    with pytest.raises(TypeError):
        b.regions["x"] = np.array([0])


def test_body_shape_errors_name_the_problem():
    with pytest.raises(ValueError, match=r"points must have shape \(n_points, 3\)"):
        Body(np.zeros((4, 2)), [[0, 1, 2, 3]])
    with pytest.raises(ValueError, match="cells must have shape"):
        Body(UNIT_TET, [[0, 1, 2]])
    with pytest.raises(ValueError, match="outside 0..3"):
        Body(UNIT_TET, [[0, 1, 2, 4]])
    with pytest.raises(ValueError, match="region 'r' indexes cells outside"):
        Body(UNIT_TET, [[0, 1, 2, 3]], regions={"r": [1]})
    with pytest.raises(ValueError, match="landmark 'p' must be 3 finite"):
        Body(UNIT_TET, [[0, 1, 2, 3]], landmarks={"p": [0, np.nan, 0]})


def test_derived_quantities_and_transforms():
    b = box_mesh(2.0, 1.0, 0.5, n=(2, 2, 2))
    assert b.order == 1
    np.testing.assert_allclose(b.signed_volumes().sum(), 1.0, rtol=1e-14)
    assert np.all(b.signed_volumes() > 0)
    np.testing.assert_allclose(b.bounds, [[0, 0, 0], [2, 1, 0.5]])
    c = b.with_landmarks(tip=[2.0, 0.5, 0.25]).with_node_sets(end=[0, 1]).with_regions(all=range(b.n_cells))
    assert set(c.landmarks) == {"tip"} and not b.landmarks
    assert c.region_mask("all").all()
    assert np.array_equal(c.region_nodes("all"), np.arange(c.n_points))
    with pytest.raises(KeyError, match="known regions"):
        c.region_mask("nope")


def test_orient_cells_flips_and_counts_p1_and_p2():
    b = box_mesh(1.0, 1.0, 1.0, n=(2, 1, 1), order=2)
    cells = np.array(b.cells)
    flip = [0, 3, 5]
    cells[flip] = cells[flip][:, [0, 2, 1, 3, 6, 5, 4, 7, 9, 8]]
    fixed, n = orient_cells(b.points, cells)
    assert n == 3
    # flipping back gives a positively oriented cell whose edge nodes are
    # still the midpoints of the edges they are attached to
    body = check_body(Body(b.points, fixed))
    p = body.points
    for (i, j), e in zip([[0, 1], [1, 2], [0, 2], [0, 3], [1, 3], [2, 3]], range(4, 10)):
        np.testing.assert_allclose(p[body.cells[:, e]], 0.5 * (p[body.cells[:, i]] + p[body.cells[:, j]]))


def test_face_connectivity_not_node_connectivity():
    # two tetrahedra sharing one vertex only: two pieces
    pts = np.vstack([UNIT_TET, UNIT_TET[1:] * -1.0])
    cells = [[0, 1, 2, 3], [0, 5, 4, 6]]
    cells, _ = orient_cells(pts, cells)
    n, labels, _ = face_components(cells)
    assert n == 2 and set(labels) == {0, 1}
    with pytest.raises(MeshError, match="2 face-connected pieces"):
        check_body(Body(pts, cells))
    # sharing an edge: still two pieces
    pts2 = np.vstack([UNIT_TET, [[0.3, -1, 0.2], [0.2, -1, -0.5]]])
    cells2, _ = orient_cells(pts2, [[0, 1, 2, 3], [0, 1, 4, 5]])
    assert face_components(cells2)[0] == 2


def test_check_body_errors():
    b = box_mesh(1.0, 1.0, 1.0, n=(1, 1, 1))
    pts = np.vstack([b.points, [[5.0, 5, 5]]])
    with pytest.raises(MeshError, match="1 orphan node"):
        check_body(Body(pts, b.cells))
    pts = np.array(b.points)
    pts[3] = np.nan
    with pytest.raises(MeshError, match="1 node.* NaN"):
        check_body(Body(pts, b.cells))
    flat = UNIT_TET.copy()
    flat[3] = [0.3, 0.3, 0.0]
    with pytest.raises(MeshError, match="1 degenerate cell"):
        check_body(Body(flat, [[0, 1, 2, 3]]))
    with pytest.raises(MeshError, match="1 negatively oriented"):
        check_body(Body(UNIT_TET, [[0, 2, 1, 3]]))


def test_p2_jacobian_detects_inverted_curved_cell():
    b = box_mesh(1.0, 1.0, 1.0, n=(1, 1, 1), order=2)
    assert np.allclose(p2_jacobian_min(b.points, b.cells), 1.0)
    pts = np.array(b.points)
    c0 = b.cells[0]
    # drag one edge node far across the cell
    pts[c0[4]] = pts[c0[3]] + 2.0 * (pts[c0[3]] - pts[c0[4]])
    assert p2_jacobian_min(pts, b.cells)[0] <= 0
    with pytest.raises(MeshError, match="curved 10-node cell"):
        check_body(Body(pts, b.cells))
