"""Online re-planning: joins, clearance, no-avoidance cases, bad input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from replan_reference import REFERENCE_MEASURES, _fast_clearance, _fast_metrics

from phjax import obstacles as ob
from phjax import ph
from phjax import replanning as rp

START = jnp.array([0.0, 0.0, 0.0])
GOAL = jnp.array([600.0, 0.0, 0.0])


@jax.jit
def _nominal():
    return ph.select(ph._from_poses(START, GOAL, jnp.asarray(120.0), jnp.asarray(120.0)))


def test_subdivide_is_exact():
    c = ph.select(
        ph._from_poses(jnp.array([0.0, 0.0, 0.3]), jnp.array([300.0, 200.0, 2.0]), jnp.asarray(80.0), jnp.asarray(90.0))
    )
    t0 = 0.37
    left, right = rp.subdivide(c, t0, "left"), rp.subdivide(c, t0, "right")
    tau = jnp.linspace(0, 1, 11)
    np.testing.assert_allclose(ph.evaluate(left, tau), ph.evaluate(c, t0 * tau), atol=1e-9)
    np.testing.assert_allclose(ph.evaluate(right, tau), ph.evaluate(c, t0 + (1 - t0) * tau), atol=1e-9)
    assert float(ph.arc_length(left) + ph.arc_length(right)) == pytest.approx(float(ph.arc_length(c)))


def test_bad_inputs():
    o = ob.Obstacle(jnp.array([300.0, 0.0]), jnp.asarray(10.0), jnp.array([-10.0, 0.0]))
    with pytest.raises(ValueError, match="obstacle.radius"):
        rp.replan(START, GOAL, o._replace(radius=jnp.asarray(-1.0)), nominal=_nominal())
    with pytest.raises(ValueError, match="speed"):
        rp.replan(START, GOAL, o, speed=0.0, nominal=_nominal())
    with pytest.raises(ValueError, match="overlaps the UAV"):
        rp.replan(START, GOAL, o._replace(center=jnp.array([3.0, 0.0])), nominal=_nominal())
    with pytest.raises(ValueError, match="detect_distance"):
        rp.replan(START, GOAL, o, detect_distance=-5.0, nominal=_nominal())
    with pytest.raises(ValueError, match="turn_order"):
        rp.replan(START, GOAL, o, turn_order="shortest", nominal=_nominal())


@pytest.fixture(scope="module")
def cases():
    """Four encounters through one compiled replan (compile dominates: marked slow)."""
    nominal = _nominal()
    V = 50.0
    obstacles = {
        "head_on": ob.Obstacle(jnp.array([400.0, 3.0]), jnp.asarray(20.0), jnp.array([-30.0, 0.0])),
        "crossing": ob.Obstacle(jnp.array([330.0, -150.0]), jnp.asarray(15.0), jnp.array([0.0, 25.0])),
        "behind": ob.Obstacle(jnp.array([-150.0, 0.0]), jnp.asarray(20.0), jnp.array([20.0, 0.0])),
        "away": ob.Obstacle(jnp.array([200.0, 60.0]), jnp.asarray(10.0), jnp.array([0.0, 40.0])),
    }
    out = {}
    for name, o in obstacles.items():
        out[name] = rp.replan(
            START,
            GOAL,
            o,
            speed=V,
            detect_distance=150.0,
            safety_radius=5.0,
            kappa_max=0.02,
            nominal=nominal,
            key=jax.random.key(3),
        )
    return out


def _joins(res):
    segs = [jax.tree.map(lambda a, k=k: a[k], res.segments) for k in range(3)]
    return [s for s in segs if bool(s.valid)]


@pytest.mark.slow
def test_joins_continuous(cases):
    for name in ("head_on", "crossing"):
        res = cases[name]
        assert int(res.status) == rp.AVOIDED, name
        segs = _joins(res)
        assert len(segs) == 3
        for a, b, k in zip(segs[:-1], segs[1:], range(2)):
            pa, pb = ph.evaluate(a, 1.0), ph.evaluate(b, 0.0)
            assert float(jnp.max(jnp.abs(pa - pb))) <= 1e-9 * 600  # position
            da = float(ph.tangent_angle(a, 1.0) - ph.tangent_angle(b, 0.0))
            assert abs((da + np.pi) % (2 * np.pi) - np.pi) <= 1e-9  # tangent direction
            gap = abs(float(ph.curvature(a, 1.0) - ph.curvature(b, 0.0)))
            if bool(res.curvature_continuous[k]):
                assert gap <= 1e-8 * 0.02  # curvature where promised
            assert gap == pytest.approx(float(res.join_curvature_gap[k]), abs=1e-12)


@pytest.mark.slow
def test_avoidance_keeps_clearance_and_curvature(cases):
    for name in ("head_on", "crossing"):
        res = cases[name]
        assert bool(res.needed) and bool(res.feasible)
        assert float(res.min_clearance) >= 5.0 - 1e-9
        assert float(res.max_curvature) <= 0.02 + 1e-12
        # independent check: dense time samples of the flown path against the moving obstacle
        s = rp.flown_samples(res, 50.0, dt=0.01)
        o = {
            "head_on": (np.array([400.0, 3.0]), np.array([-30.0, 0.0]), 20.0),
            "crossing": (np.array([330.0, -150.0]), np.array([0.0, 25.0]), 15.0),
        }[name]
        d = np.linalg.norm(s[:, 1:3] - (o[0] + np.outer(s[:, 0], o[1])), axis=-1) - o[2]
        assert d.min() >= 5.0 - 1e-6
        assert d.min() == pytest.approx(float(res.min_clearance), abs=0.05)


@pytest.mark.slow
def test_no_avoidance_when_behind_or_moving_away(cases):
    for name in ("behind", "away"):
        res = cases[name]
        assert not bool(res.needed), name
        assert int(res.status) in (rp.CLEAR, rp.NOT_DETECTED)
        assert float(res.flown_turn) == 0.0
        assert np.all(np.isnan(np.asarray(res.eps)))  # no avoidance attempted: documented NaN
        # the flown path is the nominal path
        segs = _joins(res)
        total = sum(float(ph.arc_length(c)) for c in segs)
        assert total == pytest.approx(float(ph.arc_length(_nominal())), rel=1e-9)


@pytest.mark.slow
def test_turn_orders():
    """Encounter 2: the smaller minimal turn passes behind and is flown; 31 and 44: it would pass in
    front and fails, the other minimal turn (behind) is flown.  Both orders fly the same turn there,
    feasibly, and the flown turn passes behind the obstacle."""
    nominal = _nominal()
    ids = np.array([2, 31, 44])
    t_d, tau_d, obs = jax.tree.map(lambda x: x[ids], rp.random_encounters(nominal, 1000))  # seed 0
    keys = jax.random.split(jax.random.key(0), 1000)[ids]
    params = rp.ReplanParams(jnp.asarray(50.0), jnp.asarray(5.0))
    out = {}
    for order in rp.TURN_ORDERS:
        f = jax.vmap(lambda t, tau, o, k, order=order: rp.replan_at(nominal, t, tau, o, k, params, turn_order=order))
        out[order] = jax.tree.map(np.asarray, f(t_d, tau_d, obs, keys))
    a, b = out["smallest"], out["behind"]
    assert np.all(a.status == rp.AVOIDED) and np.all(b.status == rp.AVOIDED)
    np.testing.assert_array_equal(a.flown_turn, b.flown_turn)
    assert np.all(a.min_clearance >= 5.0 - 1e-9) and np.all(a.max_curvature <= 0.02 + 1e-12)
    r = np.asarray(obs.center) - a.detect_point
    drift = r[:, 0] * np.asarray(obs.velocity)[:, 1] - r[:, 1] * np.asarray(obs.velocity)[:, 0]
    assert np.all(np.sign(a.flown_turn) * np.sign(drift) < 0)  # behind the obstacle
    assert a.flown_turn[0] == a.turn_angle[0]  # the smaller minimal turn
    assert np.all(np.abs(a.flown_turn[1:]) > np.abs(a.turn_angle[1:]))  # the other minimal turn


def test_continuity_root_matches_curvature():
    """The decoder's eps0 root gives kappa(0) = kappa_join to 1e-9 kappa_max (ph.curvature as reference)."""
    start, goal = jnp.array([0.0, 0.0, 0.4]), jnp.array([150.0, 60.0, -0.3])
    e1 = jnp.array([30.0, 60.0, 90.0])
    kj = jnp.array([-0.004, -0.008, 0.01])
    lo, hi = jnp.full(3, 10.0), jnp.full(3, 110.0)
    root, found = rp._continuity_root(start, goal, jnp.full(3, 50.0), e1, kj, lo, hi, rp.ROOT_STEPS_FINAL)
    assert bool(jnp.any(found))
    c = rp._per_branch(start, goal, root, e1)
    k0 = ph.curvature(c, 0.0)
    ok = np.asarray(found)
    gap = np.abs(np.asarray(k0) - np.asarray(kj)[:, None])[ok]
    assert gap.max() <= 1e-9 * 0.02
    np.testing.assert_allclose(rp._start_curvature(c)[ok], k0[ok], rtol=1e-10)
    np.testing.assert_allclose(rp._end_curvature(c)[ok], ph.curvature(c, 1.0)[ok], rtol=1e-10)
    # the final check's early exit (stop = 1e-3 of the acceptance tolerance) finds the same roots
    root2, found2 = rp._continuity_root(start, goal, jnp.full(3, 50.0), e1, kj, lo, hi, rp.ROOT_STEPS_FINAL,
                                        1e-12 * 0.02)  # fmt: skip
    assert np.array_equal(np.asarray(found2), ok)
    gap2 = np.abs(np.asarray(ph.curvature(rp._per_branch(start, goal, root2, e1), 0.0)) - np.asarray(kj)[:, None])
    assert gap2[ok].max() <= 1e-12 * 0.02 * 1.01
    np.testing.assert_allclose(np.asarray(root2)[ok], np.asarray(root)[ok], rtol=1e-9)


