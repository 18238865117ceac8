"""The report of ``armbench compare``: the budget, the paper's claims with their verdicts,
the rankings in the scenario's arena and in the ideal arena with the seeds' spread and the
parameters at a bound, Pareto fronts, the table at equal effort and robustness with
intervals."""

from __future__ import annotations

import math
from pathlib import Path

from .render import Block, fmt, render_html, render_markdown

__all__ = ["budget_text", "claim_blocks", "fair_blocks", "paper_section", "ranking_blocks",
           "write_report", "wilson"]


def wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson's 95 % interval of a proportion ``k / n``."""
    if n <= 0:
        return (math.nan, math.nan)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def _params(p: dict) -> str:
    return ", ".join(f"{k} {v:.4g}" for k, v in p.items())


def _per_joint(vals, unit: str) -> str:
    """``200 N·m on each joint`` where every joint has the same value, else each one's."""
    vals = list(vals)
    if len(set(vals)) == 1:
        return f"{fmt(vals[0])} {unit} on each joint"
    return f"{', '.join(fmt(v) for v in vals)} {unit}"


def _arena_text(a: dict) -> str:
    parts = []
    if "u_max" in a:
        parts.append(f"actuator limit {_per_joint(a['u_max'], 'N·m')} (saturation at the "
                     "plant's input)")
    if "sample_time" in a:
        ts = a["sample_time"]
        parts.append("every controller continuous (those that must be sampled keep their own "
                     "sample time)" if ts == 0 else f"every controller sampled at {fmt(ts)} s")
    if "noise" in a:
        parts.append(f"measurement noise σ = {', '.join(fmt(v) for v in a['noise'])}")
    if a.get("preset") == "physical":
        parts.append(f"{a['delay']} sample(s) of delay")
        if a.get("encoder_resolution"):
            parts.append(f"an encoder of {fmt(a['encoder_resolution'])} rad")
        if any(a.get("noise_std") or ()):
            parts.append(f"position noise σ = {_per_joint(a['noise_std'], 'rad')}")
        parts.append("velocity " + ("measured" if a.get("velocity") == "measured" else
                                    f"by backward difference through a "
                                    f"{fmt(a.get('velocity_cutoff'))} Hz low-pass"))
        if a.get("actuator_tau"):
            parts.append(f"an actuator lag of {fmt(a['actuator_tau'])} s")
        if a.get("du_max"):
            parts.append(f"a rate limit of {_per_joint(a['du_max'], 'N·m/s')}")
    parts.append({"own": "disturbance knowledge as each controller's own setting",
                  "none": "no controller knows the disturbance",
                  "measured": "every controller measures the disturbance",
                  "preview": "every controller previews the disturbance"}[a["disturbance"]])
    return "; ".join(parts)


def budget_text(bud: dict) -> str:
    """The budget in words: the rule (or the fixed number), the seeds, the sampler."""
    seeds = bud.get("seeds", 1)
    if bud.get("rule") == "adaptive":
        what = f"the adequacy rule ({bud['text']})"
    else:
        what = f"{bud['trials_per_family']} trials per seed (fixed)"
        if bud.get("below_rule"):
            what += (" — below the adequacy rule's minimum for "
                     + ", ".join(bud["below_rule"]) + ", so the claims are undecided")
    return (f"{what}, on {seeds} seed{'s' if seeds != 1 else ''} of {bud['sampler']} from seed "
            f"{bud['seed']}")


def _seeds_text(f: dict) -> str:
    sp = f.get("spread")
    if sp is None:
        return "—"
    return f"[{fmt(sp['min'])}, {fmt(sp['max'])}] ({sp['ok_seeds']}/{len(f['seeds'])} ok)"


def _ranks(fams: dict) -> dict[str, int]:
    order = sorted((f["best"]["iae_pos"], n) for n, f in fams.items() if f["best"])
    return {n: i + 1 for i, (_, n) in enumerate(order)}


