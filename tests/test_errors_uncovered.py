"""User errors of docs/errors.md that no other test raised: each bad input, its class and message.

One case per catalogue entry (issue 16, item 7). Each case is the smallest input that reaches the
check; the scene cases start from the example scene (`modalsuper.workflows.scene.EXAMPLE`), which is
valid, and break one key.
"""

import copy
import sys

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

import numpy as np
import pytest

from modalsuper.errors import InputError, InputTypeError
from modalsuper.geometry.body import Body, MeshError
from modalsuper.workflows.scene import EXAMPLE, Scene, SceneError


def _example():
    return tomllib.loads(EXAMPLE)


def _set(path, value):
    """A change of the example scene: ``path`` = value (``None`` deletes the key)."""
    def change(d):
        *head, last = path
        for k in head:
            d = d[k]
        if value is None:
            del d[last]
        else:
            d[last] = value
    return change


def _mesh_body(d):
    d["body"] = {"mesh": "bar.vtu"}


def _both(*changes):
    def change(d):
        for c in changes:
            c(d)
    return change


@pytest.mark.parametrize("change, match", [
    (_set(("body",), {"shape": "bar", "L": "long"}), r"\[body\] L must be a number, got 'long'"),
    (_set(("body", "merge_nodes"), True), r"merge_nodes = true applies to a mesh file"),
    (_both(_mesh_body, _set(("body", "mesh"), 3)), r"\[body\] mesh must be a string path, got 3"),
    (_both(_mesh_body, _set(("body", "L"), 1.0)),
     r"unknown key\(s\) \['L'\] in \[body\] with mesh = \.\.\.; shape parameters only apply"),
    (_set(("body", "insert"), {"box": [[0, 0, 0]]}),
     r"\[body.insert\] box must be \[\[x0, y0, z0\], \[x1, y1, z1\]\], got \[\[0, 0, 0\]\]"),
    (_set(("body", "insert"), {"box": [[0, 0, 0], [1, 1, 1]], "free": [1]}),
     r"\[body.insert\] free must be an array of motion names from \[.*\], got \[1\]"),
    (_set(("body", "insert"), 5), r"\[body.insert\] must be a table, got int"),
    (_set(("modes", "n_modes"), 0), r"\[modes\] n_modes must be positive, got 0"),
    (_set(("modes", "f_cut"), -1.0), r"\[modes\] f_cut must be >= 0, got -1.0"),
    (_set(("load",), {"point": [0, 0, 0]}), r"missing required key 'kind' in \[load\]"),
    (_set(("load", "history"), [[0.0, 0.0], [1.0, 1.0]]),
     r"\[load\] history = \[\[t, f\], \.\.\.\] excludes shape, duration, impulse and peak"),
    (_both(*[_set(("load", k), None) for k in ("shape", "duration", "impulse")],
           _set(("load", "history"), [[0.0, 1.0, 2.0]])),
     r"\[load\] history must be an array of \[t, f\] pairs, got \[\[0.0, 1.0, 2.0\]\]"),
    (_both(*[_set(("load", k), None) for k in ("shape", "duration", "impulse")],
           _set(("load", "history"), [])),
     r"\[load\] history must hold at least two \[t, f\] pairs, got \[\]"),
    (_set(("load", "duration"), None), r"missing required key 'duration' in \[load\] \(kind"),
    (_set(("motion",), {"frame": "spinning"}), r"\[motion\] frame must be one of \[.*\], got 'spinning'"),
    (_both(_set(("motion",), {"frame": "floating"}),
           _set(("body", "insert"), {"box": [[0, 0, 0], [0.1, 0.1, 0.1]]})),
     r"\[motion\] frame = 'floating' needs a free body, but \[body.insert\] constrains it"),
    (_set(("time", "times"), [0.0, 1.0]), r"\[time\] times = \[\.\.\.\] excludes t_end and fs"),
    (_both(_set(("time",), {"times": []})),
     r"\[time\] times must be a non-empty array of numbers, got \[\]"),
    (_set(("time", "fs"), -1.0), r"\[time\] fs must be positive, got -1.0"),
    (_set(("sensors",), []), r"\[\[sensors\]\] is empty: a scene needs at least one sensor"),
    (_set(("load", "direction"), [1.0, 0.0]),
     r"\[load\] direction must be an array of 3 numbers, got \[1.0, 0.0\]"),
    (_set(("load", "point"), None), r"\[load\] needs exactly one of \['point', 'landmark', 'node_set'\]"),
])
def test_scene_errors_of_the_catalogue(tmp_path, change, match):
    d = _example()
    change(d)
    with pytest.raises(SceneError, match=match):
        Scene.from_dict(d, base_dir=tmp_path)


