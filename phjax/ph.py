r"""Planar Pythagorean-hodograph (PH) quintics: construction and exact geometry.

Identify the plane with the complex numbers.  A planar PH quintic has the hodograph

.. math::  r'(t) = w(t)^2,\qquad w(t) = w_0 (1-t)^2 + 2 w_1 (1-t) t + w_2 t^2,\quad t\in[0,1],

so with :math:`w = u + i v` the components are :math:`x' = u^2 - v^2`, :math:`y' = 2uv` and the
parametric speed :math:`\sigma(t) = |r'(t)| = u^2 + v^2` is a polynomial (Farouki & Neff 1995;
Farouki, *Pythagorean-Hodograph Curves*, Springer 2008, ch. 17 and 25).  Everything here follows
from that one identity; ``docs/errata.md`` lists where the paper's printed equations (3)-(16)
differ from it.

All functions are pure, ``jit``/``vmap``-safe and agnostic of leading batch axes.  A
:class:`PHQuintic` produced by :func:`hermite` or :func:`from_poses` carries a trailing axis of
length 4, the four interpolants of the first-order Hermite problem, in the fixed order of
:data:`BRANCHES`.

Invalid input inside ``jit`` (non-finite data, a zero end derivative, coincident end points) is
not an exception but a ``valid=False`` flag on the curve; geometric measures of an invalid curve
are ``+inf`` (length, energy, curvature, rotation index) and points on it are NaN, so an optimiser
that minimises any of them never picks it.  Outside ``jit`` the same inputs raise ``ValueError``.
"""

from __future__ import annotations

import math
from functools import cache, partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import custom_batching

from phjax import _validate as V

__all__ = [
    "BRANCHES",
    "PHQuintic",
    "CurveMetrics",
    "hermite",
    "from_poses",
    "control_points",
    "evaluate",
    "hodograph",
    "speed",
    "arc_length",
    "arc_length_at",
    "param_at_length",
    "curvature",
    "end_curvatures",
    "tangent_angle",
    "max_curvature",
    "bending_energy",
    "rotation_index",
    "metrics",
    "select",
    "take_branch",
    "subdivide",
    "bernstein",
    "cumulative_length_coefficients",
    "bracketed_newton",
    "horner",
    "polynomial_derivative",
    "preimage",
    "power_coefficients",
    "curvature_polynomials",
    "preimage_roots",
    "max_abs_curvature_poly",
    "bending_energy_poly",
    "hermite_branches",
    "csqrt_parts",
    "hermite_branch_parts",
    "end_curvature_parts",
    "preimage_power_coefficients",
    "displacement_polynomials",
]

#: Order of the four Hermite interpolants along the trailing branch axis: pairs
#: ``(sign of w2, sign of the square root in w1)`` with ``w0`` the principal square root of
#: ``d0`` and ``w2 = (sign) * sqrt(d1)`` (principal root), see :func:`hermite`.
BRANCHES: tuple[tuple[int, int], ...] = ((1, 1), (1, -1), (-1, 1), (-1, -1))

#: Default number of uniform samples used to bracket the curvature maximum (float64).
DEFAULT_CURVATURE_SAMPLES = 32
#: Default Gauss-Legendre rule for the bending energy: panels x nodes per piece (float64).
DEFAULT_ENERGY_PANELS = 2
DEFAULT_ENERGY_NODES = 20
# Work per curve by precision: (samples, peaks, Newton steps, panels, nodes).  float32 carries
# ~7 digits: its lighter rule sits at float32's own rounding level (f32 against f64 on the same
# coefficients: median 1.7e-6 for max |kappa| and 7e-6 for the energy with either rule).  Two
# Newton steps, not four: on 41 389 planner curves (random poses, d in [200, 1000], eps in the
# box, max |kappa| < 0.1) the float32 maximum's error against a dense float64 evaluation of the
# same coefficients is the same with 2, 3, 4 or 6 steps (max 1.08e-4, 99.9th percentile 6.4e-5:
# float32's evaluation of kappa, not the iteration, sets it); 1 step is worse (3.8e-3).  Fewer
# Gauss nodes would not be free: 10 raise the energy's median error 2.7e-6 -> 1.2e-5.
_SETTINGS = {
    8: (DEFAULT_CURVATURE_SAMPLES, 3, 8, DEFAULT_ENERGY_PANELS, DEFAULT_ENERGY_NODES),
    4: (12, 2, 2, 1, 12),
}
#: Batches larger than this many curves are evaluated chunk by chunk (``lax.map``) so that the
#: per-curve work stays in cache while each op is still big enough to use every core, and memory
#: stays bounded (``docs/performance.md``).
CHUNK = 32768
#: Callers that evaluate at most this many curves per call (a single plan's population, a
#: re-plan's exact checks) use :func:`_metrics_small`: unrolled loops, whose per-iteration fixed
#: cost on a CPU exceeds the arithmetic at such sizes.  Larger (and vmapped) batches keep
#: :func:`metrics`.
SMALL_BATCH = 4096


class PHQuintic(NamedTuple):
    r"""A (batch of) planar PH quintic(s) ``r(t) = p0 + \int_0^t w(\tau)^2 d\tau``.

    Attributes:
      p0: ``(..., 2)`` start point.
      w0, w1, w2: ``(..., 2)`` Bernstein coefficients ``(u_k, v_k)`` of the preimage ``w(t)``.
      valid: ``(...)`` bool; False marks a curve built from invalid data (see module docstring).
    """

    p0: jax.Array
    w0: jax.Array
    w1: jax.Array
    w2: jax.Array
    valid: jax.Array

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(self.valid.shape)

    @property
    def dtype(self):
        return self.p0.dtype


class CurveMetrics(NamedTuple):
    """Scalar measures of a curve, each with the curve's batch shape."""

    length: jax.Array
    max_curvature: jax.Array
    energy: jax.Array
    rotation_index: jax.Array
    valid: jax.Array


# ---------------------------------------------------------------------------------------------
# complex arithmetic on (..., 2) real pairs (kept real so float32/float64 follow the inputs)


def _cmul(a, b):
    return jnp.stack(
        [a[..., 0] * b[..., 0] - a[..., 1] * b[..., 1], a[..., 0] * b[..., 1] + a[..., 1] * b[..., 0]],
        axis=-1,
    )


def _csq(a):
    return _cmul(a, a)


def _csqrt(z):
    """Principal complex square root, Re >= 0, branch cut on the negative real axis."""
    x, y = z[..., 0], z[..., 1]
    r = jnp.hypot(x, y)
    re = jnp.sqrt(jnp.maximum((r + x) * 0.5, 0.0))
    im = jnp.sqrt(jnp.maximum((r - x) * 0.5, 0.0))
    im = jnp.where(y < 0, -im, im)
    return jnp.stack([re, im], axis=-1)


# ---------------------------------------------------------------------------------------------
# construction


def _float_dtype(*xs):
    """Common floating dtype of the inputs; integer/bool/list inputs count as the default float."""
    dts = []
    for x in xs:
        dt = getattr(x, "dtype", None)
        if dt is not None and jnp.issubdtype(dt, jnp.floating):
            dts.append(dt)
    return jnp.result_type(*dts) if dts else jnp.result_type(float)


