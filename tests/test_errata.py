"""The paper's printed equations against the canonical PH construction (docs/errata.md).

Each test implements the printed form and the corrected form and shows which one satisfies the
Hermite data (or Farouki's published case).  The printed eqs. (3)-(16) live, with one switch per
correction, in ``docs/scripts/paper_equations.py`` (plain numpy, independent of phjax.ph).
"""

from __future__ import annotations

import importlib.util
import math
from math import comb
from pathlib import Path

import numpy as np
import pytest

from phjax import ph

_spec = importlib.util.spec_from_file_location(
    "paper_equations", Path(__file__).resolve().parents[1] / "docs" / "scripts" / "paper_equations.py"
)
PE = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(PE)

# A few generic pose pairs (not special angles) plus the paper's Table 1 setting.
RNG = np.random.default_rng(7)
STARTS = np.concatenate([[[0.0, 0.0, math.pi / 6]], np.c_[RNG.uniform(-50, 50, (4, 2)),
                                                        RNG.uniform(-3, 3, 4)]])
GOALS = np.concatenate([[[600.0, 800.0, 2 * math.pi / 3]], np.c_[RNG.uniform(100, 400, (4, 2)),
                                                                 RNG.uniform(-3, 3, 4)]])
EPS = np.array([100.0, 60.0, 90.0, 120.0, 75.0])


def _cmul(a, b):
    return np.stack([a[..., 0] * b[..., 0] - a[..., 1] * b[..., 1],
                     a[..., 0] * b[..., 1] + a[..., 1] * b[..., 0]], -1)


def _chain_residual(pts):
    """Relative misfit of the PH conditions: is the hodograph of the Bezier curve exactly w^2?

    With hodograph Bernstein coefficients ``h_k = 5 (p_{k+1} - p_k)`` (degree 4), a PH quintic has
    ``h0 = w0^2``, ``h1 = w0 w1``, ``h2 = (2 w1^2 + w0 w2)/3``, ``h3 = w1 w2``, ``h4 = w2^2``
    (eqs. 3-7, corrected).  Recover ``w0 = sqrt(h0)``, ``w1 = h1 / w0``, ``w2 = +-sqrt(h4)`` and
    return the misfit of ``h2`` and ``h3`` (best sign), relative to ``max |h|``.
    """
    h = 5 * np.diff(pts, axis=-2)
    z = h[..., 0] + 1j * h[..., 1]
    w0 = np.sqrt(z[..., 0])
    w1 = z[..., 1] / w0
    best = np.inf
    for sign in (1, -1):
        w2 = sign * np.sqrt(z[..., 4])
        err = np.maximum(np.abs(z[..., 2] - (2 * w1**2 + w0 * w2) / 3), np.abs(z[..., 3] - w1 * w2))
        best = np.minimum(best, err)
    return best / np.max(np.abs(z), axis=-1), np.linalg.norm(pts[..., 5, :] - pts[..., 0, :], axis=-1)


def _hermite_error(pts, start, goal, eps0, eps1, leg_reading: bool):
    """Max relative error of r'(0), r'(1) against the pose data (eps read as leg or |r'|)."""
    scale = 5.0 if leg_reading else 1.0
    d0 = scale * eps0[..., None] * np.stack([np.cos(start[..., 2]), np.sin(start[..., 2])], -1)
    d1 = scale * eps1[..., None] * np.stack([np.cos(goal[..., 2]), np.sin(goal[..., 2])], -1)
    r0 = 5 * (pts[..., 1, :] - pts[..., 0, :])
    r1 = 5 * (pts[..., 5, :] - pts[..., 4, :])
    e0 = np.linalg.norm(r0 - d0[..., None, :], axis=-1) / np.linalg.norm(d0, axis=-1)[..., None]
    e1 = np.linalg.norm(r1 - d1[..., None, :], axis=-1) / np.linalg.norm(d1, axis=-1)[..., None]
    return np.maximum(e0, e1)


@pytest.mark.parametrize("fixes, leg", [(PE.LEG, True), (PE.RPRIME, False)])
def test_corrected_equations_give_ph_interpolants(fixes, leg):
    pts = PE.control_points(STARTS, GOALS, EPS, EPS, fixes)       # (5, 4, 6, 2)
    misfit, _ = _chain_residual(pts)
    assert np.max(misfit) < 1e-9                                     # hodograph is exactly w^2
    assert np.max(_hermite_error(pts, STARTS, GOALS, EPS, EPS, leg)) < 1e-12
    # and they are phjax's four branches (same order)
    scale = 1.0 if leg else 0.2
    ref = np.asarray(ph.control_points(ph.from_poses(STARTS, GOALS, scale * EPS, scale * EPS)))
    np.testing.assert_allclose(pts, ref, atol=1e-9 * 1000)


def test_printed_equations_do_not_interpolate():
    pts = PE.control_points(STARTS, GOALS, EPS, EPS, PE.PRINTED)
    misfit, _ = _chain_residual(pts)
    bad_hod = misfit > 1e-3
    bad_ends = np.minimum(_hermite_error(pts, STARTS, GOALS, EPS, EPS, True),
                          _hermite_error(pts, STARTS, GOALS, EPS, EPS, False)) > 1e-3
    assert np.all(bad_hod | bad_ends)


