"""Output files that cannot lie: safe file names, atomic writes and the run manifest.

A run writes its files through a `RunOutput`. Each file is first written
under a temporary name in a hidden staging folder inside the output folder
(same file system, so the final `os.replace` is atomic); only when every file
is complete are they renamed into place, the files of the earlier run that
this run did not write are removed, and the manifest ``run.json`` is written
last. So:

- a folder with a ``run.json`` holds exactly the files it lists (names, sizes,
  SHA-256), written by the run it describes (scene text, package version,
  start and end time, UTC);
- an interrupted run leaves no manifest and no partial file under a final
  name (the earlier run's manifest is removed when the new run starts, so its
  old files no longer look current either);
- only files listed in an earlier manifest, and only while their content
  still has the checksum listed there, are ever removed: a user's own file in
  the folder survives.

The list of an earlier run's files survives an interruption in a hidden
``.run.pending.json``, so the next complete run still cleans them up.

`atomic_path` (the one mechanism of the package, shared with the caches and
`modalsuper.report.hdf5.write_h5`) writes one file atomically outside a run.

>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> with RunOutput(d, scene_text="# a scene") as out:
...     with out.file("a.txt") as tmp:
...         _ = tmp.write_text("first")
>>> sorted(p.name for p in d.iterdir()), read_manifest(d)["files"]["a.txt"]["size"]
(['a.txt', 'run.json'], 5)
>>> with RunOutput(d) as out:
...     with out.file("b.txt") as tmp:
...         _ = tmp.write_text("second")
>>> sorted(p.name for p in d.iterdir()), out.removed
(['b.txt', 'run.json'], ('a.txt',))
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import shutil
import tempfile
import warnings
from contextlib import contextmanager
from pathlib import Path

from ..cache import atomic_path
from ..errors import InputError, ModalsuperWarning

__all__ = ["atomic_path", "atomic_write_text", "check_file_name", "check_file_names",
           "check_relative_path",
           "check_output_dir", "check_run_output", "sha256_file", "read_manifest",
           "verify_run", "RunOutput", "OutputWarning", "MANIFEST", "MANIFEST_FORMAT"]

#: The manifest's file name; written last by every run.
MANIFEST = "run.json"

#: The ``format`` entry of a manifest (a ``run.json`` without it is not ours).
MANIFEST_FORMAT = "modalsuper-run/1"

#: The earlier runs' files still to be cleaned up, kept across an interruption.
PENDING = ".run.pending.json"

#: Prefix of the hidden staging folder of a run in progress.
STAGING_PREFIX = ".modalsuper-staging-"

#: Device names Windows reserves, with or without an extension (case-insensitive).
RESERVED_NAMES = frozenset(
    ["con", "prn", "aux", "nul"] + [f"com{i}" for i in range(1, 10)]
    + [f"lpt{i}" for i in range(1, 10)])

#: Longest name (UTF-8 bytes) left for a sensor or output name: file systems
#: allow 255, and the suffixes (``.csv``, a temporary name) need the rest.
MAX_NAME_BYTES = 200


class OutputWarning(ModalsuperWarning):
    """An earlier run's file was kept because it changed since that run wrote it."""


def check_file_name(name, what="name") -> str:
    """`name` if it can be a file name on every platform and an HDF5 name, else an InputError.

    Refused: a non-string or empty name, ``"."`` and ``".."``, a ``/``, a
    ``\\``, a NUL or another control character, a leading or trailing space
    or a trailing dot (Windows drops them), a reserved device name (``CON``,
    ``NUL``, ``COM1``, ... also with an extension) and a name longer than
    `MAX_NAME_BYTES` bytes.

    Parameters
    ----------
    name : str
    what : str, optional
        What the name is, for the message (``"sensor name"``).

    Returns
    -------
    str

    Raises
    ------
    InputError

    Examples
    --------
    >>> check_file_name("left_ear")
    'left_ear'
    >>> check_file_name("a/b", "sensor name")
    Traceback (most recent call last):
    ...
    modalsuper.errors.InputError: sensor name 'a/b' cannot be a file or HDF5 name: it contains '/'; use letters, digits, '_', '-' or '.'
    """
    hint = "use letters, digits, '_', '-' or '.'"
    if not isinstance(name, str) or not name:
        raise InputError(f"{what} {name!r} cannot be a file or HDF5 name: it must be a "
                         f"non-empty string; {hint}")

    def bad(reason):
        return InputError(f"{what} {name!r} cannot be a file or HDF5 name: {reason}; {hint}")

    if name in (".", ".."):
        raise bad("it is a folder reference")
    for ch in ("/", "\\", "\0"):
        if ch in name:
            raise bad(f"it contains {ch!r}")
    ctrl = [c for c in name if ord(c) < 32 or ord(c) == 127]
    if ctrl:
        raise bad(f"it contains the control character {ctrl[0]!r}")
    if name != name.strip() or name.endswith("."):
        raise bad("it starts or ends with a space, or ends with a dot")
    if name.split(".")[0].lower() in RESERVED_NAMES:
        raise bad("it is a reserved device name on Windows")
    if len(name.encode("utf-8")) > MAX_NAME_BYTES:
        raise bad(f"it is longer than {MAX_NAME_BYTES} bytes")
    return name


