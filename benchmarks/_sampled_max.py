"""The planner's maximum curvature before it was certified, as a benchmark baseline.

A sampled search (the method phjax used before the certified root chain of ``docs/geometry.md``):
``samples + 1`` uniform samples of ``|kappa|`` (12 intervals in float32, 32 in float64), the
``peaks`` largest local maxima and the real parts of the roots of ``w`` refined by a few bracketed
Newton steps on the stationarity quintic.  It can miss a narrow peak (the defect the certified
search removes), so it serves only to measure what the certified search costs:
:func:`sampled_planner` swaps it into :func:`phjax.ph.preimage_measures` and turns the screened
fitness off, which is the planner as it computed before, in the same process.
"""

from __future__ import annotations

import contextlib

import jax
import jax.numpy as jnp
import numpy as np

from phjax import objective, ph

#: (samples, peaks, Newton steps) by dtype.itemsize >= 8, as the planner used them.
SETTINGS = {True: (32, 3, 8), False: (12, 2, 2)}


def _abs_kappa(n, s, t):
    sv = ph.horner(s, t)
    return jnp.where(sv > 0, 2.0 * jnp.abs(ph.horner(n, t)) / (sv * sv), jnp.inf)


def sampled_max(uv, n, s, iterations=None, small=False):
    """max |kappa| over uniform samples and refined peaks (not certified)."""
    dtype = n[0].dtype
    samples, peaks, steps = SETTINGS[jnp.dtype(dtype).itemsize >= 8]
    h = 1.0 / samples
    ex = lambda p: tuple(x[..., None] for x in p)  # noqa: E731
    tk = np.linspace(0.0, 1.0, samples + 1).astype(dtype)
    fk = _abs_kappa(ex(n), ex(s), tk)
    best = jnp.max(fk, axis=-1)
    pad = jnp.full(fk.shape[:-1] + (1,), -jnp.inf, dtype)
    left = jnp.concatenate([pad, fk[..., :-1]], axis=-1)
    right = jnp.concatenate([fk[..., 1:], pad], axis=-1)
    score = jnp.where((fk >= left) & (fk >= right), fk, -jnp.inf)
    cands = []
    for _ in range(peaks):
        j = jnp.argmax(score, axis=-1)
        score = jnp.where(jnp.arange(samples + 1) == j[..., None], -jnp.inf, score)
        t_j = j.astype(dtype) * h
        cands.append((t_j, jnp.clip(t_j - h, 0.0, 1.0), jnp.clip(t_j + h, 0.0, 1.0)))
    for re, im in ph.preimage_roots(uv):
        cands.append((jnp.clip(re, 0.0, 1.0), jnp.clip(re - 4.0 * im, 0.0, 1.0), jnp.clip(re + 4.0 * im, 0.0, 1.0)))
    t0, lo, hi = (jnp.stack(x, axis=-1) for x in zip(*cands))
    (a0, a1, a2), (b0, b1, b2) = ex(uv[0]), ex(uv[1])

    def fn(t):
        u, v = (a2 * t + a1) * t + a0, (b2 * t + b1) * t + b0
        du, dv = 2.0 * a2 * t + a1, 2.0 * b2 * t + b1
        nn = u * dv - du * v
        dn, d2n = 2.0 * (u * b2 - a2 * v), 2.0 * (du * b2 - a2 * dv)
        ss, ds = u * u + v * v, 2.0 * (u * du + v * dv)
        d2s = 2.0 * (du * du + dv * dv) + 4.0 * (u * a2 + v * b2)
        sg = jnp.where(nn < 0, 1.0, -1.0)
        return sg * (dn * ss - 2.0 * nn * ds), sg * (d2n * ss - dn * ds - 2.0 * nn * d2s)

    t = ph.bracketed_newton(fn, t0, lo, hi, steps)
    return jnp.maximum(best, jnp.max(_abs_kappa(ex(n), ex(s), t), axis=-1))


def _full_objective(start, goal, eps, params, constraint=None, obstacles=None):
    ev = objective.branch_objective(start, goal, eps, params, constraint, False, obstacles)
    J, _, branch, metrics, _ = objective.best_branch(ev)
    cl = None if ev.clearance is None else objective._take(ev.clearance, branch)
    return J, objective.constraint_violation(ev, params), branch, metrics, cl


@contextlib.contextmanager
def sampled_planner():
    """Inside: the planner with the sampled maximum and the full (unscreened) fitness; the
    compiled programs are dropped on entry and exit."""
    saved = ph._chain_bound, objective.screened_objective
    ph._chain_bound, objective.screened_objective = sampled_max, _full_objective
    jax.clear_caches()
    try:
        yield
    finally:
        ph._chain_bound, objective.screened_objective = saved
        jax.clear_caches()
