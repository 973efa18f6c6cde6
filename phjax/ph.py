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
from functools import cache, partial, wraps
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
    "max_curvature_where",
    "bending_energy",
    "rotation_index",
    "metrics",
    "screening_metrics",
    "abs_curvature_lower_bound",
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
    "stationary_points",
    "normalised_preimage",
    "near_cusp",
    "preimage_measures",
    "abs_curvature_bound",
    "bending_energy_poly",
    "hermite_branches",
    "csqrt_parts",
    "hermite_branch_parts",
    "end_curvature_parts",
    "preimage_power_coefficients",
    "displacement_polynomials",
    "computed_once",
]

#: Order of the four Hermite interpolants along the trailing branch axis: pairs
#: ``(sign of w2, sign of the square root in w1)`` with ``w0`` the principal square root of
#: ``d0`` and ``w2 = (sign) * sqrt(d1)`` (principal root), see :func:`hermite`.
BRANCHES: tuple[tuple[int, int], ...] = ((1, 1), (1, -1), (-1, 1), (-1, -1))

#: Laguerre steps per stationary point of the curvature (:func:`max_curvature`), by
#: ``dtype.itemsize >= 8`` (float64: True).
CURVATURE_STEPS = {True: 12, False: 8}
#: Near-cusp tolerance of :func:`near_cusp` on the distance of a root of ``w`` from ``[0, 1]``
#: (in ``t``), by ``dtype.itemsize >= 8``: below it the curvature peak's rounding error
#: (``~ eps / |Im z|`` relative) exceeds the certified tolerance, and the curvature and energy are
#: reported as ``+inf``.  ``docs/geometry.md`` has the derivation and the measurements.
CUSP_TOLERANCE = {big: 64 * float(np.finfo(np.float64 if big else np.float32).eps) for big in (True, False)}
#: Default Gauss-Legendre rule for the bending energy: panels x nodes per piece (float64;
#: float32 uses 1 x 12, at float32's own rounding level).
DEFAULT_ENERGY_PANELS = 2
DEFAULT_ENERGY_NODES = 20
#: Batches larger than this many curves are evaluated chunk by chunk (``lax.map``) so that the
#: per-curve work stays in cache while each op is still big enough to use every core, and memory
#: stays bounded (``docs/performance.md``).
CHUNK = 32768
#: Callers that evaluate at most this many curves per call (a single plan's population, a
#: re-plan's exact checks) use :func:`_metrics_small`: the root chain's intervals packed into one
#: array per loop step and the Gauss nodes summed at once, since the count of kernels a CPU
#: launches per step costs more than their arithmetic at such sizes.  Larger (and vmapped) batches keep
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



def _takes_curve(fn):
    """Refuse, naming the argument, a first argument that is not a :class:`PHQuintic` (checked in
    Python before ``fn`` traces, so a string or an array gives a ValueError, not a JAX error)."""

    @wraps(fn)
    def checked(c, *args, **kwargs):
        if not isinstance(c, PHQuintic):
            raise ValueError(f"c must be a phjax.PHQuintic (e.g. from phjax.from_poses), got {type(c).__name__}")
        return fn(c, *args, **kwargs)

    return checked

def _cmul(a, b):
    return jnp.stack(
        [a[..., 0] * b[..., 0] - a[..., 1] * b[..., 1], a[..., 0] * b[..., 1] + a[..., 1] * b[..., 0]],
        axis=-1,
    )


def _csq(a):
    return _cmul(a, a)


def _sqrt_parts(x, y):
    """Principal square root of ``x + i y`` as ``(re, im)``: ``Re >= 0``, branch cut on the
    negative real axis (``y = -0.0`` counts as above it).

    One real ``sqrt``, ``t = sqrt((|z| + |x|) / 2)``, is the larger part; the other is
    ``y / (2 t)``.  The textbook ``sqrt((|z| - x) / 2)`` for the smaller part cancels when
    ``|y| << |x|``: its absolute error is ``sqrt(eps |z|)``, an angle error of ``sqrt(eps)``
    (3e-4 rad in float32) for a nearly real argument, e.g. a tangent nearly along an axis or a
    root of ``w`` next to the real axis (a near-cusp).
    """
    r = jnp.hypot(x, y)
    t = jnp.sqrt((r + jnp.abs(x)) * 0.5)
    small = 0.5 * y / jnp.where(t > 0, t, 1.0)
    re = jnp.where(x >= 0, t, jnp.abs(small))
    im = jnp.where(x >= 0, small, jnp.where(y < 0, -t, t))
    return re, im


def _csqrt(z):
    """Principal complex square root of ``(..., 2)`` pairs (:func:`_sqrt_parts`)."""
    re, im = _sqrt_parts(z[..., 0], z[..., 1])
    return jnp.stack([re, im], axis=-1)


def computed_once(tree):
    """``tree``'s arrays unchanged, bit for bit, computed once for all their consumers in a
    latency-bound program.

    XLA's CPU fusion copies a cheap producer into every fusion that reads it, so a value read by
    many kernels (a curve's control points, its normalised preimage, the roots of ``w``) is
    recomputed in each: in a single plan's program the fusions held 2.4 times the instructions
    of the unfused program.  A reduction is not copied into its consumers, so an array of at most
    :data:`SMALL_BATCH` entries outside ``vmap`` passes through the exact identity
    ``max(x, -inf)`` (``any(x, False)`` for booleans) taken as a reduction over a new axis of two:
    one small kernel that the consumers read.  A single plan runs about 8 % faster and its
    program has a quarter fewer instructions (``docs/performance.md``).  Larger arrays, and
    every array under ``vmap`` (a batch of problems), pass unchanged: there the recomputation is
    vectorised work and the extra pass over memory costs more (a batch of 2 000 plans ran 1.23x
    slower with it).  Derivatives pass through.  ``optimization_barrier`` would say this
    directly, but XLA's CPU pipeline removes it before fusion.
    """
    return jax.tree.map(_computed_once, tree)


@jax.custom_jvp
def _computed_once(x):
    x = jnp.asarray(x)
    return _reduced_identity(x) if x.size <= SMALL_BATCH else x


@_computed_once.defjvp
def _computed_once_jvp(primals, tangents):
    return _computed_once(primals[0]), tangents[0]


@custom_batching.custom_vmap
@jax.jit  # called eagerly, op by op, the CPU backend would flush subnormal values to zero
def _reduced_identity(x):
    if x.dtype == jnp.bool_:
        return jnp.any(jnp.stack([x, jnp.zeros_like(x)]), axis=0)
    low = -jnp.inf if jnp.issubdtype(x.dtype, jnp.floating) else jnp.iinfo(x.dtype).min
    return jnp.max(jnp.stack([x, jnp.full_like(x, low)]), axis=0)


