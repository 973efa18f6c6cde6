r"""Circular obstacles: exact clearance of PH paths, closest approach, collision cones.

An obstacle is a disc of radius ``R_o`` whose centre moves with constant velocity ``v_o``
(``v_o = 0`` for a static one): ``c(tau) = c_0 + v_o tau``.  The UAV flies a PH quintic ``r(t)``
at constant speed ``V``, so it is at parameter ``t`` at time ``tau(t) = tau_0 + s(t)/V`` where
``s(t)`` is the cumulative arc length, a *quintic polynomial* (Farouki 2008 eq. 17.15).  Hence the
UAV-to-centre offset along the flight,

.. math::  q(t) = r(t) - c_0 - v_o\,(\tau_0 + s(t)/V),

is itself a planar quintic in ``t`` with Bezier control points
``Q_k = P_k - c_0 - v_o (tau_0 + s_k / V)`` (``P_k`` the curve's control points, ``s_k`` the
Bernstein coefficients of ``s``), and the squared distance ``D(t) = |q(t)|^2`` is a degree-10
polynomial.  Its minimum over ``[0, 1]`` is found the way :func:`phjax.ph.max_curvature` finds
the curvature peak: uniform samples bracket the smallest local minima (``D'`` has degree 9, so at
most five interior minima), then a bracketed Newton iteration on ``q . q' = D'/2`` refines each
to rounding level.  This is the paper's constraint 3 (clearance ``>= R_o + R_s``) checked on the
whole curve, not at a few samples; for a static obstacle ``v_o = 0`` and ``q = r - c_0``.

Velocity-obstacle tools (closest point of approach, collision cone, the smallest heading change
that leaves the cone) work on straight-line extrapolations of the current velocities, as the
paper's "obstacle avoidance principle of velocity" does (sec. 2.4 and simulation 2).

All functions are pure, ``jit``/``vmap``-safe and broadcast leading batch axes.  An invalid curve
(``valid=False``) has clearance ``-inf``, so any clearance constraint rejects it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from phjax import _validate as V
from phjax import ph
from phjax._entry import entry_point

__all__ = [
    "Obstacle",
    "obstacle",
    "Approach",
    "position_at",
    "clearance",
    "min_clearance",
    "min_flight_clearance",
    "flight_arrays",
    "static_arrays",
    "closest_approach",
    "first_within",
    "cpa",
    "collision_cone",
    "avoidance_turns",
    "offset_polynomial",
    "min_distance",
    "DEFAULT_CLEARANCE_SAMPLES",
]

#: Uniform intervals used to bracket the minima of the squared distance.
DEFAULT_CLEARANCE_SAMPLES = 32


class Obstacle(NamedTuple):
    """A (batch of) circular obstacle(s) moving with constant velocity.

    Attributes:
      center: ``(..., 2)`` centre position at time 0 (the flight's time origin).
      radius: ``(...)`` radius ``R_o`` (>= 0).
      velocity: ``(..., 2)`` constant velocity ``v_o``; zeros for a static obstacle.
    """

    center: jax.Array
    radius: jax.Array
    velocity: jax.Array


def obstacle(center, radius, velocity=(0.0, 0.0), dtype=None) -> Obstacle:
    """Checked constructor for :class:`Obstacle`; ``ValueError`` naming a bad field.

    Args:
      center: ``(..., 2)`` centre at time 0.
      radius: ``(...)`` radius, non-negative and finite.
      velocity: ``(..., 2)`` velocity (default static).
    """
    center = V.as_float_host("obstacle.center", center, dtype)
    dtype = center.dtype
    radius = V.as_float_host("obstacle.radius", radius, dtype)
    velocity = V.as_float_host("obstacle.velocity", velocity, dtype)
    V.check_trailing("obstacle.center", center, 2)
    V.check_trailing("obstacle.velocity", velocity, 2)
    V.check_finite("obstacle.center", center)
    V.check_finite("obstacle.velocity", velocity)
    V.check_nonnegative("obstacle.radius", radius)
    shape = V.check_broadcast({"obstacle.center": center.shape[:-1], "obstacle.radius": radius.shape,
                               "obstacle.velocity": velocity.shape[:-1]})  # fmt: skip
    return Obstacle(
        jnp.broadcast_to(center, shape + (2,)),
        jnp.broadcast_to(radius, shape),
        jnp.broadcast_to(velocity, shape + (2,)),
    )


def position_at(obs: Obstacle, time) -> jax.Array:
    """Centre ``c_0 + v_o tau`` at ``time`` (broadcast against the obstacle batch), ``(..., 2)``."""
    time = jnp.asarray(time, obs.center.dtype)
    return obs.center + obs.velocity * time[..., None]


class Approach(NamedTuple):
    """Closest approach of a flown curve to an obstacle (each field broadcast batch shape).

    Attributes:
      clearance: ``min_t |q(t)| - R_o`` (``-inf`` for an invalid curve).
      distance: ``min_t |q(t)|``, the centre distance at closest approach.
      t: curve parameter of the closest approach.
      time: flight time ``tau_0 + s(t)/V`` of the closest approach.
    """

    clearance: jax.Array
    distance: jax.Array
    t: jax.Array
    time: jax.Array


# ---------------------------------------------------------------------------------------------
# polynomial machinery


def _bernstein_to_power_matrix(n: int) -> np.ndarray:
    """Matrix M turning Bernstein into power coefficients: a_m = sum_k M[k, m] b_k."""
    m = np.zeros((n + 1, n + 1))
    for k in range(n + 1):
        for j in range(n - k + 1):
            m[k, k + j] = math.comb(n, k) * math.comb(n - k, j) * (-1.0) ** j
    return m


_M5 = _bernstein_to_power_matrix(5)


def _offset_control_points(curves: ph.PHQuintic, center, velocity, speed, time0):
    """Bezier control points ``(..., 6, 2)`` of ``q(t) = r(t) - c0 - v (tau0 + s(t)/V)``."""
    pts = ph.control_points(curves)  # batch + (6, 2); NaN if invalid
    sk = ph.cumulative_length_coefficients(curves)  # batch + (6,)
    center = jnp.asarray(center, curves.dtype)
    velocity = jnp.asarray(velocity, curves.dtype)
    speed = jnp.asarray(speed, curves.dtype)
    time0 = jnp.asarray(time0, curves.dtype)
    tau = time0[..., None] + sk / speed[..., None]  # (..., 6) time at which each s_k is reached
    return pts - center[..., None, :] - velocity[..., None, :] * tau[..., :, None]


def _bezier(q, t):
    """Evaluate Bezier control points q (..., 6, 2) at t (..., k) -> (..., k, 2), stably."""
    basis = ph.bernstein(5, t)  # (..., k, 6)
    return jnp.einsum("...kj,...jd->...kd", basis, q)


def offset_polynomial(curves: ph.PHQuintic, center, velocity, speed=1.0, time0=0.0):
    r"""Ascending power coefficients ``(qx, qy)`` (two 6-tuples) of the UAV-to-centre offset
    ``q(t) = r(t) - c_0 - v_o (tau_0 + s(t)/V)`` (module docstring), batch ``curves``' broadcast with
    the other arguments'.  ``v_o = 0`` gives ``r(t) - c_0``.  NaN for an invalid curve."""
    return _power_parts(_offset_control_points(curves, center, velocity, speed, time0))


def _power_parts(q):
    """Bezier control points ``(..., 6, 2)`` -> ascending power coefficients ``(qx, qy)``."""
    a = jnp.einsum("km,...kd->...md", jnp.asarray(_M5, q.dtype), q)
    return tuple(a[..., m, 0] for m in range(6)), tuple(a[..., m, 1] for m in range(6))


def min_distance(qx, qy, samples: int = DEFAULT_CLEARANCE_SAMPLES, minima: int = 3, iterations: int = 12,
                 bracketed: bool = True, points=None):
    r"""Minimum over ``t in [0, 1]`` of ``|q(t)|`` for a planar polynomial ``q = (qx, qy)``.

    The one minimum-distance primitive: with ``q`` from :func:`offset_polynomial` it is the
    distance between a curve and a point moving linearly in flight time (static for ``v_o = 0``);
    any polynomial ``q`` works (e.g. the difference of two flown curves).  ``D = |q|^2`` is sampled
    at ``samples + 1`` uniform ``t`` (Horner); then Newton on ``D'/2 = q . q'`` refines:

    * ``bracketed=True`` (exact, :func:`closest_approach`): the ``minima`` smallest sampled local
      minima, each in its bracket of one interval, by :func:`phjax.ph.bracketed_newton`
      (``iterations`` steps), compared with both end points: rounding-level accuracy (tests).
    * ``bracketed=False`` (the re-planner's fitness): ``iterations`` plain Newton steps from the
      smallest sample, each clipped to ``[0, 1]`` and kept only if it lowers ``D`` (``minima``
      unused); cheaper, exact to ~1e-6 m near a smooth minimum.

    Args:
      qx, qy: ascending power coefficients (tuples of arrays of one broadcast batch shape ``B``).
      samples, minima, iterations, bracketed: static.
      points: optional Bezier control points ``B + (6, 2)`` of the same ``q``
        (:func:`_offset_control_points`); with ``bracketed`` the samples and the final candidates
        are then evaluated in the Bernstein form, stabler than the power basis in float32.

    Returns:
      ``(distance, t)``, each of shape ``B``; NaN coefficients give ``distance = inf``.
    """
    dtype = jnp.result_type(*qx, *qy)
    tk = jnp.linspace(0.0, 1.0, samples + 1, dtype=dtype)
    if bracketed and points is not None:
        dk = jnp.sum(_bezier(points, jnp.broadcast_to(tk, points.shape[:-2] + tk.shape)) ** 2, axis=-1)
    else:
        ex = lambda p: tuple(jnp.asarray(c, dtype)[..., None] for c in p)  # noqa: E731
        xs, ys = ph.horner(ex(qx), tk), ph.horner(ex(qy), tk)
        dk = xs * xs + ys * ys
    dk = jnp.where(jnp.isnan(dk), jnp.inf, dk)
    dqx, dqy = ph.polynomial_derivative(qx), ph.polynomial_derivative(qy)
    d2qx, d2qy = ph.polynomial_derivative(dqx), ph.polynomial_derivative(dqy)

    def dist2(t):
        x, y = ph.horner(qx, t), ph.horner(qy, t)
        return x * x + y * y

    def fn(t):  # D'/2 and D''/2
        x, y = ph.horner(qx, t), ph.horner(qy, t)
        x1, y1 = ph.horner(dqx, t), ph.horner(dqy, t)
        x2, y2 = ph.horner(d2qx, t), ph.horner(d2qy, t)
        return x * x1 + y * y1, x1 * x1 + y1 * y1 + x * x2 + y * y2

    if not bracketed:
        j = jnp.argmin(dk, axis=-1)
        dmin = jnp.min(dk, axis=-1)
        t = j.astype(dtype) / samples

        def newton(_, state):
            t, dmin, tmin = state
            g, dg = fn(t)
            t = jnp.clip(t - jnp.where(dg > 0, g / jnp.where(dg > 0, dg, 1.0), 0.0), 0.0, 1.0)
            d = dist2(t)
            return t, jnp.minimum(dmin, d), jnp.where(d < dmin, t, tmin)

        _, dmin, tmin = jax.lax.fori_loop(0, iterations, newton, (t, dmin, t))
        return jnp.sqrt(dmin), tmin
    pad = jnp.full(dk.shape[:-1] + (1,), jnp.inf, dtype)
    left = jnp.concatenate([pad, dk[..., :-1]], axis=-1)
    right = jnp.concatenate([dk[..., 1:], pad], axis=-1)
    score = jnp.where((dk <= left) & (dk <= right), -dk, -jnp.inf)
    _, idx = jax.lax.top_k(score, minima)
    h = 1.0 / samples
    t = idx.astype(dtype) * h
    lo, hi = jnp.clip(t - h, 0.0, 1.0), jnp.clip(t + h, 0.0, 1.0)
    ex_m = lambda p: tuple(c[..., None] for c in p)  # noqa: E731
    qx_m, qy_m, dqx_m, dqy_m, d2qx_m, d2qy_m = map(ex_m, (qx, qy, dqx, dqy, d2qx, d2qy))

    def fn_m(t):
        x, y = ph.horner(qx_m, t), ph.horner(qy_m, t)
        x1, y1 = ph.horner(dqx_m, t), ph.horner(dqy_m, t)
        x2, y2 = ph.horner(d2qx_m, t), ph.horner(d2qy_m, t)
        return x * x1 + y * y1, (x1 * x1 + x * x2) + (y1 * y1 + y * y2)

    t = ph.bracketed_newton(fn_m, t, lo, hi, iterations)
    ends = jnp.broadcast_to(jnp.asarray([0.0, 1.0], dtype), t.shape[:-1] + (2,))
    cand_t = jnp.concatenate([t, ends], axis=-1)
    if points is not None:
        cand_d = jnp.sum(_bezier(points, cand_t) ** 2, axis=-1)
    else:
        x, y = ph.horner(qx_m, cand_t), ph.horner(qy_m, cand_t)
        cand_d = x * x + y * y
    cand_d = jnp.where(jnp.isnan(cand_d), jnp.inf, cand_d)
    j = jnp.argmin(cand_d, axis=-1)[..., None]
    dmin = jnp.take_along_axis(cand_d, j, -1)[..., 0]
    tmin = jnp.take_along_axis(cand_t, j, -1)[..., 0]
    return jnp.sqrt(dmin), tmin


def _s_at(c: ph.PHQuintic, t):
    """Cumulative arc length s(t) with t of the curves' batch shape (elementwise, not outer)."""
    return jnp.sum(ph.cumulative_length_coefficients(c) * ph.bernstein(5, t), axis=-1)


def _broadcast_curves(curves: ph.PHQuintic, shape) -> ph.PHQuintic:
    return ph.PHQuintic(
        jnp.broadcast_to(curves.p0, shape + (2,)),
        jnp.broadcast_to(curves.w0, shape + (2,)),
        jnp.broadcast_to(curves.w1, shape + (2,)),
        jnp.broadcast_to(curves.w2, shape + (2,)),
        jnp.broadcast_to(curves.valid, shape),
    )


@entry_point(static_argnames=("samples",))
def closest_approach(
    curves: ph.PHQuintic,
    obs: Obstacle,
    speed=1.0,
    time0=0.0,
    samples: int = DEFAULT_CLEARANCE_SAMPLES,
) -> Approach:
    r"""Exact closest approach of a UAV flying ``curves`` at ``speed`` to (moving) obstacles.

    The offset ``q(t) = r(t) - c_0 - v_o (\tau_0 + s(t)/V)`` is a quintic (module docstring), so
    ``min_t |q(t)|`` is the minimum of a degree-10 polynomial, bracketed by ``samples`` uniform
    intervals and refined by Newton on ``q . q' = 0``.  Agrees with dense sampling plus
    polishing to ~1e-9 relative in float64 (tests).

    Args:
      curves: PH quintic(s), batch shape ``B``.
      obs: :class:`Obstacle` with batch shape ``B'``; ``B`` and ``B'`` broadcast.
      speed: UAV speed ``V`` (> 0), broadcastable.  Irrelevant for static obstacles.
      time0: flight time ``tau_0`` at which the UAV is at ``r(0)`` (obstacle clock origin is 0).
      samples: uniform bracketing intervals (static).

    Returns:
      :class:`Approach` with the broadcast batch shape.
    """
    dtype = curves.dtype
    shape = jnp.broadcast_shapes(
        curves.batch_shape, obs.center.shape[:-1], obs.radius.shape, obs.velocity.shape[:-1],
        jnp.shape(speed), jnp.shape(time0),
    )
    c = _broadcast_curves(curves, shape)
    center = jnp.broadcast_to(jnp.asarray(obs.center, dtype), shape + (2,))
    velocity = jnp.broadcast_to(jnp.asarray(obs.velocity, dtype), shape + (2,))
    radius = jnp.broadcast_to(jnp.asarray(obs.radius, dtype), shape)
    speed = jnp.broadcast_to(jnp.asarray(speed, dtype), shape)
    time0 = jnp.broadcast_to(jnp.asarray(time0, dtype), shape)
    q = _offset_control_points(c, center, velocity, speed, time0)
    dist, t = min_distance(*_power_parts(q), samples, points=q)
    time = time0 + _s_at(c, t) / speed
    bad = ~c.valid
    return Approach(
        jnp.where(bad, -jnp.inf, dist - radius),
        jnp.where(bad, -jnp.inf, dist),
        jnp.where(bad, jnp.nan, t),
        jnp.where(bad, jnp.nan, time),
    )


@entry_point(static_argnames=("samples",))
def clearance(curves: ph.PHQuintic, centers, radii, samples: int = DEFAULT_CLEARANCE_SAMPLES):
    r"""Clearance of curves from static circles: :math:`\min_{t\in[0,1]} |r(t) - c| - R`.

    Paper constraint 3 requires ``clearance >= R_s`` (the safety radius) along the whole path.
    ``|r(t) - c|^2`` is a degree-10 polynomial: samples bracket its minima and Newton refines
    them (exact to rounding; ~1e-9 relative in float64 against dense sampling, tests).

    Args:
      curves: PH quintic(s), batch shape ``B``.
      centers: ``(..., 2)`` circle centres, batch ``B'`` broadcasting with ``B``.
      radii: ``(...)`` radii, broadcasting likewise.
      samples: uniform bracketing intervals (static).

    Returns:
      Clearance, broadcast batch shape; ``-inf`` for invalid curves.  Negative inside a circle.

    Example: ``clearance(curves[..., None], centers (K, 2), radii (K,))`` gives ``B + (K,)``.
    """
    dtype = curves.dtype
    centers = jnp.asarray(centers, dtype)
    radii = jnp.asarray(radii, dtype)
    obs = Obstacle(centers, radii, jnp.zeros_like(centers))
    return closest_approach(curves, obs, 1.0, 0.0, samples).clearance


def min_flight_clearance(curves: ph.PHQuintic, obs: Obstacle, speed=1.0, time0=0.0,
                         samples: int = DEFAULT_CLEARANCE_SAMPLES):  # fmt: skip
    """Smallest clearance over ``K`` (moving) obstacles of a UAV flying ``curves`` at ``speed``: shape ``B``.

    ``obs`` holds ``K`` circles on its last batch axis (``center (..., K, 2)``, ``radius (..., K)``,
    ``velocity (..., K, 2)``); each is measured at the UAV's own flight time by
    :func:`closest_approach`, whose leading axes broadcast with the curves' batch ``B`` (as do
    ``speed`` and ``time0``); a ``center`` of shape ``(2,)`` is one circle.  ``K = 0`` gives
    ``+inf`` (nothing to hit).
    """
    center = jnp.asarray(obs.center, curves.dtype)
    if center.ndim == 1:  # one circle
        center = center[None]
        obs = Obstacle(center, jnp.reshape(obs.radius, (1,)), jnp.reshape(obs.velocity, (1, 2)))
    if center.shape[-2] == 0:
        shape = jnp.broadcast_shapes(curves.batch_shape, center.shape[:-2], jnp.shape(speed), jnp.shape(time0))
        return jnp.full(shape, jnp.inf, curves.dtype)
    nb = len(curves.batch_shape)
    c = jax.tree.map(lambda a: a[..., None, :] if a.ndim > nb else a[..., None], curves)
    speed = jnp.asarray(speed, curves.dtype)[..., None]
    time0 = jnp.asarray(time0, curves.dtype)[..., None]
    return jnp.min(closest_approach(c, obs, speed, time0, samples).clearance, axis=-1)


def min_clearance(curves: ph.PHQuintic, centers, radii, samples: int = DEFAULT_CLEARANCE_SAMPLES):
    """Smallest clearance over ``K`` static circles ``centers (K, 2)``, ``radii (K,)``: shape ``B``.

    :func:`min_flight_clearance` with zero velocities; ``K = 0`` gives ``+inf`` (nothing to hit).
    """
    centers = jnp.asarray(centers, curves.dtype)
    radii = jnp.asarray(radii, curves.dtype)
    return min_flight_clearance(curves, Obstacle(centers, radii, jnp.zeros_like(centers)), 1.0, 0.0, samples)


def flight_arrays(obs, dtype=None, name: str = "obstacles"):
    """The checked ``(centers, radii, velocities)`` of ``K`` (moving) obstacles, for planners that
    take them as data.

    ``obs`` is an :class:`Obstacle` of ``K`` circles: ``center`` ``(..., K, 2)`` (or ``(2,)``: one
    circle), ``radius`` ``(..., K)`` (or ``()``, the same for all) and ``velocity``
    ``(..., K, 2)`` (or ``(2,)``, the same for all); leading axes are a batch of obstacle sets.  A
    ``ValueError`` names ``<name>.center``, ``<name>.radius`` or ``<name>.velocity`` for a wrong
    type or shape, a NaN or infinite entry or a negative radius.  Value checks run on concrete
    input.

    Returns:
      ``(centers, radii, velocities)`` of shapes ``S + (K, 2)``, ``S + (K,)``, ``S + (K, 2)``.
    """
    if not isinstance(obs, Obstacle):
        raise ValueError(f"{name} must be a phjax.Obstacle (phjax.obstacles.obstacle(center, radius)), "
                         f"got {type(obs).__name__}")  # fmt: skip
    centers = V.as_float_host(f"{name}.center", obs.center, dtype)
    dtype = centers.dtype
    radii = V.as_float_host(f"{name}.radius", obs.radius, dtype)
    velocity = V.as_float_host(f"{name}.velocity", obs.velocity, dtype)
    V.check_trailing(f"{name}.center", centers, 2)
    V.check_trailing(f"{name}.velocity", velocity, 2)
    if centers.ndim == 1:  # one circle
        centers = centers[None]
    k = centers.shape[-2]
    shapes = {f"{name}.center": centers.shape[:-1], f"{name}.radius": radii.shape,
              f"{name}.velocity": velocity.shape[:-1]}  # fmt: skip
    for field, got in list(shapes.items())[1:]:
        try:
            shape = tuple(np.broadcast_shapes(centers.shape[:-1], got))
        except ValueError:
            shape = None
        if shape is None or shape[-1:] != (k,):
            written = tuple(got) + ((2,) if field.endswith("velocity") else ())
            tail = "(..., {k}, 2) or (2,)" if field.endswith("velocity") else "(..., {k}) or ()"
            raise ValueError(f"{field} must have shape {tail.format(k=k)} to match {name}.center of shape "
                             f"{tuple(np.shape(obs.center))}, got shape {written}")  # fmt: skip
    shape = tuple(np.broadcast_shapes(*shapes.values()))
    V.check_finite(f"{name}.center", centers)
    V.check_finite(f"{name}.velocity", velocity)
    V.check_nonnegative(f"{name}.radius", radii)
    xp = np if all(isinstance(x, np.ndarray) for x in (centers, radii, velocity)) else jnp
    return (xp.broadcast_to(centers, shape + (2,)), xp.broadcast_to(radii, shape),
            xp.broadcast_to(velocity, shape + (2,)))  # fmt: skip


def static_arrays(obs, dtype=None, name: str = "obstacles"):
    """The checked ``(centers, radii)`` of static obstacles, for planners that take them as data.

    :func:`flight_arrays` (shapes, values and the ``ValueError`` naming ``<name>.center``,
    ``<name>.radius`` or ``<name>.velocity``), and a non-zero velocity is refused too (a static
    planner has no time model).  Value checks run on concrete input.

    Returns:
      ``(centers, radii)`` of shapes ``S + (K, 2)`` and ``S + (K,)``, ``S`` the obstacle batch.
    """
    centers, radii, velocity = flight_arrays(obs, dtype, name)
    if V.is_concrete(velocity) and np.any(np.asarray(velocity) != 0):
        raise ValueError(f"{name}.velocity must be zero (planning obstacles are static; the planner has no "
                         f"time model), got {V._describe(velocity)}")  # fmt: skip
    return centers, radii


@entry_point(static_argnames=("samples", "iterations"))
def first_within(
    curves: ph.PHQuintic,
    obs: Obstacle,
    distance,
    speed=1.0,
    time0=0.0,
    samples: int = 64,
    iterations: int = 40,
):
    """Sensor model: first parameter at which the centre distance ``|q(t)|`` drops to ``distance``.

    Detection happens when the obstacle centre comes within the detect distance ``S_t``.  The
    first sample inside brackets the crossing (or, if the distance dips between samples, the
    exact closest approach does) and bisection refines it.

    Returns:
      ``(found, t, time)``: ``found`` False when the obstacle never comes within ``distance``
      (then ``t = 1`` and ``time`` is the arrival time); ``t = 0`` when it already is at ``r(0)``.
    """
    dtype = curves.dtype
    shape = jnp.broadcast_shapes(
        curves.batch_shape, obs.center.shape[:-1], obs.velocity.shape[:-1], jnp.shape(distance),
        jnp.shape(speed), jnp.shape(time0),
    )
    c = _broadcast_curves(curves, shape)
    center = jnp.broadcast_to(jnp.asarray(obs.center, dtype), shape + (2,))
    velocity = jnp.broadcast_to(jnp.asarray(obs.velocity, dtype), shape + (2,))
    speed_b = jnp.broadcast_to(jnp.asarray(speed, dtype), shape)
    time0_b = jnp.broadcast_to(jnp.asarray(time0, dtype), shape)
    dist2 = jnp.broadcast_to(jnp.asarray(distance, dtype), shape) ** 2
    q = _offset_control_points(c, center, velocity, speed_b, time0_b)
    tk = jnp.broadcast_to(jnp.linspace(0.0, 1.0, samples + 1, dtype=dtype), shape + (samples + 1,))
    dk = jnp.sum(_bezier(q, tk) ** 2, axis=-1)
    inside = dk <= dist2[..., None]
    any_sample = jnp.any(inside, axis=-1)
    k = jnp.argmax(inside, axis=-1)
    dmin, tmin = min_distance(*_power_parts(q), points=q)
    found = any_sample | (dmin * dmin <= dist2)
    hi = jnp.where(any_sample, k.astype(dtype) / samples, tmin)
    lo_dip = jnp.floor(tmin * samples) / samples
    lo = jnp.where(any_sample, jnp.maximum(k - 1, 0).astype(dtype) / samples, lo_dip)
    lo = jnp.minimum(lo, hi)

    def body(_, state):
        lo, hi = state
        mid = 0.5 * (lo + hi)
        dm = jnp.sum(_bezier(q, mid[..., None])[..., 0, :] ** 2, axis=-1)
        inn = dm <= dist2
        return jnp.where(inn, lo, mid), jnp.where(inn, mid, hi)

    lo, hi = jax.lax.fori_loop(0, iterations, body, (lo, hi))
    t = jnp.where(any_sample & (k == 0), 0.0, hi)
    t = jnp.where(found, t, 1.0)
    return found & c.valid, t, time0_b + _s_at(c, t) / speed_b


# ---------------------------------------------------------------------------------------------
# velocity obstacles


def cpa(p_uav, v_uav, p_obs, v_obs):
    r"""Closest point of approach of two constant-velocity points.

    With ``r = p_obs - p_uav`` and ``w = v_uav - v_obs``: ``t* = (r . w)/|w|^2`` and
    ``d_min = |r - w t*|``.  A collision is predicted when ``t* > 0`` and
    ``d_min < R_o + R_s``.  ``w = 0`` gives ``t* = 0`` and ``d_min = |r|``.

    Args:
      p_uav, v_uav, p_obs, v_obs: ``(..., 2)``.

    Returns:
      ``(t_star, d_min)`` with the broadcast batch shape.
    """
    r = p_obs - p_uav
    w = v_uav - v_obs
    ww = jnp.sum(w * w, axis=-1)
    ok = ww > 0
    t_star = jnp.where(ok, jnp.sum(r * w, axis=-1) / jnp.where(ok, ww, 1.0), 0.0)
    d_min = jnp.linalg.norm(r - w * t_star[..., None], axis=-1)
    return t_star, d_min


def collision_cone(p_uav, p_obs, radius):
    r"""Collision cone of a disc of ``radius`` (``R_o + R_s``) seen from ``p_uav``.

    Returns ``(los, half_angle)``: the line-of-sight angle ``atan2(r)`` and the half-angle
    ``asin(R/|r|)`` (``pi/2`` when the UAV is inside the disc).  A relative velocity ``w``
    whose direction is within ``half_angle`` of ``los`` leads to a conflict.
    """
    r = p_obs - p_uav
    dist = jnp.linalg.norm(r, axis=-1)
    los = jnp.arctan2(r[..., 1], r[..., 0])
    ratio = jnp.where(dist > 0, radius / jnp.where(dist > 0, dist, 1.0), jnp.inf)
    half = jnp.where(ratio < 1.0, jnp.arcsin(jnp.minimum(ratio, 1.0)), 0.5 * jnp.pi)
    return los, half


def _wrap(a):
    return (a + jnp.pi) % (2.0 * jnp.pi) - jnp.pi


def avoidance_turns(p_uav, heading, speed, p_obs, v_obs, radius):
    r"""Smallest counter-clockwise and clockwise heading changes that leave the collision cone.

    The UAV keeps its speed ``V`` and turns to heading ``phi``; its relative velocity
    ``w(phi) = V u(phi) - v_o`` lies on a cone edge ``e = rot(los, +-beta)`` when
    ``V u = v_o + lambda e`` with ``lambda >= 0``, i.e.
    ``lambda = -(v_o . e) + sqrt((v_o . e)^2 - |v_o|^2 + V^2)`` (one non-negative root when
    ``|v_o| < V``).  For ``|v_o| < V`` the direction of ``w`` turns monotonically with ``phi``, so
    the headings in conflict form one arc; its counter-clockwise end comes from the left edge
    (``+beta``) and its clockwise end from the right edge.

    Args:
      p_uav, p_obs, v_obs: ``(..., 2)``; heading, speed, radius: ``(...)`` (radius = ``R_o + R_s``).

    Returns:
      ``(alpha_ccw, alpha_cw, ok)``: ``alpha_ccw >= 0`` and ``alpha_cw <= 0`` (radians, turn
      relative to ``heading``); ``ok`` False when no heading at speed ``V`` leaves the cone
      (``|v_o| >= V``, or the UAV already inside the enlarged disc).  Where the current heading is
      already outside the cone both are 0.
    """
    los, beta = collision_cone(p_uav, p_obs, radius)
    vo2 = jnp.sum(v_obs * v_obs, axis=-1)
    out = []
    for sgn in (1.0, -1.0):
        ang = los + sgn * beta
        e = jnp.stack([jnp.cos(ang), jnp.sin(ang)], axis=-1)
        ve = jnp.sum(v_obs * e, axis=-1)
        disc = ve * ve - vo2 + speed * speed
        lam = -ve + jnp.sqrt(jnp.maximum(disc, 0.0))
        vel = v_obs + lam[..., None] * e
        out.append(jnp.arctan2(vel[..., 1], vel[..., 0]))
    phi_left, phi_right = out
    alpha_ccw = (phi_left - heading) % (2.0 * jnp.pi)
    alpha_cw = -((heading - phi_right) % (2.0 * jnp.pi))
    v_uav = speed[..., None] * jnp.stack([jnp.cos(heading), jnp.sin(heading)], axis=-1)
    w = v_uav - v_obs
    rel = _wrap(jnp.arctan2(w[..., 1], w[..., 0]) - los)
    in_cone = jnp.abs(rel) < beta
    ok = (vo2 < speed * speed) & (beta < 0.5 * jnp.pi)
    alpha_ccw = jnp.where(in_cone, alpha_ccw, 0.0)
    alpha_cw = jnp.where(in_cone, alpha_cw, 0.0)
    return alpha_ccw, alpha_cw, ok
