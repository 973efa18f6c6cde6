"""The paper's printed PH construction, eqs. (3)-(16), implemented literally, with switches.

Used by ``notebooks/02_table1.ipynb`` and ``tests/test_errata.py`` to test the hypothesis that
Table 1 was computed from the equations as printed (or with some of the misprints), and to show
which printed forms fail to interpolate the Hermite data.

Plain numpy, independent of :mod:`phjax.ph` (so it can serve as a reference).  Each correction of
``docs/errata.md`` is a flag; ``PRINTED = frozenset()`` is the text as printed and
``LEG = {"c5", "c13", "c16", "cb", "c12", "c14"}`` / ``RPRIME = {"c5", "c13", "c16", "cb", "c15"}``
are the two self-consistent corrected versions (eps = control-polygon leg / eps = |r'(0)|).

Flags:
  c5  eq. (5): factor 2/15 (not 1/5) on (u1^2 - v1^2, 2 u1 v1).
  c12 eqs. (9), (12): Delta is the leg P1 - P0 (so P1 = P0 + Delta, P4 = P5 -/+ Delta).
  c13 eq. (13): P4 = P5 - Delta_f / 5 (not +).
  c14 eq. (14): sqrt(5/2) in front, as in (15) (the "5" of sign(5 Delta y) belongs under the root).
  c15 eq. (15): sqrt(1/2) in front, as in (14) (Delta is r'(1), no factor 5).
  c16 eq. (16): sqrt(1/2) [sqrt(c + a), sign(b) sqrt(c - a)] (printed: c + a without the root).
  cb  b: 9/8 (u0 v0 + u2 v2) + 5/8 (u0 v2 + u2 v0) (printed: minus signs).
"""

from __future__ import annotations

import itertools

import numpy as np

FLAGS = ("c5", "c12", "c13", "c14", "c15", "c16", "cb")
PRINTED: frozenset = frozenset()
LEG = frozenset({"c5", "c12", "c13", "c14", "c16", "cb"})
RPRIME = frozenset({"c5", "c13", "c15", "c16", "cb"})


