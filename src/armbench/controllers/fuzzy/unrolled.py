"""The max-min fast path unrolled to one system's structure: the same arithmetic, without
the loops that read the structure from the packed block at every call.

:func:`.fast.fast_eval` reads everything from the packed block: how many sets, which
rules sit in which cell of the pivot inputs' sets, which output sets are not zero on
each interval of an output.  For a given system these never change, only the values
do (the sets' corners, the weights, the intervals' ends), so :func:`system_source`
writes the function for that structure: every loop over sets, cells, rules and
intervals written out, the memberships and levels in local variables instead of
scratch arrays, each interval's case (one set, two, more) known.  The values are still
read from the packed block, at offsets from the system's start written as constants,
so a system with the same structure and other values (the paper's schedulers on other
universes, most tuning trials) runs the same compiled code.  (The breakpoints inside an
output's universe are structure: a corner a rounding error inside the universe's end
adds an interval, and a structure.)

Each operation is :mod:`.fast`'s, on the same operands and in the same order (the same
helpers: :func:`.fast._trap`, :func:`.fast_geom._one`, ``_two``, ``_many``, the
membership functions), so the
result is the same to the last bit; the tests check that on random systems.  On the
paper's schedulers one inference takes about 0.4 of the time, and a closed-loop run
about half (``benchmarks/bench_paper.py``).

:func:`unrolled_law` builds the law on it (:func:`.law.fuzzy_unrolled_law`, with one
generated function per system) in a module of its own, which numba caches on disk like
the loops (:func:`armbench.engine.specialise.build_module`).  A system whose structure is
too large to unroll (:data:`MAX_RECORDS`, :data:`MAX_ENTRIES`: compile time grows with
it), or a law of another shape (one system of four inputs), stays on the loops of
:mod:`.fast`.
"""

from __future__ import annotations

import functools

import numpy as np

from . import fast as F
from . import packed as P

__all__ = ["MAX_ENTRIES", "MAX_RECORDS", "system_source", "unrolled_eval", "unrolled_law",
           "unrolled_reason", "unrolled_system"]

#: Largest number of rule records, and of (interval, output set) entries, written out:
#: beyond them the generated function would take longer to compile than it saves.
MAX_RECORDS, MAX_ENTRIES = 128, 96


class _Block:
    """Integer reads of one system's packed block (``p[fo:]``) and fast block (``p[go:]``)."""

    def __init__(self, p: np.ndarray, fo: int, go: int):
        self.p, self.fo, self.go = p, fo, go

    def f(self, k: int) -> int:          # the system's header, as an integer
        return int(self.p[self.fo + k])

    def g(self, k: int) -> int:          # the fast block, as an integer
        return int(self.p[self.go + k])


def unrolled_reason(p: np.ndarray, fo: int, go: int) -> str | None:
    """Why the system packed at ``p[fo:]`` (fast block at ``p[go:]``) is not unrolled, or
    ``None`` where it is."""
    b = _Block(p, fo, go)
    n0, n1 = b.g(F._F_N0), b.g(F._F_N1)
    cs = b.g(F._F_CELLS)
    records = b.g(cs + n0 * n1) + b.g(F._F_NALW)
    if records > MAX_RECORDS:
        return f"{records} rule records (more than {MAX_RECORDS})"
    entries = 0
    for o in range(b.f(P.H_NOUT)):
        ob = b.g(F._F_OUT + o)
        gn = b.g(ob)
        entries += b.g(ob + 1 + gn + gn - 1)
    if entries > MAX_ENTRIES:
        return f"{entries} output set pieces (more than {MAX_ENTRIES})"
    return None