def hermite(p0, p5, d0, d1) -> PHQuintic:
    r"""The four planar PH quintics interpolating first-order Hermite data.

    Solves :math:`r(0)=p_0`, :math:`r(1)=p_5`, :math:`r'(0)=d_0`, :math:`r'(1)=d_1` with
    :math:`r' = w^2` (Farouki & Neff 1995; Farouki 2008, sec. 25.3):

    .. math::
       w_0 = \sqrt{d_0},\quad w_2 = \pm\sqrt{d_1},\quad
       w_1 = -\tfrac34 (w_0 + w_2) \pm \tfrac14\sqrt{120 (p_5 - p_0) - 15 (d_0 + d_1) + 10 w_0 w_2}.

    Flipping the sign of the whole of ``w`` leaves ``r`` unchanged, so fixing ``w0`` leaves exactly
    four distinct interpolants, ordered as :data:`BRANCHES`.

    Args:
      p0, p5: ``(..., 2)`` end points.
      d0, d1: ``(..., 2)`` end derivatives ``r'(0)``, ``r'(1)`` (note: ``5 (p1 - p0) = d0``).

    Returns:
      :class:`PHQuintic` with batch shape ``broadcast(...) + (4,)``.

    Example:
      >>> c = hermite([0.8, 1.4], [4.2, 3.6], [8.0, -3.0], [8.0, -3.0])
      >>> c.batch_shape
      (4,)
    """
    dtype = _float_dtype(p0, p5, d0, d1)
    args = {}
    for name, x in (("p0", p0), ("p5", p5), ("d0", d0), ("d1", d1)):
        arr = V.as_float_array(name, x, dtype)
        V.check_trailing(name, arr, 2)
        V.check_finite(name, arr)
        args[name] = arr
    p0, p5, d0, d1 = args["p0"], args["p5"], args["d0"], args["d1"]
    if V.is_concrete(d0) and np.any(np.all(np.asarray(d0) == 0, axis=-1)):
        raise ValueError(f"d0 (start tangent r'(0)) must be non-zero, got {np.asarray(d0)}")
    if V.is_concrete(d1) and np.any(np.all(np.asarray(d1) == 0, axis=-1)):
        raise ValueError(f"d1 (end tangent r'(1)) must be non-zero, got {np.asarray(d1)}")
    if V.is_concrete(p0) and V.is_concrete(p5) and np.any(np.all(np.asarray(p0) == np.asarray(p5), axis=-1)):
        raise ValueError(f"p0 and p5 (end points) must differ, both are {np.asarray(p0)}")
    return _hermite(p0, p5, d0, d1)


@jax.jit
def _hermite(p0, p5, d0, d1) -> PHQuintic:
    return hermite_branches(p0, p5, d0, d1, shared=True)


def hermite_branches(p0, p5, d0, d1, shared: bool = False) -> PHQuintic:
    """Unchecked Hermite interpolants, the four branches (order :data:`BRANCHES`) on a new
    trailing axis.  With ``shared`` all inputs broadcast to ``(..., 2)`` and one ``d0`` serves the
    four branches (:func:`hermite`; the checks and the square root of ``d0`` run once).  Otherwise
    ``d0`` is ``(..., 4, 2)``: branch ``b`` starts with its own derivative ``d0[..., b, :]`` and
    equals branch ``b`` of ``_hermite(p0, p5, d0[..., b, :], d1)`` without computing the other
    three (used where each branch carries its own tangent length).  Invalid data give
    ``valid=False`` and are replaced by a harmless straight segment so the arithmetic stays finite."""
    s2 = jnp.asarray([b[0] for b in BRANCHES], d0.dtype)[:, None]
    s1 = jnp.asarray([b[1] for b in BRANCHES], d0.dtype)[:, None]
    if not shared:
        p0, p5, d1 = (x[..., None, :] for x in (p0, p5, d1))
    p0, p5, d0, d1 = jnp.broadcast_arrays(p0, p5, d0, d1)
    finite = jnp.all(jnp.isfinite(jnp.stack([p0, p5, d0, d1])), axis=(0, -1))
    valid = finite & jnp.any(d0 != 0, axis=-1) & jnp.any(d1 != 0, axis=-1) & jnp.any(p0 != p5, axis=-1)
    one = jnp.zeros_like(p0).at[..., 0].set(1.0)
    keep = valid[..., None]
    p0, p5 = jnp.where(keep, p0, 0.0), jnp.where(keep, p5, one)
    d0, d1 = jnp.where(keep, d0, one), jnp.where(keep, d1, one)
    w0 = _csqrt(d0)
    w2p = _csqrt(d1)
    if shared:  # to the branch axis
        p0, p5, d0, d1, w0, w2p = (x[..., None, :] for x in (p0, p5, d0, d1, w0, w2p))
        valid = valid[..., None]
    w2 = s2 * w2p
    q = _csqrt(120.0 * (p5 - p0) - 15.0 * (d0 + d1) + 10.0 * _cmul(w0, w2))
    w1 = -0.75 * (w0 + w2) + (0.25 * s1) * q
    out = jnp.broadcast_arrays(p0, w0, w1, w2)
    return PHQuintic(*out, jnp.broadcast_to(valid, out[0].shape[:-1]))


def from_poses(start, goal, eps0, eps1) -> PHQuintic:
    r"""The four PH quintics joining two poses with tangent lengths ``eps0``, ``eps1``.

    Poses are ``(x, y, theta)`` with the heading ``theta`` in radians.  ``eps`` is the length of
    the first (last) leg of the Bezier control polygon, ``|p1 - p0|`` and ``|p5 - p4|``, so the end
    derivatives are :math:`r'(0) = 5\varepsilon_0 (\cos\theta_s, \sin\theta_s)` and
    :math:`r'(1) = 5\varepsilon_1 (\cos\theta_f, \sin\theta_f)`.  This is the reading that
    reproduces the paper's Table 1 (the d/15 and d/10 columns to within 1%, all six headings);
    reading eps as ``|r'(0)|`` instead gives curvatures 13x (d/15) to 2x (2d/3) too large.  It is
    also the reading of the paper's eqs (14)-(15) once their misprinted factor 5 is restored
    (``docs/errata.md``).

    Args:
      start, goal: ``(..., 3)`` poses.
      eps0, eps1: ``(...)`` positive tangent lengths (broadcast against the poses).  The end
        derivative ``5 eps`` must be a normal number of the dtype (``5 eps >= finfo.tiny``,
        about ``1.2e-38`` in float32): a smaller positive eps underflows and is a ``ValueError``
        naming it (concrete input; traced, it gives ``valid=False``).

    Returns:
      :class:`PHQuintic` with batch shape ``broadcast(...) + (4,)``.
    """
    dtype = _float_dtype(start, goal, eps0, eps1)
    start = V.as_float_array("start", start, dtype)
    goal = V.as_float_array("goal", goal, dtype)
    V.check_trailing("start", start, 3)
    V.check_trailing("goal", goal, 3)
    V.check_finite("start", start)
    V.check_finite("goal", goal)
    eps0 = V.as_float_array("eps0", eps0, dtype)
    eps1 = V.as_float_array("eps1", eps1, dtype)
    V.check_positive("eps0", eps0)
    V.check_positive("eps1", eps1)
    for name, e in (("eps0", eps0), ("eps1", eps1)):
        _check_eps_normal(name, e)
    try:
        np.broadcast_shapes(start.shape[:-1], goal.shape[:-1], eps0.shape, eps1.shape)
    except ValueError:
        raise ValueError(f"start, goal, eps0 and eps1 batch shapes must broadcast, got start {start.shape[:-1]}, "
                         f"goal {goal.shape[:-1]}, eps0 {eps0.shape}, eps1 {eps1.shape}") from None
    if V.is_concrete(start) and V.is_concrete(goal):
        if np.any(np.all(np.asarray(start)[..., :2] == np.asarray(goal)[..., :2], axis=-1)):
            raise ValueError(
                f"start and goal positions must differ, both are {np.asarray(start)[..., :2]}"
            )
    return _from_poses(start, goal, eps0, eps1)


def _check_eps_normal(name, eps) -> None:
    """Raise when a concrete positive ``eps`` underflows: ``5 eps`` not a normal number of its dtype."""
    if not V.is_concrete(eps):
        return
    e = np.asarray(eps)
    tiny = np.finfo(e.dtype).tiny
    bad = (e * e.dtype.type(5)) < tiny
    if np.any(bad):
        raise ValueError(f"{name} = {float(e[bad].flat[0]):g} underflows {e.dtype}: 5 * {name} must be at least "
                         f"{float(tiny):g} (a normal {e.dtype}); use larger units or x64")  # fmt: skip


