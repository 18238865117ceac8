"""The max-min fast path (``armbench.controllers.fuzzy.fast``): which systems take it, and
that it computes what the general exact kernel does, what a numerical integral with every
breakpoint says and what scikit-fuzzy's sampled centroid says, on the paper's systems and
on random max-min systems (vertical edges, shoulders, sets reaching past the universe,
NOT and don't-care antecedents, OR rules, weights, inputs outside the universes and
inputs where no rule fires)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import quad

import armbench as ab
from armbench.controllers.fuzzy import FIS, MF, FuzzyGainScheduler, Rule, Variable, paper_systems
from armbench.controllers.fuzzy.law import fuzzy_law
from armbench.engine.specialise import nrt_free

PL = ("trimf", "trapmf", "linsmf", "linzmf")


def _points(rng, lo, hi, n):
    """``n`` sorted points around ``[lo, hi]``, some on its ends or on each other."""
    w = hi - lo
    v = np.sort(rng.uniform(lo - 0.3 * w, hi + 0.3 * w, n))
    for i in range(n):
        u = rng.random()
        if u < 0.15:
            v[i] = lo
        elif u < 0.3:
            v[i] = hi
        elif u < 0.4 and i > 0:
            v[i] = v[i - 1]                     # a vertical edge
    return [float(t) for t in np.sort(v)]


def _mf(rng, lo, hi, kinds, name):
    kind = kinds[rng.integers(len(kinds))]
    if kind == "trimf":
        return MF(name, kind, _points(rng, lo, hi, 3))
    if kind == "trapmf":
        p = _points(rng, lo, hi, 4)
        if p[0] == p[3]:
            p[3] = p[0] + 0.1 * (hi - lo)
        return MF(name, kind, p)
    if kind in ("linsmf", "linzmf"):
        return MF(name, kind, _points(rng, lo, hi, 2))
    return MF(name, "gaussmf", (float(rng.uniform(0.05, 0.5) * (hi - lo)),
                                float(rng.uniform(lo, hi))))


def random_system(seed: int) -> FIS:
    """A random max-min system: 1-3 inputs (piecewise-linear or Gaussian sets), 1-2 outputs
    of piecewise-linear sets, 1-13 rules with NOT and don't-care antecedents, OR rules,
    weights (0 and 1 included) and rules silent on an output; min or prod AND, max or
    probor OR."""
    rng = np.random.default_rng(seed)
    ins, outs = [], []
    for i in range(int(rng.integers(1, 4))):
        lo = float(rng.uniform(-10, 10))
        hi = lo + float(rng.uniform(0.5, 20))
        mfs = tuple(_mf(rng, lo, hi, (*PL, "gaussmf"), f"m{j}") for j in range(rng.integers(1, 6)))
        ins.append(Variable(f"x{i}", (lo, hi), mfs))
    for o in range(int(rng.integers(1, 3))):
        lo = float(rng.uniform(-100, 100))
        hi = lo + float(rng.uniform(0.1, 200))
        outs.append(Variable(f"y{o}", (lo, hi),
                             tuple(_mf(rng, lo, hi, PL, f"o{j}") for j in range(rng.integers(1, 6)))))
    rules = []
    for _ in range(int(rng.integers(1, 14))):
        ant = tuple(int(rng.integers(-len(v.mfs), len(v.mfs) + 1)) for v in ins)
        cons = tuple(int(rng.integers(0, len(v.mfs) + 1)) for v in outs)
        w = float(rng.choice([1.0, 1.0, 0.0, rng.random()]))
        rules.append(Rule(ant, cons, w, int(rng.integers(1, 3))))
    return FIS("random", tuple(ins), tuple(outs), tuple(rules),
               and_method=str(rng.choice(["min", "prod"])),
               or_method=str(rng.choice(["max", "probor"])))


def random_inputs(fis: FIS, rng, n: int) -> np.ndarray:
    """Inputs inside and outside the universes, on their ends and on set vertices."""
    cols = []
    for v in fis.inputs:
        lo, hi = v.range
        c = rng.uniform(lo - 0.3 * (hi - lo), hi + 0.3 * (hi - lo), n)
        u = rng.random(n)
        c[u < 0.1] = lo
        c[(u >= 0.1) & (u < 0.2)] = hi
        at = (u >= 0.2) & (u < 0.35)
        c[at] = rng.choice([p for m in v.mfs for p in m.params], at.sum())
        cols.append(c)
    return np.column_stack(cols)


def _scale(fis: FIS) -> np.ndarray:
    return np.array([max(abs(v.range[0]), abs(v.range[1]), v.range[1] - v.range[0])
                     for v in fis.outputs])


def _trapezoid(m: MF):
    p = m.params
    if m.type == "trimf":
        return p[0], p[1], p[1], p[2]
    if m.type == "linsmf":
        return p[0], p[1], np.inf, np.inf
    if m.type == "linzmf":
        return -np.inf, -np.inf, p[0], p[1]
    return p


def _mu(sh, y):
    a, b, c, d = sh
    if y < a or y > d:
        return 0.0
    if y < b:
        return (y - a) / (b - a)
    if y <= c:
        return 1.0
    return (d - y) / (d - c) if y < d else 1.0


def quad_centroid(fis: FIS, x, o: int) -> float:
    """The centroid of output ``o`` at input ``x`` by adaptive quadrature between every
    breakpoint (vertices, clip points, crossings of clipped sets, so that the integrand
    is linear between two and the quadrature exact), written independently
    of the engine: the firing strengths from :meth:`FIS.activations`, then
    ``max_k min(level_k, mu_k)`` integrated by scipy; ``nan`` where no rule fires."""
    v = fis.outputs[o]
    lo, hi = v.range
    alpha = fis.activations(np.atleast_2d(x))[0]
    levels: dict[int, float] = {}
    for r, a in zip(fis.rules, alpha, strict=True):
        k = r.consequent[o]
        if k > 0 and a > 0:
            levels[k - 1] = max(levels.get(k - 1, 0.0), a)
    if not levels:
        return np.nan
    terms = [(_trapezoid(v.mfs[k]), lev) for k, lev in levels.items()]

    def g(y):
        return max(min(lev, _mu(sh, y)) for sh, lev in terms)

    pts = {lo, hi}
    for (a, b, c, d), lev in terms:
        pts |= {q for q in (a, b, c, d) if lo < q < hi}
        if b > a:
            pts.add(a + lev * (b - a))
        if d > c:
            pts.add(d - lev * (d - c))
    pts = sorted(q for q in pts if lo <= q <= hi)
    # on each piece every clipped set is one line (read off inside the piece, so that a
    # vertical edge at its end does not matter); add where two of those lines cross
    fine = set(pts)
    for s, t in zip(pts[:-1], pts[1:], strict=True):
        y1, y2 = s + (t - s) / 3, s + 2 * (t - s) / 3
        if not y2 > y1:      # narrower than the floats resolve: no crossing inside it
            continue
        lines = []
        for sh, lev in terms:
            f1, f2 = min(lev, _mu(sh, y1)), min(lev, _mu(sh, y2))
            slope = (f2 - f1) / (y2 - y1)
            lines.append((f1 - slope * (y1 - s), slope))       # value at s, slope
        for i in range(len(lines)):
            for j in range(i + 1, len(lines)):
                (v1, k1), (v2, k2) = lines[i], lines[j]
                if k1 != k2:
                    y = s + (v2 - v1) / (k1 - k2)
                    if s < y < t:
                        fine.add(y)
    pts = sorted(fine)
    area = mom = 0.0
    for s, t in zip(pts[:-1], pts[1:], strict=True):
        area += quad(g, s, t, epsabs=0.0, epsrel=1e-12, limit=200)[0]
        mom += quad(lambda y: y * g(y), s, t, epsabs=0.0, epsrel=1e-12, limit=200)[0]
    return mom / area if area > 0 else np.nan


# ------------------------------------------------------------------ which path is taken
def test_paper_systems_and_scheduler_take_the_fast_path():
    for s in paper_systems():
        assert s.fast_path and s.fast_path_reason is None
        assert s.fast_packed[:s.packed.size].tolist() == s.packed.tolist()
    ctrl = FuzzyGainScheduler()
    assert ctrl.fast_path
    law = ctrl.compiled()
    assert ctrl.unrolled and law.kernel.__name__ == "fuzzy_unrolled_law"  # (.unrolled)
    assert nrt_free(law.kernel)                                     # inlined, no refcounts
    assert not FuzzyGainScheduler(inference="table").fast_path


@pytest.mark.parametrize("change, reason", [
    ({"imp_method": "prod"}, "implication"), ({"agg_method": "sum"}, "aggregation"),
    ({"agg_method": "probor"}, "aggregation"), ({"defuzz_method": "bisector"}, "defuzz"),
    ({"defuzz_method": "mom"}, "defuzz"), ({"mode": "matlab"}, "mode")])
def test_other_methods_take_the_general_path(change, reason):
    fis = paper_systems()[0].with_(**change)
    assert not fis.fast_path and reason in fis.fast_path_reason
    ctrl = FuzzyGainScheduler((fis, paper_systems()[1]))
    assert not ctrl.fast_path and ctrl.compiled().kernel is fuzzy_law
    with pytest.raises(ValueError, match="no fast path"):
        fis.evaluate([[0.1, 3.0]], path="fast")


def test_smooth_output_sets_and_not_consequents_take_the_general_path():
    inp = Variable("x", (0, 1), (MF("a", "trimf", (0, 0.5, 1)),))
    smooth = Variable("y", (0, 1), (MF("g", "gaussmf", (0.2, 0.5)),))
    lin = Variable("y", (0, 1), (MF("t", "trimf", (0, 0.5, 1)),))
    assert "not piecewise linear" in FIS("s", (inp,), (smooth,), (Rule((1,), (1,)),)).fast_path_reason
    assert "NOT consequent" in FIS("n", (inp,), (lin,), (Rule((1,), (-1,)),)).fast_path_reason
    sugeno = FIS("u", (inp,), (Variable("y", (0, 1), (MF("c", "constant", (0.3,)),)),),
                 (Rule((1,), (1,)),), type="sugeno")
    assert not sugeno.fast_path
    # Gaussian input sets, NOT antecedents, OR rules: still the fast path
    g_in = Variable("x", (0, 1), (MF("g", "gaussmf", (0.2, 0.5)), MF("t", "trimf", (0, 0, 1))))
    mixed = FIS("m", (g_in,), (lin,), (Rule((-1,), (1,)), Rule((2,), (1,), 0.5, 2)),
                and_method="prod", or_method="probor")
    assert mixed.fast_path


# ------------------------------------------------------------------ agreement
@given(seed=st.integers(0, 2**32 - 1), which=st.sampled_from([0, 1]))
def test_paper_systems_agree_with_the_general_kernel(seed, which):
    fis = paper_systems()[which]
    rng = np.random.default_rng(seed)
    x = np.column_stack([rng.uniform(-2.0, 2.0, 200), rng.uniform(-400, 400, 200)])
    x[:20, 0] = rng.choice([-1.5, -0.75, 0.0, 0.75, 1.5], 20)       # on vertices
    x[20:40, 1] = rng.choice([-300.0, -150.0, 0.0, 150.0, 300.0], 20)
    fast, nf_fast = fis.evaluate_full(x, path="fast")
    general, nf_general = fis.evaluate_full(x, path="general")
    assert np.array_equal(nf_fast, nf_general)
    assert np.max(np.abs(fast - general)) <= 1e-12 * 2500.0


@given(seed=st.integers(0, 2**32 - 1))
def test_random_max_min_systems_agree_with_the_general_kernel(seed):
    """To 1e-12 of the output range where every rule that fires does so at 1e-3 or more.
    (Below that the general kernel loses accuracy: its trapezoids re-evaluate each set at
    its clip point, a whisker from the set's foot, where a clip level of 1e-10 or less
    costs it digits; the fast path carries the level itself.  The quadrature test below
    covers those inputs.)"""
    fis = random_system(seed)
    assert fis.fast_path, fis.fast_path_reason
    x = random_inputs(fis, np.random.default_rng(seed), 100)
    alpha = fis.activations(x)
    x = x[~np.any((alpha > 0) & (alpha < 1e-3), axis=1)]
    fast, nf_fast = fis.evaluate_full(x, path="fast")
    general, nf_general = fis.evaluate_full(x, path="general")
    assert np.array_equal(nf_fast, nf_general)
    assert np.all(np.abs(fast - general) <= 1e-12 * _scale(fis))
    # where no rule fires for an output, it is the output's no-fire value
    assert np.all(fast[nf_fast] == np.broadcast_to(np.array(fis.no_fire), fast.shape)[nf_fast])


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
@given(seed=st.integers(0, 2**32 - 1))
def test_random_max_min_systems_agree_with_quadrature(seed):
    fis = random_system(seed)
    x = random_inputs(fis, np.random.default_rng(seed), 6)
    fast, nofire = fis.evaluate_full(x)
    for i in range(x.shape[0]):
        for o in range(len(fis.outputs)):
            want = quad_centroid(fis, x[i], o)
            if np.isnan(want):
                assert nofire[i, o] and fast[i, o] == fis.no_fire[o]
            else:
                assert not nofire[i, o]
                assert abs(fast[i, o] - want) <= 1e-9 * _scale(fis)[o]


def test_tiny_clip_levels_are_exact():
    """A clip level of 1e-20: the clip point rounds onto the set's foot; the clipped set is
    the level almost everywhere on the slope, and the centroid is that of a rectangle."""
    inp = Variable("x", (0.0, 1.0), (MF("s", "linsmf", (0.0, 1.0)),))
    out = Variable("y", (10.0, 20.0), (MF("r", "linsmf", (10.0, 30.0)),))
    fis = FIS("tiny", (inp,), (out,), (Rule((1,), (1,)),))
    x = np.array([[1e-20], [1e-12], [0.5]])
    got = fis.evaluate(x)[:, 0]
    for g, xi in zip(got, x, strict=True):
        assert g == pytest.approx(quad_centroid(fis, xi, 0), abs=1e-11)
    assert got[0] == pytest.approx(15.0, abs=1e-12)


def test_no_rule_fires_gives_the_no_fire_value_and_mask():
    inp = Variable("x", (0.0, 10.0), (MF("lo", "trimf", (0, 0, 2)), MF("hi", "trimf", (8, 10, 10))))
    out = Variable("y", (0.0, 1.0), (MF("a", "trimf", (0, 0.3, 0.6)), MF("b", "trapmf", (2, 3, 4, 5))))
    fis = FIS("gap", (inp,), (out,), (Rule((1,), (1,)), Rule((2,), (2,))), no_fire=(0.25,))
    for path in ("fast", "general"):
        val, nf = fis.evaluate_full([[5.0], [1.0], [9.0], [-3.0]], path=path)
        # x = 5: nothing fires; x = 9: only a set outside the universe (no area)
        assert nf[:, 0].tolist() == [True, False, True, False]
        assert val[0, 0] == val[2, 0] == 0.25
        assert val[1, 0] == pytest.approx(0.3, abs=1e-15)
        assert val[3, 0] == pytest.approx(0.3, abs=1e-15)


@pytest.mark.parametrize("which", [0, 1])
def test_paper_systems_agree_with_skfuzzy_sampled_centroid(which):
    """Against scikit-fuzzy: its triangles, min and max on a fine output universe, its
    centroid (whose error is that of sampling the kinks, below 1e-7 of the range at
    400,001 points)."""
    import skfuzzy as fuzz

    fis = paper_systems()[which]
    v = fis.outputs[0]
    ys = np.linspace(*v.range, 400_001)
    sets = [fuzz.trimf(ys, list(m.params)) for m in v.mfs]
    rng = np.random.default_rng(which)
    x = np.column_stack([rng.uniform(-1.6, 1.6, 12), rng.uniform(-320, 320, 12)])
    for xi, got in zip(x, fis.evaluate(x)[:, 0], strict=True):
        mu = [[float(fuzz.trimf(np.array([min(max(xk, u.range[0]), u.range[1])]),
                                list(m.params))[0]) for m in u.mfs]
              for xk, u in zip(xi, fis.inputs, strict=True)]
        g = np.zeros_like(ys)
        for r in fis.rules:
            a = min(mu[0][r.antecedent[0] - 1], mu[1][r.antecedent[1] - 1])
            g = np.fmax(g, np.fmin(a, sets[r.consequent[0] - 1]))
        assert got == pytest.approx(fuzz.defuzz(ys, g, "centroid"), abs=1e-7 * 1000.0)


def test_closed_loop_matches_the_general_law():
    """The fast law in the compiled loop (inlined, no reference counting) against the
    general one, to rounding."""
    class General(FuzzyGainScheduler):
        def compiled(self):
            return self._general_law(0.0)

    kw = dict(t_final=0.5, integrator=ab.RK4(step=2.5e-4, check=False), record_dt=0.01)
    fast = ab.simulate(ab.TwoLinkArm(), FuzzyGainScheduler(), **kw)
    gen = ab.simulate(ab.TwoLinkArm(), General(), **kw)
    # the gains differ by rounding (1e-15 relative); the stiff joint-2 mode carries that
    # into the velocities at about 1e-12
    assert np.max(np.abs(fast.x - gen.x)) <= 1e-10 * np.max(np.abs(gen.x))
    for k in ("K1", "K3"):
        assert np.allclose(fast.signals[k], gen.signals[k], rtol=1e-13)
    assert np.array_equal(fast.signals["no_fire"], gen.signals["no_fire"])
