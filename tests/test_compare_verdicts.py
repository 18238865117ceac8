"""The laws behind ``armbench compare``'s verdicts: the budget's adequacy rule
(:mod:`armbench.studies.budget`), the claims judged on seed spreads and Monte-Carlo
intervals (:mod:`armbench.studies.claims`), the robustness grades and degradation
(:mod:`armbench.report.robustness`), the arena's bandwidth design
(:mod:`armbench.studies.spaces`), and one end-to-end ``run_compare`` on the fair scenario."""

import dataclasses
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from armbench.config import ScenarioError
from armbench.report.robustness import LABELS, MIN_OK, degradation, interval_grades
from armbench.studies.budget import Budget, parse_trials
from armbench.studies.claims import MIN_SEEDS, interval_verdict, paper_claims, robust_verdict, with_ideal
from armbench.studies.scenario import Scenario, builtin_scenario
from armbench.studies.spaces import arena_bandwidth, bandwidth_design, space_for

POS = st.floats(min_value=1e-3, max_value=1e3, allow_nan=False, allow_infinity=False)
DIM = st.integers(min_value=1, max_value=40)


# --------------------------------------------------------------------------- budget
@given(dim=DIM, floor=st.integers(1, 100), per_dim=st.integers(1, 20), cap=st.integers(1, 500))
def test_minimum_is_max_of_floor_and_per_dim_capped(dim, floor, per_dim, cap):
    b = Budget(floor=floor, per_dim=per_dim, cap=cap)
    assert b.minimum(dim) == min(cap, max(floor, per_dim * dim))


def test_minimum_of_the_default_rule_closed_form():
    b = Budget()
    assert [b.minimum(d) for d in (1, 2, 3, 6, 25, 26, 100)] == [20, 20, 24, 48, 200, 200, 200]


@given(trials=st.integers(0, 300), dim=DIM)
def test_below_rule_exactly_when_fewer_trials_than_the_minimum(trials, dim):
    b = Budget()
    assert b.below_rule(trials, dim) == (trials < b.minimum(dim))
    assert not b.below_rule(b.minimum(dim), dim)
    assert b.below_rule(b.minimum(dim) - 1, dim)


@given(dim=DIM, data=st.data())
def test_never_converged_below_the_minimum(dim, data):
    b = Budget()
    n = data.draw(st.integers(0, b.minimum(dim) - 1))
    values = data.draw(st.lists(POS, min_size=n, max_size=n))
    assert not b.converged(values, dim)
    assert not b.converged(values, dim, [True] * n)


@given(dim=st.integers(1, 4), data=st.data())
def test_a_fixed_budget_never_converges(dim, data):
    values = data.draw(st.lists(st.just(1.0), min_size=40, max_size=80))
    assert not Budget(fixed=5).converged(values, dim)
    assert Budget().converged(values, dim)        # the same constant history does under the rule


@given(dim=st.integers(1, 6), data=st.data())
def test_a_study_without_an_ok_trial_never_converged(dim, data):
    b = Budget()
    n = data.draw(st.integers(b.minimum(dim), b.minimum(dim) + 40))
    values = data.draw(st.lists(POS, min_size=n, max_size=n))
    assert not b.converged(values, dim, [False] * n)


def _history(data, dim, tail_factor):
    """``n >= minimum`` positive values whose last ``ceil(0.4 n)`` are each ``>= m *
    tail_factor`` with ``m`` the best of the rest."""
    b = Budget()
    n = data.draw(st.integers(b.minimum(dim), b.minimum(dim) + 40))
    k = math.ceil(0.4 * n)
    head = data.draw(st.lists(POS, min_size=n - k, max_size=n - k))
    m = min(head)
    tail = data.draw(st.lists(st.floats(min_value=m * tail_factor, max_value=m * 10.0),
                              min_size=k, max_size=k))
    return head, tail, m


@given(dim=st.integers(1, 6), data=st.data())
def test_converged_once_the_last_40pct_improved_the_best_by_at_most_1pct(dim, data):
    head, tail, _ = _history(data, dim, 1.0 - 0.009)
    assert Budget().converged(head + tail, dim)
    assert Budget().converged(head + tail, dim, [True] * (len(head) + len(tail)))