@jax.jit
def _from_poses(start, goal, eps0, eps1) -> PHQuintic:
    """Unchecked :func:`from_poses`; ``eps`` <= 0 or non-finite gives ``valid=False``."""
    ts, tf = start[..., 2], goal[..., 2]
    eps0, eps1 = 5.0 * eps0, 5.0 * eps1  # control-polygon leg -> |r'|
    d0 = eps0[..., None] * jnp.stack([jnp.cos(ts), jnp.sin(ts)], axis=-1)
    d1 = eps1[..., None] * jnp.stack([jnp.cos(tf), jnp.sin(tf)], axis=-1)
    c = _hermite(start[..., :2], goal[..., :2], d0, d1)
    ok = (eps0 > 0) & (eps1 > 0) & jnp.isfinite(eps0) & jnp.isfinite(eps1)
    ok = jnp.broadcast_to(ok, c.valid.shape[:-1])
    return c._replace(valid=c.valid & ok[..., None])


# ---------------------------------------------------------------------------------------------
# polynomial forms


def _expand(c: PHQuintic, ndim: int) -> PHQuintic:
    """Append ``ndim`` singleton axes after the batch axes (for outer evaluation in t)."""
    if ndim == 0:
        return c
    idx = (Ellipsis,) + (None,) * ndim
    vec = lambda a: a[idx + (slice(None),)]  # noqa: E731
    return PHQuintic(vec(c.p0), vec(c.w0), vec(c.w1), vec(c.w2), c.valid[idx])


def power_coefficients(c: PHQuintic):
    """Power-basis coefficients of u(t) = a0 + a1 t + a2 t^2 and v(t) = b0 + b1 t + b2 t^2."""
    u0, v0 = c.w0[..., 0], c.w0[..., 1]
    u1, v1 = c.w1[..., 0], c.w1[..., 1]
    u2, v2 = c.w2[..., 0], c.w2[..., 1]
    a = (u0, 2.0 * (u1 - u0), u0 - 2.0 * u1 + u2)
    b = (v0, 2.0 * (v1 - v0), v0 - 2.0 * v1 + v2)
    return a, b


def _curv_polys(c: PHQuintic):
    """Coefficients (ascending) of n(t) = u v' - u' v (deg 2) and sigma(t) = u^2 + v^2 (deg 4).

    Curvature is kappa = 2 n / sigma^2 (paper eq. 18, Farouki 2008 eq. 17.8).
    """
    return curvature_polynomials(power_coefficients(c))


def curvature_polynomials(uv):
    """:func:`_curv_polys` from the power-basis coefficients ``uv`` of u and v."""
    (a0, a1, a2), (b0, b1, b2) = uv
    n = (a0 * b1 - a1 * b0, 2.0 * (a0 * b2 - a2 * b0), a1 * b2 - a2 * b1)
    s = (
        a0 * a0 + b0 * b0,
        2.0 * (a0 * a1 + b0 * b1),
        a1 * a1 + b1 * b1 + 2.0 * (a0 * a2 + b0 * b2),
        2.0 * (a1 * a2 + b1 * b2),
        a2 * a2 + b2 * b2,
    )
    return n, s


def horner(coeffs, t):
    acc = coeffs[-1]
    for k in coeffs[-2::-1]:
        acc = acc * t + k
    return acc


def polynomial_derivative(coeffs):
    return tuple(k * coeffs[k] for k in range(1, len(coeffs)))


def _sigma_bernstein(c: PHQuintic):
    """Bernstein coefficients of sigma (degree 4), Farouki 2008 eq. (17.13)."""
    dot = lambda a, b: a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]  # noqa: E731
    s0 = dot(c.w0, c.w0)
    s1 = dot(c.w0, c.w1)
    s2 = (2.0 * dot(c.w1, c.w1) + dot(c.w0, c.w2)) / 3.0
    s3 = dot(c.w1, c.w2)
    s4 = dot(c.w2, c.w2)
    return s0, s1, s2, s3, s4


def bernstein(n: int, t):
    """Bernstein basis values B_k^n(t), k=0..n, stacked on a new last axis."""
    one_t = 1.0 - t
    return jnp.stack(
        [math.comb(n, k) * t**k * one_t ** (n - k) for k in range(n + 1)], axis=-1
    )


def _inf_if_invalid(c: PHQuintic, x):
    return jnp.where(c.valid, x, jnp.inf)


# ---------------------------------------------------------------------------------------------
# points and derivatives


@jax.jit
def control_points(c: PHQuintic) -> jax.Array:
    r"""Bezier control points ``(..., 6, 2)`` of the quintic (Farouki 2008 eq. 17.6).

    ``p1 = p0 + w0^2/5``, ``p2 = p1 + w0 w1/5``, ``p3 = p2 + (2 w1^2 + w0 w2)/15``,
    ``p4 = p3 + w1 w2/5``, ``p5 = p4 + w2^2/5`` (complex products).
    """
    p1 = c.p0 + _csq(c.w0) / 5.0
    p2 = p1 + _cmul(c.w0, c.w1) / 5.0
    p3 = p2 + (2.0 * _csq(c.w1) + _cmul(c.w0, c.w2)) / 15.0
    p4 = p3 + _cmul(c.w1, c.w2) / 5.0
    p5 = p4 + _csq(c.w2) / 5.0
    pts = jnp.stack([c.p0, p1, p2, p3, p4, p5], axis=-2)
    return jnp.where(c.valid[..., None, None], pts, jnp.nan)


def _as_t(c: PHQuintic, t):
    t = jnp.asarray(t, dtype=c.dtype)
    return t, _expand(c, t.ndim)


@jax.jit
def evaluate(c: PHQuintic, t) -> jax.Array:
    """Points ``r(t)``, shape ``batch + t.shape + (2,)`` (outer product over ``t``).

    For a separate ``t`` per curve, ``vmap`` over the batch.  NaN for invalid curves.
    """
    t, ce = _as_t(c, t)
    pts = control_points(ce)  # batch + (1,)*t.ndim + (6, 2)
    basis = bernstein(5, t)  # t.shape + (6,)
    return jnp.sum(pts * basis[..., :, None], axis=-2)


def preimage(c: PHQuintic, t):
    one_t = 1.0 - t
    b0, b1, b2 = one_t * one_t, 2.0 * one_t * t, t * t
    return c.w0 * b0[..., None] + c.w1 * b1[..., None] + c.w2 * b2[..., None]


@jax.jit
def hodograph(c: PHQuintic, t) -> jax.Array:
    """Derivatives ``r'(t) = w(t)^2``, shape ``batch + t.shape + (2,)``."""
    t, ce = _as_t(c, t)
    h = _csq(preimage(ce, t))
    return jnp.where(ce.valid[..., None], h, jnp.nan)


@jax.jit
def speed(c: PHQuintic, t) -> jax.Array:
    """Parametric speed ``sigma(t) = |r'(t)| = u(t)^2 + v(t)^2``, shape ``batch + t.shape``."""
    t, ce = _as_t(c, t)
    w = preimage(ce, t)
    return jnp.where(ce.valid, w[..., 0] ** 2 + w[..., 1] ** 2, jnp.nan)


@jax.jit
def tangent_angle(c: PHQuintic, t) -> jax.Array:
    """Heading ``atan2(y', x')`` of the tangent at ``t`` (radians, in (-pi, pi])."""
    h = hodograph(c, t)
    return jnp.arctan2(h[..., 1], h[..., 0])


@jax.jit
def curvature(c: PHQuintic, t) -> jax.Array:
    r"""Signed curvature ``kappa(t) = 2 (u v' - u' v) / (u^2 + v^2)^2`` (paper eq. 18).

    Positive for a counter-clockwise turn.  ``+inf`` where the speed vanishes (a cusp); NaN on
    invalid curves.  Shape ``batch + t.shape``.
    """
    t, ce = _as_t(c, t)
    n, s = _curv_polys(ce)
    num = 2.0 * horner(n, t)
    den = horner(s, t) ** 2
    k = jnp.where(den > 0, num / jnp.where(den > 0, den, 1.0), jnp.inf)
    return jnp.where(ce.valid, k, jnp.nan)


