"""Figures drawn in forked workers (``armbench.report.figure_pool``): the same files as
drawn here, errors raised here, and no worker left behind."""

import multiprocessing as mp

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from armbench.report.figure_pool import draw, save  # noqa: E402


def _fig(k):
    def build():
        fig, ax = plt.subplots(figsize=(3, 2))
        t = np.linspace(0, 1, 200)
        ax.plot(t, np.sin((k + 1) * 6 * t))
        ax.set_title(f"figure {k}")
        return fig
    return build


def _jobs(folder, n=5):
    return [(_fig(k), ((folder / f"f{k}.png", {"dpi": 60}), (folder / f"f{k}.svg", {})))
            for k in range(n)]


def test_workers_write_the_same_files_as_one_process(tmp_path):
    (tmp_path / "one").mkdir()
    (tmp_path / "many").mkdir()
    draw(_jobs(tmp_path / "one"), workers=1)
    draw(_jobs(tmp_path / "many"), workers=3)
    for k in range(5):
        assert (tmp_path / "one" / f"f{k}.png").read_bytes() == (tmp_path / "many" / f"f{k}.png").read_bytes()
        assert (tmp_path / "many" / f"f{k}.svg").stat().st_size > 0
    assert not mp.active_children()


def _broken():
    raise ValueError("no such data")


@pytest.mark.parametrize("workers", [1, 2])
def test_an_error_in_a_figure_is_raised_here_and_no_worker_is_left(tmp_path, workers):
    jobs = _jobs(tmp_path, 3) + [(_broken, ((tmp_path / "x.png", {}),))]
    with pytest.raises(ValueError, match="no such data"):
        draw(jobs, workers=workers)
    assert not mp.active_children()


def _laid_out(measured=False):
    """A laid-out figure; ``measured``: its text measurements counted in ``fig._measured``."""
    fig, (a, b) = plt.subplots(2, 1, figsize=(4, 3))
    if measured:
        fig._measured = _text_measures(fig)
    t = np.linspace(0, 1, 300)
    a.plot(t, np.cos(9 * t), label="cos")
    b.plot(t, t ** 2)
    a.set_title("a title")
    b.set_xlabel("t (s)")
    a.legend()
    fig.tight_layout()
    return fig


def _counting_draws(fig):
    n = [0]
    draw_ = fig.draw

    def counted(renderer):
        n[0] += 1
        return draw_(renderer)

    fig.draw = counted
    return n


def test_save_draws_a_laid_out_figure_once_per_file_and_writes_what_savefig_writes(tmp_path):
    plain, ours = _laid_out(), _laid_out()
    n_plain, n_ours = _counting_draws(plain), _counting_draws(ours)
    with matplotlib.rc_context({"svg.hashsalt": "armbench"}):
        for fig, stem in ((plain, "plain"), (ours, "ours")):
            saves = [(tmp_path / f"{stem}.png", {"dpi": 80}),
                     (tmp_path / f"{stem}.svg", {"metadata": {"Date": None}})]
            if fig is plain:
                for path, kw in saves:
                    fig.savefig(path, **kw)
            else:
                save(fig, saves)
    assert n_plain[0] == 4          # matplotlib: a layout pass and a render for each file
    assert n_ours[0] == 2
    assert (tmp_path / "plain.svg").read_bytes() == (tmp_path / "ours.svg").read_bytes()
    assert _pixels(tmp_path / "plain.png") == _pixels(tmp_path / "ours.png")
    plt.close(plain)
    plt.close(ours)


def _pixels(path):
    """A PNG's size, resolution, ``Software`` text and RGBA pixels (whatever its mode)."""
    from PIL import Image

    with Image.open(path) as im:
        return (im.size, tuple(round(v, 3) for v in im.info["dpi"]), im.info.get("Software"),
                np.asarray(im.convert("RGBA")).tobytes())


def _mode(path) -> str:
    from PIL import Image

    with Image.open(path) as im:
        return im.mode


@pytest.mark.parametrize("transparent", [False, True])
def test_a_png_has_savefigs_pixels_and_metadata_rgb_when_opaque(tmp_path, transparent):
    """``save`` writes a PNG of the pixels ``savefig`` writes (the same size, resolution and
    ``Software`` text), as RGB when every pixel is opaque (savefig: RGBA always) and as
    RGBA when any is not; and no larger than savefig's."""
    def build():
        fig, ax = plt.subplots(figsize=(3, 2))
        ax.plot(np.linspace(0, 1, 500), np.sin(np.linspace(0, 30, 500)), label="sin")
        ax.legend()
        if transparent:
            fig.patch.set_alpha(0.0)
            ax.patch.set_alpha(0.3)
        return fig

    plain, ours = build(), build()
    plain.savefig(tmp_path / "plain.png", dpi=90)
    save(ours, [(tmp_path / "ours.png", {"dpi": 90})])
    assert _pixels(tmp_path / "plain.png") == _pixels(tmp_path / "ours.png")
    assert _mode(tmp_path / "plain.png") == "RGBA"
    assert _mode(tmp_path / "ours.png") == ("RGBA" if transparent else "RGB")
    if not transparent:
        assert (tmp_path / "ours.png").stat().st_size < (tmp_path / "plain.png").stat().st_size
    plt.close(plain)
    plt.close(ours)


