"""Sensors, sensor sets (observation matrix, modal rows) and Signals (indexing, CSV)."""

import dataclasses

import numpy as np
import pytest

from modalsuper.geometry import box_mesh
from modalsuper.geometry.locate import OutsideBodyError
from modalsuper.sensors import (
    PAPER_SENSOR_SITES,
    Sensor,
    SensorSet,
    Signals,
    paper_sensors,
)


@pytest.fixture(scope="module")
def body():
    return box_mesh(1.0, 0.5, 0.5, n=(3, 2, 2), order=2).with_landmarks(
        tip=[0.95, 0.25, 0.25], corner=[0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def sset(body):
    return SensorSet.from_body(body, [
        Sensor("tip", landmark="tip"),
        Sensor("mid", point=(0.5, 0.1, 0.4)),
        Sensor("corner", landmark="corner"),
    ])


# -- Sensor ---------------------------------------------------------------------
def test_sensor_validation():
    s = Sensor("a", point=[0.1, 0.2, 0.3])
    assert s.point == (0.1, 0.2, 0.3) and s.quantity == "velocity" and s.units == "m/s"
    assert Sensor("d", landmark="x", quantity="displacement").units == "m"
    assert Sensor("a", point=(0.1, 0.2, 0.3)) == s  # a hashable value
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.name = "b"
    with pytest.raises(ValueError, match="sensor 'a': give exactly one of point and landmark"):
        Sensor("a", point=(0, 0, 0), landmark="nose")
    with pytest.raises(ValueError, match="give exactly one of point and landmark, got point=None"):
        Sensor("a")
    with pytest.raises(ValueError, match=r"sensor 'a': quantity must be one of \('displacement', "
                       r"'velocity', 'acceleration'\), got 'strain'"):
        Sensor("a", landmark="nose", quantity="strain")
    with pytest.raises(ValueError, match=r"point must be 3 finite coordinates in metres, got \(0, 1\)"):
        Sensor("a", point=(0, 1))
    with pytest.raises(ValueError, match="point must be 3 finite"):
        Sensor("a", point=(0, 1, np.inf))
    with pytest.raises(ValueError, match="name must be a non-empty string, got ''"):
        Sensor("", landmark="nose")
    with pytest.raises(ValueError, match="landmark must be a non-empty string"):
        Sensor("a", landmark="")


def test_paper_sensors():
    s = paper_sensors()
    assert [x.name for x in s] == ["left_foreleg", "left_hindleg", "nose", "left_ear", "tail",
                                   "belly"]
    assert all(x.landmark == x.name and x.quantity == "velocity" and x.point is None for x in s)
    assert {x.quantity for x in paper_sensors("acceleration")} == {"acceleration"}
    assert tuple(x.name for x in s) == PAPER_SENSOR_SITES


# -- SensorSet -------------------------------------------------------------------
def test_sensor_set_positions_matrix_and_metadata(body, sset):
    assert sset.names == ("tip", "mid", "corner")
    np.testing.assert_array_equal(sset.positions,
                                  [[0.95, 0.25, 0.25], [0.5, 0.1, 0.4], [0.0, 0.0, 0.0]])
    assert sset.quantities == ("velocity",) * 3 and sset.units == ("m/s",) * 3
    assert sset.C.shape == (9, 3 * body.n_points) and sset.C.format == "csr"
    assert sset.n_sensors == 3 and sset.n_dofs == 3 * body.n_points
    # C evaluates a linear field at the sensors
    G = np.array([[1.0, 2.0, -1.0], [0.5, 0.0, 3.0], [-2.0, 1.0, 1.0]])
    u = body.points @ G.T
    np.testing.assert_allclose((sset.C @ u.ravel()).reshape(3, 3), sset.positions @ G.T,
                               rtol=0, atol=1e-14)
    # and a quadratic one, which the P2 interpolant of straight cells holds exactly (a P1
    # interpolation, or the wrong edge nodes, would not): each component its own quadratic
    Q = np.random.default_rng(3).standard_normal((3, 3, 3))

    def field(x):
        return np.einsum("cij,ki,kj->kc", Q, x, x) + x @ G.T + 1.0

    np.testing.assert_allclose((sset.C @ field(body.points).ravel()).reshape(3, 3),
                               field(sset.positions), rtol=0, atol=1e-13)
    # the corner sensor sits on a node: its three rows pick that node's three DOFs
    node = int(np.flatnonzero(np.all(body.points == 0.0, axis=1))[0])
    corner = sset.C[6:9].toarray()
    want = np.zeros_like(corner)
    want[[0, 1, 2], 3 * node + np.arange(3)] = 1.0
    np.testing.assert_allclose(corner, want, rtol=0, atol=1e-14)
    with pytest.raises(ValueError, match="read-only"):
        sset.positions[0, 0] = 1.0
    assert sset.index("mid") == 1
    with pytest.raises(ValueError, match=r"no sensor 'nose'; sensors: \['tip', 'mid', 'corner'\]"):
        sset.index("nose")


def test_modal_rows(sset):
    rng = np.random.default_rng(0)
    phi = rng.standard_normal((sset.n_dofs, 7))
    rows = sset.modal_rows(phi)
    assert isinstance(rows, np.ndarray) and rows.shape == (9, 7) and rows.flags.c_contiguous
    np.testing.assert_allclose(rows, sset.C.toarray() @ phi, rtol=1e-13, atol=1e-14)
    with pytest.raises(ValueError, match=r"phi must have shape \(n_dofs=\d+, n_modes\), got \(5, 7\)"):
        sset.modal_rows(phi[:5])


def test_sensor_set_validation(body):
    with pytest.raises(ValueError, match=r"sensor 'x': landmark 'nose' is not a landmark of the "
                       r"body; known landmarks: \['corner', 'tip'\]"):
        SensorSet.from_body(body, [Sensor("x", landmark="nose")])
    with pytest.raises(ValueError, match=r"sensor names must be unique; repeated: \['a'\]"):
        SensorSet.from_body(body, [Sensor("a", landmark="tip"), Sensor("a", point=(0.1,) * 3)])
    with pytest.raises(ValueError, match="sensors is empty"):
        SensorSet.from_body(body, [])
    with pytest.raises(TypeError, match=r"sensors\[1\] must be a Sensor, got str"):
        SensorSet.from_body(body, [Sensor("a", landmark="tip"), "nose"])
    with pytest.raises(OutsideBodyError, match=r"point 1 \('out'\) at \(1\.2, 0\.25, 0\.25\) m is "
                       r"0\.2 m from the surface"):
        SensorSet.from_body(body, [Sensor("a", landmark="tip"), Sensor("out", point=(1.2, .25, .25))])
    one = SensorSet.from_body(body, Sensor("a", landmark="tip", quantity="acceleration"))
    assert one.units == ("m/s^2",)


# -- Signals -----------------------------------------------------------------------
def test_observed_signals_are_stamped_t0_plus_j_dt(body, sset):
    """`observe` on a SensorSet: named signals at exactly t0 + j dt, first sample by hand."""
    from modalsuper.fem.model import FEModel, Material
    from modalsuper.modal.basis import ModalBasis
    from modalsuper.response.modal import observe

    model = FEModel.from_body(body, Material(E=1e6, nu=0.3, rho=1000.0))
    basis = ModalBasis.compute(model, n_modes=3)
    v0 = np.zeros(model.n_dofs)
    v0[1::3] = 0.2  # a rigid drift along y, nothing else
    t0, dt, n_t = 1.5, 1e-3, 25
    obs = observe(basis, None, sset, t0, dt, n_t, "displacement", v0=v0, model=model)
    sig = obs.signals
    np.testing.assert_array_equal(sig.t, t0 + dt * np.arange(n_t))
    assert sig.names == sset.names and sig.values.shape == (3, 3, n_t)
    np.testing.assert_array_equal(sig.values.reshape(9, n_t), obs.y)
    # every sensor moves 0.2 m/s x t along y: 0.3 m at the first sample
    np.testing.assert_allclose(sig.values[:, 1, 0], 0.3, rtol=1e-12)
    np.testing.assert_allclose(sig.values[:, 1, :], np.broadcast_to(0.2 * sig.t, (3, n_t)),
                               rtol=1e-12)
    assert np.abs(sig.values[:, [0, 2], :]).max() <= 1e-12
    part = sig.samples(10)
    np.testing.assert_array_equal(part.t, t0 + dt * np.arange(10, n_t))


def test_signals_from_rows_layout_and_indexing(sset):
    t = np.linspace(0.0, 2e-3, 11)
    rows = np.arange(9 * 11, dtype=float).reshape(9, 11)
    sig = Signals.from_rows(t, rows, sset)
    assert sig.values.shape == (3, 3, 11) and sig.n_sensors == 3 and sig.n_t == 11
    assert sig.quantity == "velocity" and sig.units == "m/s" and sig.names == sset.names
    for i, name in enumerate(sset.names):
        np.testing.assert_array_equal(sig[name], rows[3 * i:3 * i + 3])
        for c, label in enumerate("xyz"):
            np.testing.assert_array_equal(sig.component(name, label), rows[3 * i + c])
            np.testing.assert_array_equal(sig.component(name, c), rows[3 * i + c])
    np.testing.assert_array_equal(sig.positions, sset.positions)
    with pytest.raises(KeyError, match=r"no sensor 'nose'; sensors: \['tip', 'mid', 'corner'\]"):
        sig["nose"]
    with pytest.raises(ValueError, match=r"component must be one of 'x', 'y', 'z', 0, 1, 2, got 'w'"):
        sig.component("tip", "w")
    with pytest.raises(ValueError, match="got 3"):
        sig.component("tip", 3)
    with pytest.raises(ValueError, match="read-only"):
        sig.values[0, 0, 0] = 1.0
    with pytest.raises(ValueError, match=r"rows must have shape \(3 n_sensors, n_t\) = \(9, 11\), "
                       r"got \(9, 10\)"):
        Signals.from_rows(t, rows[:, :10], sset)


def test_signals_validation(body, sset):
    t = np.arange(4) * 1e-3
    with pytest.raises(ValueError, match=r"values must have shape \(n_sensors, 3, n_t\) = "
                       r"\(2, 3, 4\), got \(2, 4, 3\)"):
        Signals(t, np.zeros((2, 4, 3)), ("a", "b"), np.zeros((2, 3)), "velocity")
    with pytest.raises(ValueError, match="names must be unique; repeated: \\['a'\\]"):
        Signals(t, np.zeros((2, 3, 4)), ("a", "a"), np.zeros((2, 3)), "velocity")
    with pytest.raises(ValueError, match="quantity must be one of"):
        Signals(t, np.zeros((1, 3, 4)), ("a",), np.zeros((1, 3)), "speed")
    with pytest.raises(ValueError, match=r"positions must have shape \(n_sensors, 3\)"):
        Signals(t, np.zeros((1, 3, 4)), ("a",), np.zeros(3), "velocity")
    with pytest.raises(ValueError, match="t must be 1-D"):
        Signals(t[None], np.zeros((1, 3, 4)), ("a",), np.zeros((1, 3)), "velocity")
    s = Signals(t, np.zeros((1, 3, 4)), ["a"], np.zeros((1, 3)), "displacement")
    assert s.units == "m" and s.names == ("a",)
    mixed = SensorSet.from_body(body, [Sensor("v", landmark="tip"),
                                       Sensor("a", landmark="tip", quantity="acceleration")])
    with pytest.raises(ValueError, match=r"sensor_set mixes quantities \['acceleration', "
                       r"'velocity'\]"):
        Signals.from_rows(t, np.zeros((6, 4)), mixed)


def test_signals_csv_round_trip(tmp_path, sset):
    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 1e-2, 37)
    sig = Signals.from_rows(t, rng.standard_normal((9, 37)) * 1e-3, sset)
    paths = sig.to_csv(tmp_path / "out")
    assert [p.name for p in paths] == ["tip.csv", "mid.csv", "corner.csv"]
    for name, path in zip(sig.names, paths):
        assert path.read_text().splitlines()[0] == "t,x,y,z"
        data = np.loadtxt(path, delimiter=",", skiprows=1)
        assert data.shape == (37, 4)
        np.testing.assert_array_equal(data[:, 0], t)
        np.testing.assert_array_equal(data[:, 1:].T, sig[name])
    bad = Signals(t, np.zeros((1, 3, 37)), ("a/b",), np.zeros((1, 3)), "velocity")
    with pytest.raises(ValueError, match="sensor name 'a/b' cannot be used as a CSV file name"):
        bad.to_csv(tmp_path)


@pytest.mark.gmsh
def test_paper_sensors_on_the_horse(coarse_horse):
    body = coarse_horse
    sset = SensorSet.from_body(body, paper_sensors())
    assert sset.C.shape == (18, 3 * body.n_points)
    np.testing.assert_allclose(sset.C @ body.points.ravel(), sset.positions.ravel(),
                               rtol=0, atol=1e-12)
