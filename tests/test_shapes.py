"""Built-in gmsh shapes: horse, camel, sphere, bar; the gmsh bridge; the mesh cache."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

pytestmark = pytest.mark.gmsh
gmsh = pytest.importorskip("gmsh", reason="the built-in shapes need the optional gmsh extra")

from modalsuper.errors import CacheWarning  # noqa: E402
from modalsuper.geometry import Body, check_body  # noqa: E402
from modalsuper.geometry.validate import boundary_nodes  # noqa: E402
from modalsuper.geometry import _gmsh  # noqa: E402
from modalsuper.geometry.shapes import (  # noqa: E402
    CAMEL_INSERT_BOX,
    CAMEL_PARAMETERS,
    DEFAULT_INSERT_BOX,
    HORSE_PARAMETERS,
    bar,
    camel,
    horse,
    sphere,
)
from modalsuper.geometry.shapes import _animal, _cache  # noqa: E402
from modalsuper.geometry.shape_functions import tet10_dshape  # noqa: E402

LANDMARKS = ("left_foreleg", "left_hindleg", "nose", "left_ear", "tail", "belly")

#: Tolerances of this file (one place).
TOL_VOLUME = 1e-9  # relative, insert box volume
TOL_EXACT = 1e-12  # relative / absolute, bar volume and sphere radius
TOL_BARY = 1e-12  # barycentric "inside"


# -- helpers ----------------------------------------------------------------------
def locate(body: Body, x) -> int:
    """Index of a vertex tetrahedron containing x (barycentric coordinates >= 0), or -1."""
    v = body.points[body.vertex_cells]
    T = np.stack([v[:, 1] - v[:, 0], v[:, 2] - v[:, 0], v[:, 3] - v[:, 0]], axis=2)
    lam = np.linalg.solve(T, (np.asarray(x) - v[:, 0])[..., None])[..., 0]
    bary = np.column_stack([1.0 - lam.sum(axis=1), lam])
    hit = np.flatnonzero(bary.min(axis=1) >= -TOL_BARY)
    return int(hit[0]) if hit.size else -1


def p2_volume(body: Body) -> float:
    """Volume of the curved 10-node mesh: exact degree-3 quadrature of det J."""
    from skfem.quadrature import get_quadrature
    from skfem.refdom import RefTet

    X, W = get_quadrature(RefTet, 3)
    x = body.points[body.cells]
    vol = 0.0
    for xi, w in zip(X.T, W):
        J = np.einsum("maj,ak->mjk", x, tet10_dshape(xi))
        vol += w * np.linalg.det(J).sum()
    return float(vol)


def assert_same(a: Body, b: Body):
    assert a.points.shape == b.points.shape
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.cells, b.cells)
    assert sorted(a.regions) == sorted(b.regions)
    for k in a.regions:
        np.testing.assert_array_equal(a.regions[k], b.regions[k])
    for k in a.landmarks:
        np.testing.assert_array_equal(a.landmarks[k], b.landmarks[k])
    for k in a.node_sets:
        np.testing.assert_array_equal(a.node_sets[k], b.node_sets[k])


def check_animal(body: Body, *, insert=None, length=(2.2, 2.6), scale=1.0):
    """The invariants every horse/camel must satisfy."""
    check_body(body)  # one face-connected piece, positive, P2 Jacobians > 0
    lo, hi = body.bounds
    assert length[0] * scale < hi[0] - lo[0] < length[1] * scale
    assert abs(lo[2]) < 1e-9  # feet on z = 0
    assert sorted(body.landmarks) == sorted(LANDMARKS)
    for name in LANDMARKS:
        assert locate(body, body.landmarks[name]) >= 0, f"landmark {name} outside the mesh"
    assert body.landmarks["left_foreleg"][1] < 0 and body.landmarks["left_hindleg"][1] < 0
    assert body.landmarks["left_ear"][1] < 0
    assert body.landmarks["left_foreleg"][0] < body.landmarks["left_hindleg"][0]  # nose at -x
    # the nose is the front end: the landmark is near min x and the tail near max x
    assert body.landmarks["nose"][0] - lo[0] < 0.25 * scale
    assert hi[0] - body.landmarks["tail"][0] < 0.35 * scale
    # wall patch: several boundary nodes, all within the documented depth of min x
    patch = body.node_sets["wall_patch"]
    assert patch.size >= 6
    assert np.all(body.points[patch, 0] <= lo[0] + _animal.WALL_PATCH_DEPTH * scale + 1e-12)
    assert np.isin(patch, boundary_nodes(body.cells)).all()
    assert "body" in body.regions
    if insert is None:
        assert sorted(body.regions) == ["body"]
        assert body.regions["body"].size == body.n_cells
        return
    assert sorted(body.regions) == ["body", "insert"]
    ins, rest = body.regions["insert"], body.regions["body"]
    assert ins.size + rest.size == body.n_cells and not np.intersect1d(ins, rest).size
    box = np.asarray(insert, dtype=float)
    x = body.points[body.cells[ins]].reshape(-1, 3)
    assert np.all(x >= box[0] - 1e-9) and np.all(x <= box[1] + 1e-9)
    box_volume = np.prod(box[1] - box[0])
    vol = body.signed_volumes()[ins].sum()
    assert abs(vol - box_volume) <= TOL_VOLUME * box_volume
    # the rigid insert's nodes are interior; the sensors are in the elastic part
    assert not np.isin(body.region_nodes("insert"), boundary_nodes(body.cells)).any()
    for name in LANDMARKS:
        assert body.region_mask("body")[locate(body, body.landmarks[name])]


# -- fixtures: each mesh is built once per session ---------------------------------
@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    """No test writes to the user's cache directory."""
    monkeypatch.setenv("MODALSUPER_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))


@pytest.fixture(scope="session")
def horse15():
    return horse(h=0.15, cache=False)


@pytest.fixture(scope="session")
def horse15_insert():
    return horse(h=0.15, insert=DEFAULT_INSERT_BOX, cache=False)


@pytest.fixture(scope="session")
def horse10():
    return horse(h=0.10, cache=False)


@pytest.fixture(scope="session")
def horse10_insert():
    return horse(h=0.10, insert=DEFAULT_INSERT_BOX, cache=False)


# -- horse ---------------------------------------------------------------------------
def test_horse_h015(horse15):
    assert horse15.order == 2
    check_animal(horse15)


def test_horse_h015_insert(horse15_insert):
    check_animal(horse15_insert, insert=DEFAULT_INSERT_BOX)


@pytest.mark.slow    # meshes the horse twice more (about 9 s); h = 0.15 runs by default
def test_horse_h010(horse10):
    check_animal(horse10)


@pytest.mark.slow
def test_horse_h010_insert(horse10_insert):
    check_animal(horse10_insert, insert=DEFAULT_INSERT_BOX)


def test_horse_frame_and_size(horse15):
    lo, hi = horse15.bounds
    assert 2.3 < hi[0] - lo[0] < 2.5  # about 2.4 m nose to tail
    assert abs(lo[1] + hi[1]) < 0.02  # left/right symmetric about y = 0
    # the default insert box sits inside the torso, centred near (0, 0, 1.2)
    torso = horse15.points[np.abs(horse15.points[:, 0]) < 0.3]
    assert torso[:, 2].max() > 1.45 and np.median(torso[:, 2]) > 0.9


def test_horse_p2_boundary_is_curved(horse15):
    # most boundary edge nodes are off the chord (curved onto the CAD surface)
    x = horse15.points[horse15.cells]
    mid = 0.5 * (x[:, 0] + x[:, 1])
    off = np.linalg.norm(x[:, 4] - mid, axis=1)
    assert (off > 1e-6).sum() > 100


def test_tet10_edge_nodes_on_their_edges(horse15):
    # the gmsh -> VTK permutation: each edge node is closest to its own edge's midpoint
    x = horse15.points[horse15.cells]
    edges = np.array([[0, 1], [1, 2], [0, 2], [0, 3], [1, 3], [2, 3]])
    mids = 0.5 * (x[:, edges[:, 0]] + x[:, edges[:, 1]])  # (m, 6, 3)
    d = np.linalg.norm(x[:, 4:, None, :] - mids[:, None, :, :], axis=-1)
    right = np.argmin(d, axis=2) == np.arange(6)
    assert right.mean() > 0.999
    interior = np.setdiff1d(np.arange(horse15.n_points), boundary_nodes(horse15.cells))
    inner = np.isin(horse15.cells[:, 4:], interior)
    np.testing.assert_allclose(x[:, 4:][inner], mids[inner], atol=1e-12)


def test_horse_deterministic(horse15):
    again = horse(h=0.15, cache=False)
    assert_same(horse15, again)


@pytest.mark.slow
@pytest.mark.parametrize("insert", [None, DEFAULT_INSERT_BOX])
def test_horse_h006(insert):
    b = horse(h=0.06, insert=insert, cache=False)
    check_animal(b, insert=insert)


def _variant(defaults, seed):
    rng = np.random.default_rng(seed)
    params = {k: v * rng.uniform(0.9, 1.1) for k, v in defaults.items()}
    return rng.uniform(0.9, 1.1), params


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(20))
def test_horse_random_variants(seed):
    scale, params = _variant(HORSE_PARAMETERS, 1000 + seed)
    insert = None
    if seed % 4 == 0:  # a box scaled with the torso
        zc = scale * (params["leg_length"] + params["torso_height"] / 2)
        half = scale * np.array([0.2 * params["torso_length"], 0.2 * params["torso_width"],
                                 0.2 * params["torso_height"]])
        insert = (np.array([0, 0, zc]) - half, np.array([0, 0, zc]) + half)
    b = horse(scale, h=0.15, insert=insert, cache=False, **params)
    check_animal(b, insert=insert, scale=scale, length=(2.1, 2.7))


