"""Figures drawn before the runs end (``armbench paper``'s control surfaces): written as
drawn only for the same controller's same values."""

from __future__ import annotations

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")

from armbench.report import write as W  # noqa: E402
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
    assert W._early_for(fz, other) == {}           # other values: drawn again
    assert W._EARLY == {}                           # and forgotten
    W.draw_fuzzy_early(fz, curves)
    drawn = W._EARLY["fig_surfaces"][1]
    assert drawn[0] == png                         # the PNG drawn again: the same bytes
    assert W._early_for(fz, curves) == {"fig_surfaces": drawn}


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
