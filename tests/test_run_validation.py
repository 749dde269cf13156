"""Issue 16, "validate everything before heavy work": a scene is refused before meshing
(keys, values, names the built-in shape will have, sensor names, output folder, sizes), and
what needs the mesh is refused right after it, before assembly and the eigen-solve."""

import copy
import math
import time

import numpy as np
import pytest

from modalsuper.cli import main
from modalsuper.errors import InputError
from modalsuper.geometry.io import save
from modalsuper.geometry.locate import OutsideBodyError
from modalsuper.geometry.structured import box_mesh
from modalsuper.modal.budget import (available_memory, check_eigen_budget, estimate_eigen,
                                     weyl_mode_count)
from modalsuper.report.output import check_file_name, check_file_names
from modalsuper.workflows import run as wrun
from modalsuper.workflows.run import check_run, run_scene
from modalsuper.workflows.scene import Scene, SceneError
from tests.scenes import bar_scene


def _force_scene(body):
    return {"body": body, "material": {"E": 1e6, "nu": 0.3, "rho": 1000.0},
            "modes": {"n_modes": 4},
            "load": {"kind": "force", "point": [1.0, 0.05, 0.05], "direction": [-1.0, 0.0, 0.0],
                     "impulse": 1.0, "duration": 0.001},
            "time": {"t_end": 0.1, "fs": 100.0},
            "sensors": [{"name": "tip", "point": [1.0, 0.05, 0.05]}]}


@pytest.fixture()
def no_meshing(monkeypatch):
    """Any attempt to mesh a built-in shape fails the test."""
    import modalsuper.geometry.shapes._animal as animal
    import modalsuper.geometry.shapes.primitives as prim

    def meshed(*a, **k):
        raise AssertionError("a shape was meshed before the scene was refused")
    monkeypatch.setattr(prim, "_mesh_solid", meshed)
    monkeypatch.setattr(animal, "mesh_parts", meshed)


# -- before meshing: the scene alone ------------------------------------------------------
def _bar():
    return _force_scene({"shape": "bar", "h": 0.05})


def _horse():
    return _force_scene({"shape": "horse", "h": 0.15})


def _set(path, value):
    def edit(d):
        node = d
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
    return edit


