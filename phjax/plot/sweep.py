"""Figures of :class:`phjax.sweeps.SweepResult`: a field over two axes (heat map) or one axis."""

from __future__ import annotations

import numpy as np

__all__ = ["heatmap", "lines"]

_UNITS = {
    "max_curvature": "max curvature (1/m)",
    "length": "length (m)",
    "energy": "bending energy (1/m)",
    "objective": "objective J (-)",
    "J": "objective J (-)",
    "rotation_index": "abs. rotation index (-)",
    "theta_s": "theta_s (deg)",
    "theta_f": "theta_f (deg)",
    "kappa_max": "kappa_max (1/m)",
    "lambda1": "lambda1 (1/m)",
    "lambda2": "lambda2 (m)",
    "distance": "distance (m)",
    "obstacle_x": "obstacle x (m)",
    "obstacle_y": "obstacle y (m)",
    "clearance": "clearance (m)",
    "branch": "branch (index)",
    "n_evals": "evaluations (-)",
    "problem": "problem (index)",
    "case": "case (index)",
}
_EPS = ("eps", "eps0", "eps1")
#: cells up to this many are annotated with their values
ANNOTATE_MAX_CELLS = 120


def _label(name: str, eps_unit: str) -> str:
    if name in _EPS:
        return f"{name} ({eps_unit})"
    return _UNITS.get(name, f"{name} (-)")


def _slice(result, field: str, keep: tuple[str, ...], at: dict | None):
    if field not in result.data:
        raise ValueError(f"field {field!r} not stored (fields: {sorted(result.data)})")
    for ax in keep:
        if ax not in result.axes:
            raise ValueError(f"axis {ax!r} not in the result's axes {result.axes}")
    at = dict(at or {})
    for k in at:
        if k not in result.axes:
            raise ValueError(f"at: axis {k!r} not in the result's axes {result.axes}")
    idx = tuple(slice(None) if ax in keep else int(at.get(ax, 0)) for ax in result.axes)
    arr = np.asarray(result.data[field])[idx]
    order = [ax for ax in result.axes if ax in keep]
    return np.transpose(arr, [order.index(k) for k in keep])


def _coords(result, ax):
    c = np.asarray(result.coords[ax], dtype=float)
    return np.degrees(c) if ax in ("theta_s", "theta_f") else c


def heatmap(result, field: str = "max_curvature", x: str | None = None, y: str | None = None,
            at: dict | None = None, log: bool = True, title: str | None = None, eps_unit: str = "m",
            annotate: bool | None = None):
    """``field`` over axes ``y`` (rows) x ``x`` (columns), other axes at index ``at`` (default 0).

    Defaults: the last two axes longer than 1.  Invalid cells (``inf``) are left blank; cells
    that are infeasible (the ``feasible`` field, where stored, else ``inf``) are marked with a
    cross and named in the legend.  Each cell is annotated with its value when ``annotate``
    (default: at most :data:`ANNOTATE_MAX_CELLS` cells).

    Args:
      eps_unit: the unit of eps axes (``"m"``, or ``"fraction of d"`` for a ``relative`` sweep).

    Returns:
      Figure with one image axis and a colour bar.
    """
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    long = [ax for ax, n in zip(result.axes, result.shape, strict=True) if n > 1]
    if x is None or y is None:
        if len(long) < 2:
            raise ValueError(f"heatmap needs two axes longer than 1, got {result.axes} {result.shape}")
        y, x = (y or long[-2]), (x or long[-1])
    z = np.asarray(_slice(result, field, (y, x), at), float)
    if "feasible" in result.data:
        infeasible = ~np.asarray(_slice(result, "feasible", (y, x), at), bool)
    else:
        infeasible = ~np.isfinite(z)
    z = np.where(np.isfinite(z), z, np.nan)
    fig = Figure(figsize=(6.4, 4.8), layout="constrained")
    ax = fig.add_subplot()
    pos = z[np.isfinite(z) & (z > 0)]
    norm = LogNorm(pos.min(), pos.max()) if log and pos.size and pos.min() < pos.max() else None
    im = ax.imshow(z, origin="lower", aspect="auto", norm=norm, cmap="viridis")
    if annotate if annotate is not None else z.size <= ANNOTATE_MAX_CELLS:
        size = 7 if z.size <= 64 else 6
        for (i, j), v in np.ndenumerate(z):
            if np.isfinite(v):
                light = im.norm(v) < 0.55  # white text on the dark end of viridis
                ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=size,
                        color="white" if light else "black")
    if infeasible.any():
        rows, cols = np.nonzero(infeasible)
        ax.plot(cols, rows, "x", color="red", ms=9, mew=1.5, ls="none",
                label=f"infeasible ({infeasible.sum()} of {infeasible.size})")
        ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.14), fontsize=7, frameon=False)
    xs, ys = _coords(result, x), _coords(result, y)
    ax.set_xticks(range(len(xs)), [f"{v:.3g}" for v in xs], fontsize=7)
    ax.set_yticks(range(len(ys)), [f"{v:.3g}" for v in ys], fontsize=7)
    ax.set_xlabel(_label(x, eps_unit))
    ax.set_ylabel(_label(y, eps_unit))
    fig.colorbar(im, ax=ax, label=_label(field, eps_unit))
    ax.set_title(title or field)
    return fig


def lines(result, field: str = "max_curvature", x: str | None = None, hue: str | None = None,
          at: dict | None = None, log: bool = True, title: str | None = None, eps_unit: str = "m"):
    """``field`` against axis ``x``, one line per value of axis ``hue`` (optional); ``eps_unit``
    as in :func:`heatmap`.

    Returns:
      Figure with one axis.
    """
    from matplotlib.figure import Figure

    long = [ax for ax, n in zip(result.axes, result.shape, strict=True) if n > 1]
    if x is None:
        if not long:
            raise ValueError("lines needs an axis longer than 1")
        x = long[0]
    keep = (x,) if hue is None else (hue, x)
    z = _slice(result, field, keep, at)
    z = z[None] if hue is None else z
    fig = Figure(figsize=(6, 4.2), layout="constrained")
    ax = fig.add_subplot()
    xs = _coords(result, x)
    hues = _coords(result, hue) if hue is not None else [None]
    for h, row in zip(hues, z, strict=True):
        ax.plot(xs, row, "o-", ms=3, label=None if h is None else f"{hue} = {h:.3g}")
    ax.set_xlabel(_label(x, eps_unit))
    ax.set_ylabel(_label(field, eps_unit))
    if log:
        ax.set_yscale("log")
    if hue is not None:
        ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    ax.set_title(title or field)
    return fig
