"""`armbench paper` end to end on a shortened scenario."""

import csv
import json
import math
import re

import matplotlib.image as mpimg
import pytest

from helpers import run_cli, scenario_toml

pytestmark = pytest.mark.slow       # the whole study end to end

SHORT = scenario_toml("paper-short", 3.0, 0.001, (1.0, 2.0), """[[controllers]]
name = "fuzzy"
type = "fuzzy"
[[controllers]]
name = "pid"
type = "pid"
[[controllers]]
name = "mpc"
type = "mpc"
""",
                      integrator="record_dt = 0.002\n",
                      disturbance="amplitude = [20.0, 20.0]\n")


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    d = tmp_path_factory.mktemp("paper")
    sc = d / "short.toml"
    sc.write_text(SHORT)
    out = d / "out"
    p = run_cli("paper", "--scenario", str(sc), "--out", str(out), "--robustness-samples", "2",
                "--compare-trials", "1", "--compare-seeds", "1")
    assert p.returncode == 0, p.stderr
    return sc, out, p


def test_every_file_exists(study):
    _, out, p = study
    for f in ("metrics.json", "table3.csv", "table3.md", "table4.md", "report.md", "report.html",
              "scenario.toml", "timeseries_fuzzy.csv"):
        assert (out / f).is_file(), f
    figs = sorted((out / "figures").glob("*.png"))
    assert len(figs) == 15          # Figs. 4-15, the surfaces, Figs. 2-3, the transient
    for f in figs:
        img = mpimg.imread(f)
        assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 300
        assert f.with_suffix(".svg").read_text().lstrip().startswith("<?xml")
    assert "Table III" in p.stdout and "report" in p.stdout


def test_report_headline_and_robustness(study):
    """The report opens with what was reproduced; Table IV's robustness is the paired
    Monte-Carlo with its intervals; the transient starts off the reference."""
    _, out, _ = study
    md = (out / "report.md").read_text()
    head = md.split("## What was reproduced and what was not", 1)[1].split("\n## ", 1)[0]
    assert "Claim \"Fuzzy better than PID\"" in head and "Table III magnitudes, pid" in head
    assert "Robustness as degradation, paired Monte-Carlo of 2 perturbed arms" in head
    # the claims answered by the arena-tuned designs first; at 1 trial and 1 seed, below the
    # adequacy rule, with no verdict and the reason
    tuned = [ln for ln in head.splitlines() if "Arena-tuned designs (the physical arena" in ln]
    assert tuned and all(": undecided" in ln and "fewer than 3" in ln for ln in tuned)
    assert head.index("Arena-tuned designs") < head.index("paper-like designs")
    assert md.index("What was reproduced") < md.index("## Table III")
    doc = json.loads((out / "metrics.json").read_text())
    rb = doc["robustness"]
    assert rb["n_samples"] == 2 and "status_changes_with_step" in rb
    for name in ("fuzzy", "pid", "mpc"):
        r = rb["controllers"][name]
        assert sum(r["fractions"][k]["k"] for k in ("ok", "not_converged", "diverged")) == 2
        assert len(rb["samples"][name]["status"]) == 2
        f = doc["features"][name]
        assert f["robustness"]["fractions"] == r["fractions"]
        tr = f["transient"]
        assert tr["x0"] == [0.5, 0.0, 0.0, 0.0]
        assert [j["e0"] for j in tr["joints"]] == [0.5, -1.0]   # both positions off
        assert doc["controllers"][f"{name}_transient"]["status"] in ("ok", "not_converged")
    assert "## Robustness: paired Monte-Carlo (2 samples)" in md
    assert "Wilson" in md and "90th percentile" in md
    assert "A44 is off by a factor of about 100 (printed / computed = 99.9)" in md


def test_numbers_agree_across_outputs(study):
    _, out, _ = study
    doc = json.loads((out / "metrics.json").read_text())
    assert set(doc["paper"]) >= {"fuzzy", "pid", "mpc"}
    rows = {r["index"]: r for r in csv.DictReader((out / "table3.csv").open())}
    md = (out / "table3.md").read_text()
    report = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    for name in ("fuzzy", "pid", "mpc"):
        rec = doc["controllers"][name]
        for kind in ("IAE", "ITAE"):
            for i in range(4):
                row = rows[f"{kind}_e{i + 1}"]
                if rec[kind] is None:
                    assert row[f"{name}_ours"] == ""
                    continue
                v = rec[kind][i]
                assert float(row[f"{name}_ours"]) == v
                assert float(row[f"{name}_paper"]) == doc["paper"][name][kind][i]
                txt = f"{v:.4g}"
                assert txt in md and txt in report and txt in html
    assert "holds" in md or "does not hold" in md
    loose = [n for n in ("fuzzy", "pid", "mpc") if doc["controllers"][n]["status"] == "not_converged"]
    for v in doc["table3_verdicts"]:
        assert v["verdict"] in ("holds", "does not hold", "cannot be judged")
        if v["verdict"] != "cannot be judged":   # unsettled numbers are said to be unsettled
            assert bool(loose) == ("not converged under step halving" in v["evidence"])


def test_report_is_self_contained(study):
    _, out, _ = study
    html = (out / "report.html").read_text()
    pngs = list((out / "figures").rglob("*.png"))   # the paper's 15 and the comparison's
    assert len(list((out / "figures").glob("*.png"))) == 15
    assert html.count("data:image/png;base64,") == len(pngs) > 15
    assert not re.search(r'(src|href)="(http|//|figures/)', html)


def test_rerun_replaces_the_folder(study, tmp_path):
    sc, out, _ = study
    (out / "notes.txt").write_text("mine")      # a file put into the results folder
    before = sorted(p.name for p in out.iterdir())
    p = run_cli("paper", "--scenario", str(sc), "--out", str(out), "--robustness-samples", "0",
                "--compare-trials", "0", "--no-figures")
    assert p.returncode == 2 and "holds 'notes.txt', which armbench did not write" in p.stderr
    assert sorted(p.name for p in out.iterdir()) == before
    (out / "notes.txt").unlink()
    p = run_cli("paper", "--scenario", str(sc), "--out", str(out), "--robustness-samples", "0",
                "--compare-trials", "0", "--no-figures")
    assert p.returncode == 0, p.stderr
    assert not (out / "figures").exists()
    assert not list(out.parent.glob(".out.*"))


def test_bad_input(tmp_path):
    p = run_cli("paper", "--frobnicate")
    assert p.returncode == 2 and "Traceback" not in p.stderr
    blocker = tmp_path / "file"
    blocker.write_text("x")
    p = run_cli("paper", "--out", str(blocker / "sub"))
    assert p.returncode == 2 and "not a folder" in p.stderr
    assert p.stderr.strip().count("\n") == 0


def test_features_have_definitions(study):
    _, out, _ = study
    t4 = (out / "table4.md").read_text()
    for feat in ("robustness", "accuracy", "chattering", "smooth control", "fast tracking",
                 "feedback", "implementable"):
        assert f"## {feat}" in t4
    assert t4.count("Definition:") == 7
    doc = json.loads((out / "metrics.json").read_text())
    f = doc["features"]["pid"]
    assert not f["diverged"] and math.isfinite(f["iae_pos"])

