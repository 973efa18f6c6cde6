r"""Online re-planning around a moving obstacle (paper sec. 2.4, simulation 2).

The UAV flies its nominal PH path at constant speed ``V`` (:mod:`phjax.timing`).  When the
sensor sees the obstacle centre within the detect distance ``S_t``
(:func:`phjax.obstacles.first_within`), at the *detection point* ``p_d`` with heading
``theta_d`` and curvature ``kappa_d``:

1. **Prediction.**  Avoidance is needed when the velocity-obstacle test predicts a conflict —
   closest point of approach of the straight extrapolations with ``t* > 0`` and
   ``d_min < R_o + R_s`` (:func:`phjax.obstacles.cpa`) — *or* when the exact closest approach
   of the remaining nominal path to the moving obstacle is below ``R_s``
   (:func:`phjax.obstacles.closest_approach`; the straight extrapolation misses conflicts on a
   turning path).  An obstacle behind the UAV or moving away passes both tests.
2. **Turn angle.**  ``alpha`` is the smallest heading change that puts the relative velocity on
   the edge of the collision cone of half-angle ``asin((R_o + R_s)/|r|)``
   (:func:`phjax.obstacles.avoidance_turns`), counter-clockwise or clockwise.
3. **Interrupt point.**  Flying the new heading ``theta_a = theta_d + alpha`` the UAV passes the
   obstacle at the closest point of approach of the new relative motion, after
   ``t_c = r.w_a/|w_a|^2``; the interrupt point is ``p_I = p_d + V t_c (cos, sin)(theta_a)`` with
   heading ``theta_a`` there.
4. **Segments.**  A PH quintic from ``(p_d, theta_d)`` to ``(p_I, theta_a)`` and one from
   ``(p_I, theta_a)`` to the goal, optimised *jointly* by one EDA run (:func:`phjax.eda.minimize`)
   per candidate turn over the genes ``(g1, eps1_1, g2, eps1_2)`` (D = 4) under
   ``max|kappa| <= kappa_max`` and the moving- and static-obstacle clearance ``>= R_s`` (paper
   constraint 3, on the whole curve).  The tangent direction is continuous at each join by
   construction (the paper's requirement).  Inside the fitness the measures are vectorised
   (no loops over samples) on separate real/imaginary power-basis arrays (:func:`_fast_segment`):
   exact length, |kappa| on uniform samples (two largest local maxima) and the two near-cusp
   candidates refined by three Newton steps, energy by 2 x 8 Gauss-Legendre nodes, clearance by
   uniform samples of the distance quintic + two Newton steps.  (:func:`_fast_metrics` and
   :func:`_fast_clearance` are the same measures on :class:`phjax.ph.PHQuintic` curves, kept as
   the tests' reference decoder, ``_decode(..., exact=False)``.)  Each
   candidate turn's best is then re-decoded with the **exact** measures
   (:func:`phjax.ph.metrics`, :func:`phjax.obstacles.closest_approach`); only when one of them
   fails are the final populations re-decoded too and the best exactly feasible individual kept,
   so the flown segments satisfy the constraints exactly.
5. **Curvature continuity (beyond the paper).**  A PH quintic's start curvature is
   ``kappa(0) = 2 n(0)/sigma(0)^2 = 4 Im(conj(w0) w1)/|w0|^4`` (from ``kappa = 2(u v' - u' v)/(u^2+v^2)^2``
   and ``w'(0) = 2(w1 - w0)``), with ``|w0|^2 = 5 eps0`` and ``w1`` from the Hermite solution,
   a smooth function of ``eps0`` on each branch.  For each branch the decoder solves
   ``kappa(0)(eps0; eps1) = kappa_join`` for ``eps0`` in the box ``[d/15, 2d/3]``
   (:func:`_continuity_root`: a 12-point grid brackets the sign changes, the bracket nearest the
   gene ``g`` is taken, Illinois regula falsi refines it: 4 steps in the fitness, 30 in the
   final check, accepted at ``|gap| <= 1e-9 kappa_max``), so the EDA searches the 1-D family of
   exactly continuous segments.  Where no root exists (or the root's segment is infeasible) the
   segment uses ``eps0 = g`` (tangent continuity only) with the penalty
   ``mu |kappa(0) - kappa_join|/kappa_max`` and ``curvature_continuous`` is False.  Segment 1
   matches the nominal path's ``kappa_d``; segment 2 matches segment 1's end curvature
   ``kappa(1) = -4 Im(conj(w2) w1)/|w2|^4``.  With a straight nominal (``kappa_d = 0``) the
   detection join has no root in the box: ``kappa(0)`` keeps the sign of the turn and decays only
   like ``1/eps0`` (docs/replan.md).

Candidate turns: the two minimal turns (counter-clockwise and clockwise) and, when neither is
feasible, those two plus 15 and 30 degree margins (:data:`TURN_MARGINS`); the feasible one of
smallest score ``1e3 |alpha| + J`` is flown.  If none is feasible the result says so
(``status = NO_AVOIDANCE``) and the flown path is the best infeasible one.

**Turn order** (:data:`TURN_ORDER`).  Each minimal turn leaves the collision cone by one of its
edges: one passes *behind* the moving obstacle (turning away from the side it moves to), the
other in *front* of it.  In the 1000-encounter Monte-Carlo (``benchmarks/replan.py``, 174
encounters needing avoidance) the smaller minimal turn was feasible in 79 of the 90 where it
passes behind and in 1 of the 84 where it passes in front.  ``turn_order="behind"`` (the
default) flies the behind turn whenever it is feasible and tries the other only when it is not
(the rules of the air likewise keep a give-way aircraft from passing ahead of the other): one
EDA run for most avoidances, and in that Monte-Carlo the same outcome in 999 of 1000 encounters
(in one the smaller front-passing turn was feasible; the behind turn flown instead keeps 5.45 m
of clearance instead of 5.00 m).  ``turn_order="smallest"`` is the paper's rule, the smallest
heading change: it evaluates the smaller turn alone when it passes behind, both at once when it
passes in front, and the other one only when the first fails or could still be beaten by it, so
it returns what evaluating every candidate turn would.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from phjax import _validate as V
from phjax import eda, ph, timing
from phjax import objective as obj
from phjax import obstacles as ob

__all__ = [
    "ReplanParams",
    "ReplanResult",
    "replan",
    "replan_at",
    "subdivide",
    "random_encounters",
    "STATUS",
    "CLEAR",
    "AVOIDED",
    "NO_AVOIDANCE",
    "OVERLAP",
    "NOT_DETECTED",
]

#: Status codes of a re-plan.
CLEAR, AVOIDED, NO_AVOIDANCE, OVERLAP, NOT_DETECTED = 0, 1, 2, 3, 4
STATUS = {
    CLEAR: "no avoidance needed",
    AVOIDED: "avoided",
    NO_AVOIDANCE: "no feasible avoidance found",
    OVERLAP: "emergency: obstacle overlaps the UAV at detection",
    NOT_DETECTED: "obstacle never detected",
}

#: Default stall stop (the paper's ``g``) of each candidate turn's EDA in :func:`replan_at`.
REPLAN_STALL: int | None = None
#: Extra turn (radians) added to the minimal cone-leaving turn, per candidate.
TURN_MARGINS = (0.0, np.deg2rad(15.0), np.deg2rad(30.0))
#: Which minimal cone-leaving turn is flown when both are feasible (:func:`replan_at`, module
#: docstring "Turn order"): ``"behind"`` (default) the one that passes behind the moving
#: obstacle (the cone edge away from its motion), the other only when that one is infeasible;
#: ``"smallest"`` the smaller heading change (the paper's rule; the result is that of evaluating
#: every candidate turn, bit for bit as before session 7).
TURN_ORDERS = ("behind", "smallest")
TURN_ORDER = "behind"


def _check_turn_order(turn_order) -> None:
    if turn_order not in TURN_ORDERS:
        raise ValueError(f"turn_order must be one of {TURN_ORDERS}, got {turn_order!r}")


class ReplanParams(NamedTuple):
    """Numeric parameters of a re-plan (arrays, so a Monte-Carlo run can vmap them).

    Attributes:
      speed: UAV speed ``V``.
      safety_radius: ``R_s``; clearance from every obstacle edge must be ``>= R_s``.
      objective: :class:`phjax.objective.ObjectiveParams` (``lam1``, ``lam2``, ``kappa_max``).
      curvature_weight: ``mu`` of the curvature-continuity penalty.
    """

    speed: float | jax.Array = 50.0
    safety_radius: float | jax.Array = 5.0
    objective: obj.ObjectiveParams = obj.ObjectiveParams()
    curvature_weight: float | jax.Array = 10.0


class ReplanResult(NamedTuple):
    """Outcome of one re-plan (leading batch axes when vmapped).

    Attributes:
      status: int code, see :data:`STATUS`.
      segments: :class:`PHQuintic` with a trailing axis of 3: nominal path up to the detection
        point, segment 1 (detection -> interrupt), segment 2 (interrupt -> goal).  Without
        avoidance segment 0 is the nominal path up to detection and segment 2 the rest of it;
        segment 1 is then a zero-length placeholder (``valid=False``) and is skipped.
      durations: ``(3,)`` flight time of each segment (0 for a skipped one).
      detect_time, detect_point, detect_heading: detection state.
      turn_angle: minimal cone-leaving heading change (rad, + = counter-clockwise).
      flown_turn: the turn actually flown (turn angle plus margin).
      interrupt_point: ``(2,)``.
      needed: avoidance needed; cpa_conflict / path_conflict: the two tests.
      feasible: the flown segments satisfy kappa_max and clearance.
      curvature_continuous: ``(2,)`` per join (detection, interrupt) curvature matched.
      join_curvature_gap: ``(2,)`` |kappa jump| at the two joins.
      min_clearance: exact minimum over the flown path of distance - R_o (moving obstacle and
        static ones).
      max_curvature: over the flown path.
      eps: ``(2, 2)`` tangent lengths of segments 1 and 2 (NaN when no avoidance was
        attempted: not needed, or an overlap at detection).
    """

    status: jax.Array
    segments: ph.PHQuintic
    durations: jax.Array
    detect_time: jax.Array
    detect_point: jax.Array
    detect_heading: jax.Array
    turn_angle: jax.Array
    flown_turn: jax.Array
    interrupt_point: jax.Array
    needed: jax.Array
    cpa_conflict: jax.Array
    path_conflict: jax.Array
    feasible: jax.Array
    curvature_continuous: jax.Array
    join_curvature_gap: jax.Array
    min_clearance: jax.Array
    max_curvature: jax.Array
    eps: jax.Array


# ---------------------------------------------------------------------------------------------
# geometry helpers


def subdivide(c: ph.PHQuintic, t0, side: str = "right") -> ph.PHQuintic:
    r"""The part of ``c`` on ``[t0, 1]`` (``side="right"``) or ``[0, t0]`` (``"left"``), as a PH quintic.

    With ``t = t0 + (1 - t0) tau`` the preimage ``sqrt(1 - t0) w(t)`` is again quadratic, with
    de Casteljau control points ``w(t0), (1-t0) w1 + t0 w2, w2`` (times ``sqrt(1-t0)``); the left
    part uses ``w0, (1-t0) w0 + t0 w1, w(t0)`` times ``sqrt(t0)``.  Exact: same points, same
    geometry.  ``t0`` has the curve's batch shape.
    """
    t0 = jnp.asarray(t0, c.dtype)
    wt = ph._w_at(c, t0)
    tt = t0[..., None]
    if side == "right":
        s = jnp.sqrt(1.0 - tt)
        p0 = jnp.sum(ph.control_points(c) * ph._bernstein(5, t0)[..., :, None], axis=-2)
        return ph.PHQuintic(p0, s * wt, s * ((1.0 - tt) * c.w1 + tt * c.w2), s * c.w2, c.valid)
    s = jnp.sqrt(tt)
    return ph.PHQuintic(c.p0, s * c.w0, s * ((1.0 - tt) * c.w0 + tt * c.w1), s * wt, c.valid)


def _unit(a):
    return jnp.stack([jnp.cos(a), jnp.sin(a)], axis=-1)


def _end_curvatures(curves: ph.PHQuintic):
    return ph.curvature(curves, 0.0), ph.curvature(curves, 1.0)


# ---------------------------------------------------------------------------------------------
# fast, vectorised measures for the EDA fitness (the exact ones are used for the final check)

#: Uniform samples of |kappa| and of the squared obstacle distance inside the fitness.
FIT_SAMPLES = 32
#: Gauss-Legendre nodes per piece of the bending-energy quadrature inside the fitness.
FIT_ENERGY_NODES = 8
#: Largest sampled local maxima of |kappa| and (unrolled) Newton steps refining them in the fitness.
FIT_PEAKS = 2
FIT_NEWTON = 3
#: Grid points bracketing the roots of the curvature-continuity equation; refinement steps.
ROOT_GRID = 12
ROOT_STEPS_FIT = 4
ROOT_STEPS_FINAL = 30


def _start_curvature(c: ph.PHQuintic):
    r"""``kappa(0) = 2 n(0)/sigma(0)^2 = 4 Im(conj(w0) w1)/|w0|^4`` (``n = u v' - u' v``, ``w'(0) = 2(w1-w0)``)."""
    im = c.w0[..., 0] * c.w1[..., 1] - c.w0[..., 1] * c.w1[..., 0]
    s0 = c.w0[..., 0] ** 2 + c.w0[..., 1] ** 2
    return jnp.where(c.valid & (s0 > 0), 4.0 * im / jnp.where(s0 > 0, s0 * s0, 1.0), jnp.nan)


def _end_curvature(c: ph.PHQuintic):
    r"""``kappa(1) = 2 n(1)/sigma(1)^2 = -4 Im(conj(w2) w1)/|w2|^4`` (``w'(1) = 2(w2 - w1)``)."""
    im = c.w2[..., 0] * c.w1[..., 1] - c.w2[..., 1] * c.w1[..., 0]
    s1 = c.w2[..., 0] ** 2 + c.w2[..., 1] ** 2
    return jnp.where(c.valid & (s1 > 0), -4.0 * im / jnp.where(s1 > 0, s1 * s1, 1.0), jnp.nan)


def _csqrt_parts(x, y):
    """Principal square root of ``x + i y`` as ``(re, im)`` (same arithmetic as :func:`phjax.ph._csqrt`)."""
    r = jnp.hypot(x, y)
    # both parts from one stacked sqrt: XLA runs an expensive op with several consumers as a
    # kernel of its own, and stacked the two roots share one (the re-plan fitness call executes
    # ~115 kernels instead of 188; no wall-time change measurable on a 2-core CPU, docs/replan.md)
    sg = jnp.asarray([1.0, -1.0], x.dtype).reshape((2,) + (1,) * x.ndim)
    both = jnp.sqrt(jnp.maximum((r + sg * x) * 0.5, 0.0))
    re, im = both[0], both[1]
    return re, jnp.where(y < 0, -im, im)


def _branch_w(start, goal, eps1, extra: int):
    r"""``eps0 -> (w0x, w0y, w1x, w1y, w2x, w2y, ok)``: the Hermite coefficients of branch ``b`` of
    :func:`_per_branch` on separate real and imaginary parts, as a plain elementwise function.

    The same arithmetic as :func:`phjax.ph._hermite_branchwise`, with no ``(..., 2)`` pairs, stacks
    or gathers, so XLA fuses a whole chain of evaluations into a few kernels.  ``eps0`` has shape
    ``batch + (K,) * extra + (4,)`` (the trailing axis the branches); ``ok`` is False where the
    curve is invalid (non-finite data, coincident end points, ``eps <= 0``); the coefficients are
    then meaningless (possibly NaN) and every caller masks them.
    """
    ex = lambda a: a[(Ellipsis,) + (None,) * (extra + 1)]  # noqa: E731
    sx, sy, ts = (ex(start[..., k]) for k in range(3))
    gx, gy, tf = (ex(goal[..., k]) for k in range(3))
    e1 = ex(eps1)
    dtype = e1.dtype
    s2 = jnp.asarray([b[0] for b in ph.BRANCHES], dtype)
    s1 = jnp.asarray([b[1] for b in ph.BRANCHES], dtype)
    cs, sn = jnp.cos(ts), jnp.sin(ts)
    d1x, d1y = 5.0 * e1 * jnp.cos(tf), 5.0 * e1 * jnp.sin(tf)
    w2x, w2y = _csqrt_parts(d1x, d1y)
    w2x, w2y = s2 * w2x, s2 * w2y
    base_ok = (jnp.isfinite(sx) & jnp.isfinite(sy) & jnp.isfinite(gx) & jnp.isfinite(gy) & jnp.isfinite(ts)
               & jnp.isfinite(tf) & ((sx != gx) | (sy != gy)) & (e1 > 0) & jnp.isfinite(e1))
    cx = 120.0 * (gx - sx) - 15.0 * d1x
    cy = 120.0 * (gy - sy) - 15.0 * d1y

    def w(eps0):
        d0x, d0y = 5.0 * eps0 * cs, 5.0 * eps0 * sn
        w0x, w0y = _csqrt_parts(d0x, d0y)
        qx, qy = _csqrt_parts(cx - 15.0 * d0x + 10.0 * (w0x * w2x - w0y * w2y),
                              cy - 15.0 * d0y + 10.0 * (w0x * w2y + w0y * w2x))
        w1x = -0.75 * (w0x + w2x) + (0.25 * s1) * qx
        w1y = -0.75 * (w0y + w2y) + (0.25 * s1) * qy
        ok = base_ok & (eps0 > 0) & jnp.isfinite(eps0)
        return w0x, w0y, w1x, w1y, w2x, w2y, ok

    return w


def _kappa_end_parts(ax, ay, bx, by, ok):
    r"""``4 Im(conj(a) b)/|a|^4`` on real/imaginary parts, NaN where not ``ok`` or ``a = 0``:
    ``kappa(0)`` with ``(a, b) = (w0, w1)`` and ``-kappa(1)`` with ``(a, b) = (w2, w1)`` (see
    :func:`_start_curvature`, :func:`_end_curvature`)."""
    sa = ax * ax + ay * ay
    ok = ok & (sa > 0)
    return jnp.where(ok, 4.0 * (ax * by - ay * bx) / jnp.where(ok, sa * sa, 1.0), jnp.nan)


def _start_curvature_fn(start, goal, eps1, extra: int):
    r"""``k0(eps0) = kappa_b(0)`` of branch ``b`` of :func:`_per_branch` as a plain elementwise function.

    ``kappa(0) = 4 Im(conj(w0) w1)/|w0|^4`` from :func:`_branch_w` (separate real and imaginary
    parts), so XLA fuses a whole root iteration (or an unrolled chain of them) into one kernel.
    ``eps0`` has shape ``batch + (K,) * extra + (4,)``; NaN where the curve is invalid.
    """
    wf = _branch_w(start, goal, eps1, extra)

    def k0(eps0):
        w0x, w0y, w1x, w1y, _, _, ok = wf(eps0)
        return _kappa_end_parts(w0x, w0y, w1x, w1y, ok)

    return k0


def _per_branch(start, goal, eps0, eps1) -> ph.PHQuintic:
    """Branch ``b`` of the quintic with tangent lengths ``(eps0[..., b], eps1)``: batch ``(..., 4)``."""
    ts, tf = start[..., 2], goal[..., 2]
    d0 = (5.0 * eps0)[..., None] * jnp.stack([jnp.cos(ts), jnp.sin(ts)], axis=-1)[..., None, :]
    d1 = (5.0 * eps1)[..., None] * jnp.stack([jnp.cos(tf), jnp.sin(tf)], axis=-1)
    c = ph._hermite_branchwise(start[..., :2], goal[..., :2], d0, d1)
    ok = (eps0 > 0) & jnp.isfinite(eps0) & ((eps1 > 0) & jnp.isfinite(eps1))[..., None]
    return c._replace(valid=c.valid & ok)


def _poly_t(coeffs, t):
    """Ascending coefficient tuple (batch shape) at t (batch + (K,))."""
    return ph._horner(tuple(k[..., None] for k in coeffs), t)


def _fast_metrics(c: ph.PHQuintic, samples: int = FIT_SAMPLES, nodes: int = FIT_ENERGY_NODES):
    """Length (exact), max |kappa| (samples + near-cusp samples + 2 Newton steps) and energy
    (Gauss-Legendre in the Cauchy variable of each w-root, ``nodes`` per piece), vectorised.

    No loops over samples: on a CPU the sequential loops of :func:`phjax.ph.metrics` cost more
    than the arithmetic at EDA population sizes.  Used for ranking only; the flown segments are
    re-checked with :func:`phjax.ph.metrics` (exact to ~1e-9).
    """
    dtype = c.dtype
    n, s = ph._curv_polys(c)
    length = ph.arc_length(c)
    tu = jnp.linspace(0.0, 1.0, samples + 1, dtype=dtype)
    roots = ph._fixed_w_roots(ph._uv_power(c))
    local = []
    xs = jnp.linspace(-0.95, 0.95, 9, dtype=dtype)
    for re, im in roots:
        t, _ = ph._cauchy_t(re[..., None], im[..., None], xs)
        local.append(jnp.clip(t, 0.0, 1.0))
    tt = jnp.concatenate([jnp.broadcast_to(tu, c.valid.shape + tu.shape)] + local, axis=-1)
    sv = _poly_t(s, tt)
    f = jnp.where(sv > 0, 2.0 * jnp.abs(_poly_t(n, tt)) / (sv * sv), jnp.inf)
    j = jnp.argmax(f, axis=-1)
    t0 = jnp.take_along_axis(tt, j[..., None], -1)[..., 0]
    h = 1.0 / samples
    tr = ph._refine_max(ph._uv_power(c), t0, jnp.clip(t0 - h, 0.0, 1.0), jnp.clip(t0 + h, 0.0, 1.0), 2)
    kmax = jnp.maximum(jnp.max(f, axis=-1), ph._abs_kappa(n, s, tr))
    # energy: int 4 n^2/s^3 dt, two pieces split between the root real parts
    u, wu = ph._gauss_legendre(1, nodes)
    u, wu = jnp.asarray(u, dtype), jnp.asarray(4.0 * wu, dtype)
    energy = jnp.zeros(c.valid.shape, dtype)
    for lo, hi, re, im in ph._energy_pieces(roots):
        x0 = ph._cauchy_x((lo - re) / im)
        dx = ph._cauchy_x((hi - re) / im) - x0
        t, dtdx = ph._cauchy_t(re[..., None], im[..., None], x0[..., None] + dx[..., None] * u)
        nv, svq = _poly_t(n, t), _poly_t(s, t)
        g = jnp.where(svq > 0, nv * nv / (svq * svq * svq), jnp.inf)
        piece = jnp.sum(wu * g * dtdx, axis=-1) * dx
        energy = energy + jnp.where(dx != 0, piece, 0.0)
    bad = ~c.valid
    return (jnp.where(bad, jnp.inf, length), jnp.where(bad, jnp.inf, kmax), jnp.where(bad, jnp.inf, energy))


def _fast_distance(q, samples: int = FIT_SAMPLES, steps: int = 2):
    """min_t |q(t)| of Bezier quintics ``q (..., 6, 2)``: uniform samples + Newton on ``q.q'``."""
    dtype = q.dtype
    tk = jnp.linspace(0.0, 1.0, samples + 1, dtype=dtype)
    pts = jnp.einsum("kj,...jd->...kd", ph._bernstein(5, tk), q)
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


def _exact_measures(c: ph.PHQuintic):
    m = ph._metrics_small(c)
    return m.length, m.max_curvature, m.energy


def _exact_clearance(curves, obstacle, speed, time0, statics):
    cl = ob._closest_approach(curves, obstacle, speed, time0, small=True).clearance
    if statics is not None:
        cs = ob.clearance(jax.tree.map(lambda a: a[..., None, :] if a.ndim > curves.valid.ndim else a[..., None],
                                       curves), statics[0], statics[1])
        cl = jnp.minimum(cl, jnp.min(cs, axis=-1))
    return cl


# ---------------------------------------------------------------------------------------------
# one segment, decoded from its two genes


class _Seg(NamedTuple):
    curve: ph.PHQuintic  # chosen branch, batch (...)
    eps: jax.Array  # (..., 2)
    J: jax.Array  # objective of the chosen branch (inf if infeasible)
    raw: jax.Array  # objective ignoring feasibility
    feasible: jax.Array
    continuous: jax.Array  # curvature matched at the start
    gap: jax.Array  # |kappa(0) - kappa_join|
    length: jax.Array


def _continuity_root(start, goal, e0_gene, e1, kappa_join, lo, hi, steps, stop=None):
    r"""Solve ``kappa_b(0)(eps0; eps1) = kappa_join`` for ``eps0`` in ``[lo, hi]``, per branch ``b``.

    ``kappa(0) = 4 Im(conj(w0) w1)/|w0|^4`` with ``|w0|^2 = 5 eps0`` and ``w1`` from the Hermite
    solution, a smooth function of ``eps0`` on each branch.  A grid of :data:`ROOT_GRID` points
    brackets the sign changes; the bracket nearest the gene ``e0_gene`` is taken (so the EDA can
    select among several roots) and refined by ``steps`` Illinois (regula falsi) steps.  A root
    is accepted where the residual is below ``1e-9 kappa_max``-scale (checked by the caller).
    With ``stop`` (a residual tolerance) the iteration ends as soon as the newest point of every
    bracketed branch has ``|residual| <= stop`` (at most ``steps`` steps), and that point is
    returned: the final check's 30 steps typically need 6-10.

    Returns ``(eps0 (..., 4), found (..., 4))``.
    """
    dtype = e1.dtype
    grid = lo[..., None] + (hi - lo)[..., None] * jnp.linspace(0.0, 1.0, ROOT_GRID, dtype=dtype)
    g = _start_curvature_fn(start, goal, e1, 1)(grid[..., None]) - kappa_join[..., None, None]  # (..., G, 4)
    ga, gb = g[..., :-1, :], g[..., 1:, :]
    sc = (ga * gb <= 0) & jnp.isfinite(ga) & jnp.isfinite(gb)
    mid = 0.5 * (grid[..., :-1] + grid[..., 1:])
    dist = jnp.where(sc, jnp.abs(mid - e0_gene[..., None])[..., None], jnp.inf)
    j = jnp.argmin(dist, axis=-2)  # (..., 4)
    found = jnp.any(sc, axis=-2)
    take = lambda x: jnp.take_along_axis(x, j[..., None, :], axis=-2)[..., 0, :]  # noqa: E731
    a = take(jnp.broadcast_to(grid[..., :-1, None], ga.shape))
    b = take(jnp.broadcast_to(grid[..., 1:, None], gb.shape))
    fa, fb = take(ga), take(gb)
    fa = jnp.where(found, fa, -1.0)
    fb = jnp.where(found, fb, 1.0)

    k0 = _start_curvature_fn(start, goal, e1, 0)

    def body(_, st):
        a, b, fa, fb, side = st
        den = fb - fa
        x = jnp.where(den != 0, (a * fb - b * fa) / jnp.where(den != 0, den, 1.0), 0.5 * (a + b))
        x = jnp.clip(x, jnp.minimum(a, b), jnp.maximum(a, b))
        fx = k0(x) - kappa_join[..., None]
        fx = jnp.where(jnp.isfinite(fx), fx, fa)
        left = fa * fx > 0  # root in [x, b]
        a_n, fa_n = jnp.where(left, x, a), jnp.where(left, fx, fa)
        b_n, fb_n = jnp.where(left, b, x), jnp.where(left, fb, fx)
        # Illinois: halve the stale end's value when the same end is kept twice
        fb_n = jnp.where(left & (side == 1), 0.5 * fb_n, fb_n)
        fa_n = jnp.where(~left & (side == -1), 0.5 * fa_n, fa_n)
        side_n = jnp.where(left, 1, -1).astype(jnp.int32)
        return a_n, b_n, fa_n, fb_n, side_n

    side0 = jnp.zeros(a.shape, jnp.int32)
    if stop is None:
        # each step is one elementwise chain: unrolled, XLA fuses the steps into a few kernels
        a, b, fa, fb, _ = jax.lax.fori_loop(0, steps, body, (a, b, fa, fb, side0), unroll=min(steps, 5))
        return jnp.where(jnp.abs(fa) <= jnp.abs(fb), a, b), found

    def step2(st):
        # two steps per loop iteration; the newest point and its true residual are tracked (the
        # Illinois halving makes a stale end's stored value smaller than its residual)
        i, a, b, fa, fb, side, _, _ = st
        for _ in range(2):
            a, b, fa, fb, side_n = body(0, (a, b, fa, fb, side))
            xl = jnp.where(side_n == 1, a, b)  # the point just evaluated
            rl = jnp.where(found, jnp.abs(jnp.where(side_n == 1, fa, fb)), 0.0)
            side = side_n
        return i + 2, a, b, fa, fb, side, xl, rl

    big = jnp.full(a.shape, jnp.inf, dtype)
    st = (jnp.zeros((), jnp.int32), a, b, fa, fb, side0, a, big)
    _, a, b, fa, fb, _, xl, rl = jax.lax.while_loop(
        lambda st: (st[0] < steps) & jnp.any(st[7] > stop), step2, st)
    return jnp.where(rl <= stop, xl, jnp.where(jnp.abs(fa) <= jnp.abs(fb), a, b)), found


def _decode_segment(start, goal, genes, kappa_join, time0, obstacle, statics, p: ReplanParams, exact: bool):
    """Decode genes ``(..., 2)`` into the best branch of one avoidance segment.

    ``genes[..., 1]`` is ``eps1``; ``eps0`` solves the curvature-continuity equation on each
    branch (:func:`_continuity_root`) where a root exists, else ``eps0 = genes[..., 0]``
    (tangent continuity only, penalised by ``mu |kappa(0) - kappa_join|/kappa_max``).
    ``exact`` selects the exact measures (final check) instead of the fast ones (fitness).
    """
    dtype = genes.dtype
    kmax = jnp.asarray(p.objective.kappa_max, dtype)
    rs = jnp.asarray(p.safety_radius, dtype)
    lower, upper = obj.eps_bounds(start, goal)
    e0g, e1 = genes[..., 0], genes[..., 1]
    lo = jnp.broadcast_to(lower[0], e1.shape)
    hi = jnp.broadcast_to(upper[0], e1.shape)
    steps = ROOT_STEPS_FINAL if exact else ROOT_STEPS_FIT
    tol = (1e-9 if exact else 1e-4) * kmax
    root, found = _continuity_root(start, goal, e0g, e1, kappa_join, lo, hi, steps, 1e-3 * tol if exact else None)
    gap_r = jnp.abs(_start_curvature_fn(start, goal, e1, 0)(root) - kappa_join[..., None])
    ok_root = found & (gap_r <= tol)
    eps0 = jnp.where(ok_root, root, e0g[..., None])
    curves = _per_branch(start, goal, eps0, e1)
    gap = jnp.abs(_start_curvature(curves) - kappa_join[..., None])
    gap = jnp.where(jnp.isfinite(gap), gap, jnp.inf)
    length, kap, energy = (_exact_measures if exact else _fast_measures_alias)(curves)
    cl = (_exact_clearance if exact else _fast_clearance)(curves, obstacle, p.speed, time0[..., None], statics)
    raw = p.objective.lam1 * length + p.objective.lam2 * energy
    raw = jnp.where(jnp.isfinite(raw), raw, jnp.inf)
    pen = jnp.where(ok_root, 0.0, p.curvature_weight * jnp.minimum(gap / kmax, 1e3))
    feas = curves.valid & (kap <= kmax) & (cl >= rs) & jnp.isfinite(raw)
    score = jnp.where(feas, raw + pen, jnp.inf)
    b = jnp.argmin(jnp.where(feas, score, jnp.where(jnp.isfinite(raw), raw + 1e30, jnp.inf)), axis=-1)
    tk = lambda x: jnp.take_along_axis(x, b[..., None], -1)[..., 0]  # noqa: E731
    curve = ph.take_branch(curves, b)
    return _Seg(curve, jnp.stack([tk(eps0), e1], -1), tk(score), tk(raw), tk(feas), tk(ok_root), tk(gap), tk(length))


class _FastSeg(NamedTuple):
    J: jax.Array  # score of the chosen branch (inf if infeasible)
    raw: jax.Array  # objective of the chosen branch ignoring feasibility
    feasible: jax.Array
    end_curvature: jax.Array  # kappa(1) of the chosen branch (0 if undefined)
    length: jax.Array


def _pmul(a, b):
    """Product of two ascending power-coefficient tuples."""
    out = [0.0] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i + j] = out[i + j] + x * y
    return tuple(out)


