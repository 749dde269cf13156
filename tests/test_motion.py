"""The motion: frame times, the motions' nodal fields, and the three writers.

Oracles: the free motion of a hand-made two-node basis (rigid q = v t, elastic
q = (v / omega) sin(omega t)); `FloatingResponse.at` (located points, its own
kinematics) for `FloatingMotion`; `modal_response(...).displacement` at the
frame times for the ParaView series read back with meshio.
"""

import logging
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from modalsuper.errors import InputError, InputTypeError
from modalsuper.fem.model import FEModel, Material
from modalsuper.floating import floating_response
from modalsuper.geometry.structured import box_mesh
from modalsuper.loads import Load, PointForce, history
from modalsuper.modal.basis import ModalBasis
from modalsuper.report import motion as mo
from modalsuper.response.modal import modal_response
from modalsuper.workflows import animate as an

pytest.importorskip("matplotlib")


# -- fixtures -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def box():
    """A free P2 box, 6 elastic modes, struck at a corner by a half-sine."""
    body = box_mesh(1.0, 0.4, 0.3, n=(3, 1, 1), order=2)
    model = FEModel.from_body(body, Material(E=1e6, nu=0.3, rho=1000.0))
    basis = ModalBasis.compute(model, n_modes=6)
    load = Load.build(model, PointForce([0.0, 0.0, 0.0]), [1.0, 0.2, 0.1],
                      history("half-sine", 0.0, 0.02, impulse=1.0))
    return body, model, basis, load


def _two_node_basis():
    """Two nodes (6 DOFs), M = I: a rigid x translation and one elastic mode (omega = 2)."""
    phi0 = np.zeros((6, 1))
    phi0[[0, 3], 0] = 1 / np.sqrt(2)
    phi = np.zeros((6, 1))
    phi[[0, 3], 0] = [1 / np.sqrt(2), -1 / np.sqrt(2)]
    basis = ModalBasis(omega=np.array([2.0]), phi=phi, phi0=phi0, rigid_labels=("x",),
                       mode_numbers=np.array([1]))

    class Mass:
        M = sp.identity(6, format="csr")

    return basis, Mass()


# -- frame times ------------------------------------------------------------------------------
def test_frame_times_cover_approach_contact_and_periods():
    t = an.frame_times(40, (0.1, 0.9), 2.0, n_periods=3.0, approach=0.5)
    assert t.size == 40 and np.all(np.diff(t) > 0)
    assert t[0] == pytest.approx(-0.4) and t[-1] == pytest.approx(0.9 + 6.0)
    n_contact = int(((t >= 0.1) & (t <= 0.9)).sum())
    assert n_contact == round(an.CONTACT_SHARE * 40)
    assert int((t < 0.1).sum()) == round(an.APPROACH_SHARE * 40)
    # denser during the contact than after it
    assert np.diff(t[(t >= 0.1) & (t <= 0.9)]).max() < np.diff(t[t > 0.9]).min()
    assert 0.1 in t and 0.9 in t            # first touch and last separation are frames


def test_frame_times_without_approach_start_at_the_load():
    t = an.frame_times(10, (0.0, 0.02), 0.5, approach=0.0)
    assert t.size == 10 and t[0] == 0.0


@pytest.mark.parametrize("args, match", [
    ((3, (0.0, 1.0), 1.0), "n_frames must be an integer >= 4, got 3"),
    ((10, (1.0, 0.0), 1.0), "t_contact must be"),
    ((10, (0.0, 1.0), 0.0), "period must be a finite number > 0 s, got 0.0"),
])
def test_frame_times_errors(args, match):
    with pytest.raises(InputError, match=match):
        an.frame_times(*args)


def test_strip_times():
    t = an.strip_times((1.0, 2.0), 4.0, approach=0.5)
    assert t.tolist() == [0.5, 1.0, 1.5, 2.0, 4.0, 6.0]
    assert an.strip_times((1.0, 2.0), 4.0, approach=0.0).tolist() == [1.0, 1.5, 2.0, 4.0, 6.0]


