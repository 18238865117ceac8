"""The engine against an independent brute-force evaluator (tests/fuzzy_reference.py,
written from the mathematics and MATLAB's documentation without reading the engine),
over generated systems: every membership shape, every operator and defuzzifier, output
sets with vertical edges and plateaus, don't-care and NOT antecedents, no-fire inputs;
and MATLAB's documented example systems."""

import numpy as np
import pytest

import fuzzy_reference as ref
from armbench.controllers.fuzzy import FIS, MF, Rule, Variable, loads_fis

SHAPES = ["trimf", "trapmf", "gaussmf", "gauss2mf", "gbellmf", "sigmf", "dsigmf", "psigmf",
          "zmf", "smf", "pimf", "linsmf", "linzmf"]
PL = ["trimf", "trapmf", "linsmf", "linzmf"]


def _mf(rng, shape: str, lo: float, hi: float, name: str) -> MF:
    w = hi - lo
    p = np.sort(rng.uniform(lo - 0.2 * w, hi + 0.2 * w, 4))
    if shape == "trimf":
        params = [p[0], p[1], p[3]]
        if rng.random() < 0.3:          # a vertical edge inside the range
            params[1] = params[0] if rng.random() < 0.5 else params[2]
    elif shape == "trapmf":
        params = list(p)
        if rng.random() < 0.3:
            if rng.random() < 0.5:
                params[1] = params[0]
            else:
                params[2] = params[3]
    elif shape in ("linsmf", "linzmf"):
        params = [p[1], p[2] if rng.random() < 0.7 else p[1]]
    elif shape == "gaussmf":
        params = [rng.uniform(0.05, 0.4) * w, rng.uniform(lo, hi)]
    elif shape == "gauss2mf":
        params = [rng.uniform(0.05, 0.3) * w, p[1], rng.uniform(0.05, 0.3) * w, p[2]]
    elif shape == "gbellmf":
        params = [rng.uniform(0.05, 0.4) * w, rng.uniform(1.0, 4.0), rng.uniform(lo, hi)]
    elif shape == "sigmf":
        params = [rng.choice([-1, 1]) * rng.uniform(2, 20) / w, rng.uniform(lo, hi)]
    elif shape in ("dsigmf", "psigmf"):
        s = rng.uniform(4, 20) / w
        params = [s, p[1], s if shape == "dsigmf" else -s, p[2]]
    elif shape in ("zmf", "smf"):
        params = [p[1], p[2]]
    else:  # pimf
        params = list(p)
        params[1] = min(params[1], params[2])
        if not params[0] < params[1] <= params[2] < params[3]:
            params = [lo, lo + 0.3 * w, lo + 0.6 * w, hi]
    return MF(name, shape, tuple(float(v) for v in params))


def _system(seed: int) -> FIS:
    rng = np.random.default_rng(seed)
    sugeno = seed % 7 == 0
    nin = int(rng.integers(1, 3))
    ins = []
    for i in range(nin):
        lo = float(rng.uniform(-5, 5))
        hi = lo + float(rng.uniform(0.5, 10))
        ins.append(Variable(f"x{i}", (lo, hi), tuple(_mf(rng, str(rng.choice(SHAPES)), lo, hi, f"m{j}")
                                                    for j in range(int(rng.integers(1, 4))))))
    lo = float(rng.uniform(-10, 10))
    hi = lo + float(rng.uniform(1, 20))
    if sugeno:
        outs = (MF("c", "constant", (float(rng.uniform(lo, hi)),)),
                MF("l", "linear", tuple(float(v) for v in rng.normal(0, 1, nin + 1))))
    else:
        pl = rng.random() < 0.5
        outs = tuple(_mf(rng, str(rng.choice(PL if pl else SHAPES)), lo, hi, f"o{j}")
                     for j in range(int(rng.integers(1, 4))))
    out = Variable("y", (lo, hi), outs)
    rules = []
    for _ in range(int(rng.integers(1, 6))):
        ant = tuple(int(rng.integers(-len(v.mfs), len(v.mfs) + 1)) for v in ins)
        k = int(rng.integers(1, len(outs) + 1))
        cons = (k if sugeno or rng.random() < 0.85 else -k,)
        rules.append(Rule(ant, cons, float(rng.choice([1.0, rng.uniform(0.1, 1.0)])),
                          int(rng.choice([1, 2]))))
    kw = dict(and_method=str(rng.choice(["min", "prod"])), or_method=str(rng.choice(["max", "probor"])))
    if sugeno:
        return FIS(f"s{seed}", tuple(ins), (out,), tuple(rules), type="sugeno",
                   defuzz_method=str(rng.choice(["wtaver", "wtsum"])), **kw)
    return FIS(f"m{seed}", tuple(ins), (out,), tuple(rules),
               imp_method=str(rng.choice(["min", "prod"])),
               agg_method=str(rng.choice(["max", "sum", "probor"])),
               defuzz_method=str(rng.choice(["centroid", "centroid", "bisector", "mom", "som", "lom"])),
               **kw)