# -- camel ----------------------------------------------------------------------------
def test_camel_insert():
    b = camel(h=0.15, insert=CAMEL_INSERT_BOX, cache=False)
    check_animal(b, insert=CAMEL_INSERT_BOX, length=(2.3, 2.8))
    # two humps: the top line has two maxima along x
    top = b.points[b.points[:, 2] > 1.95]
    assert (top[:, 0] < -0.15).any() and (top[:, 0] > 0.15).any()
    assert not (np.abs(top[:, 0]) < 0.05).any()


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(10))
def test_camel_random_variants(seed):
    scale, params = _variant(CAMEL_PARAMETERS, 2000 + seed)
    b = camel(scale, h=0.15, cache=False, **params)
    check_animal(b, scale=scale, length=(2.1, 3.1))


# -- sphere and bar --------------------------------------------------------------------
def test_sphere_p2_boundary_on_sphere():
    b = sphere(1.5, h=0.5, cache=False)
    nodes = boundary_nodes(b.cells)
    r = np.linalg.norm(b.points[nodes], axis=1)
    assert np.abs(r - 1.5).max() <= TOL_EXACT * 1.5
    assert np.all(b.points[b.node_sets["wall_patch"], 0] <= -1.5 + 0.15 + 1e-12)


def test_sphere_volume_converges_fast():
    R = 1.0
    exact = 4.0 / 3.0 * np.pi * R**3
    hs, errs = [], []
    for h in (0.6, 0.4, 0.25):
        b = sphere(R, h=h, cache=False)
        hs.append((exact / b.n_cells) ** (1 / 3))  # effective element size
        errs.append(abs(p2_volume(b) - exact) / exact)
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert errs[-1] < 1e-4
    assert slope > 3.0, f"volume convergence rate {slope:.2f} (errors {errs})"


