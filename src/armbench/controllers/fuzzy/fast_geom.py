"""The geometry of the max-min fast path (:mod:`.fast`): area and moment of the upper
envelope of clipped lines on one interval, in closed form.

On an interval between two breakpoints of an output, each fired set is ``min(level,
line)``.  The aggregate, their maximum, is split where a set meets its level and where
the largest set changes (the crossing of two lines); on each piece it is one line, whose
area ``(b - a)(fa + fb)/2`` and moment ``(b - a)(fa (2a + b) + fb (a + 2b))/6`` are exact.
One set (:func:`_one`) and two (:func:`_two`) have straight-line code: two sets of which
one does not rise and the other does not fall (neighbouring triangles, the usual case)
cross at most once, found in closed form (:func:`_apart`); two rising or falling together
are split at their clip points and crossings (:func:`_same`).  More sets go through
:func:`_many`, which walks the envelope from the left end (:func:`_envelope`).
"""

from __future__ import annotations

from numba import njit

__all__ = ["_many", "_one", "_piece", "_two"]


@njit(cache=True, error_model="numpy", inline="always")
def _piece(ya, yb, fa, fb):
    """Area and moment of the line from ``(ya, fa)`` to ``(yb, fb)``."""
    w = yb - ya
    return 0.5 * w * (fa + fb), w / 6.0 * (fa * (2.0 * ya + yb) + fb * (ya + 2.0 * yb))


@njit(cache=True, error_model="numpy", inline="always")
def _one(y0, y1, va, vb, lev):
    """Area and moment of ``min(lev, line)`` on ``[y0, y1]``, the line from ``va`` to ``vb``."""
    fa = min(lev, va)
    fb = min(lev, vb)
    if (va - lev) * (vb - lev) < 0.0:
        yc = y0 + (lev - va) / (vb - va) * (y1 - y0)
        a1, m1 = _piece(y0, yc, fa, lev)
        a2, m2 = _piece(yc, y1, lev, fb)
        return a1 + a2, m1 + m2
    return _piece(y0, y1, fa, fb)


@njit(cache=True, error_model="numpy", inline="always")
def _max2(ya, yb, f1a, f1b, f2a, f2b):
    """Area and moment of the larger of two lines on ``[ya, yb]`` (values at the ends)."""
    da = f1a - f2a
    db = f1b - f2b
    if da * db < 0.0:
        s = da / (da - db)
        yc = ya + (yb - ya) * s
        gc = f1a + (f1b - f1a) * s
        a1, m1 = _piece(ya, yc, max(f1a, f2a), gc)
        a2, m2 = _piece(yc, yb, gc, max(f1b, f2b))
        return a1 + a2, m1 + m2
    return _piece(ya, yb, max(f1a, f2a), max(f1b, f2b))


@njit(cache=True, error_model="numpy", inline="always")
def _apart(y0, y1, vaa, vba, la, vab, vbb, lb):
    """:func:`_two` where set ``a`` does not rise and set ``b`` does not fall: ``a`` is the
    larger up to one crossing, ``b`` after it."""
    faa = min(la, vaa)
    fab = min(lb, vab)
    if faa <= fab:
        return _one(y0, y1, vab, vbb, lb)
    if min(la, vba) >= min(lb, vbb):
        return _one(y0, y1, vaa, vba, la)
    da = vba - vaa
    db = vbb - vab
    tc = (vaa - vab) / (db - da)        # where the lines cross, unless a level is lower
    hc = vaa + da * tc
    if hc > la or hc > lb:
        tc = (la - vab) / db if la <= lb else (lb - vaa) / da
    tc = min(max(tc, 0.0), 1.0)
    yc = y0 + (y1 - y0) * tc
    a1, m1 = _one(y0, yc, vaa, vaa + da * tc, la)
    a2, m2 = _one(yc, y1, vab + db * tc, vbb, lb)
    return a1 + a2, m1 + m2


@njit(cache=True, error_model="numpy", inline="always")
def _two(y0, y1, va1, vb1, l1, va2, vb2, l2):
    """Area and moment of ``max(min(l1, line1), min(l2, line2))`` on ``[y0, y1]``."""
    if vb1 <= va1 and vb2 >= va2:
        return _apart(y0, y1, va1, vb1, l1, va2, vb2, l2)
    if vb2 <= va2 and vb1 >= va1:
        return _apart(y0, y1, va2, vb2, l2, va1, vb1, l1)
    return _same(y0, y1, va1, vb1, l1, va2, vb2, l2)


