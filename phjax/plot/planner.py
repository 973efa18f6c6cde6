"""Figures of a single-UAV plan (:func:`phjax.plan`): the paper's Figs 9-11.

* :func:`trajectories` -- Fig. 9: the trajectories of the last generation's ``N`` individuals.
* :func:`curvature_profiles` -- Fig. 10: their curvature against arc length, with ``+-kappa_max``.
* :func:`fitness_history` -- Fig. 11: the best fitness per generation.

Each takes one (unbatched) :class:`phjax.PlanResult` and returns a matplotlib ``Figure``.
"""

from __future__ import annotations

import numpy as np

from phjax import objective as obj
from phjax import ph

__all__ = ["generation_curves", "trajectories", "curvature_profiles", "fitness_history"]


def _figure(width: float = 6.4, height: float = 4.8):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    return fig, fig.add_subplot(1, 1, 1)


def _one(result):
    if np.ndim(result.J) != 0:
        raise ValueError(f"result must be one plan (batch shape ()), got {np.shape(result.J)}")


def generation_curves(result, generation: int = -1):
    """The chosen branch of each individual of one generation, and its feasibility.

    Returns:
      ``(curves, feasible, J)`` with batch ``(n_pop,)``.
    """
    _one(result)
    eps = result.history_x[generation]
    J, feas, _, _, curves = obj.chosen_branches(result.start, result.goal, eps, result.objective)
    return curves, np.asarray(feas), np.asarray(J)


def trajectories(result, generation: int = -1, samples: int = 201, title: str | None = None, obstacles=None,
                 clearance: float = 0.0, speed: float | None = None):  # fmt: skip
    """Fig. 9: the ``N`` trajectories of a generation (default the last); best in bold.

    Infeasible individuals (no branch meets ``kappa_max``, or, with ``obstacles``, the branch that
    meets it passes closer than ``clearance``) are dashed grey.  ``obstacles`` (a
    :class:`phjax.Obstacle`, as planned around with ``clearance`` and ``speed``) are drawn as
    grey discs with the clearance ring dashed; a moving one (orange) at time 0 (dotted outline) and
    where it is at the best path's closest approach (disc, ring, velocity arrow), the UAV there a
    red dot.
    """
    curves, feas, _ = generation_curves(result, generation)
    if obstacles is not None:  # an individual's branch closer than the clearance is infeasible too
        from phjax import obstacles as O

        obs = O.obstacle(np.asarray(obstacles.center), np.asarray(obstacles.radius), np.asarray(obstacles.velocity))
        near = np.asarray(O.min_flight_clearance(curves, obs, 1.0 if speed is None else speed)) < clearance
        feas = feas & ~near
    t = np.linspace(0.0, 1.0, samples)
    xy = np.asarray(ph.evaluate(curves, t))
    fig, ax = _figure()
    for i in range(xy.shape[0]):
        style = dict(color="tab:blue", lw=0.9, alpha=0.7) if feas[i] else dict(
            color="0.6", lw=0.8, ls="--")
        ax.plot(xy[i, :, 0], xy[i, :, 1], **style)
    best = np.asarray(ph.evaluate(result.curve, t))
    ax.plot(best[:, 0], best[:, 1], color="tab:red", lw=2.0,
            label=f"best: eps = ({float(result.eps[0]):.1f}, {float(result.eps[1]):.1f})")  # fmt: skip
    if obstacles is not None:
        _draw_obstacles(ax, result.curve, obstacles, clearance, speed)
    for pose, mark in ((result.start, "o"), (result.goal, "s")):
        p = np.asarray(pose)
        ax.plot(p[0], p[1], "k" + mark, ms=5)
        ax.arrow(p[0], p[1], 30 * np.cos(p[2]), 30 * np.sin(p[2]), head_width=8, color="k")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"Trajectories of generation {_gen(result, generation)} (N = {xy.shape[0]})")
    ax.legend(loc="best", fontsize="small")
    return fig


