"""Reading and writing bodies: gmsh .msh (v2 and v4), VTU, Abaqus/CalculiX .inp, XDMF.

What is stored where
--------------------
- points and tetra / tetra10 cells: in the mesh file, every format;
- regions: in the mesh file: gmsh physical volume groups (.msh), ``*ELSET``
  (.inp), integer cell data ``region:<name>`` (0/1) in VTU and XDMF;
- landmarks and node sets: in a sidecar ``<path>.modalsuper.json`` written
  next to the mesh (mesh formats have no common place for named points);
  `load_mesh` reads it when present. Node sets found in the mesh file itself
  (``*NSET`` in .inp, point sets in other formats) are read as node sets too.
"""

from __future__ import annotations

import json
import logging
import os
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from .body import Body, _xyz
from .validate import MeshError, check_body, merge_coincident_nodes, orient_cells
from ..errors import InputError, InputFileError, ModalsuperWarning

__all__ = ["load_mesh", "save", "FORMATS", "sidecar_path", "MeshFileError"]

log = logging.getLogger(__name__)

#: File suffix -> meshio format name (``.msh`` is written as gmsh 4.1 unless
#: ``msh_version="2.2"`` is asked).
FORMATS = {".msh": "gmsh", ".vtu": "vtu", ".inp": "abaqus", ".xdmf": "xdmf"}

_TET = {"tetra": 4, "tetra10": 10}
_REGION_PREFIX = "region:"


class MeshFileError(MeshError, InputFileError):
    """A mesh file that cannot be read: empty, truncated, another kind of file, damaged.

    Both a `MeshError` (a ``ValueError``) and an `InputFileError` (a
    ``FileNotFoundError``), so either ``except`` catches it.
    """


def sidecar_path(path) -> Path:
    """The JSON file holding a saved body's landmarks and node sets."""
    path = Path(path)
    return path.with_name(path.name + ".modalsuper.json")


def _format_of(path: Path) -> str:
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise InputError(
            f"unsupported mesh file suffix {path.suffix!r} in {str(path)!r}; "
            f"supported: {sorted(FORMATS)}"
        )
    return fmt


#: Leading bytes of files that are often misnamed as meshes -> what they are.
_SIGNATURES = {
    b"\x89PNG\r\n\x1a\n": "a PNG image", b"\xff\xd8\xff": "a JPEG image",
    b"GIF87a": "a GIF image", b"GIF89a": "a GIF image", b"%PDF": "a PDF document",
    b"PK\x03\x04": "a zip archive", b"\x1f\x8b": "a gzip archive",
    b"\x89HDF\r\n\x1a\n": "an HDF5 file", b"\x7fELF": "an executable",
}
#: What the start of a readable file of each format holds, and its last tag.
_HEADS = {"gmsh": (b"$MeshFormat", b"$Comments"), "vtu": (b"<VTKFile",), "xdmf": (b"<Xdmf",)}
_TAILS = {"vtu": b"</VTKFile>", "xdmf": b"</Xdmf>"}
_LABEL = {"gmsh": "a gmsh .msh", "vtu": "a VTU", "xdmf": "an XDMF", "abaqus": "an Abaqus .inp"}
_SNIFF = 4096


def _first_line(head: bytes) -> str:
    line = head.lstrip().split(b"\n", 1)[0][:60]
    return line.decode("utf-8", "replace").strip()


def _unreadable(path: Path, what: str) -> "MeshFileError":
    return MeshFileError(f"cannot read mesh file {str(path)!r}: {what}")