@given(dim=st.integers(1, 6), data=st.data())
def test_not_converged_while_the_last_40pct_improved_the_best_by_more_than_1pct(dim, data):
    head, tail, m = _history(data, dim, 1.0)
    pos = data.draw(st.integers(0, len(tail) - 1))
    tail[pos] = m * 0.98                     # 2 % of m: more than 1 % of the new best
    assert not Budget().converged(head + tail, dim)


@given(dim=st.integers(1, 6), data=st.data())
def test_an_improvement_by_a_not_ok_trial_does_not_count(dim, data):
    head, tail, m = _history(data, dim, 1.0)
    pos = data.draw(st.integers(0, len(tail) - 1))
    tail[pos] = m * 0.5
    ok = [True] * len(head) + [True] * len(tail)
    assert not Budget().converged(head + tail, dim, ok)
    ok[len(head) + pos] = False
    assert Budget().converged(head + tail, dim, ok)


def test_converged_needs_an_ok_trial_before_the_window():
    b = Budget()
    n = 30
    values = [1.0] * n
    ok = [False] * (n - 12) + [True] * 12         # the window (ceil(0.4 * 30) = 12) only
    assert not b.converged(values, 1, ok)
    ok[0] = True
    assert b.converged(values, 1, ok)


@pytest.mark.parametrize("text", ["auto", " AUTO ", "Auto"])
def test_parse_trials_auto_is_the_adequacy_rule(text):
    b = parse_trials(text)
    assert b == Budget() and b.adaptive and b.most(6) == min(b.cap, 2 * b.minimum(6))
    assert b.rule()["rule"] == "adaptive"


@given(n=st.integers(1, 100_000))
def test_parse_trials_a_number_is_a_fixed_budget(n):
    for given_ in (n, str(n), f" {n} "):
        b = parse_trials(given_)
        assert b.fixed == n and not b.adaptive and b.most(3) == n
        assert b.rule()["rule"] == "fixed" and b.rule()["trials"] == n


@pytest.mark.parametrize("bad", ["", "abc", "3.5", "1e3", "0", "-1", "100001", 0, -4, 100_001,
                                 True, False, 2.5, 3.0, None, "auto-ish"])
def test_parse_trials_bad_input_raises_naming_trials(bad):
    with pytest.raises(ScenarioError, match="--trials"):
        parse_trials(bad)


def test_parse_trials_names_the_key_it_is_given():
    with pytest.raises(ScenarioError, match="--budget"):
        parse_trials("many", key="--budget")


# --------------------------------------------------------------------------- claims
VALS = st.lists(st.one_of(st.none(), POS), min_size=1, max_size=6)


def _as_inf(vs):
    return [math.inf if v is None else v for v in vs]


@given(a=VALS, b=VALS)
def test_interval_verdict_holds_iff_every_a_below_every_b(a, b):
    xa, xb = _as_inf(a), _as_inf(b)
    v = interval_verdict(a, b)
    expect = ("holds" if all(x < y for x in xa for y in xb) else
              "fails" if all(x > y for x in xa for y in xb) else "undecided")
    assert v == expect
    swapped = {"holds": "fails", "fails": "holds", "undecided": "undecided"}[v]
    assert interval_verdict(b, a) == swapped


def test_interval_verdict_none_counts_as_infinite():
    assert interval_verdict([1.0, 2.0], [None, 3.0]) == "holds"
    assert interval_verdict([None], [1e300]) == "fails"
    assert interval_verdict([None], [None]) == "undecided"
    assert interval_verdict([1.0, None], [2.0]) == "undecided"
    assert interval_verdict([], [1.0]) == "undecided"


def _family(seed_iae, rms=1.0, seeds=3, below=False, trials=50):
    """A hand-made family summary as :func:`paper_claims` reads it: each seed's front one
    point ``(IAE, rms)``."""
    fronts = [[{"IAE": v, "rms_u": rms}] for v in seed_iae]
    return {"best": {"rms_u": rms, "iae_pos": min(seed_iae)},
            "pareto": [p for f in fronts for p in f], "seed_fronts": fronts,
            "seeds": [{"trials": trials + k} for k in range(seeds)], "below_rule": below,
            "rule_minimum": 20, "dimension": 2}


def _claim(claims, text):
    found = [c for c in claims if c["claim"] == text]
    assert len(found) == 1, [c["claim"] for c in claims]
    return found[0]


FZ_PID = "the fuzzy controller tracks better than PID"