def test_fast_measures_close_to_exact():
    """Fitness measures (vectorised) against the exact ones: the final check uses the exact ones."""
    start, goal = jnp.array([0.0, 0.0, 0.3]), jnp.array([250.0, 120.0, -0.5])
    eps = jnp.array([[40.0, 60.0], [90.0, 30.0], [120.0, 120.0]])
    c = ph._from_poses(start, goal, eps[:, 0], eps[:, 1])
    length, kap, energy = _fast_metrics(c)
    m = ph.metrics(c)
    fine = np.asarray(m.max_curvature) < 0.1  # ranking-relevant curves (no near-cusp ones)
    np.testing.assert_allclose(np.asarray(length), np.asarray(m.length), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(kap)[fine], np.asarray(m.max_curvature)[fine], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(energy)[fine], np.asarray(m.energy)[fine], rtol=1e-3)
    o = ob.Obstacle(jnp.array([120.0, 40.0]), jnp.asarray(10.0), jnp.array([-5.0, 8.0]))
    cl = _fast_clearance(c, o, 50.0, 0.0, None)
    ref = ob.closest_approach(c, o, 50.0, 0.0).clearance
    np.testing.assert_allclose(np.asarray(cl)[fine], np.asarray(ref)[fine], atol=1e-6)


def test_start_curvature_fn_equals_curves():
    """The elementwise kappa(0) of the continuity root equals kappa(0) of the curves it stands for
    (grid and per-branch layouts), NaN exactly where a curve is invalid."""
    rng = np.random.default_rng(3)
    start = jnp.asarray(np.c_[rng.normal(size=(40, 2)) * 100, rng.uniform(-np.pi, np.pi, 40)])
    goal = jnp.asarray(np.c_[rng.normal(size=(40, 2)) * 300, rng.uniform(-np.pi, np.pi, 40)])
    e1 = jnp.asarray(rng.uniform(10, 200, 40)).at[0].set(-1.0)  # one invalid eps1
    e0 = jnp.asarray(rng.uniform(10, 200, (40, 4))).at[1, 2].set(0.0)  # one invalid eps0
    ref = np.asarray(rp._start_curvature(rp._per_branch(start, goal, e0, e1)))
    got = np.asarray(rp._start_curvature_fn(start, goal, e1, 0)(e0))
    assert np.array_equal(np.isnan(ref), np.isnan(got)) and np.isnan(got[0]).all() and np.isnan(got[1, 2])
    ok = ~np.isnan(ref)
    np.testing.assert_allclose(got[ok], ref[ok], rtol=1e-12, atol=0)
    grid = jnp.linspace(10.0, 200.0, 7)
    cg = rp._start_curvature(ph._from_poses(start[:, None], goal[:, None], grid, e1[:, None]))
    gg = rp._start_curvature_fn(start, goal, e1, 1)(grid[:, None])
    np.testing.assert_allclose(np.asarray(gg)[2:], np.asarray(cg)[2:], rtol=1e-12, atol=0)