def check_relative_path(name, what="output file") -> str:
    """`name` if it is a relative path of `check_file_name` components (``figures/a.png``).

    The separator is ``/``; no component may be empty, ``.`` or ``..``, so the
    path never leaves the folder it is relative to.

    Parameters
    ----------
    name : str
    what : str, optional

    Returns
    -------
    str

    Raises
    ------
    InputError

    Examples
    --------
    >>> check_relative_path("figures/nose_signal.png")
    'figures/nose_signal.png'
    >>> check_relative_path("../x.png")
    Traceback (most recent call last):
    ...
    modalsuper.errors.InputError: output file '../x.png' cannot be a file or HDF5 name: it is a folder reference; use letters, digits, '_', '-' or '.'
    """
    if not isinstance(name, str) or not name:
        return check_file_name(name, what)
    for part in name.split("/"):
        try:
            check_file_name(part, what)
        except InputError as exc:
            raise InputError(str(exc).replace(repr(part), repr(name), 1)) from None
    return name


def check_file_names(names, what="name") -> tuple:
    """Every name checked by `check_file_name`, and no two equal ignoring case.

    Two names that differ only in case are one file on Windows and macOS.

    Parameters
    ----------
    names : sequence of str
    what : str, optional

    Returns
    -------
    tuple of str

    Raises
    ------
    InputError

    Examples
    --------
    >>> check_file_names(["tip", "Tip"], "sensor name")
    Traceback (most recent call last):
    ...
    modalsuper.errors.InputError: sensor names 'tip' and 'Tip' are one file name on Windows and macOS (names must differ in more than case)
    """
    seen = {}
    for n in names:
        check_file_name(n, what)
        key = n.casefold()
        if key in seen:
            raise InputError(f"{what}s {seen[key]!r} and {n!r} are one file name on Windows and "
                             "macOS (names must differ in more than case)")
        seen[key] = n
    return tuple(names)


def check_output_dir(path, what="--out") -> Path:
    """`path` as a folder that exists (created if missing) and can be written to.

    Parameters
    ----------
    path : path-like
    what : str, optional
        The parameter that named the folder, for the message.

    Returns
    -------
    Path

    Raises
    ------
    InputError
        The folder cannot be created or written to (the reason from the OS).
    """
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise InputError(f"{what} {str(out)!r} is not a writable folder "
                         f"({exc.strerror or type(exc).__name__})") from None
    return out


def check_run_output(path, names=(), what="--out") -> Path:
    """Everything about an output folder that can go wrong, checked before a run.

    The folder is writable (`check_output_dir`), each name in `names` is a
    valid file name and not an existing folder there, and a ``run.json``
    already in it is a modalsuper manifest (a foreign ``run.json`` would be
    overwritten: refused).

    Parameters
    ----------
    path : path-like
    names : sequence of str, optional
        The file names the run will write.
    what : str, optional

    Returns
    -------
    Path

    Raises
    ------
    InputError
    """
    out = check_output_dir(path, what)
    for n in check_file_names(list(names), "output file"):
        if (out / n).is_dir():
            raise InputError(f"{what} {str(out)!r}: the output file {n!r} exists as a folder; "
                             "remove it or choose another folder")
    _previous_manifest(out, what)
    return out


def sha256_file(path) -> str:
    """The SHA-256 of a file's bytes, hex.

    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x"
    >>> _ = p.write_bytes(b"abc")
    >>> sha256_file(p)[:16]
    'ba7816bf8f01cfea'
    """
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def atomic_write_text(path, text: str) -> Path:
    """Write `text` (UTF-8) to `path` atomically (`atomic_path`).

    >>> import tempfile, pathlib
    >>> p = atomic_write_text(pathlib.Path(tempfile.mkdtemp()) / "a.json", "{}")
    >>> p.read_text()
    '{}'
    """
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


def read_manifest(path):
    """The manifest (dict) of the run in folder `path`, or None when it has none.

    Raises
    ------
    InputError
        ``run.json`` exists but is not a modalsuper manifest.
    """
    return _previous_manifest(Path(path), "folder")


