"""Bad meshes (issue 16, item 3): coincident nodes, unreadable or misnamed files, truncated files,
bad connectivity, no volume cells, NaN/inf points; each is its own one-line error naming the path,
before any heavy work, at the library and at the command line (in-process, as meshio tests its CLI).
The broken files are made in tmp_path from a valid structured bar."""

import json
import os
import time

import meshio
import numpy as np
import pytest

from modalsuper.cli import main
from modalsuper.errors import InputError, InputFileError, ModalsuperError, ModalsuperWarning
from modalsuper.fem.model import FEModel, LockingWarning, Material
from modalsuper.geometry import Body, MeshError, check_body
from modalsuper.geometry.io import MeshFileError, load_mesh, save
from modalsuper.geometry.structured import box_mesh
from modalsuper.geometry.validate import (COINCIDENT_NODE_RTOL, coincident_tolerance,
                                          find_coincident_nodes, merge_coincident_nodes)
from modalsuper.modal import ModalBasis

MAT = Material(E=1e6, nu=0.3, rho=1000.0)
L, B, C = 1.0, 0.1, 0.1


def _bar(order=1):
    return box_mesh(L, B, C, n=(8, 2, 2), order=order)


def _cracked(body, y_max=B / 2 - 1e-9):
    """An unmerged export: the mid-section nodes with y < y_max written twice, the cells right of
    the mid-section taking the copies (by default half of the section is cracked and the body
    is still one piece)."""
    pts = body.points
    seam = np.flatnonzero(np.isclose(pts[:, 0], L / 2) & (pts[:, 1] < y_max))
    copy = np.full(body.n_points, -1)
    copy[seam] = body.n_points + np.arange(seam.size)
    right = body.points[body.vertex_cells].mean(axis=1)[:, 0] > L / 2
    cells = np.array(body.cells)
    sub = cells[right]
    sub[copy[sub] >= 0] = copy[sub][copy[sub] >= 0]
    cells[right] = sub
    return Body(np.vstack([pts, pts[seam]]), cells), seam.size


def _f1(body):
    return ModalBasis.compute(FEModel.from_body(body, MAT), n_modes=2).freq[0]


# -- coincident nodes -----------------------------------------------------------------------
@pytest.mark.parametrize("order", [1, 2])
def test_half_cracked_bar_is_refused_then_merged_to_the_clean_frequency(tmp_path, order):
    clean = _bar(order)
    cracked, n_dup = _cracked(clean)
    assert n_dup == (3 if order == 1 else 10)          # P2: edge nodes of the seam too
    f_clean, f_crack = _f1(clean), _f1(cracked)        # the crack is real: the bar is softer
    assert f_crack < 0.99 * f_clean, (f_crack, f_clean)
    path = save(cracked, tmp_path / "cracked.msh")
    with pytest.raises(MeshError, match=rf"^{n_dup} node\(s\) coincide with another node") as e:
        load_mesh(path)
    assert "(0.5, 0, 0)" in str(e.value) and "merge=True" in str(e.value)
    with pytest.warns(ModalsuperWarning, match=rf"merged {n_dup} coincident node\(s\) of cracked"):
        merged = load_mesh(path, merge=True)
    assert merged.n_points == clean.n_points and merged.n_cells == clean.n_cells
    # oracle: the clean mesh, solved the same way; the merged mesh is the same mesh
    np.testing.assert_allclose(_f1(merged), f_clean, rtol=1e-10)


def test_a_bar_cut_through_is_reported_as_coincident_nodes_not_as_two_pieces():
    cut, n_dup = _cracked(_bar(), y_max=2 * B)
    assert n_dup == 9
    with pytest.raises(MeshError, match=r"^9 node\(s\) coincide") as e:
        check_body(cut)
    assert "pieces" not in str(e.value)
    check_body(merge_coincident_nodes(cut).body)


def test_check_body_refuses_coincident_nodes_of_a_body_built_in_memory():
    cracked, _ = _cracked(_bar())
    with pytest.raises(MeshError, match="coincide with another node"):
        check_body(cracked)
    assert isinstance(MeshError("x"), InputError)


def test_fully_duplicated_nodes_are_duplicates_not_orphans(tmp_path):
    clean = _bar()
    twice = Body(np.vstack([clean.points, clean.points]), clean.cells + clean.n_points)
    path = save(twice, tmp_path / "twice.vtu")
    with pytest.raises(MeshError) as e:
        load_mesh(path)
    msg = str(e.value)
    assert msg.startswith(f"{clean.n_points} node(s) coincide with another node"), msg
    assert f"{clean.n_points} of the coincident nodes belong to no cell" in msg and "orphan" not in msg
    with pytest.warns(ModalsuperWarning, match=f"merged {clean.n_points} coincident"):
        merged = load_mesh(path, merge=True)
    np.testing.assert_array_equal(merged.points, clean.points)
    np.testing.assert_array_equal(merged.cells, clean.cells)