def test_claims_only_for_pairs_whose_families_are_there():
    claims = paper_claims({"fuzzy": _family([1, 2, 3]), "pid": _family([4, 5, 6])}, None)
    assert [c["claim"] for c in claims] == [FZ_PID]
    assert paper_claims({"pid": _family([1, 2, 3]), "lqr": _family([4, 5, 6])}, None) == []


@pytest.mark.parametrize("fz, pid, verdict, holds", [
    ([1.0, 1.1, 1.2], [2.0, 2.5, 3.0], "holds", True),
    ([2.0, 2.5, 3.0], [1.0, 1.1, 1.2], "fails", False),
    ([1.0, 2.0, 3.0], [2.5, 3.5, 4.5], "undecided", None),     # overlapping spreads
    ([1.0, 2.0, 3.0], [1.5, 1.6, 1.7], "undecided", None),     # one inside the other
])
def test_tracking_claim_from_the_seed_spreads(fz, pid, verdict, holds):
    c = _claim(paper_claims({"fuzzy": _family(fz), "pid": _family(pid)}, None), FZ_PID)
    assert c["verdict"] == verdict and c["holds"] is holds
    assert c["interval_a"] == [min(fz), max(fz)] and c["interval_b"] == [min(pid), max(pid)]
    assert "reason" not in c


def test_tracking_claim_is_judged_at_the_larger_best_effort():
    # fuzzy's best at rms 1, pid's at rms 5: at rms <= 5 pid reaches 0.5 on every seed
    fz = _family([1.0, 1.1, 1.2], rms=1.0)
    pid = _family([3.0, 3.0, 3.0], rms=1.0)
    for f in pid["seed_fronts"]:
        f.append({"IAE": 0.5, "rms_u": 5.0})
    pid["pareto"] = [p for f in pid["seed_fronts"] for p in f]
    pid["best"] = {"rms_u": 5.0, "iae_pos": 0.5}
    c = _claim(paper_claims({"fuzzy": fz, "pid": pid}, None), FZ_PID)
    assert c["rms_u"] == 5.0 and c["iae_b"] == 0.5 and c["seeds_b"] == [0.5] * 3
    assert c["verdict"] == "fails"


def test_a_seed_with_no_design_within_the_effort_counts_as_infinite():
    fz = _family([1.0, 1.1, 1.2], rms=1.0)
    pid = _family([0.1, 0.1, 0.1], rms=1.0)
    pid["seed_fronts"][1] = [{"IAE": 0.1, "rms_u": 2.0}]     # above the effort of both bests
    c = _claim(paper_claims({"fuzzy": fz, "pid": pid}, None), FZ_PID)
    assert c["seeds_b"][1] is None and c["interval_b"] == [0.1, math.inf]
    assert c["verdict"] == "undecided"


@pytest.mark.parametrize("seeds", range(0, MIN_SEEDS))
def test_fewer_than_three_seeds_is_undecided_with_a_reason(seeds):
    fz = _family([1.0, 1.1, 1.2], seeds=seeds)
    c = _claim(paper_claims({"fuzzy": fz, "pid": _family([5.0, 6.0, 7.0])}, None), FZ_PID)
    assert c["verdict"] == "undecided" and c["holds"] is None
    assert c["spread_verdict"] == "holds"
    assert c["reason"].startswith("fuzzy:") and f"{seeds} seed(s)" in c["reason"]


def test_a_budget_below_the_rule_is_undecided_with_a_reason():
    pid = _family([5.0, 6.0, 7.0], below=True, trials=3)
    c = _claim(paper_claims({"fuzzy": _family([1.0, 1.1, 1.2]), "pid": pid}, None), FZ_PID)
    assert c["verdict"] == "undecided" and c["holds"] is None and c["spread_verdict"] == "holds"
    assert c["reason"].startswith("pid:") and "below the adequacy rule" in c["reason"]
    assert "(3 trials)" in c["reason"] and "20 trials for 2 parameters" in c["reason"]


def test_both_families_inadequate_gives_both_reasons():
    fz = _family([1.0, 1.1, 1.2], seeds=2)
    pid = _family([5.0, 6.0, 7.0], below=True)
    c = _claim(paper_claims({"fuzzy": fz, "pid": pid}, None), FZ_PID)
    assert "fuzzy:" in c["reason"] and "pid:" in c["reason"]


def _rob(div, q90):
    return {"diverged_wilson95": list(div), "q90_ci95": list(q90)}