def end_curvatures(c: PHQuintic):
    r"""Signed curvatures at the two ends, in closed form from the preimage (no search).

    :math:`\kappa(0) = 4\,\mathrm{Im}(\bar w_0 w_1)/|w_0|^4` and
    :math:`\kappa(1) = -4\,\mathrm{Im}(\bar w_2 w_1)/|w_2|^4` (paper eq. 18;
    :func:`end_curvature_parts`, the one place this formula is written).  NaN where an end
    derivative vanishes; no masking of invalid curves (callers combine it with ``c.valid``).

    Returns:
      ``(kappa0, kappa1)``, each with the curve's batch shape.
    """
    (w0x, w0y), (w1x, w1y), (w2x, w2y) = ((w[..., 0], w[..., 1]) for w in (c.w0, c.w1, c.w2))
    ok = jnp.ones(w0x.shape, bool)
    return end_curvature_parts(w0x, w0y, w1x, w1y, ok), -end_curvature_parts(w2x, w2y, w1x, w1y, ok)


# ---------------------------------------------------------------------------------------------
# arc length


@jax.jit
def arc_length(c: PHQuintic) -> jax.Array:
    r"""Total arc length, exactly: :math:`S = (\sigma_0 + \dots + \sigma_4)/5` (Farouki 2008 eq. 17.15)."""
    s0, s1, s2, s3, s4 = _sigma_bernstein(c)
    return _inf_if_invalid(c, (s0 + s1 + s2 + s3 + s4) / 5.0)


def cumulative_length_coefficients(c: PHQuintic):
    """Bernstein coefficients (degree 5) of s(t) = int_0^t sigma."""
    sig = _sigma_bernstein(c)
    out = [jnp.zeros_like(sig[0])]
    acc = out[0]
    for sk in sig:
        acc = acc + sk / 5.0
        out.append(acc)
    return jnp.stack(out, axis=-1)


@jax.jit
def arc_length_at(c: PHQuintic, t) -> jax.Array:
    """Cumulative arc length ``s(t)``, a quintic polynomial; shape ``batch + t.shape``."""
    t, ce = _as_t(c, t)
    coef = cumulative_length_coefficients(ce)
    s = jnp.sum(coef * bernstein(5, t), axis=-1)
    return jnp.where(ce.valid, s, jnp.nan)


@partial(jax.jit, static_argnames=("iterations",))
def param_at_length(c: PHQuintic, s, iterations: int = 24) -> jax.Array:
    """Parameter ``t`` with ``s(t) = s``: the inverse of :func:`arc_length_at`.

    ``s(t)`` is a strictly increasing quintic, so a bracketed Newton iteration (bisection where a
    Newton step leaves the bracket) converges to machine precision; ``s`` outside ``[0, S]`` is
    clamped to the end points.  This is what a constant-speed time parametrisation needs.

    Args:
      c: curves.
      s: arc lengths; result shape ``batch + s.shape``.
      iterations: fixed number of safeguarded Newton steps (static).
    """
    s, ce = _as_t(c, s)
    coef = cumulative_length_coefficients(ce)
    (sig0, sig1, sig2, sig3, sig4) = _sigma_bernstein(ce)
    sig_b = jnp.stack([sig0, sig1, sig2, sig3, sig4], axis=-1)
    total = coef[..., -1]
    target = jnp.clip(s, 0.0, total)
    lo = jnp.zeros_like(target)
    hi = jnp.ones_like(target)
    t0 = jnp.where(total > 0, target / jnp.where(total > 0, total, 1.0), 0.0)

    def fn(t):
        return jnp.sum(coef * bernstein(5, t), axis=-1) - target, jnp.sum(sig_b * bernstein(4, t), axis=-1)

    t = bracketed_newton(fn, t0, lo, hi, iterations)
    t = jnp.where(target >= total, 1.0, jnp.where(target <= 0, 0.0, t))
    return jnp.where(ce.valid, t, jnp.nan)


# ---------------------------------------------------------------------------------------------
# curvature extremum, energy and rotation index


def _w_roots_real_parts(uv):
    """Real and imaginary parts of the two roots of the quadratic w(t) = u(t) + i v(t), from the
    power-basis coefficients ``uv`` (:func:`power_coefficients`).

    sigma = |w|^2 is smallest near the real parts of these roots, and |kappa| peaks there with a
    width of about |Im z|: a near-cusp peak far narrower than any uniform sampling.  Computed on
    separate real and imaginary arrays (no ``(..., 2)`` pairs: on a CPU the pair layout made this
    step 3-8x slower inside the fused metrics pass).
    """
    (cr, br, ar), (ci, bi, ai) = uv  # w = a t^2 + b t + c
    dr = br * br - bi * bi - 4.0 * (ar * cr - ai * ci)
    di = 2.0 * br * bi - 4.0 * (ar * ci + ai * cr)
    # principal square root of the discriminant
    r = jnp.hypot(dr, di)
    sr = jnp.sqrt(jnp.maximum((r + dr) * 0.5, 0.0))
    si = jnp.sqrt(jnp.maximum((r - dr) * 0.5, 0.0))
    si = jnp.where(di < 0, -si, si)
    # choose the sign that avoids cancellation in -(b +- sqrt(disc))/2
    flip = (br * sr + bi * si) < 0
    qr = -0.5 * (br + jnp.where(flip, -sr, sr))
    qi = -0.5 * (bi + jnp.where(flip, -si, si))

    def cdiv(xr, xi, yr, yi):
        den = yr * yr + yi * yi
        ok = den > 0
        den = jnp.where(ok, den, 1.0)
        re = (xr * yr + xi * yi) / den
        im = (xi * yr - xr * yi) / den
        return jnp.where(ok, re, jnp.inf), jnp.where(ok, im, jnp.inf)

    return cdiv(qr, qi, ar, ai), cdiv(cr, ci, qr, qi)


def _cauchy_x(a):
    """x in (-1, 1) with x / (1 - x^2) = a (the inverse of the map used by :func:`_cauchy_t`)."""
    return 2.0 * a / (1.0 + jnp.sqrt(1.0 + 4.0 * a * a))


def _cauchy_t(re, im, x):
    """t = Re z + |Im z| x / (1 - x^2): a rational map of (-1, 1) onto the line that flattens the
    peak 1/((t - Re z)^2 + Im z^2) of a nearby pole; returns (t, dt/dx)."""
    q = 1.0 / (1.0 - x * x)
    return re + im * x * q, im * (1.0 + x * x) * q * q


def preimage_roots(uv, floor: float = 0.0):
    """The two roots of w as ``(Re z, |Im z|)`` pairs from the power-basis ``uv``; an undefined
    root (linear or constant w, or a root on the real axis) becomes ``(0.5, 1.0)``, and ``|Im z|``
    is floored at ``floor`` (< 1)."""
    out = []
    for re, im in _w_roots_real_parts(uv):
        ok = jnp.isfinite(re) & jnp.isfinite(im) & (im != 0)
        out.append((jnp.where(ok, re, 0.5), jnp.where(ok, jnp.maximum(jnp.abs(im), floor), 1.0)))
    return out


def _energy_pieces(roots):
    """[0, 1] cut between the real parts of the two roots: ``(lo, hi, Re z, |Im z|)`` per piece,
    each piece with the root nearer to it (see :func:`bending_energy`)."""
    (ra, ia), (rb, ib) = roots
    swap = rb < ra
    ra, rb, ia, ib = (jnp.where(swap, rb, ra), jnp.where(swap, ra, rb), jnp.where(swap, ib, ia),
                      jnp.where(swap, ia, ib))
    mid = jnp.clip(0.5 * (ra + rb), 0.0, 1.0)
    return ((0.0, mid, ra, ia), (mid, 1.0, rb, ib))


