"""Figures of an online re-plan: the encounter (paper Fig. 12) and an animation of it."""

from __future__ import annotations

import numpy as np

__all__ = ["closest_approach", "encounter", "encounter_animation", "result_figure"]


def _obstacle_xy(center0, velocity, t):
    return np.asarray(center0, float)[None, :] + np.outer(np.atleast_1d(t), np.asarray(velocity, float))


def closest_approach(samples, center0, velocity, radius):
    """The clearance ``|UAV - obstacle| - R_o`` at every sample and its minimum.

    Args:
      samples: ``(n, 5)`` rows ``(t, x, y, heading, curvature)`` of the flown path.
      center0, velocity, radius: obstacle centre at time 0 (m), velocity (m/s), radius ``R_o`` (m).

    Returns:
      ``(clearance (n,), k)``: the clearance (m) and the index of its minimum.
    """
    samples = np.asarray(samples, float)
    track = _obstacle_xy(center0, velocity, samples[:, 0])
    clearance = np.linalg.norm(samples[:, 1:3] - track, axis=-1) - float(radius)
    return clearance, int(np.argmin(clearance))


def encounter(samples, nominal_xy, center0, velocity, radius, events, ax=None, safety_radius=None):
    """The encounter (like Fig. 12): paths, the UAV and the obstacle at the closest approach, and
    the clearance against time.

    Map: nominal path, flown path, obstacle track; the obstacle (radius ``R_o``, outline) where
    the sensor sees it; at the closest approach the obstacle (solid) and the UAV with its safety
    disc ``R_s`` (dashed), joined by the clearance line and its value; the detection and
    interrupt points, start and goal; every mark in the legend.  Second panel (an inset when
    ``ax`` is given): the clearance against time with ``R_s``, the detection and the closest
    approach.

    Args:
      samples: ``(n, 5)`` rows ``(t, x, y, heading, curvature)`` of the flown path.
      nominal_xy: ``(m, 2)`` points of the nominal path, or None.
      center0, velocity, radius: obstacle centre at time 0 (m), velocity (m/s), radius (m).
      events: dict with ``detect_point``, ``interrupt_point`` (or None), ``detect_time`` (s)
        and optionally ``min_clearance`` (m, the exact value; default: the samples' minimum).
      ax: an Axes to draw the map on (default: a new Figure with two panels).
      safety_radius: ``R_s`` (m), or None (no safety disc, no limit line).

    Returns:
      The matplotlib Figure.
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Rectangle

    samples = np.asarray(samples, float)
    t = samples[:, 0]
    clearance, k = closest_approach(samples, center0, velocity, radius)
    cl_min = float(events.get("min_clearance", clearance[k]))
    rs = None if safety_radius is None else float(safety_radius)
    zoom = None
    if ax is None:
        fig = Figure(figsize=(11.0, 7.5), layout="constrained")
        grid = fig.add_gridspec(2, 2, width_ratios=[1.25, 1], height_ratios=[1.3, 1])
        ax = fig.add_subplot(grid[:, 0])
        zoom, ax_t = fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
    else:
        fig = ax.figure
        ax_t = ax.inset_axes([0.62, 0.06, 0.35, 0.22])
    track = _obstacle_xy(center0, velocity, t)
    td = float(events.get("detect_time", 0.0))
    uav, obs = samples[k, 1:3], track[k]
    edge = obs + (uav - obs) * radius / max(float(np.linalg.norm(uav - obs)), 1e-12)
    for a, full in ((ax, True), (zoom, False)):
        if a is None:
            continue
        if nominal_xy is not None:
            a.plot(nominal_xy[:, 0], nominal_xy[:, 1], "k--", lw=1, label="nominal PH path")
        a.plot(samples[:, 1], samples[:, 2], "b-", lw=2, label="flown path")
        a.plot(track[:, 0], track[:, 1], "r:", lw=1, label="obstacle track")
        c_det = _obstacle_xy(center0, velocity, td)[0]
        a.add_patch(Circle(c_det, radius, fill=False, ec="r", ls=":", lw=1.2,
                           label=f"obstacle at detection (t = {td:.2f} s)"))
        a.add_patch(Circle(obs, radius, color="r", alpha=0.35, lw=0,
                           label=f"obstacle at closest approach (t = {t[k]:.2f} s, R_o = {radius:g} m)"))
        a.plot(*uav, "bo", ms=5, label="UAV at closest approach")
        if rs is not None and rs > 0:
            a.add_patch(Circle(uav, rs, fill=False, ec="b", ls="--", lw=1,
                               label=f"UAV safety disc (R_s = {rs:g} m)"))
        a.plot([edge[0], uav[0]], [edge[1], uav[1]], "k-", lw=1.5, label=f"clearance {cl_min:.3f} m")
        a.plot(*events["detect_point"], "go", ms=7, label="detection point")
        if events.get("interrupt_point") is not None:
            a.plot(*events["interrupt_point"], "ms", ms=7, mfc="none", mew=1.5, label="interrupt point")
        a.set_xlabel("x (m)")
        a.set_ylabel("y (m)")
        if full:
            a.plot(*samples[0, 1:3], "k^", ms=6, label="start")
            a.plot(*samples[-1, 1:3], "kv", ms=6, label="goal")
            a.set_aspect("equal", adjustable="datalim")
            a.set_title("online re-planning around a moving obstacle")
    if zoom is not None:
        mid = 0.5 * (uav + obs)
        half = 2.2 * (radius + (rs or 0.0)) + 0.5 * float(np.linalg.norm(uav - obs))
        zoom.set_xlim(mid[0] - half, mid[0] + half)
        zoom.set_ylim(mid[1] - half, mid[1] + half)
        zoom.set_aspect("equal")
        zoom.annotate(f"clearance {cl_min:.3f} m", xy=(0.5 * (edge[0] + uav[0]), 0.5 * (edge[1] + uav[1])),
                      xytext=(25, -35), textcoords="offset points", fontsize=9,
                      arrowprops=dict(arrowstyle="->", lw=0.8))
        zoom.set_title(f"closest approach, t = {t[k]:.2f} s", fontsize=10)
        ax.add_patch(Rectangle(mid - half, 2 * half, 2 * half, fill=False, ec="0.4", lw=0.8, label="zoomed area"))
    else:
        ax.annotate(f"clearance {cl_min:.3f} m", xy=(uav[0], uav[1]), xytext=(30, -30),
                    textcoords="offset points", fontsize=8, arrowprops=dict(arrowstyle="->", lw=0.8))
    ax.legend(loc="upper left", fontsize=7, framealpha=0.9)
    ax_t.plot(t, clearance, "b-", lw=1.2, label="clearance |UAV - obstacle| - R_o")
    if rs is not None:
        ax_t.axhline(rs, color="r", ls="--", lw=1, label=f"R_s = {rs:g} m")
    ax_t.axvline(td, color="g", lw=0.8, label=f"detection (t = {td:.2f} s)")
    ax_t.plot(t[k], clearance[k], "ko", ms=4, label=f"closest approach ({cl_min:.3f} m)")
    ax_t.set_xlabel("time (s)")
    ax_t.set_ylabel("clearance (m)")
    ax_t.set_ylim(0.0, min(float(clearance.max()), max(12.0 * (rs or 5.0), 4.0 * float(clearance[k]))))
    ax_t.set_title("clearance against time", fontsize=10)
    ax_t.legend(fontsize=7, loc="upper right")
    ax_t.grid(alpha=0.3)
    return fig


def result_figure(result, obstacle, speed, safety_radius=None, nominal=None, dt: float = 0.1):
    """:func:`encounter` of a :class:`phjax.ReplanResult` (one encounter).

    Args:
      result: the re-plan; obstacle: its :class:`phjax.Obstacle`; speed: the UAV speed (m/s).
      safety_radius: ``R_s`` (m) for the safety disc, or None.
      nominal: the nominal :class:`phjax.PHQuintic` (drawn dashed), or None.
      dt: sample spacing of the flown path (s).
    """
    from phjax import ph
    from phjax import replanning as rp

    samples = rp.flown_samples(result, speed, dt)
    ip = np.asarray(result.interrupt_point, float)
    events = {
        "detect_point": np.asarray(result.detect_point, float),
        "interrupt_point": ip if np.all(np.isfinite(ip)) else None,
        "detect_time": float(result.detect_time),
        "min_clearance": float(result.min_clearance),
    }
    nominal_xy = None if nominal is None else np.asarray(ph.evaluate(nominal, np.linspace(0.0, 1.0, 200)))
    return encounter(samples, nominal_xy, np.asarray(obstacle.center), np.asarray(obstacle.velocity),
                     float(np.asarray(obstacle.radius)), events, safety_radius=safety_radius)


def encounter_animation(samples, center0, velocity, radius, path, frames: int = 40, fps: int = 10,
                        safety_radius=None, dpi: int = 100):
    """Write a GIF of the encounter (matplotlib PillowWriter) to ``path``; returns ``path``.

    Each frame: the flown path, the UAV (with its safety disc ``R_s`` when given), the obstacle
    and the current clearance.  At the default ``dpi`` the frames are 500 x 560 px.
    """
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    samples = np.asarray(samples, float)
    fig = Figure(figsize=(5.0, 5.6), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(samples[:, 1], samples[:, 2], "b-", lw=1, alpha=0.4, label="flown path")
    track = _obstacle_xy(center0, velocity, samples[:, 0])
    clearance, _ = closest_approach(samples, center0, velocity, radius)
    lo = np.minimum(samples[:, 1:3].min(0), track.min(0)) - radius
    hi = np.maximum(samples[:, 1:3].max(0), track.max(0)) + radius
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    (uav,) = ax.plot([], [], "bo", label="UAV")
    disc = ax.add_patch(Circle(track[0], radius, color="r", alpha=0.4, lw=0, label="obstacle"))
    ring = None
    if safety_radius is not None and safety_radius > 0:
        ring = ax.add_patch(Circle(samples[0, 1:3], safety_radius, fill=False, ec="b", ls="--", lw=0.8,
                                   label="safety disc R_s"))
    ax.legend(loc="upper left", fontsize=7)
    title = ax.set_title("")
    idx = np.linspace(0, len(samples) - 1, frames).astype(int)

    def draw(i):
        j = idx[i]
        uav.set_data([samples[j, 1]], [samples[j, 2]])
        disc.center = tuple(track[j])
        if ring is not None:
            ring.center = tuple(samples[j, 1:3])
        title.set_text(f"t = {samples[j, 0]:.1f} s, clearance {clearance[j]:.1f} m")
        return uav, disc

    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    anim.save(str(path), writer=PillowWriter(fps=fps), dpi=dpi)
    return path
