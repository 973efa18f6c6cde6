"""Reference fitness measures of the re-planner on :class:`phjax.ph.PHQuintic` curves (test-only).

The re-planner's fitness (:func:`phjax.replanning._fast_segment`) computes these measures on separate
real/imaginary power-basis arrays; the tests check it against this decoder
(``replan._decode(..., exact=False, measures=REFERENCE_MEASURES)``).
"""

import jax.numpy as jnp

from phjax import obstacles as ob
from phjax import ph


def _poly_t(coeffs, t):
    """Ascending coefficient tuple (batch shape) at t (batch + (K,))."""
    return ph.horner(tuple(k[..., None] for k in coeffs), t)


def _fast_metrics(c: ph.PHQuintic, samples: int = 32, nodes: int = 8):
    """Length (exact), max |kappa| (samples + near-cusp samples + 2 Newton steps) and energy
    (Gauss-Legendre in the Cauchy variable of each w-root, ``nodes`` per piece), vectorised.

    No loops over samples: on a CPU the sequential loops of :func:`phjax.ph.metrics` cost more
    than the arithmetic at EDA population sizes.  Used for ranking only; the flown segments are
    re-checked with :func:`phjax.ph.metrics` (exact to ~1e-9).
    """
    dtype = c.dtype
    n, s = ph.curvature_polynomials(ph.power_coefficients(c))
    length = ph.arc_length(c)
    tu = jnp.linspace(0.0, 1.0, samples + 1, dtype=dtype)
    roots = ph.preimage_roots(ph.power_coefficients(c))
    local = []
    xs = jnp.linspace(-0.95, 0.95, 9, dtype=dtype)
    for re, im in roots:
        t, _ = _cauchy_t(re[..., None], im[..., None], xs)
        local.append(jnp.clip(t, 0.0, 1.0))
    tt = jnp.concatenate([jnp.broadcast_to(tu, c.valid.shape + tu.shape)] + local, axis=-1)
    sv = _poly_t(s, tt)
    f = jnp.where(sv > 0, 2.0 * jnp.abs(_poly_t(n, tt)) / (sv * sv), jnp.inf)
    j = jnp.argmax(f, axis=-1)
    t0 = jnp.take_along_axis(tt, j[..., None], -1)[..., 0]
    h = 1.0 / samples
    tr = _refine_max(ph.power_coefficients(c), t0, jnp.clip(t0 - h, 0.0, 1.0), jnp.clip(t0 + h, 0.0, 1.0), 2)
    str_ = _poly_t(s, tr[..., None])[..., 0]
    ktr = jnp.where(str_ > 0, 2.0 * jnp.abs(_poly_t(n, tr[..., None])[..., 0]) / (str_ * str_), jnp.inf)
    kmax = jnp.maximum(jnp.max(f, axis=-1), ktr)
    # energy: int 4 n^2/s^3 dt, two pieces split between the root real parts
    u, wu = ph._gauss_legendre(1, nodes)
    u, wu = jnp.asarray(u, dtype), jnp.asarray(4.0 * wu, dtype)
    energy = jnp.zeros(c.valid.shape, dtype)
    for lo, hi, re, im in ph._energy_pieces(roots):
        x0 = _cauchy_x((lo - re) / im)
        dx = _cauchy_x((hi - re) / im) - x0
        t, dtdx = _cauchy_t(re[..., None], im[..., None], x0[..., None] + dx[..., None] * u)
        nv, svq = _poly_t(n, t), _poly_t(s, t)
        g = jnp.where(svq > 0, nv * nv / (svq * svq * svq), jnp.inf)
        piece = jnp.sum(wu * g * dtdx, axis=-1) * dx
        energy = energy + jnp.where(dx != 0, piece, 0.0)
    bad = ~c.valid
    return (jnp.where(bad, jnp.inf, length), jnp.where(bad, jnp.inf, kmax), jnp.where(bad, jnp.inf, energy))


