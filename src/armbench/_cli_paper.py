"""The ``armbench paper`` command's steps: the kernels' warm-up, the fuzzy figures sent
ahead to the report's process, the fair comparison."""

from __future__ import annotations

from pathlib import Path

#: The families of the fair comparison inside ``armbench paper``: the paper's three and
#: the fixed-gain ablation (``armbench compare`` runs every family of the scenario).
PAPER_FAMILIES = ("fuzzy", "fixed_p", "pid", "mpc")
#: Trials of the comparison run at once, on any machine: part of its study (trial ``k`` is
#: asked knowing trials ``0 .. k - 2``), so the numbers do not depend on the cores.
PAPER_COMPARE_JOBS = 2


def _warm_paper(sc, samples: int, trials: bool, prog, task, early: dict, loaded=None) -> None:
    """Compile the kernels of every run of the paper study first, on every core; the runs
    of a controller whose kernels are compiled start meanwhile, their results in
    ``early`` (by job key); ``loaded(label)`` once a controller's kernels are loaded here."""
    from .engine.compiled import LANE_MIN_ARMS
    from .studies.montecarlo import _with_inference
    from .studies.warmup import items_for, warm

    items = items_for(sc)
    if samples:
        table = _with_inference(sc, "table")
        items += items_for(table, [c.name for c in table.controllers if c.type == "fuzzy"],
                           "Monte-Carlo ")
        # its chunks run the arms together (the lane loop, for the laws that have one)
        items += items_for(table, [c.name for c in table.controllers if c.type != "mpc"],
                           "Monte-Carlo batches: ", arms=LANE_MIN_ARMS)
    if trials:
        from .studies.fair import builtin_fair, ideal_scenario

        items += items_for(builtin_fair(), PAPER_FAMILIES, "fair comparison ")
        items += items_for(ideal_scenario(builtin_fair()), PAPER_FAMILIES,
                           "fair comparison, ideal arena ")
    from .studies.paper import paper_follow, warm_forensics

    warm(items, on_progress=lambda d, n, w: prog.update(task, description=f"{w} ({d}/{n})"),
         extra=[("linear forensics", warm_forensics, (sc.to_dict(),))],
         follow=lambda label: paper_follow(sc, label), results=early, loaded=loaded)


def _fuzzy_ahead(sc, report, kept: dict):
    """``loaded(label)`` for :func:`_warm_paper`: once the kernels of the controller playing
    the paper's fuzzy one are loaded, its figures' values (kept in ``kept["curves"]``)
    go to the report's process, which draws what needs no run while the runs run."""
    from .report.fuzzy_data import fuzzy_curves
    from .studies.paper import paper_roles

    name = paper_roles(sc)[0].get("fuzzy")

    def loaded(label: str) -> None:
        if label != name or "curves" in kept:
            return
        fz = next(c for c in sc.controllers if c.name == name).build()
        kept["curves"] = curves = fuzzy_curves(fz)
        report.ahead("draw_fuzzy_early", fz, curves)
    return loaded


def _paper_compare(budget, seeds: int, seed: int, prog, task):
    """The fair comparison on the paper's families (``budget``: a :class:`.studies.budget.
    Budget`; ``seeds`` studies each), in its physical arena and the ideal one, in a
    temporary folder."""
    import tempfile

    from .studies.fair import builtin_fair, run_compare

    tmp = Path(tempfile.mkdtemp(prefix="armbench-compare-"))

    def tick(msg, done=None, total=None):
        prog.update(task, description=f"fair comparison: {msg}"
                    + (f" ({done}/{total})" if total else ""))

    doc = run_compare(builtin_fair(), tmp / "compare",
                      trials=budget.fixed if budget.fixed is not None else "auto", seeds=seeds,
                      samples=0, jobs=PAPER_COMPARE_JOBS, seed=seed, figures=True,
                      families=list(PAPER_FAMILIES), on_progress=tick)
    return doc, tmp / "compare"
