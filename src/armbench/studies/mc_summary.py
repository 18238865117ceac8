"""Summaries of a Monte-Carlo run: intervals, paired comparisons, a robustness verdict."""

from __future__ import annotations

import itertools
import math

import numpy as np

from .mc_stats import quantile_ci, status_fractions

__all__ = ["preload", "status_lines", "summarize", "summary_markdown", "write_plots"]

METRICS = ["iae_pos"] + [f"IAE_e{i}" for i in range(1, 5)] + [f"ITAE_e{i}" for i in range(1, 5)]


def metric_names(df) -> list[str]:
    """The summarised columns of a results table: ``iae_pos`` and each state's IAE, ITAE."""
    cols = [c for c in df.columns if c.startswith(("IAE_e", "ITAE_e"))]
    return ["iae_pos"] + sorted((c for c in cols if c.startswith("IAE")), key=lambda c: int(c[5:])) \
        + sorted((c for c in cols if c.startswith("ITAE")), key=lambda c: int(c[6:]))


def preload() -> None:
    """Import what the summary and the plots need (scipy.stats, matplotlib with Agg).

    Run in a thread while the chunks compute (on Dask workers, or on threads that
    release the GIL), so the imports are done by the time the results arrive.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401
    import scipy.stats  # noqa: F401


def _boot_cis(x: np.ndarray, rng: np.random.Generator, n: int = 2000, level: float = 0.95):
    """Percentile bootstrap intervals of the mean of each column of ``x (size, k)``.

    Every resample of the rows is held as counts (how often each row was drawn), so
    one set of ``n`` resamples serves all columns (one matrix product).
    """
    x = np.asarray(x, dtype=float)
    x = x[:, None] if x.ndim == 1 else x
    if x.shape[0] == 0:
        return [(math.nan, math.nan)] * x.shape[1]
    size = x.shape[0]
    idx = rng.integers(0, size, (n, size)) + (np.arange(n) * size)[:, None]
    counts = np.bincount(idx.ravel(), minlength=n * size).reshape(n, size)
    means = counts @ x / size
    a = (1 - level) / 2
    lo, hi = np.quantile(means, [a, 1 - a], axis=0)
    return [(float(u), float(v)) for u, v in zip(lo, hi, strict=True)]


def _boot_ci(x: np.ndarray, rng: np.random.Generator, n: int = 2000, level: float = 0.95):
    return _boot_cis(np.asarray(x, dtype=float)[:, None], rng, n, level)[0]


def position_label(df) -> str:
    """``IAE(e1)+IAE(e3)+...``: what ``iae_pos`` sums, the IAE of each joint's position."""
    nx = sum(1 for c in df.columns if c.startswith("IAE_e"))
    return "+".join(f"IAE(e{2 * j + 1})" for j in range(max(nx // 2, 1)))


def summarize(df, seed: int = 0) -> dict:
    """Per controller and metric: counts, mean with bootstrap 95 % interval, quantiles;
    paired comparisons on IAE(e1)+IAE(e3); and which controller is most robust."""
    from scipy.stats import wilcoxon

    rng = np.random.default_rng(seed)
    ctrls = list(dict.fromkeys(df["controller"]))
    out: dict = {"controllers": {}, "paired": [], "n_samples": int(df["sample"].nunique()),
                 "iae_pos": position_label(df)}
    if "redraws" in df:
        per = df.groupby("sample")["redraws"].first()
        out["redrawn_samples"] = int((per > 0).sum())
    changes = 0
    for c in ctrls:
        d = df[df["controller"] == c]
        ok = d[d["status"] != "diverged"]
        rec = {"n": int(len(d)), "diverged": int((d["status"] == "diverged").sum()),
               "not_converged": int((d["status"] == "not_converged").sum()), "metrics": {}}
        if "step_change" in d:
            ch = ok["step_change"].to_numpy(dtype=float)
            fin = ch[np.isfinite(ch)]
            rec["step"] = float(d["step"].iloc[0])
            rec["step_change_max"] = float(np.max(fin)) if fin.size else None
            rec["check_diverged"] = int(ch.size - fin.size)   # diverged at one step only
        if "diverged_main" in d:
            dm = d["diverged_main"].to_numpy(dtype=bool)
            dc = d["diverged_check"].to_numpy(dtype=bool)
            rec["status_changes_with_step"] = int((dm != dc).sum())
            rec["diverged_at_step_only"] = int((dm & ~dc).sum())
            rec["diverged_at_check_step_only"] = int((~dm & dc).sum())
            changes += rec["status_changes_with_step"]
        rec["fractions"] = status_fractions(d["status"])
        worst = np.where(d["status"].to_numpy() == "diverged", np.inf,
                         d["iae_pos"].to_numpy(dtype=float))
        rec["iae_pos_median"] = quantile_ci(worst, 0.5)
        rec["iae_pos_q90"] = quantile_ci(worst, 0.9)
        names = metric_names(df)
        cis = _boot_cis(ok[names].to_numpy(dtype=float), rng)
        for m, (lo, hi) in zip(names, cis, strict=True):
            x = ok[m].to_numpy(dtype=float)
            if x.size == 0:
                rec["metrics"][m] = None
                continue
            rec["metrics"][m] = {"mean": float(x.mean()), "ci95": [lo, hi],
                                 "median": float(np.median(x)),
                                 "q05": float(np.quantile(x, 0.05)),
                                 "q95": float(np.quantile(x, 0.95)), "max": float(x.max())}
        out["controllers"][c] = rec
    if "diverged_main" in df:      # samples (of any controller) diverged at one step only
        out["status_changes_with_step"] = changes
    piv = df.pivot(index="sample", columns="controller", values="iae_pos")
    stat = df.pivot(index="sample", columns="controller", values="status")
    for a, b in itertools.combinations(ctrls, 2):
        both = (stat[a] != "diverged") & (stat[b] != "diverged")
        diff = (piv[a] - piv[b])[both].to_numpy(dtype=float)
        rec = {"a": a, "b": b, "n_paired": int(both.sum()),
               "a_only_diverged": int(((stat[a] == "diverged") & (stat[b] != "diverged")).sum()),
               "b_only_diverged": int(((stat[b] == "diverged") & (stat[a] != "diverged")).sum())}
        if diff.size:
            lo, hi = _boot_ci(diff, rng)
            rec.update({"mean_diff": float(diff.mean()), "ci95": [lo, hi],
                        "a_wins": float((diff < 0).mean())})
            nz = diff[diff != 0]
            rec["wilcoxon_p"] = float(wilcoxon(nz).pvalue) if nz.size >= 10 else None
        out["paired"].append(rec)
    # most robust: fewest divergences, then the smallest 95th percentile of IAE(e1)+IAE(e3)
    def key(c):
        r = out["controllers"][c]
        q95 = r["metrics"]["iae_pos"]["q95"] if r["metrics"]["iae_pos"] else math.inf
        return (r["diverged"], q95)
    ranking = sorted(ctrls, key=key)
    out["ranking"] = ranking
    top = out["controllers"][ranking[0]]
    m = top["metrics"]["iae_pos"]
    out["all_diverged"] = [c for c in ctrls if out["controllers"][c]["metrics"]["iae_pos"] is None]
    out["verdict"] = (
        f"most robust: {ranking[0]} ({top['diverged']} of {top['n']} samples diverged; "
        f"{out['iae_pos']} mean {m['mean']:.4g} [95 % CI {m['ci95'][0]:.4g}, {m['ci95'][1]:.4g}], "
        f"95th percentile {m['q95']:.4g})" if m else "most robust: none (every controller "
        "diverged on every sample)")
    if m and out["all_diverged"]:
        out["verdict"] += (f"; every sample diverged for {', '.join(out['all_diverged'])}")
    return out


def _check_div(r: dict) -> str:
    n = r.get("check_diverged", 0)
    if "diverged_at_step_only" in r and n:
        return (f", {n} of them because they diverged at one of the two steps only: "
                f"{r['diverged_at_step_only']} at the step, "
                f"{r['diverged_at_check_step_only']} at the check step")
    return f", {n} of them because the run at the check step diverged" if n else ""


def _ci(v: dict) -> str:
    return f"{v['value']:.4g} [{v['ci95'][0]:.4g}, {v['ci95'][1]:.4g}]"


def status_lines(s: dict) -> list[str]:
    """The status fractions with Wilson intervals and the median and 90th percentile of
    ``iae_pos`` (diverged samples as +inf) with order-statistic intervals, as a table."""
    out = [f"Status of each sample (diverged: at the step and at the check step; diverged at "
           f"one step only counts as not converged: {s.get('status_changes_with_step', 0)} "
           "sample runs changed status with the step) and the median and 90th percentile of "
           f"{s.get('iae_pos', 'iae_pos')} over every sample, a diverged one counting as +inf "
           "(95 % intervals: Wilson for fractions, order statistics for percentiles).", "",
           "| controller | ok | not converged | diverged | diverged at one step only | "
           "median [95 % CI] | 90th percentile [95 % CI] |", "|---|---|---|---|---|---|---|"]
    for c, r in s["controllers"].items():
        f = r.get("fractions")
        if not f:
            continue
        cells = [f"{f[k]['fraction']:.1%} [{f[k]['wilson95'][0]:.1%}, {f[k]['wilson95'][1]:.1%}]"
                 for k in ("ok", "not_converged", "diverged")]
        out.append(f"| {c} | {' | '.join(cells)} | {r.get('status_changes_with_step', '—')} | "
                   f"{_ci(r['iae_pos_median'])} | {_ci(r['iae_pos_q90'])} |")
    return out + [""]


def _numerics_lines(s: dict) -> list[str]:
    """Steps, the per-sample step check and the fuzzy inference used, in words."""
    pl = s.get("plan") or {}
    out = ["## Numerics", ""]
    rtol = pl.get("rtol")
    for c, r in s["controllers"].items():
        if "step" not in r:
            continue
        chk = (pl.get("check_steps") or {}).get(c)
        mx = r.get("step_change_max")
        chk = "—" if chk is None else f"{chk:g}"
        tol = "the tolerance" if rtol is None else f"{rtol:g}"
        out.append(f"- {c}: RK4 at {r['step']:g} s, each sample checked against "
                   f"{chk} s: {r['n'] - r['diverged'] - r['not_converged']} ok, "
                   f"{r['not_converged']} not converged (IAE/ITAE changed by more than "
                   f"{tol}{_check_div(r)}), {r['diverged']} diverged; largest change "
                   f"{'—' if mx is None else f'{mx:.2g}'}.")
    inf = pl.get("fuzzy_inference")
    if inf == "table":
        for c, tc in (pl.get("table_check") or {}).items():
            errs = ", ".join(f"{k} {v['max_abs_error']:.3g} ({v['relative_to_range']:.2%} of its "
                             f"range, {v['points'][0]} x {v['points'][1]} points)"
                             for k, v in (tc.get("tables") or {}).items())
            out.append(f"- {c}: fuzzy inference by lookup table (largest deviation from the "
                       f"exact inference: {errs}); on the nominal arm it moves IAE and ITAE by "
                       f"at most {tc['nominal_max_relative_deviation']:.2g} (relative) from "
                       f"the exact inference.  `--fuzzy-inference exact` runs the exact "
                       f"inference on every sample.")
    elif inf:
        out.append(f"- fuzzy inference: {inf}.")
    for n in pl.get("notes") or []:
        out.append(f"- {n}")
    return out + [""]


def summary_markdown(s: dict) -> str:
    lines = [f"# Monte-Carlo summary ({s['n_samples']} paired samples)", "", s["verdict"], "",
             f"Samples redrawn because the draw was not a physical arm (inertia matrix not "
             f"positive definite): {s.get('redrawn_samples', 0)}.", ""]
    lines += _numerics_lines(s)
    lines += status_lines(s)
    lines += [
             "## Per controller (non-diverged samples)", "",
             "| controller | diverged | metric | mean | 95 % CI | median | q05 | q95 |",
             "|---|---|---|---|---|---|---|---|"]
    for c, r in s["controllers"].items():
        for m, v in r["metrics"].items():
            if v is None:
                lines.append(f"| {c} | {r['diverged']}/{r['n']} | {m} | — | — | — | — | — |")
                continue
            lines.append(f"| {c} | {r['diverged']}/{r['n']} | {m} | {v['mean']:.4g} | "
                         f"[{v['ci95'][0]:.4g}, {v['ci95'][1]:.4g}] | {v['median']:.4g} | "
                         f"{v['q05']:.4g} | {v['q95']:.4g} |")
    lines += ["", f"## Paired comparisons of {s.get('iae_pos', 'IAE(e1)+IAE(e3)')} "
              "(a - b; negative: a better)", "",
              "| a | b | paired n | mean diff | 95 % CI | a wins | Wilcoxon p | only a diverged | "
              "only b diverged |", "|---|---|---|---|---|---|---|---|---|"]
    for p in s["paired"]:
        if "mean_diff" not in p:
            lines.append(f"| {p['a']} | {p['b']} | 0 | — | — | — | — | {p['a_only_diverged']} | "
                         f"{p['b_only_diverged']} |")
            continue
        pv = "—" if p.get("wilcoxon_p") is None else f"{p['wilcoxon_p']:.3g}"
        lines.append(f"| {p['a']} | {p['b']} | {p['n_paired']} | {p['mean_diff']:.4g} | "
                     f"[{p['ci95'][0]:.4g}, {p['ci95'][1]:.4g}] | {p['a_wins']:.1%} | {pv} | "
                     f"{p['a_only_diverged']} | {p['b_only_diverged']} |")
    return "\n".join(lines) + "\n"


def write_plots(df, folder) -> list:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..report.figure_pool import save

    folder.mkdir(parents=True, exist_ok=True)
    ctrls = list(dict.fromkeys(df["controller"]))
    paths = []
    fig, ax = plt.subplots(figsize=(7, 4))
    data = [np.log10(df[(df["controller"] == c) & (df["status"] != "diverged")]["iae_pos"]
                     .to_numpy(dtype=float)) for c in ctrls]
    ax.boxplot([d if d.size else [np.nan] for d in data], tick_labels=ctrls, showfliers=True)
    ax.set_ylabel(f"log10 ({position_label(df)})  (rad s)")
    ax.set_title("IAE over perturbed arms (diverged samples excluded, counted in the summary)",
                 fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    p = folder / "iae_distribution.png"
    save(fig, [(p, {"dpi": 110})])
    plt.close(fig)
    paths.append(p)
    piv = df.pivot(index="sample", columns="controller", values="iae_pos")
    pairs = list(itertools.combinations(ctrls, 2))
    if pairs:
        fig, axes = plt.subplots(1, len(pairs), figsize=(4 * len(pairs), 3.4), squeeze=False)
        for ax, (a, b) in zip(axes[0], pairs, strict=True):
            d = (piv[a] - piv[b]).to_numpy(dtype=float)
            d = d[np.isfinite(d)]
            ax.hist(d, bins=30, color="0.5")
            ax.axvline(0, color="k", lw=0.8)
            ax.set_title(f"{a} - {b}", fontsize=9)
            ax.set_xlabel(f"paired difference of {position_label(df)}")
        fig.tight_layout()
        p = folder / "paired_differences.png"
        save(fig, [(p, {"dpi": 110})])
        plt.close(fig)
        paths.append(p)
    return paths
