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


def _laid_out():
    fig, (a, b) = plt.subplots(2, 1, figsize=(4, 3))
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
    for ext in ("png", "svg"):
        assert (tmp_path / f"plain.{ext}").read_bytes() == (tmp_path / f"ours.{ext}").read_bytes()
    plt.close(plain)
    plt.close(ours)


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
    assert (tmp_path / "plain.png").read_bytes() == (tmp_path / "ours.png").read_bytes()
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