def _min_dist2(qx, qy, samples: int = FIT_SAMPLES, steps: int = 2):
    """min over t in [0, 1] of ``qx(t)^2 + qy(t)^2`` for power-coefficient tuples (degree 5) of
    any common batch shape: uniform samples on a trailing axis, then ``steps`` Newton steps on
    ``q.q' = 0`` from the best sample (as :func:`_fast_distance`, on separate x and y arrays)."""
    dtype = qx[0].dtype
    tk = jnp.linspace(0.0, 1.0, samples + 1, dtype=dtype)
    ex = lambda p: tuple(c[..., None] for c in p)  # noqa: E731
    xs, ys = ph._horner(ex(qx), tk), ph._horner(ex(qy), tk)
    dk = xs * xs + ys * ys
    j = jnp.argmin(jnp.where(jnp.isnan(dk), jnp.inf, dk), axis=-1)
    dmin = jnp.min(jnp.where(jnp.isnan(dk), jnp.inf, dk), axis=-1)
    dqx, dqy = ph._deriv(qx), ph._deriv(qy)
    d2qx, d2qy = ph._deriv(dqx), ph._deriv(dqy)
    t = j.astype(dtype) / samples
    for _ in range(steps):
        x, y = ph._horner(qx, t), ph._horner(qy, t)
        x1, y1 = ph._horner(dqx, t), ph._horner(dqy, t)
        x2, y2 = ph._horner(d2qx, t), ph._horner(d2qy, t)
        g = x * x1 + y * y1
        dg = x1 * x1 + y1 * y1 + x * x2 + y * y2
        t = jnp.clip(t - jnp.where(dg > 0, g / jnp.where(dg > 0, dg, 1.0), 0.0), 0.0, 1.0)
        x, y = ph._horner(qx, t), ph._horner(qy, t)
        dmin = jnp.minimum(dmin, x * x + y * y)
    return dmin