def system_source(p: np.ndarray, fo: int, go: int, name: str) -> str:
    """The text of ``name(p, fo, go, x0, ..., x{n-1})``, which returns ``(mask, y0, ...)``:
    :func:`.fast.fast_eval` of the system at ``p[fo:]`` (fast block at ``p[go:]``)
    unrolled to its structure (:func:`unrolled_reason` must be ``None``)."""
    b = _Block(p, fo, go)
    nin, nout = b.f(P.H_NIN), b.f(P.H_NOUT)
    rng, vst = b.f(P.H_RANGES), b.f(P.H_VSTART)
    clip = p[fo + P.H_CLIP] > 0
    andm, orm = b.f(P.H_AND), b.f(P.H_OR)
    nmu, nlev, mfs = b.g(F._F_NMU), b.g(F._F_NLEV), b.g(F._F_MFS)
    xs = [f"x{i}" for i in range(nin)]
    out = [f"def {name}(p, fo, go, {', '.join(xs)}):"]

    def put(depth: int, text: str) -> None:
        out.append("    " * depth + text)

    def pv(k: int) -> str:            # a value of the fast block
        return f"p[go + {k}]"

    def mu(slot: int) -> str:          # a membership slot: a set, its complement, 1 or 0
        return f"mu{slot}"

    def lev(slot: int) -> str:
        return f"lev{slot}"

    def conj(acc: str, m: str) -> str:
        return f"min({acc}, {m})" if andm == P.AND_MIN else f"{acc} * {m}"

    def disj(acc: str, m: str) -> str:
        return f"max({acc}, {m})" if orm == P.OR_MAX else f"{acc} + {m} - {acc} * {m}"

    # memberships (.fast._memberships), their complements, then 1 and 0
    plin = b.g(F._F_PLIN) > 0
    mft, mfp = b.f(P.H_MFTYPE), b.f(P.H_MFPAR)
    for i in range(nin):
        if clip:
            put(1, f"x{i} = min(max(x{i}, p[fo + {rng + 2 * i}]), p[fo + {rng + 2 * i + 1}])")
        for j in range(b.f(vst + i), b.f(vst + i + 1)):
            if plin:         # every input set a trapezoid of the fast block
                q = mfs + 4 * j
                put(1, f"{mu(j)} = _trap({pv(q)}, {pv(q + 1)}, {pv(q + 2)}, {pv(q + 3)}, x{i})")
                continue
            code = b.f(mft + j)
            args = ", ".join(f"p[fo + {mfp + 4 * j + k}]" for k in range(4))
            fn = "pl_value" if code <= 1 else "_mf_smooth"    # what mf_value calls
            put(1, f"{mu(j)} = {fn}({code}, {args}, x{i})")
    if b.g(F._F_NOT) > 0:
        for j in range(nmu):
            put(1, f"{mu(nmu + j)} = 1.0 - {mu(j)}")
    put(1, f"{mu(2 * nmu)} = 1.0")
    put(1, f"{mu(2 * nmu + 1)} = 0.0")

    # levels (.fast._fire)
    for j in range(nlev + 1):
        put(1, f"{lev(j)} = 0.0")
    rec = b.g(F._F_REC)
    cs = b.g(F._F_CELLS)
    piv0, piv1, n0, n1 = b.g(F._F_PIV0), b.g(F._F_PIV1), b.g(F._F_N0), b.g(F._F_N1)
    first = cs + n0 * n1 + 1
    two_one = nin == 2 and nout == 1

    def record(depth: int, q: int) -> None:     # a rule record's AND of its slots
        put(depth, "acc = 1.0")
        for i in range(nin):
            put(depth, f"acc = {conj('acc', mu(b.g(q + 2 + i)))}")
        put(depth, f"a = {pv(q + 1)} * acc")
        for o in range(nout):
            c = b.g(q + 2 + nin + o)
            put(depth, f"{lev(c)} = max({lev(c)}, a)")

    for j0 in range(n0):
        cells = [(j1, range(b.g(cs + j0 * n1 + j1), b.g(cs + j0 * n1 + j1 + 1)))
                 for j1 in range(n1)]
        cells = [(j1, rs) for j1, rs in cells if len(rs)]
        if not cells:
            continue
        m0 = mu(piv0 + j0)
        put(1, f"if {m0} > 0.0:")
        for j1, rs in cells:
            m1 = mu(piv1 + j1)
            put(2, f"if {m1} > 0.0:")
            if two_one:          # the antecedents are the pivots' sets
                put(3, f"acc = {conj(m0, m1)}")
                for r in rs:
                    q = first + 5 * r
                    c = b.g(q + 4)
                    put(3, f"{lev(c)} = max({lev(c)}, {pv(q + 1)} * acc)")
            else:
                for r in rs:
                    record(3, first + rec * r)
    qa = b.g(F._F_ALW)
    for r in range(b.g(F._F_NALW)):
        q = qa + rec * r
        if p[go + q] > 0.5:
            record(1, q)
            continue
        put(1, "acc = 0.0")
        for i in range(nin):
            put(1, f"acc = {disj('acc', mu(b.g(q + 2 + i)))}")
        put(1, f"a = {pv(q + 1)} * acc")
        for o in range(nout):
            c = b.g(q + 2 + nin + o)
            put(1, f"{lev(c)} = max({lev(c)}, a)")

    # each output's centroid (.fast._centroid), interval by interval
    put(1, "mask = 0")
    scratch = False
    for o in range(nout):
        ob = b.g(F._F_OUT + o)
        gn = b.g(ob)
        grid, starts = ob + 1, ob + 1 + gn
        ent = starts + gn
        put(1, "area = 0.0")
        put(1, "mom = 0.0")
        for j in range(gn - 1):
            es = [ent + 3 * e for e in range(b.g(starts + j), b.g(starts + j + 1))]
            y = f"{pv(grid + j)}, {pv(grid + j + 1)}"
            if len(es) in (1, 2):
                k = b.g(es[0])
                one = f"_one({y}, {pv(es[0] + 1)}, {pv(es[0] + 2)}, {lev(k)})"
                put(1, f"if {lev(k)} > 0.0:")
                if len(es) == 2:
                    k2 = b.g(es[1])
                    put(2, f"if {lev(k2)} > 0.0:")
                    put(3, f"a1, m1 = _two({y}, {pv(es[0] + 1)}, {pv(es[0] + 2)}, {lev(k)}, "
                           f"{pv(es[1] + 1)}, {pv(es[1] + 2)}, {lev(k2)})")
                    put(2, "else:")
                    put(3, f"a1, m1 = {one}")
                else:
                    put(2, f"a1, m1 = {one}")
                put(2, "area += a1")
                put(2, "mom += m1")
                if len(es) == 2:
                    put(1, f"elif {lev(k2)} > 0.0:")
                    put(2, f"a1, m1 = _one({y}, {pv(es[1] + 1)}, {pv(es[1] + 2)}, {lev(k2)})")
                    put(2, "area += a1")
                    put(2, "mom += m1")
            elif es:             # three sets or more: .fast._centroid's own form
                scratch = True
                put(1, "m = 0")
                for e in es:
                    k = b.g(e)
                    put(1, f"if {lev(k)} > 0.0:")
                    put(2, f"va[m] = {pv(e + 1)}")
                    put(2, f"vb[m] = {pv(e + 2)}")
                    put(2, f"lv[m] = {lev(k)}")
                    put(2, "m += 1")
                put(1, "if m > 0:")
                put(2, "if m == 1:")
                put(3, f"a1, m1 = _one({y}, va[0], vb[0], lv[0])")
                put(2, "elif m == 2:")
                put(3, f"a1, m1 = _two({y}, va[0], vb[0], lv[0], va[1], vb[1], lv[1])")
                put(2, "else:")
                put(3, f"a1, m1 = _many({y}, va, vb, lv, np.int64(m), cut, fs, ft)")
                put(2, "area += a1")
                put(2, "mom += m1")
        put(1, "if area > 0.0:")
        put(2, f"y{o} = mom / area")
        put(1, "else:")
        put(2, f"y{o} = p[fo + {b.f(P.H_DEFAULT) + o}]")
        put(2, f"mask |= {1 << o}")
    put(1, f"return mask, {', '.join(f'y{o}' for o in range(nout))}")
    if scratch:
        out[1:1] = [f"    {v} = stack_empty({F.ACT_MAX})" for v in ("va", "vb", "lv", "fs", "ft", "cut")]
    return "\n".join(out) + "\n"