BEFORE_MESHING = [
    # names the built-in shape will have
    (_bar, _set(("sensors", 0), {"name": "nose", "landmark": "nose"}),
     r"\[sensors\[0\]\] landmark 'nose' is not a landmark of shape 'bar'; known: none"),
    (_horse, _set(("sensors", 0), {"name": "hoof", "landmark": "hoof"}),
     r"landmark 'hoof' is not a landmark of shape 'horse'; known: \['belly', 'left_ear'"),
    (_bar, lambda d: (d["load"].pop("point"), d["load"].update(node_set="top")),
     r"\[load\] node_set 'top' is not a node set of shape 'bar'; known: \['wall_patch'\]"),
    (_bar, _set(("load",), {"kind": "pulse", "speed": 0.1, "patch": "front"}),
     r"\[load\] patch 'front' is not a node set of shape 'bar'"),
    (_bar, _set(("load",), {"kind": "wall", "speed": 0.1, "candidates": "rim"}),
     r"\[load\] candidates 'rim' is not a node set of shape 'bar'"),
    (_horse, _set(("sensors", 0, "name"), "left_ear"), None),  # a valid horse scene: no error
    # insert motions and box
    (_bar, _set(("body", "insert"), {"box": [[0.4, -1, -1], [0.6, 1, 1]], "free": ["x", "spin"]}),
     r"\[body.insert\] free has unknown motion\(s\) \['spin'\]"),
    (_bar, _set(("body", "insert"), {"box": [[0.6, -1, -1], [0.4, 1, 1]]}),
     r"\[body.insert\] box must have box\[0\] < box\[1\]"),
    (_bar, _set(("body", "insert"), {"box": [[0.4, -1, -1], [0.6, 1, 1]], "free": []}),
     r"\[body.insert\] free must name at least one motion"),
    # loads
    (_bar, _set(("load", "direction"), [0.0, 0.0, 0.0]), r"\[load\] direction must be a non-zero"),
    (_bar, lambda d: [d["load"].pop(k) for k in ("impulse", "duration")] and d["load"].update(
        history=[[0.0, 0.0], [2e-3, 1.0], [1e-3, 0.0]]),
     r"\[load\] history: times must be non-decreasing, but times\[2\]=0.001 < times\[1\]=0.002"),
    (_bar, _set(("load", "duration"), -1e-3), r"\[load\] HalfSine duration must be > 0 s"),
    (_bar, _set(("load", "shape"), "boxcar"), r"\[load\] shape must be one of"),
    (_bar, _set(("load",), {"kind": "pulse", "speed": 0.1, "restitution": 2.0}),
     r"\[load\] WallImpact restitution must be in \[0, 1\]"),
    (_bar, _set(("load",), {"kind": "wall", "speed": -0.1}), r"\[load\] RigidWall speed"),
    (_bar, _set(("load",), {"kind": "wall", "speed": 0.1, "normal": [0, 0, 0]}),
     r"\[load\] RigidWall normal must be a finite non-zero 3-vector"),
    # numbers TOML allows but physics does not
    (_bar, _set(("time", "fs"), math.inf), r"\[time\] fs=inf: must be a finite number"),
    (_bar, _set(("load", "point", 1), math.nan), r"\[load\] point\[1\]=nan: must be a finite"),
    (_bar, _set(("material", "nu"), 0.5), r"\[material\] Material nu=0.5"),
    # sensor names: files and HDF5 datasets
    (_bar, _set(("sensors", 0, "name"), "a/b"), r"\[\[sensors\]\] sensor name 'a/b' .* contains '/'"),
    (_bar, _set(("sensors", 0, "name"), "a\\b"), r"contains '\\\\'"),
    (_bar, _set(("sensors", 0, "name"), "a\0b"), r"contains '\\x00'"),
    (_bar, _set(("sensors", 0, "name"), ""), r"sensor name '' .* non-empty"),
    (_bar, _set(("sensors", 0, "name"), ".."), r"it is a folder reference"),
    (_bar, _set(("sensors", 0, "name"), "."), r"it is a folder reference"),
    (_bar, _set(("sensors", 0, "name"), "CON"), r"reserved device name"),
    (_bar, _set(("sensors", 0, "name"), "tip "), r"ends with a space"),
    (_bar, lambda d: d["sensors"].append({"name": "TIP", "point": [0.5, 0.05, 0.05]}),
     r"sensor names 'tip' and 'TIP' are one file name"),
]


@pytest.mark.parametrize("base, edit, match", BEFORE_MESHING)
def test_scene_is_refused_before_meshing(no_meshing, base, edit, match):
    d = base()
    edit(d)
    if match is None:
        Scene.from_dict(d)  # passes: the check is not a blanket refusal
        return
    with pytest.raises(SceneError, match=match):
        Scene.from_dict(d)


def test_the_shape_name_tables_match_what_the_shapes_build(tmp_path):
    """SHAPE_LANDMARKS / SHAPE_NODE_SETS are what bar and sphere really give (gmsh)."""
    pytest.importorskip("gmsh")
    from modalsuper.geometry import shapes

    for name, kw in (("bar", {"h": 0.05}), ("sphere", {"h": 0.5})):
        body = getattr(shapes, name)(cache=False, **kw)
        assert tuple(sorted(body.landmarks)) == tuple(sorted(shapes.SHAPE_LANDMARKS[name]))
        assert tuple(sorted(body.node_sets)) == tuple(sorted(shapes.SHAPE_NODE_SETS[name]))


