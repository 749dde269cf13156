"""The figures' shared pieces: Agg figures with fixed margins, reuse, titles, bands, input
checks, and saving (`save_figure`, `save_figures`, re-exported by `modalsuper.report.plot`).

Private to `modalsuper.report`: `plot` and `plot_rigid` build on these.
"""

from __future__ import annotations

from numbers import Real
from pathlib import Path

import numpy as np

from ..cache import atomic_path
from ..errors import InputError, InputTypeError
from ..sensors import COMPONENTS

#: The paper's colours of the x, y and z components.
COMPONENT_COLORS = {"x": "green", "y": "red", "z": "blue"}

#: Figure suffixes `save_figure` writes, and their matplotlib format names.
_FORMATS = {".png": "png", ".svg": "svg"}

#: zlib level of the PNGs: 1 encodes the demo's 32 figures in about 0.2 s less
#: CPU time than 3 (3.5-4.4 s against 3.7-5.4 s, five runs each, alternated),
#: and 3 took half the time of the default 6; the files are 4 % larger than
#: at 3 (2.6 against 2.5 MB).
PNG_COMPRESS_LEVEL = 1

#: matplotlib settings `save_figure` draws with: text without hinting. FreeType's
#: auto-hinter (matplotlib's default ``force_autohint``) took a tenth of the
#: drawing time of the demo's figures (3.3-3.9 s against 3.7-5.4 s of CPU, five
#: runs each, alternated); unhinted text is as legible at 100 dpi.
SAVE_RC = {"text.hinting": "no_hinting"}

#: Bins per envelope polygon: Agg draws a collection of one path as a marker,
#: which for a band of 1500 bins cost more than the rest of the panel.
_BAND_CHUNK = 500