def bracketed_newton(fn, t0, lo, hi, iterations: int, unroll: int = 1):
    """Root of an increasing ``f`` in ``[lo, hi]``: ``fn(t) -> (f, f')``.  Each step narrows the
    bracket by the sign of ``f`` and takes the Newton step when it lands inside the bracket with
    ``f' > 0``, else bisects; ``iterations`` steps (static).  Shared by :func:`param_at_length`,
    :func:`_refine_max` and :func:`phjax.obstacles.closest_approach`."""

    def body(_, state):
        t, lo, hi = state
        f, df = fn(t)
        lo = jnp.where(f < 0, t, lo)
        hi = jnp.where(f >= 0, t, hi)
        tn = t - f / jnp.where(df > 0, df, 1.0)
        ok = (df > 0) & (tn >= lo) & (tn <= hi)
        return jnp.where(ok, tn, 0.5 * (lo + hi)), lo, hi

    t, _, _ = jax.lax.fori_loop(0, iterations, body, (t0, lo, hi), unroll=unroll)
    return t


def _refine_max(uv, t0, lo, hi, iterations, unroll: int = 1):
    """Bracketed Newton for a local maximum of ``|kappa| = 2|n|/s^2`` in [lo, hi], started at t0.

    Newton runs on the stationarity quintic ``P = n' s - 2 n s'`` (``sign(n) P`` has the sign of
    ``d|kappa|/dt``), with ``P`` and ``P'`` formed at ``t`` from the six power-basis coefficients
    ``uv = ((a0, a1, a2), (b0, b1, b2))`` of ``u`` and ``v``: no derived coefficient arrays, so each
    step streams 6 arrays instead of 15 and does one division (faster than the log-derivative form
    ``n'/n - 2 s'/s`` with its five divisions, same accuracy in the tests).
    A step that leaves the bracket or meets a non-concave point bisects instead.
    """
    (a0, a1, a2), (b0, b1, b2) = uv

    def fn(t):
        u = (a2 * t + a1) * t + a0
        v = (b2 * t + b1) * t + b0
        du = 2.0 * a2 * t + a1
        dv = 2.0 * b2 * t + b1
        n = u * dv - du * v
        dn = 2.0 * (u * b2 - a2 * v)  # n' = u v'' - u'' v
        d2n = 2.0 * (du * b2 - a2 * dv)  # n'' = u' v'' - u'' v'
        s = u * u + v * v
        ds = 2.0 * (u * du + v * dv)
        d2s = 2.0 * (du * du + dv * dv) + 4.0 * (u * a2 + v * b2)
        sg = jnp.where(n < 0, 1.0, -1.0)  # -sign(n): -sign(n) P increases through a maximum
        return sg * (dn * s - 2.0 * n * ds), sg * (d2n * s - dn * ds - 2.0 * n * d2s)

    return bracketed_newton(fn, t0, lo, hi, iterations, unroll)


def _abs_kappa(n, s, t):
    sv = horner(s, t)
    return jnp.where(sv > 0, 2.0 * jnp.abs(horner(n, t)) / (sv * sv), jnp.inf)


def _settings(dtype, samples=None, panels=None, nodes=None):
    base = _SETTINGS[8 if jnp.dtype(dtype).itemsize >= 8 else 4]
    samples = base[0] if samples is None else int(samples)
    panels = base[3] if panels is None else int(panels)
    nodes = base[4] if nodes is None else int(nodes)
    if samples < 2 or panels < 1 or nodes < 1:
        raise ValueError(f"samples must be >= 2 and panels, nodes >= 1, got {samples}, {panels}, {nodes}")
    return samples, base[1], base[2], panels, nodes


def _chunked(fn, c: PHQuintic, chunk: int = CHUNK):
    """``fn(uv, valid)`` for a large batch of curves, ``chunk`` curves at a time (``lax.map``).

    ``fn`` sees the power-basis coefficients ``uv`` of u and v (:func:`power_coefficients`) as separate
    flat arrays (structure of arrays): the batch is the minor, vectorised axis of every array, with
    no ``(..., 2)`` pairs to de-interleave inside the loops (``docs/performance.md``).  Outputs get
    the curves' batch shape.

    Under ``vmap`` the mapped axes are folded into the same flat batch (see :func:`_flat_map`),
    so a vmapped caller (e.g. a planner vmapped over problems) gets the chunked layout too.
    """
    shape = c.batch_shape
    size = math.prod(shape)
    tree = (jax.tree.map(lambda a: a.reshape(size), power_coefficients(c)), c.valid.reshape(size))
    out = _flat_map(fn, chunk)(tree)
    return jax.tree.map(lambda o: o.reshape(shape), out)


def _flat_map(fn, chunk: int):
    """``tree -> fn(*tree)`` on flat ``(size,)`` leaves, chunk by chunk when ``size > 2 chunk``,
    with a batching rule that folds a ``vmap`` axis into ``size`` instead of adding a leading one.

    Plain ``vmap`` would evaluate ``fn`` on ``(B, size)`` arrays whose minor axis is the caller's
    few curves (e.g. 40 = a population x 4 branches) and never chunk; folding gives one flat
    ``(B * size,)`` batch, bit-identical to the unvmapped call (``docs/performance.md``).
    """

    @custom_batching.custom_vmap
    def run(tree):
        size = jax.tree.leaves(tree)[0].shape[0]
        if size <= 2 * chunk:
            return fn(*tree)
        pad = (-size) % chunk
        if pad:
            tree = jax.tree.map(lambda a: jnp.concatenate([a, jnp.repeat(a[:1], pad)]), tree)
        blocks = jax.tree.map(lambda a: a.reshape(-1, chunk), tree)
        out = jax.lax.map(lambda b: fn(*b), blocks)
        return jax.tree.map(lambda o: o.reshape(-1)[:size], out)

    @run.def_vmap
    def _fold(axis_size, in_batched, tree):
        tree = jax.tree.map(
            lambda a, b: a if b else jnp.broadcast_to(a, (axis_size,) + a.shape), tree, in_batched[0]
        )
        out = run(jax.tree.map(lambda a: a.reshape(-1), tree))
        out = jax.tree.map(lambda o: o.reshape(axis_size, -1), out)
        return out, jax.tree.map(lambda _: True, out)

    return run


@cache
def _sample_grid(samples: int, dtype) -> np.ndarray:
    """``jnp.linspace(0, 1, samples + 1)`` in ``dtype``, computed once on the host (bit for bit
    the same values), so that compiled code sees a constant."""
    with jax.ensure_compile_time_eval():
        return np.asarray(jnp.linspace(0.0, 1.0, samples + 1, dtype=dtype))


