"""On-disk cache of meshed built-in shapes.

A mesh is stored as one ``.npz`` file named by the SHA-256 of everything that
determines it: the shape's name, all its parameters (exact float reprs), the
mesh size and order, the gmsh version and `FORMAT_VERSION`. Bump
`FORMAT_VERSION` whenever the geometry code or the stored layout changes, so
old files are never read as if they were current.

Each file also stores its key, the shape's name and parameters (``meta``),
`FORMAT_VERSION` and a checksum (`modalsuper.cache.content_hash` of every
other array, by name: points, cells, regions, landmarks, node sets, key, meta,
format version). A file whose arrays, key or metadata were changed, a file
copied under another key's name and a truncated file are all detected on
reading.

Location: the ``meshes`` sub-folder of `modalsuper.cache.cache_dir`. Files
are written atomically (`modalsuper.cache.atomic_path`); a file that cannot be
read back or fails its checks is reported with a `CacheWarning` and the mesh is
rebuilt and the file replaced.
"""

from __future__ import annotations

import hashlib
import json
import logging
import warnings
from pathlib import Path
from typing import Callable

import numpy as np

from ... import cache as _cache
from ..body import Body
from ..validate import check_body
from ...errors import CacheWarning, InputError

__all__ = ["FORMAT_VERSION", "cache_dir", "cache_key", "cached_body", "save_body", "load_body"]

log = logging.getLogger(__name__)

#: Version of the geometry code and file layout; part of every cache key, so a file of
#: another version is never read (3: the file stores its key and a checksum).
FORMAT_VERSION = 3

#: Arrays of a cache file that are not part of the body.
_KEY, _META, _VERSION, _CHECKSUM = "key", "meta", "format_version", "checksum"


def cache_dir() -> Path:
    """The folder holding cached shape meshes: `modalsuper.cache.cache_dir` + ``meshes``."""
    return _cache.cache_dir(sub="meshes")


def cache_key(kind: str, params: dict, gmsh_version: str) -> str:
    """SHA-256 hex digest naming the mesh of shape `kind` with `params`.

    Parameters
    ----------
    kind : str
        Shape name, for example ``"horse"``.
    params : dict
        Every parameter that changes the mesh; values must be JSON-serialisable
        (floats are written with their exact repr).
    gmsh_version : str
        The gmsh version that meshes.

    Returns
    -------
    str
        64 hexadecimal characters.
    """
    payload = {"kind": kind, "params": params, "gmsh": gmsh_version, "format": FORMAT_VERSION}
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _checksum(arrays) -> str:
    """`modalsuper.cache.content_hash` of every array of a cache file but the checksum, by name."""
    parts = ["mesh-cache"]
    for name in sorted(arrays):
        if name != _CHECKSUM:
            parts += [name, np.asarray(arrays[name])]
    return _cache.content_hash(*parts)


def save_body(path: Path, body: Body, meta: str = "", key: str = "") -> None:
    """Write `body` to `path` (``.npz``) atomically, with its key, metadata and checksum.

    Parameters
    ----------
    path : Path
        The ``.npz`` file to write (replaced atomically, `modalsuper.cache.atomic_path`).
    body : Body
        The mesh to store.
    meta : str
        The shape's name and parameters (JSON), checked by `load_body`.
    key : str
        The `cache_key` the file is stored under, checked by `load_body`.
    """
    arrays = {"points": body.points, "cells": body.cells, _META: np.array(meta),
              _KEY: np.array(key), _VERSION: np.array(FORMAT_VERSION)}
    for prefix, mapping in (("region", body.regions), ("landmark", body.landmarks),
                            ("node_set", body.node_sets)):
        for name, value in mapping.items():
            arrays[f"{prefix}/{name}"] = value
    arrays[_CHECKSUM] = np.array(_checksum(arrays))
    with _cache.atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)


def load_body(path: Path, meta: str = "", key: str = "") -> Body:
    """Read a `Body` written by `save_body`, check its file and the body (`check_body`).

    Parameters
    ----------
    path : Path
        A ``.npz`` file written by `save_body`.
    meta : str
        The metadata the caller expects (the shape's name and parameters).
    key : str
        The `cache_key` the caller expects.

    Returns
    -------
    Body

    Raises
    ------
    InputError
        The file is of another format version or another key, fails its checksum
        (an edited array, key or metadata, an added or missing array) or holds other
        parameters.
    Exception
        Any error of reading (a truncated or damaged file) or of `check_body`: the
        caller treats every error as a corrupted file.
    """
    with np.load(path, allow_pickle=False) as z:
        arrays = {name: z[name] for name in z.files}
    if _VERSION not in arrays or int(arrays[_VERSION]) != FORMAT_VERSION:
        got = arrays[_VERSION].item() if _VERSION in arrays else None
        raise InputError(f"format version {got!r} != {FORMAT_VERSION}")
    if str(arrays.get(_KEY, "")) != key:
        raise InputError(f"the file holds the mesh for key {str(arrays.get(_KEY))!r}, "
                         f"not {key!r}")
    if _CHECKSUM not in arrays or str(arrays[_CHECKSUM]) != _checksum(arrays):
        raise InputError("checksum mismatch: the stored arrays, key or metadata are "
                         "corrupted or were edited")
    if str(arrays[_META]) != meta:
        raise InputError(f"the stored parameters do not match the file name: "
                         f"{str(arrays[_META])!r}, expected {meta!r}")
    groups = {"region": {}, "landmark": {}, "node_set": {}}
    for name, value in arrays.items():
        prefix, _, rest = name.partition("/")
        if rest:
            groups[prefix][rest] = value
    body = Body(arrays["points"], arrays["cells"], regions=groups["region"],
                landmarks=groups["landmark"], node_sets=groups["node_set"])
    return check_body(body)


def cached_body(kind: str, params: dict, build: Callable[[], Body], *, cache: bool,
                gmsh_version: Callable[[], str]) -> Body:
    """Return the cached mesh of (`kind`, `params`) or build, store and return it.

    Parameters
    ----------
    kind : str
        Shape name.
    params : dict
        All parameters that determine the mesh (JSON-serialisable).
    build : callable
        ``build() -> Body``, run on a cache miss (or with ``cache=False``).
    cache : bool
        False: always build, never read or write files.
    gmsh_version : callable
        Returns the gmsh version string (only called when caching).

    Returns
    -------
    Body
    """
    if not cache:
        return build()
    meta = json.dumps({"kind": kind, "params": params}, sort_keys=True)
    folder = _cache.usable_cache_dir(sub="meshes", write=False)
    if folder is None:  # an unusable cache location: warned once, meshed without the cache
        return build()
    key = cache_key(kind, params, gmsh_version())
    path = folder / f"{kind}-{key}.npz"
    if path.exists():
        try:
            body = load_body(path, meta, key)
            log.debug("mesh cache hit: %s", path)
            return body
        except Exception as exc:  # noqa: BLE001 - any unreadable file is remeshed
            warnings.warn(
                f"cached mesh {path} is unreadable or corrupted ({type(exc).__name__}: {exc}); "
                "remeshing and overwriting it",
                CacheWarning,
                stacklevel=3,
            )
    body = build()
    try:
        save_body(path, body, meta, key)
    except OSError as exc:
        warnings.warn(f"could not write the mesh cache file {path}: {exc}", CacheWarning,
                      stacklevel=3)
    return body
