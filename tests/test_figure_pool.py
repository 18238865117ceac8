"""Figures drawn in forked workers (``armbench.report.figure_pool``): the same files as
drawn here, errors raised here, and no worker left behind."""

import multiprocessing as mp

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from armbench.report.figure_pool import draw  # noqa: E402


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
