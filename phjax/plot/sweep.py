"""Figures of :class:`phjax.sweeps.SweepResult`: a field over two axes (heat map) or one axis."""

from __future__ import annotations

import numpy as np

__all__ = ["heatmap", "lines"]

_UNITS = {
    "max_curvature": "max curvature (1/m)",
    "length": "length (m)",
    "energy": "bending energy (1/m)",
    "objective": "objective J",
    "rotation_index": "abs. rotation index",
    "theta_s": "theta_s (deg)",
    "theta_f": "theta_f (deg)",
    "eps": "eps",
    "eps0": "eps0",
    "eps1": "eps1",
    "kappa_max": "kappa_max (1/m)",
}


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
            at: dict | None = None, log: bool = True, title: str | None = None):
    """``field`` over axes ``y`` (rows) x ``x`` (columns), other axes at index ``at`` (default 0).

    Defaults: the last two axes longer than 1.  Infeasible/invalid cells (inf) are left blank.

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
    z = _slice(result, field, (y, x), at)
    z = np.where(np.isfinite(z), z, np.nan)
    fig = Figure(figsize=(6, 4.5), layout="constrained")
    ax = fig.add_subplot()
    pos = z[np.isfinite(z) & (z > 0)]
    norm = LogNorm(pos.min(), pos.max()) if log and pos.size else None
    im = ax.imshow(z, origin="lower", aspect="auto", norm=norm, cmap="viridis")
    xs, ys = _coords(result, x), _coords(result, y)
    ax.set_xticks(range(len(xs)), [f"{v:.3g}" for v in xs], fontsize=7)
    ax.set_yticks(range(len(ys)), [f"{v:.3g}" for v in ys], fontsize=7)
    ax.set_xlabel(_UNITS.get(x, x))
    ax.set_ylabel(_UNITS.get(y, y))
    fig.colorbar(im, ax=ax, label=_UNITS.get(field, field))
    ax.set_title(title or field)
    return fig


def lines(result, field: str = "max_curvature", x: str | None = None, hue: str | None = None,
          at: dict | None = None, log: bool = True, title: str | None = None):
    """``field`` against axis ``x``, one line per value of axis ``hue`` (optional).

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
    ax.set_xlabel(_UNITS.get(x, x))
    ax.set_ylabel(_UNITS.get(field, field))
    if log:
        ax.set_yscale("log")
    if hue is not None:
        ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    ax.set_title(title or field)
    return fig