def _fast_segment(start, goal, genes, kappa_join, time0, obstacle, statics, p: ReplanParams, lo0, hi0) -> _FastSeg:
    """The fitness decoder of one segment (``_decode_segment(..., exact=False)``'s ranking) on
    separate real and imaginary parts (structure of arrays).

    The same continuity root, branch choice and penalty; the measures from the power-basis
    coefficients of ``u, v``: exact length, max |kappa| by :func:`phjax.ph._max_abs_curvature`
    (:data:`FIT_SAMPLES` samples, the :data:`FIT_PEAKS` largest local maxima and the two near-cusp
    candidates, :data:`FIT_NEWTON` unrolled Newton steps), energy by :func:`phjax.ph._energy`
    (1 x :data:`FIT_ENERGY_NODES` Gauss nodes per piece in the Cauchy variable), clearance from the
    power basis of ``q(t) = r(t) - c - v (tau0 + s(t)/V)`` (:func:`_min_dist2`).  No ``(..., 2)``
    pairs, stacks or gathers: one fitness call executes ~115 XLA kernels instead of ~280 with the
    :class:`phjax.ph.PHQuintic`-based reference decoder ``_decode(..., exact=False)``, which it
    equals (J to 1e-12, same feasibility; tested); on a 2-core CPU the wall time is the same.
    """
    dtype = genes.dtype
    kmax = jnp.asarray(p.objective.kappa_max, dtype)
    rs = jnp.asarray(p.safety_radius, dtype)
    speed = jnp.asarray(p.speed, dtype)
    e0g, e1 = genes[..., 0], genes[..., 1]
    lo = jnp.broadcast_to(lo0, e1.shape)  # the eps0 box (hoisted out of the fitness)
    hi = jnp.broadcast_to(hi0, e1.shape)
    tol = 1e-4 * kmax
    root, found = _continuity_root(start, goal, e0g, e1, kappa_join, lo, hi, ROOT_STEPS_FIT)
    wf = _branch_w(start, goal, e1, 0)
    k0f = _start_curvature_fn(start, goal, e1, 0)
    ok_root = found & (jnp.abs(k0f(root) - kappa_join[..., None]) <= tol)
    eps0 = jnp.where(ok_root, root, e0g[..., None])
    w0x, w0y, w1x, w1y, w2x, w2y, ok = wf(eps0)
    gap = jnp.abs(_kappa_end_parts(w0x, w0y, w1x, w1y, ok) - kappa_join[..., None])
    gap = jnp.where(jnp.isfinite(gap), gap, jnp.inf)
    k1 = -_kappa_end_parts(w2x, w2y, w1x, w1y, ok)
    k1 = jnp.where(jnp.isfinite(k1), k1, 0.0)  # as _decode: an undefined join curvature is 0
    a = (w0x, 2.0 * (w1x - w0x), w0x - 2.0 * w1x + w2x)
    b = (w0y, 2.0 * (w1y - w0y), w0y - 2.0 * w1y + w2y)
    n, sig = ph._curv_polys_uv((a, b))
    roots = ph._fixed_w_roots((a, b))
    kap = ph._max_abs_curvature((a, b), n, sig, roots, FIT_SAMPLES, FIT_PEAKS, FIT_NEWTON, small=True)
    energy = ph._energy(n, sig, roots, 1, FIT_ENERGY_NODES, small=True)
    # s(t) = int sigma, r(t) = p0 + int w^2 (x' = u^2 - v^2, y' = 2 u v): power coefficients
    arc = (0.0,) + tuple(c / (k + 1) for k, c in enumerate(sig))
    length = sum(arc[1:])
    uu, vv, uv = _pmul(a, a), _pmul(b, b), _pmul(a, b)
    rx = tuple((x - y) / (k + 1) for k, (x, y) in enumerate(zip(uu, vv)))
    ry = tuple(2.0 * c / (k + 1) for k, c in enumerate(uv))
    sx, sy = start[..., 0, None], start[..., 1, None]
    t0 = time0[..., None]
    cen, vel = obstacle.center, obstacle.velocity
    vx, vy = vel[..., 0, None] / speed, vel[..., 1, None] / speed
    qx = (sx - cen[..., 0, None] - vel[..., 0, None] * t0,) + tuple(x - vx * c for x, c in zip(rx, arc[1:]))
    qy = (sy - cen[..., 1, None] - vel[..., 1, None] * t0,) + tuple(y - vy * c for y, c in zip(ry, arc[1:]))
    cl = jnp.sqrt(_min_dist2(qx, qy)) - obstacle.radius[..., None]
    if statics is not None:
        cxs, cys, rad = statics[0][:, 0], statics[0][:, 1], statics[1]
        ex = lambda c: c[..., None]  # noqa: E731
        px = (ex(sx) - cxs,) + tuple(ex(x) for x in rx)
        py = (ex(sy) - cys,) + tuple(ex(y) for y in ry)
        cl = jnp.minimum(cl, jnp.min(jnp.sqrt(_min_dist2(px, py)) - rad, axis=-1))
    bad = ~ok
    length, kap, energy = (jnp.where(bad, jnp.inf, x) for x in (length, kap, energy))
    cl = jnp.where(bad, -jnp.inf, cl)
    raw = p.objective.lam1 * length + p.objective.lam2 * energy
    raw = jnp.where(jnp.isfinite(raw), raw, jnp.inf)
    pen = jnp.where(ok_root, 0.0, p.curvature_weight * jnp.minimum(gap / kmax, 1e3))
    feas = ok & (kap <= kmax) & (cl >= rs) & jnp.isfinite(raw)
    score = jnp.where(feas, raw + pen, jnp.inf)
    bi = jnp.argmin(jnp.where(feas, score, jnp.where(jnp.isfinite(raw), raw + 1e30, jnp.inf)), axis=-1)
    pick = jnp.arange(4) == bi[..., None]  # one-hot select: no gathers
    tk = lambda x: jnp.sum(jnp.where(pick, x, jnp.zeros((), x.dtype)), axis=-1)  # noqa: E731
    return _FastSeg(tk(score), tk(raw), jnp.any(pick & feas, axis=-1), tk(k1), tk(length))