def _draw_obstacles(ax, curve, obstacles, clearance: float, speed: float | None) -> None:
    """The circles of :func:`trajectories`, each kind labelled once in the legend."""
    from matplotlib.patches import Circle

    from phjax import obstacles as O

    centers = np.asarray(obstacles.center, float).reshape(-1, 2)
    radii = np.broadcast_to(np.asarray(obstacles.radius, float), centers.shape[:1])
    velocities = np.broadcast_to(np.asarray(obstacles.velocity, float).reshape(-1, 2), centers.shape)
    moving = np.any(velocities != 0, axis=-1)
    at = centers.copy()
    if moving.any():  # where each moving circle is when the UAV passes closest to it
        cpa = O.closest_approach(curve, O.obstacle(centers, radii, velocities), 1.0 if speed is None else speed)
        time = np.asarray(cpa.time, float)
        at[moving] = centers[moving] + velocities[moving] * time[moving, None]
        uav = np.asarray(ph.evaluate(curve, np.asarray(cpa.t)[moving]), float).reshape(-1, 2)
        ax.plot(uav[:, 0], uav[:, 1], "o", color="tab:red", ms=4, label="UAV at closest approach")
    used: set = set()

    def once(name):  # each kind in the legend once
        if name in used:
            return None
        used.add(name)
        return name

    for k in range(centers.shape[0]):
        c, r = at[k], radii[k]
        name = once("obstacle at closest approach" if moving[k] else "obstacle")
        color = "tab:orange" if moving[k] else "0.45"
        ax.add_patch(Circle(c, r, color=color, alpha=0.45, lw=0, label=name))
        if clearance > 0:
            ring = once(f"clearance {clearance:g} m")
            ax.add_patch(Circle(c, r + clearance, fill=False, ec="0.3", ls="--", lw=1.0, label=ring))
        if moving[k]:
            ax.add_patch(Circle(centers[k], r, fill=False, ec=color, ls=":", lw=1.0, label=once("obstacle at t = 0")))
            v = velocities[k] * 10.0
            ax.annotate("", xy=c + v, xytext=c, arrowprops=dict(arrowstyle="->", color=color, lw=1.2))
            ax.plot([], [], color=color, lw=1.2, label=once("velocity x 10 s"))
        ax.update_datalim([c - r - clearance, c + r + clearance])


def _gen(result, generation):
    n = result.history_x.shape[0]
    return generation % n


def curvature_profiles(result, generation: int = -1, samples: int = 201, title: str | None = None):
    """Fig. 10: signed curvature against arc length for the trajectories of :func:`trajectories`."""
    curves, feas, _ = generation_curves(result, generation)
    t = np.linspace(0.0, 1.0, samples)
    s = np.asarray(ph.arc_length_at(curves, t))
    k = np.asarray(ph.curvature(curves, t))
    fig, ax = _figure()
    for i in range(s.shape[0]):
        style = dict(color="tab:blue", lw=0.9, alpha=0.7) if feas[i] else dict(
            color="0.6", lw=0.8, ls="--")
        ax.plot(s[i], k[i], **style)
    ax.plot(np.asarray(ph.arc_length_at(result.curve, t)), np.asarray(ph.curvature(result.curve, t)),
            color="tab:red", lw=2.0, label="best")
    km = float(result.objective.kappa_max)
    for sgn in (1, -1):
        ax.axhline(sgn * km, color="k", ls=":", lw=1.0, label="+-kappa_max" if sgn > 0 else None)
    ax.set_xlabel("arc length s (m)")
    ax.set_ylabel("curvature kappa (1/m)")
    ax.set_title(title or "Curvature along the trajectories")
    ax.legend(loc="best", fontsize="small")
    return fig


def fitness_history(result, title: str | None = None):
    """Fig. 11: the best fitness ``J`` after initialisation (generation 0) and each generation."""
    _one(result)
    h = np.asarray(result.history_f)
    fig, ax = _figure(5.6, 4.0)
    gens = np.arange(h.shape[0])
    ok = np.isfinite(h)
    ax.plot(gens[ok], h[ok], "o-", color="tab:blue")
    ax.set_xlabel("generation")
    ax.set_ylabel("best fitness J = lam1 s + lam2 E (-)")
    ax.set_title(title or "Best individual fitness per generation")
    ax.grid(True, alpha=0.3)
    return fig
