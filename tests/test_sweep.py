"""Tests for phjax.sweep and ``phjax sweep``: equality with single calls, chunking, several
devices (forced host devices in a subprocess), bounded memory, config errors naming the key."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest

from phjax import ph
from phjax.cli import main
from phjax.commands.sweep import config_to_kwargs
from phjax.sweeps import FIELDS, sweep

START = [0.0, 0.0, 0.0]
GOAL = [600.0, 800.0, 2 * math.pi / 3]
THETA = np.radians([0.0, 60.0, 150.0])
FRAC = np.array([1 / 15, 1 / 5, 2 / 3])


@pytest.fixture(scope="module")
def table():
    return sweep(START, GOAL, theta_s=THETA, eps=FRAC, relative=True, kappa_max=0.02)


def test_axes_and_fields(table):
    assert table.axes == ("problem", "theta_s", "eps")
    assert table.shape == (1, 3, 3)
    assert set(table.data) == set(FIELDS)
    for v in table.data.values():
        assert v.shape == (1, 3, 3)


def _reference(starts, goals, eps0, eps1):
    """Direct, broadcast (not vmapped) evaluation: select the min-energy branch, then measure."""
    c = ph.from_poses(starts, goals, eps0, eps1)
    chosen = ph.select(c, by="energy")
    m = jax.jit(ph.metrics)(chosen)
    branch = np.argmin(np.asarray(jax.jit(ph.bending_energy)(c)), axis=-1)
    return m, branch


def test_equals_single_calls(table):
    th, f = np.meshgrid(THETA, FRAC, indexing="ij")
    starts = np.stack([0 * th, 0 * th, th], -1)
    m, branch = _reference(starts, np.asarray(GOAL), 1000.0 * f, 1000.0 * f)
    for name in ("max_curvature", "energy", "length", "rotation_index"):
        np.testing.assert_allclose(table[name][0], getattr(m, name), rtol=1e-12, err_msg=name)
    np.testing.assert_array_equal(table["branch"][0], branch)
    kmax = np.asarray(m.max_curvature)
    np.testing.assert_array_equal(table["feasible"][0], kmax <= 0.02)
    want = np.where(kmax <= 0.02, np.asarray(m.length) + np.asarray(m.energy), np.inf)
    np.testing.assert_allclose(table["objective"][0], want, rtol=1e-12)
    assert 0 < table["feasible"].sum() < table["feasible"].size  # both cases exercised


def test_chunked_equals_unchunked(table, tmp_path):
    csv_path = tmp_path / "s.csv"
    small = sweep(START, GOAL, theta_s=THETA, eps=FRAC, relative=True, kappa_max=0.02,
                  chunk_size=4, csv=csv_path)
    # Different chunk sizes may vectorise differently inside XLA: equal to rounding, not bitwise.
    for k in FIELDS:
        np.testing.assert_allclose(small[k], table[k], rtol=1e-13, atol=0)
    small.to_csv(tmp_path / "full.csv")  # the streamed CSV is the same table
    assert csv_path.read_text() == (tmp_path / "full.csv").read_text()
    assert small.summary["n_feasible"] == int(table["feasible"].sum())
    kmin = small.summary["max_curvature"]
    assert kmin["min"] == pytest.approx(table["max_curvature"].min(), rel=1e-13)
    i, j = np.unravel_index(np.argmin(table["max_curvature"][0]), (3, 3))
    assert kmin["argmin"]["theta_s"] == THETA[i] and kmin["argmin"]["eps"] == FRAC[j]


def test_store_false_keeps_only_reductions(table):
    r = sweep(START, GOAL, theta_s=THETA, eps=FRAC, relative=True, kappa_max=0.02, store=False)
    assert r.data == {}
    assert r.summary["energy"]["min"] == table["energy"].min()
    with pytest.raises(KeyError, match="store=True"):
        r["energy"]
    with pytest.raises(ValueError, match="store=True"):
        r.to_csv("unused.csv")


def test_plots(table):
    from phjax.plot.sweep import heatmap, lines

    fig = heatmap(table, "max_curvature", eps_unit="fraction of d")  # the table is relative
    assert fig.axes[0].get_xlabel() == "eps (fraction of d)" and fig.axes[0].get_ylabel() == "theta_s (deg)"
    assert heatmap(table, "max_curvature").axes[0].get_xlabel() == "eps (m)"
    fig = lines(table, "energy", x="eps", hue="theta_s")
    assert len(fig.axes[0].lines) == 3
    with pytest.raises(ValueError, match="axis 'eps9'"):
        lines(table, x="eps9")


def test_npz_roundtrip(table, tmp_path):
    path = table.to_npz(tmp_path / "s.npz")
    z = np.load(path)
    assert tuple(z["axes"]) == table.axes
    np.testing.assert_array_equal(z["max_curvature"], table["max_curvature"])
    np.testing.assert_array_equal(z["coord_eps"], FRAC)


def test_list_mode_and_problem_axis(table):
    r = sweep(START, GOAL, theta_s=THETA, eps=FRAC, relative=True, kappa_max=0.02, grid=False)
    assert r.axes == ("case",) and r.shape == (3,)
    np.testing.assert_array_equal(r.coords["eps"], FRAC)
    diag = np.diagonal(table["max_curvature"][0])
    np.testing.assert_allclose(r["max_curvature"], diag, rtol=1e-13)
    starts = [[0.0, 0.0, THETA[2]], [0.0, 0.0, THETA[0]]]
    g = sweep(starts, GOAL, eps=FRAC, relative=True, kappa_max=0.02)
    assert g.axes == ("problem", "eps") and g.shape == (2, 3)
    np.testing.assert_allclose(g["max_curvature"], table["max_curvature"][0, [2, 0]], rtol=1e-13)
    np.testing.assert_array_equal(g.starts, np.asarray(starts))


def test_float32(table):
    r = sweep(START, GOAL, theta_s=THETA, eps=FRAC, relative=True, dtype=np.float32)
    assert r["length"].dtype == np.float32
    np.testing.assert_allclose(r["length"], table["length"], rtol=1e-5)
    np.testing.assert_allclose(r["max_curvature"], table["max_curvature"], rtol=2e-3)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(eps=[]), "eps must not be an empty range"),
        (dict(eps=[1.0, -1.0]), "eps must be positive"),
        (dict(eps=[[1.0]]), "eps must be a scalar or a 1-D"),
        (dict(eps=1.0, eps0=1.0), "either eps"),
        (dict(eps0=1.0), "eps0 and eps1"),
        (dict(eps=1.0, by="curvy"), "by must be one of"),
        (dict(eps=1.0, chunk_size=0), "chunk_size"),
        (dict(eps=[1.0, 2.0], kappa_max=[0.1, 0.2, 0.3], grid=False), "same length"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        sweep(START, GOAL, **kwargs)


def test_bad_start():
    with pytest.raises(ValueError, match="start"):
        sweep([0.0, 0.0], GOAL, eps=1.0)
    with pytest.raises(ValueError, match="differ"):
        sweep([600.0, 800.0, 0.0], GOAL, eps=1.0)


GOOD = {
    "problem": {"start_deg": [0, 0, 0], "goal_deg": [600, 800, 120]},
    "grid": {"theta_s_deg": [0, 30], "eps": [0.1, 0.2], "relative": True, "kappa_max": 0.02},
}


def _with(section, **kv):
    data = json.loads(json.dumps(GOOD))
    data.setdefault(section, {}).update(kv)
    return data


def test_config_to_kwargs():
    kw, want_csv = config_to_kwargs(GOOD)
    assert kw["theta_s"] == pytest.approx([0.0, math.pi / 6])
    assert kw["kappa_max"] == 0.02  # a number stays a fixed parameter, not an axis
    assert kw["goal"][2] == pytest.approx(2 * math.pi / 3)
    assert want_csv
    data = _with("grid", eps_range=[0.1, 0.3, 3])
    del data["grid"]["eps"]
    kw, _ = config_to_kwargs(data)
    assert kw["eps"] == pytest.approx([0.1, 0.2, 0.3])


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (_with("grid", epsilon=[0.1]), "grid.epsilon"),
        (_with("run", chunks=3), "run.chunks"),
        (_with("problem", speed=3), "problem.speed"),
        (_with("grid", eps="big"), "grid.eps"),
        (_with("grid", eps=[]), "grid.eps is an empty range"),
        (_with("grid", theta_s_deg_range=[0, 150, 0]), "grid.theta_s_deg_range is an empty range"),
        (_with("grid", eps=[0.1, -0.2]), "grid.eps must be positive"),
        (_with("run", chunk_size=1.5), "run.chunk_size"),
        (_with("run", mode="cube"), "run.mode"),
        (_with("grid", relative="yes"), "grid.relative"),
        ({"grid": GOOD["grid"]}, "problem.start"),
        (_with("problem", start=[0, 0, 0]), "problem.start"),
    ],
)
def test_bad_configs_name_the_key(data, match):
    data = {k: {kk: vv for kk, vv in v.items() if vv is not None} for k, v in data.items()}
    with pytest.raises(ValueError, match=match.replace(".", r"\.")):
        config_to_kwargs(data)


def test_cli(tmp_path, capsys):
    cfg = tmp_path / "s.toml"
    cfg.write_text(
        '[problem]\nstart_deg = [0, 0, 0]\ngoal_deg = [600, 800, 120]\n'
        '[grid]\ntheta_s_deg = [0, 90]\neps = [0.1, 0.2]\nrelative = true\nkappa_max = 0.02\n'
        '[run]\nprogress = false\n'
    )
    out = tmp_path / "out"
    assert main(["sweep", str(cfg), "--out", str(out)]) == 0
    z = np.load(out / "sweep.npz")
    assert z["max_curvature"].shape == (1, 2, 2)
    assert (out / "sweep.csv").read_text().count("\n") == 5
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_points"] == 4
    assert (out / "sweep.png").stat().st_size > 1000
    bad = tmp_path / "bad.toml"
    bad.write_text('[problem]\nstart = [0, 0, 0]\ngoal = [1, 1, 0]\n[grid]\neps = [0.1]\nfoo = 1\n')
    assert main(["sweep", str(bad), "--out", str(out)]) == 2
    assert "grid.foo" in capsys.readouterr().err


def _run(code: str, devices: int | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    if devices:
        env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}"
    env["JAX_PLATFORMS"] = "cpu"
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env,
                          capture_output=True, text=True, timeout=300)


def test_four_devices_equal_single_device(table, tmp_path):
    out = tmp_path / "multi.npz"
    code = f"""
    import math, jax, numpy as np
    jax.config.update("jax_enable_x64", True)
    assert len(jax.devices()) == 4, jax.devices()
    from phjax import sweeps as S
    flat = S._put(np.arange(12), S._mesh())
    assert len(flat.sharding.device_set) == 4
    r = S.sweep({START}, {GOAL}, theta_s={THETA.tolist()}, eps={FRAC.tolist()}, relative=True,
                kappa_max=0.02, chunk_size=5)
    r.to_npz({str(out)!r})
    """
    proc = _run(code, devices=4)
    assert proc.returncode == 0, proc.stderr[-3000:]
    z = np.load(out)
    for k in FIELDS:
        np.testing.assert_allclose(z[k], table[k], rtol=1e-13, atol=0)


@pytest.mark.slow
def test_bounded_memory_huge_grid():
    """A 4e8-point grid whose float64 result alone would need 3.2 GB runs in bounded memory."""
    code = """
    import resource, jax, jax.numpy as jnp, numpy as np
    jax.config.update("jax_enable_x64", True)
    from phjax.sweeps import sweep

    def bowl(start, goal, kappa_max, lambda1, lambda2, a, b):
        return {"y": (a - 0.3) ** 2 + (b + 0.1) ** 2}

    n = 20000
    a = np.linspace(-1.0, 1.0, n)
    r = sweep([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], point_fn=bowl, extra={"a": a, "b": a},
              store=False, chunk_size=2 ** 21)
    assert r.shape == (1, n, n) and not r.data
    s = r.summary["y"]
    i, j = np.argmin(np.abs(a - 0.3)), np.argmin(np.abs(a + 0.1))
    assert abs(s["argmin"]["a"] - a[i]) < 1e-15 and abs(s["argmin"]["b"] - a[j]) < 1e-15, s
    assert abs(s["max"] - ((-1 - 0.3) ** 2 + (1 + 0.1) ** 2)) < 1e-12
    # this process's own peak (VmHWM): ru_maxrss would inherit the high-water mark of the parent
    # that forked it (a pytest worker after the big planner tests: ~2.2 GB)
    try:
        hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM")][0]
        print("PEAK_MB", int(hwm.split()[1]) / 1024)
    except OSError:  # not Linux
        print("PEAK_MB", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    """
    proc = _run(code)
    assert proc.returncode == 0, proc.stderr[-3000:]
    peak_mb = float(proc.stdout.split("PEAK_MB")[1])
    full_mb = 20000 * 20000 * 8 / 2**20
    assert peak_mb < 1500 < full_mb, (peak_mb, full_mb)


# ---------------------------------------------------------------------------------------------
# sweeps of optimised plans ([run] point = "plan")

PLAN_START, PLAN_GOAL = [0.0, 0.0, 0.5236], [200.0, 500.0, 3.927]


def test_plan_config_to_kwargs():
    from phjax.sweeps import PlanPoint

    kw, _ = config_to_kwargs({
        "problem": {"start": [0, 0, 0], "goal": [600, 800, 0]},
        "grid": {"theta_f_deg_range": [0, 180, 3], "kappa_max": [0.01, 0.02], "distance": [500, 1000], "mu": 3.0},
        "plan": {"n_gen": 5, "seed": 7},
        "run": {"point": "plan"},
    })  # fmt: skip
    assert isinstance(kw["point_fn"], PlanPoint) and kw["point_fn"].seed == 7
    assert kw["point_fn"].settings.algorithm.n_gen == 5
    assert kw["extra"] == {"distance": [500, 1000], "mu": 3.0}
    assert kw["lambda1"] == 0.008 and kw["lambda2"] == 40.0 and "eps" not in kw
    np.testing.assert_allclose(kw["theta_f"], np.radians([0, 90, 180]))


@pytest.mark.parametrize(
    "data, match",
    [
        ({"grid": {"eps": [0.1], "kappa_max": 0.02}, "run": {"point": "plan"}}, "grid.eps: a sweep of plans"),
        ({"grid": {"eps": [0.1], "distance": [100.0]}}, r"grid.distance is an axis of a sweep of plans"),
        ({"grid": {"eps": [0.1]}, "plan": {"n_gen": 3}}, r"\[plan\] table needs"),
        ({"grid": {"kappa_max": [0.02, 0.0]}, "run": {"point": "plan"}}, "grid.kappa_max must be positive, got 0.0"),
        ({"grid": {"distance": [-1.0]}, "run": {"point": "plan"}}, "grid.distance must be positive"),
        ({"grid": {}, "plan": {"variant": "best"}, "run": {"point": "plan"}}, "plan.variant"),
        ({"grid": {}, "run": {"point": "optimum"}}, "run.point"),
    ],
)
def test_bad_plan_configs_name_the_key(data, match):
    base = {"problem": {"start": [0, 0, 0], "goal": [600, 800, 0]}}
    with pytest.raises(ValueError, match=match):
        config_to_kwargs({**base, **data})


@pytest.fixture(scope="module")
def plans():
    from phjax.sweeps import plan_point

    return sweep(PLAN_START, PLAN_GOAL, point_fn=plan_point(seed=3), kappa_max=[0.01, 0.02], lambda1=0.008,
                 lambda2=40.0, extra={"distance": [300.0, 600.0]}, chunk_size=4)  # fmt: skip


@pytest.mark.slow
def test_plan_sweep_equals_planner(plans):
    """Each point is phjax.plan at its (moved) goal with the key fold_in(key(seed), index)."""
    import jax

    from phjax import planner

    assert plans.axes == ("problem", "kappa_max", "distance") and plans.shape == (1, 2, 2)
    d = math.hypot(PLAN_GOAL[0], PLAN_GOAL[1])
    for flat, (_, i, j) in enumerate(np.ndindex(plans.shape)):
        dist, kmax = [300.0, 600.0][j], [0.01, 0.02][i]
        goal = [PLAN_GOAL[0] * dist / d, PLAN_GOAL[1] * dist / d, PLAN_GOAL[2]]
        ref = planner.plan(PLAN_START, goal, kmax, key=jax.random.fold_in(jax.random.key(3), flat), lam1=0.008,
                           lam2=40.0)  # fmt: skip
        at = (0, i, j)
        assert bool(ref.feasible) == bool(plans["feasible"][at])
        assert int(ref.branch) == int(plans["branch"][at])
        # the chunk is one batched call: its float order differs from a single plan's in the last
        # bits, which the EDA's generations carry into eps (measured 5.6e-10 relative)
        np.testing.assert_allclose([plans["eps0"][at], plans["eps1"][at]], ref.eps, rtol=1e-8)
        np.testing.assert_allclose(plans["J"][at], ref.J, rtol=1e-10)
    feas = plans["feasible"]
    assert feas.any()
    assert np.all(plans["max_curvature"][feas] <= np.asarray([0.01, 0.02])[None, :, None].repeat(2, -1)[feas])
    np.testing.assert_allclose(plans["J"][feas], 0.008 * plans["length"][feas] + 40.0 * plans["energy"][feas],
                               rtol=1e-12)  # fmt: skip
    assert np.all(np.isinf(plans["J"][~feas]))


@pytest.mark.slow
def test_plan_sweep_chunking_and_cli(plans, tmp_path):
    from phjax.cli import main
    from phjax.sweeps import plan_point

    r = sweep(PLAN_START, PLAN_GOAL, point_fn=plan_point(seed=3), kappa_max=[0.01, 0.02], lambda1=0.008,
              lambda2=40.0, extra={"distance": [300.0, 600.0]}, chunk_size=4, chunks=tmp_path / "c")  # fmt: skip
    for k in plans.data:
        assert np.array_equal(r[k], plans[k]), k
    cfg = os.path.join(os.path.dirname(__file__), "..", "configs", "sweep_plans.toml")
    assert main(["--x64", "sweep", cfg, "--out", str(tmp_path / "o"), "--no-progress"]) == 0
    z = np.load(tmp_path / "o" / "sweep.npz")
    assert z["J"].shape == (1, 7, 4) and (tmp_path / "o" / "sweep.png").exists()
