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
   uniform samples of the distance quintic + two Newton steps (:func:`phjax.obstacles.min_distance`).
   (``tests/replan_reference.py`` has the same measures on :class:`phjax.ph.PHQuintic` curves,
   the tests' reference decoder.)  Each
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
smallest score ``TURN_WEIGHT |alpha| + J`` is flown (:data:`TURN_WEIGHT` = 1e3).  If none is
feasible the result says so (``status = NO_AVOIDANCE``) and the flown path is the best
infeasible one.

**Turn order** (:data:`TURN_ORDER`).  Each minimal turn leaves the collision cone by one of its
edges: one passes *behind* the moving obstacle (turning away from the side it moves to), the
other in *front* of it, and the front-passing one is rarely feasible (docs/replan.md, "Turn
order": ``benchmarks/replan.py --compare-orders`` counts both on the Monte-Carlo encounters).
``turn_order="behind"`` (the default) flies the behind turn whenever it is feasible and tries the
other only when it is not (the rules of the air likewise keep a give-way aircraft from passing
ahead of the other): one EDA run for most avoidances, and almost always the turn that
evaluating every candidate would fly.  ``turn_order="smallest"`` is the paper's rule, the smallest
heading change: it evaluates the smaller turn alone when it passes behind, both at once when it
passes in front, and the other one only when the first fails or could still be beaten by it, so
it returns what evaluating every candidate turn would.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from phjax import _validate as V
from phjax import eda, ph, timing
from phjax import objective as obj
from phjax import obstacles as ob
from phjax._entry import entry_point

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
#: every candidate turn, bit for bit).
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

    def to_dict(self) -> dict:
        """Every field as plain values (NumPy arrays, 0-d as Python numbers; ``segments`` as
        their ``control_points`` and ``valid``), plus ``status_text`` (:data:`STATUS`).
        :func:`phjax.jsonable` turns the arrays into lists for ``json.dumps``."""
        from phjax import _results

        out = _results.plain(self)
        out["status_text"] = _status_text(self.status)
        return out

    def to_pandas(self):
        """A ``pandas.DataFrame`` with one row per re-plan (a vmapped batch flattened): the
        scalar fields, ``status_text``, and the vector fields as columns (``detect_point_x``,
        ``durations_segment1``, ``eps_segment2_eps0``, ...).  ``ImportError`` without pandas."""
        from phjax import _results

        batch = np.shape(self.status)
        fields = {k: getattr(self, k) for k in self._fields if k != "segments"}
        fields["status_text"] = np.asarray(_status_text(self.status), dtype=object).reshape(batch)
        joins = ("detection", "interrupt")
        suffixes = {"detect_point": ("x", "y"), "interrupt_point": ("x", "y"),
                    "durations": ("nominal", "segment1", "segment2"), "curvature_continuous": joins,
                    "join_curvature_gap": joins,
                    "eps": ("segment1_eps0", "segment1_eps1", "segment2_eps0", "segment2_eps1")}  # fmt: skip
        return _results.dataframe(_results.columns(fields, len(batch), suffixes), "replan")


def _status_text(status):
    codes = np.asarray(status)
    texts = [STATUS.get(int(c), f"unknown status {int(c)}") for c in codes.reshape(-1)]
    return texts[0] if codes.ndim == 0 else np.asarray(texts, dtype=object).reshape(codes.shape).tolist()


# ---------------------------------------------------------------------------------------------
# geometry helpers


#: :func:`phjax.ph.subdivide` (the nominal is split at the detection point).
subdivide = ph.subdivide


def _unit(a):
    return jnp.stack([jnp.cos(a), jnp.sin(a)], axis=-1)


# ---------------------------------------------------------------------------------------------
# fast, vectorised measures for the EDA fitness (the exact ones are used for the final check)

#: Uniform samples of the squared obstacle distance inside the fitness.
FIT_SAMPLES = 32
#: Gauss-Legendre nodes per piece of the bending-energy quadrature inside the fitness.
FIT_ENERGY_NODES = 8
#: Newton steps per stationary point of |kappa| in the fitness (rolled loops: compiled once).
FIT_NEWTON = 6
#: Grid points bracketing the roots of the curvature-continuity equation; refinement steps.
ROOT_GRID = 12
ROOT_STEPS_FIT = 4
ROOT_STEPS_FINAL = 30
#: Cap of ``|kappa(0) - kappa_join|/kappa_max`` in the curvature-continuity penalty.
GAP_CAP = 1e3


def _start_curvature_fn(start, goal, eps1, extra: int):
    r"""``eps0 -> kappa_b(0)`` of branch ``b`` of :func:`_per_branch`, elementwise:
    :func:`phjax.ph.end_curvature_parts` of :func:`phjax.ph.hermite_branch_parts` (a whole root
    iteration fuses into one kernel).  ``eps0``: ``batch + (K,) * extra + (4,)``; NaN where invalid."""
    wf = ph.hermite_branch_parts(start, goal, eps1, extra)

    def k0(eps0):
        w0x, w0y, w1x, w1y, _, _, ok = wf(eps0)
        return ph.end_curvature_parts(w0x, w0y, w1x, w1y, ok)

    return k0


def _start_curvature(c: ph.PHQuintic):
    """``kappa(0)`` of curves in the preimage form of the continuity root (NaN where invalid)."""
    return ph.end_curvature_parts(c.w0[..., 0], c.w0[..., 1], c.w1[..., 0], c.w1[..., 1], c.valid)


def _end_curvature(c: ph.PHQuintic):
    """``kappa(1)`` likewise."""
    return -ph.end_curvature_parts(c.w2[..., 0], c.w2[..., 1], c.w1[..., 0], c.w1[..., 1], c.valid)


def _per_branch(start, goal, eps0, eps1) -> ph.PHQuintic:
    """Branch ``b`` of the quintic with tangent lengths ``(eps0[..., b], eps1)``: batch ``(..., 4)``."""
    ts, tf = start[..., 2], goal[..., 2]
    d0 = (5.0 * eps0)[..., None] * jnp.stack([jnp.cos(ts), jnp.sin(ts)], axis=-1)[..., None, :]
    d1 = (5.0 * eps1)[..., None] * jnp.stack([jnp.cos(tf), jnp.sin(tf)], axis=-1)
    c = ph.hermite_branches(start[..., :2], goal[..., :2], d0, d1)
    ok = (eps0 > 0) & jnp.isfinite(eps0) & ((eps1 > 0) & jnp.isfinite(eps1))[..., None]
    return c._replace(valid=c.valid & ok)


def _exact_measures(c: ph.PHQuintic):
    """Length, max |kappa| and energy of the final check (:func:`phjax.ph.metrics`, a few curves)."""
    m = ph.metrics(c, small=True)
    return m.length, m.max_curvature, m.energy


def _exact_clearance(curves, obstacle, speed, time0, statics):
    """Exact moving + static clearance (:func:`phjax.obstacles.closest_approach`)."""
    cl = ob.closest_approach(curves, obstacle, speed, time0).clearance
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
        # a rolled loop: its body (one elementwise chain) is compiled once, not once per step
        a, b, fa, fb, _ = jax.lax.fori_loop(0, steps, body, (a, b, fa, fb, side0))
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


def _decode_segment(start, goal, genes, kappa_join, time0, obstacle, statics, p: ReplanParams, exact: bool,
                    measures=None):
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
    measure, clear = (_exact_measures, _exact_clearance) if measures is None else measures
    length, kap, energy = measure(curves)
    cl = clear(curves, obstacle, p.speed, time0[..., None], statics)
    raw = obj.path_cost(length, energy, p.objective)
    pen = jnp.where(ok_root, 0.0, p.curvature_weight * jnp.minimum(gap / kmax, GAP_CAP))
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
    violation: jax.Array  # 0 if feasible, else kappa excess / kappa_max + clearance deficit / max(R_s, 1)


def _fit_distance(qx, qy):
    """The fitness's minimum distance: :func:`phjax.obstacles.min_distance`, unbracketed (2 Newton steps)."""
    return ob.min_distance(qx, qy, FIT_SAMPLES, iterations=2, bracketed=False)[0]


def _fast_segment(start, goal, genes, kappa_join, time0, obstacle, statics, p: ReplanParams, lo0, hi0) -> _FastSeg:
    """The fitness decoder of one segment (``_decode_segment(..., exact=False)``'s ranking) on
    separate real and imaginary parts (structure of arrays).

    The same continuity root, branch choice and penalty; the measures from the power-basis
    coefficients of ``u, v``: exact length, the certified max |kappa| and the energy by
    :func:`phjax.ph.preimage_measures` (:data:`FIT_NEWTON` Newton steps per stationary point,
    1 x :data:`FIT_ENERGY_NODES` Gauss nodes per piece in the Cauchy variable), clearance from the
    power basis of ``q(t) = r(t) - c - v (tau0 + s(t)/V)`` (:func:`_fit_distance`).  No ``(..., 2)``
    pairs, stacks or gathers (fewer XLA kernels than the :class:`phjax.ph.PHQuintic`-based reference
    decoder ``_decode(..., exact=False)``, which it equals: J to 1e-12, same feasibility; tested).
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
    wf = ph.hermite_branch_parts(start, goal, e1, 0)
    k0f = _start_curvature_fn(start, goal, e1, 0)
    ok_root = found & (jnp.abs(k0f(root) - kappa_join[..., None]) <= tol)
    eps0 = jnp.where(ok_root, root, e0g[..., None])
    w0x, w0y, w1x, w1y, w2x, w2y, ok = wf(eps0)
    gap = jnp.abs(ph.end_curvature_parts(w0x, w0y, w1x, w1y, ok) - kappa_join[..., None])
    gap = jnp.where(jnp.isfinite(gap), gap, jnp.inf)
    k1 = -ph.end_curvature_parts(w2x, w2y, w1x, w1y, ok)
    k1 = jnp.where(jnp.isfinite(k1), k1, 0.0)  # as _decode: an undefined join curvature is 0
    a, b = ph.preimage_power_coefficients(w0x, w0y, w1x, w1y, w2x, w2y)
    n, sig = ph.curvature_polynomials((a, b))
    kap, energy, _ = ph.preimage_measures((a, b), ok, FIT_NEWTON, 1, FIT_ENERGY_NODES, small=True, rot=False)
    rx, ry, arc = ph.displacement_polynomials((a, b), sig)
    length = sum(arc[1:])
    sx, sy = start[..., 0, None], start[..., 1, None]
    t0 = time0[..., None]
    cen, vel = obstacle.center, obstacle.velocity
    vx, vy = vel[..., 0, None] / speed, vel[..., 1, None] / speed
    qx = (sx - cen[..., 0, None] - vel[..., 0, None] * t0,) + tuple(x - vx * c for x, c in zip(rx, arc[1:]))
    qy = (sy - cen[..., 1, None] - vel[..., 1, None] * t0,) + tuple(y - vy * c for y, c in zip(ry, arc[1:]))
    cl = _fit_distance(qx, qy) - obstacle.radius[..., None]
    if statics is not None:
        cxs, cys, rad = statics[0][:, 0], statics[0][:, 1], statics[1]
        ex = lambda c: c[..., None]  # noqa: E731
        px = (ex(sx) - cxs,) + tuple(ex(x) for x in rx)
        py = (ex(sy) - cys,) + tuple(ex(y) for y in ry)
        cl = jnp.minimum(cl, jnp.min(_fit_distance(px, py) - rad, axis=-1))
    bad = ~ok
    length, kap, energy = (jnp.where(bad, jnp.inf, x) for x in (length, kap, energy))
    cl = jnp.where(bad, -jnp.inf, cl)
    raw = obj.path_cost(length, energy, p.objective)
    pen = jnp.where(ok_root, 0.0, p.curvature_weight * jnp.minimum(gap / kmax, GAP_CAP))
    feas = ok & (kap <= kmax) & (cl >= rs) & jnp.isfinite(raw)
    score = jnp.where(feas, raw + pen, jnp.inf)
    bi = jnp.argmin(jnp.where(feas, score, jnp.where(jnp.isfinite(raw), raw + 1e30, jnp.inf)), axis=-1)
    pick = jnp.arange(4) == bi[..., None]  # one-hot select: no gathers
    tk = lambda x: jnp.sum(jnp.where(pick, x, jnp.zeros((), x.dtype)), axis=-1)  # noqa: E731
    excess = jnp.maximum(kap / kmax - 1.0, 0.0) + jnp.maximum(rs - cl, 0.0) / jnp.maximum(rs, 1.0)
    violation = jnp.where(feas, 0.0, jnp.where(jnp.isfinite(raw) & jnp.isfinite(excess), excess, jnp.inf))
    return _FastSeg(tk(score), tk(raw), jnp.any(pick & feas, axis=-1), tk(k1), tk(length), tk(violation))


def _decode_fast(genes, start_d, pose_i, goal, kap_d, obstacle, statics, p: ReplanParams, lower, upper):
    """The fitness of genes ``(..., 4)`` in the box ``[lower, upper]`` (``(4,)``): both segments by
    :func:`_fast_segment` in a ``lax.scan`` of length 2 (segment 2's join curvature and start time
    come from segment 1), so the decoder is compiled once
    -> ``(J, raw, violation)``, ``J = inf`` if infeasible (``violation`` of :class:`_FastSeg`, summed)."""
    speed = jnp.asarray(p.speed, genes.dtype)
    zero = jnp.zeros(genes.shape[:-1], genes.dtype)

    def leg(carry, x):
        kappa_join, time0 = carry
        st, gl, gn, lo0, hi0 = x
        seg = _fast_segment(st, gl, gn, kappa_join, time0, obstacle, statics, p, lo0, hi0)
        return (seg.end_curvature, time0 + seg.length / speed), (seg.J, seg.raw, seg.feasible, seg.violation)

    xs = (jnp.stack([start_d, pose_i]), jnp.stack([pose_i, goal]),
          jnp.stack([genes[..., :2], genes[..., 2:]]), jnp.stack([lower[0], lower[2]]), jnp.stack([upper[0], upper[2]]))
    _, (J, raw, feas, viol) = jax.lax.scan(leg, (kap_d + zero, zero), xs)
    return jnp.where(feas[0] & feas[1], J[0] + J[1], jnp.inf), raw[0] + raw[1], viol[0] + viol[1]


def _decode(genes, start_d, pose_i, goal, kap_d, obstacle, statics, p: ReplanParams, exact: bool, measures=None):
    """Genes ``(..., 4)`` = (eps0 selector, eps1) of segment 1 and of segment 2 -> both segments.

    The two segments run as a ``lax.scan`` of length 2 (segment 2's join curvature and start time
    come from segment 1), so the segment decoder is traced and compiled once.
    """
    speed = jnp.asarray(p.speed, genes.dtype)
    zero = jnp.zeros(genes.shape[:-1], genes.dtype)

    def leg(carry, x):
        kappa_join, time0 = carry
        st, gl, gn = x
        seg = _decode_segment(st, gl, gn, kappa_join, time0, obstacle, statics, p, exact, measures)
        k1 = _end_curvature(seg.curve)
        return (jnp.where(jnp.isfinite(k1), k1, 0.0), time0 + seg.length / speed), seg

    xs = (jnp.stack([start_d, pose_i]), jnp.stack([pose_i, goal]),
          jnp.stack([genes[..., :2], genes[..., 2:]]))
    _, segs = jax.lax.scan(leg, (kap_d + zero, zero), xs)
    return jax.tree.map(lambda a: a[0], segs), jax.tree.map(lambda a: a[1], segs)


# ---------------------------------------------------------------------------------------------
# the re-plan at a known detection, in stages: detection, conflict test, candidate turns,
# optimise, verify, choose (docs/replan.md)

#: Weight of the heading change in the score ``TURN_WEIGHT |alpha| + J`` of a feasible candidate
#: turn: a turn smaller by a milliradian beats any difference of the objectives.
TURN_WEIGHT = 1e3


class Detection(NamedTuple):
    """Stage 1: the UAV's state at detection.

    Attributes:
      before, rest: the nominal path up to and after the detection point.
      start: ``(3,)`` pose at detection ``(p_d, theta_d)``.  curvature: ``kappa_d`` there.
      goal: ``(3,)`` the nominal's end pose.
    """

    before: ph.PHQuintic
    rest: ph.PHQuintic
    start: jax.Array
    curvature: jax.Array
    goal: jax.Array


def detection(nominal: ph.PHQuintic, t_detect) -> Detection:
    """The nominal path split at the detection parameter ``t_detect`` and the state there."""
    t_detect = jnp.asarray(t_detect, nominal.dtype)
    rest = subdivide(nominal, t_detect, "right")
    head_d = ph.tangent_angle(nominal, t_detect)
    goal = jnp.concatenate([ph.control_points(nominal)[-1], ph.tangent_angle(nominal, 1.0)[None]])
    return Detection(subdivide(nominal, t_detect, "left"), rest, jnp.concatenate([rest.p0, head_d[None]]),
                     ph.curvature(nominal, t_detect), goal)  # fmt: skip


class Conflict(NamedTuple):
    """Stage 2: is an avoidance needed?  ``needed = cpa | path``; ``overlap``: the obstacle
    covers the UAV at detection (the emergency status)."""

    cpa: jax.Array
    path: jax.Array
    needed: jax.Array
    overlap: jax.Array


def conflict_test(det: Detection, obstacle: ob.Obstacle, p: ReplanParams) -> Conflict:
    """The velocity-obstacle test and the exact closest approach of the rest of the nominal path."""
    dtype = det.start.dtype
    speed, rs = jnp.asarray(p.speed, dtype), jnp.asarray(p.safety_radius, dtype)
    p_d = det.start[:2]
    t_star, d_min = ob.cpa(p_d, speed * _unit(det.start[2]), obstacle.center, obstacle.velocity)
    cpa_conflict = (t_star > 0) & (d_min < obstacle.radius + rs)
    path_conflict = ob.closest_approach(det.rest, obstacle, speed, 0.0).clearance < rs
    overlap = jnp.linalg.norm(obstacle.center - p_d) <= obstacle.radius
    return Conflict(cpa_conflict, path_conflict, cpa_conflict | path_conflict, overlap)


def candidate_turns(det: Detection, obstacle: ob.Obstacle, p: ReplanParams):
    """Stage 3: the two minimal cone-leaving turns plus their :data:`TURN_MARGINS`.

    Returns ``(alphas (2 len(TURN_MARGINS),), turn_angle)``: ``alphas[0::2]`` counter-clockwise,
    ``alphas[1::2]`` clockwise, clipped to ``+-0.9 pi``; ``turn_angle`` the smaller minimal turn.
    """
    dtype = det.start.dtype
    speed, rs = jnp.asarray(p.speed, dtype), jnp.asarray(p.safety_radius, dtype)
    a_ccw, a_cw, _ = ob.avoidance_turns(det.start[:2], det.start[2], speed, obstacle.center, obstacle.velocity,
                                        obstacle.radius + rs)  # fmt: skip
    # when only the path test fires the straight heading is outside the cone: a margin turn then
    base = jnp.stack([a_ccw, a_cw])
    alphas = jnp.concatenate([base + m * jnp.array([1.0, -1.0], dtype) for m in TURN_MARGINS])
    return jnp.clip(alphas, -0.9 * jnp.pi, 0.9 * jnp.pi), jnp.where(jnp.abs(a_ccw) <= jnp.abs(a_cw), a_ccw, a_cw)


def first_turn(det: Detection, obstacle: ob.Obstacle, alphas, turn_order: str):
    """Which minimal turn is evaluated first (module docstring, "Turn order") -> ``(first, together)``:
    ``together`` (``"smallest"`` only) evaluates both minimal turns before deciding."""
    r_los = obstacle.center - det.start[:2]
    drift = r_los[0] * obstacle.velocity[1] - r_los[1] * obstacle.velocity[0]  # > 0: obstacle moves CCW
    front = jnp.sign(alphas[:2]) * jnp.sign(drift) > 0  # the turn would pass in front of the obstacle
    smaller = jnp.where(jnp.abs(alphas[0]) <= jnp.abs(alphas[1]), 0, 1)
    if turn_order == "smallest":
        return smaller, front[smaller]
    first = jnp.where(front[0] & ~front[1], 1, jnp.where(front[1] & ~front[0], 0, smaller))
    return first, jnp.zeros((), bool)


def interrupt_pose(det: Detection, obstacle: ob.Obstacle, speed, alpha):
    """``(p_I, theta_a)`` of a turn ``alpha``: flying ``theta_a = theta_d + alpha`` from ``p_d`` for
    the time of closest approach ``t_c = r.w_a/|w_a|^2`` (clipped to ``[0.5, 4] |r|/V``)."""
    p_d = det.start[:2]
    head_a = det.start[2] + alpha
    w_a = speed * _unit(head_a) - obstacle.velocity
    r = obstacle.center - p_d
    t_c = jnp.sum(r * w_a) / jnp.maximum(jnp.sum(w_a * w_a), 1e-12)
    t_c = jnp.clip(t_c, 0.5 * jnp.linalg.norm(r) / speed, 4.0 * jnp.linalg.norm(r) / speed)
    return jnp.concatenate([p_d + speed * t_c * _unit(head_a), head_a[None]])


def avoidance_problem(det: Detection, pose_i, obstacle: ob.Obstacle, statics, p: ReplanParams,
                      graded: bool = True) -> eda.Problem:  # fmt: skip
    """The segments ``det.start -> pose_i -> det.goal`` of one candidate turn as an
    :class:`phjax.eda.Problem` (module docstring, step 4).

    Genes ``(n, 4)`` = (eps0 selector, eps1) of segment 1 and of segment 2 in the paper's box
    ``eps in [d/15, 2d/3]`` of each segment; the fitness is ``(f, v)``: ``f`` the score
    (:func:`_decode_fast`, ``inf`` if infeasible) and ``v`` the graded violation (relative curvature
    excess + clearance deficit), ``0`` where feasible; ``f`` alone when not ``graded``.
    """
    lo1, hi1 = obj.eps_bounds(det.start, pose_i)
    lo2, hi2 = obj.eps_bounds(pose_i, det.goal)
    lower, upper = jnp.concatenate([lo1, lo2]), jnp.concatenate([hi1, hi2])

    def fitness(genes):
        score, _, violation = _decode_fast(genes, det.start, pose_i, det.goal, det.curvature, obstacle, statics, p,
                                           lower, upper)  # fmt: skip
        return (score, violation) if graded else score

    return eda.Problem(lower, upper, fitness)


def optimise(problem: eda.Problem, key, algorithm: eda.Algorithm):
    """Stage 4: the EDA run of one candidate turn -> the pool ``(n_pop + 1, 4)``: its best, then its
    final population.  The one call of :func:`phjax.eda.minimize` in the re-planner."""
    res = eda.minimize(key, problem, algorithm)
    return jnp.concatenate([res.x[None], res.history_x[-1]])


def verify(pool, det: Detection, pose_i, obstacle: ob.Obstacle, statics, p: ReplanParams):
    """Stage 5: exact check of a pool of genes ``(m, 4)`` -> the segments ``(_Seg, _Seg)`` of its
    best exactly feasible member (of the smallest finite objective when none is feasible)."""
    e1, e2 = _decode(pool, det.start, pose_i, det.goal, det.curvature, obstacle, statics, p, True)
    ok = e1.feasible & e2.feasible
    tot = e1.raw + e2.raw
    j = jnp.where(jnp.any(ok), jnp.argmin(jnp.where(ok, e1.J + e2.J, jnp.inf)),
                  jnp.argmin(jnp.where(jnp.isfinite(tot), tot, jnp.inf)))  # fmt: skip
    return jax.tree.map(lambda a: a[j], (e1, e2))


class TurnResult(NamedTuple):
    """One candidate turn: ``best`` its EDA best exactly checked, ``pool`` the best exactly
    feasible member of its final population (both ``(_Seg, _Seg)``), ``interrupt`` ``p_I (2,)``."""

    best: tuple
    pool: tuple
    interrupt: jax.Array


def evaluate_turn(alpha, key, det: Detection, obstacle, statics, p: ReplanParams,
                  algorithm: eda.Algorithm) -> TurnResult:  # fmt: skip
    """Stages 4-5 for one candidate turn: optimise its segments, check the best and the pool exactly.

    The best and the pool are checked in one vmapped call (the best repeated to the pool's size),
    so the exact decoder is compiled once; each lane's result is that of checking it alone.
    """
    pose_i = interrupt_pose(det, obstacle, jnp.asarray(p.speed, det.start.dtype), alpha)
    # the improved variant ranks infeasible candidates by their violation; the paper's by the score
    problem = avoidance_problem(det, pose_i, obstacle, statics, p, graded=algorithm.name == "improved")
    pool = optimise(problem, key, algorithm)
    both = jnp.stack([jnp.broadcast_to(pool[:1], pool.shape), pool])
    checked = jax.vmap(lambda g: verify(g, det, pose_i, obstacle, statics, p))(both)
    lane = lambda k: jax.tree.map(lambda a: a[k], checked)  # noqa: E731
    return TurnResult(lane(0), lane(1), pose_i[:2])


def _unevaluated(result: TurnResult) -> TurnResult:
    """What a candidate turn that is not evaluated reports: infeasible, infinite objective, NaN eps."""
    z = jax.tree.map(lambda a: jnp.zeros(a.shape, a.dtype), result)
    inf = jnp.full(z.best[0].J.shape, jnp.inf, z.interrupt.dtype)
    fix = lambda seg: seg._replace(J=inf, raw=inf, eps=jnp.full(seg.eps.shape, jnp.nan, inf.dtype))  # noqa: E731
    return TurnResult(tuple(map(fix, z.best)), tuple(map(fix, z.pool)), z.interrupt)


def _turn_scores(segs, alphas):
    """``TURN_WEIGHT |alpha| + J`` of the feasible turns, ``inf`` elsewhere."""
    ok = segs[0].feasible & segs[1].feasible
    return jnp.where(ok, TURN_WEIGHT * jnp.abs(alphas) + segs[0].raw + segs[1].raw, jnp.inf)


def settle(turns: TurnResult, alphas, first, together):
    """Each evaluated turn's segments: its best, or its pool's best where the best fails the exact
    check and the turn (or, in a group checked together, any turn) could still win the score.

    Groups: the first minimal turn alone, then the other with the first's score as the bound (or
    both together, ``together``), then the margin turns together.  A turn whose ``TURN_WEIGHT |alpha|``
    alone exceeds a verified score cannot win (its objective is ``>= 0``) and is not re-checked.
    """
    a = jnp.abs(alphas)
    score_b = _turn_scores(turns.best, alphas)
    fails = ~jnp.isfinite(score_b)

    def group_recheck(sel):  # a group checked together: one decision for all its turns
        verified = jnp.min(jnp.where(sel, score_b, jnp.inf))
        return jnp.any(sel & fails & (TURN_WEIGHT * a < verified))

    idx = jnp.arange(alphas.shape[0])
    pair, margins = idx < 2, idx >= 2
    pick = lambda r: jax.tree.map(lambda x, y: jnp.where(r.reshape(r.shape + (1,) * (x.ndim - 1)), y, x),  # noqa: E731
                                  turns.best, turns.pool)
    first_alone = pick(fails & (idx == first))
    score_1 = jnp.min(jnp.where(idx == first, _turn_scores(first_alone, alphas), jnp.inf))
    alone = jnp.where(idx == first, fails, fails & (TURN_WEIGHT * a < score_1))
    recheck = jnp.where(pair, jnp.where(together, group_recheck(pair), alone), group_recheck(margins))
    return pick(recheck)


def _wanted(k, turns: TurnResult, alphas, first, together, avoid, turn_order: str):
    """Is the ``k``-th turn of the schedule (first minimal, other minimal, margins) evaluated?"""
    segs = settle(turns, alphas, first, together)
    pair_score = jnp.min(_turn_scores(segs, alphas)[:2])
    score_1 = jnp.min(jnp.where(jnp.arange(alphas.shape[0]) == first, _turn_scores(segs, alphas), jnp.inf))
    if turn_order == "smallest":  # the other one could still win the score
        go_other = together | (TURN_WEIGHT * jnp.abs(alphas[1 - first]) <= score_1)
    else:  # the preferred turn wins whenever it is feasible
        go_other = ~jnp.isfinite(score_1)
    return avoid & jnp.where(k == 0, True, jnp.where(k == 1, go_other, ~jnp.isfinite(pair_score)))


def search_turns(det: Detection, obstacle, statics, p: ReplanParams, alphas, key, avoid, turn_order: str,
                 algorithm: eda.Algorithm):  # fmt: skip
    """Stages 4-5 over the candidate turns, in the schedule of the turn order: one turn per step of
    one ``lax.while_loop``, so the EDA and the exact check are compiled once (docs/replan.md).

    Returns the settled segments ``(_Seg, _Seg)`` with a leading axis of the turns and the
    interrupt points ``(n, 2)``; unevaluated turns are infeasible with infinite objective.
    """
    keys = jax.random.split(key, alphas.shape[0])
    first, together = first_turn(det, obstacle, alphas, turn_order)
    order = jnp.concatenate([jnp.stack([first, 1 - first]), jnp.arange(2, alphas.shape[0])])
    one = lambda a, k: evaluate_turn(a, k, det, obstacle, statics, p, algorithm)  # noqa: E731
    blank = _unevaluated(jax.eval_shape(one, alphas[0], keys[0]))
    turns = jax.tree.map(lambda a: jnp.broadcast_to(a, alphas.shape + a.shape), blank)

    def cond(state):
        k, turns = state
        return (k < alphas.shape[0]) & _wanted(k, turns, alphas, first, together, avoid, turn_order)

    def body(state):
        k, turns = state
        i = order[k]
        new = one(alphas[i], keys[i])
        return k + 1, jax.tree.map(lambda all_, x: all_.at[i].set(x), turns, new)

    _, turns = jax.lax.while_loop(cond, body, (jnp.zeros((), jnp.int32), turns))
    return settle(turns, alphas, first, together), turns.interrupt


def choose(segs, alphas):
    """Stage 6: the feasible turn of smallest ``TURN_WEIGHT |alpha| + J``; when none is feasible the
    one of smallest ``|alpha| + J`` (the best infeasible one)."""
    s1, s2 = segs
    feas = s1.feasible & s2.feasible
    fallback = jnp.where(jnp.isfinite(s1.raw + s2.raw), jnp.abs(alphas) + s1.raw + s2.raw, jnp.inf)
    return jnp.where(jnp.any(feas), jnp.argmin(_turn_scores(segs, alphas)), jnp.argmin(fallback))


# one encounter's program is latency-bound (phjax._entry); a batch of encounters is
# phjax.montecarlo's, a vmap of this one's function
@entry_point(static_argnames=("n_pop", "n_gen", "stall", "turn_order", "variant"), latency_bound=True)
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
    variant: str = eda.DEFAULT_VARIANT,
) -> ReplanResult:
    """Re-plan at a known detection (unchecked, traceable, vmappable; see module docstring).

    Stages: :func:`detection`, :func:`conflict_test`, :func:`candidate_turns`,
    :func:`search_turns` (:func:`optimise` and :func:`verify` per turn), :func:`choose`, then the
    exact check of the flown path (:func:`_flown_result`).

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
      variant: the EDA of each candidate turn, ``"improved"`` or ``"paper"`` (static).

    Returns:
      :class:`ReplanResult`; times in it are absolute (the nominal leaves at time 0).
    """
    _check_turn_order(turn_order)
    p = ReplanParams() if params is None else params
    det = detection(nominal, t_detect)
    conflict = conflict_test(det, obstacle, p)
    alphas, turn_angle = candidate_turns(det, obstacle, p)
    avoid = conflict.needed & ~conflict.overlap
    algorithm = eda.make(variant, n_pop=n_pop, n_gen=n_gen, stall=stall)
    segs, interrupts = search_turns(det, obstacle, statics, p, alphas, key, avoid, turn_order, algorithm)
    i = choose(segs, alphas)
    chosen = jax.tree.map(lambda a: a[i], segs)
    return _flown_result(det, conflict, chosen, detect_time, obstacle, statics, p, turn_angle,
                         jnp.where(avoid, alphas[i], 0.0), jnp.where(avoid, interrupts[i], jnp.nan))  # fmt: skip


def _flown_result(det: Detection, conflict: Conflict, chosen, detect_time, obstacle, statics, p: ReplanParams,
                  turn_angle, flown_turn, interrupt) -> ReplanResult:
    """The flown path (nominal to detection, the chosen segments or the rest of the nominal) and its
    exact check: clearance from the moving and the static obstacles, maximum curvature, joins."""
    dtype = det.start.dtype
    speed, rs = jnp.asarray(p.speed, dtype), jnp.asarray(p.safety_radius, dtype)
    c1, c2 = chosen
    avoid = conflict.needed & ~conflict.overlap
    seg1 = jax.tree.map(lambda a: jnp.where(avoid, a, jnp.zeros_like(a)), c1.curve)
    seg1 = seg1._replace(valid=c1.curve.valid & avoid)
    seg2 = jax.tree.map(lambda a, b: jnp.where(avoid, a, b), c2.curve, det.rest)
    segments = jax.tree.map(lambda *xs: jnp.stack(xs), det.before, seg1, seg2)
    durations = jnp.stack(
        [
            detect_time * jnp.ones((), dtype),
            jnp.where(avoid, ph.arc_length(c1.curve) / speed, 0.0),
            ph.arc_length(seg2) / speed,
        ]
    )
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
    kmax_seg = jnp.where(segments.valid, ph.metrics(segments, small=True).max_curvature, 0.0)
    both = c1.feasible & c2.feasible
    status = jnp.where(conflict.overlap, OVERLAP,
                       jnp.where(~conflict.needed, CLEAR, jnp.where(both, AVOIDED, NO_AVOIDANCE)))  # fmt: skip
    gaps = jnp.where(
        avoid,
        jnp.stack([c1.gap, jnp.abs(ph.curvature(c1.curve, 1.0) - ph.curvature(c2.curve, 0.0))]),
        jnp.zeros(2, dtype),
    )
    return ReplanResult(
        status=status.astype(jnp.int32),
        segments=segments,
        durations=durations,
        detect_time=jnp.asarray(detect_time, dtype),
        detect_point=det.start[:2],
        detect_heading=det.start[2],
        turn_angle=turn_angle,
        flown_turn=flown_turn,
        interrupt_point=interrupt,
        needed=conflict.needed,
        cpa_conflict=conflict.cpa,
        path_conflict=conflict.path,
        feasible=jnp.where(avoid, both, cl >= rs),
        curvature_continuous=jnp.where(avoid, jnp.stack([c1.continuous, c2.continuous]), jnp.array([True, True])),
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
    variant: str = eda.DEFAULT_VARIANT,
    seed: int | None = None,
) -> ReplanResult:
    """Fly ``start -> goal``, detect ``obstacle`` within ``detect_distance`` and re-plan around it.

    Plans the nominal path with :func:`phjax.planner.plan` (unless ``nominal`` is given), finds
    the detection by the sensor model :func:`phjax.obstacles.first_within`, and calls
    :func:`replan_at` (module docstring).  Checked: ``ValueError`` names a bad field.

    Args:
      start, goal: ``(3,)`` poses ``(x, y, heading rad)``.
      obstacle: one :class:`phjax.Obstacle` (centre at time 0, radius, velocity).
      speed: UAV speed ``V > 0``.  detect_distance: ``S_t > 0``.  safety_radius: ``R_s >= 0``.
      kappa_max: curvature bound.  statics: optional ``(centers (K, 2), radii (K,))`` (``radii``
        may be one number) or a static :class:`phjax.Obstacle` of ``K`` circles.
      key: one PRNG key (default ``jax.random.key(0)``).  seed: an integer in
        ``[0, 2**32 - 1]`` instead of ``key`` (``seed=3`` is ``key=jax.random.key(3)``; give one
        of the two).
      n_pop, n_gen, stall: the EDA of each candidate turn (see :func:`replan_at`).
      turn_order: ``"behind"`` (default) or ``"smallest"``, see :data:`TURN_ORDER`.
      variant: the EDA of the nominal plan and of each candidate turn: ``"improved"`` (default)
        or ``"paper"``.

    Returns:
      :class:`ReplanResult` (``status`` :data:`NOT_DETECTED` when the sensor never sees it;
      then segment 0 is the whole nominal path).  ``ValueError`` when the obstacle overlaps the
      UAV at time 0; an overlap at detection (``S_t <= R_o``) is the documented emergency
      status :data:`OVERLAP` with the nominal path kept.
    """
    from phjax import planner

    key = V.prng_key(key, seed)
    V.check_single_key(key)
    _check_turn_order(turn_order)
    if variant not in eda.VARIANTS:
        raise ValueError(f"variant must be one of {eda.VARIANTS}, got {variant!r}")
    eda.make(variant, n_pop=n_pop, n_gen=n_gen, stall=stall)  # a bad size is named before any work
    # every check on host values: a bad input costs no compilation
    start = V.as_float_host("start", start)
    dtype = start.dtype
    goal = V.as_float_host("goal", goal, dtype)
    for name, x in (("start", start), ("goal", goal)):
        V.check_trailing(name, x, 3)
        V.check_finite(name, x)
        if x.ndim != 1:
            raise ValueError(f"{name} must be one pose of shape (3,), got shape {tuple(x.shape)}")
    if np.array_equal(np.asarray(start)[:2], np.asarray(goal)[:2]):
        raise ValueError(f"start and goal positions must differ, both are {np.asarray(start)[:2]}")
    scalars = {}
    for name, val in (("speed", speed), ("detect_distance", detect_distance), ("safety_radius", safety_radius),
                      ("kappa_max", kappa_max)):  # fmt: skip
        arr = V.as_float_host(name, val, dtype)
        if arr.ndim != 0:
            raise ValueError(f"{name} must be a scalar, got shape {tuple(arr.shape)}: {val!r}")
        scalars[name] = arr
    speed, detect_distance, safety_radius, kappa_max = scalars.values()
    V.check_positive("speed", speed)
    V.check_positive("detect_distance", detect_distance)
    V.check_nonnegative("safety_radius", safety_radius)
    V.check_positive("kappa_max", kappa_max)
    if nominal is not None and not (isinstance(nominal, ph.PHQuintic) and nominal.batch_shape == ()):
        got = f"a PHQuintic of batch shape {nominal.batch_shape}" if isinstance(nominal, ph.PHQuintic) else (
            f"{type(nominal).__name__} {nominal!r:.60}")  # fmt: skip
        raise ValueError(f"nominal must be one phjax.PHQuintic (no batch axes, e.g. plan(...).curve), got {got}")
    if not isinstance(obstacle, ob.Obstacle):
        raise ValueError(f"obstacle must be a phjax.Obstacle, got {type(obstacle).__name__}")
    parts = {}
    for field, size in (("center", 2), ("radius", 0), ("velocity", 2)):
        arr = V.as_float_host(f"obstacle.{field}", getattr(obstacle, field), dtype)
        if arr.shape != (size,) * (size > 0):
            raise ValueError(f"obstacle must be a single obstacle: obstacle.{field} must have shape "
                             f"{(size,) * (size > 0)}, got {tuple(arr.shape)}")  # fmt: skip
        V.check_finite(f"obstacle.{field}", arr)
        parts[field] = arr
    V.check_nonnegative("obstacle.radius", parts["radius"])
    gap0 = float(np.hypot(*(np.asarray(parts["center"], float) - np.asarray(start, float)[:2])))
    if gap0 <= float(parts["radius"]):
        raise ValueError(
            f"obstacle overlaps the UAV at time 0: centre distance {gap0:.6g} <= radius {float(parts['radius']):.6g}"
        )
    statics = _check_statics(statics, dtype)
    obstacle = ob.Obstacle(*(jnp.asarray(parts[f], dtype) for f in ("center", "radius", "velocity")))
    start, goal = jnp.asarray(start, dtype), jnp.asarray(goal, dtype)
    key = jax.random.key(0) if key is None else key
    key_plan, key_replan = jax.random.split(key)
    if nominal is None:
        nominal = planner.plan(start, goal, kappa_max, key_plan, variant=variant).curve
    params = ReplanParams(
        jnp.asarray(speed, dtype), jnp.asarray(safety_radius, dtype),
        obj.ObjectiveParams(kappa_max=jnp.asarray(kappa_max, dtype)),
    )  # fmt: skip
    found, t_d, tau_d = ob.first_within(nominal, obstacle, jnp.asarray(detect_distance, dtype), params.speed)
    at_det = obstacle._replace(center=ob.position_at(obstacle, tau_d))
    res = replan_at(nominal, t_d, tau_d, at_det, key_replan, params, statics, n_pop=n_pop, n_gen=n_gen,
                    stall=stall, turn_order=turn_order, variant=variant)
    if not bool(found):
        res = res._replace(status=jnp.asarray(NOT_DETECTED, jnp.int32), needed=jnp.asarray(False))
    return res


def _check_statics(statics, dtype):
    """The checked static circles of :func:`replan`: None, or ``(centers (K, 2), radii (K,))`` from
    a ``(centers, radii)`` pair (``radii`` may be one number for all) or a static
    :class:`phjax.Obstacle`; a ValueError names ``statics.*`` for a bad type, shape or value."""
    if statics is None:
        return None
    if isinstance(statics, ob.Obstacle):
        centers, radii = ob.static_arrays(statics, dtype, "statics")
        return jnp.asarray(centers.reshape(-1, 2)), jnp.asarray(radii.reshape(-1))
    if not (isinstance(statics, (tuple, list)) and len(statics) == 2):
        raise ValueError(f"statics must be a (centers (K, 2), radii (K,)) pair or a static phjax.Obstacle, "
                         f"got {type(statics).__name__} {statics!r:.60}")  # fmt: skip
    centers = V.as_float_host("statics.centers", statics[0], dtype)
    radii = V.as_float_host("statics.radii", statics[1], dtype)
    V.check_trailing("statics.centers", centers, 2)
    V.check_finite("statics.centers", centers)
    V.check_nonnegative("statics.radii", radii)
    if radii.ndim != 0 and radii.shape != centers.shape[:-1]:
        raise ValueError(f"statics.radii must have one radius per centre: statics.centers has "
                         f"{centers.shape[:-1]} centre(s), statics.radii has shape "
                         f"{tuple(radii.shape)}")  # fmt: skip
    xp = np if isinstance(radii, np.ndarray) else jnp
    radii = xp.broadcast_to(radii, centers.shape[:-1])
    return jnp.asarray(centers.reshape(-1, 2)), jnp.asarray(radii.reshape(-1))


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
    The three segments are sampled in one compiled call, their times padded to a power of two
    (one program for every result whose longest segment needs the same bucket of samples).
    """
    valid = np.asarray(res.segments.valid)
    durations = np.asarray(res.durations, np.float64)
    taus = {}
    for k in range(3):
        dur = float(durations[k])
        if not bool(valid[k]) or not dur > 0:
            continue
        n = max(int(np.ceil(dur / dt)), 1)
        taus[k] = np.linspace(0.0, dur, n + 1)[: -1 if k < 2 else None]
    if not taus:
        raise ValueError("flown_samples: the result has no segment of positive duration to sample")
    width = max(64, 1 << (max(len(t) for t in taus.values()) - 1).bit_length())
    grid = np.zeros((3, width))
    for k, tau in taus.items():
        grid[k, : len(tau)] = tau
    dtype = res.segments.dtype
    st = _segment_states(res.segments, np.asarray(speed, dtype), grid.astype(dtype))  # host casts: no programs
    xy, heading, curvature = np.asarray(st.xy), np.asarray(st.heading), np.asarray(st.curvature)
    rows, t_off = [], 0.0
    for k, tau in taus.items():
        m = len(tau)
        rows.append(np.column_stack([t_off + tau, xy[k, :m, 0], xy[k, :m, 1], heading[k, :m], curvature[k, :m]]))
        t_off += float(durations[k])
    return np.concatenate(rows, axis=0)


@entry_point
def _segment_states(segments, speed, times):
    """The three segments' states at their own times, ``times (3, n)``, in one program (an
    entry point: a cached run loads it instead of tracing the vmapped parametrisation)."""
    return jax.vmap(timing.state_at_time, in_axes=(0, None, 0))(segments, speed, times)