def ranking_blocks(doc: dict) -> list[Block]:
    """Both arenas' rankings by tracking: each family's best, its seeds' spread, its own
    design's tracking and the parameters at a bound of the search."""
    ideal = (doc.get("ideal") or {}).get("families") or {}
    phys = doc["families"]
    rp, ri = _ranks(phys), _ranks(ideal)
    rows = []
    for n in sorted(phys, key=lambda n: rp.get(n, len(phys) + 1)):
        f, g = phys[n], ideal.get(n)
        d = f.get("default")
        row = [n, f"{rp[n]}" if n in rp else "—", fmt(f["best"]["iae_pos"] if f["best"] else None),
               _seeds_text(f), "—" if d is None else f"{fmt(d['iae_pos'])} ({d['status']})",
               ", ".join(f.get("at_bound") or []) or "—"]
        if ideal:
            row += ["—" if g is None or n not in ri else f"{ri[n]}",
                    fmt(g["best"]["iae_pos"] if g and g["best"] else None),
                    "—" if g is None else _seeds_text(g),
                    "—" if g is None else ", ".join(g.get("at_bound") or []) or "—"]
        rows.append(row)
    head = ["family", "rank", "best IAE(e1)+IAE(e3)", "seeds' bests [min, max]", "own design",
            "at a bound"]
    if ideal:
        head += ["ideal: rank", "ideal: best", "ideal: seeds' bests", "ideal: at a bound"]
    text = ("Ranked by the best tracking error over all seeds.  The seeds' spread is what a "
            "claim must exceed; a parameter at a bound (within 5 % of its range, on a log "
            "scale for log parameters) says the best may lie outside the search.")
    if ideal:
        text += f"  The ideal arena: {_arena_text(doc['ideal']['arena'])}."
    return [Block("h2", "Rankings: the scenario's arena and the ideal arena"), Block("p", text),
            Block("table", (head, rows))]


def claim_blocks(doc: dict) -> list[Block]:
    """The claims with their verdicts and numbers, and which change with the arena."""
    claims = doc.get("claims_text") or []
    if not claims:
        return []
    b = [Block("h2", "The paper's claims"),
         Block("p", "A claim holds only where the difference exceeds the spread across seeds "
                    "(tracking, at equal effort) or the Monte-Carlo's intervals (robustness); it "
                    "fails where the opposite does; otherwise it is undecided."),
         Block("list", claims)]
    if doc.get("ideal") is not None:
        moved = doc.get("claims_changing_with_arena") or []
        b.append(Block("p", "Claims whose verdict changes with the arena: "
                            + (", ".join(moved) if moved else "none") + "."))
    return b


