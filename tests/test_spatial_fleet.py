"""Fleets and sweeps over 3D poses through the shared fleet and sweep stages: a 3D fleet is
separated on dense samples and arrives together; a planar fleet posed in 3D costs what the planar
fleet costs; a 3D sweep equals a loop of ``spatial.metrics``; bad 3D input is named before tracing.
The runs compile a fleet planner or a sweep chunk (minutes on 2 cores): marked slow."""

import math

import numpy as np
import pytest

import phjax
from phjax import fleet as F
from phjax import spatial as S

PLANAR_STARTS = [[0.0, 0.0, 0.0], [0.0, 60.0, 0.0]]
PLANAR_GOALS = [[300.0, 150.0, 1.2], [300.0, 210.0, 1.2]]
KW = dict(n_pop=20, n_gen=30, n_check=256, mode="simultaneous", kappa_max=0.02, v_min=10.0, v_max=20.0)


def _posed_in_3d(poses, z=0.0, gamma=0.0):
    return [[x, y, z, h, gamma] for x, y, h in poses]


@pytest.fixture(scope="module")
def fleets():
    planar = phjax.plan_fleet(PLANAR_STARTS, PLANAR_GOALS, **KW)
    flat = phjax.plan_fleet(_posed_in_3d(PLANAR_STARTS), _posed_in_3d(PLANAR_GOALS), **KW)
    # the same shapes and settings: the same compiled program
    climbing = phjax.plan_fleet([[0.0, 0.0, 100.0, 0.0, 0.0], [0.0, 60.0, 120.0, 0.0, 0.05]],
                                [[300.0, 150.0, 160.0, 1.2, 0.1], [300.0, 210.0, 150.0, 1.2, 0.0]],
                                climb=(-0.2, 0.3), **KW)  # fmt: skip
    return planar, flat, climbing


@pytest.mark.slow
def test_planar_fleet_posed_in_3d_costs_what_the_planar_fleet_costs(fleets):
    planar, flat, _ = fleets
    assert bool(planar.feasible) and bool(flat.feasible)
    assert float(flat.cost) <= 1.001 * float(planar.cost)
    assert flat.phi.shape == (2, 2) and flat.curves.batch_shape == (2,)


@pytest.mark.slow
def test_3d_fleet_is_separated_on_dense_samples_and_arrives_together(fleets):
    _, _, r = fleets
    ev = r.evaluation
    assert bool(r.feasible)
    rs = float(r.params.safety_radius)
    arrival, common = np.asarray(ev.arrival_time), float(ev.common_time)
    np.testing.assert_allclose(arrival, common, rtol=1e-12)  # simultaneous: T_i = S_i / V_i = T
    times = np.linspace(0.0, arrival.max(), 20001)
    pts = np.asarray(F.spatial_points(r.curves, ev.speed, times))  # (2, K, 3)
    gap = np.linalg.norm(pts[0] - pts[1], axis=-1)
    assert gap.min() >= 2 * rs and gap.min() >= float(r.min_separation_bound) - 1e-9
    assert np.ptp(pts[..., 2]) > 40.0  # it climbs
    lo, hi = np.asarray(ev.climb_range).T
    assert lo.min() >= -0.2 and hi.max() <= 0.3
    assert np.all(np.asarray(ev.max_curvature) <= 0.02)
    np.testing.assert_allclose(np.asarray(S.curvature(r.curves, np.linspace(0, 1, 2001))).max(axis=-1),
                               np.asarray(ev.max_curvature), rtol=1e-6)  # fmt: skip


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(starts=[[0, 0, 0, 0]], goals=[[1, 0, 0, 0]]), r"starts must have shape \(M, 3\) .* \(M, 5\)"),
        (dict(starts=[[0, 0, 0, 0, 0]], goals=[[1, 0, math.nan, 0, 0]]), "goals must be finite"),
        (dict(starts=[[0, 0, 0, 0, 0]], goals=[[0, 0, 0, 1, 0]]), r"positions must differ"),
        (dict(starts=[[0, 0, 0, 0, 0.4]], goals=[[1, 0, 0, 0, 0]], climb=(-0.2, 0.2)), r"starts\[0\] flight-path"),
        (dict(starts=[[0, 0, 0, 0, 0]], goals=[[1, 0, 0, 0, 0]], climb=(0.2, -0.2)), "climb must be"),
        (dict(starts=[[0, 0, 0]], goals=[[1, 0, 0]], climb=(-0.2, 0.2)), "climb is a bound of 3D fleets"),
        (dict(starts=[[0, 0, 0, 0, 0]], goals=[[1, 0, 0, 0, 0]], obstacles=([[5.0, 5.0]], [1.0])),
         "obstacles must be None for a 3D fleet"),
    ],
)
def test_bad_3d_fleet_input_names_the_field(kw, match):
    with pytest.raises(ValueError, match=match):
        phjax.plan_fleet(n_pop=4, n_gen=1, **kw)


