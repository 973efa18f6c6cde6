r"""The local model of the improved EDA: a Gaussian model around the best with an elite shape
and a success rule, and a trust-region step on a quadratic surrogate of the archive.

Pure operators on one run's arrays (``(N, D)`` individuals, ``(D,)`` box); the algorithm that
combines them is :mod:`phjax.eda.improved`.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "model_box",
    "gaussian_model_sample",
    "success_rule",
    "elite_shape",
    "rank_one_update",
    "n_quadratic_coefficients",
    "fit_quadratic",
    "surrogate_step",
    "archive_size",
]


def model_box(x, elite, lower, upper, n_intervals: int):
    """``"improved"``: the box of the interval model, the elites' bounding box widened by one
    interval (at least ``1e-3`` of the box width), clipped to ``[lower, upper]``.

    Args:
      x: ``(N, D)``.  elite: ``(N,)`` bool (at least one True).  lower, upper: ``(D,)``.

    Returns:
      ``(m_lo, m_hi)``, each ``(D,)``.
    """
    ex = jnp.where(elite[:, None], x, jnp.nan)
    e_lo, e_hi = jnp.nanmin(ex, axis=0), jnp.nanmax(ex, axis=0)
    pad = jnp.maximum((e_hi - e_lo) / n_intervals, 1e-3 * (upper - lower))
    return jnp.maximum(lower, e_lo - pad), jnp.minimum(upper, e_hi + pad)


def gaussian_model_sample(key, center, cov, scale, lower, upper, n: int):
    r"""``n`` mirrored samples of the Gaussian model around the best (eq. 25 with a shape):
    :math:`x_i = \mathrm{clip}(x_b \pm s\,(u - l) \odot L z_i)`, ``z_i ~ N(0, I)``,
    :math:`L L^T = C`.

    Samples come in mirrored pairs ``(+z, -z)`` (the last one unpaired when ``n`` is odd): the
    pair's mean is exactly ``x_b``, which halves the sampling noise of the model's step.

    Args:
      center: ``(D,)`` (the best so far).  cov: ``(D, D)`` symmetric positive definite shape.
      scale: ``()`` step size ``s`` in units of the box width.  lower, upper: ``(D,)``.

    Returns:
      ``(n, D)``.
    """
    z = jax.random.normal(key, ((n + 1) // 2, center.shape[0]), center.dtype)
    return _gaussian_model_sample(z, center, cov, scale, lower, upper, n)


def _gaussian_model_sample(z, center, cov, scale, lower, upper, n: int):
    """:func:`gaussian_model_sample` with its normals ``z ((n + 1) // 2, D)`` drawn."""
    z = jnp.concatenate([z, -z])[:n]
    chol = jnp.linalg.cholesky(cov)
    return jnp.clip(center + scale * (upper - lower) * (z @ chol.T), lower, upper)


def success_rule(scale, success_rate, shrink):
    r"""One-fifth success rule for the step size of the Gaussian model.

    :math:`s' = s\,\beta^{\,1 - 5 r}` with ``beta = shrink`` and ``r`` the fraction of model
    samples that beat the best: ``r = 0`` shrinks by ``beta``, ``r = 1`` grows by
    ``beta^-4``, and ``r = 1/5`` (Rechenberg's rule) keeps the scale.  Clipped to
    ``[1e-12, 1]`` (a box width at most).

    Args:
      scale: ``()``.  success_rate: ``()`` in ``[0, 1]``.  shrink: ``beta`` in ``(0, 1]``.
    """
    s = scale * shrink ** (1.0 - 5.0 * success_rate)
    return jnp.clip(s, 1e-12, 1.0)


def elite_shape(x, f, center, lower, upper, n_elite: int, cov_old, ridge=0.2):
    r"""Shape of the Gaussian model from the elites (EMNA-like), trace normalised to ``D``.

    With ``y_i = (x_i - x_b) / (u - l)`` for the ``n_elite`` best finite individuals
    (log-rank weights ``w_i ∝ log(n_elite + 1/2) - log i``),
    :math:`\hat C = \sum_i w_i y_i y_i^T`, normalised to trace ``D`` and mixed with the
    identity, :math:`C = (1 - \rho)\,\hat C_n + \rho I` (``rho = ridge``) so that it stays
    positive definite.  When the elites carry no spread (all at ``x_b`` or none finite),
    ``cov_old`` is kept.  The size of the steps is the job of :func:`success_rule`.

    Args:
      x: ``(N, D)``.  f: ``(N,)``.  center: ``(D,)``.  lower, upper: ``(D,)``.
      n_elite: static count.  cov_old: ``(D, D)``.

    Returns:
      ``(D, D)``.
    """
    d = x.shape[1]
    order = jnp.argsort(f, stable=True)[:n_elite]
    xe, fe = x[order], f[order]
    rank = jnp.arange(1, n_elite + 1, dtype=x.dtype)
    w = jnp.where(jnp.isfinite(fe), math.log(n_elite + 0.5) - jnp.log(rank), 0.0)
    y = (xe - center) / (upper - lower)
    c_hat = jnp.einsum("n,ni,nj->ij", w, y, y) / jnp.maximum(jnp.sum(w), jnp.finfo(x.dtype).tiny)
    tr = jnp.trace(c_hat)
    ok = tr > 1e-24
    c_new = (1.0 - ridge) * c_hat * (d / jnp.where(ok, tr, 1.0)) + ridge * jnp.eye(d, dtype=x.dtype)
    return jnp.where(ok, c_new, cov_old)



def rank_one_update(cov, path, weight):
    r"""Stretch the model's shape along the path of the best (a CMA-like rank-one update).

    :math:`C' = (1 - c)\,C + c\,D\,\hat p \hat p^T`, ``c = weight``, ``p^ = p / |p|``; the
    trace stays ``D``.  A zero path leaves ``C`` unchanged.

    Args:
      cov: ``(D, D)``.  path: ``(D,)``.  weight: ``c`` in ``[0, 1)``.

    Returns:
      ``(D, D)``.
    """
    d = path.shape[0]
    pn = jnp.sum(path * path)
    r1 = d * jnp.outer(path, path) / jnp.maximum(pn, jnp.finfo(path.dtype).tiny)
    return jnp.where(pn > 1e-24, (1.0 - weight) * cov + weight * r1, cov)


def _quadratic_features(y):
    """``[1, y_i, y_i y_j (i <= j)]`` per row of ``y (K, D)`` -> ``(K, 1 + D + D (D + 1) / 2)``."""
    d = y.shape[-1]
    iu, ju = np.triu_indices(d)
    return jnp.concatenate([jnp.ones(y.shape[:-1] + (1,), y.dtype), y, y[..., iu] * y[..., ju]],
                           axis=-1)  # fmt: skip


def n_quadratic_coefficients(d: int) -> int:
    """Coefficients of a full quadratic in ``d`` variables: ``1 + d + d (d + 1) / 2``."""
    return 1 + d + d * (d + 1) // 2


def fit_quadratic(y, f, w):
    r"""Weighted least-squares quadratic :math:`q(y) = c + g^T y + \frac12 y^T H y`.

    Minimises :math:`\sum_k w_k (q(y_k) - f_k)^2` (plus a ridge of ``1e-10`` of the normal
    matrix's mean diagonal, so a degenerate design still solves); rows with ``w_k = 0`` (e.g.
    infeasible points) do not count.

    Args:
      y: ``(K, D)`` points.  f: ``(K,)`` values (non-finite entries must carry ``w = 0``).
      w: ``(K,)`` non-negative weights.

    Returns:
      ``(c (), g (D,), H (D, D))``.
    """
    d = y.shape[-1]
    phi = _quadratic_features(y)
    f = jnp.where(w > 0, f, 0.0)
    a = jnp.einsum("k,ki,kj->ij", w, phi, phi)
    b = jnp.einsum("k,ki,k->i", w, phi, f)
    n = a.shape[0]
    a = a + 1e-10 * jnp.trace(a) / n * jnp.eye(n, dtype=y.dtype)
    coef = jnp.linalg.solve(a, b)
    c, g, q = coef[0], coef[1 : 1 + d], coef[1 + d :]
    iu, ju = np.triu_indices(d)
    upper_h = jnp.zeros((d, d), y.dtype).at[iu, ju].set(q)
    h = upper_h + upper_h.T  # diagonal: 2 q_ii; off-diagonal: q_ij
    return c, g, h


#: Coefficients of the surrogate's quadratic (:func:`n_quadratic_coefficients`) above which
#: :func:`surrogate_step` fits it only in a generation whose archive holds as many finite points
#: (a ``cond``): the fit costs ``O(n_q^3)`` (``K = 3 n_q`` archive points), about 0.5 s per
#: generation for 64 variables (a 32-UAV fleet), whose first generations, mostly infeasible,
#: cannot determine it.  At or below it the fit always runs and is discarded while undetermined
#: (the programs of single plans and small fleets keep their form and their bits).
LAZY_FIT_COEFFICIENTS = 256


def surrogate_step(archive_x, archive_f, center, radius, lower, upper):
    r"""Trust-region step on a quadratic surrogate of the archive (``"improved"`` only).

    In box units ``y = (x - x_b) / (u - l)``, :func:`fit_quadratic` is fitted to the finite
    archive points with log-rank weights; the step is the Newton step :math:`-H^{-1} g` when
    ``H`` is positive definite, else the steepest-descent direction, cut to length ``radius``
    (the trust region), and the proposal is clipped to the box.  With fewer finite points than
    coefficients the proposal is ``x_b`` itself (no step); for a quadratic of more than
    :data:`LAZY_FIT_COEFFICIENTS` coefficients the fit is then skipped, not discarded.

    Args:
      archive_x: ``(K, D)``.  archive_f: ``(K,)``.  center: ``(D,)`` (the best).
      radius: ``()`` trust-region radius in box units.  lower, upper: ``(D,)``.

    Returns:
      ``(D,)`` proposal.
    """
    n_q = n_quadratic_coefficients(archive_x.shape[1])
    width = upper - lower
    enough = jnp.sum(jnp.isfinite(archive_f)) >= n_q
    if n_q <= LAZY_FIT_COEFFICIENTS:
        step = _trust_region_step(archive_x, archive_f, center, radius, width)
    else:  # a large fit runs only once the archive can determine it
        step = jax.lax.cond(enough, _trust_region_step, lambda *_: jnp.zeros_like(center),
                            archive_x, archive_f, center, radius, width)  # fmt: skip
    ok = enough & jnp.all(jnp.isfinite(step))
    return jnp.clip(center + jnp.where(ok, step, 0.0) * width, lower, upper)


def _trust_region_step(archive_x, archive_f, center, radius, width):
    """The step of :func:`surrogate_step` times ``width``, before its check."""
    k = archive_x.shape[0]
    y = (archive_x - center) / width
    finite = jnp.isfinite(archive_f)
    rank = jnp.argsort(jnp.argsort(archive_f, stable=True), stable=True).astype(y.dtype)
    w = jnp.where(finite, jnp.log(k + 0.5) - jnp.log1p(rank), 0.0)
    # conditioning: fit in units of the archive's RMS spread around the best
    spread = jnp.sqrt(jnp.sum(w * jnp.sum(y * y, axis=-1)) / jnp.maximum(jnp.sum(w), 1e-300))
    spread = jnp.maximum(spread, 1e-12)
    _, g, h = fit_quadratic(y / spread, archive_f, w)
    evals, evecs = jnp.linalg.eigh(h)
    pd = evals[0] > 1e-12 * jnp.maximum(jnp.abs(evals[-1]), 1e-300)
    newton = -evecs @ ((evecs.T @ g) / jnp.where(pd, evals, 1.0))
    step = jnp.where(pd, newton, -g) * spread
    norm = jnp.sqrt(jnp.sum(step * step))
    return step * jnp.minimum(1.0, radius / jnp.maximum(norm, 1e-300))


def archive_size(d: int, n_pop: int) -> int:
    """Points kept for the surrogate: ``max(3 n_q(d), n_pop)``."""
    return max(3 * n_quadratic_coefficients(d), n_pop)
