"""phjax.montecarlo and ``phjax montecarlo``: config checks, statistics against direct counts,
and (slow: the batched re-planner compiles in minutes) a tiny study run here, on a process pool
and resumed from its chunks, bit for bit."""

import concurrent.futures as cf
import math
import multiprocessing as mp

import jax
import numpy as np
import pytest

from phjax import montecarlo as mc
from phjax import replanning as rp
from phjax.commands.montecarlo import SCHEMA, config_to_encounters
from phjax.config import parse_config

TINY = mc.Encounters(n=6, n_pop=6, n_gen=3, obstacle_speed=(10.0, 40.0))


def test_config_to_encounters():
    enc, run = config_to_encounters(parse_config({
        "mission": {"goal_deg": [800, 100, 10]},
        "encounters": {"n": 50, "bearing_deg": [-30, 30], "speed": [40, 60]},
        "replan": {"stall": 3},
        "run": {"chunk_size": 16},
    }, SCHEMA))  # fmt: skip
    assert enc.n == 50 and enc.speed == (40.0, 60.0) and enc.stall == 3 and run["chunk_size"] == 16
    np.testing.assert_allclose(enc.bearing, np.radians([-30, 30]))
    np.testing.assert_allclose(enc.goal, [800, 100, math.radians(10)])


@pytest.mark.parametrize(
    "data, match",
    [
        ({"encounters": {"n": 0}}, "encounters.n must be in"),
        ({"encounters": {"speed": [60, 40]}}, "encounters.speed must be"),
        ({"encounters": {"radius": [-1, 5]}}, "encounters.radius must be"),
        ({"encounters": {"detect_at": [0.5, 1.5]}}, "encounters.detect_at must be"),
        ({"encounters": {"detect_distance": [0, 100]}}, "encounters.detect_distance must be"),
        ({"mission": {"kappa_max": 0.0}}, "mission.kappa_max must be > 0"),
        ({"replan": {"turn_order": "front"}}, "replan.turn_order"),
        ({"encounters": {"radii": [1, 2]}}, "unknown key 'encounters.radii'"),
    ],
)
def test_bad_configs_name_the_key(data, match):
    with pytest.raises(ValueError, match=match):
        config_to_encounters(parse_config(data, SCHEMA))


@pytest.mark.parametrize(
    "change, match",
    [({"n": 0}, "n must be"), ({"speed": (1.0, 0.5)}, "speed must be"), ({"goal": (0.0, 0.0, 1.0)}, "must differ"),
     ({"variant": "x"}, "variant"), ({"stall": 0}, "stall"), ({"seed": -1}, "seed")],
)  # fmt: skip
def test_encounters_check(change, match):
    import dataclasses

    with pytest.raises(ValueError, match=match):
        dataclasses.replace(TINY, **change).check()


def test_statistics_counts():
    rng = np.random.default_rng(1)
    n = 200
    status = rng.choice([rp.CLEAR, rp.AVOIDED, rp.NO_AVOIDANCE, rp.OVERLAP], n)
    data = {"status": status, "needed": status != rp.CLEAR, "min_clearance": rng.uniform(-10, 40, n),
            "max_curvature": rng.uniform(0.0, 0.03, n), "curvature_continuous": rng.random((n, 2)) < 0.5}  # fmt: skip
    s = mc.statistics(data, TINY)
    ok = (status == rp.AVOIDED) | (status == rp.CLEAR)
    cl, k = data["min_clearance"], data["max_curvature"]
    assert s["n"] == n and s["avoided"] + s["clear"] + s["no_feasible_avoidance"] + s["overlap"] == n
    assert s["collisions"] == sum(1 for i in range(n) if ok[i] and cl[i] < 0)
    assert s["safety_violations"] == sum(1 for i in range(n) if ok[i] and cl[i] < 5.0 - 1e-6)
    assert s["curvature_violations"] == sum(1 for i in range(n) if ok[i] and k[i] > 0.02 * (1 + 1e-9))
    assert s["no_feasible_share_of_needed"] == pytest.approx((status == rp.NO_AVOIDANCE).sum() / (status != 0).sum())
    assert s["clearance_avoided_percentiles"]["50"] == pytest.approx(np.median(cl[status == rp.AVOIDED]))


@pytest.fixture(scope="module")
def tiny():
    return mc.run(TINY, chunk_size=3)


@pytest.mark.slow
def test_tiny_study(tiny):
    d = tiny.data
    assert set(d) == set(mc.DRAWS) | set(mc.FIELDS) and all(len(v) == 6 for v in d.values())
    for name, (lo, hi) in zip(mc.DRAWS, TINY.ranges(), strict=True):
        assert np.all((d[name] >= lo) & (d[name] <= hi)), name
    # the nominal is straight along +x from the origin: the arc length to detection is x there
    from phjax import ph

    x_d = np.asarray(ph.evaluate(jax.tree.map(jax.numpy.asarray, tiny.nominal), jax.numpy.asarray(d["t_detect"])))[:, 0]
    np.testing.assert_allclose(d["detect_time"], x_d / 50.0, rtol=1e-9)
    ok = np.isin(d["status"], (rp.AVOIDED, rp.CLEAR))
    assert np.all(d["max_curvature"][d["status"] == rp.AVOIDED] <= 0.02 * (1 + 1e-9))
    assert np.all(d["min_clearance"][ok] >= 5.0 - 1e-6)
    assert tiny.summary["n"] == 6


@pytest.mark.slow
def test_tiny_study_pool_and_resume(tiny, tmp_path):
    with cf.ProcessPoolExecutor(2, mp_context=mp.get_context("spawn")) as ex:
        r = mc.run(TINY, chunk_size=3, executor=ex, chunks=tmp_path / "c")
    for k in tiny.data:
        assert np.array_equal(r[k], tiny[k]), k
    assert r.summary == tiny.summary
    files = sorted((tmp_path / "c").glob("chunk-*.npz"))
    assert len(files) == 2
    files[0].unlink()
    r2 = mc.run(TINY, chunk_size=3, chunks=tmp_path / "c")  # one chunk loaded, one computed
    for k in tiny.data:
        assert np.array_equal(r2[k], tiny[k]), k
    with pytest.raises(ValueError, match="kappa_max: stored 0.02, now 0.03"):
        import dataclasses

        mc.run(dataclasses.replace(TINY, kappa_max=0.03), chunk_size=3, chunks=tmp_path / "c")


@pytest.mark.slow
def test_cli(tiny, tmp_path, capsys):
    from phjax.cli import main

    cfg = tmp_path / "mc.toml"
    cfg.write_text("[encounters]\nn = 6\nobstacle_speed = [10, 40]\n[replan]\nn_pop = 6\nn_gen = 3\n"
                   "[run]\nchunk_size = 3\nprogress = false\n")  # fmt: skip
    assert main(["--x64", "montecarlo", str(cfg), "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "montecarlo: 6 encounters" in out
    z = np.load(tmp_path / "o" / "montecarlo.npz")
    assert np.array_equal(z["status"], tiny["status"])
    assert (tmp_path / "o" / "montecarlo.png").exists() and (tmp_path / "o" / "montecarlo.csv").exists()
