"""Figures of a spatial plan (:func:`phjax.spatial.plan`): the path in 3D with its ground track, and
altitude, curvature, torsion and climb angle against arc length with the bounds drawn; of a 3D
fleet (:func:`phjax.plan_fleet` with 3D poses): the paths with their ground tracks, altitude and
separation against time."""

from __future__ import annotations

import numpy as np

__all__ = ["path3d", "profiles", "fleet3d"]


def _one(result):
    import jax

    if np.ndim(result.J) == 0:
        return result
    return jax.tree.map(lambda a: a.reshape((-1,) + a.shape[np.ndim(result.J) :])[0] if np.ndim(a) else a, result)


def _samples(result, samples: int):
    from phjax import spatial as S

    r = _one(result)
    t = np.linspace(0.0, 1.0, samples)
    return {
        "t": t,
        "s": np.asarray(S.arc_length_at(r.curve, t)),
        "xyz": np.asarray(S.evaluate(r.curve, t)),
        "kappa": np.asarray(S.curvature(r.curve, t)),
        "tau": np.asarray(S.torsion(r.curve, t)),
        "gamma": np.degrees(np.asarray(S.climb_angle(r.curve, t))),
    }, r


def _draw_path(ax, xyz, floor: float, color, label: str, track_label: str | None = None) -> None:
    """One path ``xyz (K, 3)`` on a 3D axis, its ground track at ``z = floor`` (dashed) and the
    verticals at its ends; axes labelled in m."""
    ax.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], color=color, lw=2, label=label)
    ax.plot(xyz[:, 0], xyz[:, 1], np.full(len(xyz), floor), color=color, alpha=0.5, lw=1, ls="--",
            label=track_label)  # fmt: skip
    for p in (xyz[0], xyz[-1]):
        ax.plot([p[0], p[0]], [p[1], p[1]], [floor, p[2]], color="0.7", lw=0.6)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")


def path3d(result, samples: int = 301, title: str | None = None):
    """The planned path in 3D (x, y, z in the plan's length unit) with its ground track (z at the
    lowest altitude), the start and goal poses' tangents and the control polygon."""
    import matplotlib.pyplot as plt

    from phjax import spatial as S

    d, r = _samples(result, samples)
    xyz = d["xyz"]
    fig = plt.figure(figsize=(7.0, 5.6))
    ax = fig.add_subplot(projection="3d")
    floor = float(min(xyz[:, 2].min(), 0.0))
    _draw_path(ax, xyz, floor, "C0", "PH quintic path", "ground track")
    cp = np.asarray(S.control_points(r.curve))
    ax.plot(cp[:, 0], cp[:, 1], cp[:, 2], "o:", color="C1", ms=3, lw=0.8, label="control polygon")
    status = "feasible" if bool(r.feasible) else "infeasible"
    ax.set_title(title or f"spatial plan: s = {float(r.length):.1f}, J = {float(r.J):.4f} ({status})", fontsize=9)
    ax.legend(loc="upper left", fontsize=8)
    return fig


def profiles(result, samples: int = 401, title: str | None = None):
    """Altitude, curvature, torsion and climb angle against arc length, with the plan's bounds."""
    import matplotlib.pyplot as plt

    d, r = _samples(result, samples)
    c = r.constraints
    fig, axes = plt.subplots(4, 1, figsize=(6.4, 8.0), sharex=True)
    s = d["s"]
    axes[0].plot(s, d["xyz"][:, 2], color="C0")
    axes[0].set_ylabel("altitude z (m)")
    axes[1].plot(s, d["kappa"], color="C0")
    axes[1].axhline(float(c.kappa_max), color="C3", ls="--", lw=1, label=r"$\kappa_{max}$")
    axes[1].set_ylabel(r"curvature $\kappa$ (1/m)")
    axes[2].plot(s, d["tau"], color="C0")
    if np.isfinite(float(c.torsion_max)):
        for sign in (1, -1):
            axes[2].axhline(sign * float(c.torsion_max), color="C3", ls="--", lw=1)
    axes[2].set_ylabel(r"torsion $\tau$ (1/m)")
    axes[3].plot(s, d["gamma"], color="C0")
    for g in (c.gamma_min, c.gamma_max):
        if abs(float(g)) < np.pi / 2 - 1e-9:
            axes[3].axhline(np.degrees(float(g)), color="C3", ls="--", lw=1)
    axes[3].set_ylabel(r"climb angle $\gamma$ (deg)")
    axes[3].set_xlabel("arc length s (m)")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[1].legend(loc="upper right", fontsize=8)
    fig.suptitle(title or "spatial plan: profiles along the path (bounds dashed)")
    fig.tight_layout()
    return fig


def fleet3d(result, n_times: int = 201, title: str | None = None):
    """A 3D fleet: every UAV's path with its ground track (dashed, at the lowest altitude) and the
    UAVs' positions at the closest approach (left); altitude against time (top right); the
    smallest pairwise distance against time with the limit ``2 R_s`` (bottom right)."""
    import matplotlib.pyplot as plt

    from phjax.plot.fleet import fleet_samples

    times, xyz, dist = fleet_samples(result, n_times)
    m = xyz.shape[0]
    colors = plt.cm.tab10(np.arange(m) % 10)
    rs = float(np.asarray(result.params.safety_radius))
    dmin_t = dist.min(axis=(0, 1)) if m > 1 else np.full_like(times, np.inf)
    k = int(np.argmin(dmin_t))
    fig = plt.figure(figsize=(12.0, 5.6))
    grid = fig.add_gridspec(2, 2, width_ratios=(1.35, 1.0))
    ax = fig.add_subplot(grid[:, 0], projection="3d")
    floor = float(min(xyz[..., 2].min(), 0.0))
    for i in range(m):
        _draw_path(ax, xyz[i], floor, colors[i], f"UAV {i}", "ground track" if i == 0 else None)
        ax.plot(*xyz[i, k], "o", color=colors[i], ms=5)
    status = "feasible" if bool(result.feasible) else "INFEASIBLE"
    ax.set_title(title or f"{m} UAVs in 3D, {result.mode} arrival ({status}); dots: closest approach", fontsize=9)
    if m <= 10:
        ax.legend(loc="upper left", fontsize=7)
    ax_z, ax_d = fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
    for i in range(m):
        ax_z.plot(times, xyz[i, :, 2], color=colors[i], label=f"UAV {i}")
    ax_z.set_ylabel("altitude z (m)")
    ax_d.plot(times, dmin_t, color="C0", label="min pairwise distance")
    ax_d.axhline(2 * rs, color="C3", ls="--", label="2 R_s")
    ax_d.axvline(times[k], color="0.5", lw=0.6)
    bound = float(np.asarray(result.min_separation_bound))
    ax_d.set_title(f"certified min separation {bound:.2f} m", fontsize=9)
    ax_d.set_ylabel("distance (m)")
    ax_d.set_xlabel("time (s)")
    ax_d.legend(fontsize=8)
    for a in (ax_z, ax_d):
        a.grid(alpha=0.3)
    fig.tight_layout()
    return fig
