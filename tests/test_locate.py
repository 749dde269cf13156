"""Point location: reference coordinates, faces/edges/vertices, curved P2, outside points,
interpolation matrices, the horse landmarks."""

import time

import numpy as np
import pytest

from modalsuper.geometry import Body, box_mesh
from modalsuper.geometry.body import TET10_EDGES
from modalsuper.geometry.locate import (
    LOCATE_TOL,
    OutsideBodyError,
    boundary_triangles,
    interpolation_matrix,
    interpolation_matrix_from,
    locate_points,
    surface_distance,
)
from modalsuper.geometry.shape_functions import shape

L, B, C = 1.0, 0.6, 0.4
ORIGIN = np.array([10.0, -3.0, 2.0])  # off the origin: Newton must work in local coordinates


def box(order, n=(3, 2, 2)):
    return box_mesh(L, B, C, n=n, order=order, origin=ORIGIN)


def warped_box(n=(3, 2, 2)):
    """A P2 box whose nodes (vertices and edge nodes) are moved by a smooth warp: curved cells."""
    base = box(2, n)
    p = base.points - ORIGIN
    q = p.copy()
    q[:, 0] += 0.04 * np.sin(np.pi * p[:, 1] / B) * np.sin(np.pi * p[:, 2] / C)
    q[:, 1] += 0.03 * np.sin(np.pi * p[:, 0] / L)
    q[:, 2] += 0.02 * np.cos(np.pi * p[:, 0] / L) * np.sin(np.pi * p[:, 1] / B)
    return Body(q + ORIGIN, base.cells)


def map_xi(body, cells, xi):
    """x(xi) through the cell's own shape functions, (k, 3)."""
    return np.einsum("ka,kad->kd", shape(body.order, xi), body.points[body.cells[cells]])


def random_xi(rng, k, margin=1e-3):
    """k reference points strictly inside the reference tet (every barycentric > margin)."""
    out = []
    while len(out) < k:
        z = rng.random(3)
        if min(1.0 - z.sum(), *z) > margin:
            out.append(z)
    return np.array(out)


def min_bary(xi):
    return np.column_stack([1.0 - xi.sum(axis=1), xi]).min(axis=1)


def curvature(body):
    X = body.points[body.cells]
    mid = 0.5 * (X[:, TET10_EDGES[:, 0]] + X[:, TET10_EDGES[:, 1]])
    return np.linalg.norm(X[:, 4:] - mid, axis=2).max(axis=1)


@pytest.mark.parametrize("make", [lambda: box(1), lambda: box(2), warped_box],
                         ids=["P1", "P2", "P2-curved"])
def test_interior_points_recover_cell_and_reference_coordinates(make):
    body = make()
    rng = np.random.default_rng(1)
    cells = rng.integers(0, body.n_cells, 300)
    xi = random_xi(rng, 300)
    x = map_xi(body, cells, xi)
    got_cells, got_xi = locate_points(body, x)
    np.testing.assert_array_equal(got_cells, cells)
    np.testing.assert_allclose(got_xi, xi, rtol=0, atol=1e-11)
    np.testing.assert_allclose(map_xi(body, got_cells, got_xi), x, rtol=0, atol=1e-12)


def test_curved_cells_are_really_curved_and_points_outside_their_chords_are_found():
    body = warped_box()
    assert curvature(body).max() > 1e-3
    rng = np.random.default_rng(2)
    # points on the curved boundary faces: xi on face L0 = 0 of boundary cells
    tri = boundary_triangles(body)
    owner = []
    for t in tri:  # the cell owning each boundary face (vertex 0 opposite the face)
        hit = np.flatnonzero(np.isin(body.vertex_cells, t).sum(axis=1) == 3)
        owner.append(hit[0])
    owner = np.array(owner)
    face_xi, cells = [], []
    for c, t in zip(owner, tri):
        opp = [j for j in range(4) if body.vertex_cells[c, j] not in t][0]
        lam = rng.dirichlet(np.ones(3))
        bary = np.insert(lam, opp, 0.0)
        face_xi.append(bary[1:])
        cells.append(c)
    cells, face_xi = np.array(cells), np.array(face_xi)
    x = map_xi(body, cells, face_xi)
    # some of these lie outside their cell's straight vertex tetrahedron (the face bulges)
    v = body.points[body.vertex_cells[cells]]
    T = np.stack([v[:, 1] - v[:, 0], v[:, 2] - v[:, 0], v[:, 3] - v[:, 0]], axis=2)
    straight = np.linalg.solve(T, (x - v[:, 0])[..., None])[..., 0]
    assert (min_bary(straight) < -1e-4).sum() > 10
    got_cells, got_xi = locate_points(body, x)
    np.testing.assert_array_equal(got_cells, cells)
    np.testing.assert_allclose(map_xi(body, got_cells, got_xi), x, rtol=0, atol=1e-12)
    assert np.all(min_bary(got_xi) >= -LOCATE_TOL)