@_reduced_identity.def_vmap
def _reduced_identity_vmap(axis_size, in_batched, x):  # a batch of problems: unchanged
    return x, in_batched[0]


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
    valid = computed_once(finite & jnp.any(d0 != 0, axis=-1) & jnp.any(d1 != 0, axis=-1) & jnp.any(p0 != p5, axis=-1))
    one = jnp.zeros_like(p0).at[..., 0].set(1.0)
    keep = valid[..., None]
    p0, p5 = jnp.where(keep, p0, 0.0), jnp.where(keep, p5, one)
    d0, d1 = jnp.where(keep, d0, one), jnp.where(keep, d1, one)
    w0, w2p = computed_once((_csqrt(d0), _csqrt(d1)))
    if shared:  # to the branch axis
        p0, p5, d0, d1, w0, w2p = (x[..., None, :] for x in (p0, p5, d0, d1, w0, w2p))
        valid = valid[..., None]
    w2 = s2 * w2p
    q = _csqrt(120.0 * (p5 - p0) - 15.0 * (d0 + d1) + 10.0 * _cmul(w0, w2))
    w1 = -0.75 * (w0 + w2) + (0.25 * s1) * q
    out = computed_once(jnp.broadcast_arrays(p0, w0, w1, w2))  # ``valid`` is computed once above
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
    V.check_finite("eps0", eps0)  # and within the range the geometry carries
    V.check_finite("eps1", eps1)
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
    c = _hermite(start[..., :2], goal[..., :2], *computed_once((d0, d1)))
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


@_takes_curve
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


@_takes_curve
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


@_takes_curve
@jax.jit
def hodograph(c: PHQuintic, t) -> jax.Array:
    """Derivatives ``r'(t) = w(t)^2``, shape ``batch + t.shape + (2,)``."""
    t, ce = _as_t(c, t)
    h = _csq(preimage(ce, t))
    return jnp.where(ce.valid[..., None], h, jnp.nan)


@_takes_curve
@jax.jit
def speed(c: PHQuintic, t) -> jax.Array:
    """Parametric speed ``sigma(t) = |r'(t)| = u(t)^2 + v(t)^2``, shape ``batch + t.shape``."""
    t, ce = _as_t(c, t)
    w = preimage(ce, t)
    return jnp.where(ce.valid, w[..., 0] ** 2 + w[..., 1] ** 2, jnp.nan)


@_takes_curve
@jax.jit
def tangent_angle(c: PHQuintic, t) -> jax.Array:
    """Heading ``atan2(y', x')`` of the tangent at ``t`` (radians, in (-pi, pi])."""
    h = hodograph(c, t)
    return jnp.arctan2(h[..., 1], h[..., 0])


@_takes_curve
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


@_takes_curve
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


@_takes_curve
@jax.jit
def arc_length_at(c: PHQuintic, t) -> jax.Array:
    """Cumulative arc length ``s(t)``, a quintic polynomial; shape ``batch + t.shape``."""
    t, ce = _as_t(c, t)
    coef = cumulative_length_coefficients(ce)
    s = jnp.sum(coef * bernstein(5, t), axis=-1)
    return jnp.where(ce.valid, s, jnp.nan)


@_takes_curve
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
    sr, si = _sqrt_parts(dr, di)  # principal square root of the discriminant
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

    return computed_once((cdiv(qr, qi, ar, ai), cdiv(cr, ci, qr, qi)))


def _cauchy_end(a):
    """``(x, 1 - x, 1 + x)`` for the Cauchy variable ``x = 2 a / (1 + sqrt(1 + 4 a^2))`` in
    ``(-1, 1)``, the solution of ``x / (1 - x^2) = a`` (the map of :func:`_cauchy_node`), with
    the smaller of ``1 -+ x`` formed without cancellation: ``1 - |x| = (1 + 1 / (r + 2|a|)) /
    (1 + r)``, ``r = sqrt(1 + 4 a^2)``."""
    r = jnp.sqrt(1.0 + 4.0 * a * a)
    x = 2.0 * a / (1.0 + r)
    near = (1.0 + 1.0 / (r + 2.0 * jnp.abs(a))) / (1.0 + r)
    return x, jnp.where(a >= 0, near, 1.0 - x), jnp.where(a >= 0, 1.0 + x, near)


def _cauchy_piece(re, im, lo, hi):
    """The Cauchy variable's interval ``[x0, x0 + dx]`` of the piece ``[lo, hi]`` with its ends'
    ``1 + x0`` and ``1 - x1`` (:func:`_cauchy_end`) and ``dx`` formed without cancellation, for
    :func:`_cauchy_node`: ``(x0, dx, 1 + x0, 1 - x1)``."""
    x0, m0, p0 = _cauchy_end((lo - re) / im)
    x1, m1, p1 = _cauchy_end((hi - re) / im)
    dx = jnp.where(x0 >= 0, m0 - m1, jnp.where(x1 <= 0, p1 - p0, x1 - x0))
    return x0, dx, p0, m1