def test_robust_verdict_holds_where_fuzzy_is_better_than_every_family():
    rob = {"fuzzy": _rob((0.0, 0.1), (1, 2)), "pid": _rob((0.2, 0.4), (1, 2)),
           "mpc": _rob((0.0, 0.1), (3, 4))}           # pid on divergence, mpc on the q90
    verdict, against = robust_verdict(rob)
    assert verdict == "holds" and against == {"pid": "better", "mpc": "better"}


def test_robust_verdict_fails_where_one_family_is_better_than_fuzzy():
    rob = {"fuzzy": _rob((0.3, 0.5), (1, 2)), "pid": _rob((0.0, 0.1), (5, 6)),
           "mpc": _rob((0.6, 0.8), (1, 2))}
    verdict, against = robust_verdict(rob)
    assert verdict == "fails" and against == {"pid": "worse", "mpc": "better"}


def test_robust_verdict_undecided_where_every_interval_overlaps():
    rob = {"fuzzy": _rob((0.0, 0.2), (1, 3)), "pid": _rob((0.1, 0.3), (2, 4)),
           "mpc": _rob((0.0, 0.1), (5, 6))}
    verdict, against = robust_verdict(rob)
    assert verdict == "undecided" and against == {"pid": "undecided", "mpc": "better"}


def test_robust_verdict_skips_a_missing_interval():
    rob = {"fuzzy": _rob((0.0, 0.1), (1, 2)), "pid": {"diverged_wilson95": None,
                                                       "q90_ci95": [3, 4]}}
    assert robust_verdict(rob) == ("holds", {"pid": "better"})
    rob["pid"]["q90_ci95"] = [None, 4]
    assert robust_verdict(rob) == ("undecided", {"pid": "undecided"})


def _mc(rows):
    ctrl = {n: {"n": 100, "diverged": 0, "not_converged": 0,
                "metrics": {"iae_pos": {"median": 1.0, "q95": 2.0}},
                "iae_pos_q90": {"value": (q[0] + q[1]) / 2, "ci95": list(q)},
                "fractions": {"diverged": {"wilson95": list(d)}}} for n, (d, q) in rows.items()}
    return {"controllers": ctrl, "ranking": list(rows)}


def test_the_robustness_claim_follows_the_monte_carlo_intervals():
    sums = {"fuzzy": _family([1, 2, 3]), "pid": _family([1, 2, 3])}
    mc = _mc({"fuzzy": ((0.0, 0.05), (1, 2)), "pid": ((0.2, 0.3), (1, 2))})
    c = _claim(paper_claims(sums, mc), "the fuzzy controller is the most robust")
    assert c["verdict"] == "holds" and c["holds"] is True and c["fuzzy_rank"] == 1
    sums["pid"] = _family([1, 2, 3], below=True)
    c = _claim(paper_claims(sums, mc), "the fuzzy controller is the most robust")
    assert c["verdict"] == "undecided" and c["spread_verdict"] == "holds"
    assert c["reason"].startswith("pid:")


def test_with_ideal_sets_changes_with_arena_where_the_verdicts_differ():
    base = [{"claim": "a", "verdict": "holds", "rms_u": 1.0},
            {"claim": "b", "verdict": "undecided"}, {"claim": "c", "verdict": "fails"}]
    ideal = [{"claim": "a", "verdict": "fails", "rms_u": 2.0, "other": 1},
             {"claim": "b", "verdict": "undecided"}]
    out = {c["claim"]: c for c in with_ideal(base, ideal)}
    assert out["a"]["changes_with_arena"] is True and out["a"]["ideal_verdict"] == "fails"
    assert out["a"]["ideal"] == {"rms_u": 2.0} and out["a"]["verdict"] == "holds"
    assert out["b"]["changes_with_arena"] is False and out["b"]["ideal_verdict"] == "undecided"
    assert out["c"]["changes_with_arena"] is False and out["c"]["ideal_verdict"] is None
    assert out["c"]["ideal"] is None
    assert all(not c["changes_with_arena"] for c in with_ideal(base, None))


# --------------------------------------------------------------------------- robustness
def test_overlapping_intervals_share_a_grade():
    grades, order = interval_grades({"a": (1.0, 0.5, 2.0), "b": (1.5, 1.9, 3.0)})
    assert order == ["a", "b"] and grades == {"a": "high", "b": "high"}