def test_cli_refuses_bad_landmark_before_meshing(no_meshing, tmp_path, capsys):
    (tmp_path / "s.toml").write_text("""
[body]
shape = "bar"
[material]
E = 1e6
nu = 0.3
rho = 1000.0
[modes]
n_modes = 4
[load]
kind = "pulse"
speed = 0.1
[time]
t_end = 1.0
fs = 100.0
[[sensors]]
name = "ear"
landmark = "left_ear"
""")
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "landmark 'left_ear' is not a landmark of shape 'bar'" in err[0]


def test_too_many_samples_are_refused_before_meshing(no_meshing):
    d = _bar()
    d["time"] = {"t_end": 1e6, "fs": 1e6}  # 1e12 samples
    scene = Scene.from_dict(d)
    with pytest.raises(InputError, match=r"\[time\] \d{13} samples x 1 sensor\(s\) need .* GiB"):
        run_scene(scene, cache=False)
    check_run(scene, available=None)  # no memory check asked: passes


def test_out_dir_names_taken_by_a_folder_are_refused(tmp_path):
    scene = Scene.from_dict(_bar())
    (tmp_path / "o" / "tip.csv").mkdir(parents=True)
    with pytest.raises(InputError, match=r"the output file 'tip.csv' exists as a folder"):
        check_run(scene, tmp_path / "o")
    check_run(scene, tmp_path / "p")


# -- right after meshing, before assembly -------------------------------------------------
@pytest.fixture()
def mesh_scene(tmp_path, monkeypatch):
    """A tiny box-mesh scene (1 575 DOFs) and a guard that fails on assembly."""
    save(box_mesh(1.0, 0.1, 0.1, n=(10, 2, 2), order=2), tmp_path / "bar.vtu")
    d = _force_scene({"mesh": "bar.vtu"})

    def assembled(*a, **k):
        raise AssertionError("the model was assembled before the scene was refused")
    monkeypatch.setattr(wrun.FEModel, "from_body", assembled)
    return d, tmp_path


@pytest.mark.parametrize("edit, error, match", [
    (_set(("sensors", 0), {"name": "s", "landmark": "nose"}), SceneError,
     r"\[sensors\[0\]\] landmark 'nose' is not a landmark of mesh 'bar.vtu'; known: none"),
    (_set(("sensors", 0, "point"), [2.0, 0.05, 0.05]), OutsideBodyError, r"tip"),
    (_set(("load", "point"), [1.0, 0.5, 0.05]), OutsideBodyError, r"\[load\] point"),
    (lambda d: (d["load"].pop("point"), d["load"].update(node_set="top")), SceneError,
     r"\[load\] node_set 'top' is not a node set of mesh 'bar.vtu'"),
    (_set(("modes", "n_modes"), 5000), InputError,
     r"\[modes\] n_modes=5000 is more than half of the model's 1569 free elastic DOFs "
     r"\(1575 DOFs, 6 rigid\).*estimate [0-9.]+ GiB.*at most 784 modes"),
])
def test_mesh_checks_come_before_assembly(mesh_scene, edit, error, match):
    d, folder = mesh_scene
    edit(d)
    scene = Scene.from_dict(d, base_dir=folder)
    t0 = time.perf_counter()
    with pytest.raises(error, match=match):
        run_scene(scene, cache=False)
    if "n_modes" in match:  # the budget is arithmetic on the node count: well under a second
        assert time.perf_counter() - t0 < 1.0


def test_a_valid_mesh_scene_reaches_assembly(mesh_scene):
    d, folder = mesh_scene
    d["modes"]["n_modes"] = 784  # the most the budget accepts (half of 1569 elastic DOFs)
    with pytest.raises(AssertionError, match="assembled"):
        run_scene(Scene.from_dict(d, base_dir=folder), cache=False)


def test_insert_changes_the_free_dofs_of_the_budget(mesh_scene):
    d, folder = mesh_scene
    d["body"]["insert"] = {"box": [[0.35, -1, -1], [0.65, 1, 1]], "free": ["x"]}
    d["modes"]["n_modes"] = 784  # fine for the free bar, too many once the insert is rigid
    with pytest.raises(InputError, match=r"\(1575 DOFs, 1 rigid\)"):
        run_scene(Scene.from_dict(d, base_dir=folder), cache=False)