def _sniff(path: Path, fmt: str) -> None:
    """A file that is plainly not `fmt` (an image, text, cut short): `MeshFileError`."""
    with open(path, "rb") as f:
        head = f.read(_SNIFF)
        size = f.seek(0, os.SEEK_END)
        f.seek(max(0, size - (1 << 20)))
        tail = f.read()
    label = _LABEL[fmt]
    for magic, what in _SIGNATURES.items():
        if head.startswith(magic):
            raise _unreadable(path, f"it is {what}, not {label} mesh")
    binary = b"\0" in head[:512]
    what = "binary data" if binary else f"text starting {_first_line(head)!r}"
    if fmt == "abaqus":
        if binary or not any(ln.lstrip().startswith(b"*") for ln in head.splitlines()):
            raise _unreadable(path, f"not {label} mesh ({what}, no *KEYWORD line)")
        return
    starts = _HEADS[fmt]
    found = (head.lstrip().startswith(starts) if fmt == "gmsh"
             else any(s in head for s in starts))
    if not found:
        want = " or ".join(s.decode() for s in starts)
        raise _unreadable(path, f"not {label} mesh ({what}, no {want} "
                                f"{'at the start' if fmt == 'gmsh' else 'element'})")
    if fmt == "gmsh":  # every section ends with $End...; the last line of a whole file is one
        lines = [ln for ln in tail.split(b"\n") if ln.startswith(b"$")]
        last = tail.rstrip().rsplit(b"\n", 1)[-1]
        if not last.startswith(b"$End"):
            opened = [ln.strip().decode("ascii", "replace") for ln in lines
                      if not ln.startswith(b"$End")]
            where = f"inside its {opened[-1]} section" if opened else "inside a section"
            raise _unreadable(path, f"the file is truncated: it ends {where}, "
                                    "without the closing $End line")
    elif _TAILS[fmt] not in tail:
        raise _unreadable(path, "the file is truncated: it does not end with "
                                f"{_TAILS[fmt].decode()}")


def _ints(text: bytes) -> np.ndarray:
    """Whitespace-separated integers (ValueError on anything else)."""
    return np.fromstring(text.decode("ascii"), dtype=np.int64, sep=" ")


def _check_gmsh_node_tags(path: Path) -> None:
    """An ASCII .msh whose elements reference node tag 0 or below: `MeshError`.

    meshio maps such a tag to the last node without a word (a silently wrong
    cell); a tag above the largest node tag makes meshio fail (`_read` says
    so). Binary files are not scanned.
    """
    with open(path, "rb") as f:
        line = f.readline()
        while line and line.strip() != b"$MeshFormat":
            line = f.readline()
        head = f.readline().split()
        if len(head) < 2 or head[1] != b"0":
            return                                       # binary (or damaged: meshio says)
        v4 = head[0].startswith(b"4")
        for line in f:
            if line.strip() == b"$Elements":
                break
        else:
            return
        bad = None
        try:
            if v4:
                for _ in range(int(f.readline().split()[0])):
                    n = int(f.readline().split()[3])
                    rows = _ints(b"".join(f.readline() for _ in range(n))).reshape(n, -1)
                    hit = np.flatnonzero(rows[:, 1:].min(axis=1) < 1)
                    if hit.size:
                        bad = (rows[hit[0], 0], rows[hit[0], 1:])
                        break
            else:
                n = int(f.readline())
                lines = [f.readline() for _ in range(n)]
                flat = _ints(b"".join(lines))
                rows = flat.reshape(n, -1) if flat.size % n == 0 else None
                if rows is None or np.ptp(rows[:, 2]) or np.ptp(rows[:, 1]):
                    rows = None                          # mixed element types: line by line
                    for ln in lines:
                        r = _ints(ln)
                        if r[3 + r[2]:].min() < 1:
                            bad = (r[0], r[3 + r[2]:])
                            break
                else:
                    nodes = rows[:, 3 + rows[0, 2]:]
                    hit = np.flatnonzero(nodes.min(axis=1) < 1)
                    if hit.size:
                        bad = (rows[hit[0], 0], nodes[hit[0]])
        except (ValueError, IndexError, UnicodeDecodeError):
            return                                       # damaged: meshio's reader says how
    if bad:
        nodes = [int(t) for t in bad[1]]
        raise MeshError(f"{str(path)!r}: element {int(bad[0])} references node tag "
                        f"{min(nodes)} (nodes {nodes}); gmsh node tags start at 1")