def max_abs_curvature_poly(uv, n, s, roots, samples: int, peaks: int = 3, iterations: int = 8, small: bool = False):
    """max_t |2 n / s^2| on [0, 1]; ``uv`` the power basis of u, v (:func:`power_coefficients`), n, s
    ascending coefficient tuples and ``roots`` the w-roots (:func:`preimage_roots`), all with a
    common batch shape.

    Candidate peaks, each bracketed and then refined together by a bracketed Newton iteration
    on the stationarity condition n' s - 2 n s' = 0 (a quintic, so at most five interior
    extrema; see :func:`_refine_max`):
      * the ``peaks`` largest local maxima among ``samples + 1`` uniform samples (end points
        included), since the largest sample need not lie next to the largest peak;
      * for each root z of w(t): Re z, bracketed by Re z +- 4 |Im z|.  sigma = |w|^2 nearly
        vanishes there and |kappa| has a near-cusp peak of width ~|Im z| that uniform samples
        miss.
    Samples and candidates sit on a trailing axis (faster on a CPU than a leading axis).
    ``small`` unrolls the Newton loop (for a few curves, where the loop's fixed cost per iteration
    exceeds its arithmetic).
    """
    dtype = n[0].dtype
    h = 1.0 / samples
    ex = lambda p: tuple(x[..., None] for x in p)  # noqa: E731
    tk = _sample_grid(samples, np.dtype(dtype))
    fk = _abs_kappa(ex(n), ex(s), tk)  # (*batch, samples + 1)
    best = jnp.max(fk, axis=-1)
    if jnp.dtype(dtype).itemsize < 8:
        # float32 (13 samples): each sample's neighbours evaluated in place (the same t values,
        # so the same numbers as shifting fk, elementwise: one fused pass instead of two shifted
        # copies; a warm single plan 0.97x).  At float64's 33 samples the two extra evaluations
        # cost more than the copies (an avoided float64 re-plan 1.06x), so it keeps the shifts.
        first, last = np.arange(samples + 1) == 0, np.arange(samples + 1) == samples
        left = jnp.where(first, -jnp.inf, _abs_kappa(ex(n), ex(s), np.roll(tk, 1)))
        right = jnp.where(last, -jnp.inf, _abs_kappa(ex(n), ex(s), np.roll(tk, -1)))
    else:
        pad = jnp.full(fk.shape[:-1] + (1,), -jnp.inf, dtype)
        left = jnp.concatenate([pad, fk[..., :-1]], axis=-1)
        right = jnp.concatenate([fk[..., 1:], pad], axis=-1)
    score = jnp.where((fk >= left) & (fk >= right), fk, -jnp.inf)
    cands = []
    for _ in range(peaks):  # the `peaks` largest local maxima (cheaper than top_k's sort on CPU)
        j = jnp.argmax(score, axis=-1)
        score = jnp.where(jnp.arange(samples + 1) == j[..., None], -jnp.inf, score)
        t_j = j.astype(dtype) * h
        cands.append((t_j, jnp.clip(t_j - h, 0.0, 1.0), jnp.clip(t_j + h, 0.0, 1.0)))
    for re, im in roots:
        # seed Newton at Re z itself, bracketed by +-4 |Im z| (the peak's width is ~|Im z|)
        cands.append((jnp.clip(re, 0.0, 1.0), jnp.clip(re - 4.0 * im, 0.0, 1.0), jnp.clip(re + 4.0 * im, 0.0, 1.0)))
    # all candidates refined together along a trailing axis: one loop of `iterations` steps
    t0, lo, hi = (jnp.stack(x, axis=-1) for x in zip(*cands))
    t = _refine_max(tuple(tuple(x[..., None] for x in p) for p in uv), t0, lo, hi, iterations,
                    iterations if small else 1)
    return jnp.maximum(best, jnp.max(_abs_kappa(ex(n), ex(s), t), axis=-1))


@partial(jax.jit, static_argnames=("samples",))
def max_curvature(c: PHQuintic, samples: int | None = None) -> jax.Array:
    r"""Maximum of ``|kappa(t)|`` over ``t in [0, 1]``.

    ``kappa = 2 n / sigma^2`` is rational; its interior extrema are roots of the quintic
    ``n' sigma - 2 n sigma'``.  ``samples + 1`` uniform samples bracket the largest value and a
    bracketed Newton iteration refines it to rounding level (tested at 1e-9 relative in float64
    against dense sampling with root polishing).  ``+inf`` at a cusp and for invalid curves.

    Args:
      samples: number of uniform intervals used to bracket the maximum (static); default 32 in
        float64 and 12 in float32 (with fewer Newton steps, see ``_SETTINGS``).
    """
    samples, peaks, iters, _, _ = _settings(c.dtype, samples)

    def one(uv, valid):
        n, s = curvature_polynomials(uv)
        kmax = max_abs_curvature_poly(uv, n, s, preimage_roots(uv), samples, peaks, iters)
        return jnp.where(valid, kmax, jnp.inf)

    return _chunked(one, c)


@cache
def _gauss_legendre(panels: int, nodes: int):
    x, w = np.polynomial.legendre.leggauss(nodes)
    edges = np.linspace(0.0, 1.0, panels + 1)
    t = ((x[None, :] + 1.0) * 0.5 * np.diff(edges)[:, None] + edges[:-1, None]).ravel()
    wt = (w[None, :] * 0.5 * np.diff(edges)[:, None]).ravel()
    return t, wt


def bending_energy_poly(n, s, roots, panels: int, nodes: int, small: bool = False):
    """int_0^1 4 n^2 / s^3 dt by Gauss-Legendre in the rational Cauchy variable of each w-root.

    The node loop is a ``fori_loop`` over batch-shaped accumulators: XLA then fuses each node into
    one pass instead of materialising ``batch x nodes`` intermediates.  With
    ``small`` (a few curves) the nodes sit on a trailing axis instead and are summed at once: no
    loop, whose fixed cost per node would exceed the arithmetic.
    """
    dtype = n[0].dtype
    u, wu = _gauss_legendre(panels, nodes)
    u = jnp.asarray(u, dtype)
    wu = jnp.asarray(4.0 * wu, dtype)
    # |Im z| is floored at sqrt(eps): below it the map's x would round to +-1 (and 1 - x^2 to 0);
    # such a branch is an (almost) exact cusp with energy ~ |Im z|^-5, far above any useful value.
    floor = float(np.sqrt(np.finfo(dtype).eps))
    roots = [(re, jnp.maximum(im, floor)) for re, im in roots]
    total = jnp.zeros(n[0].shape, dtype)
    for lo, hi, re, im in _energy_pieces(roots):
        x0 = _cauchy_x((lo - re) / im)
        dx = _cauchy_x((hi - re) / im) - x0
        if small:
            t, dtdx = _cauchy_t(re[..., None], im[..., None], x0[..., None] + dx[..., None] * u)
            nv = horner(tuple(k[..., None] for k in n), t)
            sv = horner(tuple(k[..., None] for k in s), t)
            f = jnp.where(sv > 0, nv * nv / (sv * sv * sv), jnp.inf)
            total = total + jnp.where(dx != 0, jnp.sum(wu * f * dtdx, axis=-1) * dx, 0.0)
            continue

        def body(k, acc, re=re, im=im, x0=x0, dx=dx):
            t, dtdx = _cauchy_t(re, im, x0 + dx * u[k])
            nv = horner(n, t)
            sv = horner(s, t)
            f = jnp.where(sv > 0, nv * nv / (sv * sv * sv), jnp.inf)
            # an empty piece (dx = 0) contributes nothing, even where the integrand is infinite
            return acc + jnp.where(dx != 0, wu[k] * f * (dtdx * dx), 0.0)

        total = jax.lax.fori_loop(0, u.shape[0], body, total)
    # inf * 0 at an exact cusp is the only way to a NaN here; the energy of a cusp is +inf
    return jnp.where(jnp.isnan(total), jnp.inf, total)


@partial(jax.jit, static_argnames=("panels", "nodes"))
def bending_energy(c: PHQuintic, panels: int | None = None, nodes: int | None = None) -> jax.Array:
    r"""Bending energy :math:`E = \int \kappa^2 ds = \int_0^1 \kappa^2 \sigma dt = \int_0^1 4 n^2/\sigma^3 dt`.

    Paper eq. (17).  Farouki's partial-fraction closed form (CAGD 13(3), 1996) is unstable for
    nearly straight data, so the rational integrand is integrated numerically.  Its poles are
    the roots z of w(t) and their conjugates, and near a root close to [0, 1] the integrand is a
    sharp peak of width |Im z|.  [0, 1] is therefore cut between the real parts of the two roots
    and each piece is integrated by Gauss-Legendre (``panels`` x ``nodes``, static) in the
    variable x of t = Re z + |Im z| x/(1 - x^2), a rational map that flattens the peak of its
    root (like the Cauchy substitution t = Re z + |Im z| tan(phi), without transcendentals).  The
    default 2 x 20 rule per piece (80 nodes; float32: 1 x 12) matches adaptive quadrature to
    1e-8 relative on selected branches and 1e-5 on arbitrary branches in float64 (see the tests).
    """
    _, _, _, panels, nodes = _settings(c.dtype, None, panels, nodes)

    def one(uv, valid):
        n, s = curvature_polynomials(uv)
        return jnp.where(valid, bending_energy_poly(n, s, preimage_roots(uv), panels, nodes), jnp.inf)

    return _chunked(one, c)