def _decode_fast(genes, start_d, pose_i, goal, kap_d, obstacle, statics, p: ReplanParams, lower, upper):
    """The fitness of genes ``(..., 4)`` in the box ``[lower, upper]`` (``(4,)``): both segments by
    :func:`_fast_segment` in a ``lax.scan`` of length 2 (segment 2's join curvature and start time
    come from segment 1), so the decoder is compiled once (straight-line code was measured: the
    same warm time within this machine's noise, single re-plan compile 55-58 s instead of 43 s)
    -> ``(J, raw)``, ``J = inf`` if infeasible."""
    speed = jnp.asarray(p.speed, genes.dtype)
    zero = jnp.zeros(genes.shape[:-1], genes.dtype)

    def leg(carry, x):
        kappa_join, time0 = carry
        st, gl, gn, lo0, hi0 = x
        seg = _fast_segment(st, gl, gn, kappa_join, time0, obstacle, statics, p, lo0, hi0)
        return (seg.end_curvature, time0 + seg.length / speed), (seg.J, seg.raw, seg.feasible)

    xs = (jnp.stack([start_d, pose_i]), jnp.stack([pose_i, goal]),
          jnp.stack([genes[..., :2], genes[..., 2:]]), jnp.stack([lower[0], lower[2]]), jnp.stack([upper[0], upper[2]]))
    _, (J, raw, feas) = jax.lax.scan(leg, (kap_d + zero, zero), xs)
    return jnp.where(feas[0] & feas[1], J[0] + J[1], jnp.inf), raw[0] + raw[1]