def _points(fis: FIS, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed + 10_000)
    pts = [[rng.uniform(*v.range) for v in fis.inputs] for _ in range(3)]
    pts.append([v.range[1] + 1.0 for v in fis.inputs])       # outside: clipped
    return np.array(pts)


def _bisector_ambiguous(fis, x) -> bool:
    """The half area falls in a gap of zero membership: every point of the gap bisects."""
    lo, hi = fis.outputs[0].range
    ys = np.linspace(lo, hi, 200_001)
    g = ref.aggregate(fis, list(x), 0, ys)
    c = np.cumsum(g)
    k = int(np.searchsorted(c, 0.5 * c[-1]))
    return g[max(k - 1, 0)] < 1e-9 or g[min(k, len(g) - 1)] < 1e-9


@pytest.mark.parametrize("block", range(6))
def test_exact_mode_against_brute_force(block):
    """Centroid and bisector to 1e-9 of the range (the reference integrates between every
    kink of the aggregate, so its own error is near rounding); mom, som and lom to 1e-6:
    where the aggregate meets its maximum tangentially (a z, s or sigmoid shoulder, a
    gauss2mf top) the maximising set is only defined to about the square root of the
    tolerance that decides "equal to the maximum", and the two evaluators' tolerances
    differ (1e-14 against 8 ulp)."""
    checked = 0
    for seed in range(block * 25, block * 25 + 25):
        fis = _system(seed)
        lo, hi = fis.outputs[0].range
        got, nofire = fis.evaluate_full(_points(fis, seed))
        for x, y, nf in zip(_points(fis, seed), got[:, 0], nofire[:, 0], strict=True):
            want = ref.evaluate_exactish(fis, list(x), n=100_001)[0]
            if np.isnan(want):
                assert nf, (seed, x)
                continue
            if fis.defuzz_method == "bisector" and _bisector_ambiguous(fis, x):
                continue
            assert not nf, (seed, x)
            tol = (1e-9 if fis.defuzz_method in ("centroid", "bisector") else 1e-6) * (hi - lo)
            if fis.defuzz_method in ("som", "mom", "lom"):
                som, lom = (ref.evaluate_exactish(fis.with_(defuzz_method=m), list(x),
                                                  n=100_001)[0] for m in ("som", "lom"))
                e_som, e_lom = (fis.with_(defuzz_method=m).evaluate([x])[0, 0] for m in ("som", "lom"))
                if e_som == e_lom and lom - som < 1e-2 * (hi - lo):
                    # a smooth peak (som = mom = lom): neither evaluator can place it more
                    # precisely than the width over which it is flat to rounding
                    want = 0.5 * (som + lom)
                    tol = max(tol, lom - som)
            assert abs(y - want) <= tol, (seed, fis.defuzz_method, x, y, want)
            checked += 1
    assert checked >= 40