START = [0.0, 0.0, 100.0, 0.0, 0.0]
GOAL = [450.0, 350.0, 220.0, math.radians(135.0), math.radians(5.0)]


@pytest.mark.slow
def test_3d_sweep_equals_a_loop_of_spatial_metrics():
    eps, phi0, phi2 = [0.2, 0.3, 0.4], [0.0, 1.0], [0.0, 0.5, 2.0]
    r = phjax.sweep(START, GOAL, eps=eps, relative=True, phi0=phi0, phi2=phi2, kappa_max=0.01, gamma_max=0.3)
    assert r.axes == ("problem", "eps", "phi0", "phi2") and r.shape == (1, 3, 2, 3)
    assert set(r.data) == set(phjax.sweeps.SPATIAL_FIELDS)
    d = float(np.linalg.norm(np.subtract(GOAL[:3], START[:3])))
    for idx in np.ndindex(3, 2, 3):
        e, a, b = eps[idx[0]], phi0[idx[1]], phi2[idx[2]]
        m = S.metrics(S.from_poses(START, GOAL, e * d, e * d, a, b))
        for f in ("length", "max_curvature", "climb_min", "climb_max", "energy"):
            assert r[f][(0,) + idx] == pytest.approx(float(getattr(m, f)), rel=1e-12, abs=1e-15), f
        # the torsion's maximiser is the most sensitive to the batch layout
        assert r["max_torsion"][(0,) + idx] == pytest.approx(float(m.max_torsion), rel=1e-11)
        feasible = bool(m.max_curvature <= 0.01) and -math.pi / 2 <= float(m.climb_min) and float(m.climb_max) <= 0.3
        assert bool(r["feasible"][(0,) + idx]) == feasible
        J = float(m.length) + float(m.energy)  # lambda1 = lambda2 = 1 (the sweep's defaults)
        assert r["objective"][(0,) + idx] == (pytest.approx(J, rel=1e-12) if feasible else math.inf)
    assert 0 < r.summary["n_feasible"] < 18


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(start=[0, 0, 0, 0], goal=[1, 0, 0, 0]), r"start must have shape \(\.\.\., 3\) .* \(\.\.\., 5\)"),
        (dict(start=START, goal=[450.0, math.nan, 220.0, 0.0, 0.0]), "goal must be finite"),
        (dict(start=START, goal=[0.0, 0.0, 100.0, 1.0, 0.0]), "positions must differ"),
        (dict(start=START, goal=[1, 2, 3]), "must both be planar"),
        (dict(start=[0, 0, 0], goal=[1, 0, 0], phi0=[0.0, 1.0]), "phi0 is a parameter of 3D sweeps"),
        (dict(start=START, goal=GOAL, phi2=[0.0, math.nan]), "phi2 must be finite"),
    ],
)
def test_bad_3d_sweep_input_names_the_field(kw, match):
    with pytest.raises(ValueError, match=match):
        phjax.sweep(eps=0.3, relative=True, **kw)