def _read(path: Path, fmt: str):
    """meshio.read, with every failure (even its SystemExit) as one `MeshFileError`."""
    import contextlib
    import io as _io

    import meshio

    said = _io.StringIO()     # meshio prints its own complaint before it raises or exits
    try:
        with contextlib.redirect_stdout(said), contextlib.redirect_stderr(said):
            mesh = meshio.read(path, file_format=fmt)
    except (Exception, SystemExit) as exc:  # meshio raises many types, or even exits
        why = " ".join(said.getvalue().split())
        if fmt == "abaqus" and isinstance(exc, KeyError) and exc.args:
            why = f"an element references node {exc.args[0]}, which no *NODE line defines"
        elif fmt == "gmsh" and isinstance(exc, IndexError) and "out of bounds" in str(exc):
            why = ("an element references a node tag above the largest one in $Nodes "
                   f"(IndexError: {exc})")
        elif not isinstance(exc, SystemExit) and str(exc).strip():
            why = (why + "; " if why else "") + f"{type(exc).__name__}: {' '.join(str(exc).split())}"
        raise _unreadable(path, f"meshio's {fmt} reader failed"
                          + (f" ({why[:300]})" if why else " (damaged or not this format)")
                          ) from None
    return mesh


def _check_content(path: Path, points, cells) -> None:
    """Points 3-D and finite, connectivity inside the points: `MeshError` naming the file."""
    name = str(path)
    if points.ndim != 2 or points.shape[1] != 3:
        raise MeshError(f"{name!r} is a {points.shape[-1] if points.ndim == 2 else '?'}-D mesh; "
                        "a body needs 3-D points")
    if points.shape[0] == 0:
        raise MeshError(f"{name!r} holds no points")
    bad = ~np.all(np.isfinite(points), axis=1)
    if bad.any():
        first = np.flatnonzero(bad)[:3]
        raise MeshError(
            f"{name!r}: {int(bad.sum())} node(s) have NaN or infinite coordinates (first: "
            + ", ".join(f"node {i} at {_xyz(points[i])}" for i in first) + ")"
        )
    n = points.shape[0]
    out = (cells < 0) | (cells >= n)
    if out.any():
        c = int(np.flatnonzero(out.any(axis=1))[0])
        raise MeshError(
            f"{name!r}: {int(out.any(axis=1).sum())} cell(s) reference nodes that do not exist "
            f"(first: cell {c} -> {cells[c].tolist()}; the file has {n} nodes, 0-based "
            f"indices 0..{n - 1})"
        )