def verify_run(path) -> dict:
    """Check the files of a run's folder against its manifest.

    Parameters
    ----------
    path : path-like
        The output folder.

    Returns
    -------
    dict
        File name -> ``"ok"``, ``"missing"`` or ``"changed"`` (size or
        SHA-256 differ); empty when the folder has no manifest.
    """
    out = Path(path)
    man = read_manifest(out) or {"files": {}}
    status = {}
    for name, entry in man["files"].items():
        p = out / name
        if not p.is_file():
            status[name] = "missing"
        elif p.stat().st_size != entry["size"] or sha256_file(p) != entry["sha256"]:
            status[name] = "changed"
        else:
            status[name] = "ok"
    return status


def _previous_manifest(out: Path, what: str):
    p = out / MANIFEST
    if not p.exists():
        return None
    try:
        man = json.loads(p.read_text(encoding="utf-8"))
        ok = (isinstance(man, dict) and man.get("format") == MANIFEST_FORMAT
              and isinstance(man.get("files"), dict))
    except (OSError, UnicodeDecodeError, ValueError):
        ok = False
    if not ok:
        raise InputError(f"{what} {str(out)!r} holds a {MANIFEST} that is not a modalsuper run "
                         f"manifest (format {MANIFEST_FORMAT!r}); a run would overwrite it: move "
                         "it or choose another folder")
    return man


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds")


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("modalsuper")
    except Exception:  # not installed as a distribution: the package's own string
        import modalsuper

        return modalsuper.__version__