def test_lowest_excited_mode_skips_modes_the_load_does_not_touch():
    phi = np.eye(3)
    basis = ModalBasis(omega=np.array([1.0, 2.0, 3.0]), phi=phi, phi0=np.zeros((3, 0)),
                       rigid_labels=(), mode_numbers=np.array([1, 2, 3]))
    # a force on DOF 2 and 3 only: modes 2 and 3 are excited, mode 1 is not
    from modalsuper.loads import Rectangle
    load = Load([0.0, 1.0, 1.0], Rectangle(0.0, 0.1, peak=1.0))
    number, freq = an.lowest_excited_mode(basis, load, 0.2)
    assert number == 2 and freq == pytest.approx(2.0 / (2 * np.pi))


# -- the motions ------------------------------------------------------------------------------
def test_modal_motion_is_the_free_motion_of_the_two_node_basis():
    basis, model = _two_node_basis()
    v_rigid, v_el = 0.3, 0.5
    v0 = basis.phi0[:, 0] * v_rigid + basis.phi[:, 0] * v_el
    t = np.array([-1.0, 0.0, 0.4, 2.5])
    u, v, e = an.ModalMotion(basis, None, v0=v0, model=model).fields(t)
    assert u.shape == v.shape == e.shape == (2, 3, 4)
    q_el = v_el / 2.0 * np.sin(2.0 * t)
    s = 1 / np.sqrt(2)
    np.testing.assert_allclose(e[0, 0], s * q_el, rtol=0, atol=1e-15)
    np.testing.assert_allclose(e[1, 0], -s * q_el, rtol=0, atol=1e-15)
    np.testing.assert_allclose(u[0, 0], s * (v_rigid * t + q_el), rtol=0, atol=1e-15)
    np.testing.assert_allclose(v[1, 0], s * (v_rigid - v_el * np.cos(2.0 * t)), rtol=0,
                               atol=1e-15)
    assert np.all(u[:, 1:] == 0) and np.all(v[:, 1:] == 0)


def test_floating_motion_agrees_with_floating_response_at_located_points(box):
    body, model, basis, _ = box
    v0 = model.rigid_modes() @ [0.1, 0.0, 0.05, 0.0, 0.3, 2.0] + 0.02 * basis.phi[:, 0]
    fr = floating_response(basis, model, v0=v0)
    t = np.array([0.0, 0.7, 3.1])
    u, v, e = an.FloatingMotion(fr, basis, body).fields(t)
    nodes = np.array([0, 5, body.n_points - 1])
    X = body.points[nodes]
    ref_u = fr.at(X, t, "displacement")
    ref_v = fr.at(X, t, "velocity")
    np.testing.assert_allclose(u[nodes], ref_u, rtol=0, atol=1e-12 * np.abs(ref_u).max())
    np.testing.assert_allclose(v[nodes], ref_v, rtol=0, atol=1e-12 * np.abs(ref_v).max())
    # the elastic part is R u_e: as long as the modal displacement, which is tiny here
    assert np.abs(e).max() < 0.05 * np.abs(u).max()
    with pytest.raises(InputError, match="t must be >= t_start"):
        an.FloatingMotion(fr, basis, body).fields([-1.0])


def test_switched_motion_sends_each_time_to_its_motion():
    class Const:
        def __init__(self, c):
            self.c = c

        def fields(self, t):
            a = np.full((1, 3, np.size(t)), self.c) + np.asarray(t)
            return a, 2 * a, 3 * a

    u, v, e = an.SwitchedMotion(Const(0.0), Const(100.0), 1.0).fields([2.0, 0.5, 1.0, -1.0])
    assert u[0, 0].tolist() == [102.0, 0.5, 101.0, -1.0]
    assert e[0, 2].tolist() == [306.0, 1.5, 303.0, -3.0]
    with pytest.raises(InputTypeError, match="motion must have a method fields"):
        an.motion_frames(object(), [0.0], None)