def load_mesh(path, *, drop_orphans: bool = False, merge: bool = False) -> Body:
    """Read a tetrahedral mesh file into a checked `Body`.

    Parameters
    ----------
    path : str or path-like
        A ``.msh`` (gmsh v2 or v4, ASCII or binary), ``.vtu``, ``.inp`` or
        ``.xdmf`` file. Coordinates are taken to be in metres.
    drop_orphans : bool, optional
        Remove nodes that belong to no tetrahedron (renumbering the rest)
        instead of raising `MeshError`.
    merge : bool, optional
        Merge coincident nodes (closer than `coincident_tolerance`: an
        unmerged export, which is a crack in the body) and renumber the
        cells, with a `ModalsuperWarning` giving the count, instead of
        raising `MeshError`. Cells that become copies of another are dropped.

    Returns
    -------
    Body
        Tetra or tetra10 cells only; other cell types (triangles, lines,
        vertices, ...) are dropped with a warning. Negatively oriented cells
        are flipped and counted in a warning.

    Raises
    ------
    InputFileError
        The path does not exist or is a folder.
    MeshFileError
        (an `InputFileError` and a `MeshError`) The file is empty, is
        something else under a mesh name (an image, text, binary data), is
        truncated, or meshio cannot read it.
    MeshError
        The content is not a body: no tetrahedra, tetra mixed with tetra10,
        2-D points, NaN or infinite coordinates, a connectivity index outside
        the nodes, coincident nodes (unless ``merge``), or `check_body` fails
        (several pieces, orphan nodes, degenerate cells).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from modalsuper.geometry.structured import box_mesh
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> (d / "notes.msh").write_text("my mesh, to do")
    14
    >>> try:
    ...     load_mesh(d / "notes.msh")
    ... except InputFileError as exc:
    ...     print(str(exc).replace(str(d), "D"))
    cannot read mesh file 'D/notes.msh': not a gmsh .msh mesh (text starting 'my mesh, to do',
    no $MeshFormat or $Comments at the start)
    >>> load_mesh(save(box_mesh(1.0, 0.5, 0.5, n=2), d / "box.msh")).n_points
    27
    """
    path = Path(path)
    if not path.exists():
        raise InputFileError(f"mesh file not found: {str(path)!r}")
    fmt = _format_of(path)
    if path.is_dir():
        raise InputFileError(f"cannot read mesh file {str(path)!r}: it is a folder, "
                             f"not a {fmt} file")
    if path.stat().st_size == 0:
        raise _unreadable(path, "the file is empty")
    _sniff(path, fmt)
    if fmt == "gmsh":
        _check_gmsh_node_tags(path)
    mesh = _read(path, fmt)

    blocks = [(i, b) for i, b in enumerate(mesh.cells) if b.type in _TET]
    dropped = {}
    for b in mesh.cells:
        if b.type not in _TET:
            dropped[b.type] = dropped.get(b.type, 0) + len(b.data)
    if not blocks:
        raise MeshError(
            f"{str(path)!r} holds no tetrahedra (cell types found: "
            f"{dropped or 'none'}); a body needs tetra or tetra10 cells"
        )
    kinds = {b.type for _, b in blocks}
    if len(kinds) > 1:
        raise MeshError(f"{str(path)!r} mixes {sorted(kinds)} cells; use one element order")
    if dropped:
        warnings.warn(
            f"load_mesh: dropped non-tetrahedral cells from {path.name}: {dropped}",
            ModalsuperWarning, stacklevel=2,
        )
    cells = np.concatenate([b.data for _, b in blocks]).astype(np.int64)
    points = np.asarray(mesh.points, dtype=np.float64)
    _check_content(path, points, cells)
    regions = _read_regions(mesh, blocks)
    node_sets = {k: np.asarray(v, dtype=np.int64) for k, v in mesh.point_sets.items()}
    landmarks = {}
    side = sidecar_path(path)
    if side.exists():
        try:
            meta = json.loads(side.read_text())
            landmarks = meta.get("landmarks", {})
            node_sets.update(meta.get("node_sets", {}))
        except (ValueError, AttributeError, OSError) as exc:
            raise MeshFileError(f"cannot read the sidecar {str(side)!r} of the mesh "
                                f"({type(exc).__name__}: {exc}); fix or delete it") from None

    body = Body(points, cells, regions=regions, landmarks=landmarks, node_sets=node_sets)
    if merge:
        m = merge_coincident_nodes(body)
        if m.n_merged:
            msg = (f"load_mesh: merged {m.n_merged} coincident node(s) of {path.name} "
                   f"(distance <= {m.tol:.3g} m)"
                   + (f", dropped {m.n_duplicate_cells} duplicate cell(s)"
                      if m.n_duplicate_cells else ""))
            log.info(msg)
            warnings.warn(msg, ModalsuperWarning, stacklevel=2)
        body = m.body
    if drop_orphans:
        used = np.zeros(body.n_points, dtype=bool)
        used[body.cells.ravel()] = True
        if not used.all():
            new = np.cumsum(used) - 1
            warnings.warn(f"load_mesh: dropped {int((~used).sum())} orphan node(s)",
                          ModalsuperWarning, stacklevel=2)
            body = Body(body.points[used], new[body.cells], regions=body.regions,
                        landmarks=body.landmarks,
                        node_sets={k: new[v[used[v]]] for k, v in body.node_sets.items()})
    cells, n_flipped = orient_cells(body.points, body.cells)
    if n_flipped:
        warnings.warn(
            f"load_mesh: flipped {n_flipped} negatively oriented cell(s) of {path.name}",
            ModalsuperWarning, stacklevel=2,
        )
        body = replace(body, cells=cells)
    return check_body(body)


