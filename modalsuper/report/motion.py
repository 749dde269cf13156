"""The motion of a body as pictures and files: snapshot strip, video, ParaView series.

Input is a `MotionFrames` (the nodal displacement and velocity of the whole
body at frame times, with the elastic part of the displacement separately;
`modalsuper.workflows.animate` builds one from any response in closed form).
Three writers, one per format:

- `write_strip`: a PNG strip of side views at a few times, the wall drawn, the
  elastic part of the displacement exaggerated by a stated factor and the
  rigid motion true to scale (both stated on the figure);
- `write_video`: an MP4 (imageio with the encoder of imageio-ffmpeg) of the
  surface coloured by speed, or a GIF with a logged note when no encoder is
  available;
- `write_series`: one VTU per frame (``displacement`` and ``velocity`` point
  fields, meshio) and a ``.pvd`` collection with the frame times, which
  ParaView plays (Warp By Vector on ``displacement``).

Rendering is matplotlib's Agg: the boundary triangles (vertex triangles of the
boundary faces, oriented outward once) are projected on the view plane, the
ones facing away are culled and the rest drawn far to near (painter's sort)
in one ``draw_gouraud_triangles`` call per view, the colours per vertex (a
PolyCollection builds one Path per triangle and was slower). One figure serves
all frames: its static parts (wall, colour bar, title) are drawn once and
restored for each frame. Frames are drawn in this process (a pool of two
forked processes was measured slower on a loaded 2-core machine).

>>> import numpy as np
>>> from modalsuper.geometry import box_mesh
>>> from modalsuper.report.motion import MotionFrames, outward_triangles
>>> body = box_mesh(1.0, 1.0, 1.0, n=1)
>>> tri = outward_triangles(body)
>>> tri.shape
(12, 3)
>>> z = np.zeros((body.n_points, 3, 2))
>>> MotionFrames(t=np.array([0.0, 1.0]), body=body, displacement=z, velocity=z,
...              elastic=z).n_frames
2
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional
from xml.sax.saxutils import quoteattr

import numpy as np

from ..errors import InputError, InputTypeError
from ._figures import save_figure
from ..geometry.validate import boundary_faces

__all__ = ["MotionFrames", "Wall", "outward_triangles", "nice_scale", "write_strip",
           "write_video", "write_series", "render_frames", "VIEW_SIZE_PX", "VIDEO_CMAP"]

log = logging.getLogger(__name__)

#: Pixel size of a video frame (both multiples of 16, as the H.264 encoder wants).
VIEW_SIZE_PX = (640, 384)
#: Colour map of the speed.
VIDEO_CMAP = "viridis"
#: The exaggeration factor `nice_scale` picks draws the largest elastic
#: displacement as this fraction of the body's size.
ELASTIC_DRAWN_SHARE = 0.06

#: Side view: (horizontal axis, vertical axis, depth axis); the camera looks along +depth.
_SIDE = (0, 2, 1)
_LIGHT_FLOOR = 0.35   # shade of a face seen edge-on (1 = facing the camera)


@dataclass(frozen=True)
class Wall:
    """A rigid plane ``normal . x = offset`` to draw (the contact's wall).

    Attributes
    ----------
    normal : ndarray, shape (3,)
        Unit normal, pointing from the wall into the body.
    offset : float
        m.
    """

    normal: np.ndarray
    offset: float


@dataclass(frozen=True, eq=False)
class MotionFrames:
    """Nodal fields of a body at frame times, time last.

    Attributes
    ----------
    t : ndarray, shape (n_t,)
        Frame times, s.
    body : Body
        The reference configuration (points, cells).
    displacement, velocity : ndarray, shape (n_points, 3, n_t)
        Inertial displacement (m) and velocity (m/s) of every node, rigid
        motion included.
    elastic : ndarray, shape (n_points, 3, n_t)
        The elastic part of `displacement` (m): what remains when the rigid
        motion is taken away; drawn exaggerated.
    wall : Wall or None
    title : str
    notes : tuple of str
        Said on the figures (e.g. the rotation model).
    """

    t: np.ndarray
    body: object
    displacement: np.ndarray
    velocity: np.ndarray
    elastic: np.ndarray
    wall: Optional[Wall] = None
    title: str = ""
    notes: tuple = field(default_factory=tuple)

    def __post_init__(self):
        t = np.asarray(self.t, dtype=np.float64)
        if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)):
            raise InputError(f"MotionFrames t must be finite frame times of shape (n_t,) in s, "
                             f"got shape {t.shape}")
        n = int(np.asarray(self.body.points).shape[0])
        for name in ("displacement", "velocity", "elastic"):
            a = np.asarray(getattr(self, name), dtype=np.float64)
            if a.shape != (n, 3, t.size):
                raise InputError(f"MotionFrames {name} must have shape (n_points, 3, n_t) = "
                                 f"({n}, 3, {t.size}), got {a.shape}")
            object.__setattr__(self, name, a)
        object.__setattr__(self, "t", t)

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return self.t.size


def outward_triangles(body) -> np.ndarray:
    """Vertex triangles of the boundary faces, oriented with the outward normal.

    Parameters
    ----------
    body : Body

    Returns
    -------
    ndarray of int, shape (n_faces, 3)
        Point indices; ``(b - a) x (c - a)`` points out of the body.
    """
    cells = np.asarray(body.cells)
    cell, local = boundary_faces(cells)
    others = np.array([[j for j in range(4) if j != i] for i in range(4)])
    tri = cells[cell[:, None], others[local]]
    inner = cells[cell, local]                      # the vertex opposite each face
    P = np.asarray(body.points)
    a, b, c = P[tri[:, 0]], P[tri[:, 1]], P[tri[:, 2]]
    flip = np.einsum("ij,ij->i", np.cross(b - a, c - a), P[inner] - a) > 0
    tri[flip] = tri[flip][:, ::-1]
    return np.ascontiguousarray(tri)


def nice_scale(frames: MotionFrames) -> float:
    """An exaggeration factor (1, 2 or 5 times a power of ten) for the elastic part.

    The largest elastic displacement over the frames is drawn as about
    `ELASTIC_DRAWN_SHARE` of the body's largest extent; never below 1.

    Returns
    -------
    float
    """
    P = np.asarray(frames.body.points)
    size = float(np.ptp(P, axis=0).max())
    peak = float(np.linalg.norm(frames.elastic, axis=1).max())
    if peak <= 0 or size <= 0:
        return 1.0
    raw = ELASTIC_DRAWN_SHARE * size / peak
    if raw <= 1:
        return 1.0
    k = 10.0 ** math.floor(math.log10(raw))
    return float(max(m * k for m in (1.0, 2.0, 5.0, 10.0) if m * k <= raw))


def _check_scale(scale):
    if isinstance(scale, bool) or not isinstance(scale, (int, float, np.floating)) or \
            not math.isfinite(scale) or scale < 0:
        raise InputError(f"scale must be a finite number >= 0 (the elastic exaggeration "
                         f"factor), got {scale!r}")
    return float(scale)


def _project(tri, X, rgba, shift=0.0):
    """Visible triangles of one configuration, far first: (verts (k, 3, 2), colours (k, 3, 4)).

    X (n_points, 3) positions, rgba (n_points, 4) vertex colours; `shift` moves
    the picture along the horizontal axis (m).
    """
    h, v, d = _SIDE
    V = X[tri]                                        # (n_f, 3, 3)
    n = np.cross(V[:, 1] - V[:, 0], V[:, 2] - V[:, 0])
    norm = np.linalg.norm(n, axis=1)
    facing = -n[:, d] / np.where(norm > 0, norm, 1.0)  # camera at -depth looking +depth
    keep = np.flatnonzero(facing > 0)                  # back faces culled
    order = keep[np.argsort(-V[keep, :, d].mean(axis=1), kind="stable")]  # painter: far first
    shade = _LIGHT_FLOOR + (1.0 - _LIGHT_FLOOR) * facing[order]
    col = rgba[tri[order]]                             # (k, 3, 4)
    col[..., :3] *= shade[:, None, None]
    verts = V[order][:, :, [h, v]]
    if shift:
        verts[:, :, 0] += shift
    return verts, col


class _Painter:
    """Draws triangles with per-vertex colours into one axes, one Agg call (Gouraud)."""

    def __init__(self, ax):
        from matplotlib.artist import Artist

        painter = self

        class _Surface(Artist):
            def draw(self, renderer):
                if painter.verts is None or not len(painter.verts):
                    return
                gc = renderer.new_gc()
                gc.set_linewidth(0.0)
                renderer.draw_gouraud_triangles(gc, painter.verts, painter.colors,
                                                ax.transData.frozen())
                gc.restore()

        self.verts = None
        self.colors = None
        self.artist = _Surface()
        self.artist.set_zorder(2)
        ax.add_artist(self.artist)

    def set(self, parts):
        """`parts`: a list of (verts, colours) from `_project`, drawn in that order."""
        self.verts = np.ascontiguousarray(np.concatenate([p[0] for p in parts]))
        self.colors = np.ascontiguousarray(np.concatenate([p[1] for p in parts]))


def _limits(frames, scale, margin=0.06):
    """Common view limits over all frames (the drawn configuration and the wall)."""
    h, v, _ = _SIDE
    P = np.asarray(frames.body.points)
    rigid = frames.displacement - frames.elastic
    X = P[:, :, None] + rigid + scale * frames.elastic
    lo = X.min(axis=(0, 2))
    hi = X.max(axis=(0, 2))
    w = frames.wall
    if w is not None and abs(w.normal[h]) > 0.5:
        x_wall = w.offset / w.normal[h]
        lo[h], hi[h] = min(lo[h], x_wall), max(hi[h], x_wall)
    pad = margin * float(max(hi[h] - lo[h], hi[v] - lo[v]))
    return (lo[h] - pad, hi[h] + pad), (lo[v] - pad, hi[v] + pad)


def _draw_wall(ax, wall, ylim, shift=0.0):
    h, v, _ = _SIDE
    if wall is None or abs(wall.normal[h]) <= 0.5 or abs(wall.normal[_SIDE[2]]) > 1e-9:
        return   # only a wall seen edge-on in the side view is drawn
    x = wall.offset / wall.normal[h] + shift
    side = -np.sign(wall.normal[h])            # the wall's side of the plane
    span = 0.04 * (ylim[1] - ylim[0])
    ax.fill_between([min(x, x + side * span), max(x, x + side * span)], ylim[0], ylim[1],
                    color="0.55", zorder=1, lw=0)
    ax.plot([x, x], ylim, color="0.2", lw=1.5, zorder=1)


def _surface(frames):
    """(surface node indices, triangles in them): only these are drawn."""
    tri = outward_triangles(frames.body)
    nodes, local = np.unique(tri, return_inverse=True)
    return nodes, local.reshape(tri.shape)


def _speed_colors(frames):
    """(cmap, norm, speeds (n_points, n_t)) with one colour scale over all frames."""
    import matplotlib
    from matplotlib.colors import Normalize

    speed = np.linalg.norm(frames.velocity, axis=1)
    vmax = float(speed.max()) or 1.0
    return matplotlib.colormaps[VIDEO_CMAP], Normalize(0.0, vmax), speed


def _scale_line(scale):
    return (f"elastic deformation x {scale:g}, rigid motion true to scale")


def write_strip(frames: MotionFrames, path, *, scale=None, dpi=100) -> Path:
    """A PNG strip of side views, one per frame of `frames` (a handful: 4-8).

    Parameters
    ----------
    frames : MotionFrames
        The snapshots (e.g. approach, first touch, mid contact, separation,
        and after).
    path : path-like
        A ``.png`` file.
    scale : float, optional
        Exaggeration of the elastic part (default `nice_scale`); stated on the
        figure.
    dpi : int, optional

    Returns
    -------
    Path
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.cm import ScalarMappable
    from matplotlib.figure import Figure

    _check_frames(frames)
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InputError(f"path must end in .png, got {str(path)!r}")
    scale = nice_scale(frames) if scale is None else _check_scale(scale)
    xlim, ylim = _limits(frames, scale)
    k = frames.n_frames
    pitch = 1.08 * (xlim[1] - xlim[0])              # the snapshots side by side, one axes
    aspect = (ylim[1] - ylim[0]) / (xlim[1] - xlim[0])
    w_panel = min(2.6, 14.0 / k)
    fig = Figure(figsize=(w_panel * k + 0.9, w_panel * aspect + 1.1))
    FigureCanvasAgg(fig)
    W, H = fig.get_size_inches()
    cmap, norm, speed = _speed_colors(frames)
    nodes, tri = _surface(frames)
    P = np.asarray(frames.body.points)[nodes]
    U, E, S = frames.displacement[nodes], frames.elastic[nodes], speed[nodes]
    left, bottom = 0.1 / W, 0.35 / H
    ax = fig.add_axes([left, bottom, k * w_panel / W, w_panel * aspect / H])
    ax.set_xlim(xlim[0], xlim[0] + pitch * (k - 1) + (xlim[1] - xlim[0]))
    ax.set_ylim(*ylim)
    ax.set_aspect("equal")
    ax.set_axis_off()
    floor = ylim[0] + 0.3 * (P[:, _SIDE[1]].min() - ylim[0])
    ax.plot([xlim[0], xlim[0] + pitch * k], [floor, floor], color="0.8", lw=0.8, zorder=0)
    parts = []
    for i in range(k):
        _draw_wall(ax, frames.wall, ylim, shift=i * pitch)
        X = P + U[:, :, i] + (scale - 1.0) * E[:, :, i]
        parts.append(_project(tri, X, cmap(norm(S[:, i])), shift=i * pitch))
        ax.text(0.5 * (xlim[0] + xlim[1]) + i * pitch, ylim[1], f"t = {frames.t[i]:.3f} s",
                ha="center", va="bottom", fontsize=9)
    _Painter(ax).set(parts)
    cax = fig.add_axes([left + k * w_panel / W + 0.1 / W, bottom + 0.1 * w_panel * aspect / H,
                        0.12 / W, 0.8 * w_panel * aspect / H])
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), cax=cax).set_label("speed (m/s)",
                                                                          fontsize=8)
    cax.tick_params(labelsize=7)
    head = (frames.title + ": " if frames.title else "") + _scale_line(scale)
    fig.text(0.5 / W, 1 - 0.3 / H, head, fontsize=10, va="top")
    if frames.notes:
        fig.text(0.5 / W, 0.08 / H, "; ".join(frames.notes), fontsize=7, va="bottom",
                 color="0.3")
    return save_figure(fig, path, dpi=dpi)   # as the other figures: unhinted, zlib level 1


