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
   ``(p_I, theta_a)`` to the goal, each optimised by the EDA (:func:`phjax.eda.minimize`) over its
   tangent lengths under ``max|kappa| <= kappa_max`` and the exact moving- and static-obstacle
   clearance ``>= R_s`` (paper constraint 3, on the whole curve).  The tangent direction is
   continuous at each join by construction (the paper's requirement).
5. **Curvature continuity (beyond the paper).**  A PH quintic's start curvature is
   ``kappa(0) = 4 Im(conj(w0) w1)/|w0|^4`` (from ``kappa = 2(u v' - u' v)/(u^2+v^2)^2`` and
   ``w'(0) = 2(w1 - w0)``), a smooth function of ``(eps0, eps1)``.  The EDA minimises
   ``J + mu |kappa(0) - kappa_join|/kappa_max``; the best candidate is then polished by
   minimum-norm Gauss-Newton steps on ``kappa(0)(eps) = kappa_join`` with its branch fixed.  The
   polished segment is kept only if it is still feasible and matches to ``1e-9 kappa_max``;
   otherwise the join is reported as tangent-continuous only (``curvature_continuous`` False).
   Segment 1 matches the nominal path's ``kappa_d``; segment 2 matches segment 1's end curvature.

Several candidate turns (both directions, the minimal turn plus extra margins) are optimised
in one batch; the feasible one with the smallest ``|alpha|`` is flown.  If none is feasible the
result says so (``status = NO_AVOIDANCE``) and the flown path is the best infeasible one.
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

#: Extra turn (radians) added to the minimal cone-leaving turn, per candidate.
TURN_MARGINS = (0.0, np.deg2rad(15.0), np.deg2rad(30.0))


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
      eps: ``(2, 2)`` tangent lengths of segments 1 and 2.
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
# one segment


class _Segment(NamedTuple):
    curve: ph.PHQuintic
    eps: jax.Array
    feasible: jax.Array
    continuous: jax.Array
    gap: jax.Array
    J: jax.Array


def _segment(start, goal, kappa_join, obstacle, time0, statics, p: ReplanParams, key, n_pop, n_gen, polish_steps=8):
    """EDA-optimise one avoidance segment (unchecked, traceable); see the module docstring."""
    kmax = jnp.asarray(p.objective.kappa_max, start.dtype)
    rs = jnp.asarray(p.safety_radius, start.dtype)

    def clear_ok(curves):
        ok = ob.closest_approach(curves, obstacle, p.speed, time0).clearance >= rs
        if statics is not None:
            cl = ob.clearance(
                jax.tree.map(lambda a: a[..., None, :] if a.ndim > curves.valid.ndim else a[..., None], curves),
                statics[0],
                statics[1],
            )
            ok = ok & jnp.all(cl >= rs, axis=-1)
        return ok

    def fitness(eps):
        ev = obj.branch_objective(start, goal, eps, p.objective, clear_ok)
        k0 = ph.curvature(ev.curves, 0.0)
        pen = p.curvature_weight * jnp.abs(k0 - kappa_join) / kmax
        return jnp.min(ev.J + jnp.where(jnp.isfinite(pen), pen, jnp.inf), axis=-1)

    lower, upper = obj.eps_bounds(start, goal)
    res = eda.minimize(fitness, lower, upper, key, n_pop=n_pop, n_gen=n_gen)
    ev = obj.branch_objective(start, goal, res.x, p.objective, clear_ok)
    k0 = ph.curvature(ev.curves, 0.0)
    score = ev.J + p.curvature_weight * jnp.abs(k0 - kappa_join) / kmax
    score = jnp.where(jnp.isfinite(score), score, jnp.inf)
    branch = jnp.argmin(jnp.where(ev.feasible, score, jnp.where(jnp.isfinite(ev.raw), ev.raw, jnp.inf) + 1e30))

    def k0_of(eps):
        c = ph._from_poses(start, goal, eps[0], eps[1])
        return ph.curvature(ph.take_branch(c, branch), 0.0)

    def gn(_, eps):
        g, grad = jax.value_and_grad(lambda e: k0_of(e) - kappa_join)(eps)
        gg = jnp.sum(grad * grad)
        step = jnp.where(gg > 0, g / jnp.where(gg > 0, gg, 1.0), 0.0) * grad
        new = jnp.clip(eps - step, 0.5 * lower, 2.0 * upper)
        return jnp.where(jnp.all(jnp.isfinite(new)), new, eps)

    eps_p = jax.lax.fori_loop(0, polish_steps, gn, res.x)
    evp = obj.branch_objective(start, goal, eps_p, p.objective, clear_ok)
    gap_p = jnp.abs(ph.curvature(ph.take_branch(evp.curves, branch), 0.0) - kappa_join)
    use_p = evp.feasible[branch] & (gap_p <= 1e-9 * kmax)
    feasible0 = ev.feasible[branch]
    eps = jnp.where(use_p, eps_p, res.x)
    curve = jax.tree.map(
        lambda a, b: jnp.where(use_p, a, b), ph.take_branch(evp.curves, branch), ph.take_branch(ev.curves, branch)
    )
    gap = jnp.where(use_p, gap_p, jnp.abs(k0[branch] - kappa_join))
    feasible = jnp.where(use_p, evp.feasible[branch], feasible0)
    J = jnp.where(use_p, evp.raw[branch], ev.raw[branch])
    return _Segment(curve, eps, feasible, use_p, gap, J)


# ---------------------------------------------------------------------------------------------
# the re-plan at a known detection


@partial(jax.jit, static_argnames=("n_pop", "n_gen"))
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

    Returns:
      :class:`ReplanResult`; times in it are absolute (the nominal leaves at time 0).
    """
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
    nominal_clear = ob.closest_approach(rest, obstacle, speed, 0.0).clearance
    path_conflict = nominal_clear < rs
    needed = cpa_conflict | path_conflict
    overlap = jnp.linalg.norm(obstacle.center - p_d) <= obstacle.radius
    a_ccw, a_cw, cone_ok = ob.avoidance_turns(p_d, head_d, speed, obstacle.center, obstacle.velocity, R)
    # when only the path test fires the straight heading is outside the cone: use a margin turn
    base = jnp.stack([a_ccw, a_cw])
    alphas = jnp.concatenate([base + m * jnp.array([1.0, -1.0], dtype) for m in TURN_MARGINS])
    alphas = jnp.clip(alphas, -0.9 * jnp.pi, 0.9 * jnp.pi)
    keys = jax.random.split(key, (alphas.shape[0], 2))

    def candidate(alpha, k):
        head_a = head_d + alpha
        w_a = speed * _unit(head_a) - obstacle.velocity
        r = obstacle.center - p_d
        t_c = jnp.sum(r * w_a) / jnp.maximum(jnp.sum(w_a * w_a), 1e-12)
        t_c = jnp.clip(t_c, 0.5 * jnp.linalg.norm(r) / speed, 4.0 * jnp.linalg.norm(r) / speed)
        p_i = p_d + speed * t_c * _unit(head_a)
        pose_i = jnp.concatenate([p_i, head_a[None]])

        def leg(carry, x):
            pose0, kappa_join, time0 = carry
            pose1, k_leg = x
            seg = _segment(pose0, pose1, kappa_join, obstacle, time0, statics, p, k_leg, n_pop, n_gen)
            nxt = (pose1, ph.curvature(seg.curve, 1.0), time0 + ph.arc_length(seg.curve) / speed)
            return nxt, seg

        _, segs = jax.lax.scan(leg, (start_d, kap_d, jnp.zeros((), dtype)), (jnp.stack([pose_i, goal]), k))
        s1, s2 = jax.tree.map(lambda a: a[0], segs), jax.tree.map(lambda a: a[1], segs)
        return s1, s2, p_i

    s1, s2, p_i = jax.vmap(candidate)(alphas, keys)
    feas = s1.feasible & s2.feasible
    score = jnp.where(feas, 1e3 * jnp.abs(alphas) + s1.J + s2.J, jnp.inf)
    fallback = jnp.where(jnp.isfinite(s1.J + s2.J), jnp.abs(alphas) + s1.J + s2.J, jnp.inf)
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
    cl_move = ob.closest_approach(flown, obstacle, speed, t_off).clearance
    cl_move = jnp.where(jnp.array([True, False]) & ~avoid, jnp.inf, cl_move)
    cl = jnp.min(cl_move)
    if statics is not None:
        segs_all = jax.tree.map(lambda a: a[..., None, :] if a.ndim > 1 else a[..., None], segments)
        cl_s = ob.clearance(segs_all, statics[0], statics[1])
        cl_s = jnp.where(segments.valid[:, None], cl_s, jnp.inf)
        cl = jnp.minimum(cl, jnp.min(cl_s))
    kmax_seg = jnp.where(segments.valid, ph.max_curvature(segments), 0.0)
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

    Returns:
      :class:`ReplanResult` (``status`` :data:`NOT_DETECTED` when the sensor never sees it;
      then segment 0 is the whole nominal path).  ``ValueError`` when the obstacle overlaps the
      UAV at time 0; an overlap at detection (``S_t <= R_o``) is the documented emergency
      status :data:`OVERLAP` with the nominal path kept.
    """
    from phjax import planner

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
    res = replan_at(nominal, t_d, tau_d, at_det, key_replan, params, statics, n_pop=n_pop, n_gen=n_gen)
    if not bool(found):
        res = res._replace(status=jnp.asarray(NOT_DETECTED, jnp.int32), needed=jnp.asarray(False))
    return res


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