def test_memory_refusal_names_the_estimate(mesh_scene):
    from modalsuper.workflows.run import check_body
    from modalsuper.geometry.io import load_mesh

    d, folder = mesh_scene
    scene = Scene.from_dict(d, base_dir=folder)
    body = load_mesh(folder / "bar.vtu")
    need = estimate_eigen(body.n_points, 4).bytes_total
    with pytest.raises(InputError, match=r"needs more memory than this machine has available: "
                                         r"estimate .* GiB > .* GiB \(given\)"):
        check_body(scene, body, available=0.5 * need)
    check_body(scene, body, available=2.0 * need)


def test_cli_refuses_a_huge_n_modes_fast(tmp_path, capsys):
    save(box_mesh(1.0, 0.1, 0.1, n=(4, 1, 1), order=2), tmp_path / "bar.msh")
    d = _force_scene({"mesh": "bar.msh"})
    text = "\n".join([
        '[body]\nmesh = "bar.msh"', "[material]\nE = 1e6\nnu = 0.3\nrho = 1000.0",
        "[modes]\nn_modes = 30000",
        "[load]\nkind = \"force\"\npoint = [1.0, 0.05, 0.05]\ndirection = [-1.0, 0.0, 0.0]\n"
        "impulse = 1.0\nduration = 0.001",
        "[time]\nt_end = 1.0\nfs = 100.0", '[[sensors]]\nname = "tip"\npoint = [1.0, 0.05, 0.05]'])
    assert d["modes"]  # the same scene as the dict helper, as TOML
    (tmp_path / "s.toml").write_text(text)
    t0 = time.perf_counter()
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--no-cache"]) == 2
    assert time.perf_counter() - t0 < 1.0
    err = capsys.readouterr().err.strip().splitlines()
    # 81 nodes, 243 DOFs, 237 elastic: at most 118 modes
    assert len(err) == 1 and "n_modes=30000 is more than half of the model's 237" in err[0], err
    assert not (tmp_path / "o" / "results.h5").exists()


# -- the budget itself --------------------------------------------------------------------
def test_budget_counts_and_limits():
    b = estimate_eigen(1000, 40)
    assert (b.n_dofs, b.n_free, b.n_rigid) == (3000, 3000, 6)
    assert b.max_modes == 1497
    # vectors: the Lanczos basis (2 k + 1 = 81 vectors) plus the k modes, 8 bytes a value
    assert b.bytes_vectors == 8 * (81 * 3000 + 40 * 3000)
    check_eigen_budget(estimate_eigen(1000, 1497), available=None)
    with pytest.raises(InputError, match="more than half"):
        check_eigen_budget(estimate_eigen(1000, 1498), available=None)
    # the dense path (<= 100 free DOFs) takes every elastic mode
    small = estimate_eigen(30, 84)
    assert small.max_modes == 84 and small.bytes_factor == 0
    with pytest.raises(InputError, match=r"n_modes=85 is more than the model's 84"):
        check_eigen_budget(estimate_eigen(30, 85), available=None)


def test_a_huge_request_is_refused_on_this_machine():
    """30 000 modes on 6 M DOFs need terabytes: refused against the real available memory."""
    avail, source = available_memory()
    if avail is None:
        pytest.skip("this platform reports no available memory")
    b = estimate_eigen(2_000_000, 30_000)
    assert b.bytes_total > avail
    with pytest.raises(InputError, match=rf"more memory than this machine has available.*"
                                         rf"\({source}\)"):
        check_eigen_budget(b)


