"""The order the paper study's runs and figures are started in: the dearest first, so
that no worker ends alone with a long job while the others wait (the order changes no
result: every job is independent)."""

from __future__ import annotations

import heapq

from armbench.studies import paper
from armbench.studies.scenario import builtin_scenario


def _cost(job, sc) -> float:
    kinds = {c.name: c.type for c in sc.controllers}
    rank, neg = paper._cost_rank(job[1], kinds.get(job[2], "mpc"), job[2])
    return 0.0 if rank == 0 else -neg


def _makespan(costs: list[float], workers: int) -> float:
    """List scheduling: each job, in order, to the worker that is free first."""
    free = [0.0] * workers
    for c in costs:
        heapq.heappush(free, heapq.heappop(free) + c)
    return max(free)


def test_the_forensics_go_first_then_the_dearest():
    sc = builtin_scenario("paper")
    order = paper.run_order(paper.paper_jobs(sc), sc)
    assert order[0][1] == "forensics"              # it compiles a kernel of its own
    assert (order[1][1], order[1][2]) == ("undisturbed", "fuzzy")
    costs = [_cost(j, sc) for j in order[1:]]
    assert costs == sorted(costs, reverse=True)
    assert len(order) == len(paper.paper_jobs(sc))


def test_two_workers_end_together_on_the_estimated_costs():
    """In this order the estimated costs pack two workers to within 3 % of the bound
    (the longest run, or half of all)."""
    sc = builtin_scenario("paper")
    costs = [_cost(j, sc) for j in paper.run_order(paper.paper_jobs(sc), sc)]
    bound = max(max(costs), sum(costs) / 2)
    assert _makespan(costs, 2) <= 1.03 * bound


def test_an_unknown_controller_type_gets_a_cost():
    assert paper._cost_rank("main", "sliding_mode")[0] == 1
    assert paper._cost_rank("undisturbed", "lqr") == paper._cost_rank("undisturbed", "pid")
    assert paper._cost_rank("main", "ltv_mpc") == paper._cost_rank("main", "mpc")
    assert paper._cost_rank("novel_kind", "pid") == (1, -0.1)


def test_the_slowest_figures_are_queued_first(tmp_path):
    """The control surfaces, the membership functions and the transient are the
    figures that take longest (0.5-1 s each, the others about 0.3 s): queued first."""
    from armbench.report.figures import write_figures

    sc = builtin_scenario("paper")
    pid = paper._sim(sc, paper._ctrl(sc, "pid"), t_final=1.0)
    fz = next(c for c in sc.controllers if c.name == "fuzzy").build()
    queue: list = []
    write_figures({"pid": pid}, tmp_path, fz, "pid", transient={"pid": pid}, queue=queue)
    stems = [saves[0][0].stem for _, saves in queue]
    assert stems[:3] == ["fig_surfaces", "fig02_03_membership", "fig_transient"]