def _read_regions(mesh, blocks):
    """Named cell sets, with cell indices counted over the tetrahedral blocks only."""
    offsets, start = {}, 0
    for i, b in blocks:
        offsets[i] = start
        start += len(b.data)
    regions = {}
    # gmsh physical groups
    if "gmsh:physical" in mesh.cell_data:
        names = {int(v[0]): k for k, v in mesh.field_data.items() if int(v[1]) == 3}
        for i, b in blocks:
            tags = np.asarray(mesh.cell_data["gmsh:physical"][i])
            for tag in np.unique(tags):
                if tag == 0:  # gmsh 2: the cell is in no physical group
                    continue
                name = names.get(int(tag), f"physical_{int(tag)}")
                idx = offsets[i] + np.flatnonzero(tags == tag)
                regions[name] = np.concatenate([regions.get(name, []), idx]).astype(np.int64)
    # our own masks in VTU / XDMF
    for key, data in mesh.cell_data.items():
        if key.startswith(_REGION_PREFIX):
            name = key[len(_REGION_PREFIX):]
            idx = [offsets[i] + np.flatnonzero(np.asarray(data[i]).ravel() > 0) for i, _ in blocks]
            regions[name] = np.concatenate(idx).astype(np.int64)
    # cell sets (Abaqus ELSET and others); meshio gives one array per block
    for name, per_block in mesh.cell_sets.items():
        if name.startswith("gmsh:") or name in regions:
            continue
        idx = [offsets[i] + np.asarray(per_block[i], dtype=np.int64) for i, _ in blocks
               if i < len(per_block)]
        if idx and sum(len(a) for a in idx):
            regions[name] = np.concatenate(idx)
    return regions


def save(body: Body, path, *, msh_version: str = "4.1", binary: bool = False) -> Path:
    """Write `body` to `path`; the format follows the suffix.

    Parameters
    ----------
    body : Body
    path : str or path-like
        ``.msh``, ``.vtu``, ``.inp`` or ``.xdmf``.
    msh_version : {"4.1", "2.2"}, optional
        gmsh file format version for ``.msh``.
    binary : bool, optional
        Binary gmsh file (``.msh`` only); VTU and XDMF are always written
        compressed/binary by meshio.

    Returns
    -------
    Path
        The mesh file written. When the body has landmarks or node sets, the
        sidecar `sidecar_path(path)` is written too.
    """
    import meshio

    path = Path(path)
    fmt = _format_of(path)
    if msh_version not in ("4.1", "2.2"):
        raise InputError(f"msh_version must be '4.1' or '2.2', got {msh_version!r}")
    ctype = "tetra" if body.order == 1 else "tetra10"
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "gmsh" and msh_version == "4.1":
        _write_msh41(body, path, ctype, binary)
    else:
        kwargs = {}
        cell_data, cell_sets, field_data = {}, {}, {}
        if fmt == "gmsh":
            tags, field_data = _physical_tags(body)
            # physical tag 0: no physical group (a body without regions gets none back)
            phys = tags if body.regions else np.zeros_like(tags)
            cell_data = {"gmsh:physical": [phys], "gmsh:geometrical": [tags]}
            kwargs = {"file_format": "gmsh22", "binary": binary}
        elif fmt == "abaqus":
            cell_sets = {k: [np.asarray(v)] for k, v in body.regions.items()}
        else:
            for name in body.regions:
                cell_data[_REGION_PREFIX + name] = [body.region_mask(name).astype(np.int32)]
        mesh = meshio.Mesh(
            np.asarray(body.points), [(ctype, np.asarray(body.cells))],
            cell_data=cell_data, cell_sets=cell_sets, field_data=field_data,
        )
        meshio.write(path, mesh, **kwargs)
    side = sidecar_path(path)
    if body.landmarks or body.node_sets:
        meta = {
            "landmarks": {k: v.tolist() for k, v in body.landmarks.items()},
            "node_sets": {k: v.tolist() for k, v in body.node_sets.items()},
        }
        tmp = side.with_name(side.name + ".tmp")
        tmp.write_text(json.dumps(meta, indent=1))
        os.replace(tmp, side)
    elif side.exists():
        side.unlink()  # a stale sidecar would attach another body's landmarks
    return path