# -- the writers ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def frames(box):
    body, model, basis, load = box
    t = an.frame_times(8, (0.0, 0.02), 1.0 / basis.freq[0], approach=0.0)
    wall = mo.Wall(np.array([1.0, 0.0, 0.0]), -0.05)
    return an.motion_frames(an.ModalMotion(basis, load, model=model), t, body, wall=wall,
                            title="box")


def test_outward_triangles_point_out_of_a_convex_box():
    body = box_mesh(1.0, 0.5, 0.25, n=(2, 2, 1), order=2)
    tri = mo.outward_triangles(body)
    P = body.points
    a, b, c = P[tri[:, 0]], P[tri[:, 1]], P[tri[:, 2]]
    n = np.cross(b - a, c - a)
    out = (a + b + c) / 3 - P.mean(axis=0)
    assert tri.shape[0] == 2 * 2 * (2 * 2 + 2 * 1 + 2 * 1)  # two triangles per boundary square
    assert np.all(np.einsum("ij,ij->i", n, out) > 0)


def test_nice_scale(frames):
    s = mo.nice_scale(frames)
    size = float(np.ptp(frames.body.points, axis=0).max())
    drawn = s * float(np.linalg.norm(frames.elastic, axis=1).max())
    assert drawn <= mo.ELASTIC_DRAWN_SHARE * size < 2.5 * drawn
    mant = s / 10 ** np.floor(np.log10(s))
    assert min(abs(mant - m) for m in (1, 2, 5)) < 1e-9


def test_series_round_trip_equals_the_response_at_the_frame_times(frames, box, tmp_path):
    meshio = pytest.importorskip("meshio")
    body, model, basis, load = box
    pvd = mo.write_series(frames, tmp_path / "m.pvd")
    root = ET.parse(pvd).getroot()
    assert root.get("type") == "Collection"
    sets = root.find("Collection").findall("DataSet")
    times = np.array([float(d.get("timestep")) for d in sets])
    np.testing.assert_array_equal(times, frames.t)
    r = modal_response(basis, load, times, derivatives=(0, 1))   # the independent route
    n = body.n_points
    for k, d in enumerate(sets):
        m = meshio.read(pvd.parent / d.get("file"))
        np.testing.assert_array_equal(m.points, body.points)
        for name, ref in (("displacement", r.displacement(k)), ("velocity", r.velocity(k))):
            got = m.point_data[name]
            assert got.shape == (n, 3)
            np.testing.assert_allclose(got, ref.reshape(n, 3), rtol=0,
                                       atol=2e-7 * np.abs(ref).max())   # float32 in the file
    assert (tmp_path / "m" / "frame_0007.vtu").is_file()


def test_strip_png(frames, box, tmp_path):
    imageio = pytest.importorskip("imageio.v2")
    body, model, basis, load = box
    snaps = an.motion_frames(an.ModalMotion(basis, load, model=model), [0.0, 0.01, 0.3],
                             body, wall=frames.wall)
    path = mo.write_strip(snaps, tmp_path / "s.png", scale=10.0)
    img = imageio.imread(path)
    assert img.ndim == 3 and img.shape[1] > 2 * img.shape[0]      # a strip: wider than tall
    assert (img[..., :3] < 200).any()
    with pytest.raises(InputError, match="path must end in .png"):
        mo.write_strip(snaps, tmp_path / "s.jpg")
    with pytest.raises(InputError, match="scale must be a finite number >= 0"):
        mo.write_strip(snaps, tmp_path / "s.png", scale=-1.0)


def _body_pixels(img):
    """Coloured pixels inside the view (not the title, the time label or the colour bar)."""
    h, w = img.shape[:2]
    dark = img[..., :3].astype(int).sum(axis=-1) < 600
    dark[:int(0.12 * h)] = False
    dark[:, int(0.86 * w):] = False
    return dark


