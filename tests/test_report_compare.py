"""The comparison report: any controller names, any plant size, diverged runs; written by
``armbench run`` and included by ``armbench paper`` for scenarios of any controllers."""

import json
import re
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from armbench.report.compare import write_comparison
from armbench.results import Convergence, Result, Status
from armbench.studies.folders import MARKER
from armbench.studies.paper import paper_roles
from armbench.studies.scenario import Scenario, builtin_scenario
from helpers import cli_main, scenario_toml

NAN = re.compile(r"\bnan\b", re.IGNORECASE)


def _result(name, n=3, gain=1.0, diverge_at=None, signals=None, disturbed=True, **extra):
    """A synthetic run of an ``n``-joint arm: states interleaved [q1, q1dot, ...]."""
    t = np.linspace(0.0, 5.0, 501)
    x_d = np.zeros((t.size, 2 * n))
    for k in range(n):
        x_d[:, 2 * k], x_d[:, 2 * k + 1] = np.sin(t + k), np.cos(t + k)
    x = x_d + gain * 0.1 * np.exp(-t)[:, None] * np.arange(1, 2 * n + 1)
    u = gain * np.sin(3 * t[:, None] + np.arange(n))
    d = np.zeros((t.size, n))
    if disturbed:
        d[(t >= 2) & (t < 3)] = 5.0
    e = x - x_d
    metrics = {"IAE": list(np.trapezoid(np.abs(e), t, axis=0)),
               "ITAE": list(np.trapezoid(t[:, None] * np.abs(e), t, axis=0)),
               "ISE": list(np.trapezoid(e ** 2, t, axis=0)),
               "ITSE": list(np.trapezoid(t[:, None] * e ** 2, t, axis=0)),
               "peak_error": list(np.abs(e).max(axis=0)),
               "effort": list(np.trapezoid(u ** 2, t, axis=0)),
               "peak_u": list(np.abs(u).max(axis=0)),
               "tv_u": list(np.abs(np.diff(u, axis=0)).sum(axis=0))}
    status, conv = Status.OK, Convergence((1e-3, 5e-4), (2e-4,), 1e-3, True)
    if diverge_at is not None:         # nan after the divergence, no indexes
        after = t > diverge_at
        x[after], u[after], d[after] = np.nan, np.nan, np.nan
        metrics, status, conv = None, Status.DIVERGED, Convergence((1e-3,), (), 1e-3, False)
    return Result(name, t, x, x_d, u, d, signals or {}, status, 1e-3, diverge_at, conv, metrics,
                  timing={"wall_s": 0.25}, **extra)


@pytest.fixture
def three_joints():
    return {
        "my ctrl": _result("my ctrl", signals={"gain": np.linspace(0.0, 1.0, 501)}),
        "alpha": _result("alpha", gain=2.0, warnings=("its scheduler never fired",),
                         flags=("rules_never_fired",)),
        "beta": _result("beta", gain=3.0, diverge_at=1.7),
    }


def _listed(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()}


def test_report_sized_from_the_data_with_any_names(tmp_path, three_joints):
    sc = builtin_scenario("paper")
    files = write_comparison(tmp_path, sc, three_joints)
    assert files[:2] == ["report.md", "report.html"]
    assert set(files) == _listed(tmp_path)                 # every file written is returned
    pngs = [f for f in files if f.endswith(".png")]
    assert {"figures/positions.png", "figures/errors.png", "figures/inputs.png",
            "figures/disturbance.png", "figures/signals_my_ctrl.png"} == set(pngs)
    heights = {}
    for f in pngs:
        img = mpimg.imread(tmp_path / f)
        assert img.ndim == 3 and img.shape[1] > 300
        heights[f] = img.shape[0]
    assert heights["figures/positions.png"] > 2 * heights["figures/signals_my_ctrl.png"]  # 3 panels
    md = (tmp_path / "report.md").read_text()
    html = (tmp_path / "report.html").read_text()
    for text in (md, html):
        assert "my ctrl" in text and "alpha" in text and "beta" in text
        assert sc.hash() in text and "two_link" in text and "fv1" in text
        assert "diverged at t = 1.7 s" in text and not NAN.search(text)
        for col in ("e(q1)", "e(q3dot)", "u3"):            # 6 states, 3 inputs
            assert col in text
        assert "rules_never_fired" in text and "its scheduler never fired" in text
    # the smallest value of each column is marked, and only among runs with numbers
    iae = three_joints["my ctrl"].metrics["IAE"]
    row = next(line for line in md.splitlines() if line.startswith("| my ctrl | ok |"))
    assert row.count("**") == 2 * 6 and f"**{iae[0]:.4g}**" in row
    row = next(line for line in md.splitlines() if line.startswith("| beta | diverged"))
    assert "**" not in row and row.count("—") == 6
    # self-contained page: CSS inline, figures as relative files
    assert "<style>" in html and "<link" not in html and "<script" not in html
    assert 'src="figures/positions.png"' in html and "data:image" not in html