def fair_blocks(sc, doc: dict, figures: bool) -> list[Block]:
    b = [Block("h1", f"armbench compare: {doc['scenario']}")]
    b.append(Block("p", f"Every family below was tuned with the same budget — "
                        f"**{budget_text(doc['budget'])}** — on the same objectives "
                        "(tracking IAE(e1)+IAE(e3) and effort rms_u = sqrt(Σ∫u²dt / T)), in one "
                        f"arena: {_arena_text(doc['arena'])}.  Each study starts from the "
                        "family's own design.  Every trial is step-checked; diverged and "
                        "not-converged trials are kept and penalised.  A family's best design "
                        "is its `ok` trial of least tracking error over all seeds."))
    b += claim_blocks(doc)
    b += ranking_blocks(doc)
    if figures:
        b.append(Block("img", "figures/pareto.png",
                       "Every ok trial of each family in (effort, tracking), and its Pareto front."))
    b.append(Block("h2", "Best design of each family"))
    rows = []
    for n, f in doc["families"].items():
        be = f["best"]
        st = ", ".join(f"{k} {v}" for k, v in f["statuses"].items())
        if be is None:
            rows.append([n, f["type"], "none ok", "—", "—", "—", "—", st, "—"])
            continue
        rows.append([n, f["type"], be["status"], fmt(be["iae_pos"]),
                     " ".join(fmt(v) for v in be["IAE"]), fmt(be["peak_u"]), fmt(be["rms_u"]), st,
                     _params(be["params"]) + (f" (seed {be['seed']})" if "seed" in be else "")])
    b.append(Block("table", (["family", "type", "status", "IAE(e1)+IAE(e3)", "IAE e1..e4",
                              "peak_u (N·m)", "rms_u (N·m)", "trials", "parameters"], rows)))
    ee = doc["equal_effort"]
    if ee["levels_rms_u"]:
        b.append(Block("h2", "Tracking at equal effort"))
        b.append(Block("p", "IAE(e1)+IAE(e3) of each family's best trial using no more effort "
                            "(rms_u) than the level; the levels are the efforts of each family's "
                            "best design.  — : the family has no ok design that frugal."))
        head = ["family"] + [f"≤ {fmt(lv)} N·m ({', '.join(who)})"
                             for lv, who in zip(ee["levels_rms_u"], ee["from"], strict=True)]
        body = [[n] + [fmt(v) for v in vals] for n, vals in ee["iae_pos"].items()]
        b.append(Block("table", (head, body)))
    mc = doc.get("montecarlo")
    if mc is not None:
        b.append(Block("h2", "Robustness: the tuned designs in the paired Monte-Carlo"))
        b.append(Block("p", f"{mc['n_samples']} arms drawn from the scenario's [uncertainty], "
                            "the same arms for every family; every sample is checked at a second "
                            "step.  Intervals: Wilson 95 % for fractions, bootstrap 95 % for means."))
        rows = []
        for n, r in mc["controllers"].items():
            m = r["metrics"].get("iae_pos")
            lo, hi = wilson(r["diverged"], r["n"])
            bad = f"{r['diverged']}/{r['n']} [{100 * lo:.1f} %, {100 * hi:.1f} %]"
            if m is None:
                rows.append([n, bad, str(r["not_converged"]), "—", "—", "—"])
                continue
            rows.append([n, bad, str(r["not_converged"]), fmt(m["median"]),
                         f"{fmt(m['mean'])} [{fmt(m['ci95'][0])}, {fmt(m['ci95'][1])}]",
                         fmt(m["q95"])])
        b.append(Block("table", (["family", "diverged [95 %]", "not converged",
                                  "median IAE(e1)+IAE(e3)", "mean [95 %]", "95th percentile"],
                                 rows)))
        b.append(Block("p", mc.get("verdict", "")))
    if doc.get("notes"):
        b.append(Block("h2", "Notes"))
        b.append(Block("list", doc["notes"]))
    b.append(Block("h2", "Search spaces"))
    b.append(Block("list", [f"{n}: {f['space_note']} — " + ", ".join(
        f"{p['name']} in [{fmt(p['lo'])}, {fmt(p['hi'])}]{' (log)' if p['log'] else ''}"
        for p in f["space"]) for n, f in doc["families"].items()]))
    return b


def write_report(folder: Path, sc, doc: dict, frames: dict, *, figures: bool = True) -> None:
    """``report.md``, ``report.html`` and ``figures/pareto.png`` (and a history per family)."""
    if figures:
        from .tune_figures import history_figure, pareto_figure

        fig = folder / "figures"
        fig.mkdir(exist_ok=True)
        pareto_figure(frames, fig / "pareto.png")
        for n, df in frames.items():
            title = n
            if "seed" in df:         # the first seed's history
                first = df["seed"].min()
                df, title = df[df["seed"] == first], f"{n} (seed {first})"
            history_figure(df, fig / f"history_{n}.png", title)
    blocks = fair_blocks(sc, doc, figures)
    (folder / "report.md").write_text(render_markdown(blocks))
    (folder / "report.html").write_text(render_html(blocks, folder,
                                                    title=f"armbench compare: {doc['scenario']}"))


def paper_section(doc: dict, link: str = "compare/report.html") -> list[Block]:
    """The paper report's part on the fair comparison: its arena and budget, the paper's
    claims answered by the arena-tuned designs, both arenas' rankings (the whole report at
    ``link``)."""
    bud = doc["budget"]
    b = [Block("h2", "The paper's claims, arena-tuned (a fair comparison)"),
         Block("p", f"The paper's gains and weights were picked by hand.  Here each family was "
                    f"tuned with the same budget — {budget_text(bud)} — in one arena for all: "
                    f"{_arena_text(doc['arena'])}; and again in the ideal arena beside it. "
                    "The fixed-gain P is the ablation that shows what the fuzzy scheduling adds. "
                    f"The full comparison, with its Pareto fronts: `{link}`"
                    + ("" if bud["montecarlo_samples"] else
                       "; its Monte-Carlo of the tuned designs is left to `armbench compare`")
                    + ".")]
    b += claim_blocks(doc)[1:]
    b += ranking_blocks(doc)[1:]
    return b