def test_factor_estimate_bounds_a_measured_factorisation():
    """Oracle: PARDISO's own count of the factor's entries on a P2 box (2 205 DOFs)."""
    from modalsuper.fem.model import FEModel, Material
    from modalsuper.linalg import available_backends, factorize_spd

    if "pardiso" not in available_backends():
        pytest.skip("PARDISO is not installed")
    body = box_mesh(1.0, 0.3, 0.2, n=(10, 3, 2), order=2)
    K, M = FEModel.from_body(body, Material(1e6, 0.3, 1000.0)).reduced()
    nnz = factorize_spd(K + M, backend="pardiso").details["nnz_factor"]
    est = estimate_eigen(body.n_points, 10).bytes_factor / 16.0  # entries
    assert nnz <= est <= 10 * nnz, (nnz, est)


def test_available_memory_fallbacks(monkeypatch):
    import builtins
    import os

    real_open = builtins.open

    def no_proc(path, *a, **k):
        if str(path) == "/proc/meminfo":
            raise OSError("no /proc here")
        return real_open(path, *a, **k)
    monkeypatch.setattr(builtins, "open", no_proc)
    monkeypatch.setattr(os, "sysconf", lambda name: {"SC_AVPHYS_PAGES": 1000,
                                                     "SC_PAGE_SIZE": 4096}[name])
    assert available_memory() == (4096000.0, "sysconf SC_AVPHYS_PAGES")

    def no_sysconf(name):
        raise ValueError(name)
    monkeypatch.setattr(os, "sysconf", no_sysconf)
    assert available_memory() == (None, "unknown")
    # unknown memory: the size rule still holds, the memory is not checked
    check_eigen_budget(estimate_eigen(2_000_000, 30_000))


def test_weyl_count_against_a_hand_value_and_the_bar():
    # E = 1e6, nu = 0.25, rho = 1000: c_s = 20 m/s, c_p = 20 sqrt(3) m/s; V = 1 m^3, 100 Hz
    c_s, c_p = 20.0, 20.0 * math.sqrt(3.0)
    expect = 4 * math.pi / 3 * 1e6 * (1 / c_p ** 3 + 2 / c_s ** 3)
    assert weyl_mode_count(1.0, 100.0, 1e6, 0.25, 1000.0) == pytest.approx(expect, rel=1e-14)


# -- file names ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["left_ear", "s1.v", "Ωmega", "a-b_c.1", ".hidden"])
def test_good_file_names_pass(name):
    assert check_file_name(name) == name


@pytest.mark.parametrize("name", ["a/b", "a\\b", "", ".", "..", "nul", "LPT1.txt", "x\ty",
                                  "trail.", " lead", "a" * 201, 3])
def test_bad_file_names_are_refused(name):
    with pytest.raises(InputError, match="cannot be a file or HDF5 name"):
        check_file_name(name, "sensor name")


def test_case_insensitive_duplicates():
    check_file_names(["a", "b", "A.x"])
    with pytest.raises(InputError, match="'Ab' and 'aB'"):
        check_file_names(["Ab", "c", "aB"], "sensor name")


def test_scene_copy_is_unchanged_by_validation():
    d = _bar()
    before = copy.deepcopy(d)
    Scene.from_dict(d)
    assert d == before and np.isfinite(d["time"]["fs"])


# -- [body] merge_nodes / --merge-nodes ------------------------------------------------------
def _cracked_bar(path):
    """The bar with every node of its mid-plane x = 0.5 doubled for the cells beyond it."""
    import meshio

    body = box_mesh(1.0, 0.1, 0.1, n=(4, 1, 1), order=2)
    pts, cells = np.array(body.points), np.array(body.cells)
    right = pts[cells].mean(axis=1)[:, 0] > 0.5
    mid = np.flatnonzero(np.abs(pts[:, 0] - 0.5) < 1e-12)
    new = {int(i): pts.shape[0] + k for k, i in enumerate(mid)}
    pts = np.vstack([pts, pts[mid]])
    cells[right] = np.vectorize(lambda i: new.get(int(i), i))(cells[right])
    meshio.write(path, meshio.Mesh(pts, [("tetra10", cells)]))
    return len(mid)


MERGE_SCENE = bar_scene(mesh="{mesh}", body_extra="{merge}", n_modes=6, t_end=0.2,
                        sensors=(("tip", (0.0, 0.05, 0.05)),))