@njit(cache=True, error_model="numpy", inline="always")
def _upto(t, y0, w, ya, f1a, f2a, l1, va1, d1, l2, va2, d2):
    """:func:`_same`'s piece from ``ya`` (where the clipped sets are ``f1a``, ``f2a``) to
    the fraction ``t`` of the interval: its area and moment, then the new left end and the
    sets' values there."""
    yb = y0 + w * t
    f1b = min(l1, va1 + d1 * t)
    f2b = min(l2, va2 + d2 * t)
    a, m = _max2(ya, yb, f1a, f1b, f2a, f2b)
    return a, m, yb, f1b, f2b


@njit(cache=True, error_model="numpy", inline="always")
def _same(y0, y1, va1, vb1, l1, va2, vb2, l2):
    """:func:`_two` of two sets rising (or falling) together: split where each line meets
    its level, then the larger of two lines on each piece."""
    t1 = (l1 - va1) / (vb1 - va1) if (va1 - l1) * (vb1 - l1) < 0.0 else 1.0
    t2 = (l2 - va2) / (vb2 - va2) if (va2 - l2) * (vb2 - l2) < 0.0 else 1.0
    if t2 < t1:
        t1, t2 = t2, t1
    w = y1 - y0
    d1 = vb1 - va1
    d2 = vb2 - va2
    f1a = min(l1, va1)
    f2a = min(l2, va2)
    area = 0.0
    mom = 0.0
    ya = y0
    if t1 < 1.0:
        a, m, ya, f1a, f2a = _upto(t1, y0, w, ya, f1a, f2a, l1, va1, d1, l2, va2, d2)
        area += a
        mom += m
        if t2 < 1.0 and t2 > t1:
            a, m, ya, f1a, f2a = _upto(t2, y0, w, ya, f1a, f2a, l1, va1, d1, l2, va2, d2)
            area += a
            mom += m
    a, m = _max2(ya, y1, f1a, min(l1, vb1), f2a, min(l2, vb2))
    return area + a, mom + m


@njit(cache=True, error_model="numpy", inline="always")
def _envelope(ya, yb, fs, ft, m):
    """Area and moment of the upper envelope of ``m`` lines on ``[ya, yb]`` (line ``k``
    from ``fs[k]`` at ``ya`` to ``ft[k]`` at ``yb``): from the left end, follow the largest
    line until the first line rising faster overtakes it.  Each switch goes to a line with
    a larger ``ft``, so there are at most ``m - 1``."""
    cur = 0
    for k in range(1, m):
        if fs[k] > fs[cur] or (fs[k] == fs[cur] and ft[k] > ft[cur]):
            cur = k
    area = 0.0
    mom = 0.0
    sa = 0.0
    w = yb - ya
    ys = ya
    gs = fs[cur]
    for _ in range(m):
        best = 1.0
        nxt = -1
        for k in range(m):
            if ft[k] > ft[cur]:
                num = fs[cur] - fs[k]
                s = num / (num + (ft[k] - ft[cur])) if num > 0.0 else 0.0
                s = min(max(s, sa), 1.0)
                if s < best or (s == best and nxt >= 0 and ft[k] > ft[nxt]):
                    best = s
                    nxt = k
        if nxt < 0:
            break
        ye = ya + w * best
        ge = fs[cur] + (ft[cur] - fs[cur]) * best
        a, mo = _piece(ys, ye, gs, ge)
        area += a
        mom += mo
        sa = best
        ys = ye
        cur = nxt
        gs = fs[cur] + (ft[cur] - fs[cur]) * best
    a, mo = _piece(ys, yb, gs, ft[cur])
    return area + a, mom + mo


@njit(cache=True, error_model="numpy", _nrt=False)
def _many(y0, y1, va, vb, lv, m, cut, fs, ft):
    """Area and moment of ``max_k min(lv[k], line_k)`` on ``[y0, y1]`` (``m >= 3`` sets)."""
    nc = 0
    for k in range(m):
        if (va[k] - lv[k]) * (vb[k] - lv[k]) < 0.0:
            c = (lv[k] - va[k]) / (vb[k] - va[k])
            j = nc - 1                   # insertion into the sorted cuts
            while j >= 0 and cut[j] > c:
                cut[j + 1] = cut[j]
                j -= 1
            cut[j + 1] = c
            nc += 1
    area = 0.0
    mom = 0.0
    ta = 0.0
    w = y1 - y0
    ya = y0
    for i in range(nc + 1):
        tb = cut[i] if i < nc else 1.0
        if not tb > ta:
            continue
        yb = y0 + w * tb if i < nc else y1
        for k in range(m):
            d = vb[k] - va[k]
            fs[k] = min(lv[k], va[k] + d * ta)
            ft[k] = min(lv[k], va[k] + d * tb if i < nc else vb[k])
        a, mo = _envelope(ya, yb, fs, ft, m)
        area += a
        mom += mo
        ta = tb
        ya = yb
    return area, mom