def test_shattered_and_twice_exported_meshes_merge_back():
    clean = _bar()
    alt = clean.n_points * (np.arange(clean.n_cells) % 2)[:, None]   # cells alternate copies
    shattered = Body(np.vstack([clean.points, clean.points]), clean.cells + alt)
    m = merge_coincident_nodes(shattered)
    assert (m.n_merged, m.n_duplicate_cells) == (clean.n_points, 0)
    np.testing.assert_array_equal(m.body.cells, clean.cells)
    # the whole mesh twice (cells too), with a region and a node set on the second copy
    n, k = clean.n_points, clean.n_cells
    twice = Body(np.vstack([clean.points, clean.points]),
                 np.vstack([clean.cells, clean.cells + n]),
                 regions={"end": k + np.arange(6)}, node_sets={"tip": [n, n + 1]})
    m = merge_coincident_nodes(twice)
    assert (m.n_merged, m.n_duplicate_cells) == (n, k)
    np.testing.assert_array_equal(m.body.cells, clean.cells)
    np.testing.assert_array_equal(m.body.regions["end"], np.arange(6))
    np.testing.assert_array_equal(m.body.node_sets["tip"], [0, 1])
    check_body(m.body)
    assert merge_coincident_nodes(clean).body is clean          # nothing to merge: unchanged


def test_merge_that_would_collapse_a_cell_is_refused():
    pts = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1e-12, 0, 0]])
    body = Body(pts, [[0, 1, 2, 3], [0, 4, 2, 3]])        # node 4 sits on node 0, same cell
    with pytest.raises(MeshError, match="would collapse 1 cell"):
        merge_coincident_nodes(body, tol=1e-9)


def test_find_coincident_nodes_groups_within_the_tolerance_only():
    tol = 1e-6
    pts = np.array([[0, 0, 0], [0.9 * tol, 0, 0], [1.8 * tol, 0, 0],   # a chain: one group
                    [1.0, 0, 0], [1.0 + 1.1 * tol, 0, 0]])              # just too far apart
    np.testing.assert_array_equal(find_coincident_nodes(pts, tol), [0, 0, 0, 3, 4])
    with pytest.raises(InputError, match="tol must be a finite distance > 0"):
        find_coincident_nodes(pts, 0.0)
    with pytest.raises(InputError, match="must be finite"):
        find_coincident_nodes(np.array([[np.nan, 0, 0]]), tol)
    with pytest.raises(InputError, match=r"shape \(n_points, 3\)"):
        find_coincident_nodes(np.zeros((3, 2)), tol)


def test_tolerance_is_relative_to_the_element_size():
    """The same mesh scaled by 1e-4 (a 0.1 mm part) has the same verdicts."""
    for scale in (1.0, 1e-4):
        b = box_mesh(scale, scale, scale, n=3)
        assert coincident_tolerance(b) == pytest.approx(
            COINCIDENT_NODE_RTOL * scale / 3 * (1 + np.sqrt(2)) / 2)
        check_body(b)                                   # no false alarm on a clean mesh
        pts = np.vstack([b.points, b.points[5] + 0.1 * coincident_tolerance(b)])
        assert (find_coincident_nodes(pts, coincident_tolerance(b)) != np.arange(len(pts))).sum() == 1


def test_coincident_search_is_fast_on_100k_nodes():
    rng = np.random.default_rng(0)
    pts = rng.random((100_000, 3))
    pts = np.vstack([pts, pts[:500]])                  # 500 duplicates
    t0 = time.perf_counter()
    rep = find_coincident_nodes(pts, 1e-9)
    took = time.perf_counter() - t0
    assert (rep != np.arange(len(pts))).sum() == 500
    np.testing.assert_array_equal(rep[100_000:], np.arange(500))
    assert took < 10.0, f"{took:.2f} s for 100 500 nodes (O(n log n) takes about 0.2 s)"


# -- a Body with a NaN / inf point ------------------------------------------------------------
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_body_with_a_non_finite_point_is_refused_at_construction(bad):
    b = _bar()
    pts = np.array(b.points)
    pts[7, 2] = bad
    with pytest.raises(MeshError, match=r"1 node\(s\) have NaN or infinite coordinates "
                                        r"\(first: node 7 at"):
        Body(pts, b.cells)


