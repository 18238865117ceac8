"""Where a smooth output set meets a level: the points ``mu(y) = w`` (in closed form per
membership function, else bracketed and bisected), breakpoints of the quadrature of a
clipped aggregate (:mod:`.pieces`, :mod:`.centroid`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .membership import _mf_smooth
from .packed import (
    _isort,
)

__all__ = ["put_point", "smooth_level_points"]


@njit(cache=True, error_model="numpy", inline="always")
def put_point(pts, n, y, lo, hi):
    """Append ``y`` where inside the range; returns the new count."""
    if lo < y < hi:
        pts[n] = y
        n += 1
    return n


@njit(cache=True, error_model="numpy", inline="always")
def _smf_at(a, b, m):
    """The point of ``[a, b]`` where ``smf(a, b)`` (rising from 0 to 1) equals ``m``."""
    if m <= 0.5:
        return a + (b - a) * math.sqrt(0.5 * m)
    return b - (b - a) * math.sqrt(0.5 * (1.0 - m))


@njit(cache=True, error_model="numpy")
def _bracketed_levels(code, p0, p1, p2, p3, m, lo, hi, pts, n, cap):
    """Where a sum or product of two sigmoids (dsigmf code 8, psigmf code 9) equals ``m``
    inside the range, at most ``cap`` points: its value minus ``m`` sampled 16 times on
    every interval between the range ends, the centres and 1, 3, 6, 12, 24 and 48 widths
    from each centre (so every crossing not closer than 1/16 of such an interval to
    another is bracketed), each sign change bisected to rounding.  Beyond 48 widths from
    both centres the sigmoids are within ``exp(-48)`` of their limits."""
    grid = np.empty(28)
    g = 0
    grid[g] = lo
    grid[g + 1] = hi
    g = 2
    for c, a in ((p1, p0), (p3, p2)):
        g = put_point(grid, g, c, lo, hi)
        if a != 0.0:
            w = 1.0 / abs(a)
            for k in (1.0, 3.0, 6.0, 12.0, 24.0, 48.0):
                g = put_point(grid, g, c - k * w, lo, hi)
                g = put_point(grid, g, c + k * w, lo, hi)
    _isort(grid, g)
    found = 0
    ya = lo
    fa = _mf_smooth(code, p0, p1, p2, p3, ya) - m
    for i in range(g - 1):
        s = grid[i]
        h = grid[i + 1] - s
        if not h > 0.0:
            continue
        for k in range(1, 17):
            yb = s + h * k / 16.0 if k < 16 else grid[i + 1]
            fb = _mf_smooth(code, p0, p1, p2, p3, yb) - m
            if found < cap:
                if fb == 0.0:
                    if lo < yb < hi:
                        pts[n] = yb
                        n += 1
                        found += 1
                elif fa != 0.0 and (fa < 0.0) != (fb < 0.0):
                    u = ya
                    v = yb
                    fu = fa
                    for _ in range(200):
                        mid = 0.5 * (u + v)
                        if not (u < mid < v):
                            break
                        fm = _mf_smooth(code, p0, p1, p2, p3, mid) - m
                        if fm == 0.0:
                            u = v = mid
                            break
                        if (fm < 0.0) == (fu < 0.0):
                            u = mid
                            fu = fm
                        else:
                            v = mid
                    n = put_point(pts, n, 0.5 * (u + v), lo, hi)
                    found += 1
            ya = yb
            fa = fb
    return n


@njit(cache=True, error_model="numpy")
def smooth_level_points(flat, off, code, sign, level, lo, hi, pts, n):
    """Append where a smooth set (codes 2-10, parameters at ``flat[off:]``) meets its clip
    ``level`` under min implication (``1 - level`` for a NOT consequent), inside the
    range; returns the new count.  There ``min(mu, level)`` has a kink, so these points
    are breakpoints of the quadrature.  Solved in closed form on every monotone piece of
    the shape (Gaussian, bell, sigmoid, z/s/pi, both sides of gauss2mf and the middle of
    one whose centres are crossed); dsigmf and psigmf by a bracketed search
    (:func:`_bracketed_levels`).  At most 8 points per set."""
    m = level if sign > 0 else 1.0 - level
    if not 0.0 < m < 1.0:
        return n
    p0 = flat[off]
    p1 = flat[off + 1]
    p2 = flat[off + 2]
    p3 = flat[off + 3]
    if code == 2:                                   # gaussmf [sigma, c]
        r = abs(p0) * math.sqrt(-2.0 * math.log(m))
        n = put_point(pts, n, p1 - r, lo, hi)
        n = put_point(pts, n, p1 + r, lo, hi)
    elif code == 3:                                 # gauss2mf [s1, c1, s2, c2]
        q2 = -2.0 * math.log(m)
        q = math.sqrt(q2)
        y = p1 - abs(p0) * q                        # left side alone (y < c1, y <= c2)
        if y <= p3:
            n = put_point(pts, n, y, lo, hi)
        y = p3 + abs(p2) * q                        # right side alone (y > c2, y >= c1)
        if y >= p1:
            n = put_point(pts, n, y, lo, hi)
        if p3 < p1:                                 # c2 < y < c1: both sides, a quadratic
            d = p1 - p3                             # in u = y - c2
            i1 = 1.0 / (p0 * p0)
            i2 = 1.0 / (p2 * p2)
            qa = i1 + i2
            qb = -2.0 * d * i1
            qc = d * d * i1 - q2
            disc = qb * qb - 4.0 * qa * qc
            if disc >= 0.0:
                sq = math.sqrt(disc)
                r1 = (-qb - sq) / (2.0 * qa)
                r2 = (-qb + sq) / (2.0 * qa)
                for u in (r1, r2):
                    if 0.0 < u < d:
                        n = put_point(pts, n, p3 + u, lo, hi)
    elif code == 4:                                 # gbellmf [a, b, c]
        if p1 != 0.0:
            r = abs(p0) * (1.0 / m - 1.0) ** (1.0 / (2.0 * p1))
            n = put_point(pts, n, p2 - r, lo, hi)
            n = put_point(pts, n, p2 + r, lo, hi)
    elif code == 5:                                 # sigmf [a, c]
        if p0 != 0.0:
            n = put_point(pts, n, p1 - math.log(1.0 / m - 1.0) / p0, lo, hi)
    elif code == 6:                                 # zmf [a, b] = 1 - smf(a, b)
        n = put_point(pts, n, _smf_at(p0, p1, 1.0 - m), lo, hi)
    elif code == 7:                                 # smf [a, b]
        n = put_point(pts, n, _smf_at(p0, p1, m), lo, hi)
    elif code == 10:                                # pimf [a, b, c, d] = smf(a, b) zmf(c, d)
        if p1 > p0:
            n = put_point(pts, n, _smf_at(p0, p1, m), lo, hi)
        if p3 > p2:
            n = put_point(pts, n, _smf_at(p2, p3, 1.0 - m), lo, hi)
    elif code == 8 or code == 9:
        n = _bracketed_levels(code, p0, p1, p2, p3, m, lo, hi, pts, n, 8)
    return n