def test_merge_nodes_key_and_flag(tmp_path, capsys):
    from modalsuper.geometry.body import MeshError
    from modalsuper.workflows.scene import Scene as S

    n_mid = _cracked_bar(tmp_path / "cracked.vtu")
    save(box_mesh(1.0, 0.1, 0.1, n=(4, 1, 1), order=2), tmp_path / "clean.vtu")
    (tmp_path / "s.toml").write_text(MERGE_SCENE.format(mesh="cracked.vtu", merge=""))
    # refused as it is: the duplicates are a crack
    with pytest.raises(MeshError, match="coincident"):
        run_scene(S.from_toml(tmp_path / "s.toml"), cache=False)
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "coincident" in capsys.readouterr().err
    # merged: the same signals as the clean mesh (the oracle), with the count in a warning
    (tmp_path / "m.toml").write_text(MERGE_SCENE.format(mesh="cracked.vtu",
                                                        merge="merge_nodes = true"))
    (tmp_path / "c.toml").write_text(MERGE_SCENE.format(mesh="clean.vtu", merge=""))
    clean = run_scene(S.from_toml(tmp_path / "c.toml"), cache=False).signals["velocity"]["tip"]
    with pytest.warns(UserWarning, match=rf"merged {n_mid} coincident node\(s\)"):
        merged = run_scene(S.from_toml(tmp_path / "m.toml"), cache=False)
    np.testing.assert_allclose(merged.signals["velocity"]["tip"], clean,
                               atol=1e-9 * np.abs(clean).max())
    with pytest.warns(UserWarning, match=rf"merged {n_mid} coincident node\(s\)"):
        assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
                     "--merge-nodes", "--no-cache", "--quiet"]) == 0
    assert (tmp_path / "o" / "run.json").exists()


def test_merge_nodes_is_for_mesh_files_only(no_meshing, tmp_path, capsys):
    d = _bar()
    d["body"]["merge_nodes"] = True
    with pytest.raises(SceneError, match=r"merge_nodes = true applies to a mesh file"):
        Scene.from_dict(d)
    d["body"]["merge_nodes"] = "yes"
    with pytest.raises(SceneError, match=r"\[body\] merge_nodes must be true or false"):
        Scene.from_dict(d)
    with pytest.raises(SceneError, match=r"--merge-nodes applies to a scene whose \[body\] is a "
                                         r"mesh file"):
        Scene.from_dict(_bar()).with_merge_nodes()


def test_f_max_is_budgeted_by_weyls_count(mesh_scene):
    """f_max: the memory is checked for Weyl's count of the modes below it (no mode limit)."""
    from modalsuper.geometry.io import load_mesh
    from modalsuper.workflows.run import check_body

    d, folder = mesh_scene
    d["modes"] = {"f_max": 200.0}
    scene = Scene.from_dict(d, base_dir=folder)
    body = load_mesh(folder / "bar.vtu")
    # the 1 x 0.1 x 0.1 m bar (0.01 m^3) of E = 1e6, nu = 0.3, rho = 1000 below 200 Hz:
    # c_s = 19.6 m/s, c_p = 36.7 m/s, and Weyl's law gives 95.6 modes by hand
    k = weyl_mode_count(float(body.signed_volumes().sum()), 200.0, 1e6, 0.3, 1000.0)
    assert 95.4 < k < 95.8
    with pytest.raises(InputError, match=r"\[modes\] f_max=200.0 Hz \(about 95 modes\) on 1575 "
                                         r"DOFs needs more memory"):
        check_body(scene, body, available=1.0)
    check_body(scene, body, available=None)
    d["modes"] = {"f_max": 1e6}  # Weyl: millions; capped at the mode limit, still only memory
    with pytest.raises(InputError, match=r"about 784 modes"):
        check_body(Scene.from_dict(d, base_dir=folder), body, available=1.0)
    check_body(Scene.from_dict(d, base_dir=folder), body, available=None)