def _check_frames(frames):
    if not isinstance(frames, MotionFrames):
        raise InputTypeError(f"frames must be a MotionFrames, got {type(frames).__name__}")


def render_frames(frames: MotionFrames, *, scale=None):
    """The video frames as RGB images, one after the other (a generator).

    Parameters
    ----------
    frames : MotionFrames
    scale : float, optional
        As in `write_strip`.

    Yields
    ------
    ndarray of uint8, shape (VIEW_SIZE_PX[1], VIEW_SIZE_PX[0], 3)
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.cm import ScalarMappable
    from matplotlib.figure import Figure

    _check_frames(frames)
    scale = nice_scale(frames) if scale is None else _check_scale(scale)
    xlim, ylim = _limits(frames, scale)
    wpx, hpx = VIEW_SIZE_PX
    fig = Figure(figsize=(wpx / 100, hpx / 100), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_axes([0.01, 0.02, 0.84, 0.86])
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal")
    ax.set_axis_off()
    _draw_wall(ax, frames.wall, ylim)
    cmap, norm, speed = _speed_colors(frames)
    cax = fig.add_axes([0.88, 0.12, 0.025, 0.7])
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), cax=cax).set_label("speed (m/s)",
                                                                          fontsize=8)
    cax.tick_params(labelsize=7)
    head = (frames.title + ": " if frames.title else "") + _scale_line(scale)
    fig.text(0.01, 0.985, head, fontsize=8, va="top")
    label = fig.text(0.01, 0.93, "", fontsize=9, va="top")
    painter = _Painter(ax)
    nodes, tri = _surface(frames)
    P = np.asarray(frames.body.points)[nodes]
    U, E, S = frames.displacement[nodes], frames.elastic[nodes], speed[nodes]
    # the static parts (wall, colour bar, title) drawn once and restored for every frame:
    # redrawing the colour bar's text was 3/4 of a frame's time
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    for i in range(frames.n_frames):
        X = P + U[:, :, i] + (scale - 1.0) * E[:, :, i]
        painter.set([_project(tri, X, cmap(norm(S[:, i])))])
        label.set_text(f"t = {frames.t[i]:.3f} s")
        canvas.restore_region(background)
        ax.draw_artist(painter.artist)
        fig.draw_artist(label)
        yield np.asarray(canvas.buffer_rgba())[:, :, :3].copy()


def _ffmpeg_available():
    try:
        import imageio_ffmpeg

        return Path(imageio_ffmpeg.get_ffmpeg_exe()).exists()
    except Exception:  # noqa: BLE001 - any failure means: no encoder
        return False


def write_video(frames: MotionFrames, path, *, fps=12.0, scale=None) -> Path:
    """An MP4 of the surface coloured by speed (GIF when no encoder is available).

    Parameters
    ----------
    frames : MotionFrames
    path : path-like
        Ending in ``.mp4`` or ``.gif``. Without an H.264 encoder
        (imageio-ffmpeg) an ``.mp4`` request writes ``.gif`` next to it and
        logs a note.
    fps : float, optional
        Frames per second of the file (the frame times need not be uniform:
        each frame is labelled with its time).
    scale : float, optional
        As in `write_strip`.

    Returns
    -------
    Path
        The file written (``.mp4`` or ``.gif``).
    """
    import imageio.v2 as imageio

    _check_frames(frames)
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise InputError(f"path must end in .mp4 or .gif, got {str(path)!r}")
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps) \
            or fps <= 0:
        raise InputError(f"fps must be a positive number of frames per second, got {fps!r}")
    if suffix == ".mp4" and not _ffmpeg_available():
        log.warning("no H.264 encoder (imageio-ffmpeg) available: writing %s instead of %s",
                    path.with_suffix(".gif").name, path.name)
        path, suffix = path.with_suffix(".gif"), ".gif"
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".mp4":
        writer = imageio.get_writer(path, format="FFMPEG", fps=float(fps), codec="libx264",
                                    pixelformat="yuv420p", macro_block_size=16,
                                    ffmpeg_log_level="error",
                                    output_params=["-preset", "veryfast"])
    else:
        writer = imageio.get_writer(path, format="GIF", duration=1000.0 / fps, loop=0)
    with writer:
        for image in render_frames(frames, scale=scale):
            writer.append_data(image)
    return path


def write_series(frames: MotionFrames, pvd_path, *, folder=None) -> Path:
    """One VTU per frame and a ParaView ``.pvd`` collection with the frame times.

    Parameters
    ----------
    frames : MotionFrames
    pvd_path : path-like
        The ``.pvd`` file; the VTU files go to `folder` (default: a folder
        next to it named like it without the suffix), ``frame_0000.vtu`` ...,
        referenced relative to the ``.pvd``.

    Returns
    -------
    Path
        The ``.pvd``.

    Notes
    -----
    Point fields ``displacement`` (m, rigid motion included: Warp By Vector
    with scale 1 shows the body where it is) and ``velocity`` (m/s; colour by
    its magnitude for the speed), float32 (ParaView's display precision; the
    points stay float64), so a frame of the demo horse is about 1 MB. No
    compression: 15-20 ms a frame against about 170 ms with zlib.
    """
    import meshio

    _check_frames(frames)
    pvd = Path(pvd_path)
    if pvd.suffix.lower() != ".pvd":
        raise InputError(f"pvd_path must end in .pvd, got {str(pvd)!r}")
    folder = pvd.with_suffix("") if folder is None else Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    body = frames.body
    cells = np.asarray(body.cells)
    cells = cells.astype(np.int32) if cells.max() < 2**31 else cells
    ctype = "tetra" if body.order == 1 else "tetra10"
    entries = []
    for i, t in enumerate(frames.t):
        u = np.ascontiguousarray(frames.displacement[:, :, i], dtype=np.float32)
        v = np.ascontiguousarray(frames.velocity[:, :, i], dtype=np.float32)
        mesh = meshio.Mesh(np.asarray(body.points), [(ctype, cells)],
                           point_data={"displacement": u, "velocity": v})
        name = folder / f"frame_{i:04d}.vtu"
        meshio.write(name, mesh, file_format="vtu", compression=None)
        rel = Path(_relative(name, pvd.parent)).as_posix()
        entries.append(f'    <DataSet timestep="{float(t)!r}" group="" part="0" '
                       f'file={quoteattr(rel)}/>')
    pvd.write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                   "  <Collection>\n" + "\n".join(entries) + "\n  </Collection>\n</VTKFile>\n")
    return pvd


def _relative(path, start):
    import os

    return os.path.relpath(Path(path).resolve(), Path(start).resolve())