@pytest.mark.parametrize("block", range(2))
def test_matlab_mode_equals_the_101_point_definition(block):
    for seed in range(block * 40, block * 40 + 40):
        fis = _system(seed).with_(mode="matlab")
        got, nofire = fis.evaluate_full(_points(fis, seed))
        for x, y, nf in zip(_points(fis, seed), got[:, 0], nofire[:, 0], strict=True):
            want = ref.evaluate_matlab101(fis, list(x))[0]
            if np.isnan(want):
                assert nf
                continue
            assert y == pytest.approx(want, abs=1e-12 * max(1.0, abs(want))), (seed, x)


@pytest.mark.parametrize("case", ref.MATLAB_EXAMPLES, ids=[c["name"] for c in ref.MATLAB_EXAMPLES])
def test_matlab_documented_examples(case):
    fis = loads_fis(case["fis_text"], mode="matlab", n_points=case.get("n_points", 101))
    got = fis.evaluate(np.atleast_2d(case["inputs"]))[:, 0]
    np.testing.assert_allclose(got, np.ravel(case["expected"]), atol=case["tolerance"])


# ---------------------------------------------------------------------------------------
# Smooth output sets clipped by their rules: the kinks of the aggregate
# ---------------------------------------------------------------------------------------

def _pendulum(out_type: str, n_out: int = 1, **kw) -> FIS:
    """fuzzylite's ``mam21`` (``n_out = 1``) and ``mam22`` (two outputs, the second with
    the rules' consequents reversed): bell inputs, four output sets of ``out_type``."""
    ins = (Variable("angle", (-5.0, 5.0), (MF("small", "gbellmf", (5.0, 8.0, -5.0)),
                                           MF("big", "gbellmf", (5.0, 8.0, 5.0)))),
           Variable("velocity", (-5.0, 5.0), (MF("small", "gbellmf", (5.0, 2.0, -5.0)),
                                              MF("big", "gbellmf", (5.0, 2.0, 5.0)))))
    cs = (-5.0, -1.67, 1.67, 5.0)
    sets = tuple(MF(f"f{i}", "gbellmf", (1.67, 8.0, c)) if out_type == "gbellmf"
                 else MF(f"f{i}", "gaussmf", (0.8, c)) for i, c in enumerate(cs))
    outs = tuple(Variable(f"force{o}", (-5.0, 5.0), sets) for o in range(n_out))
    rules = tuple(Rule(ant, (k, 5 - k)[:n_out]) for ant, k in
                  (((1, 1), 1), ((1, 2), 2), ((2, 1), 3), ((2, 2), 4)))
    return FIS(f"pendulum_{out_type}", ins, outs, rules, **kw)


def _random_smooth(seed: int) -> FIS:
    """Two inputs, two to four gbellmf or gaussmf output sets of random widths, random rules
    (NOT consequents included), min or prod implication, max or sum aggregation."""
    rng = np.random.default_rng(seed)
    ins = tuple(Variable(f"x{i}", (0.0, 1.0), (MF("lo", "gaussmf", (0.3, 0.0)),
                                               MF("hi", "gbellmf", (0.4, 2.0, 1.0))))
                for i in range(2))
    lo = float(rng.uniform(-10, 10))
    hi = lo + float(rng.uniform(1, 20))
    sets = []
    for j in range(int(rng.integers(2, 5))):
        c, w = float(rng.uniform(lo, hi)), float(rng.uniform(0.03, 0.3)) * (hi - lo)
        sets.append(MF(f"o{j}", "gbellmf", (w, float(rng.uniform(1.0, 8.0)), c))
                    if rng.random() < 0.6 else MF(f"o{j}", "gaussmf", (w, c)))
    rules = tuple(Rule((int(rng.integers(-2, 3)), int(rng.integers(1, 3))),
                       (int(rng.integers(1, len(sets) + 1)) * (1 if rng.random() < 0.85 else -1),))
                  for _ in range(int(rng.integers(3, 7))))
    return FIS(f"smooth{seed}", ins, (Variable("y", (lo, hi), tuple(sets)),), rules,
               imp_method=str(rng.choice(["min", "prod"])), agg_method=str(rng.choice(["max", "sum"])))


