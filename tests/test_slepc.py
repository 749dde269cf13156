"""``solver="slepc"``: the modal basis on SLEPc/PETSc under MPI (issue 18).

Two kinds of tests:

- without MPI (always run): the solver choice and its errors, the missing-packages message, the
  cache key (the serial key plus the solver name), the node split;
- ``@pytest.mark.mpi`` (skipped when petsc4py, slepc4py, mpi4py or ``mpiexec`` is missing; the
  marker is not deselected by default, so a machine with the packages runs them): the
  distributed solve on 1 and 2 ranks against the serial path on a P2 box of 4 725 DOFs
  (oracle: the serial shift-invert Lanczos of `ModalBasis.compute`; frequencies to 1e-10
  relative, principal angles of the subspaces in the M inner product to 1e-8).

The box has three different sides, so no mode is degenerate (the smallest relative gap between
neighbours among its 20 lowest frequencies is 2.4e-4) and the 21st frequency is 9.4e-3 above the
20th, so the subspace of the first 20 modes is well defined.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from modalsuper.errors import InputError
from modalsuper.fem.constraints import RigidInsert
from modalsuper.fem.model import FEModel, Material
from modalsuper.geometry.structured import box_mesh
from modalsuper.modal import slepc
from modalsuper.modal.basis import ModalBasis
from modalsuper.modal.cache import basis_key, get_basis
from modalsuper.modal.slepc import ModelSpec, SlepcUnavailableError, node_ranges

MAT = Material(E=1.0e6, nu=0.3, rho=1000.0)
BOX = dict(L=1.0, b=0.37, c=0.23, n=(12, 4, 3), order=2)   # 4 725 DOFs
N_MODES = 20
FREQ_RTOL = 1e-10
ANGLE_TOL = 1e-8


def _have_slepc() -> bool:
    try:
        slepc.import_slepc()
    except SlepcUnavailableError:
        return False
    return True


HAVE_SLEPC = _have_slepc()
MPIEXEC = shutil.which("mpiexec")
needs_slepc = pytest.mark.skipif(not HAVE_SLEPC, reason="petsc4py/slepc4py/mpi4py not installed "
                                 "(Debian: python3-petsc4py python3-slepc4py python3-mpi4py)")
needs_mpiexec = pytest.mark.skipif(not (HAVE_SLEPC and MPIEXEC),
                                   reason="SLEPc or an mpiexec launcher is missing")


# -- without MPI ------------------------------------------------------------------------
def test_missing_packages_is_one_error_that_says_how_to_install(monkeypatch):
    for name in ("petsc4py", "slepc4py", "mpi4py"):
        monkeypatch.setitem(sys.modules, name, None)       # import fails as if absent
    monkeypatch.setattr(slepc, "_DEBIAN_SITE", ())
    with pytest.raises(SlepcUnavailableError, match="apt-get install python3-petsc4py"):
        slepc.import_slepc()
    model = FEModel.from_body(box_mesh(1.0, 0.5, 0.5, n=(3, 2, 2), order=2), MAT)
    with pytest.raises(ImportError, match='solver="slepc" needs petsc4py'):
        ModalBasis.compute(model, n_modes=3, solver="slepc")


def test_cli_without_packages_is_one_line_exit_2(monkeypatch, capsys):
    from modalsuper.cli.main import main

    for name in ("petsc4py", "slepc4py", "mpi4py"):
        monkeypatch.setitem(sys.modules, name, None)
    monkeypatch.setattr(slepc, "_DEBIAN_SITE", ())
    rc = main(["modes", "no-such-mesh.msh", "--solver", "slepc"])   # refused before meshing
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "python3-slepc4py" in err[0]


def test_serial_path_never_imports_petsc():
    code = ("import sys; from modalsuper.fem.model import FEModel, Material; "
            "from modalsuper.geometry.structured import box_mesh; "
            "from modalsuper.modal.basis import ModalBasis; "
            "m = FEModel.from_body(box_mesh(1.0, 0.5, 0.5, n=(4, 2, 2), order=2), "
            "Material(1e6, 0.3, 1e3)); ModalBasis.compute(m, n_modes=5); "
            "print(sorted(k for k in sys.modules if k.split('.')[0] in "
            "('petsc4py', 'slepc4py', 'mpi4py')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[]"


def test_unknown_solver_is_refused():
    body = box_mesh(1.0, 0.5, 0.5, n=(3, 2, 2), order=2)
    model = FEModel.from_body(body, MAT)
    with pytest.raises(InputError, match="solver must be one of .*'bogus'"):
        ModalBasis.compute(model, n_modes=3, solver="bogus")


def test_bad_counts_are_refused_before_petsc():
    body = box_mesh(1.0, 0.5, 0.5, n=(1, 1, 1), order=1)
    with pytest.raises(InputError, match="n_modes=100 is more than this model allows"):
        slepc.compute_basis(body, MAT, n_modes=100)
    with pytest.raises(InputError, match="f_max must be a positive frequency"):
        slepc.compute_basis(body, MAT, f_max=-1.0)
    with pytest.raises(InputError, match="shift_hz must be positive"):
        slepc.compute_basis(body, MAT, n_modes=2, shift_hz=0.0)
    with pytest.raises(InputError, match="material_index is needed"):
        slepc.compute_basis(body, {"*": MAT}, n_modes=2)


def test_key_is_the_serial_key_plus_the_solver_name():
    body = box_mesh(1.0, 0.5, 0.5, n=(3, 2, 2), order=2)
    model = FEModel.from_body(body, MAT)
    spec = ModelSpec.from_body(body, MAT)
    serial = basis_key(model, n_modes=5)
    assert basis_key(spec, n_modes=5) == serial            # the spec hashes as the model
    assert basis_key(model, n_modes=5, solver="serial") == serial
    assert basis_key(spec, n_modes=5, solver="slepc") != serial
    assert basis_key(spec, n_modes=5, solver="slepc") == basis_key(model, n_modes=5,
                                                                    solver="slepc")
    with pytest.raises(InputError, match="assembler must be one of"):
        ModelSpec.from_body(body, MAT, assembler="fortran")


def test_node_ranges_cover_every_node_once():
    b = node_ranges(1001, 4)
    assert b[0] == 0 and b[-1] == 1001 and np.all(np.diff(b) >= 250)
    with pytest.raises(InputError, match="n_nodes must be an integer >= n_ranks=4"):
        node_ranges(3, 4)
    with pytest.raises(InputError, match="n_ranks must be a positive integer"):
        node_ranges(10, 0)


# -- with MPI ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def serial_box():
    model = FEModel.from_body(box_mesh(**BOX), MAT)
    return model, ModalBasis.compute(model, n_modes=N_MODES)


def _compare(model, ref, omega, phi, phi0):
    """Largest relative frequency difference and sines of the largest principal angles."""
    M = model.M
    rel = float(np.max(np.abs(omega - ref.omega) / ref.omega))

    def sin_angle(A, B):                                   # A, B M-orthonormal columns
        R = B - A @ (A.T @ (M @ B))
        return float(np.sqrt(max(np.linalg.eigvalsh(R.T @ (M @ R)).max(), 0.0)))

    return rel, sin_angle(ref.phi, phi), sin_angle(ref.phi0, phi0)


_SCRIPT = textwrap.dedent("""
    import json, sys, numpy as np
    from modalsuper.fem.constraints import RigidInsert
    from modalsuper.fem.model import FEModel, Material
    from modalsuper.geometry.structured import box_mesh
    from modalsuper.modal.basis import ModalBasis
    from modalsuper.modal.slepc import ModelSpec
    box, k, out, free = json.loads(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4]
    box["n"] = tuple(box["n"])
    body, mat = box_mesh(**box), Material(1.0e6, 0.3, 1000.0)
    if free:   # the insert: a slice of cells; each rank builds the model (the test's shortcut)
        c = body.points[body.vertex_cells].mean(axis=1)
        body = body.with_regions(insert=np.flatnonzero((c[:, 0] > 0.4) & (c[:, 0] < 0.6)))
        spec = FEModel.from_body(body, mat, constraint=RigidInsert("insert", free=free.split(",")))
    else:
        spec = ModelSpec.from_body(body, mat)
    b = ModalBasis.compute(spec, n_modes=k, solver="slepc")
    if b is not None:
        np.savez(out, omega=b.omega, phi=b.phi, phi0=b.phi0, n_ranks=b.info["n_ranks"],
                 rank_dofs=[r["n_dofs"] for r in b.info["ranks"]],
                 effective_mass=b.info["effective_mass"], labels=list(b.rigid_labels))
