"""User errors of docs/errors.md that no other test raised (second part): bad input, class, message.

One case per catalogue entry (issue 16, item 7), continuing `tests/test_errors_uncovered.py`. Each
case is the smallest input that reaches the check, on a box of three hexahedra (P1 or P2) and a
basis of a few modes, so the file runs in seconds. Where a check guards an internal step (the gmsh
bridge, the skfem assembly), the case calls that step with the input that trips it.
"""

from types import SimpleNamespace

import numpy as np
import pytest
import scipy.sparse as sp

from modalsuper.errors import InputError, InputTypeError, ModalsuperWarning
from modalsuper.fem.model import FEModel, Material
from modalsuper.geometry.body import Body, MeshError
from modalsuper.geometry.io import MeshFileError
from modalsuper.geometry.structured import box_mesh
from modalsuper.linalg import NotPositiveDefiniteError
from modalsuper.modal.basis import ModalBasis, ModalError

MAT = Material(1e6, 0.3, 1000.0)


@pytest.fixture(scope="module")
def bar():
    """A P2 box bar 1 x 0.2 x 0.2 m of three hexahedra, its model and a basis of 6 modes."""
    body = box_mesh(1.0, 0.2, 0.2, n=(3, 1, 1), order=2)
    body = Body(body.points, body.cells, landmarks={"tip": (1.0, 0.1, 0.1)},
                node_sets={"end": np.flatnonzero(body.points[:, 0] == 0.0)})
    model = FEModel.from_body(body, MAT)
    return SimpleNamespace(body=body, model=model, basis=ModalBasis.compute(model, n_modes=6))


@pytest.fixture(scope="module")
def other():
    """Another model (four hexahedra): a basis of `bar` does not fit it."""
    return FEModel.from_body(box_mesh(1.0, 0.2, 0.2, n=(4, 1, 1), order=2), MAT)


def _raises(exc, match, f, *args, **kwargs):
    with pytest.raises(exc, match=match):
        f(*args, **kwargs)


# --- geometry: the gmsh bridge -------------------------------------------------------------------

def _discrete_model(gmsh, blocks):
    """A gmsh model of discrete volumes, one per (element type, connectivity) block."""
    b = box_mesh(1.0, 1.0, 1.0, n=1, order=2)
    tag = gmsh.model.addDiscreteEntity(3)
    n = b.n_points
    gmsh.model.mesh.addNodes(3, tag, list(range(1, n + 1)), b.points.ravel().tolist())
    for k, (etype, conn) in enumerate(blocks):
        vol = tag if k == 0 else gmsh.model.addDiscreteEntity(3)
        gmsh.model.mesh.addElementsByType(vol, etype, [], (np.asarray(conn) + 1).ravel().tolist())
    return b


def test_gmsh_models_that_are_not_tetrahedra():
    pytest.importorskip("gmsh")
    from modalsuper.geometry import _gmsh

    b = box_mesh(1.0, 1.0, 1.0, n=1, order=2)
    with _gmsh.session("hexahedra") as gmsh:
        _discrete_model(gmsh, [(5, [list(range(8))])])  # type 5: an 8-node hexahedron
        _raises(MeshError, r"volume 1 holds gmsh element type 5; only tetrahedra \(type 4\) and "
                           r"10-node tetrahedra \(type 11\) are supported",
                _gmsh.model_to_body, gmsh)
    with _gmsh.session("mixed") as gmsh:
        _discrete_model(gmsh, [(4, b.cells[:1, :4]), (11, b.cells[1:2])])
        _raises(MeshError, r"the gmsh model mixes 4- and 10-node tetrahedra",
                _gmsh.model_to_body, gmsh)
    with _gmsh.session("fine") as gmsh:  # the same model of one order is read
        _discrete_model(gmsh, [(4, b.cells[:, :4])])
        assert _gmsh.model_to_body(gmsh).n_cells == b.n_cells


def test_a_wrong_gmsh_to_vtk_permutation_is_caught():
    from modalsuper.geometry import _gmsh

    b = box_mesh(1.0, 1.0, 1.0, n=1, order=2)
    _gmsh._check_edge_nodes(b.points, b.cells)  # the right order passes
    swapped = b.cells[:, [0, 1, 2, 3, 4, 5, 6, 7, 9, 8]]  # gmsh's own order of edges 5 and 6
    _raises(MeshError, r"10-node edge nodes are off their VTK edges \(median offset / edge length "
                       r"per slot \[0\.0, 0\.0, 0\.0, 0\.0, 0\.\d+, 0\.\d+\]\): the gmsh -> VTK "
                       r"node permutation is wrong", _gmsh._check_edge_nodes, b.points, swapped)


# --- geometry: mesh files ------------------------------------------------------------------------

def test_mesh_files_meshio_cannot_read_or_that_are_not_3d(tmp_path):
    import meshio
    from modalsuper.geometry.io import load_mesh

    vtu = tmp_path / "odd.vtu"  # meshio asserts on an unknown compressor and says nothing
    vtu.write_text('<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" '
                   'compressor="vtkNoSuchCompressor"><UnstructuredGrid><Piece NumberOfPoints="0" '
                   'NumberOfCells="0"></Piece></UnstructuredGrid></VTKFile>\n')
    _raises(MeshFileError, r"cannot read mesh file '.*odd\.vtu': meshio's vtu reader failed "
                       r"\(damaged or not this format\)", load_mesh, vtu)
    flat = tmp_path / "flat.inp"  # two coordinates per node
    flat.write_text("*NODE\n1, 0, 0\n2, 1, 0\n3, 0, 1\n4, 1, 1\n"
                    "*ELEMENT, TYPE=C3D4\n1, 1, 2, 3, 4\n")
    _raises(MeshError, r"'.*flat\.inp' is a 2-D mesh; a body needs 3-D points", load_mesh, flat)
    empty = tmp_path / "empty.xdmf"
    meshio.Mesh(np.zeros((0, 3)), [("tetra", np.zeros((0, 4), dtype=int))]).write(empty)
    _raises(MeshError, r"'.*empty\.xdmf' holds no points", load_mesh, empty)


def test_interpolation_matrix_from_needs_integer_cells():
    from modalsuper.geometry.locate import interpolation_matrix_from

    body = box_mesh(1.0, 1.0, 1.0, n=1, order=2)
    assert interpolation_matrix_from(body, [0], [[0.25, 0.25, 0.25]]).nnz == 30
    _raises(InputError, r"cells must be a 1-D integer array, got array\(\[0\.5\]\)",
            interpolation_matrix_from, body, [0.5], [[0.25, 0.25, 0.25]])


# --- geometry: the built-in shapes ---------------------------------------------------------------