def _centroid(img):
    return np.nonzero(_body_pixels(img))[1].mean()


def test_rendered_frames_show_the_rigid_motion_true_to_scale(frames):
    """A rigid shift of 0.2 m along x moves the drawn body right by 0.2 m in pixels."""
    z = np.zeros_like(frames.displacement[:, :, :2])
    shift = z.copy()
    shift[:, 0, 1] = 0.2
    two = mo.MotionFrames(t=np.array([0.0, 1.0]), body=frames.body, displacement=shift,
                          velocity=z, elastic=z)
    a, b = list(mo.render_frames(two, scale=1.0))
    assert a.shape == (mo.VIEW_SIZE_PX[1], mo.VIEW_SIZE_PX[0], 3)
    moved = _centroid(b) - _centroid(a)
    # pixels per metre from the body's own drawn width in frame a
    cols = np.nonzero(_body_pixels(a).any(axis=0))[0]
    px_per_m = (cols.max() - cols.min() + 1) / np.ptp(frames.body.points[:, 0])
    assert moved == pytest.approx(0.2 * px_per_m, rel=0.05)


def test_video_mp4_and_gif_fallback(frames, tmp_path, monkeypatch, caplog):
    imageio = pytest.importorskip("imageio.v2")
    pytest.importorskip("imageio_ffmpeg")
    path = mo.write_video(frames, tmp_path / "v.mp4", fps=5.0)
    assert path.suffix == ".mp4"
    n = sum(1 for _ in imageio.get_reader(path))
    assert n == frames.n_frames
    monkeypatch.setattr(mo, "_ffmpeg_available", lambda: False)
    with caplog.at_level(logging.WARNING, logger="modalsuper.report.motion"):
        gif = mo.write_video(frames, tmp_path / "w.mp4", fps=5.0)
    assert gif == tmp_path / "w.gif" and gif.is_file() and not (tmp_path / "w.mp4").exists()
    assert "no H.264 encoder" in caplog.text
    assert len(imageio.mimread(gif)) == frames.n_frames
    with pytest.raises(InputError, match="fps must be a positive number"):
        mo.write_video(frames, tmp_path / "x.mp4", fps=0)
    with pytest.raises(InputError, match="path must end in .mp4 or .gif"):
        mo.write_video(frames, tmp_path / "x.avi")


def test_motion_frames_shapes_are_checked(frames):
    with pytest.raises(InputError, match=r"displacement must have shape \(n_points, 3, n_t\)"):
        mo.MotionFrames(t=frames.t, body=frames.body, displacement=np.zeros((2, 3, 1)),
                        velocity=frames.velocity, elastic=frames.elastic)


def test_write_motion_writes_the_three_outputs(box, tmp_path):
    body, model, basis, load = box
    info = an.write_motion(an.ModalMotion(basis, load, model=model), body, tmp_path, "box",
                           t_contact=(0.0, 0.02), period=1.0 / basis.freq[0], n_frames=6,
                           approach=0.0, strip_dir=tmp_path / "figures")
    assert info["strip"] == "figures/box_motion.png" and info["pvd"] == "box_motion.pvd"
    assert info["video"] in ("box_motion.mp4", "box_motion.gif")
    for key in ("strip", "video", "pvd"):
        assert (tmp_path / info[key]).stat().st_size > 0
    assert len(list((tmp_path / "box_motion").glob("*.vtu"))) == 6 == info["n_frames"]
    assert set(info["timings_s"]) == {"fields", "strip", "video", "series"}
    only = an.write_motion(an.ModalMotion(basis, load, model=model), body, tmp_path / "s", "b",
                           t_contact=(0.0, 0.02), period=1.0, n_frames=4, pictures=False)
    assert only["video"] is None and only["strip"] is None
    assert not list(Path(tmp_path / "s").glob("*.png"))
