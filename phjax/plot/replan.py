"""Figures of an online re-plan: the encounter (paper Fig. 12) and an animation of it."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

__all__ = ["encounter", "encounter_animation"]


def _obstacle_xy(center0, velocity, t):
    return np.asarray(center0)[None, :] + np.outer(t, np.asarray(velocity))


def encounter(samples, nominal_xy, center0, velocity, radius, events, ax=None):
    """Flown trajectory, nominal path, obstacle track and the events (like Fig. 12).

    Args:
      samples: ``(n, 5)`` rows ``(t, x, y, heading, curvature)`` of the flown path.
      nominal_xy: ``(m, 2)`` points of the nominal path.
      center0, velocity, radius: obstacle centre at time 0 (m), velocity (m/s), radius (m).
      events: dict with ``detect_point``, ``interrupt_point`` (or None), ``detect_time``.

    Returns:
      The matplotlib Figure.
    """
    fig, ax = (ax.figure, ax) if ax is not None else plt.subplots(figsize=(6, 7))
    t = samples[:, 0]
    ax.plot(nominal_xy[:, 0], nominal_xy[:, 1], "k--", lw=1, label="nominal PH path")
    ax.plot(samples[:, 1], samples[:, 2], "b-", lw=2, label="flown path")
    track = _obstacle_xy(center0, velocity, t)
    ax.plot(track[:, 0], track[:, 1], "r:", lw=1, label="obstacle track")
    td = events.get("detect_time", 0.0)
    for tk, alpha in ((td, 0.35), (t[-1], 0.15)):
        c = _obstacle_xy(center0, velocity, np.array([tk]))[0]
        ax.add_patch(Circle(c, radius, color="r", alpha=alpha))
    pd = events["detect_point"]
    ax.plot(*pd, "go", label="detection point")
    if events.get("interrupt_point") is not None:
        ax.plot(*events["interrupt_point"], "ms", label="interrupt point")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal")
    ax.legend(loc="best", fontsize=8)
    ax.set_title("online re-planning around a moving obstacle")
    return fig


def encounter_animation(samples, center0, velocity, radius, path, frames: int = 40, fps: int = 10):
    """Write a small GIF of the encounter (matplotlib PillowWriter) to ``path``."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    fig, ax = plt.subplots(figsize=(4, 4.5), dpi=60)
    ax.plot(samples[:, 1], samples[:, 2], "b-", lw=1, alpha=0.4)
    track = _obstacle_xy(center0, velocity, samples[:, 0])
    lo = np.minimum(samples[:, 1:3].min(0), track.min(0)) - radius
    hi = np.maximum(samples[:, 1:3].max(0), track.max(0)) + radius
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    uav, = ax.plot([], [], "bo")
    disc = Circle(track[0], radius, color="r", alpha=0.4)
    ax.add_patch(disc)
    idx = np.linspace(0, len(samples) - 1, frames).astype(int)

    def draw(i):
        j = idx[i]
        uav.set_data([samples[j, 1]], [samples[j, 2]])
        disc.center = tuple(track[j])
        ax.set_title(f"t = {samples[j, 0]:.1f} s", fontsize=9)
        return uav, disc

    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    anim.save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path