def _quadratic_roots01(n):
    """The (up to two) roots of n0 + n1 t + n2 t^2 in (0, 1), sorted; absent roots -> 0 or 1."""
    n0, n1, n2 = n
    disc = n1 * n1 - 4.0 * n0 * n2
    has = disc >= 0
    sq = jnp.sqrt(jnp.maximum(disc, 0.0))
    q = -0.5 * (n1 + jnp.where(n1 >= 0, sq, -sq))
    safe = lambda d: jnp.where(d != 0, d, 1.0)  # noqa: E731
    r1 = jnp.where((n2 != 0) & has, q / safe(n2), -1.0)
    r2 = jnp.where((q != 0) & has, n0 / safe(q), -1.0)
    # a linear n (n2 == 0) has the single root -n0/n1
    r1 = jnp.where(n2 == 0, jnp.where(n1 != 0, -n0 / safe(n1), -1.0), r1)
    r2 = jnp.where(n2 == 0, -1.0, r2)
    r1 = jnp.clip(jnp.where(jnp.isfinite(r1), r1, -1.0), 0.0, 1.0)
    r2 = jnp.clip(jnp.where(jnp.isfinite(r2), r2, -1.0), 0.0, 1.0)
    return jnp.minimum(r1, r2), jnp.maximum(r1, r2)


def _rotation(uv, n):
    """Absolute rotation index from the exact tangent turning between inflections."""
    (a0, a1, a2), (b0, b1, b2) = uv
    ta, tb = _quadratic_roots01(n)
    knots = [jnp.zeros_like(ta), ta, tb, jnp.ones_like(ta)]
    total = jnp.zeros_like(ta)
    for a, b in zip(knots[:-1], knots[1:]):
        ua, va = (a2 * a + a1) * a + a0, (b2 * a + b1) * a + b0  # w(a)
        ub, vb = (a2 * b + a1) * b + a0, (b2 * b + b1) * b + b0  # w(b)
        cross = ua * vb - va * ub
        dot = ua * ub + va * vb
        delta = jnp.arctan2(cross, dot)  # increment of arg w, modulo 2 pi
        sgn = jnp.sign(horner(n, 0.5 * (a + b)))
        # arg w is monotone between inflections, with the sign of n: undo the modulo.
        # (a |delta| at rounding level is a straight piece whose n is noise: keep it as it is)
        wrong = (delta * sgn < 0) & (jnp.abs(delta) > 1e-6)
        delta = jnp.where(wrong, delta + 2.0 * jnp.pi * sgn, delta)
        total = total + jnp.where(b > a, jnp.abs(delta), 0.0)
    # tangent angle theta = 2 arg w, so (1/2pi) int |kappa| ds = (1/2pi) sum 2|delta|
    return total / jnp.pi


@jax.jit
def rotation_index(c: PHQuintic) -> jax.Array:
    r"""Absolute rotation index :math:`R_{abs} = \frac{1}{2\pi}\int |\kappa| ds`, in closed form.

    The tangent angle is ``theta = 2 arg w(t)`` and ``d(arg w)/dt = n/sigma``, so between the
    (at most two) real roots of the quadratic ``n`` in ``(0, 1)`` the angle is monotone and its
    exact change follows from ``w`` at the knots.  Farouki & Neff pick the interpolant that
    minimises this quantity.
    """
    uv = power_coefficients(c)
    n, _ = curvature_polynomials(uv)
    return _inf_if_invalid(c, _rotation(uv, n))


@partial(jax.jit, static_argnames=("samples", "panels", "nodes", "small", "unroll"))
def metrics(
    c: PHQuintic,
    samples: int | None = None,
    panels: int | None = None,
    nodes: int | None = None,
    small: bool = False,
    unroll: bool = True,
) -> CurveMetrics:
    """Length, max |curvature|, bending energy and rotation index in one fused pass.

    Settings as for :func:`max_curvature` and :func:`bending_energy` (defaults by dtype).
    ``small`` evaluates the same measures (default settings) with the Newton loop unrolled and
    the Gauss nodes summed at once: faster for a few curves per call (at most
    :data:`SMALL_BATCH`), where each loop iteration's fixed cost dominates; ``unroll=False`` keeps
    that Newton loop rolled (the same steps, compiled once: for callers whose compile time matters).
    """
    if small:
        return _metrics_small(c, unroll)
    samples, peaks, iters, panels, nodes = _settings(c.dtype, samples, panels, nodes)

    def one(uv, valid):
        n, s = curvature_polynomials(uv)
        roots = preimage_roots(uv)
        kmax = max_abs_curvature_poly(uv, n, s, roots, samples, peaks, iters)
        energy = bending_energy_poly(n, s, roots, panels, nodes)
        rot = _rotation(uv, n)
        return tuple(jnp.where(valid, x, jnp.inf) for x in (kmax, energy, rot))

    kmax, energy, rot = _chunked(one, c)
    return CurveMetrics(arc_length(c), kmax, energy, rot, c.valid)


@partial(jax.jit, static_argnames=("unroll",))
def _metrics_small(c: PHQuintic, unroll: bool = True):
    """``metrics(c, small=True)``: see :func:`metrics` and ``small`` in :func:`bending_energy_poly`.  ``unroll``
    unrolls the Newton loop of the curvature maximum (False: the same steps in a loop, compiled once)."""
    samples, peaks, iters, panels, nodes = _settings(c.dtype)
    uv = power_coefficients(c)
    n, s = curvature_polynomials(uv)
    roots = preimage_roots(uv)
    kmax = max_abs_curvature_poly(uv, n, s, roots, samples, peaks, iters, small=unroll)
    energy = bending_energy_poly(n, s, roots, panels, nodes, small=True)
    rot = _rotation(uv, n)
    kmax, energy, rot = (_inf_if_invalid(c, x) for x in (kmax, energy, rot))
    return CurveMetrics(arc_length(c), kmax, energy, rot, c.valid)


_SELECTORS = {
    "energy": bending_energy,
    "rotation": rotation_index,
    "length": arc_length,
}


def select(c: PHQuintic, by: str = "energy") -> PHQuintic:
    """Pick one of the four branches (trailing axis) per problem.

    Args:
      c: curves with a trailing branch axis of length 4 (from :func:`hermite`/:func:`from_poses`).
      by: ``"energy"`` (the paper's choice: minimum bending energy), ``"rotation"`` (Farouki &
        Neff: minimum absolute rotation index) or ``"length"`` (shortest).  Ties go to the lower
        branch index.

    Returns:
      :class:`PHQuintic` with the branch axis removed.
    """
    if by not in _SELECTORS:
        raise ValueError(f"by must be one of {sorted(_SELECTORS)}, got {by!r}")
    if len(c.batch_shape) < 1 or c.batch_shape[-1] != 4:
        raise ValueError(f"c must have a trailing branch axis of 4, got batch shape {c.batch_shape}")
    score = _SELECTORS[by](c)
    idx = jnp.argmin(score, axis=-1)
    return take_branch(c, idx)


def take_branch(c: PHQuintic, idx) -> PHQuintic:
    """Gather branch ``idx`` (shape = batch shape without the branch axis) from ``c``."""
    idx = jnp.asarray(idx)

    def take(a, trailing):
        ii = idx.reshape(idx.shape + (1,) + (1,) * trailing)
        return jnp.take_along_axis(a, ii, axis=idx.ndim).squeeze(idx.ndim)

    return PHQuintic(take(c.p0, 1), take(c.w0, 1), take(c.w1, 1), take(c.w2, 1), take(c.valid, 0))



# ---------------------------------------------------------------------------------------------
# pieces of a curve; structure-of-arrays kernels of the re-planner's fitness