def _fast_measures_alias(c):
    return _fast_metrics(c)


def _decode(genes, start_d, pose_i, goal, kap_d, obstacle, statics, p: ReplanParams, exact: bool):
    """Genes ``(..., 4)`` = (eps0 selector, eps1) of segment 1 and of segment 2 -> both segments.

    The two segments run as a ``lax.scan`` of length 2 (segment 2's join curvature and start time
    come from segment 1), so the segment decoder is traced and compiled once.
    """
    speed = jnp.asarray(p.speed, genes.dtype)
    zero = jnp.zeros(genes.shape[:-1], genes.dtype)

    def leg(carry, x):
        kappa_join, time0 = carry
        st, gl, gn = x
        seg = _decode_segment(st, gl, gn, kappa_join, time0, obstacle, statics, p, exact)
        k1 = _end_curvature(seg.curve)
        return (jnp.where(jnp.isfinite(k1), k1, 0.0), time0 + seg.length / speed), seg

    xs = (jnp.stack([start_d, pose_i]), jnp.stack([pose_i, goal]),
          jnp.stack([genes[..., :2], genes[..., 2:]]))
    _, segs = jax.lax.scan(leg, (kap_d + zero, zero), xs)
    return jax.tree.map(lambda a: a[0], segs), jax.tree.map(lambda a: a[1], segs)