def _figure(figsize, n_rows=1, kind=""):
    """A new Agg-backed figure with `n_rows` stacked axes and fixed margins, labelled `kind`.

    Fixed margins instead of matplotlib's constrained layout: the layout
    engine took 0.12 s of the 0.3 s a two-panel figure costs to save, which
    over the demo's 30 figures was the largest part of writing them.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    fig.set_label(kind)
    w, h = figsize
    axes_h = (h - 0.95 - 0.75 * (n_rows - 1)) / n_rows     # inches per panel
    fig.subplots_adjust(left=1.0 / w, right=1 - 0.2 / w, bottom=0.55 / h, top=1 - 0.4 / h,
                        hspace=0.75 / axes_h)
    axes = fig.subplots(n_rows, 1, squeeze=False)[:, 0]
    return fig, list(axes)


def _reused(fig, kind, n_axes):
    """`fig` (made by the builder `kind`) with its axes emptied for drawing again.

    Lines, collections, patches, texts, legends and titles go; the axes, their
    ticks and formatters stay; the data limits restart from the next artist
    (the builders set every limit they fix again), so the result is the
    figure a new call draws.
    """
    from matplotlib.figure import Figure

    if not isinstance(fig, Figure) or fig.get_label() != kind or len(fig.axes) != n_axes:
        raise InputTypeError(f"fig must be None or a figure returned by {kind}, "
                             f"got {type(fig).__name__}"
                             + (f" labelled {fig.get_label()!r}" if isinstance(fig, Figure)
                                else ""))
    for ax in fig.axes:
        for artist in (*ax.lines, *ax.collections, *ax.patches, *ax.texts, *ax.images):
            artist.remove()
        if ax.get_legend() is not None:
            ax.get_legend().remove()
        for loc in ("center", "left", "right"):
            ax.set_title("", loc=loc)
        ax.ignore_existing_data_limits = True
    return fig, list(fig.axes)


def _title(ax, text):
    """Title at the fixed height 1.0 (no tick labels above the axes in these figures)."""
    ax.set_title(text, y=1.0)


def _bands(ax, tb, lo, hi):
    """The envelope `lo`..`hi` (3, n) per component, one PolyCollection each."""
    from matplotlib.collections import PolyCollection

    n = tb.size
    starts = list(range(0, max(n - 1, 1), _BAND_CHUNK))
    for c, low, high in zip(COMPONENTS, lo, hi):
        polys = []
        for i in starts:
            sl = slice(i, min(i + _BAND_CHUNK + 1, n))     # chunks share their edge bin
            polys.append(np.concatenate([np.column_stack([tb[sl], low[sl]]),
                                         np.column_stack([tb[sl][::-1], high[sl][::-1]])]))
        band = PolyCollection(polys, facecolors=COMPONENT_COLORS[c], alpha=0.45,
                              linewidths=0, label=c)
        ax.add_collection(band)
    ax.autoscale_view()


def _new_axes(ax, figsize):
    """`ax` and its figure, or a new Agg-backed figure with one axes."""
    if ax is not None:
        return _check_ax(ax, "ax").figure, ax
    fig, (ax,) = _figure(figsize)
    return fig, ax


def _check_ax(ax, name):
    from matplotlib.axes import Axes

    if not isinstance(ax, Axes):
        raise InputTypeError(f"{name} must be a matplotlib Axes or None, got {type(ax).__name__}")
    return ax


def _array(x, name, ndim_options, what):
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be an array of numbers ({what}), got {x!r}") from None
    if a.ndim not in ndim_options:
        raise InputError(f"{name} must have shape {what}, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} must be finite ({what})")
    return a


def _time(t, name="t"):
    t = _array(t, name, (1,), "(n_t,) in seconds")
    if t.size < 1:
        raise InputError(f"{name} must not be empty")
    return t


def _components(ax, x, y3, linewidth=1.0):
    for c, yc in zip(COMPONENTS, y3):
        ax.plot(x, yc, color=COMPONENT_COLORS[c], label=c, linewidth=linewidth)


def save_figure(fig, path, *, dpi=100) -> Path:
    """Write a figure as PNG or SVG, by the suffix of `path`.

    The file is written under a temporary name beside `path` and renamed into
    place: an interrupted write leaves the earlier file (or none), never half a
    figure. Text is drawn without hinting (`SAVE_RC`) and PNGs are compressed
    at zlib level `PNG_COMPRESS_LEVEL`, both for speed.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or os.PathLike
        Ending in ``.png`` or ``.svg`` (any case); missing folders are
        created.
    dpi : int, optional
        Resolution, dots per inch (default 100; PNG only in effect).

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    TypeError
        `fig` is not a Figure.
    ValueError
        Another suffix, or `dpi` not positive.
    """
    from matplotlib.figure import Figure

    if not isinstance(fig, Figure):
        raise InputTypeError(f"fig must be a matplotlib Figure, got {type(fig).__name__}")
    path = Path(path)
    fmt = _FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise InputError(f"path must end in one of {sorted(_FORMATS)}, got {str(path)!r}")
    if isinstance(dpi, bool) or not isinstance(dpi, Real) or not np.isfinite(dpi) or dpi <= 0:
        raise InputError(f"dpi must be a positive number, got {dpi!r}")
    if fig.canvas is None or type(fig.canvas).__name__ == "FigureCanvasBase":
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        FigureCanvasAgg(fig)
    import matplotlib

    with atomic_path(path) as tmp, matplotlib.rc_context(SAVE_RC):   # no half-written figure
        if fmt == "png":
            _write_png(fig, tmp, dpi)
        else:
            fig.savefig(tmp, dpi=dpi, format=fmt)
    return path


def _write_png(fig, path, dpi):
    """`fig` as a PNG at `dpi`: drawn by Agg to raw RGBA, written as RGB when it is opaque.

    The alpha channel of an opaque figure is all 255; without it a 750 x 600
    demo figure took 10.7 instead of 12.5 ms to encode (conversion included,
    best of 30) and its file is 10 % smaller. A figure with transparency, or a
    raw buffer of an unexpected size, is written as matplotlib writes it.
    """
    import io

    import matplotlib
    from PIL import Image, PngImagePlugin

    buf = io.BytesIO()
    fig.savefig(buf, dpi=dpi, format="raw")
    w, h = (int(x) for x in fig.get_size_inches() * dpi)   # as Agg sizes its canvas
    raw = np.frombuffer(buf.getbuffer(), dtype=np.uint8)
    if raw.size != w * h * 4:
        fig.savefig(path, dpi=dpi, format="png",
                    pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
        return
    image = Image.frombuffer("RGBA", (w, h), buf.getbuffer(), "raw", "RGBA", 0, 1)
    if raw.reshape(h, w, 4)[:, :, 3].min() == 255:      # opaque
        image = image.convert("RGB")
    info = PngImagePlugin.PngInfo()
    info.add_text("Software", f"Matplotlib version{matplotlib.__version__}, "
                              "https://matplotlib.org/")
    image.save(path, format="png", compress_level=PNG_COMPRESS_LEVEL, dpi=(dpi, dpi),
               pnginfo=info)


def save_figures(tasks, directory, *, reuse=True, on_error="raise", dpi=100):
    """Build and write many figures, reusing one figure per builder that takes ``fig=``.

    Parameters
    ----------
    tasks : iterable of (str, callable, tuple, dict)
        Per figure: the file name (``.png`` or ``.svg``), the builder (a
        ``plot_*`` function of this module or any callable returning a
        Figure), its positional and its keyword arguments.
    directory : str or os.PathLike
        Where the files go (created when missing).
    reuse : bool, optional
        Pass the previous figure of the same builder as ``fig=`` to builders
        that accept it (`plot_signal_overview`, `plot_spectrum_overview`):
        the same pictures, without building axes and ticks for every one.
    on_error : {"raise", "collect"}, optional
        ``"collect"``: a figure that fails is skipped and its error returned
        (one line each), the others are still written.
    dpi : int, optional
        As `save_figure`.

    Returns
    -------
    written : list of str
        The file names written, in task order.
    errors : list of str
        ``"name: ExceptionType: message"`` per failed figure (``"collect"``).

    Raises
    ------
    ValueError
        `on_error` is neither ``"raise"`` nor ``"collect"``.

    Examples
    --------
    >>> import tempfile
    >>> from modalsuper.report.plot import plot_frequency_table, save_figures
    >>> tasks = [(f"f{n}.png", plot_frequency_table, ([1.0, 2.0, 3.0],), dict(n=n))
    ...          for n in (2, 3)]
    >>> save_figures(tasks, tempfile.mkdtemp())
    (['f2.png', 'f3.png'], [])
    """
    import inspect

    if on_error not in ("raise", "collect"):
        raise InputError(f'on_error must be "raise" or "collect", got {on_error!r}')
    directory = Path(directory)
    written, errors, last = [], [], {}
    for name, build, args, kwargs in tasks:
        kwargs = dict(kwargs)
        takes_fig = reuse and "fig" in inspect.signature(build).parameters
        if takes_fig and build in last:
            kwargs.setdefault("fig", last.pop(build))
        try:
            fig = build(*args, **kwargs)
            save_figure(fig, directory / name, dpi=dpi)
        except Exception as exc:  # noqa: BLE001 - collected on request, else re-raised
            if on_error == "raise":
                raise
            errors.append(f"{name}: {type(exc).__name__}: {exc}")
            continue
        if takes_fig:
            last[build] = fig
        written.append(name)
    return written, errors