def subdivide(c: PHQuintic, t0, side: str = "right") -> PHQuintic:
    r"""The part of ``c`` on ``[t0, 1]`` (``side="right"``) or ``[0, t0]`` (``"left"``), as a PH quintic.

    With ``t = t0 + (1 - t0) tau`` the preimage ``sqrt(1 - t0) w(t)`` is again quadratic, with
    de Casteljau control points ``w(t0), (1-t0) w1 + t0 w2, w2`` (times ``sqrt(1-t0)``); the left
    part uses ``w0, (1-t0) w0 + t0 w1, w(t0)`` times ``sqrt(t0)``.  Exact: same points, same
    geometry.  ``t0`` has the curve's batch shape.

    Example: ``evaluate(subdivide(c, 0.3), 0.5) == evaluate(c, 0.65)`` (to rounding).
    """
    t0 = jnp.asarray(t0, c.dtype)
    wt = preimage(c, t0)
    tt = t0[..., None]
    if side == "right":
        s = jnp.sqrt(1.0 - tt)
        p0 = jnp.sum(control_points(c) * bernstein(5, t0)[..., :, None], axis=-2)
        return PHQuintic(p0, s * wt, s * ((1.0 - tt) * c.w1 + tt * c.w2), s * c.w2, c.valid)
    s = jnp.sqrt(tt)
    return PHQuintic(c.p0, s * c.w0, s * ((1.0 - tt) * c.w0 + tt * c.w1), s * wt, c.valid)


@jax.custom_jvp
def csqrt_parts(x, y):
    """Principal square root of ``x + i y`` as ``(re, im)`` on separate arrays (as :func:`_csqrt`).

    Both parts come from one stacked ``sqrt``: XLA runs an expensive op with several consumers as
    a kernel of its own, and stacked the two roots share one.  Its derivative is the analytic
    ``d sqrt(z) = dz / (2 sqrt(z))`` (a custom JVP: differentiating through ``hypot`` gives the
    same values with a far larger program, e.g. in the planner's end-curvature projection).
    """
    r = jnp.hypot(x, y)
    sg = jnp.asarray([1.0, -1.0], x.dtype).reshape((2,) + (1,) * x.ndim)
    both = jnp.sqrt(jnp.maximum((r + sg * x) * 0.5, 0.0))
    re, im = both[0], both[1]
    return re, jnp.where(y < 0, -im, im)


@csqrt_parts.defjvp
def _csqrt_parts_jvp(primals, tangents):
    re, im = csqrt_parts(*primals)
    dx, dy = tangents
    den = 2.0 * (re * re + im * im)  # 2 |sqrt z|^2 = 2 |z|: zero only at z = 0 (no derivative)
    return (re, im), ((dx * re + dy * im) / den, (dy * re - dx * im) / den)


def hermite_branch_parts(start, goal, eps1, extra: int = 0):
    r"""The Hermite interpolants of :func:`from_poses` as a function of ``eps0``, per branch, on
    separate real and imaginary parts: ``eps0 -> (w0x, w0y, w1x, w1y, w2x, w2y, ok)``.

    ``w0 = sqrt(5 eps0 e^{i theta_s})``, ``w2 = +-sqrt(5 eps1 e^{i theta_f})`` and
    ``w1 = -3(w0 + w2)/4 +- sqrt(120 (p5 - p0) - 15 (d0 + d1) + 10 w0 w2)/4`` (Farouki 2008
    eq. 25.6; the branch order of :data:`BRANCHES`), with no ``(..., 2)`` pairs, stacks or gathers,
    so XLA fuses a chain of evaluations (a root iteration) into a few kernels.

    Args:
      start, goal: ``(..., 3)`` poses; eps1: ``(...)``.
      extra: number of axes between the batch and the branch axis of ``eps0``, whose shape is
        ``batch + (K,) * extra + (4,)``.

    Returns:
      The function of ``eps0``; ``ok`` is False where the curve is invalid (non-finite data,
      coincident end points, ``eps <= 0``), the coefficients there are meaningless.
    """
    ex = lambda a: a[(Ellipsis,) + (None,) * (extra + 1)]  # noqa: E731
    sx, sy, ts = (ex(start[..., k]) for k in range(3))
    gx, gy, tf = (ex(goal[..., k]) for k in range(3))
    e1 = ex(eps1)
    dtype = e1.dtype
    s2 = jnp.asarray([b[0] for b in BRANCHES], dtype)
    s1 = jnp.asarray([b[1] for b in BRANCHES], dtype)
    cs, sn = jnp.cos(ts), jnp.sin(ts)
    d1x, d1y = 5.0 * e1 * jnp.cos(tf), 5.0 * e1 * jnp.sin(tf)
    w2x, w2y = csqrt_parts(d1x, d1y)
    w2x, w2y = s2 * w2x, s2 * w2y
    base_ok = (jnp.isfinite(sx) & jnp.isfinite(sy) & jnp.isfinite(gx) & jnp.isfinite(gy) & jnp.isfinite(ts)
               & jnp.isfinite(tf) & ((sx != gx) | (sy != gy)) & (e1 > 0) & jnp.isfinite(e1))
    cx = 120.0 * (gx - sx) - 15.0 * d1x
    cy = 120.0 * (gy - sy) - 15.0 * d1y

    def w(eps0):
        d0x, d0y = 5.0 * eps0 * cs, 5.0 * eps0 * sn
        w0x, w0y = csqrt_parts(d0x, d0y)
        qx, qy = csqrt_parts(cx - 15.0 * d0x + 10.0 * (w0x * w2x - w0y * w2y),
                             cy - 15.0 * d0y + 10.0 * (w0x * w2y + w0y * w2x))
        w1x = -0.75 * (w0x + w2x) + (0.25 * s1) * qx
        w1y = -0.75 * (w0y + w2y) + (0.25 * s1) * qy
        ok = base_ok & (eps0 > 0) & jnp.isfinite(eps0)
        return w0x, w0y, w1x, w1y, w2x, w2y, ok

    return w


def end_curvature_parts(ax, ay, bx, by, ok):
    r"""``4 Im(conj(a) b)/|a|^4`` on real and imaginary parts, NaN where not ``ok`` or ``a = 0``.

    With ``(a, b) = (w0, w1)`` this is ``kappa(0) = 2 n(0)/sigma(0)^2`` and with ``(w2, w1)`` it is
    ``-kappa(1)`` (``w'(0) = 2 (w1 - w0)``, ``w'(1) = 2 (w2 - w1)``, paper eq. 18): the end
    curvatures of :func:`end_curvatures` in the preimage form, for the parts of
    :func:`hermite_branch_parts`.
    """
    sa = ax * ax + ay * ay
    ok = ok & (sa > 0)
    return jnp.where(ok, 4.0 * (ax * by - ay * bx) / jnp.where(ok, sa * sa, 1.0), jnp.nan)


def preimage_power_coefficients(w0x, w0y, w1x, w1y, w2x, w2y):
    """Power-basis coefficients ``((a0, a1, a2), (b0, b1, b2))`` of ``u`` and ``v`` from the
    Bernstein coefficients of ``w = u + i v`` on separate parts (:func:`power_coefficients`)."""
    a = (w0x, 2.0 * (w1x - w0x), w0x - 2.0 * w1x + w2x)
    b = (w0y, 2.0 * (w1y - w0y), w0y - 2.0 * w1y + w2y)
    return a, b


def _poly_mul(a, b):
    out = [0.0] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i + j] = out[i + j] + x * y
    return tuple(out)


def displacement_polynomials(uv, sigma):
    r"""Ascending power coefficients of ``r(t) - p0`` and of the arc length ``s(t)``.

    ``r' = w^2``: ``x' = u^2 - v^2``, ``y' = 2 u v``, and ``s' = sigma = u^2 + v^2`` (Farouki 2008
    eqs 17.2, 17.15), integrated term by term.

    Args:
      uv: :func:`power_coefficients` of ``u, v``; sigma: the 5 coefficients of ``sigma``
        (:func:`curvature_polynomials`).

    Returns:
      ``(rx, ry, s)``: 5, 5 and 6 coefficients (``rx, ry`` start at the ``t`` term, ``s`` at 0).
    """
    a, b = uv
    uu, vv, uvp = _poly_mul(a, a), _poly_mul(b, b), _poly_mul(a, b)
    rx = tuple((x - y) / (k + 1) for k, (x, y) in enumerate(zip(uu, vv)))
    ry = tuple(2.0 * c / (k + 1) for k, c in enumerate(uvp))
    s = (0.0,) + tuple(c / (k + 1) for k, c in enumerate(sigma))
    return rx, ry, s