def _fast_distance(q, samples: int = 32, steps: int = 2):
    """min_t |q(t)| of Bezier quintics ``q (..., 6, 2)``: uniform samples + Newton on ``q.q'``."""
    dtype = q.dtype
    tk = jnp.linspace(0.0, 1.0, samples + 1, dtype=dtype)
    pts = jnp.einsum("kj,...jd->...kd", ph.bernstein(5, tk), q)
    dk = jnp.sum(pts * pts, axis=-1)
    j = jnp.argmin(jnp.where(jnp.isnan(dk), jnp.inf, dk), axis=-1)
    dmin = jnp.take_along_axis(dk, j[..., None], -1)[..., 0]
    a = jnp.einsum("km,...kd->...md", jnp.asarray(ob._M5, dtype), q)
    da = a[..., 1:, :] * jnp.arange(1, 6, dtype=dtype)[:, None]
    d2a = da[..., 1:, :] * jnp.arange(1, 5, dtype=dtype)[:, None]

    def pv(coef, t):
        acc = coef[..., -1, :]
        for k in range(coef.shape[-2] - 2, -1, -1):
            acc = acc * t[..., None] + coef[..., k, :]
        return acc

    t = tk[j]
    for _ in range(steps):
        qv, q1, q2 = pv(a, t), pv(da, t), pv(d2a, t)
        g = jnp.sum(qv * q1, axis=-1)
        dg = jnp.sum(q1 * q1 + qv * q2, axis=-1)
        t = jnp.clip(t - jnp.where(dg > 0, g / jnp.where(dg > 0, dg, 1.0), 0.0), 0.0, 1.0)
        qv = pv(a, t)
        dmin = jnp.minimum(dmin, jnp.sum(qv * qv, axis=-1))
    return jnp.sqrt(dmin)


def _fast_clearance(curves, obstacle, speed, time0, statics):
    """Approximate moving + static clearance (``>= R_s`` is the constraint), batch of ``curves``."""
    q = ob._offset_control_points(curves, obstacle.center, obstacle.velocity, speed, time0)
    cl = _fast_distance(q) - obstacle.radius
    if statics is not None:
        pts = ph.control_points(curves)[..., None, :, :] - statics[0][:, None, :]
        cs = _fast_distance(pts) - statics[1]
        cl = jnp.minimum(cl, jnp.min(cs, axis=-1))
    return jnp.where(curves.valid, cl, -jnp.inf)


#: The ``measures`` argument of ``replan._decode`` for the reference fitness decoder.
REFERENCE_MEASURES = (_fast_metrics, _fast_clearance)


def _refine_max(uv, t0, lo, hi, iterations):
    """Bracketed Newton for a local maximum of |kappa| on the stationarity quintic n' s - 2 n s'
    (the reference's own, independent of the certified search in :mod:`phjax.ph`)."""
    (a0, a1, a2), (b0, b1, b2) = uv

    def fn(t):
        u, v = (a2 * t + a1) * t + a0, (b2 * t + b1) * t + b0
        du, dv = 2.0 * a2 * t + a1, 2.0 * b2 * t + b1
        n, dn, d2n = u * dv - du * v, 2.0 * (u * b2 - a2 * v), 2.0 * (du * b2 - a2 * dv)
        s, ds = u * u + v * v, 2.0 * (u * du + v * dv)
        d2s = 2.0 * (du * du + dv * dv) + 4.0 * (u * a2 + v * b2)
        sg = jnp.where(n < 0, 1.0, -1.0)
        return sg * (dn * s - 2.0 * n * ds), sg * (d2n * s - dn * ds - 2.0 * n * d2s)

    return ph.bracketed_newton(fn, t0, lo, hi, iterations)


def _cauchy_x(a):
    """x in (-1, 1) with x / (1 - x^2) = a (the inverse of :func:`_cauchy_t`)."""
    return 2.0 * a / (1.0 + jnp.sqrt(1.0 + 4.0 * a * a))


def _cauchy_t(re, im, x):
    """t = Re z + |Im z| x / (1 - x^2) and dt/dx: the plain form of ``phjax.ph``'s energy map."""
    q = 1.0 / (1.0 - x * x)
    return re + im * x * q, im * (1.0 + x * x) * q * q
