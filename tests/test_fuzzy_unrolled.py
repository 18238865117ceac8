"""The fast path unrolled to a system's structure (``armbench.controllers.fuzzy.unrolled``):
the same numbers as the fast path's loops (:func:`.fast.fast_eval`) to the last bit, on
the paper's schedulers and on random max-min systems, and in the law; which laws are
unrolled, and that each structure gets code of its own."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from armbench.controllers.fuzzy import FIS, FuzzyGainScheduler, Rule, paper_systems
from armbench.controllers.fuzzy import unrolled as U
from armbench.controllers.fuzzy.fast import fast_eval_batch
from armbench.controllers.fuzzy.law import fuzzy_fast_law
from armbench.controllers.fuzzy.paper import TABLE_I, TABLE_II
from armbench.engine.specialise import _source_of, apply_for
from test_fuzzy_fastpath import random_inputs, random_system


def _compiled(fis: FIS, cached: bool):
    """The unrolled inference of ``fis`` alone (``(mask, y0, ...)``): cached on disk, or
    compiled in memory (random systems, which would fill the cache)."""
    p, go = fis.fast_packed, fis.packed.size
    if cached:
        return U.unrolled_system(p, 0, go), p, go
    assert U.unrolled_reason(p, 0, go) is None
    ns = {**U._bound(), "np": np}
    exec(U.system_source(p, 0, go, "unrolled"), ns)
    return njit(error_model="numpy", _nrt=False)(ns["unrolled"]), p, go


def _same_bits(fis: FIS, x: np.ndarray, cached: bool = True) -> None:
    fn, p, go = _compiled(fis, cached)
    want = np.empty((len(x), len(fis.outputs)))
    mask = np.zeros(len(x), dtype=np.int64)
    fast_eval_batch(p, 0, go, np.ascontiguousarray(x, dtype=float), want, mask)
    got = [fn(p, 0, go, *row) for row in x]
    assert [g[0] for g in got] == mask.tolist()
    ys = np.array([g[1:] for g in got], dtype=float)
    assert np.array_equal(ys.view(np.int64), want.view(np.int64))   # bit for bit, NaN aside


def _edge_inputs(fis: FIS, rng, n: int) -> np.ndarray:
    """Random inputs, with every corner of every input set, the universes' ends and values
    beyond them among them."""
    x = random_inputs(fis, rng, n)
    for i, v in enumerate(fis.inputs):
        lo, hi = v.range
        corners = [q for m in v.mfs for q in m.params] + [lo, hi, lo - 1.0, hi + 1.0]
        x[: len(corners), i] = corners[: len(x)]
    return x


@pytest.mark.parametrize("which", [0, 1])
def test_paper_schedulers_unrolled_to_the_bit(which):
    """The law's own unrolled functions (``system_output``, what the control surfaces
    use) against the fast path's loops (``FIS.evaluate``)."""
    ctrl = FuzzyGainScheduler()
    fis = ctrl.systems[which]
    rng = np.random.default_rng(which)
    x = np.column_stack([rng.uniform(-2.0, 2.0, 3000), rng.uniform(-400.0, 400.0, 3000)])
    x[:40] = [(q, v) for q in (-1.5, -0.75, 0.0, 0.75, 1.5) for v in (-300, -150, 0, 150, 300,
                                                                         -1e3, 1e3, 1e-300)]
    got, want = ctrl.system_output(which, x), fis.evaluate(x)[:, 0]
    assert np.array_equal(got.view(np.int64), want.view(np.int64))


@pytest.mark.parametrize("seed", [13, 21, pytest.param(12, marks=pytest.mark.slow),
                                  pytest.param(15, marks=pytest.mark.slow),
                                  pytest.param(33, marks=pytest.mark.slow)])
def test_random_systems_unrolled_to_the_bit(seed):
    """1-3 inputs, 1-2 outputs, OR and NOT antecedents, don't-cares, Gaussian input sets."""
    fis = random_system(seed)
    assert fis.fast_path
    _same_bits(fis, _edge_inputs(fis, np.random.default_rng(seed), 400))


@pytest.mark.slow
@settings(max_examples=5, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_random_max_min_systems_unrolled_to_the_bit(seed):
    fis = random_system(seed)
    if not fis.fast_path:
        return
    _same_bits(fis, _edge_inputs(fis, np.random.default_rng(seed), 300), cached=False)


def test_the_unrolled_law_equals_the_fast_law_to_the_bit():
    """The whole law (eq. 8 on both schedulers), by the batch evaluation a controller's
    ``step`` runs, on states inside and outside the universes, scheduled on the states
    and on the errors.  The closed loop is the same loop template around either law
    (the paper study's 1,005 numbers are the same with both, docs/performance.md)."""
    rng = np.random.default_rng(3)
    n = 4000
    x = np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-350, 350, n),
                         rng.uniform(-2, 2, n), rng.uniform(-350, 350, n)])
    xd = rng.uniform(-1, 1, (n, 4))
    for on in ("state", "error"):
        ctrl = FuzzyGainScheduler(schedule_on=on)
        assert ctrl.unrolled and ctrl.fast_path
        law = ctrl.compiled()
        fast = dataclasses.replace(law, kernel=fuzzy_fast_law)
        outs = []
        for lw in (law, fast):
            u, sig = np.zeros((n, 2)), np.zeros((n, 3))
            apply_for(lw)(0.0, x, xd, np.zeros((n, 2)), np.zeros((n, 2)),
                          np.zeros((n, 0)), lw.params, np.zeros((1, 9)), np.zeros((1, 9)),
                          u, np.zeros((n, 0)), sig)
            outs.append((u, sig))
        assert np.array_equal(outs[0][0], outs[1][0]) and np.array_equal(outs[0][1], outs[1][1])