def test_a_wholly_worse_interval_gets_the_next_grade():
    grades, order = interval_grades({"b": (3.0, 2.1, 4.0), "a": (1.0, 0.5, 2.0)})
    assert order == ["a", "b"] and grades == {"a": "high", "b": "medium"}


def test_grades_stop_at_the_last_label():
    iv = {f"c{k}": (10.0 * k, 10.0 * k - 1, 10.0 * k + 1) for k in range(5)}
    grades, _ = interval_grades(iv)
    assert [grades[f"c{k}"] for k in range(5)] == ["high", "medium", "low", "low", "low"]


def test_a_new_grade_starts_against_the_first_of_the_current_grade():
    # b overlaps a (one grade); c overlaps b but lies wholly above a, the grade's first
    grades, _ = interval_grades({"a": (1.0, 0.0, 2.0), "b": (2.0, 1.0, 3.0),
                                 "c": (3.0, 2.5, 4.0)})
    assert grades == {"a": "high", "b": "high", "c": "medium"}


INTERVAL = st.tuples(st.floats(0, 100), st.floats(0, 30), st.floats(0, 30))


@given(rows=st.lists(INTERVAL, min_size=1, max_size=8))
def test_grades_are_monotone_in_the_order_of_values(rows):
    iv = {f"c{k}": (v, v - dlo, v + dhi) for k, (v, dlo, dhi) in enumerate(rows)}
    labels = tuple(f"g{k}" for k in range(len(iv)))          # no cap
    grades, order = interval_grades(iv, labels)
    assert sorted(order) == sorted(iv)
    vals = [iv[k][0] for k in order]
    assert vals == sorted(vals)
    rank = [labels.index(grades[k]) for k in order]
    assert rank[0] == 0
    head = order[0]
    for prev, k, r0, r1 in zip(order, order[1:], rank, rank[1:], strict=False):
        assert r1 in (r0, r0 + 1), (prev, k)             # never back, never a grade skipped
        if r1 == r0:
            assert iv[k][1] <= iv[head][2]               # overlaps its grade's first
        else:
            assert iv[k][1] > iv[head][2]                # wholly above it
            head = k
    # under the three labels, the same order of grades
    capped, _ = interval_grades(iv)
    assert [capped[k] for k in order] == [LABELS[min(r, 2)] for r in rank]


def _study(values, statuses, nominal, name="fz", role="fuzzy"):
    """A stand-in for a :class:`PaperStudy` with what :func:`degradation` reads."""
    return SimpleNamespace(roles={role: name},
                           robustness={"samples": {name: {"iae_pos": list(values),
                                                          "status": list(statuses)}}},
                           features={name: {"iae_pos": nominal}})


STATUS = st.sampled_from(["ok", "diverged", "not_converged"])


@given(rows=st.lists(st.tuples(STATUS, POS), min_size=1, max_size=25), nominal=POS)
def test_degradation_quantiles_match_numpy_on_ok_and_diverged_samples(rows, nominal):
    statuses = [s for s, _ in rows]
    values = [v for _, v in rows]
    d = degradation(_study(values, statuses, nominal), "fuzzy")
    ok = np.array([v for s, v in rows if s == "ok"], dtype=float)
    n_div, n_nc = statuses.count("diverged"), statuses.count("not_converged")
    assert (d["n"], d["ok"], d["diverged"], d["not_converged"]) == (len(rows), ok.size, n_div, n_nc)
    assert d["nominal"] == nominal
    assert d["graded"] == (ok.size + n_div >= MIN_OK * len(rows))
    ratio = np.concatenate([ok / nominal, np.full(n_div, np.inf)])
    diff = np.concatenate([ok - nominal, np.full(n_div, np.inf)])
    for key, x in (("ratio", ratio), ("difference", diff)):
        for tag, p in (("median", 0.5), ("q90", 0.9)):
            q = d[f"{key}_{tag}"]
            if x.size == 0:
                assert math.isnan(q["value"]) and q["n"] == 0
                continue
            expect = float(np.quantile(x, p, method="inverted_cdf"))
            assert q["value"] == pytest.approx(expect, rel=1e-12) or q["value"] == expect
            assert q["n"] == x.size
            lo, hi = q["ci95"]
            assert lo <= q["value"] <= hi
            for bound in (lo, hi):
                assert math.isinf(bound) or np.any(np.isclose(x, bound, rtol=1e-12))