def test_sphere_refined_at_a_pole():
    R, h, h_r = 1.0, 0.5, 0.05
    coarse = sphere(R, h=h, cache=False)
    b = sphere(R, h=h, refine_at=(0, 0, -R), refine_h=h_r, refine_radius=0.1, cache=False)
    nodes = boundary_nodes(b.cells)
    assert np.abs(np.linalg.norm(b.points[nodes], axis=1) - R).max() <= TOL_EXACT
    assert np.linalg.norm(b.points - (0, 0, -R), axis=1).min() <= TOL_EXACT  # the pole vertex
    x = b.points[b.cells[:, :4]]
    edge = np.mean([np.linalg.norm(x[:, i] - x[:, j], axis=1)
                    for i, j in ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))], axis=0)
    d = np.linalg.norm(x.mean(axis=1) - (0, 0, -R), axis=1)
    assert edge[d <= 0.1].mean() <= 1.5 * h_r   # tetrahedra: about 1.3 h_r, triangles h_r
    assert edge[d >= 1.5].mean() >= 0.5 * h        # the far side stays coarse
    assert 3 * coarse.n_cells < b.n_cells
    exact = 4 / 3 * np.pi * R**3
    assert abs(p2_volume(b) - exact) <= abs(p2_volume(coarse) - exact)   # no worse than coarse