""")


def _mpirun(n, tmp_path, free=""):
    """The script on `n` ranks under mpiexec, in a clean environment; its npz."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMPI_", "PMIX_", "PMI_"))}
    env.update(OMP_NUM_THREADS="1", OMPI_ALLOW_RUN_AS_ROOT="1",
               OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OMPI_MCA_rmaps_base_oversubscribe="1")
    out = tmp_path / f"ranks{n}{free.replace(',', '')}.npz"
    cmd = [MPIEXEC, "-n", str(n), sys.executable, "-c", _SCRIPT, json.dumps(BOX),
           str(N_MODES), str(out), free]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return np.load(out)


@pytest.mark.mpi
@needs_mpiexec
@pytest.mark.parametrize("n_ranks", [1, 2])
def test_ranks_reproduce_the_serial_basis(serial_box, tmp_path, n_ranks):
    model, ref = serial_box
    d = _mpirun(n_ranks, tmp_path)
    assert int(d["n_ranks"]) == n_ranks and int(d["rank_dofs"].sum()) == model.n_dofs
    if n_ranks > 1:
        assert d["rank_dofs"].max() < model.n_dofs            # the rows really are split
    rel, s_elastic, s_rigid = _compare(model, ref, d["omega"], d["phi"], d["phi0"])
    assert rel < FREQ_RTOL, rel
    assert s_elastic < ANGLE_TOL and s_rigid < ANGLE_TOL, (s_elastic, s_rigid)
    M = model.M
    np.testing.assert_allclose(d["phi"].T @ (M @ d["phi"]), np.eye(N_MODES), atol=1e-12)
    assert np.abs(d["phi0"].T @ (M @ d["phi"])).max() < 1e-12