def test_body_with_an_index_outside_the_points_names_the_cell():
    b = _bar()
    cells = np.array(b.cells)
    cells[4, 1] = b.n_points
    with pytest.raises(MeshError, match=r"outside 0\.\.80 .*first: cell 4"):
        Body(b.points, cells)


# -- files ----------------------------------------------------------------------------------
def _write_raw(path, points, cells, **kw):
    meshio.write(path, meshio.Mesh(points, cells), **kw)
    return path


PNG = b"\x89PNG\r\n\x1a\n" + bytes(64)


@pytest.mark.parametrize("suffix", [".msh", ".vtu", ".xdmf", ".inp"])
def test_a_png_or_text_under_a_mesh_name(tmp_path, suffix):
    png = tmp_path / f"photo{suffix}"
    png.write_bytes(PNG)
    with pytest.raises(InputFileError, match=rf"photo\{suffix}': it is a PNG image, not a"):
        load_mesh(png)
    txt = tmp_path / f"notes{suffix}"
    txt.write_text("meshing notes\nto do\n")
    with pytest.raises(InputFileError, match=rf"notes\{suffix}': not an? .* mesh "
                                             r"\(text starting 'meshing notes'"):
        load_mesh(txt)
    blob = tmp_path / f"blob{suffix}"
    blob.write_bytes(bytes(range(256)) * 8)
    with pytest.raises(InputFileError, match="binary data"):
        load_mesh(blob)


@pytest.mark.parametrize("kind", ["msh41", "msh22", "msh22-binary", "vtu", "xdmf"])
@pytest.mark.parametrize("frac", [0.2, 0.5, 0.9, 0.995])
def test_a_truncated_file(tmp_path, kind, frac):
    name = "bar.msh" if kind.startswith("msh") else f"bar.{kind}"
    kw = {"msh22": {"msh_version": "2.2"},
          "msh22-binary": {"msh_version": "2.2", "binary": True}}.get(kind, {})
    full = save(_bar(2), tmp_path / name, **kw)
    load_mesh(full)                                    # the uncut file is fine
    data = full.read_bytes()
    cut = tmp_path / f"cut_{name}"
    cut.write_bytes(data[:int(len(data) * frac)])
    with pytest.raises(MeshFileError, match=r"cut_bar\.\w+': the file is truncated") as e:
        load_mesh(cut)
    if kind.startswith("msh"):
        assert "section" in str(e.value)
    assert isinstance(e.value, InputFileError) and isinstance(e.value, MeshError)


def test_meshio_exceptions_and_its_system_exit_never_escape(tmp_path, monkeypatch):
    path = save(_bar(), tmp_path / "bar.msh")
    bad_header = tmp_path / "hdr.msh"
    bad_header.write_text("$MeshFormat\nfoo\n$EndMeshFormat\n")   # meshio: IndexError
    with pytest.raises(MeshFileError, match="meshio's gmsh reader failed"):
        load_mesh(bad_header)
    for exc in (SystemExit(1), RuntimeError("boom"), KeyError("x")):
        def broken(*a, exc=exc, **k):
            print("meshio says: Couldn't read file")   # meshio prints before it exits
            raise exc
        monkeypatch.setattr(meshio, "read", broken)
        with pytest.raises(MeshFileError, match="reader failed .*Couldn't read file"):
            load_mesh(path)


@pytest.mark.parametrize("index", [-1, 81, 1000])
def test_bad_connectivity_index(tmp_path, index):
    b = _bar()
    cells = np.array(b.cells)
    cells[3, 2] = index
    path = _write_raw(tmp_path / "idx.vtu", b.points, [("tetra", cells)])
    with pytest.raises(MeshError, match=r"idx\.vtu': 1 cell\(s\) reference nodes that do not "
                                        r"exist \(first: cell 3 -> \[.*\]; the file has 81 nodes"):
        load_mesh(path)


def test_bad_node_tag_in_a_gmsh_file(tmp_path):
    b = _bar()
    cells = np.array(b.cells)
    cells[3, 2] = 1000
    path = _write_raw(tmp_path / "idx.msh", b.points, [("tetra", cells)], file_format="gmsh22")
    with pytest.raises(MeshFileError, match="idx.msh': .* references a node tag above the largest"):
        load_mesh(path)