@pytest.mark.parametrize("flag", sorted(PE.LEG))
def test_each_correction_is_needed(flag):
    """Undo one correction of the consistent set: the curve is no longer a PH interpolant."""
    pts = PE.control_points(STARTS, GOALS, EPS, EPS, PE.LEG - {flag})
    misfit, _ = _chain_residual(pts)
    err = _hermite_error(pts, STARTS, GOALS, EPS, EPS, True)
    assert np.all((misfit > 1e-4) | (err > 1e-4))


def test_farouki_case():
    """Farouki's TOMS 952 case: only the corrected (|r'| reading) equations give its curve."""
    p0, p5, dd = np.array([0.8, 1.4]), np.array([4.2, 3.6]), np.array([8.0, -3.0])
    heading, norm = math.atan2(dd[1], dd[0]), float(np.hypot(*dd))
    start, goal = np.array([*p0, heading]), np.array([*p5, heading])
    want_p2, want_p3 = np.array([2.837719, 2.514034]), np.array([2.162281, 2.485966])

    def has_good(fixes, eps):
        pts = PE.control_points(start, goal, eps, eps, fixes)
        return np.any(np.all(np.abs(pts[:, 2] - want_p2) < 1e-5, -1)
                      & np.all(np.abs(pts[:, 3] - want_p3) < 1e-5, -1))

    assert has_good(PE.RPRIME, norm) and has_good(PE.LEG, norm / 5)
    assert not has_good(PE.PRINTED, norm) and not has_good(PE.PRINTED, norm / 5)
    for flag in ("c5", "c16", "cb", "c13"):
        assert not has_good(PE.RPRIME - {flag}, norm), flag


def test_eq5_coefficient_from_w_squared():
    """p3 - p2 = (2 w1^2 + w0 w2)/15: fit the degree-4 hodograph of w^2 and read off h2/5."""
    w = RNG.normal(size=(3, 2))
    t = np.linspace(0, 1, 11)
    wt = np.einsum("tk,kd->td", np.stack([(1 - t) ** 2, 2 * (1 - t) * t, t**2], -1), w)
    hod = _cmul(wt, wt)
    b4 = np.stack([comb(4, k) * t**k * (1 - t) ** (4 - k) for k in range(5)], -1)
    h = np.linalg.lstsq(b4, hod, rcond=None)[0]
    p3_minus_p2 = h[2] / 5
    corrected = (2 * _cmul(w[1], w[1]) + _cmul(w[0], w[2])) / 15
    printed = _cmul(w[1], w[1]) / 5 + _cmul(w[0], w[2]) / 15
    np.testing.assert_allclose(p3_minus_p2, corrected, atol=1e-12)
    assert np.max(np.abs(p3_minus_p2 - printed)) > 1e-3


def test_eq16_square_root():
    """sqrt(1/2)[sqrt(c+a), sign(b) sqrt(c-a)] squares to a + ib; the printed [c+a, ...] does not."""
    a, b = RNG.normal(size=2) * 10
    c = math.hypot(a, b)
    fixed = math.sqrt(0.5) * complex(math.sqrt(c + a), math.copysign(math.sqrt(c - a), b))
    printed = math.sqrt(0.5) * complex(c + a, math.copysign(math.sqrt(c - a), b))
    assert abs(fixed**2 - complex(a, b)) < 1e-12
    assert abs(printed**2 - complex(a, b)) > 1e-3


def test_eq18_is_signed():
    """|r' x r''| / |r'|^3 is unsigned; 2(uv' - u'v)/(u^2+v^2)^2 is signed: equal only in |.|."""
    c = ph.hermite([0.0, 0.0], [3.0, 0.0], [3.0, 3.0], [3.0, 3.0])      # S-curve: inflection
    t = np.linspace(0.02, 0.98, 49)
    signed = np.asarray(ph.curvature(c, t))
    pts = np.asarray(ph.control_points(c))
    d1, d2 = 5 * np.diff(pts, axis=-2), 20 * np.diff(pts, n=2, axis=-2)
    b = lambda n: np.stack([comb(n, k) * t**k * (1 - t) ** (n - k) for k in range(n + 1)], -1)  # noqa: E731
    r1 = np.einsum("tk,...kd->...td", b(4), d1)
    r2 = np.einsum("tk,...kd->...td", b(3), d2)
    unsigned = np.abs(r1[..., 0] * r2[..., 1] - r1[..., 1] * r2[..., 0]) / np.hypot(
        r1[..., 0], r1[..., 1]) ** 3
    np.testing.assert_allclose(np.abs(signed), unsigned, rtol=1e-9, atol=1e-12)
    assert np.any(signed < 0) and np.any(signed > 0)


def test_eq22_normalisation():
    """Interval probabilities: dividing by N sums to the elite fraction, by N_e sums to 1."""
    n_pop, n_elite, n_int = 30, 10, 5
    elites = RNG.uniform(0, 1, n_elite)
    counts = np.histogram(elites, bins=n_int, range=(0, 1))[0]
    assert math.isclose((counts / n_pop).sum(), n_elite / n_pop)     # printed (22)
    assert math.isclose((counts / n_elite).sum(), 1.0)               # corrected