_SYSTEM_DECORATOR = '@njit(cache=True, error_model="numpy", _nrt=False)\n'


@functools.cache
def _helpers() -> dict[str, object]:
    """The helpers the generated functions call: :mod:`.fast`'s, :mod:`.fast_geom`'s and
    :mod:`.membership`'s, the first three called rather than inlined.  Inlined at each
    of their sites (a system of the paper has 18), numba took 26 s to compile one
    system; called, 5 s, and a call runs as fast (they are compiled once per process,
    whatever the number of systems)."""
    from ...engine.specialise import called
    from .fast_geom import _one, _two
    from .membership import _mf_smooth, pl_value

    return {"_trap": called(F._trap), "_one": called(_one), "_two": called(_two),
            "pl_value": pl_value, "_mf_smooth": _mf_smooth}


def _bound() -> dict[str, object]:
    from .fast_geom import _many
    from .stack import stack_empty

    return {**_helpers(), "_many": _many, "stack_empty": stack_empty}


def unrolled_system(p: np.ndarray, fo: int, go: int):
    """The compiled :func:`system_source` of the system at ``p[fo:]`` (fast block at
    ``p[go:]``), in a module of its own that numba caches: ``f(p, fo, go, x0, ...)``
    returns ``(mask, y0, ...)``, as :func:`.fast.fast_eval` would.  Raises ``ValueError``
    where the system is not unrolled."""
    from ...engine.specialise import build_module

    why = unrolled_reason(p, fo, go)
    if why is not None:
        raise ValueError(f"fis: not unrolled ({why})")
    text = _SYSTEM_DECORATOR + system_source(p, fo, go, "_SYSTEM")
    return build_module("fuzzy_system", (), "_SYSTEM", {}, _bound(), "", generated={"_SYSTEM": text})


