"""HDF5 cache of modal bases: `get_basis` computes once, then reads.

File layout (``<cache>/bases/<key>.h5``)::

    /omega          (n_modes,)          rad/s
    /phi            (n_dofs, n_modes)
    /phi0           (n_dofs, n_rigid)
    /mode_numbers   (n_modes,)
    attrs: format_version, key, rigid_labels (JSON), info (JSON), checksum

The key hashes everything that determines the basis: points, cells,
materials per region (and the material of every cell), the constraint (its
region's cells, free motions and reference point), the assembler,
``n_modes`` or ``f_max``, the solver tolerance and shift, and
`FORMAT_VERSION`. The checksum hashes the stored arrays and every other
attribute (format version, key, rigid labels, info), so a file that was
truncated, corrupted, edited or written for another key is detected: it is
reported with a warning and the basis is recomputed.
"""

from __future__ import annotations

import json
import logging
import warnings

import numpy as np

from ..cache import atomic_path, cache_dir as _cache_root, content_hash
from .basis import ModalBasis
from ..errors import InputError, ModalsuperWarning

__all__ = ["get_basis", "basis_key", "save_basis", "load_basis", "model_fingerprint",
           "FORMAT_VERSION", "CacheWarning"]

log = logging.getLogger(__name__)

#: Bump when the stored layout or the meaning of a stored value changes
#: (2: the checksum covers the attributes, the key the insert's cells).
FORMAT_VERSION = 2


class CacheWarning(ModalsuperWarning):
    """A cache file could not be used (it is recomputed)."""


def basis_key(model, *, n_modes=None, f_max=None, tol_eig=0.0, shift_hz=None) -> str:
    """Content hash of everything that determines the modal basis of `model`."""
    return content_hash(
        "modal-basis", FORMAT_VERSION,
        model.body.points, model.body.cells,
        model_fingerprint(model),
        {"n_modes": None if n_modes is None else int(n_modes),
         "f_max": None if f_max is None else float(f_max),
         "tol_eig": float(tol_eig), "shift_hz": None if shift_hz is None else float(shift_hz)},
    )


def model_fingerprint(model):
    """Materials, their cells, the constraint and the assembler, as hashable parts."""
    mats = {name: [m.E, m.nu, m.rho] for name, m in model.materials.items()}
    c = model.constraint
    cons = None if c is None else {"region": c.region, "free": list(c.free),
                                   "cells": np.asarray(c.cells(model.body)),
                                   "reference": None if c.reference is None
                                   else np.asarray(c.reference, dtype=float).tolist()}
    return [mats, np.asarray(model.material_index), cons, model.assembler]


_ATTRS = ("format_version", "key", "rigid_labels", "info")


def _checksum(arrays, attrs) -> str:
    """Hash of the stored arrays and the attributes `_ATTRS` (as stored)."""
    return content_hash(*arrays, *(str(attrs[name]) for name in _ATTRS))


def save_basis(basis: ModalBasis, path, key: str) -> None:
    """Write `basis` atomically to the HDF5 file `path` under `key`."""
    import h5py

    arrays = [basis.omega, basis.phi, basis.phi0, basis.mode_numbers]
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            for name, a in zip(("omega", "phi", "phi0", "mode_numbers"), arrays):
                f.create_dataset(name, data=a)
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["key"] = key
            f.attrs["rigid_labels"] = json.dumps(list(basis.rigid_labels))
            f.attrs["info"] = json.dumps(basis.info, default=repr)
            f.attrs["checksum"] = _checksum(arrays, f.attrs)


def load_basis(path, key: str) -> ModalBasis:
    """Read a basis written by `save_basis`; `ValueError` if it is not the one for `key`."""
    import h5py

    with h5py.File(path, "r") as f:
        if int(f.attrs["format_version"]) != FORMAT_VERSION:
            raise InputError(f"format version {f.attrs['format_version']} != {FORMAT_VERSION}")
        if f.attrs["key"] != key:
            raise InputError(f"the file holds the basis for key {f.attrs['key']}, not {key}")
        arrays = [np.asarray(f[name]) for name in ("omega", "phi", "phi0", "mode_numbers")]
        if _checksum(arrays, f.attrs) != f.attrs["checksum"]:
            raise InputError("checksum mismatch: the stored arrays or attributes are corrupted")
        labels = tuple(json.loads(f.attrs["rigid_labels"]))
        info = json.loads(f.attrs["info"])
    info["cache"] = str(path)
    omega, phi, phi0, numbers = arrays
    return ModalBasis(omega=omega, phi=phi, phi0=phi0, rigid_labels=labels,
                      mode_numbers=numbers, info=info)


def get_basis(model, *, n_modes=None, f_max=None, tol_eig=0.0, shift_hz=None,
              cache=True, cache_dir=None, progress=None) -> ModalBasis:
    """The modal basis of `model`, from the cache when it is there.

    Parameters
    ----------
    model : FEModel
    n_modes, f_max, tol_eig, shift_hz, progress
        As in `ModalBasis.compute`.
    cache : bool, optional
        Use (read and write) the cache.
    cache_dir : str or path-like, optional
        Cache location; default from `modalsuper.cache.cache_dir`.

    Returns
    -------
    ModalBasis
        ``info["cache_hit"]`` says whether it was read from disk.
    """
    kwargs = dict(n_modes=n_modes, f_max=f_max, tol_eig=tol_eig, shift_hz=shift_hz)
    if not cache:
        basis = ModalBasis.compute(model, progress=progress, **kwargs)
        basis.info["cache_hit"] = False
        return basis
    key = basis_key(model, **kwargs)
    path = _cache_root(cache_dir, sub="bases") / f"{key}.h5"
    if path.exists():
        try:
            basis = load_basis(path, key)
            basis.info["cache_hit"] = True
            log.info("modal basis read from %s", path)
            return basis
        except Exception as exc:  # any unreadable file is recomputed, never trusted
            warnings.warn(f"modal-basis cache file {path} is unusable ({exc}); recomputing",
                          CacheWarning, stacklevel=2)
    basis = ModalBasis.compute(model, progress=progress, **kwargs)
    basis.info["cache_hit"] = False
    try:
        save_basis(basis, path, key)
    except OSError as exc:
        warnings.warn(f"could not write the modal-basis cache {path}: {exc}", CacheWarning,
                      stacklevel=2)
    return basis