@pytest.mark.mpi
@needs_mpiexec
def test_two_ranks_with_a_rigid_insert_reproduce_the_serial_basis(tmp_path):
    """The reduced pencil T^T K T formed by PETSc (PtAP), the insert's motions on the last
    rank; oracle: the serial path on the same FEModel. The effective masses (not zero here:
    a constrained body's elastic modes carry the rz inertia) against `effective_mass`."""
    body = box_mesh(**BOX)
    c = body.points[body.vertex_cells].mean(axis=1)
    body = body.with_regions(insert=np.flatnonzero((c[:, 0] > 0.4) & (c[:, 0] < 0.6)))
    model = FEModel.from_body(body, MAT, constraint=RigidInsert("insert", free=("x", "ry")))
    ref = ModalBasis.compute(model, n_modes=N_MODES)
    d = _mpirun(2, tmp_path, free="x,ry")
    assert d["labels"].tolist() == ["x", "ry"] and d["phi"].shape == (model.n_dofs, N_MODES)
    rel, s_elastic, s_rigid = _compare(model, ref, d["omega"], d["phi"], d["phi0"])
    assert rel < FREQ_RTOL and s_elastic < ANGLE_TOL and s_rigid < ANGLE_TOL, (rel, s_elastic,
                                                                               s_rigid)
    M = model.M
    np.testing.assert_allclose(d["phi"].T @ (M @ d["phi"]), np.eye(N_MODES), atol=1e-12)
    eff = ref.table(model)
    assert eff["rz"].max() > 0.1                              # a check that can fail
    for j, name in enumerate(("x", "y", "z", "rx", "ry", "rz")):
        np.testing.assert_allclose(d["effective_mass"][:, j], eff[name], rtol=0, atol=1e-10,
                                   err_msg=name)