def test_names_from_the_result_where_it_has_them(tmp_path):
    r = _result("one", n=1, disturbed=False)
    r.state_names = ["x", "v"]
    r.input_names = ["force"]
    files = write_comparison(tmp_path, builtin_scenario("paper"), {"one": r})
    md = (tmp_path / "report.md").read_text()
    assert "e(x)" in md and "e(v)" in md and "| force |" in md
    assert "figures/disturbance.png" not in files and "No disturbance was applied" in md
    assert "**" not in "".join(line for line in md.splitlines() if line.startswith("| one | ok"))


def test_no_figures_and_an_all_diverged_comparison(tmp_path):
    res = {"a": _result("a", n=2, diverge_at=0.0), "b": _result("b", n=2, diverge_at=2.5)}
    (tmp_path / "none").mkdir()
    files = write_comparison(tmp_path / "none", builtin_scenario("paper"), res, figures=False)
    assert files == ["report.md", "report.html"] and not (tmp_path / "none" / "figures").exists()
    assert "Figures were not written" in (tmp_path / "none" / "report.md").read_text()
    files = write_comparison(tmp_path, builtin_scenario("paper"), res)
    assert "figures/positions.png" in files
    md = (tmp_path / "report.md").read_text()
    assert "diverged at t = 0 s" in md and "diverged at t = 2.5 s" in md and not NAN.search(md)


def test_compare_modules_name_no_paper_controller():
    src = Path(__file__).parents[1] / "src" / "armbench" / "report"
    for f in ("compare.py", "compare_figures.py", "render.py"):
        text = (src / f).read_text().lower()
        assert not re.search(r"fuzzy|\bpid\b|\bmpc\b", text), f


RUN = scenario_toml("small", 0.2, 0.001, (0.05, 0.1), """[[controllers]]
name = "my-pid"
type = "pid"
[[controllers]]
name = "alpha"
type = "mpc"
""", integrator="record_dt = 0.002\n", disturbance="amplitude = [20.0, 20.0]\n")