def test_fast_decoder_equals_reference_decoder():
    """The structure-of-arrays fitness decoder (_decode_fast) ranks exactly as the PHQuintic-based
    reference decoder (_decode(..., exact=False)): same feasibility, J to 1e-12 relative, with and
    without static obstacles."""
    from phjax import objective as obj

    rng = np.random.default_rng(1)
    p = rp.ReplanParams(jnp.asarray(50.0), jnp.asarray(5.0))
    n_feasible = 0
    for trial in range(6):
        start_d = jnp.array([rng.uniform(0, 100), rng.uniform(-20, 20), rng.uniform(-0.3, 0.3)])
        pose_i = jnp.array([start_d[0] + rng.uniform(80, 200), rng.uniform(-100, 100), rng.uniform(-1, 1)])
        goal = jnp.array([600.0, 0.0, 0.0])
        kap_d = jnp.asarray(rng.uniform(-0.005, 0.005))
        obs = ob.Obstacle(jnp.array([start_d[0] + 100, rng.uniform(-40, 40)]), jnp.asarray(rng.uniform(5, 25)),
                          jnp.asarray(rng.uniform(-40, 40, 2)))  # fmt: skip
        statics = (jnp.array([[300.0, 50.0], [400.0, -30.0]]), jnp.array([10.0, 20.0])) if trial % 2 else None
        lo1, hi1 = obj.eps_bounds(start_d, pose_i)
        lo2, hi2 = obj.eps_bounds(pose_i, goal)
        lo, hi = jnp.concatenate([lo1, lo2]), jnp.concatenate([hi1, hi2])
        genes = lo + (hi - lo) * jax.random.uniform(jax.random.key(trial), (200, 4), jnp.float64)
        s1, s2 = rp._decode(genes, start_d, pose_i, goal, kap_d, obs, statics, p, False, REFERENCE_MEASURES)
        ref = np.asarray(jnp.where(s1.feasible & s2.feasible, s1.J + s2.J, jnp.inf))
        got, raw, _ = rp._decode_fast(genes, start_d, pose_i, goal, kap_d, obs, statics, p, lo, hi)
        got = np.asarray(got)
        assert np.array_equal(np.isfinite(got), np.isfinite(ref))
        ok = np.isfinite(ref)
        n_feasible += ok.sum()
        np.testing.assert_allclose(got[ok], ref[ok], rtol=1e-12)
        np.testing.assert_allclose(np.asarray(raw), np.asarray(s1.raw + s2.raw), rtol=1e-12)
    assert n_feasible > 100  # the comparison is not vacuous