@pytest.mark.mpi
@needs_slepc
def test_in_process_solve_is_cached_like_the_serial_basis(serial_box, tmp_path):
    import h5py

    model, ref = serial_box
    spec = ModelSpec.from_body(model.body, MAT)
    b = get_basis(spec, n_modes=N_MODES, solver="slepc", cache_dir=tmp_path)
    assert b.info["cache_hit"] is False and b.info["n_ranks"] == 1
    rel, s_elastic, s_rigid = _compare(model, ref, b.omega, b.phi, b.phi0)
    assert rel < FREQ_RTOL and s_elastic < ANGLE_TOL and s_rigid < ANGLE_TOL
    key = basis_key(model, n_modes=N_MODES, solver="slepc")
    path = tmp_path / "bases" / f"{key}.h5"
    serial_file = tmp_path / "serial.h5"
    from modalsuper.modal.cache import save_basis

    save_basis(ref, serial_file, "k")
    with h5py.File(path) as f, h5py.File(serial_file) as g:
        assert sorted(f) == sorted(g) and sorted(f.attrs) == sorted(g.attrs)
        assert all(f[n].shape == g[n].shape and f[n].dtype == g[n].dtype for n in f)
        assert "SLEPc" in json.loads(f.attrs["info"])["solver"]
    again = get_basis(spec, n_modes=N_MODES, solver="slepc", cache_dir=tmp_path)
    assert again.info["cache_hit"] is True
    np.testing.assert_array_equal(again.phi, b.phi)
    # the table without the model, from the effective masses of the distributed solve: for a
    # free body they are zero to rounding (elastic modes are M-orthogonal to the rigid motions),
    # so this checks the table's rows and their selection, not the effective-mass values
    got, ref_table = again.table(), b.table(model)
    np.testing.assert_array_equal(got["mode"], ref_table["mode"])
    np.testing.assert_array_equal(got["freq_hz"], ref_table["freq_hz"])
    assert all(np.abs(got[d]).max() < 1e-12 for d in ("x", "y", "z", "rx", "ry", "rz"))
    sub = again.band(float(again.freq[3]), float(again.freq[7]))
    np.testing.assert_array_equal(sub.table()["mode"], np.arange(4, 9))


def test_table_without_model_needs_stored_effective_masses(serial_box):
    _, ref = serial_box
    with pytest.raises(InputError, match=r"table\(\) needs the model"):
        ref.table()


# -- [modes] solver in a scene ------------------------------------------------------------------
def _bar_scene(solver):
    return {"body": {"mesh": "bar.vtu"}, "material": {"E": 1e6, "nu": 0.3, "rho": 1000.0},
            "modes": {"n_modes": 8, "solver": solver},
            "load": {"kind": "force", "point": [1.0, 0.1, 0.1], "direction": [0.0, -1.0, 0.0],
                     "impulse": 1.0, "duration": 0.01},
            "time": {"t_end": 0.2, "fs": 500.0}, "motion": {"frame": "linear"},
            "sensors": [{"name": "tip", "point": [0.0, 0.05, 0.05], "quantity": "velocity"}]}


def test_scene_solver_key_is_checked():
    from modalsuper.workflows.scene import Scene, SceneError

    with pytest.raises(SceneError, match=r"\[modes\] solver must be one of \['serial', 'slepc'\], "
                                         r"got 'arpack'"):
        Scene.from_dict(_bar_scene("arpack"))
    with pytest.raises(SceneError, match=r"\[modes\] solver must be a string"):
        Scene.from_dict(_bar_scene(2))
    assert Scene.from_dict(_bar_scene("slepc")).modes["solver"] == "slepc"


@pytest.mark.mpi
@needs_slepc
def test_scene_with_the_slepc_solver_gives_the_serial_signals(tmp_path):
    from modalsuper.geometry.io import save
    from modalsuper.workflows.run import run_scene
    from modalsuper.workflows.scene import Scene

    save(box_mesh(1.0, 0.1, 0.1, n=(6, 1, 1), order=2), tmp_path / "bar.vtu")
    out = {}
    for solver in ("serial", "slepc"):
        res = run_scene(Scene.from_dict(_bar_scene(solver), base_dir=tmp_path), cache=False)
        out[solver] = (res.signals["velocity"]["tip"], res.info["solver"])
    assert "SLEPc" in out["slepc"][1] and "SLEPc" not in out["serial"][1]
    ref = out["serial"][0]
    np.testing.assert_allclose(out["slepc"][0], ref, rtol=0, atol=1e-9 * np.abs(ref).max())