@pytest.mark.parametrize("order", [1, 2])
def test_vertices_edges_and_faces_are_never_missed(order):
    body = box(order)
    vc = body.points[body.vertex_cells]  # (m, 4, 3)
    edges = 0.5 * (vc[:, TET10_EDGES[:, 0]] + vc[:, TET10_EDGES[:, 1]]).reshape(-1, 3)
    faces = np.stack([vc[:, [j for j in range(4) if j != i]].mean(axis=1) for i in range(4)],
                     axis=1).reshape(-1, 3)
    rng = np.random.default_rng(3)
    w = rng.dirichlet(np.ones(2), size=len(edges))
    on_edges = (w[:, :1] * vc[:, TET10_EDGES[:, 0]].reshape(-1, 3)
                + w[:, 1:] * vc[:, TET10_EDGES[:, 1]].reshape(-1, 3))
    x = np.vstack([body.points, edges, faces, on_edges])
    cells, xi = locate_points(body, x)
    assert np.all(cells >= 0)
    assert np.all(min_bary(xi) >= -LOCATE_TOL)
    np.testing.assert_allclose(map_xi(body, cells, xi), x, rtol=0, atol=1e-12)


def test_shared_face_picks_the_lowest_cell_index_whatever_the_query_order():
    body = box(1)
    vc = body.vertex_cells
    # an interior face shared by two cells
    faces = np.sort(vc[:, [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]].reshape(-1, 3), axis=1)
    _, inv, counts = np.unique(faces, axis=0, return_inverse=True, return_counts=True)
    shared = np.flatnonzero(counts[inv.ravel()] == 2)
    f = shared[0]
    owners = np.flatnonzero(inv.ravel() == inv.ravel()[f]) // 4
    assert len(owners) == 2
    x = body.points[faces[f]].mean(axis=0)
    rng = np.random.default_rng(4)
    others = map_xi(body, rng.integers(0, body.n_cells, 20), random_xi(rng, 20))
    for batch in (x[None], np.vstack([others, x]), np.vstack([x, others[::-1]])):
        cells, _ = locate_points(body, batch)
        assert cells[np.flatnonzero(np.all(batch == x, axis=1))[0]] == owners.min()


def test_graded_mesh_small_and_large_cells():
    # x -> x**3 grading: cell sizes vary by ~30x, several bounding-radius classes
    base = box_mesh(1.0, 1.0, 1.0, n=(12, 3, 3), order=1)
    p = base.points.copy()
    p[:, 0] = p[:, 0] ** 3
    body = Body(p, base.cells)
    rng = np.random.default_rng(5)
    cells = rng.integers(0, body.n_cells, 500)
    xi = random_xi(rng, 500, margin=0.0)
    x = map_xi(body, cells, xi)
    got, got_xi = locate_points(body, x)
    np.testing.assert_allclose(map_xi(body, got, got_xi), x, rtol=0, atol=1e-12)


@pytest.mark.parametrize("order", [1, 2])
def test_outside_point_raises_with_its_distance(order):
    body = box(order)
    inside = ORIGIN + [0.5, 0.3, 0.2]
    beyond_face = ORIGIN + [L + 0.3, B / 2, C / 2]
    beyond_edge = ORIGIN + [L + 0.3, B + 0.4, C / 2]  # nearest: the edge x = L, y = B
    with pytest.raises(OutsideBodyError, match=r"2 points lie outside the body: point 1 \('far'\)"
                       r" at \(11\.3, -2\.7, 2\.2\) m is 0\.3 m from the surface") as err:
        locate_points(body, [inside, beyond_face, beyond_edge], names=["in", "far", "corner"])
    e = err.value
    assert isinstance(e, ValueError)
    np.testing.assert_array_equal(e.indices, [1, 2])
    assert e.names == ("far", "corner")
    np.testing.assert_allclose(e.distances, [0.3, 0.5], rtol=0, atol=1e-12)
    np.testing.assert_allclose(surface_distance(body, [inside, beyond_face]), [0.2, 0.3],
                               rtol=0, atol=1e-12)
    with pytest.raises(OutsideBodyError, match=r"1 point lies outside the body: point 0 at"):
        interpolation_matrix(body, beyond_face)