def test_sphere_refinement_bad_parameters():
    with pytest.raises(ValueError, match=r"refine_at needs refine_h"):
        sphere(1.0, refine_at=(0, 0, -1), cache=False)
    with pytest.raises(ValueError, match=r"refine_h and refine_radius need refine_at"):
        sphere(1.0, refine_h=0.1, cache=False)
    with pytest.raises(ValueError, match=r"refine_h must not exceed the element size h=0\.25"):
        sphere(1.0, refine_at=(0, 0, -1), refine_h=0.5, cache=False)
    with pytest.raises(ValueError, match=r"refine_at must be a point \(x, y, z\)"):
        sphere(1.0, refine_at=(0, 0), refine_h=0.1, cache=False)
    with pytest.raises(ValueError, match=r"refine_radius must be >= 0, got -1"):
        sphere(1.0, refine_at=(0, 0, -1), refine_h=0.1, refine_radius=-1, cache=False)


def test_sphere_p1_volume_below_exact():
    b = sphere(1.0, h=0.3, order=1, cache=False)
    v = b.signed_volumes().sum()
    assert 0.95 * 4 / 3 * np.pi < v < 4 / 3 * np.pi  # inscribed polyhedron


@pytest.mark.parametrize("order", [1, 2])
def test_bar_volume_and_placement(order):
    L, bb, c = 1.2, 0.1, 0.15
    body = bar(L, bb, c, h=0.05, order=order, cache=False)
    assert abs(body.signed_volumes().sum() - L * bb * c) <= TOL_EXACT * L * bb * c
    if order == 2:
        assert abs(p2_volume(body) - L * bb * c) <= TOL_EXACT * L * bb * c
    np.testing.assert_allclose(body.bounds, [[0, 0, 0], [L, bb, c]], atol=1e-12)
    patch = body.node_sets["wall_patch"]
    assert patch.size >= 9 and np.all(np.abs(body.points[patch, 0]) < 1e-12)


# -- cache ---------------------------------------------------------------------------------
def test_cache_hit_identical(tmp_path, monkeypatch):
    monkeypatch.setenv("MODALSUPER_CACHE_DIR", str(tmp_path))
    first = horse(h=0.15, order=1)
    assert first.order == 1
    check_animal(first)  # the P1 horse, too
    files = list((tmp_path / "meshes").glob("horse-*.npz"))
    assert len(files) == 1
    def no_meshing(*args, **kwargs):
        raise AssertionError("a cache hit must not mesh")

    monkeypatch.setattr(_animal, "mesh_parts", no_meshing)
    second = horse(h=0.15, order=1)
    assert_same(first, second)
    # another parameter value is another file
    bar(1.0, 0.2, 0.1, h=0.1)
    bar(1.0, 0.2, 0.1 + 1e-9, h=0.1)
    assert len(list((tmp_path / "meshes").glob("bar-*.npz"))) == 2