def test_which_laws_are_unrolled():
    k1, k3 = paper_systems()
    assert FuzzyGainScheduler((k1, k3)).unrolled
    assert not FuzzyGainScheduler(inference="table").unrolled
    # one system of four inputs and two outputs: the fast path's loops
    idx = {lab: i + 1 for i, lab in enumerate(("VS", "S", "M", "H", "VH"))}
    rules = tuple(Rule((r + 1, c + 1, 3, 3), (idx[TABLE_I[r][c]], idx[TABLE_II[r][c]]))
                  for r in range(5) for c in range(5))
    one = FIS("both", k1.inputs + k3.inputs, k1.outputs + k3.outputs, rules)
    ctrl = FuzzyGainScheduler((one,))
    assert ctrl.fast_path and not ctrl.unrolled and ctrl.compiled().kernel is fuzzy_fast_law


def test_a_structure_too_large_stays_on_the_loops(monkeypatch):
    with pytest.raises(ValueError, match="not unrolled"):
        monkeypatch.setattr(U, "MAX_RECORDS", 0)
        U.unrolled_system(paper_systems()[0].fast_packed, 0, paper_systems()[0].packed.size)
    p, go = paper_systems()[0].fast_packed, paper_systems()[0].packed.size
    monkeypatch.setattr(U, "MAX_RECORDS", 24)
    assert "25 rule records (more than 24)" in U.unrolled_reason(p, 0, go)
    assert not FuzzyGainScheduler().unrolled
    monkeypatch.setattr(U, "MAX_RECORDS", 128)
    monkeypatch.setattr(U, "MAX_ENTRIES", 7)
    assert "8 output set pieces (more than 7)" in U.unrolled_reason(p, 0, go)


def test_each_structure_gets_its_own_code_and_values_share_it():
    """Other universes (the same structure): the same compiled law.  Another rule table:
    another law, whose loops are keyed by its own generated text."""
    from armbench.controllers.fuzzy import FuzzyDesign

    base = FuzzyGainScheduler().compiled().kernel
    other = FuzzyGainScheduler.from_design(FuzzyDesign((-0.7, 0.7), (-40.0, 40.0))).compiled()
    assert other.kernel is base
    k1, k3 = paper_systems()
    swapped = FuzzyGainScheduler((k3.with_(name="K1_scheduler"), k1.with_(name="K3_scheduler")))
    assert swapped.unrolled and swapped.compiled().kernel is not base
    assert _source_of(swapped.compiled().kernel) != _source_of(base)
    assert "def _SYSTEM1(p, fo, go, x0, x1):" in _source_of(base)


def _shuffled_tables(seed: int):
    """The paper's schedulers with their rule tables shuffled: a structure of its own."""
    rng = np.random.default_rng(seed)
    out = []
    for fis in paper_systems():
        cons = rng.permutation([r.consequent for r in fis.rules])
        rules = tuple(Rule(r.antecedent, tuple(int(v) for v in c))
                      for r, c in zip(fis.rules, cons, strict=True))
        out.append(fis.with_(rules=rules))
    return tuple(out)


def test_threads_building_a_new_structure_at_once_share_one_law():
    """Several threads building controllers of a structure not yet loaded (Monte-Carlo
    threads, tuning jobs) all get the one compiled law, once its module has run."""
    import sys
    import threading

    systems = _shuffled_tables(7)
    got, errors = [], []

    def build():
        try:
            got.append(FuzzyGainScheduler(systems).compiled().kernel)
        except Exception as exc:        # what a thread raised, for the assertion below
            errors.append(exc)

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=build) for _ in range(8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(old)
    assert not errors, errors
    assert len(got) == 8 and all(k is got[0] for k in got)


def test_a_pickled_controller_builds_its_law_again_in_another_process(tmp_path):
    """The report's process is handed the controller pickled; the unrolled law, which
    lives in a generated module, is built again there rather than carried along."""
    import pickle
    import subprocess
    import sys

    ctrl = FuzzyGainScheduler()
    x = np.array([[0.3, 20.0, -0.2, -15.0], [1.6, 400.0, -2.0, 0.0]])
    (tmp_path / "c.pkl").write_bytes(pickle.dumps(ctrl))
    code = ("import pickle, sys, numpy as np\n"
            f"c = pickle.loads(open({str(tmp_path / 'c.pkl')!r}, 'rb').read())\n"
            f"g = c.gains(np.array({x.tolist()!r}))\n"
            "print(c.unrolled, ' '.join(repr(float(v)) for v in g.ravel()))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    flag, *vals = r.stdout.split()
    assert flag == "True" and [float(v) for v in vals] == ctrl.gains(x).ravel().tolist()


def test_system_output_checks_its_inputs():
    ctrl = FuzzyGainScheduler()
    with pytest.raises(ValueError, match="inputs must be finite"):
        ctrl.gains([[float("nan"), 0.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match=r"inputs must have shape \(N, 2\)"):
        ctrl.system_output(0, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="k must be 0 or 1"):
        ctrl.system_output(2, np.zeros((1, 2)))