def test_degradation_closed_form():
    # ratio over ok + diverged: [0.5, 1, 2, 3, inf]; not_converged apart
    st_ = ["ok", "ok", "ok", "ok", "diverged", "not_converged"]
    d = degradation(_study([1.0, 2.0, 4.0, 6.0, 0.0, 1e9], st_, 2.0), "fuzzy")
    assert (d["n"], d["ok"], d["diverged"], d["not_converged"]) == (6, 4, 1, 1)
    assert d["ratio_median"]["value"] == 2.0 and d["ratio_q90"]["value"] == math.inf
    assert d["difference_median"]["value"] == 2.0
    assert d["graded"]


def test_diverged_samples_count_as_infinite_whatever_their_recorded_value():
    st_ = ["ok", "diverged", "diverged"]
    a = degradation(_study([1.0, 0.0, 0.5], st_, 1.0), "fuzzy")
    b = degradation(_study([1.0, None, 1e6], st_, 1.0), "fuzzy")
    assert a["ratio_median"]["value"] == math.inf
    assert a["ratio_median"] == b["ratio_median"] and a["ratio_q90"] == b["ratio_q90"]


def test_mostly_not_converged_is_not_graded():
    st_ = ["ok", "not_converged", "not_converged"]
    d = degradation(_study([1.0, 2.0, 3.0], st_, 1.0), "fuzzy")
    assert not d["graded"] and d["ok"] == 1 and d["not_converged"] == 2
    assert d["ratio_median"]["value"] == 1.0 and d["ratio_median"]["n"] == 1


@pytest.mark.parametrize("nominal", [None, 0.0, -1.0, math.nan])
def test_degradation_needs_a_positive_nominal(nominal):
    assert degradation(_study([1.0], ["ok"], nominal), "fuzzy") is None


def test_degradation_of_a_role_without_samples_is_none():
    assert degradation(_study([1.0], ["ok"], 1.0), "pid") is None


# --------------------------------------------------------------------------- spaces
@pytest.fixture(scope="module")
def fair():
    return builtin_scenario("fair")


def _lag(arena):
    return (arena.sample_time * (arena.delay + 0.5) + arena.actuator_tau
            + 1.0 / (2.0 * math.pi * arena.velocity_cutoff))


def test_the_fair_arena_is_as_declared(fair):
    a = fair.arena
    assert (a.sample_time, a.delay, a.actuator_tau, a.velocity, a.velocity_cutoff) == (
        0.001, 1, 0.001, "difference", 200.0)


def test_arena_bandwidth_closed_form(fair):
    t = 0.001 * 1.5 + 0.001 + 1.0 / (2.0 * math.pi * 200.0)
    assert _lag(fair.arena) == pytest.approx(t, rel=1e-15)
    assert arena_bandwidth(fair.arena) == pytest.approx(0.3 / (2.2 * t), rel=1e-12)


def test_arena_bandwidth_has_no_filter_term_for_a_measured_velocity(fair):
    a = dataclasses.replace(fair.arena, velocity="measured")
    assert arena_bandwidth(a) == pytest.approx(0.3 / (2.2 * (0.001 * 1.5 + 0.001)), rel=1e-12)


def test_arena_bandwidth_of_the_ideal_arena_is_none(fair):
    assert arena_bandwidth(fair.arena.ideal()) is None


def _space(sc, name):
    c = next(c for c in sc.to_dict()["controllers"] if c["name"] == name)
    table = {k: v for k, v in c.items() if k not in ("name", "type")}
    return c["type"], space_for(c["type"], table, 2)


def test_computed_torque_bandwidth_design_is_critically_damped_at_the_bandwidth(fair):
    type_, space = _space(fair, "computed_torque")
    bw = bandwidth_design(type_, space, fair.arena, fair.plant.build(), fair.x0)
    wn = arena_bandwidth(fair.arena)
    assert bw == {"wn[0]": wn, "wn[1]": wn, "zeta[0]": 1.0, "zeta[1]": 1.0}
    assert bandwidth_design(type_, space, fair.arena.ideal(), fair.plant.build(), fair.x0) is None


