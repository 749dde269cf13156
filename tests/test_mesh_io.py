"""load_mesh / save: round trips for every format and one clear error per bad mesh."""

import meshio
import numpy as np
import pytest

from modalsuper.geometry import MeshError
from modalsuper.geometry.io import load_mesh, save, sidecar_path
from modalsuper.geometry.structured import box_mesh

CASES = [("m.msh", {}), ("m2.msh", {"msh_version": "2.2"}), ("m2b.msh", {"msh_version": "2.2", "binary": True}),
         ("m.vtu", {}), ("m.inp", {}), ("m.xdmf", {})]


def _body(order):
    b = box_mesh(1.0, 0.5, 0.25, n=(3, 2, 2), order=order)
    half = np.flatnonzero(b.points[b.vertex_cells].mean(axis=1)[:, 0] < 0.5)
    rest = np.setdiff1d(np.arange(b.n_cells), half)
    return b.with_regions(left=half, right=rest).with_landmarks(tip=[1.0, 0.25, 0.1]).with_node_sets(
        end=np.flatnonzero(b.points[:, 0] == 1.0))


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("name,kwargs", CASES)
def test_round_trip(tmp_path, name, kwargs, order):
    b = _body(order)
    path = save(b, tmp_path / name, **kwargs)
    r = load_mesh(path)
    np.testing.assert_array_equal(r.points, b.points)
    np.testing.assert_array_equal(r.cells, b.cells)
    assert r.order == order
    assert set(r.regions) == {"left", "right"}
    for k in b.regions:
        np.testing.assert_array_equal(r.regions[k], b.regions[k])
    np.testing.assert_array_equal(r.node_sets["end"], b.node_sets["end"])
    np.testing.assert_array_equal(r.landmarks["tip"], b.landmarks["tip"])


def test_msh41_readable_by_gmsh(tmp_path):
    gmsh = pytest.importorskip("gmsh")
    b = _body(2)
    path = save(b, tmp_path / "m.msh")
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.open(str(path))
        names = {gmsh.model.getPhysicalName(*g) for g in gmsh.model.getPhysicalGroups()}
        types = list(gmsh.model.mesh.getElementTypes())
        out = tmp_path / "by_gmsh.msh"
        gmsh.write(str(out))
    finally:
        gmsh.finalize()
    assert names == {"left", "right"} and types == [11]
    r = load_mesh(out)  # gmsh's own v4 writer, read back
    assert r.n_cells == b.n_cells and set(r.regions) == {"left", "right"}
    np.testing.assert_allclose(np.sort(r.signed_volumes()), np.sort(b.signed_volumes()), rtol=1e-12)


def test_stale_sidecar_removed(tmp_path):
    b = _body(1)
    save(b, tmp_path / "m.vtu")
    assert sidecar_path(tmp_path / "m.vtu").exists()
    bare = box_mesh(1.0, 0.5, 0.25, n=(3, 2, 2))
    save(bare, tmp_path / "m.vtu")
    assert not sidecar_path(tmp_path / "m.vtu").exists()
    assert not load_mesh(tmp_path / "m.vtu").landmarks


def _write_raw(path, points, cells):
    meshio.write(path, meshio.Mesh(points, cells))
    return path


def test_inverted_cells_flipped_and_counted(tmp_path):
    b = box_mesh(1.0, 1.0, 1.0, n=(2, 2, 2))
    cells = np.array(b.cells)
    cells[[1, 4, 7]] = cells[[1, 4, 7]][:, [0, 2, 1, 3]]
    path = _write_raw(tmp_path / "inv.vtu", b.points, [("tetra", cells)])
    with pytest.warns(UserWarning, match="flipped 3 negatively oriented"):
        r = load_mesh(path)
    assert np.all(r.signed_volumes() > 0)


def test_other_cells_dropped_with_warning(tmp_path):
    b = box_mesh(1.0, 1.0, 1.0, n=(1, 1, 1))
    path = _write_raw(tmp_path / "mix.vtu", b.points, [("tetra", b.cells), ("triangle", b.cells[:2, :3])])
    with pytest.warns(UserWarning, match=r"dropped non-tetrahedral cells.*'triangle': 2"):
        r = load_mesh(path)
    assert r.n_cells == b.n_cells


def test_bad_meshes_each_have_their_error(tmp_path):
    b = box_mesh(1.0, 1.0, 1.0, n=(1, 1, 1))
    with pytest.raises(FileNotFoundError, match="mesh file not found"):
        load_mesh(tmp_path / "missing.msh")
    (tmp_path / "empty.msh").write_text("")
    with pytest.raises(MeshError, match="is empty"):
        load_mesh(tmp_path / "empty.msh")
    (tmp_path / "junk.vtu").write_text("not a mesh")
    with pytest.raises(MeshError, match="cannot read"):
        load_mesh(tmp_path / "junk.vtu")
    with pytest.raises(ValueError, match="unsupported mesh file suffix '.stl'"):
        save(b, tmp_path / "x.stl")
    tri = _write_raw(tmp_path / "tri.vtu", b.points, [("triangle", b.cells[:, :3])])
    with pytest.raises(MeshError, match="holds no tetrahedra"):
        load_mesh(tri)
    two = np.vstack([b.points, b.points + [3.0, 0, 0]])
    path = _write_raw(tmp_path / "two.vtu", two, [("tetra", np.vstack([b.cells, b.cells + b.n_points]))])
    with pytest.raises(MeshError, match=r"2 face-connected pieces \(cells per piece: \[6, 6\]\)"):
        load_mesh(path)
    orphan = _write_raw(tmp_path / "orph.vtu", np.vstack([b.points, [[9.0, 9, 9]]]), [("tetra", b.cells)])
    with pytest.raises(MeshError, match="1 orphan node"):
        load_mesh(orphan)
    with pytest.warns(UserWarning, match="dropped 1 orphan"):
        assert load_mesh(orphan, drop_orphans=True).n_points == b.n_points
    pts = np.array(b.points)
    pts[2, 1] = np.nan
    nan = _write_raw(tmp_path / "nan.vtu", pts, [("tetra", b.cells)])
    with pytest.raises(MeshError, match="1 node.*NaN"):
        load_mesh(nan)


def test_overlapping_regions_refused_in_msh(tmp_path):
    b = box_mesh(1.0, 1.0, 1.0, n=(1, 1, 1)).with_regions(a=[0, 1], b=[1, 2])
    with pytest.raises(ValueError, match="overlaps another region"):
        save(b, tmp_path / "o.msh")
    save(b, tmp_path / "o.vtu")  # VTU holds overlapping regions
    r = load_mesh(tmp_path / "o.vtu")
    np.testing.assert_array_equal(r.regions["b"], [1, 2])
