"""Figures drawn on every core.

matplotlib draws one figure on one core, and a report's figures are independent, so
:func:`draw` builds and saves each in a worker process forked from this one (which
holds the results and has matplotlib loaded: nothing is pickled but the paths that
come back).  Where forking is not available, or there is one core or one figure, it
draws them here, in order.  The files are the same either way.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from .._system import cores, end_with_parent, forking

__all__ = ["Job", "build_at", "draw", "raster_dpi", "render", "save"]

#: ``(build, saves)``: ``build()`` returns a matplotlib figure (made at its PNG's resolution:
#: :func:`build_at`), which is saved to each
#: ``(path, savefig keyword arguments)`` of ``saves``, then closed.
Job = tuple[Callable[[], object], Sequence[tuple[Path, dict]]]

_JOBS: list[Job] = []          # what the forked workers draw (inherited, not pickled)


def _worker_signals() -> None:
    """A worker ends at once on SIGTERM and leaves Ctrl-C to the parent (the parent's own
    handlers, inherited by the fork, would turn SIGTERM into an exception that a worker
    waiting on the pool's queue can swallow)."""
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    end_with_parent()


def save(fig, saves: Sequence[tuple[Path, dict]]) -> None:
    """Save ``fig`` to each ``(path, savefig keyword arguments)`` of ``saves``, drawing it
    once per file.

    A figure laid out by ``fig.tight_layout()`` is left with a placeholder layout engine,
    and matplotlib's ``savefig`` draws a figure that has any layout engine twice: once to
    lay it out (text and ticks measured, nothing rendered), then to render it.  The
    placeholder lays nothing out, so it is dropped first: the files are the same, and
    each save costs one draw instead of two.
    """
    import matplotlib as mpl
    from matplotlib.layout_engine import PlaceHolderLayoutEngine

    if isinstance(fig.get_layout_engine(), PlaceHolderLayoutEngine):
        with mpl.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
            fig.set_layout_engine(None)
    for path, kw in saves:
        if _plain_png(path, kw):
            _save_png(fig, path, kw.get("dpi"))
        else:
            fig.savefig(path, **kw)


#: zlib's level for the PNGs :func:`save` writes: 3 against Pillow's default 6 takes less
#: than half the time for files about 5 % larger (on the study's figures, RGB at 3 is
#: still smaller than the RGBA at 6 that matplotlib writes).
PNG_LEVEL = 3


def _plain_png(path, kw: dict) -> bool:
    fmt = kw.get("format")
    if fmt is None and isinstance(path, (str, Path)):
        fmt = Path(path).suffix.lstrip(".").lower()
    return fmt == "png" and set(kw) <= {"dpi", "format"}


def _save_png(fig, path, dpi) -> None:
    """What ``fig.savefig(path, dpi=dpi)`` writes, pixel for pixel, but as an RGB image
    when every pixel is opaque (matplotlib writes RGBA always: a quarter of the bytes to
    compress is the constant alpha), at zlib level :data:`PNG_LEVEL`.  The figure is drawn
    by ``savefig`` itself (into a raw RGBA buffer), with the same metadata (``Software``
    and the resolution)."""
    import io

    import matplotlib as mpl
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image, PngImagePlugin

    if not isinstance(fig.canvas, FigureCanvasAgg):  # savefig would draw on a canvas of its own
        fig.savefig(path, dpi=dpi)
        return
    if dpi is None:
        dpi = mpl.rcParams["savefig.dpi"]
    res = fig.dpi if dpi == "figure" else float(dpi)
    raw = io.BytesIO()
    fig.savefig(raw, format="rgba", dpi=res)
    rgba = np.asarray(fig.canvas.buffer_rgba())      # what that savefig drew, with its shape
    if rgba.nbytes != raw.getbuffer().nbytes:        # not the renderer it drew with
        fig.savefig(path, dpi=dpi)
        return
    h, w, _ = rgba.shape
    img = Image.frombuffer("RGBA", (w, h), rgba, "raw", "RGBA", 0, 1)
    if (rgba.view("<u4") >= 0xFF000000).all():    # every alpha 255: byte 3, read little-endian
        img = img.convert("RGB")
    info = PngImagePlugin.PngInfo()
    info.add_text("Software", f"Matplotlib version{mpl.__version__}, https://matplotlib.org/")
    img.save(path, format="png", pnginfo=info, dpi=(res, res), compress_level=PNG_LEVEL)


def raster_dpi(saves: Sequence[tuple[Path, dict]]) -> float | None:
    """The resolution of the first PNG among ``saves`` that names one (``None``: none)."""
    for path, kw in saves:
        if Path(path).suffix.lower() == ".png" and kw.get("dpi") not in (None, "figure"):
            return float(kw["dpi"])
    return None


def build_at(build: Callable[[], object], saves: Sequence[tuple[Path, dict]]):
    """``build()``'s figure, made at the resolution of its PNG (:func:`raster_dpi`).

    A figure laid out by ``fig.tight_layout()`` is measured (every text, tick and label)
    with the renderer of the figure's own resolution, and ``savefig`` renders the PNG
    with the renderer of its ``dpi``.  Made at that ``dpi``, the two are one renderer
    (matplotlib keeps a canvas's renderer while its size and resolution stay), and the
    PNG's draw finds the text already measured.  The figure is the same in inches and
    points; its layout is measured at the PNG's resolution instead of matplotlib's
    default 100 dpi, which moves it by a fraction of a pixel at most.
    """
    import matplotlib as mpl

    dpi = raster_dpi(saves)
    with mpl.rc_context({"figure.dpi": dpi} if dpi is not None else {}):
        return build()


def render(job: Job) -> list[bytes]:
    """The bytes of each file of ``job``, as :func:`draw` would write them (the figure
    built at its PNG's resolution, drawn once per file), kept in memory: each format is
    named by its path's suffix (or the ``format`` of its keyword arguments)."""
    import io

    import matplotlib.pyplot as plt

    build, saves = job
    fig = build_at(build, saves)
    out = []
    try:
        for path, kw in saves:
            kw = {"format": Path(path).suffix.lstrip(".").lower(), **kw}
            buf = io.BytesIO()
            save(fig, [(buf, kw)])
            out.append(buf.getvalue())
    finally:
        plt.close(fig)
    return out


def _one(i: int) -> int:
    import matplotlib.pyplot as plt

    build, saves = _JOBS[i]
    fig = build_at(build, saves)
    try:
        save(fig, saves)
    finally:
        plt.close(fig)
    return i


def draw(jobs: Sequence[Job], workers: int | None = None,
         meanwhile: Callable[[], None] | None = None) -> None:
    """Build and save every job's figure (see the module docstring); ``workers``: at most
    this many processes (default: the cores).  ``meanwhile()`` runs here while the
    workers draw (or first, where there are none)."""
    import multiprocessing as mp

    global _JOBS
    n = min(len(jobs), workers if workers is not None else cores())
    _JOBS = list(jobs)
    try:
        if n <= 1 or "fork" not in mp.get_all_start_methods():
            if meanwhile is not None:
                meanwhile()
            for i in range(len(_JOBS)):
                _one(i)
            return
        with forking():
            pool = mp.get_context("fork").Pool(n, initializer=_worker_signals)
        done = False
        try:
            drawn = pool.imap_unordered(_one, range(len(_JOBS)))
            if meanwhile is not None:
                meanwhile()
            for _ in drawn:
                pass
            done = True
        finally:
            if done:
                pool.close()             # the workers finish and exit by themselves
            else:
                pool.terminate()         # an error, or Ctrl-C: stop them
            pool.join()
    finally:
        _JOBS = []