@pytest.mark.parametrize("name", ["pid", "fixed_p"])
def test_pid_bandwidth_design_is_inertia_times_bandwidth_squared(fair, name):
    type_, space = _space(fair, name)
    arm = fair.plant.build()
    bw = bandwidth_design(type_, space, fair.arena, arm, fair.x0)
    wn = arena_bandwidth(fair.arena)
    j = np.diag(arm.mass_matrix(fair.x0[2]))                 # x0 = [q1, q1', q2, q2']
    assert set(bw) == {p.name for p in space.params}          # only the terms the design uses
    for i in range(2):
        assert bw[f"joint{i + 1}.kp"] == pytest.approx(j[i] * wn ** 2, rel=1e-12)
        if f"joint{i + 1}.kd" in bw:                          # J s^2 + kd s + kp: zeta = 1
            assert bw[f"joint{i + 1}.kd"] == pytest.approx(2.0 * j[i] * wn, rel=1e-12)
    if name == "fixed_p":
        assert set(bw) == {"joint1.kp", "joint2.kp"}


# --------------------------------------------------------------------------- end to end
@pytest.mark.slow
def test_run_compare_writes_the_documented_document(tmp_path):
    from armbench.studies.fair import run_compare

    doc = builtin_scenario("fair").to_dict()
    doc["t_final"] = 2.0
    sc = Scenario.from_dict(doc)
    names = ["fixed_p", "lqr"]
    run_compare(sc, tmp_path / "out", families=names, trials=3, seeds=3, samples=0, jobs=2,
                figures=False)
    out = json.loads((tmp_path / "out" / "compare.json").read_text())

    arena = out["arena"]
    assert arena["sample_time"] == 0.001 and arena["delay"] >= 1
    for key in ("encoder_resolution", "noise_std", "velocity", "actuator_tau", "u_max"):
        assert key in arena

    for section in (out, out["ideal"]):
        assert sorted(section["families"]) == names
        for _n, f in section["families"].items():
            assert f["default"] is not None and {"iae_pos", "status"} <= set(f["default"])
            assert len(f["seeds"]) == 3
            assert [s["seed"] for s in f["seeds"]] == [0, 1, 2]
            for s in f["seeds"]:
                assert {"seed", "iae_pos", "trials", "params"} <= set(s) and s["trials"] == 3
            assert isinstance(f["at_bound"], list)
            assert "best" in f
            seed_bests = [s["iae_pos"] for s in f["seeds"] if s["iae_pos"] is not None]
            if f["best"] is None:
                assert seed_bests == []
            else:                               # the best ok trial over every seed
                assert f["best"]["iae_pos"] == min(seed_bests) and f["best"]["status"] == "ok"
            assert f["below_rule"] is True and f["rule_minimum"] == 20

    b = out["budget"]
    assert b["rule"] == "fixed" and b["trials_per_family"] == 3 and b["seeds"] == 3
    assert b["adequacy"]["floor"] == 20 and "text" in b["adequacy"]
    assert b["below_rule"] == names
    assert b["trials"]["physical"] == {n: [3, 3, 3] for n in names}
    assert out["robustness"] is None and out["montecarlo"] is None

    assert out["ideal"]["arena"]["sample_time"] == 0.0
    for c in out["claims"] + out["ideal"]["claims"]:
        assert c["verdict"] in ("holds", "fails", "undecided")


def test_a_study_with_fewer_ok_trials_than_the_rule_asks_has_not_converged():
    b = Budget()
    values = [1.0] * 30                        # flat: converged by the window alone
    ok = [True] * (b.min_ok - 1) + [False] * (30 - b.min_ok + 1)
    assert not b.converged(values, 1, ok)
    ok = [True] * b.min_ok + [False] * (30 - b.min_ok)
    assert b.converged(values, 1, ok)


def test_being_the_most_robust_of_one_is_undecided():
    from armbench.studies.claims import robust_verdict

    alone = {"fuzzy": {"diverged_wilson95": [0.0, 0.1], "q90_ci95": [1.0, 2.0]}}
    assert robust_verdict(alone) == ("undecided", {})


def test_a_study_that_reached_the_cap_unconverged_decides_nothing():
    fz = _family([1, 2, 3])
    fz["seeds"] = [{"seed": k, "trials": 200, "converged": k != 1} for k in range(3)]
    c = _claim(paper_claims({"fuzzy": fz, "pid": _family([10, 11, 12])}, None), FZ_PID)
    assert c["verdict"] == "undecided" and c["spread_verdict"] == "holds"
    assert "seed(s) 1 reached the cap" in c["reason"]
