"""One time-series result family: an observation through a SensorSet gives named Signals.

Oracle: the named views hold exactly the rows of the raw arrays, at exactly
``t0 + j dt``, with the sensors' names, positions and quantity.
"""

import numpy as np
import pytest

from modalsuper.fem import FEModel, Material
from modalsuper.geometry.structured import box_mesh
from modalsuper.loads import HalfSine, Load, PointForce
from modalsuper.modal import ModalBasis
from modalsuper.response.modal import modal_response, observe
from modalsuper.sensors import Sensor, SensorSet


@pytest.fixture(scope="module")
def setup():
    body = box_mesh(1.0, 0.2, 0.2, n=(4, 1, 1), order=2)
    model = FEModel.from_body(body, Material(E=1e6, nu=0.3, rho=1000.0))
    basis = ModalBasis.compute(model, n_modes=8)
    load = Load.build(body, PointForce((1.0, 0.1, 0.1)), (-1, 0.2, 0), HalfSine(0.0, 0.01, impulse=1.0))
    sset = SensorSet.from_body(body, [Sensor("tip", point=(1.0, 0.1, 0.1), quantity="velocity"),
                                      Sensor("mid", point=(0.5, 0.1, 0.2), quantity="velocity")])
    return model, basis, load, sset


def test_observe_with_sensors_gives_signals(setup):
    model, basis, load, sset = setup
    obs = observe(basis, load, sset, 0.25, 0.01, 50, "velocity")
    sig = obs.signals
    assert sig.names == ("tip", "mid") and sig.quantity == "velocity" and sig.units == "m/s"
    np.testing.assert_array_equal(sig.t, 0.25 + 0.01 * np.arange(50))
    np.testing.assert_array_equal(sig.values.reshape(6, 50), obs.y)
    np.testing.assert_array_equal(sig.positions, sset.positions)
    # rows instead of a SensorSet: no names to attach
    with pytest.raises(ValueError, match="observation rows, not a SensorSet"):
        observe(basis, load, sset.C, 0.25, 0.01, 50, "velocity").signals


def test_modal_response_signals_equal_the_uniform_path(setup):
    model, basis, load, sset = setup
    t = 0.25 + 0.01 * np.arange(50)
    sig = modal_response(basis, load, t).signals(sset)
    ref = observe(basis, load, sset, 0.25, 0.01, 50, "velocity").signals
    np.testing.assert_allclose(sig.values, ref.values, rtol=0,
                               atol=1e-12 * np.abs(ref.values).max())
    el = modal_response(basis, load, t).signals(sset, rigid=False)
    assert not np.allclose(el.values, sig.values)   # the rigid drift is gone


def test_samples_slices_time_last(setup):
    model, basis, load, sset = setup
    sig = observe(basis, load, sset, 0.0, 0.01, 30, "velocity").signals
    part = sig.samples(10, 20)
    np.testing.assert_array_equal(part.t, sig.t[10:20])
    np.testing.assert_array_equal(part.values, sig.values[:, :, 10:20])
    assert part.names == sig.names and sig.samples(25).n_t == 5


def test_identify_returns_named_results_readable_by_key():
    """`identify` gives an Identification of SensorIdentification (attribute and key access)."""
    import modalsuper as ms
    from modalsuper.spectra import Identification, SensorIdentification

    body = box_mesh(1.0, 0.1, 0.1, n=(8, 1, 1), order=2)
    model = FEModel.from_body(body, Material(E=1e6, nu=0.3, rho=1000.0))
    basis = ModalBasis.compute(model, n_modes=6)
    load = Load.build(body, PointForce((1.0, 0.05, 0.05)), (-1, 0.3, 0.2),
                      HalfSine(0.0, 1e-3, impulse=1.0))
    sset = SensorSet.from_body(body, [Sensor("tip", point=(1.0, 0.05, 0.05),
                                             quantity="velocity")])
    fs = 4.0 * basis.freq.max()
    sig = ms.spectra.elastic_signals(basis, load, sset, 0.01, 1 / fs, 4096)
    r_end = modal_response(basis, load, [0.01], derivatives=(0, 1))
    line = ms.line_spectrum(basis, r_end, sset, quantity="velocity")
    ident = ms.identify(sig, basis, line)
    assert isinstance(ident, Identification) and list(ident) == ["tip"]
    r = ident["tip"]
    assert isinstance(r, SensorIdentification)
    assert r["recall"] is r.recall and r.keys()[0] == "peaks_hz"
    assert set(r.to_dict()) == set(r.keys())
    assert ident.to_dict()["tip"]["matched_modes"] == r.matched_modes
    with pytest.raises(KeyError, match="no sensor 'nose'; sensors: \\['tip'\\]"):
        ident["nose"]
    with pytest.raises(KeyError, match="no field 'recal'"):
        r["recal"]