def _ball(x, r):
    from modalsuper.geometry.shapes._cad import Ellipsoid
    return Ellipsoid(np.array([x, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), (r, r, r))


@pytest.mark.parametrize("parts, kwargs, match", [
    ([_ball(0.0, 0.0), _ball(0.0, 1.0)], {},
     r"OpenCASCADE could not build the animal: Sphere radius should be positive"),
    ([_ball(0.0, 1.0), _ball(5.0, 1.0)], {},
     r"the animal's parts fused into 2 volumes instead of one: some part does not overlap the "
     r"rest \(check the shape parameters\)"),
    ([_ball(0.0, 1.0), _ball(0.3, 0.8)], dict(insert=[[0.5, -0.2, -0.2], [1.5, 0.2, 0.2]]),
     r"the insert box did not fragment cleanly into the animal"),
    ([_ball(0.0, 1.0), _ball(0.3, 0.8)], dict(h=-1.0),
     r"gmsh failed to mesh the animal at h=-1\.0: "),
])
def test_animal_parts_that_cannot_be_meshed(parts, kwargs, match):
    pytest.importorskip("gmsh")
    from modalsuper.geometry.shapes._animal import mesh_parts

    kwargs = {"h": 0.8, "order": 1, **kwargs}
    _raises(MeshError, match, mesh_parts, parts, **kwargs)


def test_two_overlapping_balls_do_mesh():
    """The cases above each break this one."""
    pytest.importorskip("gmsh")
    from modalsuper.geometry.shapes._animal import mesh_parts

    assert mesh_parts([_ball(0.0, 1.0), _ball(0.3, 0.8)], h=0.8, order=1).n_cells > 0


def test_animal_landmarks_outside_the_mesh_warn():
    from modalsuper.geometry.shapes._animal import finish

    body = box_mesh(1.0, 1.0, 1.0, n=1, order=1)
    with pytest.warns(ModalsuperWarning, match=r"horse landmark\(s\) outside the mesh \(.*nose.*"
                                               r"\); use a smaller h"):
        out = finish(body, {"nose": [3.0, 0.5, 0.5], "back": [0.5, 0.5, 0.5]}, scale=1.0,
                     name="horse")
    assert set(out.landmarks) >= {"nose", "back"}


def test_camel_humps_beyond_the_torso():
    from modalsuper.geometry.shapes import camel

    _raises(InputError, r"the humps \(hump_spacing=1\.0, hump_length=0\.44\) reach beyond the "
                        r"torso \(torso_length=1\.5\)", camel, hump_spacing=1.0, cache=False)


# --- FE model ------------------------------------------------------------------------------------

def test_assembly_checks():
    from modalsuper.fem import _assembly

    _raises(InputError, r"degree must be >= 0, got -1", _assembly.tet_rule, -1)
    b = box_mesh(1.0, 1.0, 1.0, n=1, order=2)
    cells = b.cells.copy()
    points = np.vstack([b.points, b.points[cells[0, 4]]])  # cell 0's first edge node, doubled
    cells[0, 4] = b.n_points
    _raises(InputError, r"edge nodes are not shared consistently between the cells of an edge",
            _assembly.skfem_mesh, Body(points, cells))
    orphan = Body(np.vstack([b.points, [[5.0, 5.0, 5.0]]]), b.cells)
    ones = np.ones(b.n_cells)
    _raises(InputError, r"every node must be a vertex or an edge node of some cell",
            _assembly.assemble_skfem, orphan, ones, ones, ones, np.zeros(b.n_cells, bool))


def test_rigid_insert_and_lumped_mass_checks(bar):
    from modalsuper.fem.constraints import RigidInsert
    from modalsuper.fem.mass import lumped_mass

    _raises(InputError, r"the reference point is not resolved; use RigidInsert\.resolved",
            RigidInsert("insert").transformation, bar.body)
    body = Body(bar.body.points, bar.body.cells, regions={"insert": [0]})
    ins = RigidInsert("insert", reference=(0.1, 0.1, 0.1))
    n = 3 * body.n_points
    _raises(InputError, rf"u must have shape \({n},\) or \({n}, k\), got \(5,\)",
            ins.restrict, body, np.zeros(5))
    p1 = box_mesh(1.0, 1.0, 1.0, n=1, order=1)
    massless = SimpleNamespace(body=p1, M=sp.csr_matrix((3 * p1.n_points, 3 * p1.n_points)))
    _raises(InputError, rf"lumped mass has {3 * p1.n_points} non-positive entries",
            lumped_mass, massless)


def test_fe_model_arguments(bar):
    _raises(InputTypeError, r"body must be a Body, got str", FEModel.from_body, "bar.vtu", MAT)
    _raises(InputTypeError, r"material must be a Material or a non-empty mapping region name -> "
                            r"Material, got dict", FEModel.from_body, bar.body, {})


# --- linear algebra ------------------------------------------------------------------------------

def test_factorize_spd_refuses_nan():
    from modalsuper.linalg import factorize_spd

    _raises(InputError, r"A has NaN or infinite entries: 1 of 3 stored \(first A\[1, 1\] = nan\)",
            factorize_spd,
            sp.diags([1.0, np.nan, 1.0]).tocsr())


def test_cvxopt_reports_an_indefinite_matrix():
    pytest.importorskip("cvxopt", reason="cvxopt is an optional backend")
    from modalsuper.linalg import factorize_spd

    _raises(NotPositiveDefiniteError, r"A is not positive definite \(cvxopt: ", factorize_spd,
            sp.diags([1.0, -1.0, 1.0]).tocsr(), backend="cvxopt")


def test_pardiso_refuses_more_than_32_bit_indices(monkeypatch):
    """2**31 stored entries need more than 24 GB: the check is reached with a stand-in matrix
    that reports that many entries (the rest of the factorisation never runs)."""
    from modalsuper import linalg

    if "pardiso" not in linalg.available_backends():
        pytest.skip("PARDISO is not installed")

    class Huge:
        nnz = 2 ** 31

        def sort_indices(self):
            pass

    monkeypatch.setattr(linalg.sp, "triu", lambda A, format=None: Huge())
    _raises(InputError, r"the matrix has 2147483648 stored entries, more than PARDISO's 32-bit "
                        r"indices allow", linalg._Pardiso, sp.eye(3, format="csr"))


# --- modal basis ---------------------------------------------------------------------------------

def test_mode_numbers_and_bands(bar):
    from modalsuper.modal.basis import mode_positions

    basis = bar.basis
    _raises(InputTypeError, r"modes must be a 1-D sequence of mode numbers \(ints, from 1\), "
                            r"got \[1\.5\]", mode_positions, basis, [1.5])
    _raises(InputError, r"modes has repeated mode numbers: \[1, 1\]", mode_positions, basis, [1, 1])
    _raises(InputError, r"band needs f_lo <= f_hi, got f_lo=10\.0, f_hi=1\.0", basis.band,
            10.0, 1.0)


def test_compute_refuses_f_max_below_the_first_mode_and_a_bad_shift(bar):
    from modalsuper import tolerances as tol

    f1 = bar.basis.freq[0]  # the sparse path (189 DOFs)
    _raises(InputError, rf"f_max=1e-06 Hz holds no elastic mode: the lowest is {f1:.6g} Hz",
            ModalBasis.compute, bar.model, f_max=1e-6)
    small = FEModel.from_body(box_mesh(1.0, 0.2, 0.2, n=(3, 1, 1)), MAT)  # the dense path
    assert small.n_dofs <= tol.DENSE_MAX_DOFS < bar.model.n_dofs
    f1 = ModalBasis.compute(small, n_modes=1).freq[0]
    _raises(InputError, rf"f_max=1e-06 Hz holds no elastic mode: the lowest is {f1:.6g} Hz",
            ModalBasis.compute, small, f_max=1e-6)
    # checked on both paths (it was ignored on the dense one) and before any work; NaN too
    for model in (bar.model, small):
        for bad in (-1.0, float("nan")):
            _raises(InputError, rf"shift_hz must be positive, got {bad!r}", ModalBasis.compute,
                    model, n_modes=3, shift_hz=bad)


def test_a_stiffness_that_does_not_hold_the_rigid_motions(bar):
    import dataclasses

    K = bar.model.K + 1e-3 * abs(bar.model.K).max() * sp.eye(bar.model.n_dofs, format="csr")
    _raises(ModalError, r"the geometric rigid motions are not in the null space of K "
                        r"\(\|K r\| / \(\|K\| \|r\|\) = .*\); the stiffness matrix or the "
                        r"constraint is inconsistent", ModalBasis.compute,
            dataclasses.replace(bar.model, K=K), n_modes=3)


def test_the_dense_path_counts_the_near_zero_eigenvalues():
    """K with one rigid motion lifted just above the eigenvalue threshold, but well inside the
    null-space residual tolerance: the dense path (a P1 bar of 48 DOFs) finds 5 near-zero
    eigenvalues, not 6."""
    import dataclasses

    from modalsuper import tolerances as tol

    model = FEModel.from_body(box_mesh(1.0, 0.2, 0.2, n=(3, 1, 1)), MAT)
    assert model.n_dofs <= tol.DENSE_MAX_DOFS
    ModalBasis.compute(model, n_modes=3)  # the model as assembled: fine
    K, M = model.K, model.M
    r = model.rigid_modes()[:, 0]
    r = r / np.sqrt(r @ (M @ r))
    lam_scale = float((K.diagonal() / M.diagonal()).max())
    Mr = M @ r
    lifted = K + sp.csr_matrix(1e2 * tol.ZERO_EIG_RTOL * lam_scale * np.outer(Mr, Mr))
    _raises(ModalError, r"only 5 near-zero eigenvalues for a 6-dimensional null space",
            ModalBasis.compute, dataclasses.replace(model, K=lifted), n_modes=3)


# --- loads ---------------------------------------------------------------------------------------

def test_pulse_and_tabulated_histories():
    from modalsuper.loads.histories import HalfSine, Tabulated

    _raises(InputError, r"max_error must be >= 1e-13 \(float64 limit\), got 1e-14",
            HalfSine(0.0, 1e-3, impulse=1.0).piecewise_linear, max_error=1e-14)
    _raises(InputError, r"HalfSine: duration=1e-12 s is too short relative to start=1000000\.0 s "
                        r"for float64 breakpoints; shift the time origin",
            HalfSine(1e6, 1e-12, impulse=1.0).piecewise_linear)
    _raises(InputError, r"Tabulated impulse given but the table integrates to 0", Tabulated,
            [0.0, 1.0, 2.0], [1.0, 0.0, -1.0], impulse=1.0)
    _raises(InputError, r"Tabulated peak given but the table is all zeros", Tabulated,
            [0.0, 1.0], [0.0, 0.0], peak=1.0)
    _raises(InputError, r"Tabulated needs at most one of impulse or peak: impulse=1\.0 N s gives "
                        r"peak 1\.0 N, not 5\.0", Tabulated, [0.0, 1.0, 2.0], [0.0, 1.0, 0.0],
            impulse=1.0, peak=5.0)


def test_spatial_loads(bar):
    from modalsuper.loads.histories import HalfSine
    from modalsuper.loads.load import Load
    from modalsuper.loads.spatial import NodeSetForce, PatchTraction
    from modalsuper.loads.wall import WallImpact

    _raises(InputTypeError, r"spatial must be a PointForce, NodeSetForce or PatchTraction, "
                            r"got str", Load.build, bar.body, "tip", (1, 0, 0),
            HalfSine(0.0, 1e-3, impulse=1.0))
    _raises(InputError, r"NodeSetForce: the node set \[\] is empty",
            NodeSetForce([]).force_vector, bar.body, (1.0, 0.0, 0.0))
    _raises(InputError, r"PatchTraction: no boundary face has all its nodes in the node set "
                        r"\[0\] \(1 nodes\)", PatchTraction([0]).faces, bar.body)
    _raises(InputTypeError, r"WallImpact patch must be a node-set name, got 3", WallImpact,
            speed=1.0, patch=3)


# --- contact (modalsuper/contact: tests only) ---------------------------------------------------

def test_contact_arguments(bar, other):
    from modalsuper.contact.solver import ContactError, solve_contact
    from modalsuper.contact.wall import RigidWall

    wall = RigidWall(0.1)
    _raises(InputError, rf"basis has {bar.model.n_dofs} DOFs, the model {other.n_dofs}",
            solve_contact, bar.basis, wall, other, cache=False)
    _raises(InputError, r"t_end must be a finite time > 0 in s, got -1\.0", solve_contact,
            bar.basis, wall, bar.model, t_end=-1.0, cache=False)
    _raises(InputError, rf"RigidWall candidates has node 1000000, the body has "
                        rf"{bar.body.n_points} nodes", solve_contact, bar.basis,
            RigidWall(0.1, candidates=np.array([10 ** 6])), bar.model, cache=False)
    _raises(ContactError, r"the contact did not end within max_steps=2 steps of .* s",
            solve_contact, bar.basis, wall, bar.model, max_steps=2, cache=False)
    for bad in (0, 2.5, True, float("inf"), 2**63):
        _raises(InputError, r"max_steps must be an integer from 1 to 2\*\*62, got ",
                solve_contact, bar.basis, wall, bar.model, max_steps=bad, cache=False)


def test_contact_candidates_that_stay_too_few(bar, monkeypatch):
    """One candidate node on a face of nine: the others penetrate; with no widening allowed
    (`MAX_WIDEN` = 0; by default the solver widens up to 6 times, which suffices here)."""
    from modalsuper.contact import solver
    from modalsuper.contact.wall import RigidWall

    face = np.flatnonzero(bar.body.points[:, 0] == 0.0)
    wall = RigidWall(0.1, candidates=face[:1])
    assert solver.solve_contact(bar.basis, wall, bar.model, cache=False).nodes.size > 1  # widened
    monkeypatch.setattr(solver, "MAX_WIDEN", 0)
    _raises(solver.ContactError, r"boundary nodes outside the candidates still penetrate the "
                                 r"wall after 0 widenings \(e\.g\. nodes \[", solver.solve_contact,
            bar.basis, wall, bar.model, cache=False)


def test_contact_on_nodes_of_a_rigid_insert():
    """The insert's nodes on the wall all move as one (x only): D is singular."""
    from modalsuper.contact.solver import ContactError, solve_contact
    from modalsuper.contact.wall import RigidWall
    from modalsuper.fem.constraints import RigidInsert

    b = box_mesh(1.0, 0.2, 0.2, n=(3, 1, 1), order=2)
    centre = b.points[b.cells[:, :4]].mean(axis=1)
    body = Body(b.points, b.cells, regions={"insert": np.flatnonzero(centre[:, 0] < 1 / 3)})
    model = FEModel.from_body(body, MAT, constraint=RigidInsert("insert", free=("x",)))
    basis = ModalBasis.compute(model, n_modes=6)
    _raises(ContactError, r"the contact matrix D is not positive definite \(.*\); the candidates "
                          r"may include nodes the modes cannot move", solve_contact, basis,
            RigidWall(0.1), model, cache=False)


# --- floating frame (modalsuper/floating: tests only) -------------------------------------------

@pytest.fixture(scope="module")
def flight(bar):
    """The decoupled floating motion of `bar`: drifting along x at 0.1 m/s, spinning about y."""
    from modalsuper.floating.response import floating_response

    n = bar.basis.n_rigid + bar.basis.n_modes
    qd = np.zeros(n)
    qd[0], qd[4] = 0.1, 1.0
    return floating_response(bar.basis, bar.model, q_init=np.zeros(n), qd_init=qd)


def test_floating_models_that_do_not_fit(bar, other, flight):
    import dataclasses

    from modalsuper.floating.coupled import coupled_from_floating, inertia_invariants
    from modalsuper.floating.response import floating_response

    n = bar.basis.n_rigid + bar.basis.n_modes
    state = dict(q_init=np.zeros(n), qd_init=np.ones(n))
    _raises(InputTypeError, r"model must be an FEModel \(with M\), got str", floating_response,
            bar.basis, "bar.vtu", **state)
    _raises(InputError, rf"basis has {bar.model.n_dofs} DOFs, model {other.n_dofs}",
            floating_response, bar.basis, other, **state)
    M = bar.model.M.tolil()
    M[0, 1] = M[1, 0] = 1.0  # x of node 0 coupled to y of node 0
    _raises(InputError, r"model\.M must act on the three components alike \(M = M_s \(x\) I_3, as "
                        r"the consistent and lumped mass matrices do\): block \(0, 1\) differs "
                        r"by 1 of ", floating_response, bar.basis,
            dataclasses.replace(bar.model, M=M.tocsr()), **state)
    _raises(InputTypeError, r"model must be an FEModel \(with M\), got str", inertia_invariants,
            bar.basis, "bar.vtu")
    _raises(InputError, rf"basis has {bar.model.n_dofs} DOFs, model {other.n_dofs}",
            inertia_invariants, bar.basis, other)
    _raises(InputTypeError, r"fr must be a decoupled FloatingResponse, got str",
            coupled_from_floating, "flight")
    coupled = coupled_from_floating(flight)
    _raises(InputTypeError, r"fr must be a decoupled FloatingResponse, got CoupledResponse",
            coupled_from_floating, coupled)
    _raises(InputError, r"t must be >= t_start: got t - t_start = -1\.0 s",
            coupled.rotation.states, [-1.0])


def test_the_coupled_integration_that_fails(flight, monkeypatch):
    """DOP853 giving up (its step below the spacing of floats) is reached with a stand-in for
    `scipy.integrate.solve_ivp` that reports that failure: no small input makes the integration
    of a smooth, energy-conserving flight fail quickly."""
    import scipy.integrate

    from modalsuper.floating.coupled import coupled_from_floating

    coupled = coupled_from_floating(flight)
    message = "Required step size is less than spacing between numbers."
    monkeypatch.setattr(scipy.integrate, "solve_ivp", lambda *a, **k: SimpleNamespace(
        success=False, t=np.array([0.0, 0.25]), message=message))
    _raises(InputError, r"the coupled floating-frame integration failed at "
                        r"t - t_start = .*0\.25.* s: "
                        + message, coupled.rotation.states, [10.0])


def test_sensors_of_two_quantities_on_a_floating_body(bar):
    from modalsuper.floating.response import observation_points
    from modalsuper.sensors import Sensor, SensorSet

    sensors = SensorSet.from_body(bar.body, [Sensor("a", point=(0.5, 0.1, 0.1)),
                                             Sensor("b", point=(0.5, 0.1, 0.1),
                                                    quantity="displacement")])
    _raises(InputError, r"the SensorSet mixes quantities \['displacement', 'velocity'\]: give "
                        r"quantity=", observation_points, sensors, bar.body)


def test_elliptic_functions_at_their_limits():
    from modalsuper.floating.elliptic import complete_pi, jacobi_inverse

    _raises(InputError, r"at m = 1, cn = sech\(u\) must be > 0, got -1\.0", jacobi_inverse,
            1.0, -1.0, 1.0)
    _raises(InputError, r"the characteristic n must be < 1, got 1\.0", complete_pi, 1.0, 0.5)
    _raises(InputError, r"Pi\(n \| m\) is infinite at m = 1 \(m1 = 0\)", complete_pi, 0.5, 1.0)


def test_a_wall_return_search_that_needs_too_many_steps(flight, monkeypatch):
    """The spinning bar next to the wall needs more than a handful of gap evaluations over 100 s;
    `RETURN_MAX_STEPS` (200 000 by default) is lowered to 1 to reach the check."""
    from modalsuper.contact.wall import RigidWall
    from modalsuper.floating import recontact

    monkeypatch.setattr(recontact, "RETURN_MAX_STEPS", 1)
    _raises(InputError, r"wall_return needed more than 1 gap evaluations up to t = .* s of "
                        r"t_end = 100 s \(smallest gap .* m, speed bound .* m/s\): shorten t_end",
            recontact.wall_return, flight, RigidWall(0.1), t_end=100.0)


# --- response ------------------------------------------------------------------------------------

def test_direct_integrator_options(bar):
    from modalsuper.response import direct

    _raises(InputTypeError, r"method must be a string, one of .*, got 3",
            direct.method_parameters, 3)
    _raises(InputTypeError, r"rho_inf must be a real number in \[0\.5, 1\], got 'a'",
            direct.method_parameters, "hht", "a")
    _raises(InputError, r"mass must be 'lumped' or 'consistent', got 'diagonal'",
            direct.estimate_omega_max, bar.model, mass="diagonal")
    _raises(InputError, r"mass must be 'lumped' or 'consistent', got 'diagonal'",
            direct.semi_discrete_basis, bar.model, mass="diagonal")
    _raises(InputTypeError, r"safety must be a real number in \(0, 1\], got 'high'",
            direct.integrate, bar.model, None, 1e-4, 10, safety="high")


def test_penalty_wall_mass_split_needs_a_positive_diagonal():
    """The lumped mass is checked positive before (`lumped_mass`), so the public penalty wall
    cannot reach this; the helper is given a reduced mass with a negative entry."""
    from modalsuper.response.penalty_wall import _split_mass

    _raises(InputError, r"the reduced lumped mass has non-positive diagonal entries",
            _split_mass, sp.diags([1.0, -1.0, 1.0]).tocsr())


def _fake_basis(**changes):
    d = dict(omega=np.array([1.0, 2.0]), phi=np.eye(3)[:, :2], phi0=np.eye(3)[:, 2:])
    d.update(changes)
    return SimpleNamespace(**d)


@pytest.mark.parametrize("basis, exc, match", [
    ("modes.h5", InputTypeError, r"basis must be a ModalBasis \(with omega, phi, phi0\), got str"),
    (_fake_basis(omega=np.array([-1.0, 2.0])), InputError,
     r"basis\.omega must be finite, >= 0 rad/s, 1-D, got shape \(2,\), min -1\.0"),
    (_fake_basis(phi0=np.zeros((4, 1))), InputError,
     r"basis shapes disagree: omega \(2,\), phi \(3, 2\), phi0 \(4, 1\)"),
])
def test_modal_response_refuses_what_is_not_a_basis(basis, exc, match):
    from modalsuper.response.modal import modal_response

    _raises(exc, match, modal_response, basis, None, [0.0], q_init=np.zeros(3),
            qd_init=np.zeros(3))


def test_modal_response_loads_and_initial_conditions(bar, other):
    from modalsuper.loads.histories import HalfSine
    from modalsuper.loads.load import Load
    from modalsuper.loads.spatial import PointForce
    from modalsuper.response.modal import modal_response

    basis, n = bar.basis, bar.basis.n_rigid + bar.basis.n_modes
    _raises(InputTypeError, r"load must be a Load, a ForceHistories or None, got str",
            modal_response, basis, "pulse", [0.0], model=bar.model)
    elsewhere = Load.build(other, PointForce((0.5, 0.1, 0.1)), (1, 0, 0),
                           HalfSine(0.0, 1e-3, impulse=1.0))
    _raises(InputError, rf"load\.F has {other.n_dofs} entries, the basis {bar.model.n_dofs} DOFs",
            modal_response, basis, elsewhere, [0.0], model=bar.model)

    _raises(InputTypeError, r"give v0 \(nodal\) or its modal form, not both", modal_response,
            basis, None, [0.0], model=bar.model, v0=np.zeros(bar.model.n_dofs), qd_init=np.zeros(n))
    _raises(InputError, rf"modal initial condition must be finite, shape \({n},\), got \(2,\)",
            modal_response, basis, None, [0.0], q_init=np.zeros(2), qd_init=np.zeros(n))


def test_modal_response_views(bar):
    from modalsuper.response.modal import modal_response, modal_rows, observe
    from modalsuper.sensors import Sensor, SensorSet

    basis, n = bar.basis, bar.basis.n_rigid + bar.basis.n_modes
    r = modal_response(basis, None, [0.0, 0.1], q_init=np.zeros(n), qd_init=np.ones(n))
    mixed = SensorSet.from_body(bar.body, [Sensor("a", point=(0.5, 0.1, 0.1)),
                                           Sensor("b", point=(0.5, 0.1, 0.1),
                                                  quantity="displacement")])
    _raises(InputError, r"sensor_set must be a SensorSet of one quantity, got "
                        r"\['displacement', 'velocity'\]", r.signals, mixed)
    _raises(InputError, r"quantity must be one of \['displacement', 'velocity', 'acceleration'\], "
                        r"got 'strain'", r.project, np.zeros((1, bar.model.n_dofs)), "strain")
    sel = np.arange(basis.n_modes)
    C = sp.csr_matrix(([np.nan], ([0], [0])), shape=(1, bar.model.n_dofs))
    _raises(InputError, r"^C must be finite: 1 NaN or infinite entries$", modal_rows, basis, sel, C)
    _raises(InputError, rf"C must be finite, shape \(n_obs, {bar.model.n_dofs}\), got \(1, 3\)",
            modal_rows, basis, sel, np.zeros((1, 3)))
    C = np.zeros((1, bar.model.n_dofs))
    state = dict(q_init=np.zeros(n), qd_init=np.ones(n))
    for kwargs, match in [
        (dict(t0=np.nan), r"t0 must be finite, got nan"),
        (dict(n_t=0), r"n_t must be a positive integer, got 0"),
        (dict(anchor_every=0), r"anchor_every must be an integer in 1\.\.\d+, got 0"),
        (dict(projection="cuda"), r'projection must be "blas" or "numba", got \'cuda\''),
    ]:
        args = {"t0": 0.0, "dt": 0.1, "n_t": 4, **kwargs}
        t0, dt, n_t = args.pop("t0"), args.pop("dt"), args.pop("n_t")
        _raises(InputError, match, observe, basis, None, C, t0, dt, n_t, **state, **args)


# --- sensors -------------------------------------------------------------------------------------

def test_sensor_sets_and_signals(bar):
    from modalsuper.sensors import Sensor, SensorSet, Signals

    _raises(InputTypeError, r"body must be a modalsuper\.geometry\.Body, got str",
            SensorSet.from_body, "bar.vtu", [Sensor("a", point=(0.5, 0.1, 0.1))])
    _raises(InputError, r"t must be finite \(seconds\), got t\[1\] = nan", Signals,
            np.array([0.0, np.nan]),
            np.zeros((1, 3, 2)), ("a",), np.zeros((1, 3)), "velocity")
    _raises(InputTypeError, r"sensor_set must be a SensorSet, got list", Signals.from_rows,
            [0.0, 1.0], np.zeros((3, 2)), [Sensor("a", point=(0.5, 0.1, 0.1))])


# --- spectra -------------------------------------------------------------------------------------

def _signals(t, names=("a",), quantity="velocity"):
    from modalsuper.sensors import Signals

    t = np.asarray(t, dtype=float)
    k = len(names)
    return Signals(t, np.zeros((k, 3, t.size)), tuple(names), np.zeros((k, 3)), quantity)


def _line(**changes):
    from modalsuper.spectra.lines import LineSpectrum

    d = dict(freq=[10.0], amplitude=np.ones((3, 1)), mode_numbers=[1], quantity="velocity",
             sensors=("a",))
    d.update(changes)
    return LineSpectrum(**d)


def test_identify_needs_a_matching_line_spectrum_and_uniform_sampling():
    from modalsuper.spectra.identification import identify

    basis = SimpleNamespace(mode_numbers=np.array([1, 2]))
    t = np.arange(64) / 100.0
    identify(_signals(t), basis, _line())  # the matching line: fine
    _raises(InputError, r"line is for sensors \['b'\], signals for \['a'\]", identify,
            _signals(t), basis, _line(sensors=("b",)))
    _raises(InputError, r"line has 6 rows, signals need 3 x 1", identify, _signals(t), basis,
            _line(amplitude=np.ones((6, 1)), sensors=None))
    _raises(InputError, r"line is for displacement, signals record velocity", identify,
            _signals(t), basis, _line(quantity="displacement"))
    _raises(InputError, r"line has modes that are not in the basis: \[7\]", identify, _signals(t),
            basis, _line(mode_numbers=[7]))
    _raises(InputError, r"signals must be uniformly sampled \(>= 4 samples, ascending\), got 5 "
                        r"samples, steps 0\.01 to 0\.04 s",
            identify, _signals(t[[0, 1, 2, 5, 9]]), basis, _line())


def test_identify_warns_of_rotating_lines_above_nyquist():
    from modalsuper.errors import ModalsuperWarning
    from modalsuper.spectra.identification import identify
    from modalsuper.spectra.lines import AliasWarning
    from modalsuper.spectra.rotating import RotatingLineSpectrum

    assert issubclass(AliasWarning, ModalsuperWarning)
    line = RotatingLineSpectrum(freq=[10.0, 80.0], amplitude=np.ones((3, 2)),
                                kind=("mode", "rotation"), mode=[1, 0], orders=[[0, 0], [1, 0]],
                                quantity="velocity", sensors=("a",), f_body=80.0, f_prec=0.0,
                                mode_freq=[10.0], mode_numbers=[1], regime="axisymmetric")
    with pytest.warns(AliasWarning, match=r"1 predicted lines above the Nyquist frequency 50 Hz "
                                          r"carry energy and fold into the spectrum: .*80 Hz -> "
                                          r"20 Hz.*; sample faster or low-pass filter before "
                                          r"sampling"):
        identify(_signals(np.arange(64) / 100.0), SimpleNamespace(mode_numbers=np.array([1])),
                 line)
    _raises(InputError, r"quantity must be one of \['displacement', 'velocity', 'acceleration'\], "
                        r"got 'strain'", RotatingLineSpectrum, freq=[10.0],
            amplitude=np.ones((3, 1)), kind=("mode",), mode=[1], orders=[[0, 0]],
            quantity="strain", sensors=("a",), f_body=1.0, f_prec=0.0, mode_freq=[10.0],
            mode_numbers=[1], regime="axisymmetric")


def test_line_spectra_and_aliasing():
    from modalsuper.spectra.lines import alias_frequency, check_aliasing

    _raises(InputError, r"fs must be a positive sampling frequency in Hz, got 0\.0",
            alias_frequency, [30.0], 0.0)
    _raises(InputError, r"fs must be a positive sampling frequency in Hz, got -1\.0",
            check_aliasing, _line(), -1.0)
    _raises(InputError, r"LineSpectrum: freq \(n_modes,\), amplitude \(n_obs, n_modes\) and "
                        r"mode_numbers \(n_modes,\) disagree: \(1,\), \(3, 2\), \(1,\)",
            _line, amplitude=np.ones((3, 2)))
    _raises(InputError, r"LineSpectrum: amplitude must be finite and >= 0, freq finite, got "
                        r"amplitude min -1\.0, 0 non-finite freq",
            _line, amplitude=-np.ones((3, 1)))
    _raises(InputError, r"quantity must be one of \['displacement', 'velocity', 'acceleration'\], "
                        r"got 'strain'", _line, quantity="strain")
    _raises(InputError, r"per_sensor needs 3 rows per sensor, amplitude has 2",
            _line(amplitude=np.ones((2, 1)), sensors=None).per_sensor)


def test_line_spectrum_of_a_response(bar):
    from modalsuper.response.modal import modal_response
    from modalsuper.spectra.lines import line_spectrum

    basis, n = bar.basis, bar.basis.n_rigid + bar.basis.n_modes
    rows = np.zeros((3, bar.model.n_dofs))
    state = dict(q_init=np.zeros(n), qd_init=np.ones(n))
    r = modal_response(basis, None, [0.0, 0.1], **state)
    _raises(InputError, r"quantity must be one of \['displacement', 'velocity', 'acceleration'\], "
                        r"got 'strain'", line_spectrum, basis, r, rows, quantity="strain")
    no_qd = modal_response(basis, None, [0.0, 0.1], derivatives=(0,), **state)
    _raises(InputError, r"the response needs q and qd \(derivatives including 0 and 1\)",
            line_spectrum, basis, no_qd, rows)
    _raises(InputError, r"the response has no sample at or after t_after=5\.0 s", line_spectrum,
            basis, r, rows, 5.0)
    _raises(InputTypeError, r"response_or_coords must be a ModalResponse or a pair \(q, qd\)",
            line_spectrum, basis, object(), rows)


def test_peaks_and_their_matching():
    from modalsuper.spectra.peaks import find_peaks_spectrum, match_peaks, precision_recall

    f = np.arange(8.0)
    _raises(InputError, r"freq and amp must be 1-D of one length >= 3, got \(8,\) and \(7,\)",
            find_peaks_spectrum, f, np.ones(7))
    _raises(InputError, r"amp must be finite and >= 0, got min -1\.0", find_peaks_spectrum, f,
            -np.ones(8))
    _raises(InputError, r"freq must be ascending, got freq\[0\] = 7\.0, freq\[1\] = 6\.0",
            find_peaks_spectrum, f[::-1], np.ones(8))
    _raises(InputError, r"peaks_hz and modal_freq_hz must be 1-D and mode_numbers match "
                        r"modal_freq_hz, got \(1,\), \(2,\), \(1,\)", match_peaks, [1.0],
            [1.0, 2.0], [1], 0.1)
    _raises(InputTypeError, r"mode_numbers must be integers \(from 1\), got dtype float64",
            match_peaks, [1.0], [1.0], [1.0], 0.1)
    _raises(InputError, r"peaks_hz and modal_freq_hz must be finite, got 1 and 0 NaN or "
                        r"infinite values", match_peaks, [np.nan],
            [1.0], [1], 0.1)
    _raises(InputError, r"resolution_hz must be > 0 Hz, got 0\.0", precision_recall, [1.0],
            [1.0], 0.0)
    _raises(InputError, r"detected_hz and predicted_hz must be 1-D, got shapes \(1, 2\) and "
                        r"\(1,\)", precision_recall,
            [[1.0, 2.0]], [1.0], 0.1)


def test_windows_and_amplitude_spectra():
    from modalsuper.spectra.signal import amplitude_spectrum, window_info

    x = np.sin(np.arange(16.0))
    _raises(InputError, r"window 'hanning-ish' is not a scipy\.signal window: ",
            amplitude_spectrum, x, 10.0, window="hanning-ish")
    _raises(InputError, r"window must have a positive sum \(coherent gain\), got 0\.0",
            amplitude_spectrum,
            x, 10.0, window=np.zeros(16))
    _raises(InputError, r"n must be an integer >= 4 \(samples\), got 3", window_info, "hann", 3)
    _raises(InputError, r"x must have at least one dimension \(time along axis\)",
            amplitude_spectrum, 1.0, 10.0)
    _raises(InputError, r"x needs at least 4 samples along axis -1, got 3", amplitude_spectrum,
            x[:3], 10.0)
    _raises(InputError, r"^x must be finite: 1 of 16 samples are NaN or infinite$",
            amplitude_spectrum, np.r_[x[:-1], np.nan], 10.0)


def test_elastic_signals_options(bar):
    from modalsuper.sensors import Sensor, SensorSet
    from modalsuper.spectra.signal import elastic_signals

    one = SensorSet.from_body(bar.body, [Sensor("a", point=(0.5, 0.1, 0.1))])
    mixed = SensorSet.from_body(bar.body, [Sensor("a", point=(0.5, 0.1, 0.1)),
                                           Sensor("b", point=(0.5, 0.1, 0.1),
                                                  quantity="displacement")])
    args = (bar.basis, None)
    _raises(InputError, r"sensor_set must be a SensorSet of one quantity, got "
                        r"\['displacement', 'velocity'\]", elastic_signals, *args, mixed, 0.0,
            0.1, 4)
    _raises(InputError, r"quantity 'displacement' differs from the sensors' 'velocity'",
            elastic_signals, *args, one, 0.0, 0.1, 4, quantity="displacement")
    _raises(InputTypeError, r"elastic_signals always removes the rigid part; use observe for "
                            r"rigid=True", elastic_signals, *args, one, 0.0, 0.1, 4, rigid=True)


# --- conservation --------------------------------------------------------------------------------

def test_conservation_checks_their_inputs(bar, other):
    from modalsuper.conservation.balance_check import balance
    from modalsuper.conservation.quantities import modal_momentum
    from modalsuper.conservation.work import applied_work, check_load
    from modalsuper.loads.wall import WallImpact
    from modalsuper.response.modal import modal_response

    load, v0 = WallImpact(speed=1.0, patch="end").build(bar.model)
    r = modal_response(bar.basis, load, [0.0, 1e-3], v0=v0, model=bar.model)
    other_basis = SimpleNamespace(phi0=np.zeros((bar.model.n_dofs, 3)), phi=bar.basis.phi)
    _raises(InputError, rf"basis and response disagree: basis has 3 rigid modes over "
                        rf"{bar.model.n_dofs} DOFs, the response 6 rigid rows", balance,
            bar.model, other_basis, load, r)
    no_qd = modal_response(bar.basis, load, [0.0], v0=v0, model=bar.model, derivatives=(0,))
    _raises(InputError, r"the response needs qd: pass derivatives including 1 to modal_response",
            modal_momentum, bar.model, no_qd)
    _raises(InputError, rf"load\.F has {bar.model.n_dofs} entries, the model {other.n_dofs} DOFs",
            check_load, other, load)
    _raises(InputTypeError, r"load must be a Load or a ForceHistories, got str", applied_work,
            bar.basis, "pulse", r)


# --- report (modalsuper/report: tests only) ------------------------------------------------------

def test_motion_frames_and_series(bar, tmp_path):
    from modalsuper.report.motion import MotionFrames, write_series

    n = bar.body.n_points
    fields = np.zeros((n, 3, 2))
    _raises(InputError, r"MotionFrames t must be finite frame times of shape \(n_t,\) in s, "
                        r"got shape \(0,\)", MotionFrames, np.zeros(0), bar.body, fields, fields,
            fields)
    frames = MotionFrames(np.array([0.0, 0.1]), bar.body, fields, fields, fields)
    _raises(InputTypeError, r"frames must be a MotionFrames, got dict", write_series,
            {"t": [0.0]}, tmp_path / "m.pvd")
    _raises(InputError, r"pvd_path must end in \.pvd, got '.*m\.vtu'", write_series, frames,
            tmp_path / "m.vtu")


def test_figure_arguments():
    pytest.importorskip("matplotlib")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from modalsuper.report.plot import plot_signal_overview
    from modalsuper.report.plot_rigid import plot_contact, plot_rigid_motion, plot_rotation_angle

    t = np.linspace(0.0, 1.0, 5)
    try:
        _raises(InputError, r"t must be an array of numbers \(\(n_t,\) in seconds\), got 'abc'",
                plot_rotation_angle, "abc", t)
        _raises(InputError, r"^t must not be empty$", plot_rotation_angle, [], [])
        _raises(InputError, r"angle_deg must have shape \(n_t,\) = \(5,\), got \(4,\)",
                plot_rotation_angle, t, t[:4])
        _raises(InputError, r"contacts must be pairs \(t0, t1\) in s, got \[1\.0\]",
                plot_rotation_angle, t, t, contacts=[1.0])
        _raises(InputError, r"contacts must be finite pairs with t0 <= t1 \(s\), got "
                            r"\[\(0\.5, 0\.2\)\]", plot_rotation_angle, t, t, contacts=[(0.5, 0.2)])
        v = np.zeros((3, 5))
        _raises(InputError, r"com_velocity must be an array of numbers \(\(3, n_t\) = \(3, 5\)\), "
                            r"got 'fast'", plot_rigid_motion, t, "fast", v)
        _raises(InputError, r"com_velocity must have shape \(3, n_t\) = \(3, 5\), got shape "
                            r"\(5, 3\)", plot_rigid_motion, t, v.T, v)
        _raises(InputError, r"angular_momentum must be finite or NaN \(a gap\) \(\(3, n_t\) = "
                            r"\(3, 5\)\)", plot_rigid_motion, t, v, np.full((3, 5), np.inf))
        _raises(InputError, r"t and force must be 1-D of one shape, got \(5,\) and \(4,\)",
                plot_contact, t, t[:4], t, {"rigid": t})
        _raises(InputError, r"energy 'rigid' has shape \(4,\), t_energy \(5,\)", plot_contact,
                t, t, t, {"rigid": t[:4]})
        _raises(InputTypeError, r"signals must be a modalsuper\.sensors\.Signals, got dict",
                plot_signal_overview, {"t": t}, "a", t_detail=0.5)
    finally:
        plt.close("all")


# --- workflows (modalsuper/workflows: tests only) ------------------------------------------------

def test_animate_arguments(bar, tmp_path):
    from modalsuper.workflows.animate import lowest_excited_mode, write_motion

    rigid_only = bar.basis.truncated(0)
    _raises(InputError, r"the basis has no elastic mode: no period to show", lowest_excited_mode,
            rigid_only, None, 0.0, v0=np.ones(bar.model.n_dofs), model=bar.model)
    _raises(InputError, r"name must be a non-empty file-name stem, got 'a/b'", write_motion,
            None, bar.body, tmp_path, "a/b", t_contact=0.0, period=1.0)


def test_demo_arguments(monkeypatch):
    from modalsuper.workflows import demo

    _raises(InputError, r"freq_hz needs at least 2 positive frequencies, got array\(\[1\.\]\)",
            demo.sampling_plan, [1.0])
    # config.wall is checked before any work: meshing the horse would fail this test
    def no_meshing(**kwargs):
        raise AssertionError("meshed before the check of config.wall")

    monkeypatch.setattr(demo, "horse", no_meshing)
    config = demo.DemoConfig(wall="trampoline", n_modes=6)
    _raises(InputError, r'config\.wall must be "contact" or "pulse", got \'trampoline\'',
            demo.run_variant, "free", config, cache=False)


def test_motion_pipelines_need_a_free_body_and_sensors(bar, flight):
    from modalsuper.fem.constraints import RigidInsert
    from modalsuper.sensors import Sensor, SensorSet
    from modalsuper.workflows.motion import LoadThenFloating, load_then_floating, rigid_record

    centre = bar.body.points[bar.body.cells[:, :4]].mean(axis=1)
    body = Body(bar.body.points, bar.body.cells, regions={"insert": np.flatnonzero(
        centre[:, 0] < 1 / 3)})
    model = FEModel.from_body(body, MAT, constraint=RigidInsert("insert", free=("x",)))
    basis = ModalBasis.compute(model, n_modes=3)
    _raises(InputError, r"the rigid motion needs a free body \(six rigid motions, no constraint\); "
                        r"this basis has n_rigid = 1", load_then_floating, basis, model,
            v0=np.zeros(model.n_dofs))
    motion = LoadThenFloating(flight)
    _raises(InputError, r"sensors must be a SensorSet, got list", motion.at, ["a"], [0.0])
    mixed = SensorSet.from_body(bar.body, [Sensor("a", point=(0.5, 0.1, 0.1)),
                                           Sensor("b", point=(0.5, 0.1, 0.1),
                                                  quantity="displacement")])
    _raises(InputError, r"the SensorSet mixes quantities \['displacement', 'velocity'\]: give "
                        r"quantity=", motion.at, mixed, [0.0])
    # the type is checked before the motion is asked for anything: a plain string
    _raises(InputError, r"motion must be a LoadThenFloating or a TumblingMotion, got str",
            rigid_record, "a motion", [0.0])


def test_run_checks_that_need_the_model(bar):
    from modalsuper.fem.constraints import RigidInsert
    from modalsuper.workflows.run import build_load, resolve_frame
    from modalsuper.workflows.scene import SceneError

    centre = bar.body.points[bar.body.cells[:, :4]].mean(axis=1)
    body = Body(bar.body.points, bar.body.cells, regions={"insert": np.flatnonzero(
        centre[:, 0] < 1 / 3)})
    model = FEModel.from_body(body, MAT, constraint=RigidInsert("insert", free=("x",)))
    basis = SimpleNamespace(n_rigid=1, rigid_labels=("x",))
    _raises(SceneError, r"\[motion\] frame = 'floating' needs a free body \(six rigid motions in "
                        r"H0\), but this one has n_rigid = 1.*; use frame = \"linear\"",
            resolve_frame, SimpleNamespace(motion={"frame": "floating"}), basis, model)
    spec = {"kind": "force", "landmark": "nose", "direction": [1.0, 0.0, 0.0],
            "shape": "half-sine", "duration": 1e-3, "impulse": 1.0}
    _raises(SceneError, r"\[load\] landmark 'nose' is not a landmark of the body; known: "
                        r"\['tip'\]", build_load, spec, bar.model, bar.basis, 1.0)


# --- entries added to the catalogue later --------------------------------------------------------

def test_contact_without_a_stable_step(bar, monkeypatch):
    """With the residual flexibility the step is stable long before 12 halvings; a stability
    limit of 0 (no step passes) reaches the end of the search."""
    from modalsuper import tolerances
    from modalsuper.contact.solver import ContactError, solve_contact
    from modalsuper.contact.wall import RigidWall

    monkeypatch.setattr(tolerances, "CONTACT_STABILITY_LIMIT", 0.0)
    _raises(ContactError, r"no stable contact step down to h = .* s \(stability number .*\); the "
                          r"residual flexibility may be missing modes", solve_contact, bar.basis,
            RigidWall(0.1), bar.model, cache=False)


def test_a_model_cache_file_that_cannot_be_written(bar, tmp_path, monkeypatch):
    from modalsuper import cache as ms_cache
    from modalsuper.errors import CacheWarning
    from modalsuper.fem.cache import cached_model

    def full_disk(target):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(ms_cache, "atomic_path", full_disk)
    with pytest.warns(CacheWarning, match=r"model cache file .* could not be written "
                                          r"\(\[Errno 28\] No space left on device\); the "
                                          r"model is not cached"):
        model = cached_model(bar.body, MAT, cache_dir=tmp_path)
    assert model.n_dofs == bar.model.n_dofs


def test_a_sweep_point_that_is_not_toml():
    from modalsuper.workflows.sweep import dump_toml

    assert "E = 1000000.0" in dump_toml({"material": {"E": 1e6}})
    _raises(InputError, r"cannot write None \(NoneType\) as a TOML value", dump_toml,
            {"material": {"E": None}})


def test_a_contact_flexibility_cache_file_that_cannot_be_written(bar, tmp_path, monkeypatch):
    from modalsuper.contact import flexibility
    from modalsuper.errors import CacheWarning

    def full_disk(target):
        raise OSError(28, "No space left on device")

    B = np.zeros((bar.model.n_dofs, 1))
    B[0, 0] = 1.0
    ref = flexibility.contact_flexibility(bar.model, B)
    monkeypatch.setattr(flexibility, "atomic_path", full_disk)
    with pytest.warns(CacheWarning, match=r"contact-flexibility cache file .* could not be "
                                          r"written \(\[Errno 28\] No space left on device\); "
                                          r"the flexibility is not cached"):
        G = flexibility.contact_flexibility(bar.model, B, cache=True, cache_dir=tmp_path)
    np.testing.assert_array_equal(G, ref)                     # computed all the same
    assert not list((tmp_path / "contact").glob("*.npz"))
