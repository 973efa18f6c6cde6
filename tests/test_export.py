"""Exports to flight tools: WGS-84 conversions against closed forms, equal-arc waypoints on the
curve, the QGroundControl .plan and QGC WPL 110 formats, bad input, the CLI flag."""

import json
import math

import jax.numpy as jnp
import numpy as np
import pytest

from phjax import export as X
from phjax import ph

HOMES = [(47.3977, 8.5456, 488.0), (0.0, 0.0, 0.0), (-33.9, 151.2, 20.0), (78.2, 179.9, 5.0)]


@pytest.mark.parametrize("home", HOMES)
def test_enu_geodetic_round_trip(home):
    rng = np.random.default_rng(1)
    enu = rng.uniform(-50e3, 50e3, (200, 3)) * np.array([1.0, 1.0, 0.02])
    geo = X.enu_to_geodetic(enu[:, 0], enu[:, 1], enu[:, 2], home)
    back = X.geodetic_to_enu(geo[:, 0], geo[:, 1], geo[:, 2], home)
    np.testing.assert_allclose(back, enu, atol=1e-6)  # metres, over +-50 km
    assert np.all(np.abs(geo[:, 0]) <= 90) and np.all(np.abs(geo[:, 1]) <= 180)


def test_small_offsets_match_the_radii_of_curvature():
    # at the equator: 1 km north is 1000 / M rad of latitude with M = a (1 - e^2), 1 km east is
    # 1000 / a rad of longitude, and a tangent-plane point lies d^2 / (2 R) above the ellipsoid
    a, e2 = X.WGS84_A, X.WGS84_F * (2 - X.WGS84_F)
    d = 1000.0
    lat, lon, h = X.enu_to_geodetic(0.0, d, 0.0, (0.0, 0.0, 0.0))
    M = a * (1 - e2)
    assert math.radians(lat) * M == pytest.approx(d, abs=1e-3) and lon == pytest.approx(0.0, abs=1e-12)
    assert h == pytest.approx(d * d / (2 * M), abs=1e-4)
    lat, lon, h = X.enu_to_geodetic(d, 0.0, 0.0, (0.0, 0.0, 0.0))
    assert math.radians(lon) * a == pytest.approx(d, abs=1e-3) and lat == pytest.approx(0.0, abs=1e-12)
    assert h == pytest.approx(d * d / (2 * a), abs=1e-4)


def _curve():
    start, goal = jnp.array([0.0, 0.0, np.pi / 6]), jnp.array([200.0, 500.0, 5 * np.pi / 4])
    return ph.take_branch(ph.from_poses(start, goal, 97.3, 98.2), 2)


def test_waypoints_at_equal_arc_length_on_the_curve():
    c = _curve()
    pts = X.path_waypoints(c, spacing=25.0)
    L = float(ph.arc_length(c))
    assert len(pts) == math.ceil(L / 25.0) + 1
    cp = np.asarray(ph.control_points(c))
    np.testing.assert_allclose(pts[0, :2], cp[0], atol=1e-9)
    np.testing.assert_allclose(pts[-1, :2], cp[-1], atol=1e-9)
    assert pts[0, 2] == pytest.approx(np.pi / 6, abs=1e-9)
    # every waypoint is on the curve, at arc lengths L k / n
    t = ph.param_at_length(c, jnp.asarray(np.linspace(0, L, len(pts))))
    np.testing.assert_allclose(np.asarray(ph.evaluate(c, t)), pts[:, :2], atol=1e-6)
    chords = np.linalg.norm(np.diff(pts[:, :2], axis=0), axis=1)
    assert np.all(chords <= 25.0 + 1e-9) and np.all(chords > 0.9 * L / (len(pts) - 1))


def test_qgc_plan_and_wpl_formats():
    home = HOMES[0]
    pts = X.path_waypoints(_curve(), spacing=50.0)
    plan = X.qgc_plan(pts, home, altitude=60.0, speed=40.0)
    text = json.dumps(plan, allow_nan=False)  # strict JSON: no NaN anywhere
    plan = json.loads(text)
    assert plan["fileType"] == "Plan" and plan["mission"]["version"] == 2
    assert plan["mission"]["plannedHomePosition"] == list(home)
    items = plan["mission"]["items"]
    assert len(items) == len(pts) + 1
    assert items[0]["command"] == 178 and items[0]["params"][1] == 40.0
    geo = X.enu_to_geodetic(pts[:, 0], pts[:, 1], 0.0 * pts[:, 0], home)
    for k, it in enumerate(items[1:]):
        assert it["command"] == 16 and it["frame"] == 3 and it["doJumpId"] == k + 2
        lat, lon, alt = it["params"][4:]
        assert lat == pytest.approx(geo[k, 0], abs=1e-12) and lon == pytest.approx(geo[k, 1], abs=1e-12)
        assert alt == 60.0
    wpl = X.qgc_wpl(pts, home, altitude=60.0).splitlines()
    assert wpl[0] == "QGC WPL 110" and len(wpl) == len(pts) + 2
    rows = [r.split("\t") for r in wpl[1:]]
    assert all(len(r) == 12 for r in rows)
    assert rows[0][:4] == ["0", "1", "0", "16"] and float(rows[0][8]) == home[0]
    lat = np.array([float(r[8]) for r in rows[1:]])
    np.testing.assert_allclose(lat, geo[:, 0], atol=1e-10)
    assert {r[2] for r in rows[1:]} == {"3"}


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda p, c: X.qgc_plan(p, (91.0, 0.0, 0.0)), "latitude"),
        (lambda p, c: X.qgc_plan(p, (0.0, 200.0, 0.0)), "longitude"),
        (lambda p, c: X.qgc_plan(p, (0.0, 0.0)), "home"),
        (lambda p, c: X.qgc_plan(p, HOMES[0], speed=-1.0), "speed"),
        (lambda p, c: X.qgc_wpl(p, HOMES[0], altitude=float("nan")), "altitude"),
        (lambda p, c: X.qgc_plan(p[:, :1], HOMES[0]), "points"),
        (lambda p, c: X.path_waypoints(c, spacing=0.0), "spacing"),
        (lambda p, c: X.path_waypoints(ph.from_poses([0.0, 0, 0], [100.0, 0, 0], 30.0, 30.0)), "curve"),
    ],
)
def test_bad_input_names_the_field(call, field):
    c = _curve()
    pts = X.path_waypoints(c, spacing=100.0)
    with pytest.raises(ValueError, match=field):
        call(pts, c)


def test_cli_plan_exports_a_mission(tmp_path):
    from phjax.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text(
        "seed = 1\n[problem]\nstart_deg = [0, 0, 30]\ngoal_deg = [200, 500, 225]\n"
        "kappa_max = 0.02\n[eda]\nn_pop = 6\nn_gen = 4\n"
    )
    out = tmp_path / "o"
    args = ["plan", str(cfg), "--out", str(out), "--no-figures", "--export-home", "47.3977,8.5456,488"]
    assert main(args) == 0
    plan = json.loads((out / "mission.plan").read_text())
    rep = json.loads((out / "result.json").read_text())
    n = len(plan["mission"]["items"])
    assert n == math.ceil(rep["result"]["length"] / 10.0) + 1
    assert (out / "mission.waypoints").read_text().startswith("QGC WPL 110\n")
    assert main(["plan", str(cfg), "--out", str(out), "--no-figures", "--export-home", "47,8"]) == 2