@pytest.mark.parametrize("version, mixed", [("4.1", False), ("2.2", False), ("2.2", True)])
def test_node_tag_zero_in_a_gmsh_file(tmp_path, version, mixed):
    """meshio maps node tag 0 to the last node without a word; load_mesh refuses it."""
    b = _bar()
    if mixed:   # a triangle block before the tetrahedra: the v2.2 lines differ in length
        path = _write_raw(tmp_path / "m.msh", b.points,
                          [("triangle", b.cells[:2, :3]), ("tetra", b.cells)],
                          file_format="gmsh22", binary=False)
    else:
        path = save(b, tmp_path / "m.msh", msh_version=version)
    lines = path.read_text().splitlines()
    k = lines.index("$Elements") + (3 if version == "4.1" else 2) + (2 if mixed else 0)
    row = lines[k].split()
    row[-2] = "0"                                       # a node of one tetrahedron
    lines[k] = " ".join(row)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(MeshError, match=r"m\.msh': element \d+ references node tag 0 \(nodes "
                                        r"\[.*\]\); gmsh node tags start at 1"):
        load_mesh(path)


def test_bad_node_label_in_an_abaqus_file(tmp_path):
    b = _bar()
    cells = np.array(b.cells)
    cells[3, 2] = 1000
    path = _write_raw(tmp_path / "idx.inp", b.points, [("tetra", cells)])
    with pytest.raises(MeshFileError, match="references node 1001, which no \\*NODE line"):
        load_mesh(path)


def test_no_volume_cells_nan_and_inf_coordinates(tmp_path):
    b = _bar()
    tri = _write_raw(tmp_path / "skin.msh", b.points, [("triangle", b.cells[:, :3])],
                     file_format="gmsh22")
    with pytest.raises(MeshError, match=r"skin\.msh' holds no tetrahedra .*'triangle'"):
        load_mesh(tri)
    for bad, word in ((np.nan, "nan"), (np.inf, "inf")):
        pts = np.array(b.points)
        pts[9, 0] = bad
        path = _write_raw(tmp_path / f"{word}.vtu", pts, [("tetra", b.cells)])
        with pytest.raises(MeshError, match=rf"{word}\.vtu': 1 node\(s\) have NaN or infinite "
                                            rf"coordinates \(first: node 9 at \({word}"):
            load_mesh(path)


def test_a_damaged_sidecar(tmp_path):
    path = save(_bar().with_landmarks(tip=[1.0, 0.05, 0.05]), tmp_path / "bar.vtu")
    side = tmp_path / "bar.vtu.modalsuper.json"
    assert load_mesh(path).landmarks["tip"][0] == 1.0
    side.write_text('{"landmarks": {"tip": [1.0, 0.05')          # cut short
    with pytest.raises(MeshFileError, match=r"cannot read the sidecar .*bar\.vtu\.modalsuper\.json"
                                            r"' of the mesh \(JSONDecodeError"):
        load_mesh(path)
    with pytest.raises(TypeError, match="body must be a Body, got str"):
        merge_coincident_nodes("bar.vtu")


def test_empty_file_and_folder_under_a_mesh_name(tmp_path):
    (tmp_path / "empty.vtu").write_text("")
    with pytest.raises(InputFileError, match="empty.vtu': the file is empty"):
        load_mesh(tmp_path / "empty.vtu")
    (tmp_path / "dir.msh").mkdir()
    with pytest.raises(InputFileError, match="dir.msh': it is a folder"):
        load_mesh(tmp_path / "dir.msh")


# -- the locking warning names the order actually used -------------------------------------
def test_locking_warning_depends_on_the_order():
    soft = Material(E=1e6, nu=0.49, rho=1000.0)          # no warning yet: the order is unknown
    with pytest.warns(LockingWarning, match="linear \\(P1\\).*use order 2"):
        FEModel.from_body(box_mesh(1.0, 0.5, 0.5, n=1, order=1), soft)
    with pytest.warns(LockingWarning) as rec:
        FEModel.from_body(box_mesh(1.0, 0.5, 0.5, n=1, order=2), soft)
    msg = str(rec[0].message)
    assert "P2" in msg and "mixed" in msg and "refinement" in msg and "use order 2" not in msg
    b = box_mesh(1.0, 0.5, 0.5, n=(2, 1, 1), order=2)
    c = b.points[b.vertex_cells].mean(axis=1)[:, 0]
    b = b.with_regions(a=np.flatnonzero(c < 0.5), b=np.flatnonzero(c >= 0.5))
    with pytest.warns(LockingWarning, match="region 'b'") as rec:
        FEModel.from_body(b, {"a": MAT, "b": soft})
    assert len(rec) == 1


# -- the command line --------------------------------------------------------------------------
def _one_line(capsys):
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("modalsuper modes: "), cap.err
    assert "Traceback" not in cap.err
    return lines[0]


@pytest.fixture()
def cracked_file(tmp_path):
    return save(_cracked(_bar())[0], tmp_path / "cracked.vtu")