def test_a_png_with_other_options_or_another_canvas_is_savefigs_own(tmp_path):
    """Options beyond the resolution (here a tight bounding box), and a figure made
    without pyplot (no Agg canvas of its own), go to ``savefig`` unchanged."""
    from matplotlib.figure import Figure

    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot([0, 1], [1, 0])
    kw = {"dpi": 70, "bbox_inches": "tight"}
    fig.savefig(tmp_path / "plain.png", **kw)
    save(fig, [(tmp_path / "ours.png", kw)])
    assert (tmp_path / "plain.png").read_bytes() == (tmp_path / "ours.png").read_bytes()
    plt.close(fig)
    bare = Figure(figsize=(2, 2))
    bare.add_subplot().plot([0, 1], [0, 1])
    bare.savefig(tmp_path / "bare_plain.png", dpi=50)
    save(bare, [(tmp_path / "bare_ours.png", {"dpi": 50})])
    assert _pixels(tmp_path / "bare_plain.png") == _pixels(tmp_path / "bare_ours.png")


def test_save_keeps_a_real_layout_engine(tmp_path):
    """Only the placeholder that ``tight_layout`` leaves is dropped: a figure laid out by
    constrained layout is still laid out when saved, as ``savefig`` does it."""
    def build():
        fig, (a, b) = plt.subplots(1, 2, figsize=(4, 2), layout="constrained")
        a.plot([0, 1], [0, 1])
        b.set_ylabel("a long label that needs room")
        return fig

    plain, ours = build(), build()
    plain.savefig(tmp_path / "plain.png", dpi=60)
    save(ours, [(tmp_path / "ours.png", {"dpi": 60})])
    assert ours.get_layout_engine().__class__.__name__ == "ConstrainedLayoutEngine"
    assert _pixels(tmp_path / "plain.png") == _pixels(tmp_path / "ours.png")
    plt.close(plain)
    plt.close(ours)


@pytest.mark.skipif("fork" not in mp.get_all_start_methods(), reason="needs fork")
def test_workers_fork_with_this_process_objects_out_of_the_collectors_reach():
    """``forking()``: a worker's full collection walks only what it made; here, after the
    fork, every object is back with the collector, and a caller's own freeze is kept."""
    import gc
    import os

    from armbench._system import forking

    def child_sees_frozen() -> bool:
        with forking():
            pid = os.fork()
            if pid == 0:                               # the worker
                os._exit(0 if gc.get_freeze_count() > 0 else 1)
        _, code = os.waitpid(pid, 0)
        return os.waitstatus_to_exitcode(code) == 0

    assert gc.get_freeze_count() == 0
    assert child_sees_frozen()
    assert gc.get_freeze_count() == 0
    gc.freeze()
    try:
        n = gc.get_freeze_count()
        assert child_sees_frozen() and gc.get_freeze_count() >= n
    finally:
        gc.unfreeze()


def test_raster_dpi_is_the_first_png_that_names_one(tmp_path):
    from armbench.report.figure_pool import raster_dpi

    assert raster_dpi([(tmp_path / "a.svg", {}), (tmp_path / "a.png", {"dpi": 110})]) == 110
    assert raster_dpi([(tmp_path / "a.png", {}), (tmp_path / "b.PNG", {"dpi": 72})]) == 72
    assert raster_dpi([(tmp_path / "a.png", {"dpi": "figure"})]) is None
    assert raster_dpi([(tmp_path / "a.svg", {"dpi": 300})]) is None


def _text_measures(fig) -> list[int]:
    """Count the text measurements of every Agg renderer ``fig``'s canvas makes."""
    from matplotlib.backends.backend_agg import RendererAgg

    n = [0]
    canvas = fig.canvas
    get = canvas.get_renderer

    def counting():
        r = get()
        if not getattr(r, "_counted", False):
            measure = r.get_text_width_height_descent

            def counted(*a, **k):
                n[0] += 1
                return measure(*a, **k)

            r.get_text_width_height_descent = counted
            r._counted = True
        return r

    canvas.get_renderer = counting
    assert isinstance(get(), RendererAgg)
    return n


def test_a_figure_built_at_its_png_resolution_is_measured_once_for_layout_and_png(tmp_path):
    """``build_at``: ``tight_layout`` measures the text with the renderer the PNG is then
    drawn with, so drawing the PNG measures nothing again; built at matplotlib's default
    resolution, the PNG measures every text a second time.  The PNG's size is the same."""
    from PIL import Image

    from armbench.report.figure_pool import build_at

    def build():
        return _laid_out(measured=True)

    counts = {}
    for how in ("default", "at_png"):
        saves = [(tmp_path / f"{how}.png", {"dpi": 110})]
        with matplotlib.rc_context({"figure.dpi": 100}):
            fig = build() if how == "default" else build_at(build, saves)
        laid_out = fig._measured[0]
        save(fig, saves)
        counts[how] = (laid_out, fig._measured[0] - laid_out)
        plt.close(fig)
    assert counts["default"][0] > 0 and counts["at_png"][0] > 0
    assert counts["default"][1] >= counts["default"][0] // 2     # measured again
    assert counts["at_png"][1] == 0                              # found measured
    sizes = {Image.open(tmp_path / f"{h}.png").size for h in counts}
    assert sizes == {(440, 330)}


def test_render_keeps_in_memory_the_files_draw_writes(tmp_path):
    """``render``: a job's files as bytes, the PNG byte for byte what ``draw`` writes (the
    SVG aside: its ids are salted at random)."""
    from armbench.report.figure_pool import render

    job = _jobs(tmp_path, 1)[0]
    png, svg = render(job)
    draw([job], workers=1)
    assert png == (tmp_path / "f0.png").read_bytes()
    assert svg.startswith(b"<?xml") and b"<svg" in svg