def test_a_scene_that_is_not_toml(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[body\nshape = 'bar'\n")
    with pytest.raises(SceneError, match=r"s.toml: not valid TOML: "):
        Scene.from_toml(path)


def test_the_example_scene_is_valid(tmp_path):
    """The cases above each break a scene that is valid before the change."""
    scene = Scene.from_dict(copy.deepcopy(_example()), base_dir=tmp_path)
    assert scene.body["shape"] == "bar"


# --- geometry and meshes -------------------------------------------------------------------------

_TET = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(points=np.array([["a", "b", "c"]] * 4), cells=[[0, 1, 2, 3]]), InputTypeError,
     r"points must be numeric, got dtype <U1"),
    (dict(points=_TET, cells=np.zeros((0, 4), dtype=int)), InputError,
     r"cells is empty: a body needs at least one tetrahedron"),
    (dict(points=_TET, cells=[[0.0, 1.0, 2.0, 3.5]]), InputTypeError,
     r"cells must hold integer indices, got dtype float64"),
    (dict(points=_TET, cells=[[0, 1, 2, 3]], node_sets={"top": [7]}), InputError,
     r"node set 'top' indexes points outside 0\.\.3"),
    (dict(points=_TET, cells=[[0, 1, 2, 3]], regions={"": [0]}), InputTypeError,
     r"names must be non-empty strings, got ''"),
])
def test_body_errors_of_the_catalogue(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        Body(**kwargs)


def test_as_body_refuses_other_objects():
    from modalsuper.geometry.body import as_body
    with pytest.raises(InputTypeError, match=r"expected a Body or an FEModel, got list"):
        as_body([1, 2])


def test_mesh_file_with_mixed_orders_and_save_options(tmp_path):
    import meshio
    from modalsuper.geometry.io import load_mesh, save
    from modalsuper.geometry.structured import box_mesh

    p2 = box_mesh(1.0, 1.0, 1.0, n=1, order=2)
    mixed = meshio.Mesh(p2.points, [("tetra", p2.cells[:, :4]), ("tetra10", p2.cells)])
    mixed.write(tmp_path / "mixed.vtu")
    with pytest.raises(MeshError, match=r"mixed.vtu' mixes \['tetra', 'tetra10'\] cells; "
                                        r"use one element order"):
        load_mesh(tmp_path / "mixed.vtu")
    with pytest.raises(InputError, match=r"msh_version must be '4.1' or '2.2', got '3.0'"):
        save(p2, tmp_path / "a.msh", msh_version="3.0")
    with pytest.raises(InputError, match=r"binary=True is supported for msh_version='2.2' only"):
        save(p2, tmp_path / "b.msh", binary=True)


# --- modal basis cache ---------------------------------------------------------------------------

def test_a_cache_file_that_cannot_be_written_warns_and_returns_the_basis(tmp_path, monkeypatch):
    from modalsuper.errors import CacheWarning
    from modalsuper.fem.model import FEModel, Material
    from modalsuper.geometry.structured import box_mesh
    from modalsuper.modal import cache as mcache

    model = FEModel.from_body(box_mesh(1.0, 0.2, 0.2, n=(3, 1, 1)), Material(1e6, 0.3, 1000.0))

    def full_disk(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(mcache, "save_basis", full_disk)
    with pytest.warns(CacheWarning, match=r"could not write the modal-basis cache .*: "
                                          r"\[Errno 28\] No space left on device"):
        basis = mcache.get_basis(model, n_modes=4, cache_dir=tmp_path)
    assert basis.omega.size == 4 and not basis.info["cache_hit"]


# --- run and output ------------------------------------------------------------------------------

def test_signals_that_do_not_fit_in_memory_or_on_the_disk(tmp_path, monkeypatch):
    import shutil
    from modalsuper.workflows import run

    scene = Scene.from_dict(_example(), base_dir=tmp_path)
    with pytest.raises(InputError, match=r"\[time\] 4001 samples x 1 sensor\(s\) need .* GiB of "
                                         r"signals, more than the 9.31e-10 GiB available \(given\); "
                                         r"shorten t_end or lower fs"):
        run.check_run(scene, available=1.0)
    run.check_run(scene, tmp_path / "out", available=None)  # fits: no error
    usage = shutil.disk_usage(tmp_path)
    monkeypatch.setattr(run.shutil, "disk_usage", lambda p: usage._replace(free=0))
    with pytest.raises(InputError, match=r"--out .*out': the results need about .* GiB, "
                                         r"the disk has 0 GiB free"):
        run.check_run(scene, tmp_path / "out", available=None)


def test_an_insert_box_outside_a_mesh_file(tmp_path):
    from modalsuper.geometry.io import save
    from modalsuper.geometry.structured import box_mesh
    from modalsuper.workflows.run import run_scene

    save(box_mesh(1.0, 0.1, 0.1, n=(4, 1, 1), order=2), tmp_path / "bar.vtu")
    d = _example()
    d["body"] = {"mesh": "bar.vtu", "insert": {"box": [[5, 5, 5], [6, 6, 6]]}}
    scene = Scene.from_dict(d, base_dir=tmp_path)
    with pytest.raises(SceneError, match=r"\[body.insert\] box \(\(5.0, 5.0, 5.0\), "
                                         r"\(6.0, 6.0, 6.0\)\) holds no cell of the body"):
        run_scene(scene, cache=False)


# --- command line --------------------------------------------------------------------------------

def test_modes_output_files_that_cannot_be_written(tmp_path, monkeypatch):
    from modalsuper.cli import modes

    target = tmp_path / "m.json"
    target.write_text("{}")
    monkeypatch.setattr(modes.os, "access", lambda p, mode: False)
    with pytest.raises(InputError, match=r"--json '.*m.json' cannot be written: the file is read-only"):
        modes.check_output_file("--json", target)
    monkeypatch.undo()

    def refuse(*a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(modes.tempfile, "NamedTemporaryFile", refuse)
    with pytest.raises(InputError, match=r"--json '.*m.json' cannot be written: the folder "
                                         r"'.*' is not writable \(Permission denied\)"):
        modes.check_output_file("--json", target)


def test_modes_insert_free_without_an_insert_box(tmp_path, capsys):
    from modalsuper.cli import main
    from modalsuper.geometry.io import save
    from modalsuper.geometry.structured import box_mesh

    mesh = save(box_mesh(1.0, 0.1, 0.1, n=(4, 1, 1), order=2), tmp_path / "bar.vtu")
    assert main(["modes", str(mesh), "--insert-free", "x", "--no-cache", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["modalsuper modes: --insert-free needs an insert (--insert-box)"]


def test_a_cache_folder_that_cannot_be_written_warns_once(tmp_path, monkeypatch):
    """tests/test_cache_reliability.py covers this with chmod, which root ignores (it skips)."""
    from modalsuper import cache as ms_cache
    from modalsuper.errors import CacheWarning

    monkeypatch.setattr(ms_cache, "_can_write", lambda folder: False)
    with pytest.warns(CacheWarning, match=r"the modalsuper cache folder .*bases is not writable; "
                                          r"results are computed but not stored \(set "
                                          r"MODALSUPER_CACHE_DIR to a writable folder\)"):
        assert ms_cache.usable_cache_dir(tmp_path, sub="bases", write=True) is None
    assert ms_cache.usable_cache_dir(tmp_path, sub="bases", write=False) == tmp_path / "bases"


def test_a_face_shared_by_three_cells_is_not_a_manifold():
    from modalsuper.geometry.validate import check_body

    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, 0.2, 1], [0.2, 0.2, -1], [0.3, 0.3, 2.0]])
    check_body(Body(p[:5], [[0, 1, 2, 3], [0, 2, 1, 4]]))  # two cells on the face: fine
    with pytest.raises(MeshError, match=r"a face is shared by 3 cells: the mesh is not a manifold"):
        check_body(Body(p, [[0, 1, 2, 3], [0, 2, 1, 4], [0, 1, 2, 5]]))


def test_box_mesh_origin_and_modes_vtu_arguments(tmp_path):
    from modalsuper.geometry.structured import box_mesh
    from modalsuper.modal.basis import ModalBasis
    from modalsuper.fem.model import FEModel, Material
    from modalsuper.report.vtu import write_modes_vtu

    with pytest.raises(InputError, match=r"origin must be 3 finite coordinates in metres, "
                                         r"got .*nan"):
        box_mesh(1.0, 1.0, 1.0, n=1, origin=(0.0, np.nan, 0.0))
    body = box_mesh(1.0, 0.2, 0.2, n=(3, 1, 1))
    basis = ModalBasis.compute(FEModel.from_body(body, Material(1e6, 0.3, 1000.0)), n_modes=2)
    with pytest.raises(InputError, match=r"path must end in \.vtu, got '.*modes\.vtk'"):
        write_modes_vtu(body, basis, tmp_path / "modes.vtk")
    other = box_mesh(1.0, 0.2, 0.2, n=(4, 1, 1))
    with pytest.raises(InputError, match=rf"the basis has {basis.phi.shape[0]} DOFs but the body "
                                         rf"has 3 \* {other.n_points} = {3 * other.n_points}"):
        write_modes_vtu(other, basis, tmp_path / "modes.vtu")


def test_an_unknown_demo_variant():
    from modalsuper.workflows.demo import VARIANTS, run_variant

    with pytest.raises(InputError, match=r"variant must be one of \[.*\], got 'donkey'"):
        run_variant("donkey")
    assert "donkey" not in VARIANTS