def test_cli_refuses_a_cracked_mesh_and_merges_it_with_merge_nodes(tmp_path, cracked_file, capsys):
    assert main(["modes", str(cracked_file), "--n-modes", "3", "--no-cache"]) == 2
    line = _one_line(capsys)
    assert "3 node(s) coincide" in line and "--merge-nodes" in line, line
    out = tmp_path / "m.json"
    with pytest.warns(ModalsuperWarning, match="merged 3 coincident node"):
        rc = main(["modes", str(cracked_file), "--merge-nodes", "--n-modes", "3", "--no-cache",
                   "--quiet", "--json", str(out)])
    assert rc == 0
    f1 = json.loads(out.read_text())["freq_hz"][0]
    np.testing.assert_allclose(f1, _f1(_bar()), rtol=1e-10)


def _broken_files(d):
    b = _bar()
    (d / "notes.msh").write_text("not a mesh\n")
    (d / "photo.vtu").write_bytes(PNG)
    data = save(b, d / "whole.msh").read_bytes()
    (d / "cut.msh").write_bytes(data[:len(data) // 2])
    cells = np.array(b.cells)
    cells[0, 0] = 10_000
    _write_raw(d / "idx.vtu", b.points, [("tetra", cells)])
    _write_raw(d / "skin.vtu", b.points, [("triangle", b.cells[:, :3])])
    pts = np.array(b.points)
    pts[1] = np.nan
    _write_raw(d / "nan.vtu", pts, [("tetra", b.cells)])
    return {"notes.msh": "not a gmsh .msh mesh", "photo.vtu": "PNG image",
            "cut.msh": "truncated", "idx.vtu": "do not exist", "skin.vtu": "no tetrahedra",
            "nan.vtu": "NaN or infinite"}


def test_cli_bad_mesh_files_are_one_line_errors(tmp_path, capsys):
    for name, word in _broken_files(tmp_path).items():
        assert main(["modes", str(tmp_path / name), "--no-cache"]) == 2, name
        line = _one_line(capsys)
        assert name in line and word in line, line


@pytest.fixture()
def no_work(monkeypatch):
    """Loading the mesh or solving fails the test: the output check must come first."""
    def boom(*a, **k):
        raise AssertionError("the mesh was loaded although an output path is unusable")
    monkeypatch.setattr("modalsuper.geometry.io.load_mesh", boom)
    monkeypatch.setattr("modalsuper.modal.cache.get_basis", boom)


@pytest.mark.parametrize("flag, make, match", [
    ("--json", lambda d: d, "is a folder; give a file name"),
    ("--vtu", lambda d: d / "sub.vtu", "is a folder; give a file name"),
    ("--json", lambda d: d / "a_file" / "m.json", "is a file, not a folder"),
    ("--vtu", lambda d: d / "a_file" / "deeper" / "m.vtu", "is a file, not a folder"),
    ("--vtu", lambda d: d / "modes.vtk", "must end in .vtu"),
])
def test_cli_unusable_outputs_are_refused_before_the_mesh_is_loaded(
        tmp_path, capsys, no_work, flag, make, match):
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "sub.vtu").mkdir()
    target = make(tmp_path)
    assert main(["modes", str(tmp_path / "any.vtu"), flag, str(target), "--no-cache"]) == 2
    line = _one_line(capsys)
    assert line.startswith(f"modalsuper modes: {flag} ") and match in line, line


def test_cli_same_json_and_vtu_refused(tmp_path, capsys, no_work):
    p = tmp_path / "m.vtu"
    assert main(["modes", "x.vtu", "--json", str(p), "--vtu", str(p)]) == 2
    assert "name the same file" in _one_line(capsys)


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0,
                    reason="root writes into read-only folders")
def test_cli_read_only_folder_refused(tmp_path, capsys, no_work):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert main(["modes", "x.vtu", "--json", str(ro / "m.json")]) == 2
        assert "is not writable" in _one_line(capsys)
    finally:
        ro.chmod(0o700)


def test_cli_output_in_a_new_folder_is_fine(tmp_path, capsys):
    mesh = save(_bar(), tmp_path / "bar.vtu")
    out = tmp_path / "new" / "deeper" / "m.json"
    assert main(["modes", str(mesh), "--n-modes", "2", "--no-cache", "--quiet",
                 "--json", str(out)]) == 0
    assert json.loads(out.read_text())["n_rigid"] == 6
    assert not list(out.parent.glob("*.tmp")) and not list(out.parent.glob(".*.tmp"))


def test_the_family():
    assert issubclass(MeshFileError, InputFileError) and issubclass(MeshFileError, MeshError)
    assert issubclass(MeshError, ModalsuperError) and issubclass(MeshError, ValueError)