@pytest.mark.parametrize("damage", ["garbage", "truncate", "empty"])
def test_cache_corrupted_file_warns_and_remeshes(tmp_path, monkeypatch, damage):
    monkeypatch.setenv("MODALSUPER_CACHE_DIR", str(tmp_path))
    fresh = bar(1.0, 0.2, 0.1, h=0.1)
    (path,) = (tmp_path / "meshes").glob("bar-*.npz")
    data = path.read_bytes()
    path.write_bytes({"garbage": b"not a zip file" * 10, "truncate": data[: len(data) // 2],
                      "empty": b""}[damage])
    with pytest.warns(CacheWarning, match="corrupted"):
        again = bar(1.0, 0.2, 0.1, h=0.1)
    assert_same(fresh, again)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the rewritten file is read without complaint
        assert_same(fresh, bar(1.0, 0.2, 0.1, h=0.1))


def test_cache_disabled_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("MODALSUPER_CACHE_DIR", str(tmp_path))
    bar(1.0, 0.2, 0.1, h=0.1, cache=False)
    assert not (tmp_path / "meshes").exists()


def test_cache_dir_default(monkeypatch, tmp_path):
    monkeypatch.delenv("MODALSUPER_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    d = _cache.cache_dir()
    assert d.parts[-2:] == ("modalsuper", "meshes")
    monkeypatch.setenv("MODALSUPER_CACHE_DIR", str(tmp_path / "where"))
    assert str(_cache.cache_dir()) == os.path.join(str(tmp_path / "where"), "meshes")


def test_cache_key_depends_on_everything():
    base = _cache.cache_key("horse", {"h": 0.1, "a": 1.0}, "4.15.2")
    assert base != _cache.cache_key("horse", {"h": 0.1, "a": 1.0 + 1e-15}, "4.15.2")
    assert base != _cache.cache_key("horse", {"h": 0.1, "a": 1.0}, "4.15.1")
    assert base != _cache.cache_key("camel", {"h": 0.1, "a": 1.0}, "4.15.2")
    assert base == _cache.cache_key("horse", {"a": 1.0, "h": 0.1}, "4.15.2")


def test_cache_hit_needs_no_gmsh(tmp_path):
    env = {**os.environ, "MODALSUPER_CACHE_DIR": str(tmp_path)}
    bar_call = "from modalsuper.geometry.shapes import bar; b = bar(1.0, 0.2, 0.1, h=0.1)"
    subprocess.run([sys.executable, "-c", bar_call], env=env, check=True)
    code = (
        "import sys; sys.modules['gmsh'] = None\n" + bar_call + "\n"
        "assert b.n_cells > 0 and 'gmsh' not in [m for m in sys.modules if sys.modules[m]]\n"
    )
    subprocess.run([sys.executable, "-c", code], env=env, check=True)


# -- gmsh bridge -----------------------------------------------------------------------------
def test_import_modalsuper_does_not_import_gmsh():
    code = (
        "import sys, modalsuper, modalsuper.geometry, modalsuper.geometry.shapes\n"
        "assert 'gmsh' not in sys.modules, 'gmsh imported eagerly'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize(
    "exc, expect_apt",
    [
        (ModuleNotFoundError("No module named 'gmsh'"), False),
        (OSError("libGLU.so.1: cannot open shared object file: No such file or directory"), True),
        (ImportError("libXft.so.2: cannot open shared object file"), True),
    ],
)
def test_gmsh_import_error_message(monkeypatch, exc, expect_apt):
    def fail(name, *args, **kwargs):
        raise exc

    monkeypatch.setattr(_gmsh, "_gmsh_module", None)
    monkeypatch.setattr(_gmsh.importlib, "import_module", fail)
    with pytest.raises(ImportError, match=r'pip install "modalsuper\[shapes\]"') as info:
        horse(h=0.15, cache=False)
    assert isinstance(info.value, _gmsh.GmshUnavailableError)
    msg = str(info.value)
    for pkg in ("libglu1-mesa", "libgl1", "libxrender1", "libxcursor1", "libxft2",
                "libxinerama1", "libgomp1"):
        assert (pkg in msg) == expect_apt
    assert ("apt-get install" in msg) == expect_apt


def test_session_preserves_callers_gmsh():
    gmsh.initialize(readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("mine")
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.123)
        gmsh.option.setNumber("General.NumThreads", 2)
        bar(1.0, 0.2, 0.1, h=0.1, cache=False)
        assert gmsh.isInitialized()
        assert gmsh.model.getCurrent() == "mine"
        assert gmsh.option.getNumber("General.NumThreads") == 2
        assert gmsh.option.getNumber("Mesh.MeshSizeMax") == 0.123
    finally:
        gmsh.finalize()


def test_model_to_body_rejects_empty_model():
    with _gmsh.session() as g:
        g.model.occ.addBox(0, 0, 0, 1, 1, 1)
        g.model.occ.synchronize()
        with pytest.raises(ValueError, match="no tetrahedra"):
            _gmsh.model_to_body(g)


def test_straighten_bad_p2_fixes_an_inverted_cell():
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    edges = [[0, 1], [1, 2], [0, 2], [0, 3], [1, 3], [2, 3]]
    mids = np.array([(pts[i] + pts[j]) / 2 for i, j in edges])
    mids[0] += [0, 0.9, 0.9]  # pull edge node (01) far inside: inverted
    points = np.vstack([pts, mids])
    cells = np.arange(10)[None]
    from modalsuper.geometry.validate import p2_jacobian_min

    assert p2_jacobian_min(points, cells).min() < 0
    fixed, n = _gmsh.straighten_bad_p2(points, cells)
    assert n == 1 and p2_jacobian_min(fixed, cells).min() == pytest.approx(1.0)


# -- validation ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"h": 0.0}, ValueError, r"h must be > 0, got 0\.0"),
        ({"h": -0.1}, ValueError, r"h must be > 0"),
        ({"h": float("nan")}, ValueError, r"h must be finite"),
        ({"h": "small"}, TypeError, r"h must be a real number, got 'small'"),
        ({"order": 3}, ValueError, r"order must be 1 .* or 2 .*got 3"),
        ({"order": True}, ValueError, r"order must be"),
        ({"scale": 0}, ValueError, r"scale must be > 0, got 0"),
        ({"leg_length": -1.0}, ValueError, r"leg_length must be > 0, got -1\.0"),
        ({"neck_angle": 95.0}, ValueError, r"neck_angle must lie strictly between 0\.0 and 90\.0"),
        ({"insert": ((-0.3, -0.15, 1.05), (0.3, 0.15, 2.0))}, ValueError,
         r"insert box .* must lie inside the torso"),
        ({"insert": ((0.3, -0.15, 1.05), (-0.3, 0.15, 1.35))}, ValueError, r"x0 < x1"),
        ({"insert": (1.0, 2.0)}, ValueError, r"insert must be None or a box"),
        ({"leg_radius": 0.2}, ValueError, r"top of a leg .* leg_radius"),
        ({"neck_length": 0.05}, ValueError, r"in front of the muzzle"),
        ({"cache": "yes"}, TypeError, r"cache must be True or False"),
        ({"tail_lenght": 1.0}, TypeError, r"tail_lenght"),
    ],
)
def test_horse_bad_parameters(kwargs, error, match):
    with pytest.raises(error, match=match):
        horse(**kwargs)


def test_camel_bad_parameters():
    with pytest.raises(ValueError, match=r"hump_spacing=0\.4 must exceed"):
        camel(hump_spacing=0.4)
    with pytest.raises(ValueError, match=r"insert box .* inside the torso"):
        camel(insert=DEFAULT_INSERT_BOX)  # the horse's box is too low for the camel


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: sphere(-1.0), r"R must be > 0, got -1\.0"),
        (lambda: sphere(1.0, h=0), r"h must be > 0"),
        (lambda: sphere(1.0, order=4), r"order must be"),
        (lambda: bar(0.0, 0.1, 0.1), r"L must be > 0, got 0\.0"),
        (lambda: bar(1.0, -0.1, 0.1), r"b must be > 0"),
    ],
)
def test_primitive_bad_parameters(call, match):
    with pytest.raises(ValueError, match=match):
        call()