def test_run_writes_the_report_and_lists_it_in_the_marker(tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_text(RUN)
    out = tmp_path / "res"
    code, stdout, err = cli_main("run", scen, "--out", out)
    assert code == 0, err
    assert f"report: {out / 'report.html'}" in stdout
    listed = set(json.loads((out / MARKER).read_text())["files"])
    assert {"report.md", "report.html", "figures/positions.png", "figures/errors.png",
            "figures/inputs.png", "figures/disturbance.png"} <= listed
    assert listed == _listed(out) - {MARKER}
    md = (out / "report.md").read_text()
    doc = json.loads((out / "metrics.json").read_text())
    for name in ("my-pid", "alpha"):
        assert f"{doc['controllers'][name]['IAE'][0]:.4g}" in md
    # --no-figures replaces the folder: no figures, and the marker says so
    code, stdout, err = cli_main("run", scen, "--out", out, "--no-figures")
    assert code == 0, err
    listed = set(json.loads((out / MARKER).read_text())["files"])
    assert not (out / "figures").exists() and not any(f.startswith("figures/") for f in listed)
    assert {"report.md", "report.html"} <= listed == _listed(out) - {MARKER}
    assert "Figures were not written" in (out / "report.md").read_text()


def _scenario(controllers: str) -> Scenario:
    import tomllib

    return Scenario.from_dict(tomllib.loads(scenario_toml("s", 1.0, 0.001, (0.2, 0.4),
                                                          controllers)))


def test_paper_roles_by_name_then_by_type():
    assert paper_roles(builtin_scenario("paper")) == ({"fuzzy": "fuzzy", "pid": "pid",
                                                       "mpc": "mpc"}, [])
    roles, left = paper_roles(_scenario('[[controllers]]\nname = "fz"\ntype = "fuzzy"\n'
                                        '[[controllers]]\nname = "a"\ntype = "pid"\n'
                                        '[[controllers]]\nname = "b"\ntype = "pid"\n'))
    assert roles == {"fuzzy": "fz"}
    text = " ".join(f"{x['part']}: {x['reason']}" for x in left)
    assert "2 controllers of type pid (a, b)" in text and "no controller of type mpc" in text
    assert "MPC variants" in text
    roles, left = paper_roles(_scenario('[[controllers]]\nname = "x"\ntype = "pid"\n'))
    assert roles == {"pid": "x"} and "fuzzy gains figure" in " ".join(x["part"] for x in left)


PAPER_RENAMED = scenario_toml("paper-renamed", 3.0, 0.001, (1.0, 2.0), """[[controllers]]
name = "fz"
type = "fuzzy"
[[controllers]]
name = "my-pid"
type = "pid"
[[controllers]]
name = "alpha"
type = "pid"
[[controllers]]
name = "m"
type = "mpc"
""", integrator="record_dt = 0.002\n", disturbance="amplitude = [20.0, 20.0]\n")


@pytest.mark.slow
def test_paper_with_renamed_controllers(tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_text(PAPER_RENAMED)
    out = tmp_path / "out"
    code, stdout, err = cli_main("paper", "--scenario", scen, "--out", out,
                                 "--robustness-samples", "2", "--compare-trials", "0")
    assert code == 0, err
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["paper_roles"] == {"fuzzy": "fz", "mpc": "m"}
    assert any("pid" in x["part"] for x in doc["paper_left_out"])
    assert set(doc["features"]) == {"fz", "m"}
    assert set(doc["controllers"]) >= {"fz", "my-pid", "alpha", "m", "mpc_preview"}
    header = (out / "table3.csv").read_text().splitlines()[0].split(",")
    assert header == ["index"] + [f"{n}_{k}" for n in ("fuzzy", "mpc")
                                  for k in ("ours", "paper", "ratio")]
    verdicts = {v["claim"]: v["verdict"] for v in doc["table3_verdicts"]}
    assert verdicts["Fuzzy better than PID"] == "cannot be judged"
    assert verdicts["Fuzzy better than MPC"] in ("holds", "does not hold")
    md = (out / "report.md").read_text()
    assert "the paper's fuzzy is played by `fz`" in md and "left out, since" in md
    assert "## Every controller: the comparison" in md
    for name in ("fz", "my-pid", "alpha", "m"):
        assert f"| {name} |" in md
    assert (out / "figures" / "fig05_fuzzy_gains.png").exists()
    # the comparison draws only what the paper's figures (every controller overlaid) lack
    assert not (out / "figures" / "comparison" / "positions.png").exists()
    assert "The joint positions (Figs. 6 and 8)" in md and "not drawn again here" in md
    assert "left out:" in stdout and "fuzzy (fz)" in stdout
    listed = set(json.loads((out / MARKER).read_text())["files"])
    assert "figures/comparison/signals_fz.png" in listed
    assert not any(f.startswith("figures/comparison/positions") for f in listed)


def test_covered_figures_are_not_drawn_and_the_rest_are(tmp_path):
    from armbench.report.compare_figures import CHANNEL_FIGURES, write_comparison_figures

    sig = {"gain": np.linspace(0.0, 1.0, 501), "flag": np.zeros(501)}
    runs = {"a": _result("a", n=2, signals=sig), "b": _result("b", n=2, gain=2.0)}
    every = {p for p, _ in write_comparison_figures(tmp_path / "all", runs)}
    assert every == {f"figures/{s}.png" for s in CHANNEL_FIGURES} | {"figures/signals_a.png"}
    some = write_comparison_figures(tmp_path / "some", runs,
                                    covered=frozenset({"positions", "disturbance"}),
                                    covered_signals={"a": frozenset({"gain"})})
    assert {p for p, _ in some} == every - {"figures/positions.png", "figures/disturbance.png"}
    assert _listed(tmp_path / "some") == {p for p, _ in some}
    none = write_comparison_figures(tmp_path / "none", runs, covered=frozenset(CHANNEL_FIGURES),
                                    covered_signals={"a": frozenset(sig)})
    assert none == [] and _listed(tmp_path / "none") == set()


def test_what_the_paper_figures_cover_and_the_note_that_says_so():
    """Only an arm of four states and two inputs, and only the figures whose paper
    figures were all written; the comparison section then says where they are."""
    from armbench.report.compare import comparison_blocks
    from armbench.report.write import PAPER_GAINS, PAPER_SHOWS, covered_by_paper
    from armbench.studies.paper import PaperStudy

    sc = builtin_scenario("paper")
    gains = {"K1": np.ones(501), "K3": np.ones(501), "no_fire": np.zeros(501)}
    two = PaperStudy(sc, {"fuzzy": _result("fuzzy", n=2, signals=gains),
                          "pid": _result("pid", n=2)})
    every = [s for stems, _ in PAPER_SHOWS.values() for s in stems] + [PAPER_GAINS[0]]
    covered, signals, note = covered_by_paper(two, every)
    assert covered == set(PAPER_SHOWS) and signals == {"fuzzy": {"K1", "K3"}}
    assert note.startswith("The joint positions (Figs. 6 and 8), the tracking errors")
    assert "the disturbance (Fig. 4) and the fuzzy gains K1, K3 (Fig. 5) of these runs" in note
    covered, signals, note = covered_by_paper(two, [s for s in every if s != "fig12_e3"])
    assert covered == {"positions", "inputs", "disturbance"} and "errors" not in note
    covered, signals, note = covered_by_paper(two, every[:-1])
    assert signals == {} and "K1" not in note
    assert covered_by_paper(two, []) == (frozenset(), {}, None)
    three = PaperStudy(sc, {"fuzzy": _result("fuzzy", n=3, signals=gains)})
    assert covered_by_paper(three, every) == (frozenset(), {}, None)
    blocks = comparison_blocks(sc, two.main, [], shown_elsewhere=note)
    texts = [b.content for b in blocks if b.kind == "p"]
    assert note in texts and not any("No disturbance was applied" in t for t in texts)
