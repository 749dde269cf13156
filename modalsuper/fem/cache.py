"""On-disk cache of assembled stiffness and mass matrices (`cached_model`).

Assembling K and M of the demo's horse (35k DOFs, P2) takes one to two
seconds, and a second run of the same body and material assembles the same
matrices again. `cached_model` stores them once per body, material and
assembler, as one ``.npz`` in the ``models`` sub-folder of
`modalsuper.cache.cache_dir`, and reads them back on the next call; every
other step of `FEModel.from_body` (the input and geometry checks, the locking
warning, the rigid insert) runs as it always does, so the model returned is
the one `FEModel.from_body` builds, with the same arrays.

Key: `modalsuper.cache.content_hash` of the body's points and cells, the
per-cell Lamé parameters and density, the curved-cell flags, the assembler,
the package version and `FORMAT_VERSION` (bump it when the assembly or the
file layout changes). Each file stores its key, version and a checksum of
every array (`content_hash`, by name): a damaged, truncated, forged or
misnamed file is reported with a `CacheWarning`, the matrices are assembled
again and the file replaced. An unusable cache location warns once and runs
uncached (`modalsuper.cache.usable_cache_dir`).

>>> import tempfile
>>> from modalsuper.fem.model import FEModel, Material
>>> from modalsuper.geometry.structured import box_mesh
>>> body, mat = box_mesh(1.0, 0.5, 0.5, n=2, order=2), Material(1e6, 0.3, 1e3)
>>> d = tempfile.mkdtemp()
>>> a = cached_model(body, mat, cache_dir=d)          # assembled and stored
>>> b = cached_model(body, mat, cache_dir=d)          # read back
>>> model_cache_hit(a), model_cache_hit(b)
(False, True)
>>> bool((a.K != b.K).nnz == 0 and (a.M != b.M).nnz == 0)
True
"""

from __future__ import annotations

import logging
import warnings
import zipfile

import numpy as np
import scipy.sparse as sp

from .. import __version__
from .. import cache as _cache
from ..errors import CacheWarning
from . import _assembly as asm
from .model import FEModel, _assemble, _prepare

__all__ = ["FORMAT_VERSION", "cached_model", "model_cache_key", "model_cache_hit"]

log = logging.getLogger(__name__)

#: Version of the stored layout and of the assembly it holds; part of every key.
FORMAT_VERSION = 1

_MATRICES = ("K", "M")
_PARTS = ("data", "indices", "indptr")


def model_cache_key(body, prep, assembler) -> str:
    """The cache key of the matrices of `body` with the checked inputs `prep` (`_prepare`)."""
    _, _, lam, mu, rho, curved = prep
    return _cache.content_hash("fe-model", FORMAT_VERSION, __version__, assembler,
                               body.points, body.cells, lam, mu, rho, curved)


def model_cache_hit(model) -> bool:
    """True when `model`'s matrices were read from the cache by `cached_model`."""
    return bool(model._cache.get("model_cache_hit", False))


def _checksum(arrays) -> str:
    return _cache.content_hash("fe-model-file", *(x for name in sorted(arrays)
                                                  for x in (name, arrays[name])))


def _arrays(key, K, M, moments):
    out = {"key": np.array(key), "format_version": np.array(FORMAT_VERSION),
           "shape": np.array(K.shape, dtype=np.int64)}
    for name, A in zip(_MATRICES, (K, M)):
        for part in _PARTS:
            out[f"{name}_{part}"] = getattr(A, part)
    if moments is not None:
        out["mass"], out["moment"] = moments
    out["checksum"] = np.array(_checksum(out))
    return out


def _read(path, key):
    """(K, M, moments) of a cache file, or raise ValueError saying what is wrong."""
    try:
        with np.load(path, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(f"unreadable ({type(exc).__name__}: {exc})") from None
    stored = str(arrays.pop("checksum", ""))
    if stored != _checksum(arrays):
        raise ValueError("its checksum does not match its contents")
    if int(arrays["format_version"]) != FORMAT_VERSION or str(arrays["key"]) != key:
        raise ValueError("it belongs to another key or version")
    shape = tuple(int(n) for n in arrays["shape"])
    K, M = (sp.csr_matrix(tuple(arrays[f"{name}_{part}"] for part in _PARTS), shape=shape)
            for name in _MATRICES)
    K.has_sorted_indices = M.has_sorted_indices = True
    moments = (arrays["mass"], arrays["moment"]) if "mass" in arrays else None
    return K, M, moments


def cached_model(body, material, *, constraint=None, assembler="numba", cache=True,
                 cache_dir=None) -> FEModel:
    """`FEModel.from_body`, with K and M read from the on-disk cache when stored before.

    Parameters
    ----------
    body, material, constraint, assembler
        As `FEModel.from_body`.
    cache : bool, optional
        False: assemble and do not store (exactly `FEModel.from_body`).
    cache_dir : path-like, optional
        The cache location (default `modalsuper.cache.cache_dir`); the files
        go to its ``models`` sub-folder.

    Returns
    -------
    FEModel
        `model_cache_hit` tells whether its matrices came from the cache.

    Raises
    ------
    As `FEModel.from_body` (the checks run before the cache is looked at).

    Warns
    -----
    CacheWarning
        A cache file that fails its checks (it is replaced), or an unusable
        cache location (once; the model is assembled without the cache).
    """
    if not cache:
        return FEModel.from_body(body, material, constraint=constraint, assembler=assembler)
    prep = _prepare(body, material, assembler)
    folder = _cache.usable_cache_dir(cache_dir, sub="models")
    if folder is None:
        return FEModel._finish(body, prep, *_assemble(body, prep, assembler), constraint,
                               assembler)
    key = model_cache_key(body, prep, assembler)
    path = folder / f"{key}.npz"
    hit = False
    if path.is_file():
        try:
            K, M, moments = _read(path, key)
            hit = True
        except ValueError as exc:
            warnings.warn(f"model cache file {path} is not usable ({exc}); assembling again "
                          "and replacing it", CacheWarning, stacklevel=2)
    if not hit:
        K, M = _assemble(body, prep, assembler)
        moments = None
        if constraint is not None:   # the insert's mass moments, stored with the matrices
            _, _, _, _, rho, curved = prep
            moments = asm.cell_mass_moments(body.points, body.cells, rho, curved)
        try:
            with _cache.atomic_path(path) as tmp:
                with open(tmp, "wb") as fh:
                    np.savez(fh, **_arrays(key, sp.csr_matrix(K), sp.csr_matrix(M), moments))
        except OSError as exc:
            warnings.warn(f"model cache file {path} could not be written ({exc}); the model "
                          "is not cached", CacheWarning, stacklevel=2)
    if constraint is not None and moments is None:   # stored by a call without an insert
        _, _, _, _, rho, curved = prep
        moments = asm.cell_mass_moments(body.points, body.cells, rho, curved)
    model = FEModel._finish(body, prep, K, M, constraint, assembler, moments=moments)
    model._cache["model_cache_hit"] = hit
    log.debug("model matrices %s (%s)", "read from the cache" if hit else "assembled", path)
    return model