# ---------------------------------------------------------------------------------------------
# the re-plan at a known detection


@partial(jax.jit, static_argnames=("n_pop", "n_gen", "stall", "turn_order"))
def replan_at(
    nominal: ph.PHQuintic,
    t_detect,
    detect_time,
    obstacle: ob.Obstacle,
    key,
    params: ReplanParams = None,
    statics=None,
    *,
    n_pop: int = 10,
    n_gen: int = 10,
    stall: int | None = REPLAN_STALL,
    turn_order: str = TURN_ORDER,
) -> ReplanResult:
    """Re-plan at a known detection (unchecked, traceable, vmappable; see module docstring).

    Args:
      nominal: the nominal path (one curve, no batch axes).
      t_detect: curve parameter of the detection point; detect_time: its flight time.
      obstacle: one moving :class:`Obstacle` whose ``center`` is its position at ``detect_time``.
      key: PRNG key (split per candidate and segment).
      params: :class:`ReplanParams`.
      statics: optional ``(centers (K, 2), radii (K,))`` static circles.
      n_pop, n_gen: EDA sizes per segment (static).
      stall: stop a candidate turn's EDA when its best is unchanged for this many generations
        (the paper's ``g``; static; None: always ``n_gen``), see :data:`REPLAN_STALL`.
      turn_order: ``"behind"`` or ``"smallest"`` (static), see :data:`TURN_ORDER`.

    Returns:
      :class:`ReplanResult`; times in it are absolute (the nominal leaves at time 0).
    """
    _check_turn_order(turn_order)
    dtype = nominal.dtype
    p = ReplanParams() if params is None else params
    speed = jnp.asarray(p.speed, dtype)
    rs = jnp.asarray(p.safety_radius, dtype)
    t_detect = jnp.asarray(t_detect, dtype)
    before = subdivide(nominal, t_detect, "left")
    rest = subdivide(nominal, t_detect, "right")
    p_d = rest.p0
    head_d = ph.tangent_angle(nominal, t_detect)
    kap_d = ph.curvature(nominal, t_detect)
    pts = ph.control_points(nominal)
    goal_xy = pts[-1]
    goal = jnp.concatenate([goal_xy, ph.tangent_angle(nominal, 1.0)[None]])
    start_d = jnp.concatenate([p_d, head_d[None]])
    R = obstacle.radius + rs
    v_u = speed * _unit(head_d)
    t_star, d_min = ob.cpa(p_d, v_u, obstacle.center, obstacle.velocity)
    cpa_conflict = (t_star > 0) & (d_min < R)
    nominal_clear = ob._closest_approach(rest, obstacle, speed, 0.0, small=True).clearance
    path_conflict = nominal_clear < rs
    needed = cpa_conflict | path_conflict
    overlap = jnp.linalg.norm(obstacle.center - p_d) <= obstacle.radius
    a_ccw, a_cw, cone_ok = ob.avoidance_turns(p_d, head_d, speed, obstacle.center, obstacle.velocity, R)
    # when only the path test fires the straight heading is outside the cone: use a margin turn
    base = jnp.stack([a_ccw, a_cw])
    alphas = jnp.concatenate([base + m * jnp.array([1.0, -1.0], dtype) for m in TURN_MARGINS])
    alphas = jnp.clip(alphas, -0.9 * jnp.pi, 0.9 * jnp.pi)
    keys = jax.random.split(key, alphas.shape[0])

    def candidate(alpha, k):
        head_a = head_d + alpha
        w_a = speed * _unit(head_a) - obstacle.velocity
        r = obstacle.center - p_d
        t_c = jnp.sum(r * w_a) / jnp.maximum(jnp.sum(w_a * w_a), 1e-12)
        t_c = jnp.clip(t_c, 0.5 * jnp.linalg.norm(r) / speed, 4.0 * jnp.linalg.norm(r) / speed)
        p_i = p_d + speed * t_c * _unit(head_a)
        pose_i = jnp.concatenate([p_i, head_a[None]])
        lo1, hi1 = obj.eps_bounds(start_d, pose_i)
        lo2, hi2 = obj.eps_bounds(pose_i, goal)
        lower, upper = jnp.concatenate([lo1, lo2]), jnp.concatenate([hi1, hi2])

        def fitness(genes):
            return _decode_fast(genes, start_d, pose_i, goal, kap_d, obstacle, statics, p, lower, upper)[0]

        res = eda.minimize(fitness, lower, upper, k, n_pop=n_pop, n_gen=n_gen, stall=stall)
        return jnp.concatenate([res.x[None], res.history_x[-1]]), pose_i, p_i

    def exact(pool, pose_i):
        # exact check of a pool of genes: the best exactly feasible one is kept
        e1, e2 = _decode(pool, start_d, pose_i, goal, kap_d, obstacle, statics, p, True)
        ok = e1.feasible & e2.feasible
        tot = e1.raw + e2.raw
        j = jnp.where(jnp.any(ok), jnp.argmin(jnp.where(ok, e1.J + e2.J, jnp.inf)),
                      jnp.argmin(jnp.where(jnp.isfinite(tot), tot, jnp.inf)))
        pick1 = lambda tree: jax.tree.map(lambda a: a[j], tree)  # noqa: E731
        return pick1(e1), pick1(e2)

    def run(idx, bound):
        # the candidate turns alphas[idx] (idx a static tuple or a traced index array); ``bound``
        # the best verified score of an earlier stage
        if isinstance(idx, tuple):  # a static run of turns: a slice
            a_sel, k_sel = alphas[idx[0]:idx[-1] + 1], keys[idx[0]:idx[-1] + 1]
        else:
            a_sel, k_sel = alphas[idx], keys[idx]
        pools, poses, p_is = jax.vmap(candidate)(a_sel, k_sel)
        # exact check of each EDA's best; the final populations only when a best fails it and
        # that turn could still win the score below (its objective is >= 0, so a turn whose
        # 1e3 |alpha| alone exceeds a verified turn's score cannot)
        b1, b2 = jax.vmap(exact)(pools[:, :1], poses)
        ok = b1.feasible & b2.feasible
        a = jnp.abs(a_sel)
        verified = jnp.minimum(bound, jnp.min(jnp.where(ok, 1e3 * a + b1.raw + b2.raw, jnp.inf)))
        recheck = jnp.any(~ok & (1e3 * a < verified))
        e1, e2 = jax.lax.cond(recheck, lambda: jax.vmap(exact)(pools, poses), lambda: (b1, b2))
        return e1, e2, p_is

    def blank(idx):
        # what an unevaluated candidate reports: infeasible, infinite objective, NaN eps
        z = jax.tree.map(lambda a: jnp.zeros(a.shape, a.dtype), jax.eval_shape(lambda: run(idx, jnp.inf)))
        inf = jnp.full(z[0].J.shape, jnp.inf, dtype)
        fix = lambda seg: seg._replace(J=inf, raw=inf, eps=jnp.full(seg.eps.shape, jnp.nan, dtype))  # noqa: E731
        return fix(z[0]), fix(z[1]), z[2]

    def stage(go, idx, bound):
        return jax.lax.cond(go, lambda: run(idx, bound), lambda: blank(idx))

    def best_score(st, a_sel):
        ok = st[0].feasible & st[1].feasible
        return jnp.min(jnp.where(ok, 1e3 * jnp.abs(a_sel) + st[0].raw + st[1].raw, jnp.inf))

    def put(slot, one, two):  # a one-turn result into slot 0 or 1 of a two-turn result
        return jax.tree.map(lambda x, y: jnp.where(jnp.arange(2).reshape((2,) + (1,) * (y.ndim - 1)) == slot,
                                                   x, y), one, two)

    # The schedule of the candidate turns (see the module docstring, "Turn order"): the first
    # minimal turn alone, the other one only when it is still needed, the four margin turns only
    # when neither minimal turn is feasible, nothing when no avoidance is needed.  Under vmap every
    # stage runs.
    r_los = obstacle.center - p_d
    drift = r_los[0] * obstacle.velocity[1] - r_los[1] * obstacle.velocity[0]  # > 0: obstacle moves CCW
    front = jnp.sign(alphas[:2]) * jnp.sign(drift) > 0  # the turn would pass in front of the obstacle
    smaller = jnp.where(jnp.abs(alphas[0]) <= jnp.abs(alphas[1]), 0, 1)
    if turn_order == "smallest":
        first_i = smaller
    else:  # "behind": the minimal turn passing behind the obstacle first
        first_i = jnp.where(front[0] & ~front[1], 1, jnp.where(front[1] & ~front[0], 0, smaller))
    other_i = 1 - first_i
    n_all = alphas.shape[0]

    def staged():
        # the first minimal turn alone; the other one when it is still needed
        pair = put(first_i, run(first_i[None], jnp.inf), blank((0, 1)))
        score_1 = best_score(pair, alphas[:2])
        if turn_order == "smallest":  # the other one could still win the score
            go_2 = 1e3 * jnp.abs(alphas[other_i]) <= score_1
        else:  # the preferred turn wins whenever it is feasible
            go_2 = ~jnp.isfinite(score_1)
        return put(other_i, stage(go_2, other_i[None], score_1), pair)

    def schedule():
        if turn_order == "smallest":
            # the smaller minimal turn wins whenever it is feasible; when it would pass in front
            # of the obstacle it mostly fails, so both minimal turns are then evaluated as a pair
            pair = jax.lax.cond(front[first_i], lambda: run((0, 1), jnp.inf), staged)
        else:
            pair = staged()
        first_ok = jnp.isfinite(best_score(pair, alphas[:2]))
        margins = stage(~first_ok, tuple(range(2, n_all)), jnp.inf)
        return jax.tree.map(lambda a, b: jnp.concatenate([a, b]), pair, margins)

    s1, s2, p_i = jax.lax.cond(needed & ~overlap, schedule, lambda: blank(tuple(range(n_all))))
    feas = s1.feasible & s2.feasible
    score = jnp.where(feas, 1e3 * jnp.abs(alphas) + s1.raw + s2.raw, jnp.inf)
    fallback = jnp.where(jnp.isfinite(s1.raw + s2.raw), jnp.abs(alphas) + s1.raw + s2.raw, jnp.inf)
    i = jnp.where(jnp.any(feas), jnp.argmin(score), jnp.argmin(fallback))
    pick = lambda tree: jax.tree.map(lambda a: a[i], tree)  # noqa: E731
    c1, c2 = pick(s1), pick(s2)
    avoid = needed & ~overlap
    seg1 = jax.tree.map(lambda a: jnp.where(avoid, a, jnp.zeros_like(a)), c1.curve)
    seg1 = seg1._replace(valid=c1.curve.valid & avoid)
    seg2 = jax.tree.map(lambda a, b: jnp.where(avoid, a, b), c2.curve, rest)
    segments = jax.tree.map(lambda *xs: jnp.stack(xs), before, seg1, seg2)
    durations = jnp.stack(
        [
            detect_time * jnp.ones((), dtype),
            jnp.where(avoid, ph.arc_length(c1.curve) / speed, 0.0),
            ph.arc_length(seg2) / speed,
        ]
    )
    # exact verification of the flown path after detection
    t_off = jnp.stack([jnp.zeros((), dtype), durations[1]])
    flown = jax.tree.map(lambda a: a[1:], segments)
    cl_move = ob._closest_approach(flown, obstacle, speed, t_off, small=True).clearance
    cl_move = jnp.where(jnp.array([True, False]) & ~avoid, jnp.inf, cl_move)
    cl = jnp.min(cl_move)
    if statics is not None:
        segs_all = jax.tree.map(lambda a: a[..., None, :] if a.ndim > 1 else a[..., None], segments)
        cl_s = ob.clearance(segs_all, statics[0], statics[1])
        cl_s = jnp.where(segments.valid[:, None], cl_s, jnp.inf)
        cl = jnp.minimum(cl, jnp.min(cl_s))
    kmax_seg = jnp.where(segments.valid, ph._metrics_small(segments).max_curvature, 0.0)
    feasible = jnp.where(avoid, c1.feasible & c2.feasible, cl >= rs)
    status = jnp.where(
        overlap,
        OVERLAP,
        jnp.where(~needed, CLEAR, jnp.where(c1.feasible & c2.feasible, AVOIDED, NO_AVOIDANCE)),
    )
    gaps = jnp.where(
        avoid,
        jnp.stack([c1.gap, jnp.abs(ph.curvature(c1.curve, 1.0) - ph.curvature(c2.curve, 0.0))]),
        jnp.zeros(2, dtype),
    )
    cont = jnp.where(avoid, jnp.stack([c1.continuous, c2.continuous]), jnp.array([True, True]))
    return ReplanResult(
        status=status.astype(jnp.int32),
        segments=segments,
        durations=durations,
        detect_time=jnp.asarray(detect_time, dtype),
        detect_point=p_d,
        detect_heading=head_d,
        turn_angle=jnp.where(jnp.abs(a_ccw) <= jnp.abs(a_cw), a_ccw, a_cw),
        flown_turn=jnp.where(avoid, alphas[i], 0.0),
        interrupt_point=jnp.where(avoid, p_i[i], jnp.nan),
        needed=needed,
        cpa_conflict=cpa_conflict,
        path_conflict=path_conflict,
        feasible=feasible,
        curvature_continuous=cont,
        join_curvature_gap=gaps,
        min_clearance=cl,
        max_curvature=jnp.max(kmax_seg),
        eps=jnp.stack([c1.eps, c2.eps]),
    )