def test_point_just_outside_within_tol_is_accepted_and_further_is_not():
    body = box(1)
    x = ORIGIN + [L + 1e-13, B / 3, C / 3]
    cells, xi = locate_points(body, x)
    np.testing.assert_allclose(map_xi(body, cells, xi), [x], rtol=0, atol=1e-12)
    with pytest.raises(OutsideBodyError, match="1e-06 m from the surface"):
        locate_points(body, ORIGIN + [L + 1e-6, B / 3, C / 3])


@pytest.mark.parametrize("make", [lambda: box(1), lambda: box(2), warped_box],
                         ids=["P1", "P2", "P2-curved"])
def test_interpolation_reproduces_linear_fields_and_rows_sum_to_one(make):
    body = make()
    rng = np.random.default_rng(6)
    x = map_xi(body, rng.integers(0, body.n_cells, 100), random_xi(rng, 100, margin=0.0))
    A = interpolation_matrix(body, x)
    assert A.shape == (300, 3 * body.n_points) and A.format == "csr"
    G, g = rng.standard_normal((3, 3)), rng.standard_normal(3)
    u = body.points @ G.T + g  # u(x) = G x + g at the nodes
    np.testing.assert_allclose(A @ u.ravel(), (x @ G.T + g).ravel(), rtol=0, atol=1e-11)
    # each row sums to one and only touches its own component's DOFs
    np.testing.assert_allclose(np.asarray(A.sum(axis=1)).ravel(), 1.0, rtol=0, atol=1e-14)
    coo = A.tocoo()
    assert np.all(coo.col % 3 == coo.row % 3)
    assert A.nnz == 300 * body.cells.shape[1]


def test_p2_interpolation_reproduces_quadratic_fields_on_straight_cells():
    body = box(2)
    rng = np.random.default_rng(7)
    x = map_xi(body, rng.integers(0, body.n_cells, 100), random_xi(rng, 100, margin=0.0))
    Q = rng.standard_normal((3, 3, 3))

    def field(p):
        return np.einsum("cij,ki,kj->kc", Q, p - ORIGIN, p - ORIGIN) + (p - ORIGIN)

    A = interpolation_matrix(body, x)
    np.testing.assert_allclose(A @ field(body.points).ravel(), field(x).ravel(),
                               rtol=0, atol=1e-12)
    # P1 does not reproduce it (the test can fail)
    A1 = interpolation_matrix(box(1), x)
    assert np.abs(A1 @ field(box(1).points).ravel() - field(x).ravel()).max() > 1e-3


#: The 10-node tetrahedron by hand (VTK order): vertex a is L_a (2 L_a - 1), edge node (a b)
#: is 4 L_a L_b, the edges in this order.
VTK_EDGES = ((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))


def _by_brute_force(body, x):
    """Cell (lowest index containing x) and barycentrics of x in its straight vertex tet."""
    v = body.points[body.vertex_cells]                                  # (m, 4, 3)
    T = np.stack([v[:, 1] - v[:, 0], v[:, 2] - v[:, 0], v[:, 3] - v[:, 0]], axis=2)
    cells, bary = [], []
    for p in x:
        lam = np.linalg.solve(T, (p - v[:, 0])[..., None])[..., 0]   # (m, 3)
        L = np.column_stack([1.0 - lam.sum(axis=1), lam])
        c = int(np.flatnonzero(L.min(axis=1) >= -1e-12)[0])
        cells.append(c)
        bary.append(L[c])
    return np.array(cells), np.array(bary)


