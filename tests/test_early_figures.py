"""Figures drawn before the runs end (``armbench paper``'s control surfaces): written as
drawn only for the same controller's same values."""

from __future__ import annotations

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")

from armbench.report import paper_figures as W  # noqa: E402
from armbench.report.figures import surfaces_key, write_figures  # noqa: E402
from armbench.report.fuzzy_data import FuzzyCurves, fuzzy_curves  # noqa: E402


@pytest.fixture(scope="module")
def paper_fuzzy_values():
    from armbench.studies.scenario import builtin_scenario

    sc = builtin_scenario("paper")
    fz = next(c for c in sc.controllers if c.type == "fuzzy").build()
    return fz, fuzzy_curves(fz)


def test_the_digest_names_what_the_surfaces_show(paper_fuzzy_values):
    fz, curves = paper_fuzzy_values
    key = surfaces_key(fz, curves)
    assert key == surfaces_key(fz, fuzzy_curves(fz))          # the same values again
    g0, g1, z = curves.surfaces[0]
    moved = FuzzyCurves(((g0, g1, z + 1e-12),) + curves.surfaces[1:], curves.sets)
    assert surfaces_key(fz, moved) != key
    assert surfaces_key(fz, None) is None


def test_early_figures_are_written_as_drawn_only_for_the_same_values(paper_fuzzy_values):
    fz, curves = paper_fuzzy_values
    W.draw_fuzzy_early(fz, curves)
    assert set(W._EARLY) == {"fig_surfaces"}
    png, svg = W._EARLY["fig_surfaces"][1]
    assert png.startswith(b"\x89PNG") and b"<svg" in svg
    g0, g1, z = curves.surfaces[1]
    other = FuzzyCurves(curves.surfaces[:1] + ((g0, g1, np.flipud(z)),), curves.sets)
    assert W.early_surfaces(fz, other) == {}           # other values: drawn again
    assert W._EARLY == {}                           # and forgotten
    W.draw_fuzzy_early(fz, curves)
    drawn = W._EARLY["fig_surfaces"][1]
    assert drawn[0] == png                         # the PNG drawn again: the same bytes
    assert W.early_surfaces(fz, curves) == {"fig_surfaces": drawn}


def test_write_figures_writes_a_drawn_figure_as_it_is(tmp_path, paper_fuzzy_values):
    """Handed a figure's bytes, ``write_figures`` writes them and does not queue it; the
    other figures are queued as before."""
    from armbench.integrators import RK4
    from armbench.results import Result  # noqa: F401  (the runs' type)
    from armbench.simulate import simulate
    from armbench.studies.scenario import builtin_scenario

    fz, curves = paper_fuzzy_values
    sc = builtin_scenario("paper")
    r = simulate(sc.plant.build(), fz, sc.reference.build(), sc.disturbance.build(), 0.2,
                 x0=sc.x0, integrator=RK4(1e-3, check=False), record_dt=1e-3)
    queue: list = []
    drawn = {"fig_surfaces": [b"png bytes", b"svg bytes"]}
    pngs = write_figures({"fuzzy": r}, tmp_path, fz, "fuzzy", queue=queue, curves=curves,
                         drawn=drawn)
    assert (tmp_path / "fig_surfaces.png").read_bytes() == b"png bytes"
    assert (tmp_path / "fig_surfaces.svg").read_bytes() == b"svg bytes"
    queued = {saves[0][0].stem for _, saves in queue}
    assert "fig_surfaces" not in queued and "fig02_03_membership" in queued
    assert tmp_path / "fig_surfaces.png" in pngs


@pytest.fixture(scope="module")
def short_study(tmp_path_factory):
    """A short study of the three paper controllers, its results as they came."""
    from armbench.studies.paper import run_paper_study
    from armbench.studies.scenario import load_scenario
    from helpers import scenario_toml

    f = tmp_path_factory.mktemp("sc") / "s.toml"
    f.write_text(scenario_toml("short", 1.0, 0.001, (0.4, 0.6), "".join(
        f'[[controllers]]\nname = "{n}"\ntype = "{n}"\n' for n in ("fuzzy", "pid", "mpc"))))
    sc = load_scenario(f)
    came: list = []
    st = run_paper_study(sc, robustness_samples=0, workers=2,
                         on_result=lambda key, r: came.append((key, r)))
    return sc, st, came


def test_each_result_is_handed_on_once_and_the_figures_runs_are_the_studys(short_study):
    from armbench.studies.paper import FIGURE_KINDS, figure_runs, paper_jobs

    sc, st, came = short_study
    jobs = paper_jobs(sc, build=False)
    assert sorted(map(repr, (k for k, _ in came))) == sorted(map(repr, (j[0] for j in jobs)))
    res: dict = {}
    part = None
    for k, r in came:
        assert part is None                     # complete only once every run it needs is in
        res[k] = r
        part = figure_runs(sc, jobs, res)
        if part is not None:
            break
    assert part is not None
    shown = {j[0] for j in jobs if j[1] in FIGURE_KINDS}
    assert set(res) >= shown
    for mine, theirs in ((part.main, st.main), (part.transient, st.transient)):
        assert list(mine) == list(theirs) and all(mine[k] is theirs[k] for k in mine)


def test_figures_drawn_ahead_are_the_files_drawn_at_the_end(short_study, tmp_path):
    """``draw_figures_early`` then ``write_paper_outputs(early=token)``: the same files as
    the folder drawn at the end (PNGs and time series byte for byte; SVGs are salted); a
    token that names nothing draws at the end."""
    from armbench._cli_paper import FiguresAhead
    from armbench.report.write import write_paper_outputs

    sc, st, _ = short_study

    class Here:                  # the report's process, here
        def ahead(self, name, *args):
            getattr(W, name)(*args)
            return True

    ahead = FiguresAhead(sc, Here(), {})
    for k, r in short_study[2]:
        ahead(k, r)
    token = ahead.token(st)
    assert token is not None and W._FIGURES.keys() == {token}
    write_paper_outputs(st, tmp_path / "ahead", early=token)
    assert W._FIGURES == {}
    write_paper_outputs(st, tmp_path / "end", early="no such token")
    a, b = tmp_path / "ahead", tmp_path / "end"
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    same = [f for f in files if f.suffix in (".png", ".csv")]
    assert len(same) > 10
    for f in same:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f
    other = type(st)(st.scenario, dict(st.main), transient=dict(st.transient))
    other.main[next(iter(other.main))] = st.transient[next(iter(st.transient))]
    assert ahead.token(other) is None           # other runs: not the figures drawn
