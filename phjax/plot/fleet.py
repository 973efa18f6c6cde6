"""Figures for :func:`phjax.plan_fleet`: paths, separation over time, and a small GIF."""

from __future__ import annotations

import numpy as np
from matplotlib.patches import Circle

__all__ = ["fleet_samples", "paths", "animate"]


def fleet_samples(result, n_times: int = 201):
    """Common times ``(n_times,)``, positions ``(M, n_times, 2)`` (a 3D fleet: ``(M, n_times, 3)``)
    and all pairwise distances.

    Returns:
      ``(times, xy, dist)`` with ``dist`` of shape ``(M, M, n_times)`` (``inf`` on the diagonal).
    """
    import jax

    from phjax.fleet import fleet_states, spatial_points

    t_end = float(np.max(np.asarray(result.evaluation.arrival_time)))
    times = np.linspace(0.0, t_end, n_times)
    if np.shape(result.start)[-1] == 5:
        xy = np.asarray(jax.jit(spatial_points)(result.curves, result.evaluation.speed,
                                                np.asarray(times, result.curves.dtype)))  # fmt: skip
    else:
        xy = np.asarray(fleet_states(result, times).xy)
    diff = xy[:, None] - xy[None, :]
    dist = np.linalg.norm(diff, axis=-1)
    m = xy.shape[0]
    dist[np.arange(m), np.arange(m)] = np.inf
    return times, xy, dist


def _obstacle_centers(result, times):
    """Obstacle centres ``(len(times), K, 2)`` at ``times`` (each ``c + v t``; a result without
    ``velocities`` has static obstacles)."""
    import jax.numpy as jnp

    from phjax.obstacles import Obstacle, position_at

    centers = np.asarray(result.centers).reshape(-1, 2)
    vel = getattr(result, "velocities", None)
    vel = np.zeros_like(centers) if vel is None else np.asarray(vel).reshape(-1, 2)
    obs = Obstacle(jnp.asarray(centers), jnp.asarray(result.radii), jnp.asarray(vel))
    return np.asarray(position_at(obs, np.asarray(times)[:, None]), float)  # (T, K, 2)


def _draw_scene(ax, result, xy, times):
    """Paths, starts, goals and the obstacles at ``times[0]`` (a moving one with its dashed track
    over ``times``); returns the UAV colours and the obstacle patches."""
    m = xy.shape[0]
    from matplotlib import colormaps

    colors = colormaps["tab10"](np.arange(m) % 10)
    track = _obstacle_centers(result, times)
    patches = []
    for k, r in enumerate(np.asarray(result.radii)):
        patches.append(ax.add_patch(Circle(track[0, k], r, color="0.6", alpha=0.5, lw=0)))
        if np.any(track[-1, k] != track[0, k]):
            ax.plot(track[:, k, 0], track[:, k, 1], "--", color="0.5", lw=0.8)
    for i in range(m):
        ax.plot(xy[i, :, 0], xy[i, :, 1], color=colors[i], lw=1.2, label=f"UAV {i}")
        s, g = np.asarray(result.start)[i], np.asarray(result.goal)[i]
        ax.plot(*s[:2], "o", color=colors[i], ms=4)
        ax.plot(*g[:2], "s", color=colors[i], ms=4)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return colors, patches


def paths(result, n_times: int = 201):
    """Paths with safety circles at the closest-approach instant, and separation against time.

    Left: every UAV's path (start o, goal square), the obstacles (grey; a moving one at time 0
    with its track dashed) and the safety circles (radius ``R_s``) of all UAVs at the time the
    closest pair is closest.  Right: the smallest
    pairwise distance over time, with the limit ``2 R_s``.

    Returns:
      matplotlib ``Figure``.
    """
    times, xy, dist = fleet_samples(result, n_times)
    rs = float(np.asarray(result.params.safety_radius))
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4.5), layout="constrained")
    ax, ax2 = fig.subplots(1, 2)
    colors, _ = _draw_scene(ax, result, xy, times)
    dmin_t = dist.min(axis=(0, 1)) if xy.shape[0] > 1 else np.full_like(times, np.inf)
    k = int(np.argmin(dmin_t))
    for i in range(xy.shape[0]):
        ax.add_patch(Circle(xy[i, k], rs, fill=False, color=colors[i], lw=0.8))
    status = "feasible" if bool(result.feasible) else "INFEASIBLE"
    ax.set_title(f"{xy.shape[0]} UAVs, {result.mode} arrival ({status})")
    if xy.shape[0] <= 10:
        ax.legend(fontsize=7, loc="best")
    ax2.plot(times, dmin_t, label="min pairwise distance")
    ax2.axhline(2 * rs, color="r", ls="--", label="2 R_s")
    ax2.axvline(times[k], color="0.5", lw=0.6)
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("distance (m)")
    bound = float(np.asarray(result.min_separation_bound))
    ax2.set_title(f"certified min separation {bound:.2f} m")
    ax2.legend(fontsize=8)
    return fig


def animate(result, path, frames: int = 40, fps: int = 10, dpi: int = 100):
    """Write a GIF of the fleet flying (matplotlib ``PillowWriter``); returns ``path``.

    Each frame shows the paths, the UAVs' current positions and their safety circles, and the
    obstacles where they are; at the default ``dpi`` the frames are 520 x 520 px, axis labels
    inside.
    """
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.figure import Figure

    times, xy, _ = fleet_samples(result, frames)
    rs = float(np.asarray(result.params.safety_radius))
    fig = Figure(figsize=(5.2, 5.2), layout="constrained")
    ax = fig.add_subplot()
    colors, patches = _draw_scene(ax, result, xy, times)
    track = _obstacle_centers(result, times)
    dots = [ax.plot([], [], "o", color=colors[i], ms=3)[0] for i in range(xy.shape[0])]
    rings = [
        ax.add_patch(Circle(xy[i, 0], rs, fill=False, color=colors[i], lw=0.8))
        for i in range(xy.shape[0])
    ]
    title = ax.set_title("")

    def update(k):
        for i, (d, r) in enumerate(zip(dots, rings, strict=True)):
            d.set_data([xy[i, k, 0]], [xy[i, k, 1]])
            r.center = tuple(xy[i, k])
        for j, p in enumerate(patches):
            p.center = tuple(track[k, j])
        title.set_text(f"t = {times[k]:.1f} s")
        return [*dots, *rings, *patches, title]

    anim = FuncAnimation(fig, update, frames=len(times), blit=False)
    anim.save(str(path), writer=PillowWriter(fps=fps), dpi=dpi)
    return path