class RunOutput:
    """The files of one run: staged, renamed into place together, manifest last.

    Use as a context manager. `file` and `folder` give temporary paths inside
    a hidden staging folder; when the ``with`` block ends without an
    exception, every staged file is renamed into place, the earlier run's
    files that this run did not write are removed (`removed`; only those its
    manifest lists with an unchanged SHA-256, others are kept with an
    `OutputWarning`), and ``run.json`` is written. On an exception the staged
    files are deleted and no manifest is written.

    Parameters
    ----------
    out_dir : path-like
        The output folder (created if missing).
    scene_text : str, optional
        The scene as the user gave it (stored in the manifest).
    info : dict, optional
        JSON-able extra entries of the manifest (under ``"info"``).
    started : str, optional
        When the run started (ISO 8601, UTC); default when the writing starts.

    Attributes
    ----------
    path : Path
        The output folder.
    files : dict
        After a complete run: name -> ``{"size", "sha256"}``.
    removed : tuple of str
        After a complete run: the earlier run's files removed.
    """

    def __init__(self, out_dir, *, scene_text: str = "", info=None, started=None):
        self.path = Path(out_dir)
        self.started = started
        self.scene_text = scene_text
        self.info = dict(info or {})
        self.files = {}
        self.removed = ()
        self._staged = {}

    # -- entering: remember the earlier run, then make it look not current ------------
    def __enter__(self) -> "RunOutput":
        out = check_run_output(self.path)
        self.started = self.started or _now()
        previous, leftover = {}, None  # name -> the checksums an earlier run gave it

        def add(name, sha):
            if isinstance(name, str) and isinstance(sha, str) and sha not in previous.get(name, []):
                previous.setdefault(name, []).append(sha)

        pending = self._read_pending()
        if pending is not None:
            for name, shas in dict(pending.get("previous", {})).items():
                for sha in shas if isinstance(shas, list) else ():
                    add(name, sha)
            for name, sha in dict(pending.get("written", {})).items():
                add(name, sha)
            leftover = pending.get("staging")
        man = _previous_manifest(out, "--out")
        if man is not None:
            for name, entry in man["files"].items():
                add(name, entry.get("sha256") if isinstance(entry, dict) else None)
        if leftover:  # the staging folder of an interrupted run, named by its own pending file
            self._remove_staging(leftover)
        self._previous = previous
        self._staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=out))
        self._write_pending({"previous": previous, "staging": self._staging.name})
        (out / MANIFEST).unlink(missing_ok=True)
        return self

    @contextmanager
    def file(self, name):
        """A temporary path for the output file `name`, staged when the block succeeds.

        Parameters
        ----------
        name : str
            A file name (`check_file_name`), or a relative path of such names
            (`check_relative_path`: ``figures/a.png``).

        Yields
        ------
        Path
        """
        self._claim(name)
        root = Path(tempfile.mkdtemp(prefix="file-", dir=self._staging))
        tmp = root / name
        tmp.parent.mkdir(parents=True, exist_ok=True)
        try:
            yield tmp
            if not tmp.is_file():
                raise InputError(f"output file {name!r} was not written")
        except BaseException:
            shutil.rmtree(root, ignore_errors=True)
            raise
        self._staged[name] = tmp

    @contextmanager
    def folder(self):
        """A temporary folder; every regular file left in it is staged under its name.

        For writers that write several files into a folder
        (`modalsuper.sensors.Signals.to_csv`).

        Yields
        ------
        Path
        """
        tmp = Path(tempfile.mkdtemp(prefix="folder-", dir=self._staging))
        try:
            yield tmp
            for p in sorted(tmp.iterdir()):
                if p.is_file() and not p.is_symlink():
                    self._claim(p.name)
                    self._staged[p.name] = p
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise

    @contextmanager
    def tree(self):
        """A temporary folder; every regular file below it is staged under its relative path.

        For writers of several files in sub-folders (the demo's ``figures/``,
        a ParaView series' frame folder): ``<tree>/figures/a.png`` becomes
        ``figures/a.png`` of the output folder. Symbolic links are not staged.

        Yields
        ------
        Path
        """
        tmp = Path(tempfile.mkdtemp(prefix="tree-", dir=self._staging))
        try:
            yield tmp
            for p in sorted(tmp.rglob("*")):
                if p.is_file() and not p.is_symlink():
                    name = p.relative_to(tmp).as_posix()
                    self._claim(name)
                    self._staged[name] = p
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise

    # -- leaving: rename, clean up, manifest -------------------------------------------
    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            self._remove_staging(self._staging.name)
            return False
        try:
            self._commit()
        finally:
            self._remove_staging(self._staging.name)
        return False

    def _commit(self):
        out = self.path
        files = {n: {"size": p.stat().st_size, "sha256": sha256_file(p)}
                 for n, p in self._staged.items()}
        # an interruption from here on leaves no manifest; the next run still knows every file
        self._write_pending({"previous": self._previous, "staging": self._staging.name,
                             "written": {n: e["sha256"] for n, e in files.items()}})
        for n, p in self._staged.items():
            os.chmod(p, 0o644)
            target = out / n
            if "/" in n:
                _safe_parent(out, n).mkdir(parents=True, exist_ok=True)
            os.replace(p, target)
        self.files = files
        self.removed = tuple(self._remove_stale())
        self.ended = _now()
        manifest = {"format": MANIFEST_FORMAT, "package": "modalsuper", "version": _version(),
                    "started": self.started, "ended": self.ended, "files": files,
                    "removed": list(self.removed), "scene": self.scene_text, "info": self.info}
        atomic_write_text(out / MANIFEST, json.dumps(manifest, indent=1) + "\n")
        (out / PENDING).unlink(missing_ok=True)

    def _remove_stale(self):
        for name, shas in sorted(self._previous.items()):
            if name in self.files or name == MANIFEST:
                continue
            try:
                check_relative_path(name)
                _safe_parent(self.path, name)
            except InputError:  # not a plain relative name: never follow it out of the folder
                continue
            p = self.path / name
            if p.is_symlink() or not p.is_file():
                continue
            if sha256_file(p) not in shas:
                warnings.warn(f"{p} was written by an earlier run but has changed since; kept",
                              OutputWarning, stacklevel=3)
                continue
            p.unlink()
            _prune_empty(self.path, p.parent)
            yield name

    # -- helpers ----------------------------------------------------------------------
    def _claim(self, name):
        check_relative_path(name, "output file")
        _safe_parent(self.path, name)
        if name in (MANIFEST, PENDING):
            raise InputError(f"output file {name!r} is reserved for the run manifest")
        if name in self._staged:
            raise InputError(f"output file {name!r} is written twice in one run")

    def _read_pending(self):
        p = self.path / PENDING
        try:
            d = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError):
            return None
        return d if isinstance(d, dict) else None

    def _write_pending(self, d):
        atomic_write_text(self.path / PENDING, json.dumps(d))

    def _remove_staging(self, name):
        if isinstance(name, str) and name.startswith(STAGING_PREFIX) and "/" not in name \
                and "\\" not in name:
            shutil.rmtree(self.path / name, ignore_errors=True)


def _safe_parent(out: Path, name: str) -> Path:
    """The folder of the relative file `name` under `out`, refusing a linked or file component."""
    parent = out
    for part in name.split("/")[:-1]:
        parent = parent / part
        if parent.is_symlink() or (parent.exists() and not parent.is_dir()):
            raise InputError(f"output file {name!r}: {str(parent)!r} is a link or a file, "
                             "not a folder; remove it or choose another folder")
    return parent


def _prune_empty(out: Path, folder: Path) -> None:
    """Remove `folder` and its parents below `out` while they are empty (after a stale file)."""
    out = out.resolve()
    folder = folder.resolve()
    while folder != out and out in folder.parents:
        try:
            folder.rmdir()          # only an empty folder goes
        except OSError:
            return
        folder = folder.parent