# ---------------------------------------------------------------------------------------------
# Python entry point


def replan(
    start,
    goal,
    obstacle: ob.Obstacle,
    *,
    speed=50.0,
    detect_distance=100.0,
    safety_radius=5.0,
    kappa_max=0.02,
    statics=None,
    key=None,
    nominal: ph.PHQuintic | None = None,
    n_pop: int = 10,
    n_gen: int = 10,
    stall: int | None = REPLAN_STALL,
    turn_order: str = TURN_ORDER,
) -> ReplanResult:
    """Fly ``start -> goal``, detect ``obstacle`` within ``detect_distance`` and re-plan around it.

    Plans the nominal path with :func:`phjax.planner.plan` (unless ``nominal`` is given), finds
    the detection by the sensor model :func:`phjax.obstacles.first_within`, and calls
    :func:`replan_at` (module docstring).  Checked: ``ValueError`` names a bad field.

    Args:
      start, goal: ``(3,)`` poses ``(x, y, heading rad)``.
      obstacle: one :class:`phjax.Obstacle` (centre at time 0, radius, velocity).
      speed: UAV speed ``V > 0``.  detect_distance: ``S_t > 0``.  safety_radius: ``R_s >= 0``.
      kappa_max: curvature bound.  statics: optional ``(centers (K, 2), radii (K,))``.
      key: PRNG key (default ``jax.random.key(0)``).
      n_pop, n_gen, stall: the EDA of each candidate turn (see :func:`replan_at`).
      turn_order: ``"behind"`` (default) or ``"smallest"``, see :data:`TURN_ORDER`.

    Returns:
      :class:`ReplanResult` (``status`` :data:`NOT_DETECTED` when the sensor never sees it;
      then segment 0 is the whole nominal path).  ``ValueError`` when the obstacle overlaps the
      UAV at time 0; an overlap at detection (``S_t <= R_o``) is the documented emergency
      status :data:`OVERLAP` with the nominal path kept.
    """
    from phjax import planner

    _check_turn_order(turn_order)
    start = V.as_float_array("start", start)
    dtype = start.dtype
    goal = V.as_float_array("goal", goal, dtype)
    for name, x in (("start", start), ("goal", goal)):
        V.check_trailing(name, x, 3)
        V.check_finite(name, x)
        if x.ndim != 1:
            raise ValueError(f"{name} must be one pose of shape (3,), got shape {tuple(x.shape)}")
    V.check_positive("speed", speed)
    V.check_positive("detect_distance", detect_distance)
    V.check_nonnegative("safety_radius", safety_radius)
    V.check_positive("kappa_max", kappa_max)
    if not isinstance(obstacle, ob.Obstacle):
        raise ValueError(f"obstacle must be a phjax.Obstacle, got {type(obstacle).__name__}")
    obstacle = ob.obstacle(obstacle.center, obstacle.radius, obstacle.velocity, dtype)
    if obstacle.radius.ndim != 0:
        raise ValueError(f"obstacle must be a single obstacle, got radius shape {obstacle.radius.shape}")
    gap0 = float(jnp.linalg.norm(obstacle.center - start[:2]))
    if gap0 <= float(obstacle.radius):
        raise ValueError(
            f"obstacle overlaps the UAV at time 0: centre distance {gap0:.6g} <= radius {float(obstacle.radius):.6g}"
        )
    if statics is not None:
        centers = V.as_float_array("statics.centers", statics[0], dtype)
        radii = V.as_float_array("statics.radii", statics[1], dtype)
        V.check_trailing("statics.centers", centers, 2)
        V.check_nonnegative("statics.radii", radii)
        statics = (centers.reshape(-1, 2), jnp.broadcast_to(radii, centers.shape[:-1]).reshape(-1))
    key = jax.random.key(0) if key is None else key
    key_plan, key_replan = jax.random.split(key)
    if nominal is None:
        nominal = planner.plan(start, goal, kappa_max, key_plan).curve
    params = ReplanParams(
        jnp.asarray(speed, dtype), jnp.asarray(safety_radius, dtype),
        obj.ObjectiveParams(kappa_max=jnp.asarray(kappa_max, dtype)),
    )  # fmt: skip
    found, t_d, tau_d = ob.first_within(nominal, obstacle, jnp.asarray(detect_distance, dtype), params.speed)
    at_det = obstacle._replace(center=ob.position_at(obstacle, tau_d))
    res = replan_at(nominal, t_d, tau_d, at_det, key_replan, params, statics, n_pop=n_pop, n_gen=n_gen,
                    stall=stall, turn_order=turn_order)
    if not bool(found):
        res = res._replace(status=jnp.asarray(NOT_DETECTED, jnp.int32), needed=jnp.asarray(False))
    return res