def unrolled_law(params: np.ndarray):
    """The compiled :func:`.law.fuzzy_unrolled_law` for the fast law's ``params`` (two
    systems of two inputs and one output each, :meth:`FuzzyGainScheduler._fast_law
    <armbench.controllers.fuzzy.FuzzyGainScheduler._fast_law>`), or ``None`` where a
    system is not unrolled (:func:`unrolled_reason`) or the law has another shape."""
    from ...engine.specialise import build_module
    from .law import fuzzy_unrolled_eval, fuzzy_unrolled_law

    p = np.asarray(params, dtype=float)
    if int(p[1]) != 2:
        return None
    texts = {}
    for k in range(2):
        fo, go = int(p[2 + 2 * k]), int(p[3 + 2 * k])
        if int(p[fo + P.H_NIN]) != 2 or int(p[fo + P.H_NOUT]) != 1:
            return None
        if unrolled_reason(p, fo, go) is not None:
            return None
        name = f"_SYSTEM{k + 1}"
        texts[name] = _SYSTEM_DECORATOR + system_source(p, fo, go, name)
    return build_module("fuzzy_law", (fuzzy_unrolled_law, fuzzy_unrolled_eval),
                        "fuzzy_unrolled_law", {}, _bound(), _SYSTEM_DECORATOR, generated=texts)


def unrolled_eval(kernel):
    """The batch evaluation of one system beside the unrolled law ``kernel``
    (:func:`.law.fuzzy_unrolled_eval`): the functions the law calls, so that evaluating
    the systems (the report's control surfaces) compiles nothing more than the law."""
    return kernel.py_func.__globals__["fuzzy_unrolled_eval"]
