"""Figures of single PH quintics and their families: the paper's Figs 1-7.

* :func:`branches` -- the four Hermite interpolants of one problem: (a) the paths in the plane,
  (b) signed curvature against arc length (paper Figs 1-6 show one panel of each per eps).
* :func:`family` -- several curves (e.g. one per eps, each the selected branch) on shared axes.
* :func:`max_curvature_vs_heading` -- paper Fig. 7: max curvature against the initial heading.

Every function returns a :class:`matplotlib.figure.Figure` and needs no display (Agg works).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from phjax import ph

__all__ = ["branches", "family", "max_curvature_vs_heading"]

_BRANCH_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def _figure(ncols: int, width: float = 10.0, height: float = 4.2):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    axes = [fig.add_subplot(1, ncols, i + 1) for i in range(ncols)]
    return fig, axes


def _sample(c: ph.PHQuintic, samples: int):
    """Points, arc length and signed curvature of curves ``c`` (batch shape ``(n,)``) as numpy."""
    t = np.linspace(0.0, 1.0, samples)
    xy = np.asarray(ph.evaluate(c, t))
    s = np.asarray(ph.arc_length_at(c, t))
    k = np.asarray(ph.curvature(c, t))
    return xy, s, k


def _branch_label(i: int) -> str:
    s2, s1 = ph.BRANCHES[i]
    return f"branch {i} (w2 {'+' if s2 > 0 else '-'}, root {'+' if s1 > 0 else '-'})"


def _mark_poses(ax, c: ph.PHQuintic):
    p = np.asarray(ph.control_points(c)).reshape(-1, 6, 2)[0]
    ax.plot([p[0, 0], p[5, 0]], [p[0, 1], p[5, 1]], "ko", ms=4, zorder=5)


def branches(
    curves: ph.PHQuintic,
    *,
    highlight: str | int | None = "energy",
    samples: int = 301,
    control_polygon: bool = False,
    title: str | None = None,
    kappa_max: float | None = None,
):
    r"""The four interpolants of one Hermite problem: (a) paths, (b) curvature vs arc length.

    Curvature is the signed :math:`\kappa = 2(uv'-u'v)/(u^2+v^2)^2` (paper eq. 18) and is drawn
    against the exact arc length :math:`s(t)` (a quintic polynomial), as in the paper's Figs 1-6.

    Args:
      curves: :class:`~phjax.ph.PHQuintic` with batch shape ``(4,)`` (one problem, all branches, as
        from :func:`~phjax.ph.from_poses`) -- or any ``(..., 4)`` whose leading axes are all 1.
      highlight: branch drawn bold and labelled "selected": ``"energy"`` (the paper's minimum
        bending energy), ``"rotation"`` or ``"length"`` (see :func:`~phjax.ph.select`), an index
        0-3, or ``None`` for no highlight.
      samples: points per curve.
      control_polygon: also draw the Bezier control polygon of the highlighted branch.
      title: figure title.
      kappa_max: if given, draw the bound :math:`\pm\kappa_{max}` on panel (b).

    Returns:
      Figure with two axes, ``fig.axes[0]`` the paths (m), ``fig.axes[1]`` curvature (1/m) vs s (m).
    """
    shape = curves.batch_shape
    if len(shape) < 1 or shape[-1] != 4 or int(np.prod(shape[:-1])) != 1:
        raise ValueError(f"curves must hold one problem's 4 branches, got batch shape {shape}")
    c = ph.PHQuintic(*(np.asarray(a).reshape((4,) + np.shape(a)[len(shape):]) for a in curves))
    if not isinstance(highlight, (str, int, type(None))) or isinstance(highlight, bool):
        raise ValueError(f"highlight must be a selector name, an index or None, got {highlight!r}")
    if isinstance(highlight, str):
        scores = {
            "energy": ph.bending_energy,
            "rotation": ph.rotation_index,
            "length": ph.arc_length,
        }
        if highlight not in scores:
            raise ValueError(f"highlight must be one of {sorted(scores)}, got {highlight!r}")
        chosen = int(np.argmin(np.asarray(scores[highlight](c))))
    elif highlight is None:
        chosen = -1
    else:
        if not 0 <= highlight < 4:
            raise ValueError(f"highlight index must be in 0..3, got {highlight}")
        chosen = int(highlight)

    xy, s, k = _sample(c, samples)
    m = ph.metrics(c)
    energy = np.asarray(m.energy)
    fig, (ax_path, ax_k) = _figure(2)
    for i in range(4):
        sel = i == chosen
        lab = _branch_label(i) + f", E={energy[i]:.3g}" + (" [selected]" if sel else "")
        kw = dict(color=_BRANCH_COLORS[i], lw=2.4 if sel else 1.0, alpha=1.0 if sel else 0.75,
                  zorder=4 if sel else 2, ls="-" if sel else "--")
        ax_path.plot(xy[i, :, 0], xy[i, :, 1], label=lab, **kw)
        ax_k.plot(s[i], k[i], **kw)
    if control_polygon and chosen >= 0:
        p = np.asarray(ph.control_points(ph.take_branch(c, np.asarray(chosen))))
        ax_path.plot(p[:, 0], p[:, 1], "s:", color="0.4", ms=3, lw=0.8, label="control polygon")
    _mark_poses(ax_path, c)
    ax_path.set_aspect("equal", adjustable="datalim")
    ax_path.set_xlabel("x (m)")
    ax_path.set_ylabel("y (m)")
    ax_path.set_title("(a) PH paths")
    ax_path.legend(fontsize=7, loc="best")
    if kappa_max is not None:
        for sign in (1, -1):
            ax_k.axhline(sign * kappa_max, color="k", lw=0.8, ls=":")
    ax_k.axhline(0.0, color="0.7", lw=0.5)
    ax_k.set_xlabel("arc length s (m)")
    ax_k.set_ylabel("curvature (1/m)")
    ax_k.set_title("(b) curvature")
    # Unselected branches can have curvature spikes orders of magnitude larger (near-cusps);
    # clip the view to a few times the selected branch's range so its profile stays readable.
    if chosen >= 0 and np.all(np.isfinite(k[chosen])):
        lim = 3.0 * max(np.max(np.abs(k[chosen])), 1e-12)
        if kappa_max is not None:
            lim = max(lim, 1.2 * kappa_max)
        if np.nanmax(np.abs(k)) > lim:
            ax_k.set_ylim(-lim, lim)
    ax_k.grid(alpha=0.3)
    ax_path.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


def family(
    curves: ph.PHQuintic,
    labels: Sequence[str] | None = None,
    *,
    samples: int = 301,
    title: str | None = None,
):
    """Several curves (no branch axis) on shared axes: (a) paths, (b) curvature vs arc length.

    Args:
      curves: :class:`~phjax.ph.PHQuintic` with batch shape ``(n,)`` (e.g. the selected branch
        for each of ``n`` values of eps).
      labels: ``n`` legend entries.
      samples: points per curve.
      title: figure title.

    Returns:
      Figure with two axes (paths in m; curvature in 1/m against arc length in m).
    """
    if len(curves.batch_shape) != 1:
        raise ValueError(f"curves must have batch shape (n,), got {curves.batch_shape}")
    n = curves.batch_shape[0]
    if labels is not None and len(labels) != n:
        raise ValueError(f"labels must have {n} entries, got {len(labels)}")
    xy, s, k = _sample(curves, samples)
    fig, (ax_path, ax_k) = _figure(2)
    for i in range(n):
        lab = labels[i] if labels is not None else f"curve {i}"
        ax_path.plot(xy[i, :, 0], xy[i, :, 1], label=lab)
        ax_k.plot(s[i], k[i], label=lab)
    _mark_poses(ax_path, curves)
    ax_path.set_aspect("equal", adjustable="datalim")
    ax_path.set(xlabel="x (m)", ylabel="y (m)", title="(a) PH paths")
    ax_k.set(xlabel="arc length s (m)", ylabel="curvature (1/m)", title="(b) curvature")
    ax_path.legend(fontsize=7)
    for ax in (ax_path, ax_k):
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


def max_curvature_vs_heading(
    theta_s,
    kmax,
    labels: Sequence[str] | None = None,
    *,
    degrees: bool = True,
    title: str | None = None,
):
    """Paper Fig. 7: maximum curvature against the initial heading, one line per (eps0, eps1).

    Args:
      theta_s: ``(m,)`` initial headings in radians.
      kmax: ``(m,)`` or ``(n, m)`` max |curvature| (1/m), one row per eps combination.
      labels: ``n`` legend entries.
      degrees: label the heading axis in degrees (else radians).
      title: figure title.

    Returns:
      Figure with one axis.
    """
    theta_s = np.asarray(theta_s, dtype=float)
    kmax = np.atleast_2d(np.asarray(kmax, dtype=float))
    if kmax.shape[-1] != theta_s.shape[-1]:
        raise ValueError(f"kmax must have {theta_s.shape[-1]} columns, got shape {kmax.shape}")
    if labels is not None and len(labels) != kmax.shape[0]:
        raise ValueError(f"labels must have {kmax.shape[0]} entries, got {len(labels)}")
    fig, (ax,) = _figure(1, width=6.0, height=4.2)
    x = np.degrees(theta_s) if degrees else theta_s
    for i, row in enumerate(kmax):
        ax.plot(x, row, "o-", label=labels[i] if labels is not None else None, ms=4)
    ax.set_xlabel("initial heading theta_s (deg)" if degrees else "initial heading theta_s (rad)")
    ax.set_ylabel("max curvature (1/m)")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    if labels is not None:
        ax.legend(fontsize=7)
    if title:
        ax.set_title(title)
    return fig