def _cauchy_node(re, im, piece, u):
    """``(t, dt/dx)`` of the map ``t = Re z + |Im z| x / (1 - x^2)`` (a rational map of
    ``(-1, 1)`` onto the line that flattens the peak ``1 / ((t - Re z)^2 + Im z^2)`` of a nearby
    pole) at ``x = x0 + dx u``, ``u`` in ``[0, 1]``, of a piece (:func:`_cauchy_piece`), with
    ``1 - x^2 = (1 + x)(1 - x)`` from the ends' own ``1 + x0`` and ``1 - x1``.  The Cauchy
    variable of a root far from its piece relative to ``|Im z|`` sits next to ``+-1``, where
    ``1 - x^2`` formed from ``x`` loses the rounding of ``x`` relative to ``1 - |x|`` (float32:
    a root at distance 0.34 with ``|Im z| = 3e-6`` put a piece's 12 nodes on 28 representable
    values of ``x``, and the energy was 1.7e-4 off)."""
    x0, dx, p0, m1 = piece
    x = x0 + dx * u
    q = 1.0 / ((p0 + dx * u) * (m1 + dx * (1.0 - u)))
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
    each piece with the root nearer to it (distance from the piece, not from its cut: a far root
    whose real part happens to sit on one side must not take that piece from a near one; see
    :func:`bending_energy`)."""
    (ra, ia), (rb, ib) = roots
    swap = rb < ra
    ra, rb, ia, ib = (jnp.where(swap, rb, ra), jnp.where(swap, ra, rb), jnp.where(swap, ib, ia),
                      jnp.where(swap, ia, ib))
    mid = jnp.clip(0.5 * (ra + rb), 0.0, 1.0)

    def nearer(lo, hi):
        da = jnp.hypot(jnp.maximum(jnp.maximum(lo - ra, ra - hi), 0.0), ia)
        db = jnp.hypot(jnp.maximum(jnp.maximum(lo - rb, rb - hi), 0.0), ib)
        b = db < da
        return jnp.where(b, rb, ra), jnp.where(b, ib, ia)

    return ((0.0, mid) + computed_once(nearer(0.0, mid)), (mid, 1.0) + computed_once(nearer(mid, 1.0)))


def preimage_at(uv, t):
    """``(u, v, u', v')`` at ``t`` from the power basis ``uv`` (:func:`power_coefficients`; its
    arrays broadcast against ``t``): Horner on the quadratics and their derivatives.  The one
    evaluation of the preimage that the certified measures use (:func:`abs_curvature_bound`, the
    stationarity function of :func:`stationary_points`, the energy's integrand)."""
    (a0, a1, a2), (b0, b1, b2) = uv
    return (a2 * t + a1) * t + a0, (b2 * t + b1) * t + b0, 2.0 * a2 * t + a1, 2.0 * b2 * t + b1


def bracketed_newton(fn, t0, lo, hi, iterations: int, unroll: int = 1):
    """Root of an increasing ``f`` in ``[lo, hi]``: ``fn(t) -> (f, f')``.  Each step narrows the
    bracket by the sign of ``f`` and takes the Newton step when it lands inside the bracket with
    ``f' > 0``, else bisects; ``iterations`` steps (static).  Shared by :func:`param_at_length`,
    :func:`_refine_max` and :func:`phjax.obstacles.closest_approach`."""

    def body(_, state):
        t, lo, hi = state
        return _newton_step(t, *fn(t), lo, hi)

    t, _, _ = jax.lax.fori_loop(0, iterations, body, (t0, lo, hi), unroll=unroll)
    return t


def _newton_step(t, f, df, lo, hi):
    """One step of :func:`bracketed_newton` for an increasing ``f``: ``(t, lo, hi)`` after it.

    One quotient ``q = f / f'`` moves the bracket (its sign is ``f``'s) and gives the step; where
    ``f' <= 0`` it divides by the smallest normal number instead, which puts the step far
    outside the bracket (a bisection) unless ``f = 0``.  With the bracket moved to ``t`` by the
    sign of the same ``q``, a rounded step never leaves it by rounding alone.  XLA does not
    duplicate a divide into several fusions, so ``f`` is evaluated once per step (it was three
    times: the bracket's two ends and the step, each its own fusion) and every use sees the
    same value: with separate copies, contracted into FMAs differently, the signs could disagree
    at a root, and the step then left the bracket and bisected it."""
    q = f / jnp.where(df > 0, df, jnp.finfo(t.dtype).tiny)  # df <= 0: a step far outside
    lo = jnp.where(q < 0, t, lo)
    hi = jnp.where(q >= 0, t, hi)
    tn = t - q
    ok = (tn >= lo) & (tn <= hi)
    return jnp.where(ok, tn, 0.5 * (lo + hi)), lo, hi


#: Rounding-error constants of :func:`abs_curvature_bound`, in units of the machine epsilon times
#: the largest |coefficient| of ``u, v`` (power basis): the absolute error of ``u, v`` and of
#: ``u', v'`` at a ``t`` in ``[0, 1]`` (Horner on three terms and the conversion from the
#: Bernstein coefficients).  They were set from the fuzz campaign (``docs/geometry.md``): with
#: them no maximum is reported below the long-double reference.
_ROUNDING_W, _ROUNDING_DW = 4.0, 8.0
#: Floor of |Im z| in the energy's Cauchy map, in units of the machine epsilon.
_ENERGY_IM_FLOOR = 16.0


def abs_curvature_bound(uv, t, big=None):
    r"""An upper bound of ``|kappa(t)|`` including the rounding of its own evaluation.

    ``u, v, u', v'`` are evaluated at ``t`` from the power basis ``uv`` (broadcast against ``t``;
    ``big`` = ``M``, its largest ``|coefficient|``, computed if None), with absolute error at most
    ``e_w = 4 eps M`` and ``e_dw = 8 eps M`` (:data:`_ROUNDING_W`, :data:`_ROUNDING_DW`).  Then
    ``|w| >= |w|_lo = |w~| - sqrt(2) e_w`` and
    ``|n| <= |n~| + e_w (|u'| + |v'|) + e_dw (|u| + |v|) + 2 e_w e_dw + 2 eps (|u v'| + |u' v|)``,
    and ``|kappa| <= 2 |n|_hi / |w|_lo^4 (1 + 4 eps)``; ``+inf`` where ``|w|_lo = 0``, i.e. where
    ``w`` vanishes within its rounding (a cusp).  Away from cusps the bound exceeds the
    computed value by a few ulps; near one it grows like ``eps M / |w(t)|``, which is the
    condition number of the peak itself.  ``sigma = |w|^2`` is formed from ``w(t)``, not from the
    expanded quartic, whose cancellation near a root of ``w`` would cost ``eps M^2 / |w|^2``.
    """
    eps = float(np.finfo(t.dtype).eps)
    big = _max_abs(uv) if big is None else big
    u, v, du, dv = preimage_at(uv, t)
    ew, edw = _ROUNDING_W * eps * big, _ROUNDING_DW * eps * big
    w_lo = jnp.maximum(jnp.sqrt(u * u + v * v) - 1.4142135623730951 * ew, 0.0)
    n = jnp.abs(u * dv - du * v)
    n_hi = (n + ew * (jnp.abs(du) + jnp.abs(dv)) + edw * (jnp.abs(u) + jnp.abs(v)) + 2.0 * ew * edw
            + 2.0 * eps * (jnp.abs(u * dv) + jnp.abs(du * v)))
    s_lo = w_lo * w_lo
    ok = s_lo > 0
    return jnp.where(ok, 2.0 * n_hi / jnp.where(ok, s_lo * s_lo, 1.0) * (1.0 + 4.0 * eps), jnp.inf)


def _settings(dtype, iterations=None, panels=None, nodes=None):
    """``(Laguerre steps per stationary point, energy panels, nodes, cusp tolerance)`` for ``dtype``."""
    big = jnp.dtype(dtype).itemsize >= 8
    base = (CURVATURE_STEPS[big], DEFAULT_ENERGY_PANELS if big else 1, DEFAULT_ENERGY_NODES if big else 12)
    iterations = base[0] if iterations is None else int(iterations)
    panels = base[1] if panels is None else int(panels)
    nodes = base[2] if nodes is None else int(nodes)
    if iterations < 1 or panels < 1 or nodes < 1:
        raise ValueError(f"iterations, panels and nodes must be >= 1, got {iterations}, {panels}, {nodes}")
    return iterations, panels, nodes, CUSP_TOLERANCE[big]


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


def _masked_flat_map(fn, block: int, fill: float):
    """``(tree, mask) -> fn(*tree)`` where ``mask``, ``fill`` elsewhere, on flat ``(size,)``
    leaves: the masked entries are gathered, in order, into blocks of ``block`` and only as many
    blocks as they fill are evaluated (a ``while`` loop), so the cost follows the number of
    masked entries, not ``size``.  Under ``vmap`` the mapped axes are folded into the flat batch
    as in :func:`_flat_map`, so the count is pooled over the whole batch.  Every entry is
    computed by the same elementwise code as unmasked: the values are those of ``fn`` on the
    full batch, bit for bit."""

    @custom_batching.custom_vmap
    def run(tree, mask):
        size = mask.shape[0]
        blk = min(block, size)
        # the k-th masked entry is the first index where the running count reaches k: a binary
        # search per slot of a block (a scatter of all `size` entries, as nonzero does, is slow)
        csum = jnp.cumsum(mask.astype(jnp.int32))
        count = csum[-1]
        proto = jax.eval_shape(lambda t: fn(*t), jax.tree.map(lambda a: jax.ShapeDtypeStruct((blk,), a.dtype), tree))
        out = jax.tree.map(lambda p: jnp.full((size,), fill, p.dtype), proto)

        def body(i, out):
            rank = i * blk + jnp.arange(1, blk + 1, dtype=jnp.int32)
            ids = jnp.where(rank <= count, jnp.searchsorted(csum, rank, side="left").astype(jnp.int32), size)
            safe = jnp.minimum(ids, size - 1)
            vals = fn(*jax.tree.map(lambda a: a[safe], tree))
            return jax.tree.map(lambda o, v: o.at[ids].set(v, mode="drop"), out, vals)

        return jax.lax.fori_loop(0, (count + blk - 1) // blk, body, out)

    @run.def_vmap
    def _fold(axis_size, in_batched, tree, mask):
        tree, mask = jax.tree.map(
            lambda a, b: a if b else jnp.broadcast_to(a, (axis_size,) + a.shape), (tree, mask), tuple(in_batched)
        )
        out = run(jax.tree.map(lambda a: a.reshape(-1), tree), mask.reshape(-1))
        out = jax.tree.map(lambda o: o.reshape(axis_size, -1), out)
        return out, jax.tree.map(lambda _: True, out)

    return run


def _laguerre_step(t, f, df, d2f, degree, lo, hi):
    """One bracketed Laguerre step for an increasing ``f`` on ``[lo, hi]``: ``(t, lo, hi)`` after it.

    Laguerre's step ``t - m f / (df + sqrt((m - 1)((m - 1) df^2 - m f d2f)))`` (``m`` the degree,
    ``df, d2f`` the first two derivatives) lands on the root of ``(t - r)^m`` at once and, for a
    polynomial whose roots are all real, never passes the nearest root: where Newton creeps towards
    a root beside a cluster of others (a factor ``1 - 1/k`` per step), Laguerre converges in a few.
    Complex roots can make the radicand negative: then the Newton step.  A step that leaves the
    bracket (or has no positive denominator) bisects it, as :func:`_newton_step` does.  ``degree``
    is an int or a traced integer (the small layout's level loop, :func:`_chain_levels_packed`).
    """
    lo = jnp.where(f < 0, t, lo)
    hi = jnp.where(f >= 0, t, hi)
    m = float(degree) if isinstance(degree, int) else degree.astype(t.dtype)
    rad = (m - 1.0) * ((m - 1.0) * df * df - m * f * d2f)
    lag = rad >= 0
    den = jnp.where(lag, df + jnp.sqrt(jnp.where(lag, rad, 0.0)), df)
    num = jnp.where(lag, m * f, f)
    ok = den > 0
    tn = t - num / jnp.where(ok, den, 1.0)
    ok = ok & (tn >= lo) & (tn <= hi)
    return jnp.where(ok, tn, 0.5 * (lo + hi)), lo, hi


def _bracket_start(lo, hi, f_lo, f_hi, seeds):
    """``(t0, has, orient)`` of the monotone intervals ``[lo, hi]`` (any matching shapes) with
    ``f`` at their ends: whether ``f`` changes sign (or is zero at an end) there, the sign that
    makes ``f`` increasing, and the iteration's start (see :func:`_monotone_roots`)."""
    has = (f_lo <= 0) != (f_hi < 0)
    orient = jnp.where(f_hi >= f_lo, 1.0, -1.0).astype(lo.dtype)
    # start at the secant point of the bracket (regula falsi), or at a seed inside it
    den = f_hi - f_lo
    t0 = lo - f_lo * (hi - lo) / jnp.where(den != 0, den, 1.0)
    t0 = jnp.clip(jnp.where(jnp.isfinite(t0), t0, 0.5 * (lo + hi)), lo, hi)
    # a narrow peak beside the interval (a root of w within a quarter of its width) starts
    # the iteration at the interval's nearest point: from the secant point Newton and
    # Laguerre creep towards it through the peak's complex pair of roots of P
    best = None
    for re, im in seeds:
        dist = jnp.hypot(jnp.maximum(jnp.maximum(lo - re, re - hi), 0.0), im)
        near = dist <= 0.25 * (hi - lo)
        closer = near if best is None else near & (dist < best)
        t0 = jnp.where(closer, jnp.clip(re, lo, hi), t0)
        best = jnp.where(closer, dist, jnp.inf if best is None else best)
    return t0, has, orient


def _monotone_roots(fn, knots, iterations: int, degree: int, seeds=()):
    """The root of ``f`` in each interval between consecutive ``knots`` over which ``f`` is
    monotone (the knots are the sorted roots of ``f'`` with the end points 0 and 1), found by a
    bracketed Laguerre iteration (:func:`_laguerre_step`; ``degree`` that of ``f``); an interval
    without a sign change gives its left knot.

    ``fn(t) -> (f, f', f'')`` on batch-shaped arrays; ``knots`` a list of batch-shaped arrays;
    ``seeds`` optional roots ``(Re z, |Im z|)`` of ``w``: an interval with one within a quarter of
    its width starts at its nearest point (the nearest seed's), else at the secant point of the
    bracket.  Every interval is its own batch-shaped array (no
    stacked candidate axis: each operation runs over the whole batch, fully vectorised) and all
    of them advance in one loop.  Returns the list of roots (sorted, ``len(knots) - 1``).
    """
    f_k = [fn(k)[0] for k in knots]  # each knot once: it ends one interval and starts the next
    state, orient, has = [], [], []
    for j in range(len(knots) - 1):
        lo, hi = knots[j], knots[j + 1]
        t0, h, sg = _bracket_start(lo, hi, f_k[j], f_k[j + 1], seeds)
        state.append((t0, lo, hi))
        orient.append(sg)
        has.append(h)

    def body(_, state):
        out = []
        for (t, lo, hi), sg in zip(state, orient):
            f, df, d2f = fn(t)
            out.append(_laguerre_step(t, sg * f, sg * df, sg * d2f, degree, lo, hi))
        return out

    state = jax.lax.fori_loop(0, iterations, body, state)
    return [jnp.where(h, t, k) for (t, _, _), h, k in zip(state, has, knots[:-1])]


def _monotone_roots_packed(fn, knots, iterations: int, degree: int, seeds=()):
    """:func:`_monotone_roots` with the intervals stacked on a leading axis and the iteration's
    state ``(t, lo, hi)`` packed into one array: ``knots`` an array ``(k + 1,) + batch``, the
    roots an array ``(k,) + batch``.  The same steps; for a few curves per call, where the
    count of kernels each loop step launches (one here, one per interval and state array in
    :func:`_monotone_roots`) costs more than their arithmetic.  The state's three entries are
    its minor axis, ``(k,) + batch + (3,)``: all three need ``f(t)``, and XLA's CPU code
    generator forms a stacked output entry by entry, so with the entries adjacent the compiler
    shares ``f`` between them (on a leading axis each row formed it again: a single plan ran
    1.14x as long, ``docs/performance.md``)."""
    f_k = fn(knots)[0]
    lo, hi = knots[:-1], knots[1:]
    t0, has, orient = _bracket_start(lo, hi, f_k[:-1], f_k[1:], seeds)

    def body(_, state):
        t, lo, hi = state[..., 0], state[..., 1], state[..., 2]
        f, df, d2f = fn(t)
        return jnp.stack(_laguerre_step(t, orient * f, orient * df, orient * d2f, degree, lo, hi), axis=-1)

    state = jax.lax.fori_loop(0, iterations, body, jnp.stack([t0, lo, hi], axis=-1))
    return jnp.where(has, state[..., 0], knots[:-1])


def _poly_eval_fn(coeffs):
    dc = polynomial_derivative(coeffs)
    d2c = polynomial_derivative(dc)
    return lambda t: (horner(coeffs, t), horner(dc, t), horner(d2c, t))


def _stationarity_terms(uv):
    """``t -> (P, P', P'', P''', P'''')`` with ``P = n' sigma - 2 n sigma'`` and its derivatives
    formed at ``t`` from ``u, v`` and theirs (power basis ``uv``, batch-shaped): near a root of
    ``w``, where ``n`` and ``sigma`` are small, the expanded polynomials' cancellation would
    misplace a narrow peak's stationary points and the knots that isolate them.  With
    ``n''' = 0`` and ``sigma''''' = 0`` (``D^k`` the k-th derivative)::

        D P   = D^2 n sigma - D n D sigma - 2 n D^2 sigma
        D^2 P = -3 D n D^2 sigma - 2 n D^3 sigma
        D^3 P = -3 D^2 n D^2 sigma - 5 D n D^3 sigma - 2 n D^4 sigma
        D^4 P = -8 D^2 n D^3 sigma - 7 D n D^4 sigma
    """
    a2, b2 = uv[0][2], uv[1][2]

    def terms(t):
        u, v, du, dv = preimage_at(uv, t)
        n = u * dv - du * v
        dn = 2.0 * (u * b2 - a2 * v)
        d2n = 2.0 * (du * b2 - a2 * dv)
        s = u * u + v * v
        ds = 2.0 * (u * du + v * dv)
        d2s = 2.0 * (du * du + dv * dv) + 4.0 * (u * a2 + v * b2)
        d3s = 12.0 * (du * a2 + dv * b2)
        d4s = 24.0 * (a2 * a2 + b2 * b2)
        return (
            dn * s - 2.0 * n * ds,
            d2n * s - dn * ds - 2.0 * n * d2s,
            -3.0 * dn * d2s - 2.0 * n * d3s,
            -3.0 * d2n * d2s - 5.0 * dn * d3s - 2.0 * n * d4s,
            -8.0 * d2n * d3s - 7.0 * dn * d4s,
        )

    return terms


def _stationarity_fn(uv, order=0):
    """``t -> (P^(k), P^(k+1), P^(k+2))``, ``k = order`` (:func:`_stationarity_terms`): an int,
    or a traced integer in ``{0, 1, 2}`` (the terms then selected elementwise)."""
    terms = _stationarity_terms(uv)
    if isinstance(order, int):
        return lambda t: terms(t)[order : order + 3]

    def fn(t):
        d = terms(t)
        return tuple(jnp.where(order == 0, d[j], jnp.where(order == 1, d[j + 1], d[j + 2])) for j in range(3))

    return fn


def stationary_points(uv, n, s, iterations: int, small: bool = False):
    r"""Every interior stationary point of the curvature ``kappa = 2 n / sigma^2`` on ``[0, 1]``.

    They are the real roots in ``(0, 1)`` of the quintic ``P = n' sigma - 2 n sigma'``
    (``kappa' = 2 P / sigma^3``).  Roots of a polynomial are isolated by those of its derivative:
    between two consecutive real roots of ``P'`` (or an end point) ``P`` is monotone, so it has at
    most one root there, and it has one exactly when it changes sign.  The chain
    ``P''' (quadratic, closed form) -> P'' -> P' -> P`` therefore gives every real root of ``P`` in
    ``[0, 1]``, each by a bracketed Laguerre iteration (bisection where a step leaves its
    bracket) on an interval that contains exactly one root: a root cannot be skipped, however
    narrow the peak.  Only comparisons, products and sums: it runs on every backend.

    Args:
      uv: power-basis coefficients of ``u, v`` (:func:`power_coefficients`), preferably
        normalised (:func:`normalised_preimage`); n, s: :func:`curvature_polynomials` of ``uv``.
      iterations: Laguerre steps per root (static).
      small: the intervals of each level stacked, the iteration's state packed in one array
        (:func:`_monotone_roots_packed`) and the three levels run as one loop
        (:func:`_chain_levels_packed`), for a few curves per call; the same steps.

    Returns:
      ``(roots of P, roots of P')``: lists of five and four batch-shaped arrays (a missing root is
      replaced by a knot; the roots of ``P'`` are extra candidates, see
      :func:`max_abs_curvature_poly`).
    """
    r0, r1 = _stationary_roots(uv, n, s, iterations, small)
    return (list(r0), list(r1)) if small else (r0, r1)


def _stationary_roots(uv, n, s, iterations: int, small: bool):
    """The chain of :func:`stationary_points`; with ``small`` its roots stay stacked, arrays
    ``(5,) + batch`` and ``(4,) + batch``."""
    zero, one = jnp.zeros_like(n[0]), jnp.ones_like(n[0])
    r3a, r3b = _third_derivative_roots(n, s)
    # the knots (roots of P'' and P') get as many steps as the roots of P: with fewer, a knot a
    # little off lets two close roots of P share an interval (float32 campaign curves of
    # tests/test_certified.py under-reported by 1.5 % at 5 steps)
    # a narrow peak sits at the real part of a root of w (near-cusp: kappa ~ 2 |Im z| / (|A|^2
    # ((t - Re z)^2 + Im z^2)^2)): an interval beside it starts at its nearest point
    seeds = preimage_roots(uv)
    if small:
        return _chain_levels_packed(uv, jnp.stack([zero, r3a, r3b, one, one, one]), iterations, seeds)
    knots = lambda inner: [zero, *inner, one]  # noqa: E731
    r2 = _monotone_roots(_stationarity_fn(uv, 2), knots([r3a, r3b]), iterations, 3)
    r1 = _monotone_roots(_stationarity_fn(uv, 1), knots(r2), iterations, 4)
    r0 = _monotone_roots(_stationarity_fn(uv), knots(r1), iterations, 5, seeds)
    return r0, r1


def _third_derivative_roots(n, s):
    """The roots in ``[0, 1]`` of the quadratic third derivative of ``P = n' s - 2 n s'``, in
    closed form: the first knots of the chain of :func:`stationary_points`."""
    dn, ds = polynomial_derivative(n), polynomial_derivative(s)
    p = tuple(x - 2.0 * y for x, y in zip(_poly_mul(dn, s), _poly_mul(n, ds)))  # degree 5
    return _quadratic_roots01(polynomial_derivative(polynomial_derivative(polynomial_derivative(p))))


def _chain_levels_packed(uv, knots, iterations: int, seeds):
    """The small layout of the chain of :func:`stationary_points`: its three levels as the
    iterations of one loop, so that a level's code (its knots' values, brackets and Laguerre
    loop) is compiled once, not three times.  Every level has five intervals on six knots
    ``knots (6,) + batch``: the roots of ``P''`` use three of them (the knots ``0, r3a, r3b, 1``)
    and those of ``P'`` four; the rest are the empty interval ``[1, 1]``, whose root is its knot
    ``1`` (the next level's last knot anyway).  The seeds act at the last level only (an
    infinite ``|Im z|`` is never near).  The operations are those of the three levels run one
    after the other (in the single plan's program the values are theirs bit for bit; elsewhere
    XLA may contract them differently, a few ulps).  Returns ``(roots of P (5,) + batch, roots of P'
    (4,) + batch)``.
    """
    zero, one = knots[0], knots[-1]
    never = jnp.full_like(zero, jnp.inf)

    def level(k, carry):  # k = 0, 1, 2: the roots of P'', P', P
        knots, r1, _ = carry
        last = [(re, jnp.where(k == 2, im, never)) for re, im in seeds]
        roots = _monotone_roots_packed(_stationarity_fn(uv, 2 - k), knots, iterations, k + 3, last)
        return jnp.concatenate([zero[None], roots[:4], one[None]]), jnp.where(k == 1, roots, r1), roots

    empty = jnp.zeros((5,) + zero.shape, zero.dtype)
    _, r1, r0 = jax.lax.fori_loop(0, 3, level, (knots, empty, empty))
    return r0, r1[:4]


def max_abs_curvature_poly(uv, n, s, iterations: int, small: bool = False):
    r"""max_t |2 n / s^2| on [0, 1], certified: the largest of ``|kappa|`` at the two end points,
    at every interior stationary point of ``kappa`` (:func:`stationary_points`) and at the roots
    of ``P'`` (which guard a near-double root of ``P`` on a knot).

    Proof sketch: ``|kappa|`` is continuous on ``[0, 1]`` wherever ``sigma > 0``, so its maximum
    is at an end point or at an interior stationary point of ``kappa``; every such point is a root
    of ``P`` and is among the candidates (each isolated in its own monotone interval, then refined
    to rounding level).  The value returned is therefore the true maximum up to the rounding of
    the candidates' evaluation, never a sample that missed a peak.  Near-cusps, where that
    rounding is not small, are the caller's to flag (:func:`near_cusp`).

    Args:
      uv, n, s: as for :func:`stationary_points` (normalised: :func:`normalised_preimage`).
      iterations: Laguerre steps per root (static).
      small: the packed layout (a few curves per call, see :func:`stationary_points`).
    """
    return jnp.maximum(abs_curvature_lower_bound(uv), _chain_bound(uv, n, s, iterations, small))


def _chain_bound(uv, n, s, iterations: int, small: bool = False):
    """The iterated candidates of :func:`max_abs_curvature_poly`: the roots of ``P`` and ``P'``."""
    r0, r1 = _stationary_roots(uv, n, s, iterations, small)
    # the packed layout's nine candidates are one array: one evaluation
    return _max_bound_at(uv, jnp.concatenate([r0, r1]) if small else r0 + r1)


def _max_bound_at(uv, ts):
    """The largest :func:`abs_curvature_bound` over the parameters ``ts``: a list of
    batch-shaped arrays, or one array ``(k,) + batch`` (evaluated at once)."""
    big = computed_once(_max_abs(uv))
    if not isinstance(ts, list):
        return jnp.max(abs_curvature_bound(uv, ts, big), axis=0)
    out = None
    for t in ts:
        k = abs_curvature_bound(uv, t, big)
        out = k if out is None else jnp.maximum(out, k)
    return out


def abs_curvature_lower_bound(uv):
    r"""The candidates of :func:`max_abs_curvature_poly` that need no iteration: the largest
    :func:`abs_curvature_bound` at the two end points and at the real parts of the roots of ``w``
    (clipped to ``[0, 1]``, a near-cusp's own parameter).  It is one of the terms of which the
    certified maximum is the largest, so it never exceeds it, bit for bit: a lower bound that
    settles most feasibility questions without the root chain (``phjax.objective``'s screened
    fitness), and ``+inf`` where ``w`` vanishes within rounding at one of these points.
    """
    near = [jnp.clip(re, 0.0, 1.0) for re, _ in preimage_roots(uv)]  # a cusp's own parameter
    ends = [jnp.zeros_like(near[0]), jnp.ones_like(near[0])]
    return _max_bound_at(uv, ends + near)


def normalised_preimage(uv):
    """``(uv / m, 1 / m^2)`` with ``m`` the power of two at the largest ``|coefficient|`` of ``uv``.

    Every measure is homogeneous in ``w``: ``kappa`` and the bending energy scale as ``1/m^2``,
    the length as ``m^2``, the rotation index not at all, and ``t`` (so every root and stationary
    point) is unchanged.  Computing them from the normalised preimage (coefficients in
    ``[0.5, 1)``) and scaling back by the exact power of two makes them scale-free: no overflow
    of ``sigma^2`` or ``sigma^3`` for huge curves, no underflow for tiny ones, and the same bits
    at every scale ``4^k``.
    """
    big = computed_once(_max_abs(uv))
    _, e = jnp.frexp(jnp.where(big > 0, big, 1.0))
    scale, inv_m2 = computed_once((pow2(-e, big.dtype), pow2(-2 * e, big.dtype)))
    return computed_once(tuple(tuple(x * scale for x in p) for p in uv)), inv_m2


def pow2(k, dtype):
    """``2.0 ** k`` in ``dtype`` for integer ``k``, exactly (correctly rounded below the normal
    range, ``inf`` above it), built from the exponent bits: ``jnp.ldexp`` goes through a
    floating ``pow``, on CPU some hundred times dearer than the rest of a small batch's
    measures."""
    info = jnp.finfo(dtype)
    ibits = jnp.int64 if info.bits == 64 else jnp.int32
    k = jnp.asarray(k).astype(ibits)
    bias, mant = info.maxexp - 1, info.nmant

    def normal(j):  # 2^j for j clipped to the normal exponents
        j = jnp.clip(j, info.minexp, info.maxexp - 1)
        return jax.lax.bitcast_convert_type((j + bias) << mant, dtype)

    half = k // 2
    return normal(half) * normal(k - half)  # each half normal for |k| <= 2 maxexp


def _max_abs(uv):
    out = None
    for p in uv:
        for x in p:
            a = jnp.abs(x)
            out = a if out is None else jnp.maximum(out, a)
    return jnp.where(jnp.isfinite(out), out, 1.0)


def near_cusp(uv, tol):
    """True where ``w`` has a root within ``tol`` of the segment ``[0, 1]`` of the real axis.

    A root ``z`` of ``w`` on ``[0, 1]`` is a cusp (``sigma(Re z) = 0``).  Near one, ``kappa``
    peaks at about ``2 / (|A|^2 |Im z|^3)`` (``A = w'(z)``) and the peak's value carries a
    relative rounding error of order ``eps / |Im z|``: below the tolerance the measures cannot be
    certified in the working precision and are reported as ``+inf`` (an upper bound, the safe
    side for a feasibility check).  Roots are invariant under scaling ``w``, so the test is
    scale-free.
    """
    out = jnp.zeros(uv[0][0].shape, bool)
    for re, im in _w_roots_real_parts(uv):
        dx = jnp.maximum(jnp.maximum(-re, re - 1.0), 0.0)
        d = jnp.hypot(dx, im)
        out = out | (jnp.isfinite(d) & (d <= tol))
    return computed_once(out)


@_takes_curve
@partial(jax.jit, static_argnames=("iterations",))
def max_curvature(c: PHQuintic, iterations: int | None = None) -> jax.Array:
    r"""Maximum of ``|kappa(t)|`` over ``t in [0, 1]``, certified: never below the true maximum
    beyond rounding.

    ``kappa = 2 n / sigma^2`` is rational; its interior extrema are roots of the quintic
    ``P = n' sigma - 2 n sigma'``.  Every real root of ``P`` in ``[0, 1]`` is isolated by the roots
    of its derivatives (the third derivative's in closed form, then the second's, the first's and
    ``P``'s, each polynomial monotone between the roots of its derivative;
    :func:`stationary_points`) and refined by a bracketed Laguerre iteration, and the maximum is
    taken over them and the two end points (:func:`max_abs_curvature_poly`).  No peak can be
    skipped, however narrow.  Computed on the normalised preimage (:func:`normalised_preimage`):
    scale-free in both dtypes.  ``+inf`` at a cusp and at a near-cusp whose peak the working
    precision cannot resolve (:func:`near_cusp`, tolerance :data:`CUSP_TOLERANCE`), and for
    invalid curves.  Method and measurements: ``docs/geometry.md``.

    Args:
      iterations: Laguerre steps per root (static); default by dtype (:data:`CURVATURE_STEPS`).
    """
    iterations, panels, nodes, tol = _settings(c.dtype, iterations)

    def one(uv, valid):
        return preimage_measures(uv, valid, iterations, panels, nodes, tol, energy=False, rot=False)[0]

    return _chunked(one, c)


@cache
def _gauss_legendre(panels: int, nodes: int):
    x, w = np.polynomial.legendre.leggauss(nodes)
    edges = np.linspace(0.0, 1.0, panels + 1)
    t = ((x[None, :] + 1.0) * 0.5 * np.diff(edges)[:, None] + edges[:-1, None]).ravel()
    wt = (w[None, :] * 0.5 * np.diff(edges)[:, None]).ravel()
    return t, wt


def _ns_at(uv, t):
    """``(n(t), sigma(t))`` formed from ``u, v, u', v'`` at ``t`` (``uv`` broadcast against ``t``):
    near a root of ``w`` this loses ``eps M / |w|`` where the expanded quartic of ``sigma`` would
    lose ``eps M^2 / |w|^2`` (``M`` the largest coefficient)."""
    u, v, du, dv = preimage_at(uv, t)
    return u * dv - du * v, u * u + v * v


def bending_energy_poly(uv, roots, panels: int, nodes: int, small: bool = False):
    """int_0^1 4 n^2 / sigma^3 dt by Gauss-Legendre in the rational Cauchy variable of each w-root;
    ``uv`` the power basis of ``u, v`` (normalised: :func:`normalised_preimage`), ``roots`` from
    :func:`preimage_roots`.  The integrand is formed from ``w(t)`` and ``w'(t)`` (:func:`_ns_at`).

    The node loop is a ``fori_loop`` over batch-shaped accumulators: XLA then fuses each node into
    one pass instead of materialising ``batch x nodes`` intermediates.  With
    ``small`` (a few curves) the nodes sit on a trailing axis instead and are summed at once: no
    loop, whose fixed cost per node would exceed the arithmetic.
    """
    dtype = uv[0][0].dtype
    u, wu = _gauss_legendre(panels, nodes)
    u = jnp.asarray(u, dtype)
    wu = jnp.asarray(4.0 * wu, dtype)
    # |Im z| is floored where the map's x would round to +-1 (and 1 - x^2 to 0); such a branch is
    # a cusp to rounding (:func:`near_cusp`), whose energy is reported as +inf by the callers
    floor = float(_ENERGY_IM_FLOOR * np.finfo(dtype).eps)
    roots = [(re, jnp.maximum(im, floor)) for re, im in roots]
    total = jnp.zeros(uv[0][0].shape, dtype)
    for lo, hi, re, im in _energy_pieces(roots):
        piece = computed_once(_cauchy_piece(re, im, lo, hi))
        dx = piece[1]
        if small:
            ex = tuple(a[..., None] for a in piece)
            t, dtdx = _cauchy_node(re[..., None], im[..., None], ex, u)
            nv, sv = _ns_at(tuple(tuple(k[..., None] for k in p) for p in uv), t)
            f = jnp.where(sv > 0, nv * nv / (sv * sv * sv), jnp.inf)
            total = total + jnp.where(dx != 0, jnp.sum(wu * f * dtdx, axis=-1) * dx, 0.0)
            continue

        def body(k, acc, re=re, im=im, piece=piece, dx=dx):
            t, dtdx = _cauchy_node(re, im, piece, u[k])
            nv, sv = _ns_at(uv, t)
            f = jnp.where(sv > 0, nv * nv / (sv * sv * sv), jnp.inf)
            # an empty piece (dx = 0) contributes nothing, even where the integrand is infinite
            return acc + jnp.where(dx != 0, wu[k] * f * (dtdx * dx), 0.0)

        total = jax.lax.fori_loop(0, u.shape[0], body, total)
    # inf * 0 at an exact cusp is the only way to a NaN here; the energy of a cusp is +inf
    return jnp.where(jnp.isnan(total), jnp.inf, total)


@_takes_curve
@partial(jax.jit, static_argnames=("panels", "nodes"))
def bending_energy(c: PHQuintic, panels: int | None = None, nodes: int | None = None) -> jax.Array:
    r"""Bending energy :math:`E = \int \kappa^2 ds = \int_0^1 \kappa^2 \sigma dt = \int_0^1 4 n^2/\sigma^3 dt`.

    Paper eq. (17).  Farouki's partial-fraction closed form (CAGD 13(3), 1996) is unstable for
    nearly straight data, so the rational integrand is integrated numerically.  Its poles are
    the roots z of w(t) and their conjugates, and near a root close to [0, 1] the integrand is a
    sharp peak of width |Im z|.  [0, 1] is therefore cut between the real parts of the two roots
    and each piece is integrated by Gauss-Legendre (``panels`` x ``nodes``, static) in the
    variable x of t = Re z + |Im z| x/(1 - x^2), a rational map that flattens the peak of its
    root (like the Cauchy substitution t = Re z + |Im z| tan(phi), without transcendentals).
    Computed on the normalised preimage (:func:`normalised_preimage`): scale-free in both dtypes.
    ``+inf`` at a (near-)cusp (:func:`near_cusp`, tolerance :data:`CUSP_TOLERANCE`, or where the
    certified curvature bound is infinite: :func:`max_curvature`) and for invalid curves.
    Accuracy of the default rule against adaptive quadrature: ``docs/geometry.md``.
    """
    iterations, panels, nodes, tol = _settings(c.dtype, None, panels, nodes)

    def one(uv, valid):
        return preimage_measures(uv, valid, iterations, panels, nodes, tol, kmax=False, rot=False)[1]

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


@_takes_curve
@jax.jit
def rotation_index(c: PHQuintic) -> jax.Array:
    r"""Absolute rotation index :math:`R_{abs} = \frac{1}{2\pi}\int |\kappa| ds`, in closed form.

    The tangent angle is ``theta = 2 arg w(t)`` and ``d(arg w)/dt = n/sigma``, so between the
    (at most two) real roots of the quadratic ``n`` in ``(0, 1)`` the angle is monotone and its
    exact change follows from ``w`` at the knots.  Farouki & Neff pick the interpolant that
    minimises this quantity.  Finite through a cusp (the tangent reverses there).
    """
    uvn, _ = normalised_preimage(power_coefficients(c))
    n, _ = curvature_polynomials(uvn)
    return _inf_if_invalid(c, _rotation(uvn, n))


def preimage_measures(uv, valid, iterations, panels, nodes, tol=None, small=False, kmax=True, energy=True,
                      rot=True):
    """``(max |kappa|, energy, rotation index)`` of the curves with power basis ``uv`` (entries not
    asked for are None), on the normalised preimage (:func:`normalised_preimage`) and scaled back;
    ``+inf`` where not ``valid`` and, for the curvature and the energy, at a cusp (:func:`near_cusp`
    with ``tol``, default :data:`CUSP_TOLERANCE` of the dtype).  The one place the measures'
    kernels are composed: :func:`metrics`, :func:`max_curvature`, :func:`bending_energy` and the
    re-planner's fitness call it.  ``small``: energy nodes summed at once (no loop) and the root
    chain's intervals packed (:func:`stationary_points`).  ``kmax="lower"``: the curvature entry is
    :func:`abs_curvature_lower_bound` instead of the certified maximum (no root chain)."""
    if tol is None:
        tol = CUSP_TOLERANCE[uv[0][0].dtype.itemsize >= 8]
    uvn, inv_m2 = normalised_preimage(uv)
    n, s = curvature_polynomials(uvn)
    bad = ~valid | near_cusp(uvn, tol)
    out = [None, None, None]
    lower = abs_curvature_lower_bound(uvn) if (kmax or energy) else None
    if kmax:
        k = lower if kmax == "lower" else jnp.maximum(lower, _chain_bound(uvn, n, s, iterations, small))
        out[0] = jnp.where(bad, jnp.inf, k * inv_m2)
    if energy:
        e = bending_energy_poly(uvn, preimage_roots(uvn), panels, nodes, small=small) * inv_m2
        # +inf also where w vanishes within its own rounding at an end or at a root's real part:
        # a cusp to working precision just outside the tolerance
        out[1] = jnp.where(bad | jnp.isinf(lower), jnp.inf, e)
    if rot:
        out[2] = jnp.where(valid, _rotation(uvn, n), jnp.inf)
    return tuple(out)


@_takes_curve
@partial(jax.jit, static_argnames=("iterations", "panels", "nodes", "small"))
def metrics(
    c: PHQuintic,
    iterations: int | None = None,
    panels: int | None = None,
    nodes: int | None = None,
    small: bool = False,
) -> CurveMetrics:
    """Length, max |curvature|, bending energy and rotation index in one fused pass.

    Settings as for :func:`max_curvature` and :func:`bending_energy` (defaults by dtype).
    ``small`` evaluates the same measures with the root chain's intervals packed into one array
    per Laguerre step and the Gauss nodes summed at once: faster for a few curves per call (at
    most :data:`SMALL_BATCH`), where the count of kernels per loop step dominates.
    """
    iterations, panels, nodes, tol = _settings(c.dtype, iterations, panels, nodes)
    def one(uv, valid):
        return preimage_measures(uv, valid, iterations, panels, nodes, tol, small=small)

    kmax, energy, rot = _chunked(one, c)
    return CurveMetrics(arc_length(c), kmax, energy, rot, c.valid)


#: Curves per block of :func:`max_curvature_where`'s gathered evaluation.
MASKED_BLOCK = 8192


@_takes_curve
@partial(jax.jit, static_argnames=("iterations",))
def max_curvature_where(c: PHQuintic, mask, iterations: int | None = None) -> jax.Array:
    """:func:`max_curvature` where ``mask`` (broadcast to the curves' batch shape), ``+inf``
    elsewhere, at a cost that follows the number of masked curves: they are gathered into blocks
    of :data:`MASKED_BLOCK` and only those blocks run the root chain (pooled over a ``vmap``).
    The masked values equal :func:`max_curvature`'s bit for bit.  ``phjax.objective``'s screened
    fitness asks it only for the branches that :func:`screening_metrics` cannot settle."""
    iterations, panels, nodes, tol = _settings(c.dtype, iterations)
    shape = c.batch_shape
    size = math.prod(shape)
    tree = (jax.tree.map(lambda a: a.reshape(size), power_coefficients(c)), c.valid.reshape(size))
    mask = jnp.broadcast_to(jnp.asarray(mask, bool), shape).reshape(size)

    def one(uv, valid):
        return preimage_measures(uv, valid, iterations, panels, nodes, tol, energy=False, rot=False)[0]

    return _masked_flat_map(one, MASKED_BLOCK, jnp.inf)(tree, mask).reshape(shape)


@_takes_curve
@partial(jax.jit, static_argnames=("panels", "nodes"))
def screening_metrics(c: PHQuintic, panels: int | None = None, nodes: int | None = None) -> CurveMetrics:
    """:func:`metrics` without the root chain: ``max_curvature`` is the iteration-free
    :func:`abs_curvature_lower_bound` (end points and the real parts of the roots of ``w``;
    ``+inf`` at a cusp or an invalid curve, as the certified maximum), never above the certified
    maximum; length, energy and rotation index are :func:`metrics`' own, bit for bit.  With
    :func:`max_curvature_where` for the curves it cannot settle, a feasibility test costs the
    root chain only where the answer is in doubt."""
    iterations, panels, nodes, tol = _settings(c.dtype, None, panels, nodes)

    def one(uv, valid):
        return preimage_measures(uv, valid, iterations, panels, nodes, tol, kmax="lower")

    kmax, energy, rot = _chunked(one, c)
    return CurveMetrics(arc_length(c), kmax, energy, rot, c.valid)


def _metrics_small(c: PHQuintic):
    """``metrics(c, small=True)``."""
    return metrics(c, small=True)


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

    Its derivative is the analytic ``d sqrt(z) = dz / (2 sqrt(z))`` (a custom JVP: differentiating
    through ``hypot`` gives the same values with a far larger program, e.g. in the planner's
    end-curvature projection).
    """
    return _sqrt_parts(x, y)


@csqrt_parts.defjvp
def _csqrt_parts_jvp(primals, tangents):
    re, im = csqrt_parts(*primals)
    dx, dy = tangents
    den = 2.0 * (re * re + im * im)  # 2 |sqrt z|^2 = 2 |z|: zero only at z = 0 (no derivative)
    return (re, im), ((dx * re + dy * im) / den, (dy * re - dx * im) / den)


def hermite_branch_parts(start, goal, eps1, extra: int = 0, branch=None):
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
      branch: None (all four branches), or an integer index into :data:`BRANCHES` (traced or
        not): that branch alone, on a branch axis of length 1.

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
    if branch is not None:
        s2, s1 = s2[branch, None], s1[branch, None]
    cs, sn = jnp.cos(ts), jnp.sin(ts)
    d1x, d1y = 5.0 * e1 * jnp.cos(tf), 5.0 * e1 * jnp.sin(tf)
    w2x, w2y = csqrt_parts(d1x, d1y)
    w2x, w2y = s2 * w2x, s2 * w2y
    base_ok = (jnp.isfinite(sx) & jnp.isfinite(sy) & jnp.isfinite(gx) & jnp.isfinite(gy) & jnp.isfinite(ts)
               & jnp.isfinite(tf) & ((sx != gx) | (sy != gy)) & (e1 > 0) & jnp.isfinite(e1))
    cx = 120.0 * (gx - sx) - 15.0 * d1x
    cy = 120.0 * (gy - sy) - 15.0 * d1y
    cs, sn, w2x, w2y, cx, cy, base_ok = computed_once((cs, sn, w2x, w2y, cx, cy, base_ok))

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
