"""Exports to flight tools: WGS-84 conversions against closed forms, equal-arc waypoints on the
curve, the QGroundControl .plan and QGC WPL 110 formats (the same items in both), the flyability
check and the speed fit, the mission's items, the waypoint spacing and acceptance-radius rules, bad
input, the CLI flags and config keys."""

import json
import math
import re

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


PLAN_CFG = (
    "seed = 1\n[problem]\nstart_deg = [0, 0, 30]\ngoal_deg = [200, 500, 225]\n"
    "kappa_max = 0.02\n[eda]\nn_pop = 6\nn_gen = 4\n"
)


def test_cli_plan_exports_a_mission(tmp_path, capsys):
    from phjax.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text(PLAN_CFG)
    out = tmp_path / "o"
    args = ["plan", str(cfg), "--out", str(out), "--no-figures", "--export-home", "47.3977,8.5456,488"]
    assert main(args) == 0
    plan = json.loads((out / "mission.plan").read_text())
    rep = json.loads((out / "result.json").read_text())
    items = plan["mission"]["items"]
    commands = [it["command"] for it in items]
    # takeoff, speed, waypoints, return to launch (the defaults: fixed wing, mission end "return")
    assert commands[:2] == [22, 178] and commands[-1] == 20 and set(commands[2:-1]) == {16}
    assert rep["export"]["items"] == commands and rep["export"]["vehicle"] == "fixed-wing"
    legs = math.ceil(rep["result"]["length"] / rep["export"]["spacing"] - 1e-9)
    assert commands.count(16) == legs  # legs + 1 points less the start, which sits on home
    _assert_same_items(plan, (out / "mission.waypoints").read_text())
    assert main(["plan", str(cfg), "--out", str(out), "--no-figures", "--export-home", "47,8"]) == 2

    # too fast for the path's curvature: refused with the numbers, exit 2; --fit-speed lowers it
    capsys.readouterr()
    assert main([*args, "--export-speed", "40"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert re.search(r"not flyable by a fixed-wing at 40 m/s: V\^2 max\|kappa\| = 40\^2 \* 0\.0\d+ 1/m = "
                     r"[\d.]+ m/s\^2 exceeds g tan\(30 deg\) = 5\.66 m/s\^2", err), err  # fmt: skip
    assert main([*args, "--export-speed", "40", "--fit-speed", "--mission-end", "land"]) == 0
    rep = json.loads((out / "result.json").read_text())["export"]
    kmax = json.loads((out / "result.json").read_text())["result"]["max_curvature"]
    assert rep["requested_speed"] == 40.0 and rep["speed"] < 40.0
    assert rep["speed"] == pytest.approx(math.sqrt(X.G * math.tan(math.radians(30)) / kmax), abs=0.011)
    assert rep["items"][-1] == 21 and "lowered from 40" in capsys.readouterr().err


def test_cli_export_config_keys(tmp_path):
    from phjax.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text(PLAN_CFG + '[export]\nhome = [47.3977, 8.5456, 488.0]\nvehicle = "multirotor"\n'
                   'mission_end = "loiter"\nspeed = 4.0\naltitude = 30.0\n')  # fmt: skip
    out = tmp_path / "o"
    assert main(["plan", str(cfg), "--out", str(out), "--no-figures"]) == 0
    items = json.loads((out / "mission.plan").read_text())["mission"]["items"]
    assert [items[0]["command"], items[1]["command"], items[-1]["command"]] == [22, 178, 17]
    assert items[0]["params"][0] == 0.0 and items[0]["params"][6] == 30.0  # multirotor: no takeoff pitch
    assert items[1]["params"][:2] == [1, 4.0]  # ground speed 4 m/s
    bad = tmp_path / "bad.toml"
    bad.write_text(PLAN_CFG + '[export]\nvehicle = "blimp"\n')
    assert main(["plan", str(bad), "--out", str(out), "--no-figures"]) == 2
    bad.write_text(PLAN_CFG + "[export]\nhome = [47.0, 8.0, 0.0]\nvehicle = \"multirotor\"\nloiter_to_alt = true\n")
    assert main(["plan", str(bad), "--out", str(out), "--no-figures"]) == 2


def test_cli_choices_are_the_export_constants():
    from phjax.commands import plan as cmd

    assert cmd.VEHICLES == X.VEHICLES and cmd.MISSION_ENDS == X.MISSION_ENDS


# ---------------------------------------------------------------------------------------------
# the mission: flyability, items, spacing, acceptance radius, the two formats


HOME = HOMES[0]


def _parse_wpl(text):
    lines = text.splitlines()
    assert lines[0] == "QGC WPL 110"
    rows = [r.split("\t") for r in lines[1:]]
    assert all(len(r) == 12 for r in rows)
    return rows


def _assert_same_items(plan: dict, wpl: str):
    """The .plan and the WPL file carry the same items: command, frame, the 7 parameters (null in
    JSON is nan in WPL: the MAVLink NaN, "unchanged"), autocontinue; home is WPL item 0."""
    items = plan["mission"]["items"]
    rows = _parse_wpl(wpl)
    assert len(rows) == len(items) + 1
    assert rows[0][:4] == ["0", "1", "0", "16"]
    assert [float(v) for v in rows[0][8:11]] == plan["mission"]["plannedHomePosition"]
    for k, (it, row) in enumerate(zip(items, rows[1:]), start=1):
        assert int(row[0]) == k and row[1] == "0" and row[11] == "1" and it["autoContinue"] is True
        assert int(row[2]) == it["frame"] and int(row[3]) == it["command"]
        for p_plan, p_wpl in zip(it["params"], row[4:11]):
            if p_plan is None:
                assert p_wpl == "nan"
            else:
                assert float(p_wpl) == p_plan


def _mission(**kw):
    return X.build_mission(_curve(), HOME, 60.0, **kw)


def _enu(item):
    """An item's local (x, y), to 1e-4 relative: the mission's positions are the planning plane's
    points carried to the ellipsoid, so reading them back at height 0 scales them slightly."""
    lat, lon = item.params[4], item.params[5]
    return X.geodetic_to_enu(lat, lon, 0.0, HOME)[:2]


def test_refuses_a_path_too_curved_for_the_speed():
    kmax = float(ph.max_curvature(_curve()))
    limit = X.G * math.tan(math.radians(30.0))
    v_max = math.sqrt(limit / kmax)
    _mission(speed=0.999 * v_max)  # just flyable
    with pytest.raises(ValueError, match=r"not flyable by a fixed-wing at .* exceeds g tan\(30 deg\)") as exc:
        _mission(speed=1.001 * v_max)
    msg = str(exc.value)
    assert "\n" not in msg and f"{(1.001 * v_max) ** 2 * kmax:.3g} m/s^2" in msg
    assert f"<= {math.floor(v_max * 100) / 100:g} m/s" in msg
    # a lateral-acceleration limit instead of a bank angle, and a steeper bank
    with pytest.raises(ValueError, match="exceeds the max lateral acceleration 2 m/s"):
        _mission(vehicle="multirotor", speed=10.0, max_lateral_accel=2.0)
    _mission(speed=1.001 * v_max, max_bank_deg=31.0)
    with pytest.raises(ValueError, match="max_bank_deg or max_lateral_accel, not both"):
        _mission(max_bank_deg=30.0, max_lateral_accel=3.0)
    for bad in (dict(max_bank_deg=90.0), dict(speed=0.0), dict(vehicle="blimp"), dict(max_lateral_accel=-1.0)):
        with pytest.raises(ValueError, match=next(iter(bad))):
            _mission(**bad)


@pytest.mark.parametrize("kw", [dict(speed=40.0), dict(vehicle="multirotor", speed=30.0, max_lateral_accel=4.0)])
def test_fit_speed_lowers_the_speed_to_the_limit(kw):
    m = _mission(fit_speed=True, **kw)
    kmax = float(ph.max_curvature(_curve()))
    v = m.vehicle.speed
    assert m.requested_speed == kw["speed"] and v < kw["speed"]
    assert v == pytest.approx(math.sqrt(m.vehicle.lateral_accel_limit / kmax), abs=0.0101)
    assert v**2 * kmax <= m.vehicle.lateral_accel_limit and m.flyability.flyable
    speed_item = next(it for it in m.items if it.command == 178)
    assert speed_item.params[1] == v
    assert f"lowered from {kw['speed']:g}" in m.summary()
    assert _mission(speed=10.0, fit_speed=True).requested_speed is None  # flyable: unchanged


@pytest.mark.parametrize("vehicle", X.VEHICLES)
@pytest.mark.parametrize("end", X.MISSION_ENDS)
def test_mission_items_and_the_two_files_agree(vehicle, end, tmp_path):
    loiter = vehicle == "fixed-wing" and end == "loiter"
    m = X.write_mission(_curve(), tmp_path, HOME, 60.0, vehicle=vehicle, mission_end=end, loiter_to_alt=loiter)
    cmds = [it.command for it in m.items]
    head = [22, 178, 31] if loiter else [22, 178]
    end_cmd = {"land": 21, "loiter": 17, "return": 20}[end]
    assert cmds[: len(head)] == head and cmds[-1] == end_cmd and set(cmds[len(head) : -1]) == {16}
    takeoff = m.items[0]
    assert takeoff.params[4:] == (HOME[0], HOME[1], 60.0) and takeoff.params[3] is None
    assert takeoff.params[0] == (15.0 if vehicle == "fixed-wing" else 0.0)
    assert m.items[1].params[:3] == ((0 if vehicle == "fixed-wing" else 1), m.vehicle.speed, -1)
    last = m.items[-1]
    goal_wp = [it for it in m.items if it.command == 16][-1]
    if end == "return":
        assert last.frame == 2 and last.params == (0,) * 7
    else:  # at the goal: the last waypoint's position
        assert last.params[4:6] == goal_wp.params[4:6] and last.params[3] is None
        assert last.params[6] == (0.0 if end == "land" else 60.0)
    if end == "loiter":
        r = abs(last.params[2])
        assert r == (pytest.approx(1.2 * m.vehicle.min_turn_radius) if vehicle == "fixed-wing" else 0.0)
    plan = json.loads(m.paths[0].read_text())
    assert plan["mission"]["vehicleType"] == (1 if vehicle == "fixed-wing" else 2)
    assert [it["command"] for it in plan["mission"]["items"]] == cmds
    _assert_same_items(plan, m.paths[1].read_text())


def test_loiter_to_alt_circle_is_tangent_to_the_start_pose():
    c = _curve()
    m = _mission(loiter_to_alt=True, takeoff_altitude=20.0)
    loiter = next(it for it in m.items if it.command == 31)
    assert m.items[0].params[6] == 20.0 and loiter.params[6] == 60.0  # climbs in the loiter
    r = abs(loiter.params[1])
    assert r == pytest.approx(1.2 * m.vehicle.min_turn_radius) and r > m.vehicle.min_turn_radius
    centre = _enu(loiter)
    p0, h0 = np.asarray(ph.control_points(c))[0], np.pi / 6
    assert np.linalg.norm(centre - p0) == pytest.approx(r, rel=1e-4)
    assert abs(np.dot(centre - p0, [math.cos(h0), math.sin(h0)])) < 1e-4 * r  # perpendicular to the heading
    k0 = float(ph.curvature(c, 0.0))
    d = centre - p0
    left = math.cos(h0) * d[1] - math.sin(h0) * d[0] > 0
    assert left == (k0 >= 0) and (loiter.params[1] < 0) == left  # negative radius = counter-clockwise
    assert loiter.params[0] == 1.0 and loiter.params[3] == 1.0  # heading required, tangent exit
    with pytest.raises(ValueError, match="loiter_to_alt is for a fixed wing"):
        _mission(vehicle="multirotor", loiter_to_alt=True)


@pytest.mark.parametrize("vehicle", X.VEHICLES)
def test_spacing_rule_and_the_first_waypoint_off_home(vehicle):
    c = _curve()
    m = _mission(vehicle=vehicle)
    v, lay = m.vehicle.speed, m.layout
    wps = [it for it in m.items if it.command == 16]
    xy = np.array([_enu(it) for it in wps])
    # the curve starts at home: the start is dropped, the first waypoint is >= 1 s of flight away
    assert np.linalg.norm(xy[0]) >= v * 1.0 and len(wps) == lay.n_legs
    gx, gy = np.asarray(ph.control_points(c))[-1]
    assert wps[-1].params[4:6] == tuple(X.enu_to_geodetic(gx, gy, 0.0, HOME)[:2])  # the goal, exactly
    # equal arc length legs, each >= 1 s of flight, chord error <= 1 m measured on the curve
    L = float(ph.arc_length(c))
    assert lay.spacing == pytest.approx(L / lay.n_legs) and lay.spacing >= v * 1.0
    dense = np.asarray(ph.evaluate(c, ph.param_at_length(c, jnp.asarray(np.linspace(0.0, L, 20 * lay.n_legs + 1)))))
    worst = 0.0
    for k in range(lay.n_legs):
        a, b = dense[20 * k], dense[20 * (k + 1)]
        seg = dense[20 * k : 20 * (k + 1) + 1]
        u, w = b - a, seg - a
        d = np.abs(u[0] * w[:, 1] - u[1] * w[:, 0]) / np.linalg.norm(u)  # distance to the chord
        worst = max(worst, float(d.max()))
    assert worst <= lay.chord_error + 1e-9 <= 1.0 + 1e-9
    kmax = m.flyability.max_curvature
    assert lay.n_legs == math.ceil(L / (2 / kmax * math.acos(1 - kmax)))  # the fewest legs within 1 m


def test_spacing_rule_when_the_tolerance_asks_for_legs_under_a_second():
    m = _mission(chord_tolerance=0.05)  # 15 m/s: a 0.05 m chord error needs legs of ~4 m
    assert m.layout.spacing >= 15.0 and m.layout.chord_error > 0.05  # the 1 s rule wins, reported
    with pytest.raises(ValueError, match=r"spacing 10 m is under 1 s of flight at 15 m/s"):
        _mission(spacing=10.0)
    m = _mission(spacing=40.0)
    assert m.layout.spacing <= 40.0 and m.layout.n_legs == math.ceil(m.length / 40.0)


def test_acceptance_radius_rule():
    for vehicle in X.VEHICLES:
        m = _mission(vehicle=vehicle)
        lay, v, kmax = m.layout, m.vehicle, m.flyability.max_curvature
        corner = v.min_turn_radius * (1 / math.cos(lay.spacing * kmax / 2) - 1)
        assert lay.acceptance_radius == pytest.approx(min(lay.spacing / 2, max(0.5 * v.speed, corner)))
        assert 0 < lay.acceptance_radius <= lay.spacing / 2
        assert {it.params[1] for it in m.items if it.command == 16} == {lay.acceptance_radius}
    # a straight path: one leg
    straight = ph.take_branch(ph.from_poses(jnp.array([0.0, 0, 0]), jnp.array([300.0, 0, 0]), 60.0, 60.0), 0)
    lay = X.waypoint_layout(300.0, 0.0, X.Vehicle("multirotor"))
    assert lay.n_legs == 1 and lay.acceptance_radius == 2.5 and lay.chord_error == 0.0
    assert float(ph.max_curvature(straight)) < 1e-9
    assert _mission(acceptance_radius=3.0).layout.acceptance_radius == 3.0
    for bad, match in ((0.0, "acceptance_radius must be > 0"), (15.0, "exceeds half the waypoint spacing")):
        with pytest.raises(ValueError, match=match):
            _mission(acceptance_radius=bad)
    with pytest.raises(ValueError, match="acceptance_radius must be > 0"):
        X.qgc_plan(X.path_waypoints(_curve(), 50.0), HOME, acceptance_radius=0.0)


def test_plain_waypoint_files_agree_and_carry_the_speed():
    pts = X.path_waypoints(_curve(), spacing=50.0)
    plan = X.qgc_plan(pts, HOME, altitude=60.0, speed=12.0)
    wpl = X.qgc_wpl(pts, HOME, altitude=60.0, speed=12.0)
    _assert_same_items(json.loads(json.dumps(plan, allow_nan=False)), wpl)
    radius = plan["mission"]["items"][1]["params"][1]
    assert radius == pytest.approx(np.linalg.norm(np.diff(pts[:, :2], axis=0), axis=1).min() / 2)
