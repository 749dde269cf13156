"""On-disk cache of expensive results, keyed by a content hash.

Location, first that is set: the ``cache_dir`` argument of the caller, the
environment variable ``MODALSUPER_CACHE_DIR``, the user cache folder
(``$XDG_CACHE_HOME/modalsuper``, by default ``~/.cache/modalsuper``;
``%LOCALAPPDATA%\\modalsuper\\Cache`` on Windows; ``~/Library/Caches/modalsuper``
on macOS). Sub-folders: ``meshes/`` (built-in shapes), ``bases/`` (modal bases). Files are written atomically (a temporary file in the
same folder, then `os.replace`), so a reader never sees half a file.

Reliability (`usable_cache_dir`): a location that cannot be used (a regular
file, a path below a file, a folder that cannot be written) gives one
`CacheWarning` per process and location, and the caller computes without the
cache (or, for a folder that can be read but not written, reads and does not
store). Opening a cache folder removes the orphan ``*.tmp`` files a killed
writer left there once they are older than ``tolerances.CACHE_TMP_MAX_AGE_S``
(`purge_stale_tmp`); nothing else is ever removed.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from . import tolerances as tol
from .errors import CacheWarning

__all__ = ["cache_dir", "usable_cache_dir", "purge_stale_tmp", "content_hash", "atomic_path",
           "CacheWarning"]

ENV_VAR = "MODALSUPER_CACHE_DIR"


def cache_dir(path=None, *, sub: str = "") -> Path:
    """The cache folder (created if missing).

    Parameters
    ----------
    path : str or path-like, optional
        Explicit location; wins over the environment.
    sub : str, optional
        A sub-folder (``"meshes"``, ``"bases"``).
    """
    if path is None:
        path = os.environ.get(ENV_VAR)
    if path is None:
        path = _user_cache_dir()
    p = Path(path) / sub if sub else Path(path)
    p.mkdir(parents=True, exist_ok=True)
    return p


#: Locations already warned about in this process (one `CacheWarning` each).
_WARNED: set = set()


def _warn_once(where, message: str) -> None:
    key = str(where)
    if key not in _WARNED:
        _WARNED.add(key)
        warnings.warn(message, CacheWarning, stacklevel=3)


def _can_write(folder: Path) -> bool:
    """True when a file can be created and removed in `folder` (``os.access``, then a real try,
    which also covers root, for whom a folder's mode bits do not prevent writing)."""
    if not os.access(folder, os.W_OK | os.X_OK):
        return False
    try:
        fd, name = tempfile.mkstemp(prefix=".write-probe-", dir=folder)
        os.close(fd)
        os.unlink(name)
    except OSError:
        return False
    return True


def usable_cache_dir(path=None, *, sub: str = "", write: bool = True):
    """The cache folder if it can be used, else None after one `CacheWarning`.

    Like `cache_dir` (same location rules, created if missing), but a location
    that cannot be used does not raise: `MODALSUPER_CACHE_DIR` (or `path`) set
    to a regular file or to a path below a file, a folder that cannot be
    created, or (``write=True``) a folder in which no file can be written.
    Each such location is reported once per process; the caller then works
    uncached. Orphan temporary files are removed on the way (`purge_stale_tmp`).

    Parameters
    ----------
    path : str or path-like, optional
        Explicit location; wins over the environment.
    sub : str, optional
        A sub-folder (``"meshes"``, ``"bases"``, ``"contact"``).
    write : bool, optional
        Also require that files can be written there (False: reading is enough).

    Returns
    -------
    pathlib.Path or None

    Examples
    --------
    >>> import tempfile, pathlib, warnings
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> usable_cache_dir(d, sub="bases") == d / "bases"
    True
    >>> (d / "file").write_text("not a folder")
    12
    >>> with warnings.catch_warnings(record=True) as w:
    ...     warnings.simplefilter("always")
    ...     print(usable_cache_dir(d / "file", sub="bases"), len(w))
    None 1
    """
    try:
        folder = cache_dir(path, sub=sub)
    except OSError as exc:
        root = Path(path) if path is not None else Path(os.environ.get(ENV_VAR) or _user_cache_dir())
        _warn_once(root, f"the modalsuper cache location {root} is unusable "
                   f"({type(exc).__name__}: {exc}); computing without the cache (set "
                   f"{ENV_VAR} to a writable folder)")
        return None
    if not folder.is_dir():  # pragma: no cover - mkdir(exist_ok) raises for a file
        return None
    purge_stale_tmp(folder)
    if write and not _can_write(folder):
        _warn_once(folder, f"the modalsuper cache folder {folder} is not writable; results "
                   f"are computed but not stored (set {ENV_VAR} to a writable folder)")
        return None
    return folder


def purge_stale_tmp(folder, max_age_s=None) -> list:
    """Remove the orphan ``*.tmp`` files of `folder` older than `max_age_s`.

    A write killed between `atomic_path`'s temporary file and its rename
    leaves ``<name>.<random>.tmp`` behind. Only regular files (not links, not
    folders) directly in `folder` whose name ends in ``.tmp`` and whose last
    modification is older than `max_age_s` are removed; a concurrent writer's
    temporary is younger. Errors (a file gone meanwhile, no permission) are
    ignored.

    Parameters
    ----------
    folder : str or path-like
    max_age_s : float, optional
        Age in seconds; default ``tolerances.CACHE_TMP_MAX_AGE_S`` (one day).

    Returns
    -------
    list of pathlib.Path
        The files removed.
    """
    limit = time.time() - (tol.CACHE_TMP_MAX_AGE_S if max_age_s is None else float(max_age_s))
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        try:
            if (entry.name.endswith(".tmp") and entry.is_file(follow_symlinks=False)
                    and entry.stat(follow_symlinks=False).st_mtime < limit):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            continue
    return removed


def _user_cache_dir() -> Path:
    """The platform's user cache folder for modalsuper."""
    home = Path.home()
    if sys.platform.startswith("win"):
        return Path(os.environ.get("LOCALAPPDATA", home / "AppData" / "Local")) / "modalsuper" / "Cache"
    if sys.platform == "darwin":
        return home / "Library" / "Caches" / "modalsuper"
    return Path(os.environ.get("XDG_CACHE_HOME") or home / ".cache") / "modalsuper"


def content_hash(*parts) -> str:
    """SHA-256 (hex, 32 characters) of arrays, numbers, strings and JSON-able values.

    Arrays contribute their dtype, shape and bytes (C order), also inside
    lists and dicts (there through the SHA-256 of their bytes, never their
    ``repr``, which numpy abbreviates above 1000 elements), so the same values
    always give the same key and any change of a value changes it.

    >>> import numpy as np
    >>> a = np.zeros(5000)
    >>> b = a.copy(); b[2500] = 1.0
    >>> content_hash([a]) != content_hash([b]), content_hash(a) != content_hash(b)
    (True, True)
    """
    h = hashlib.sha256()
    for part in parts:
        if isinstance(part, np.ndarray):
            a = np.ascontiguousarray(part)
            h.update(f"nd:{a.dtype.str}:{a.shape}".encode())
            h.update(a.tobytes())
        else:
            h.update(json.dumps(part, sort_keys=True, default=_json_part).encode())
        h.update(b"\x00")
    return h.hexdigest()[:32]


def _json_part(x):
    """JSON stand-in of a value json cannot encode: an array by its dtype, shape and digest."""
    if isinstance(x, np.ndarray):
        a = np.ascontiguousarray(x)
        return {"nd": a.dtype.str, "shape": list(a.shape),
                "sha256": hashlib.sha256(a.tobytes()).hexdigest()}
    if isinstance(x, np.generic):
        return x.item()
    return repr(x)


class atomic_path:
    """Context manager giving a temporary path that replaces `target` on success.

    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_path(d / "x.txt") as tmp:
    ...     _ = tmp.write_text("ok")
    >>> (d / "x.txt").read_text()
    'ok'
    """

    def __init__(self, target):
        self.target = Path(target)

    def __enter__(self) -> Path:
        self.target.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=self.target.name + ".", suffix=".tmp",
                                    dir=self.target.parent)
        os.close(fd)
        self.tmp = Path(name)
        return self.tmp

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            os.chmod(self.tmp, 0o644)  # mkstemp makes 0600; a shared cache should be readable
            os.replace(self.tmp, self.target)
        else:
            self.tmp.unlink(missing_ok=True)
        return False