def random_encounters(nominal: ph.PHQuintic, n: int, seed: int = 0, speed: float = 50.0,
                      detect_distance: float = 100.0):
    """The Monte-Carlo encounters of ``benchmarks/replan.py`` along ``nominal`` (host-side NumPy).

    Detection at a uniform curve parameter in ``[0.05, 0.5]``; the obstacle centre at
    ``detect_distance`` on a bearing within +-60 deg of the x axis, radius in ``[5, 25]``, speed
    up to ``0.9 speed`` on a uniform heading (``numpy.random.default_rng(seed)``, in this order).

    Returns:
      ``(t_detect, detect_time, obstacles)``: ``(n,)`` arrays and an :class:`Obstacle` batch of
      ``n``, in ``nominal``'s dtype (inputs of :func:`replan_at`, vmapped).
    """
    rng = np.random.default_rng(seed)
    t_d = rng.uniform(0.05, 0.5, n)
    p_d = np.asarray(ph.evaluate(nominal, jnp.asarray(t_d)))
    tau_d = np.asarray(ph.arc_length_at(nominal, jnp.asarray(t_d))) / speed
    bearing = rng.uniform(-np.pi / 3, np.pi / 3, n)
    center = p_d + detect_distance * np.stack([np.cos(bearing), np.sin(bearing)], -1)
    radius = rng.uniform(5.0, 25.0, n)
    vo = rng.uniform(0.0, 0.9 * speed, n)
    ho = rng.uniform(-np.pi, np.pi, n)
    vel = vo[:, None] * np.stack([np.cos(ho), np.sin(ho)], -1)
    dt = nominal.dtype
    obs = ob.Obstacle(jnp.asarray(center, dt), jnp.asarray(radius, dt), jnp.asarray(vel, dt))
    return jnp.asarray(t_d, dt), jnp.asarray(tau_d, dt), obs


def flown_samples(res: ReplanResult, speed, dt: float = 0.1):
    """Time-stamped samples ``(t, x, y, heading, curvature)`` of the flown path, numpy ``(n, 5)``.

    Uses the exact constant-speed parametrisation of each segment (:func:`phjax.timing.state_at_time`).
    """
    rows = []
    t_off = 0.0
    for k in range(3):
        seg = jax.tree.map(lambda a, k=k: a[k], res.segments)
        dur = float(res.durations[k])
        if not bool(seg.valid) or dur <= 0:
            continue
        n = max(int(np.ceil(dur / dt)), 1)
        tau = np.linspace(0.0, dur, n + 1)[: -1 if k < 2 else None]
        st = timing.state_at_time(seg, speed, jnp.asarray(tau, seg.dtype))
        xy = np.asarray(st.xy)
        rows.append(
            np.column_stack([t_off + tau, xy[:, 0], xy[:, 1], np.asarray(st.heading), np.asarray(st.curvature)])
        )
        t_off += dur
    return np.concatenate(rows, axis=0)