def _physical_tags(body: Body):
    """One gmsh physical tag per cell; regions must not overlap in .msh files."""
    tags = np.zeros(body.n_cells, dtype=np.int32)
    field_data = {}
    for k, (name, idx) in enumerate(sorted(body.regions.items()), start=1):
        if np.any(tags[idx]):
            raise InputError(
                f"region {name!r} overlaps another region; .msh files hold one "
                "physical volume per cell (use .vtu, .xdmf or .inp)"
            )
        tags[idx] = k
        field_data[name] = np.array([k, 3])
    if (tags == 0).any():
        free = len(field_data) + 1
        tags[tags == 0] = free
        if body.regions:
            field_data["unassigned"] = np.array([free, 3])
    return tags, field_data


def _write_msh41(body: Body, path: Path, ctype: str, binary: bool):
    """gmsh 4.1 ASCII writer: one discrete volume per physical group."""
    if binary:
        raise InputError("binary=True is supported for msh_version='2.2' only")
    tags, field_data = _physical_tags(body)
    gmsh_type = 4 if ctype == "tetra" else 11
    # VTK tetra10 -> gmsh: swap the last two edge nodes
    perm = np.arange(body.cells.shape[1])
    if ctype == "tetra10":
        perm[8], perm[9] = 9, 8
    vols = np.unique(tags)
    names = {int(v[0]): k for k, v in field_data.items()}
    lo, hi = body.bounds
    lines = ["$MeshFormat", "4.1 0 8", "$EndMeshFormat"]
    if names:
        lines += ["$PhysicalNames", str(len(names))]
        lines += [f'3 {t} "{n}"' for t, n in sorted(names.items())]
        lines += ["$EndPhysicalNames"]
    lines += ["$Entities", f"0 0 0 {len(vols)}"]
    for v in vols:
        phys = f"1 {v}" if int(v) in names else "0"
        box = " ".join(repr(float(c)) for c in (*lo, *hi))
        lines.append(f"{v} {box} {phys} 0")
    lines += ["$EndEntities"]
    n = body.n_points
    lines += ["$Nodes", f"1 {n} 1 {n}", f"3 {vols[0]} 0 {n}"]
    lines += [str(i) for i in range(1, n + 1)]
    lines += [" ".join(repr(float(c)) for c in p) for p in body.points]
    # element blocks are runs of equal tag, so that the cell order survives
    starts = np.flatnonzero(np.diff(tags, prepend=-1))
    ends = np.append(starts[1:], body.n_cells)
    lines += ["$EndNodes", "$Elements", f"{starts.size} {body.n_cells} 1 {body.n_cells}"]
    conn = body.cells[:, perm] + 1
    for a, b in zip(starts, ends):
        lines.append(f"3 {tags[a]} {gmsh_type} {b - a}")
        lines += [f"{a + k + 1} " + " ".join(map(str, row))
                  for k, row in enumerate(conn[a:b].tolist())]
    lines += ["$EndElements", ""]
    path.write_text("\n".join(lines))