@pytest.mark.slow
def test_cli_replan_paper_sim2(tmp_path, capsys):
    """`phjax replan` on simulation 2 without the study: the JSON names the turn order and reports
    an avoidance that keeps R_s and kappa_max; a bad turn_order is rejected naming the key."""
    from pathlib import Path

    from phjax.cli import main

    text = (Path(__file__).parents[1] / "configs" / "paper_sim2.toml").read_text()
    text = text.split("[study]")[0] + "[output]\ndt = 0.1\ngif = false\n"
    cfg = tmp_path / "sim2.toml"
    cfg.write_text(text)
    assert main(["--x64", "replan", str(cfg), "--out", str(tmp_path / "out")]) == 0
    import json

    rep = json.loads((tmp_path / "out" / "replan.json").read_text())
    assert rep["turn_order"] == "behind"
    ev = rep["events"]
    assert ev["status"] == "avoided" and ev["feasible"]
    assert ev["min_clearance"] >= 5.0 - 1e-9 and ev["max_curvature"] <= 0.02 + 1e-12
    assert ev["curvature_continuous"][1]  # the interrupt join
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('turn_order = "behind"', 'turn_order = "ahead"'))
    capsys.readouterr()
    assert main(["replan", str(bad), "--out", str(tmp_path / "bad")]) != 0
    assert "optimizer.turn_order" in capsys.readouterr().err


def test_paper_sim2_turn_cannot_reach_76_deg():
    """docs/replan.md: with S_t = 100, R_o + R_s = 25, V_o = 40, V_u = 50 and the line of sight
    6.6 deg from the UAV heading, the minimal counter-clockwise cone-leaving turn over the obstacle
    headings in 5 deg steps is at most 49 deg (obstacle heading 165 deg from the UAV's, 210 deg
    absolute), 29 deg with the line of sight measured from the x axis (45 deg off the heading):
    far from the paper's 76.4 deg."""

    def max_ccw(los_deg):
        hd = np.deg2rad(np.arange(0.0, 360.0, 5.0))
        n, los = hd.size, np.deg2rad(los_deg)
        p_obs = np.broadcast_to(100.0 * np.array([np.cos(los), np.sin(los)]), (n, 2))
        v_obs = 40.0 * np.stack([np.cos(hd), np.sin(hd)], -1)
        a_ccw, _, _ = ob.avoidance_turns(jnp.zeros((n, 2)), jnp.zeros(n), jnp.full(n, 50.0), jnp.asarray(p_obs),
                                         jnp.asarray(v_obs), jnp.full(n, 25.0))  # fmt: skip
        a = np.rad2deg(np.asarray(a_ccw))
        i = int(np.argmax(np.where(np.isfinite(a), a, -np.inf)))
        return a[i], np.rad2deg(hd[i])

    turn, heading = max_ccw(6.6)
    assert round(float(turn)) == 49 and heading == 165.0
    assert round(float(max_ccw(6.6 - 45.0)[0])) == 29