@pytest.mark.parametrize("order", [1, 2])
def test_interpolation_matrix_entries_from_barycentrics_by_hand(order):
    """Each row against the shape functions written out from the barycentrics of a point,
    found by brute force over every cell (no Newton, no `shape`, no `locate_points`)."""
    body = box(order)
    rng = np.random.default_rng(11)
    pick = rng.integers(0, body.n_cells, 12)
    lam = rng.dirichlet(np.ones(4), size=12) * 0.96 + 0.01       # strictly inside a cell
    v = body.points[body.vertex_cells[pick]]
    x = np.einsum("ka,kad->kd", lam, v)
    cells, L = _by_brute_force(body, x)
    np.testing.assert_array_equal(cells, pick)
    if order == 1:
        N = L
    else:
        N = np.column_stack([L * (2 * L - 1)] + [4 * L[:, a] * L[:, b] for a, b in VTK_EDGES])
    want = np.zeros((3 * len(x), 3 * body.n_points))
    for i, (c, n_i) in enumerate(zip(cells, N)):
        for node, value in zip(body.cells[c], n_i):
            for comp in range(3):
                want[3 * i + comp, 3 * node + comp] += value
    A = interpolation_matrix(body, x).toarray()
    np.testing.assert_allclose(A, want, rtol=0, atol=1e-12)
    got_cells, xi = locate_points(body, x)
    np.testing.assert_array_equal(got_cells, cells)
    np.testing.assert_allclose(interpolation_matrix_from(body, got_cells, xi).toarray(), want,
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(xi, L[:, 1:], rtol=0, atol=1e-12)  # straight cells: xi = L1..L3


def test_interpolation_matrix_from_validation():
    body = box(2)
    with pytest.raises(ValueError, match="cells must index 0..71"):
        interpolation_matrix_from(body, [72], [[0.1, 0.1, 0.1]])
    with pytest.raises(ValueError, match=r"xi must be finite with shape \(k, 3\) = \(1, 3\)"):
        interpolation_matrix_from(body, [0], [0.1, 0.1, 0.1])


def test_boundary_triangles_and_validation():
    body = box(2)
    assert boundary_triangles(body).shape == (2 * 2 * (2 * 2 + 3 * 2 + 3 * 2), 3)
    cells, xi = locate_points(body, np.empty((0, 3)))
    assert cells.shape == (0,) and xi.shape == (0, 3)
    with pytest.raises(ValueError, match=r"x must have shape \(k, 3\)"):
        locate_points(body, np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"x must be finite; point 1 is \[nan, 0.0, 0.0\]"):
        locate_points(body, [[10.1, -2.9, 2.1], [np.nan, 0, 0]])
    with pytest.raises(ValueError, match=r"tol must be a number in \[0, 0.1\].*got -1"):
        locate_points(body, ORIGIN + 0.1, tol=-1)
    with pytest.raises(ValueError, match="names must give one name per point"):
        locate_points(body, ORIGIN + 0.1, names=["a", "b"])
    with pytest.raises(TypeError, match="body must be a modalsuper.geometry.Body"):
        locate_points(body.points, ORIGIN + 0.1)


@pytest.mark.gmsh
def test_horse_landmarks_are_located(coarse_horse):
    body = coarse_horse
    names = ["left_foreleg", "left_hindleg", "nose", "left_ear", "tail", "belly"]
    assert set(names) <= set(body.landmarks)
    x = np.array([body.landmarks[k] for k in names])
    cells, xi = locate_points(body, x, names=names)
    assert np.all(cells >= 0) and np.all(min_bary(xi) >= -LOCATE_TOL)
    np.testing.assert_allclose(map_xi(body, cells, xi), x, rtol=0, atol=1e-12)
    assert np.all(surface_distance(body, x) > 0.01)  # landmarks sit inside, cm below the skin
    with pytest.raises(OutsideBodyError, match=r"point 0 \('above'\)"):
        locate_points(body, [[0.0, 0.0, 3.0]], names=["above"])


@pytest.mark.slow
def test_thousand_points_in_a_100k_cell_mesh_under_a_second():
    body = box_mesh(1.0, 1.0, 1.0, n=(26, 26, 25), order=2)
    rng = np.random.default_rng(8)
    x = rng.random((1000, 3))
    locate_points(box_mesh(1.0, 1.0, 1.0, n=1, order=2), [[0.2, 0.2, 0.2]])  # compile
    t0 = time.perf_counter()
    cells, xi = locate_points(body, x)
    elapsed = time.perf_counter() - t0  # includes building the search index
    np.testing.assert_allclose(map_xi(body, cells, xi), x, rtol=0, atol=1e-12)
    assert body.n_cells > 100_000 and elapsed < 1.0


@pytest.mark.parametrize("order", [1, 2])
def test_kernel_map_and_jacobian_match_shape_functions(order):
    from modalsuper.geometry.locate import _map_and_jacobian
    from modalsuper.geometry.shape_functions import dshape

    rng = np.random.default_rng(9)
    P = rng.standard_normal((4 if order == 1 else 10, 3))
    X, J = np.empty(3), np.empty((3, 3))
    for xi in rng.random((5, 3)) - 0.2:  # inside and outside the reference tet
        _map_and_jacobian(P, order, xi, X, J)
        np.testing.assert_allclose(X, shape(order, xi) @ P, rtol=0, atol=1e-14)
        np.testing.assert_allclose(J, P.T @ dshape(order, xi), rtol=0, atol=1e-14)
