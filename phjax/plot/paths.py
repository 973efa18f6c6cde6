"""One path on one set of axes: :func:`path` (exported as :func:`phjax.plot.path`)."""

from __future__ import annotations

import numpy as np

__all__ = ["path"]


def _samples(source, n: int):
    """Samples (flattened to rows) and the start / goal poses to mark."""
    from phjax import ph
    from phjax.planner import PlanResult
    from phjax.replanning import ReplanResult
    from phjax.sampling import PathSamples, path_samples

    if isinstance(source, ReplanResult):  # the flown path: its valid segments
        source = source.segments
    if isinstance(source, PathSamples):
        smp = source
    elif isinstance(source, (PlanResult, ph.PHQuintic)):
        smp = path_samples(source, n=n)
    else:
        raise ValueError(
            f"path draws a PlanResult, ReplanResult, PHQuintic or PathSamples, got {type(source).__name__}"
        )
    rows = [np.asarray(a).reshape(-1, np.shape(a)[-1]) for a in (smp.x, smp.y, smp.heading)]
    ok = np.isfinite(rows[0]).all(axis=1)  # a skipped (invalid) segment is NaN
    x, y, h = (r[ok] for r in rows)
    if isinstance(source, PlanResult):
        poses = np.concatenate([np.asarray(source.start).reshape(-1, 3), np.asarray(source.goal).reshape(-1, 3)])
    elif len(x):  # a chain of segments (a re-plan) or a batch: the ends of each row
        poses = np.concatenate([np.stack([x[:, 0], y[:, 0], h[:, 0]], 1), np.stack([x[:, -1], y[:, -1], h[:, -1]], 1)])
    else:
        poses = np.zeros((0, 3))
    return x, y, poses


def path(source, ax=None, *, n: int = 200, poses: bool = True, arrow_length: float | None = None, **line_kwargs):
    """Draw one path (or a batch of paths) in the plane, with start and goal pose arrows.

    Args:
      source: a :class:`phjax.PlanResult` (its curve, and its ``start`` / ``goal`` poses), a
        :class:`phjax.ReplanResult` (the flown segments), a :class:`phjax.PHQuintic` or
        :class:`phjax.sampling.PathSamples`.
      ax: matplotlib ``Axes`` to draw on; default a new figure's (no pyplot, no display needed).
      n: samples per curve (:func:`phjax.path_samples`).
      poses: draw an arrow at each start and goal pose, pointing along its heading.
      arrow_length: arrow length in metres; default 8 % of the larger extent of the path.
      line_kwargs: passed to ``Axes.plot`` (``color``, ``label``, ``lw``, ...).

    Returns:
      the ``Axes``: equal aspect, axes labelled ``x (m)`` / ``y (m)``.

    Example:
      >>> import phjax
      >>> c = phjax.take_branch(phjax.from_poses([0.0, 0, 0], [300.0, 100, 0], 100.0, 100.0), 0)
      >>> phjax.plot.path(c).get_xlabel()
      'x (m)'
    """
    x, y, marks = _samples(source, n)
    if ax is None:
        from matplotlib.figure import Figure

        ax = Figure(figsize=(6.4, 4.8), layout="constrained").add_subplot(1, 1, 1)
    kw = {"color": "tab:blue", "lw": 1.8, **line_kwargs}
    label = kw.pop("label", None)
    for k, (xr, yr) in enumerate(zip(x, y)):
        (line,) = ax.plot(xr, yr, label=label if k == 0 else None, **kw)
        kw["color"] = line.get_color()  # one colour for a batch or a chain
    if poses and len(marks):
        if arrow_length is None:
            span = max(np.ptp(x) if x.size else 0.0, np.ptp(y) if y.size else 0.0, 1.0)
            arrow_length = 0.08 * span
        u, v = arrow_length * np.cos(marks[:, 2]), arrow_length * np.sin(marks[:, 2])
        ax.quiver(marks[:, 0], marks[:, 1], u, v, angles="xy", scale_units="xy", scale=1.0, color="k",
                  width=0.004, zorder=5)  # fmt: skip
        ax.plot(marks[:, 0], marks[:, 1], "ko", ms=3, zorder=6)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    return ax