def control_points(start, goal, eps0, eps1, fixes=frozenset()):
    """Control points P0..P5 of the four branches, per the printed eqs. (3)-(16) plus ``fixes``.

    Args:
      start, goal: ``(..., 3)`` poses (x, y, heading rad).
      eps0, eps1: ``(...)`` the paper's tangent vector lengths eps_s, eps_f = |Delta|.
      fixes: subset of :data:`FLAGS`.

    Returns:
      ``(..., 4, 6, 2)`` control points; branches ordered (w2 sign, root sign) = (+,+), (+,-),
      (-,+), (-,-) as ``phjax.ph.BRANCHES``.
    """
    bad = set(fixes) - set(FLAGS)
    if bad:
        raise ValueError(f"unknown fixes {sorted(bad)}")
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    eps0, eps1 = np.asarray(eps0, float), np.asarray(eps1, float)
    shape = np.broadcast_shapes(start.shape[:-1], goal.shape[:-1], eps0.shape, eps1.shape)
    start = np.broadcast_to(start, shape + (3,))
    goal = np.broadcast_to(goal, shape + (3,))
    eps0, eps1 = np.broadcast_to(eps0, shape), np.broadcast_to(eps1, shape)
    p0, p5 = start[..., :2], goal[..., :2]
    dxs, dys = eps0 * np.cos(start[..., 2]), eps0 * np.sin(start[..., 2])
    dxf, dyf = eps1 * np.cos(goal[..., 2]), eps1 * np.sin(goal[..., 2])
    ds = np.stack([dxs, dys], -1)
    df = np.stack([dxf, dyf], -1)
    leg = 1.0 if "c12" in fixes else 0.2
    p1 = p0 + leg * ds                                   # (12)
    p4 = p5 - leg * df if "c13" in fixes else p5 + leg * df   # (13)
    f0 = np.sqrt(5 / 2) if "c14" in fixes else np.sqrt(1 / 2)
    u0 = f0 * np.sqrt(eps0 + dxs)                        # (14)
    v0 = f0 * np.sign(5 * dys) * np.sqrt(np.maximum(eps0 - dxs, 0.0))
    f2 = np.sqrt(1 / 2) if "c15" in fixes else np.sqrt(5 / 2)
    out = []
    for s2, s1 in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        u2 = s2 * f2 * np.sqrt(eps1 + dxf)               # (15)
        v2 = s2 * f2 * np.sign(dyf) * np.sqrt(np.maximum(eps1 - dxf, 0.0))
        x1, y1, x4, y4 = p1[..., 0], p1[..., 1], p4[..., 0], p4[..., 1]
        a = 9 / 16 * (u0**2 - v0**2 + u2**2 - v2**2) + 5 / 8 * (u0 * u2 - v0 * v2) + 7.5 * (x4 - x1)
        if "cb" in fixes:
            b = 9 / 8 * (u0 * v0 + u2 * v2) + 5 / 8 * (u0 * v2 + u2 * v0) + 7.5 * (y4 - y1)
        else:
            b = 9 / 8 * (u0 * v0 - u2 * v2) + 5 / 8 * (u0 * v2 - u2 * v0) + 7.5 * (y4 - y1)
        c = np.hypot(a, b)
        first = np.sqrt(c + a) if "c16" in fixes else c + a
        sb = np.where(b < 0, -1.0, 1.0)
        u1 = -0.75 * (u0 + u2) + s1 * np.sqrt(0.5) * first          # (16)
        v1 = -0.75 * (v0 + v2) + s1 * np.sqrt(0.5) * sb * np.sqrt(np.maximum(c - a, 0.0))
        p2 = p1 + 0.2 * np.stack([u0 * u1 - v0 * v1, u0 * v1 + u1 * v0], -1)        # (4)
        k5 = 2 / 15 if "c5" in fixes else 1 / 5
        p3 = (p2 + k5 * np.stack([u1**2 - v1**2, 2 * u1 * v1], -1)
              + np.stack([u0 * u2 - v0 * v2, u0 * v2 + u2 * v0], -1) / 15)          # (5)
        out.append(np.stack([p0, p1, p2, p3, p4, p5], -2))
    return np.stack(out, -3)


def measures(pts, samples: int = 2001):
    """Length, max |kappa| and bending energy of Bezier quintics ``(..., 6, 2)`` by dense sampling.

    ``kappa = (x' y'' - y' x'') / |r'|^3`` (general, not PH), ``E = int kappa^2 |r'| dt``
    (trapezoid), ``L = int |r'| dt``.
    """
    t = np.linspace(0.0, 1.0, samples)
    d1 = 5 * np.diff(pts, axis=-2)                 # (..., 5, 2) hodograph control points
    d2 = 4 * np.diff(d1, axis=-2)                  # (..., 4, 2)
    def bez(cp, n):
        from math import comb
        basis = np.stack([comb(n, k) * t**k * (1 - t) ** (n - k) for k in range(n + 1)], -1)
        return np.einsum("tk,...kd->...td", basis, cp)
    r1, r2 = bez(d1, 4), bez(d2, 3)
    sp = np.hypot(r1[..., 0], r1[..., 1])
    kap = (r1[..., 0] * r2[..., 1] - r1[..., 1] * r2[..., 0]) / np.maximum(sp, 1e-300) ** 3
    length = np.trapezoid(sp, t, axis=-1)
    energy = np.trapezoid(kap**2 * sp, t, axis=-1)
    return length, np.max(np.abs(kap), axis=-1), energy


def table(start, goal, eps0, eps1, fixes=frozenset(), select="energy"):
    """Max |kappa| of the branch chosen by ``select`` ("energy" or "length") per problem."""
    L, K, E = measures(control_points(start, goal, eps0, eps1, fixes))
    score = {"energy": E, "length": L}[select]
    score = np.where(np.isfinite(score), score, np.inf)
    k = np.argmin(score, axis=-1)
    return np.take_along_axis(K, k[..., None], -1)[..., 0]


def all_fix_sets():
    """Every subset of :data:`FLAGS` (128)."""
    for r in range(len(FLAGS) + 1):
        yield from (frozenset(s) for s in itertools.combinations(FLAGS, r))
