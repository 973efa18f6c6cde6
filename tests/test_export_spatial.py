"""The mission export of a 3D path: every waypoint at its own altitude (home altitude + z) in
both files, the flyability rule on the 3D curvature, the climb limit, a path below home refused."""

import json
import math

import numpy as np
import pytest

from phjax import export as X
from phjax import spatial as S

HOME = (47.3977, 8.5456, 488.0)
START = [0.0, 0.0, 100.0, 0.0, 0.0]
GOAL = [450.0, 350.0, 220.0, math.radians(135.0), math.radians(5.0)]


def _curve(start=START, goal=GOAL):
    d = float(np.linalg.norm(np.subtract(goal[:3], start[:3])))
    return S.from_poses(start, goal, d / 3, d / 3, 0.0, 0.0)


def _parse_wpl(text):
    return [line.split("\t") for line in text.splitlines()[1:]]


def test_each_waypoint_flies_at_its_own_altitude(tmp_path):
    c = _curve()
    m = X.write_mission(c, tmp_path, HOME, vehicle="fixed-wing", speed=12.0, mission_end="loiter")
    wps = [it for it in m.items if it.command == X.MAV_CMD_NAV_WAYPOINT]
    assert len(wps) >= 10
    # the waypoints are points of the curve: (x, y) carried to the ellipsoid as for a planar path
    # (read back at height 0, to 1e-4 relative) and z as the altitude above home
    xy = np.array([X.geodetic_to_enu(it.params[4], it.params[5], 0.0, HOME)[:2] for it in wps])
    enu = np.c_[xy, [it.params[6] for it in wps]]
    t = np.linspace(0.0, 1.0, 20001)
    dense = np.asarray(S.evaluate(c, t))
    gap = np.min(np.linalg.norm(enu[:, None, :] - dense[None], axis=-1), axis=1)
    assert gap.max() < 0.1  # m: the dense samples are ~0.04 m apart, the ellipsoid adds <= 1e-4 relative
    np.testing.assert_allclose(enu[-1], dense[-1], rtol=1e-4)  # the goal, at z = 220 m
    z = np.array([it.params[6] for it in wps])
    assert z.min() >= 100.0 - 1e-9 and z[-1] == pytest.approx(220.0) and np.ptp(z) > 100.0
    takeoff, loiter = m.items[0], m.items[-1]
    assert takeoff.params[6] == pytest.approx(100.0) and loiter.params[6] == pytest.approx(220.0)
    # both files carry the altitudes
    plan = json.loads(m.paths[0].read_text())
    alts = [it["params"][6] for it in plan["mission"]["items"] if it["command"] == X.MAV_CMD_NAV_WAYPOINT]
    np.testing.assert_array_equal(alts, z)
    rows = [r for r in _parse_wpl(m.paths[1].read_text())[1:] if int(r[3]) == X.MAV_CMD_NAV_WAYPOINT]
    np.testing.assert_array_equal([float(r[10]) for r in rows], z)
    assert {int(r[2]) for r in rows} == {X.MAV_FRAME_GLOBAL_RELATIVE_ALT}


def test_flyability_uses_the_3d_curvature():
    c = _curve()
    kmax = float(S.max_curvature(c))
    v_max = math.sqrt(X.G * math.tan(math.radians(30.0)) / kmax)
    X.build_mission(c, HOME, speed=0.999 * v_max)  # just flyable
    with pytest.raises(ValueError, match=r"not flyable by a fixed-wing at .* exceeds g tan\(30 deg\)"):
        X.build_mission(c, HOME, speed=1.001 * v_max)
    m = X.build_mission(c, HOME, speed=2 * v_max, fit_speed=True)
    assert m.vehicle.speed == math.floor(v_max * 100) / 100 and m.requested_speed == 2 * v_max


def test_climb_limit_refuses_a_steeper_path():
    c = _curve()
    steepest = math.degrees(max(abs(float(g)) for g in S.climb_angle_range(c)))
    assert steepest > 10.0
    X.build_mission(c, HOME, speed=12.0, max_climb_deg=steepest + 0.1)
    with pytest.raises(ValueError, match=r"flight-path angle spans .* steeper than max_climb_deg = 10 deg"):
        X.build_mission(c, HOME, speed=12.0, max_climb_deg=10.0)
    with pytest.raises(ValueError, match="max_climb_deg must be in"):
        X.Vehicle(max_climb_deg=90.0)


def test_path_below_home_and_takeoff_above_the_start_are_refused():
    low = _curve([0.0, 0.0, 5.0, 0.0, -0.3], [400.0, 0.0, 20.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"goes down to z = .* above home and must stay > 0"):
        X.build_mission(low, HOME, speed=12.0)
    with pytest.raises(ValueError, match=r"takeoff_altitude must be <= the start's altitude \(100 m\)"):
        X.build_mission(_curve(), HOME, speed=12.0, takeoff_altitude=150.0)
    with pytest.raises(ValueError, match="SpatialPHQuintic without batch axes"):
        X.build_mission(S.from_poses([START, START], [GOAL, GOAL], 100.0, 100.0, 0.0, 0.0), HOME)