@pytest.mark.mpi
@needs_slepc
def test_two_materials_in_process_reproduce_the_serial_basis():
    """A region map of two materials (E and rho differ): each rank's sub-mesh carries them."""
    body = box_mesh(1.0, 0.37, 0.23, n=(8, 3, 2), order=2)
    c = body.points[body.vertex_cells].mean(axis=1)
    left = np.flatnonzero(c[:, 0] < 0.5)
    body = body.with_regions(soft=left, hard=np.setdiff1d(np.arange(body.n_cells), left))
    model = FEModel.from_body(body, {"soft": MAT, "hard": Material(E=8e6, nu=0.25, rho=3000.0)})
    ref = ModalBasis.compute(model, n_modes=12)
    b = ModalBasis.compute(model, n_modes=12, solver="slepc")
    rel, s_elastic, s_rigid = _compare(model, ref, b.omega, b.phi, b.phi0)
    assert rel < FREQ_RTOL and s_elastic < ANGLE_TOL and s_rigid < ANGLE_TOL
    one = ModalBasis.compute(FEModel.from_body(body, MAT), n_modes=12)   # it matters
    assert np.max(np.abs(one.omega - ref.omega) / ref.omega) > 0.1


def test_arguments_refused_before_petsc_is_imported(capsys):
    """The catalogue's slepc entries that need no PETSc: each refused before any import."""
    from modalsuper.cli.main import main
    from modalsuper.errors import InputTypeError

    body = box_mesh(1.0, 0.5, 0.5, n=(1, 1, 1), order=1)
    for kw in ({}, dict(n_modes=2, f_max=10.0)):
        with pytest.raises(InputError, match="give exactly one of n_modes and f_max"):
            slepc.compute_basis(body, MAT, **kw)
    for bad in (2.5, 0, -3):
        with pytest.raises(InputError, match=rf"n_modes must be a positive integer, got {bad}"):
            slepc.compute_basis(body, MAT, n_modes=bad)
    with pytest.raises(InputTypeError, match="material must be a Material, got str"):
        ModelSpec.from_body(body, "steel")
    rc = main(["modes", "no-such-mesh.msh", "--solver", "slepc",
               "--insert-box", "0", "0", "0", "1", "1", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--solver slepc takes a free body here" in err[0]


@pytest.mark.mpi
@needs_slepc
def test_solver_failures_in_process(monkeypatch):
    """SLEPc's own failures, in one process: no convergence in one restart, a body in two
    pieces (6 more zero-energy motions), and a stiffness that does not vanish on the rigid
    motions (each rank's assembly perturbed on its diagonal)."""
    from types import SimpleNamespace

    import scipy.sparse as sp

    from modalsuper import tolerances
    from modalsuper.modal.basis import ModalError

    body = box_mesh(1.0, 0.37, 0.23, n=(4, 2, 2), order=2)
    monkeypatch.setattr(tolerances, "SLEPC_MAX_IT", 1)
    with pytest.raises(ModalError, match=r"SLEPc converged \d+ of 12 eigenpairs in"):
        slepc.compute_basis(body, MAT, n_modes=12, tol_eig=1e-300)   # unreachable
    monkeypatch.undo()

    from modalsuper.geometry.body import Body

    two = Body(np.vstack([body.points, body.points + [2.0, 0.0, 0.0]]),
               np.vstack([body.cells, body.cells + body.n_points]))
    with pytest.raises(ModalError, match=r"6 elastic eigenvalue\(s\) are near zero besides"):
        slepc.compute_basis(two, MAT, n_modes=8)

    real = FEModel.from_body.__func__

    def stiff_on_its_diagonal(cls, b, material, **kw):
        m = real(cls, b, material, **kw)
        return SimpleNamespace(K=m.K + 1e-3 * abs(m.K).max() * sp.identity(m.K.shape[0]),
                               M=m.M)

    monkeypatch.setattr(FEModel, "from_body", classmethod(stiff_on_its_diagonal))
    with pytest.raises(ModalError, match="the stiffness matrix is inconsistent"):
        slepc.compute_basis(body, MAT, n_modes=4)
