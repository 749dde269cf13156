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
``n_modes`` or ``f_max``, the solver tolerance and shift, the solver's name
when it is not the serial one (``"slepc"``), and `FORMAT_VERSION`. The checksum (attribute ``checksum``) hashes every dataset
of the file (name, dtype, shape, bytes, its attributes) and every other file
attribute (format version, key, rigid labels, info, and any attribute added
later), so a file that was truncated, corrupted, edited, extended or written
for another key is detected: it is reported with a `CacheWarning`, the basis
is recomputed and the file replaced. A file of an older `FORMAT_VERSION` is
recomputed and replaced quietly (an upgrade, not damage). An unusable cache
location (`modalsuper.cache.usable_cache_dir`) gives one `CacheWarning` and the
basis is computed without the cache.
"""

from __future__ import annotations

import json
import logging
import warnings

import numpy as np

from ..cache import atomic_path, content_hash, usable_cache_dir
from .basis import ModalBasis
from ..errors import CacheWarning, InputError

__all__ = ["get_basis", "basis_key", "save_basis", "load_basis", "model_fingerprint",
           "FORMAT_VERSION", "CacheWarning"]

log = logging.getLogger(__name__)

#: Bump when the stored layout or the meaning of a stored value changes
#: (2: the checksum covers the attributes, the key the insert's cells; 3: the
#: checksum covers every dataset and every attribute, by name, not a fixed list).
FORMAT_VERSION = 3


class _OlderFormat(Exception):
    """A cache file of an older FORMAT_VERSION: recomputed quietly."""


def basis_key(model, *, n_modes=None, f_max=None, tol_eig=0.0, shift_hz=None,
              solver="serial") -> str:
    """Content hash of everything that determines the modal basis of `model`.

    A solver other than ``"serial"`` (``"slepc"``) adds its name to the hashed
    parts; the serial key is unchanged.
    """
    parts = [{"n_modes": None if n_modes is None else int(n_modes),
              "f_max": None if f_max is None else float(f_max),
              "tol_eig": float(tol_eig), "shift_hz": None if shift_hz is None else float(shift_hz)}]
    if solver != "serial":
        parts.append({"solver": str(solver)})
    return content_hash(
        "modal-basis", FORMAT_VERSION,
        model.body.points, model.body.cells,
        model_fingerprint(model),
        *parts,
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


_DATASETS = ("omega", "phi", "phi0", "mode_numbers")


def _attr_part(value):
    """An HDF5 attribute value as a hashable part (numpy scalars as Python values)."""
    if isinstance(value, bytes):
        return value.decode("utf-8", "surrogateescape")
    if isinstance(value, np.ndarray):
        return value
    if isinstance(value, np.generic):
        return [type(value).__name__, value.item()]
    return [type(value).__name__, value]


def _checksum(f) -> str:
    """Hash of every dataset (name, dtype, shape, bytes, attributes) and every file attribute
    but ``checksum`` itself, in name order, of the open HDF5 file `f`."""
    parts = []
    for name in sorted(f.keys()):
        ds = f[name]
        parts += ["dataset", name, np.asarray(ds)]
        parts += [["attr", a, _attr_part(ds.attrs[a])] for a in sorted(ds.attrs)]
    for a in sorted(f.attrs):
        if a != "checksum":
            parts.append(["attr", a, _attr_part(f.attrs[a])])
    return content_hash(*parts)


def save_basis(basis: ModalBasis, path, key: str) -> None:
    """Write `basis` atomically to the HDF5 file `path` under `key`.

    Parameters
    ----------
    basis : ModalBasis
    path : str or path-like
        The ``.h5`` file to write (replaced atomically).
    key : str
        The `basis_key` it is stored under (an attribute, covered by the checksum).
    """
    import h5py

    arrays = [basis.omega, basis.phi, basis.phi0, basis.mode_numbers]
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            for name, a in zip(_DATASETS, arrays):
                f.create_dataset(name, data=a)
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["key"] = key
            f.attrs["rigid_labels"] = json.dumps(list(basis.rigid_labels))
            f.attrs["info"] = json.dumps(basis.info, default=repr)
            f.attrs["checksum"] = _checksum(f)


def load_basis(path, key: str) -> ModalBasis:
    """Read a basis written by `save_basis`.

    Parameters
    ----------
    path : str or path-like
    key : str
        The key the caller expects (`basis_key`).

    Returns
    -------
    ModalBasis
        ``info["cache"]`` is `path`.

    Raises
    ------
    InputError
        The file is of another key, fails its checksum (an edited array or
        attribute, an added or missing dataset) or lacks a part.
    """
    import h5py

    with h5py.File(path, "r") as f:
        version = int(f.attrs["format_version"])
        if version < FORMAT_VERSION:
            raise _OlderFormat(f"format version {version} < {FORMAT_VERSION}")
        if version != FORMAT_VERSION:
            raise InputError(f"format version {version} != {FORMAT_VERSION}")
        if f.attrs["key"] != key:
            raise InputError(f"the file holds the basis for key {f.attrs['key']}, not {key}")
        if "checksum" not in f.attrs or _checksum(f) != f.attrs["checksum"]:
            raise InputError("checksum mismatch: the stored arrays or attributes are corrupted "
                             "or were edited")
        arrays = [np.asarray(f[name]) for name in _DATASETS]
        labels = tuple(json.loads(f.attrs["rigid_labels"]))
        info = json.loads(f.attrs["info"])
    info["cache"] = str(path)
    omega, phi, phi0, numbers = arrays
    return ModalBasis(omega=omega, phi=phi, phi0=phi0, rigid_labels=labels,
                      mode_numbers=numbers, info=info)


def get_basis(model, *, n_modes=None, f_max=None, tol_eig=0.0, shift_hz=None,
              cache=True, cache_dir=None, progress=None, solver="serial") -> ModalBasis:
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
    solver : {"serial", "slepc"}, optional
        As in `ModalBasis.compute`; part of the key when not ``"serial"``.
        With ``"slepc"`` under MPI every rank calls this, rank 0 writes the file.

    Returns
    -------
    ModalBasis or None
        ``info["cache_hit"]`` says whether it was read from disk. None on the
        MPI ranks other than 0 of a SLEPc solve (a cache hit is read by all).
    """
    kwargs = dict(n_modes=n_modes, f_max=f_max, tol_eig=tol_eig, shift_hz=shift_hz)

    def compute():
        basis = ModalBasis.compute(model, progress=progress, solver=solver, **kwargs)
        if basis is not None:
            basis.info["cache_hit"] = False
        return basis

    if not cache:
        return compute()
    folder = usable_cache_dir(cache_dir, sub="bases", write=False)
    if folder is None:  # an unusable location: warned once, computed without the cache
        return compute()
    key = basis_key(model, solver=solver, **kwargs)
    path = folder / f"{key}.h5"
    if path.exists():
        try:
            basis = load_basis(path, key)
            basis.info["cache_hit"] = True
            log.info("modal basis read from %s", path)
            return basis
        except _OlderFormat as exc:  # an upgrade: recompute and replace, no warning
            log.info("modal-basis cache file %s is of an older format (%s); recomputing",
                     path, exc)
        except Exception as exc:  # any unreadable file is recomputed, never trusted
            warnings.warn(f"modal-basis cache file {path} is unusable ({exc}); recomputing",
                          CacheWarning, stacklevel=2)
    basis = compute()
    if basis is None:  # an MPI rank other than 0: rank 0 holds the basis and writes it
        return None
    if usable_cache_dir(cache_dir, sub="bases", write=True) is None:
        return basis  # a read-only cache folder: warned once, not stored
    try:
        save_basis(basis, path, key)
    except OSError as exc:
        warnings.warn(f"could not write the modal-basis cache {path}: {exc}", CacheWarning,
                      stacklevel=2)
    return basis