def _trapezoid_centroid(fis: FIS, x, o: int, n: int = 2_000_001) -> float:
    lo, hi = fis.outputs[o].range
    ys = np.linspace(lo, hi, n)
    g = ref.aggregate(fis, list(x), o, ys)
    return float(np.trapezoid(ys * g, ys) / np.trapezoid(g, ys))


SMOOTH_SYSTEMS = ([_pendulum("gbellmf"), _pendulum("gbellmf", 2), _pendulum("gaussmf"),
                   _pendulum("gbellmf", imp_method="prod"), _pendulum("gaussmf", agg_method="sum")]
                  + [_random_smooth(s) for s in range(4)])


@pytest.mark.parametrize("fis", SMOOTH_SYSTEMS, ids=[f"{f.name}_{f.imp_method}_{f.agg_method}_"
                                                     f"{len(f.outputs)}" for f in SMOOTH_SYSTEMS])
def test_clipped_smooth_sets_to_1e_9_of_the_range_of_a_trapezoid_brute_force(fis):
    """The exact centroid of bell and Gaussian output sets against the trapezoid rule on
    2e6 points (which moves by about 2e-10 of the range between 1e5 and 2e6 points):
    the clipped sets' kinks (where a set meets its level, or another set's) used to lie
    inside quadrature pieces, and the error estimate missed them (up to 2.7e-6 of
    the range on mam21 and mam22)."""
    rng = np.random.default_rng(sum(map(ord, fis.name)) + len(fis.outputs))
    x = np.column_stack([rng.uniform(*v.range, 6) for v in fis.inputs])
    got, nofire = fis.evaluate_full(x)
    checked = 0
    for o, var in enumerate(fis.outputs):
        lo, hi = var.range
        for i in range(x.shape[0]):
            if nofire[i, o]:
                continue
            want = _trapezoid_centroid(fis, x[i], o)
            assert abs(got[i, o] - want) <= 1e-9 * (hi - lo), (fis.name, o, x[i], got[i, o], want)
            checked += 1
    assert checked >= 4


@pytest.mark.parametrize("kw, x", [
    ({}, [0.0455, 1.3972]), ({}, [1.2218, 0.0777]), ({}, [-0.93052199, -4.9969931]),
    ({"imp_method": "prod"}, [-0.3207, -3.4554]),
])
def test_pendulum_inputs_where_the_kinks_mattered(kw, x):
    """Inputs of mam21/mam22 where a quadrature without the kinks as breakpoints is off by
    2.7e-6, 2.1e-6 and (prod implication, max aggregation) 8.6e-9 of the range; at the
    third the kink that matters is where one set crosses another's level (2.5e-6 of the
    range with only each set's own level crossings as breakpoints)."""
    fis = _pendulum("gbellmf", 2, **kw)
    got = fis.evaluate([x])[0]
    for o in range(2):
        assert abs(got[o] - _trapezoid_centroid(fis, x, o)) <= 1e-9 * 10.0, (o, got[o])


def test_bisector_of_piecewise_linear_sets_integrates_between_their_crossings():
    """The paper's schedulers and a trapmf with NOT consequents: under max aggregation the
    area is integrated on the sets' linear pieces, crossings included (with the crossings
    inside quadrature pieces the bisector was off by 1.5e-6, 4.1e-7 and 2.9e-7 of the
    range here)."""
    from armbench.controllers.fuzzy import paper_systems

    k1, k3 = paper_systems(defuzz_method="bisector")
    cases = [(k1, [-0.7469, -310.076]), (k3, [-0.7488, 123.8937])]
    fis = _system(148).with_(defuzz_method="bisector")
    cases += [(fis, x) for x in _points(fis, 148)]
    for fis, x in cases:
        lo, hi = fis.outputs[0].range
        want = ref.evaluate_exactish(fis, list(x), n=100_001)[0]
        for path in ("auto", "general"):
            got = fis.evaluate([x], path=path)[0, 0]
            assert abs(got - want) <= 1e-9 * (hi - lo), (fis.name, x, path, got, want)
