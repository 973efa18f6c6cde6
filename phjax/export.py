r"""Export planned paths to flight tools: QGroundControl ``.plan`` missions and MAVLink
``QGC WPL 110`` waypoint files, sampled at equal arc length along the PH path.

phjax plans in a local planar frame in metres.  Here **x is east and y is north** (headings are
measured from east, counter-clockwise, as everywhere in phjax), anchored at a ``home`` position
``(latitude deg, longitude deg, altitude m)``.  Local east/north/up offsets are converted to
geodetic coordinates exactly on the WGS-84 ellipsoid (ENU -> ECEF -> geodetic; the latitude is
solved by fixed-point iteration to machine precision), not by a flat-earth approximation, so a
path of several kilometres keeps its shape to millimetres.

Waypoints are the exact points of the curve at equal arc-length spacing (no more than
``spacing`` metres apart; :func:`phjax.ph.param_at_length`), both end points included, so a
waypoint-following autopilot flies the planned geometry; the curvature bound applies to the
path between them, not to the polyline.  Altitudes are relative to home (MAVLink frame
``MAV_FRAME_GLOBAL_RELATIVE_ALT``).

The formats follow QGroundControl's plan file (``fileType "Plan"``, mission ``version 2``,
``SimpleItem`` waypoints ``MAV_CMD_NAV_WAYPOINT`` = 16, an optional ``MAV_CMD_DO_CHANGE_SPEED`` =
178 first) and the text waypoint format ``QGC WPL 110`` (home as item 0, then the waypoints; 12
tab-separated fields per line) that QGroundControl, Mission Planner and MAVProxy read.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "WGS84_A",
    "WGS84_F",
    "enu_to_geodetic",
    "geodetic_to_enu",
    "path_waypoints",
    "qgc_plan",
    "qgc_wpl",
    "write_mission",
]

#: WGS-84 semi-major axis (m) and flattening.
WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
_E2 = WGS84_F * (2.0 - WGS84_F)

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_FRAME_GLOBAL = 0
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3


def _check_home(home) -> tuple[float, float, float]:
    try:
        lat, lon, alt = (float(v) for v in home)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"home must be (latitude deg, longitude deg, altitude m), got {home!r}") from exc
    if not (math.isfinite(lat) and -90.0 <= lat <= 90.0):
        raise ValueError(f"home latitude must be in [-90, 90] degrees, got {lat!r}")
    if not (math.isfinite(lon) and -180.0 <= lon <= 180.0):
        raise ValueError(f"home longitude must be in [-180, 180] degrees, got {lon!r}")
    if not math.isfinite(alt):
        raise ValueError(f"home altitude must be finite, got {alt!r}")
    return lat, lon, alt


def _ecef(lat, lon, h):
    lat, lon = np.radians(lat), np.radians(lon)
    n = WGS84_A / np.sqrt(1.0 - _E2 * np.sin(lat) ** 2)
    return np.stack([(n + h) * np.cos(lat) * np.cos(lon), (n + h) * np.cos(lat) * np.sin(lon),
                     (n * (1.0 - _E2) + h) * np.sin(lat)], axis=-1)  # fmt: skip


def _rotation(lat0, lon0):
    """Rows: the east, north and up unit vectors at (lat0, lon0) in ECEF."""
    la, lo = math.radians(lat0), math.radians(lon0)
    return np.array([
        [-math.sin(lo), math.cos(lo), 0.0],
        [-math.sin(la) * math.cos(lo), -math.sin(la) * math.sin(lo), math.cos(la)],
        [math.cos(la) * math.cos(lo), math.cos(la) * math.sin(lo), math.sin(la)],
    ])  # fmt: skip


def geodetic_to_enu(lat, lon, h, home) -> np.ndarray:
    """East/north/up offsets (m) of geodetic points from ``home`` on WGS-84, ``(..., 3)``."""
    lat0, lon0, h0 = _check_home(home)
    d = _ecef(np.asarray(lat, float), np.asarray(lon, float), np.asarray(h, float)) - _ecef(lat0, lon0, h0)
    return d @ _rotation(lat0, lon0).T


def enu_to_geodetic(east, north, up, home) -> np.ndarray:
    """Geodetic ``(lat deg, lon deg, h m)`` of east/north/up offsets from ``home``, ``(..., 3)``.

    ENU -> ECEF by the home frame's rotation, then ECEF -> geodetic with the latitude from the
    fixed-point iteration ``tan(lat) = (z + e^2 N sin lat) / p`` (converges to machine precision in
    a few steps away from the poles).
    """
    lat0, lon0, h0 = _check_home(home)
    enu = np.stack(np.broadcast_arrays(*(np.asarray(v, float) for v in (east, north, up))), axis=-1)
    if not np.all(np.isfinite(enu)):
        raise ValueError("east, north and up offsets must be finite")
    x, y, z = np.moveaxis(_ecef(lat0, lon0, h0) + enu @ _rotation(lat0, lon0), -1, 0)
    p = np.hypot(x, y)
    lon = np.arctan2(y, x)
    lat = np.arctan2(z, p * (1.0 - _E2))
    for _ in range(10):
        n = WGS84_A / np.sqrt(1.0 - _E2 * np.sin(lat) ** 2)
        lat = np.arctan2(z + _E2 * n * np.sin(lat), p)
    n = WGS84_A / np.sqrt(1.0 - _E2 * np.sin(lat) ** 2)
    coslat = np.cos(lat)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.where(np.abs(coslat) > 1e-12, p / coslat - n, np.abs(z) - n * (1.0 - _E2))
    return np.stack([np.degrees(lat), np.degrees(lon), h], axis=-1)


def path_waypoints(curve, spacing: float = 10.0) -> np.ndarray:
    """Points of one PH path at equal arc-length steps of at most ``spacing`` metres.

    Args:
      curve: one :class:`phjax.PHQuintic` (no batch axes), e.g. ``PlanResult.curve``.
      spacing: largest arc length between consecutive waypoints (m, > 0).

    Returns:
      ``(n, 3)`` array of ``(x east m, y north m, heading rad)``, first the start, last the goal.
    """
    import jax.numpy as jnp

    from phjax import ph

    if not isinstance(curve, ph.PHQuintic) or curve.batch_shape != ():
        raise ValueError("curve must be one PHQuintic without batch axes (e.g. PlanResult.curve)")
    if not bool(curve.valid):
        raise ValueError("curve is not a valid curve (valid=False)")
    spacing = float(spacing)
    if not (math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing must be > 0 and finite, got {spacing!r}")
    length = float(ph.arc_length(curve))
    n = max(1, math.ceil(length / spacing - 1e-9))
    s = jnp.asarray(np.linspace(0.0, length, n + 1), curve.dtype)
    t = ph.param_at_length(curve, s)
    t = t.at[0].set(0.0).at[-1].set(1.0)  # the exact end points
    xy = np.asarray(ph.evaluate(curve, t), float)
    head = np.asarray(ph.tangent_angle(curve, t), float)
    return np.concatenate([xy, head[:, None]], axis=1)


def _mission_points(points, home, altitude):
    pts = np.asarray(points, float)
    if pts.ndim != 2 or pts.shape[1] < 2 or len(pts) < 1:
        raise ValueError(f"points must have shape (n, 2) or (n, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts[:, :2])):
        raise ValueError("points must be finite")
    altitude = float(altitude)
    if not math.isfinite(altitude):
        raise ValueError(f"altitude must be finite, got {altitude!r}")
    # the geodetic position of each point at the home altitude; the mission altitude is relative
    geo = enu_to_geodetic(pts[:, 0], pts[:, 1], np.zeros(len(pts)), home)
    return geo[:, 0], geo[:, 1], altitude


def qgc_plan(points, home: Sequence[float], altitude: float = 50.0, speed: float | None = None,
             acceptance_radius: float = 0.0, vehicle_type: int = 1, firmware_type: int = 12) -> dict:
    """A QGroundControl ``.plan`` mission (a dict; ``json.dumps`` it) through ``points``.

    Args:
      points: ``(n, 2|3)`` local ``(x east, y north[, heading])`` metres, e.g. :func:`path_waypoints`.
      home: ``(latitude deg, longitude deg, altitude m AMSL)`` of the local origin.
      altitude: flight altitude relative to home (m).
      speed: if given, a ``DO_CHANGE_SPEED`` (ground speed, m/s > 0) item comes first.
      acceptance_radius: MAV_CMD_NAV_WAYPOINT param 2 (m, >= 0; 0 = the autopilot's default).
      vehicle_type: MAV_TYPE (1 fixed wing, 2 quadrotor).  firmware_type: MAV_AUTOPILOT (12 PX4,
        3 ArduPilot).
    """
    lat0, lon0, alt0 = _check_home(home)
    lat, lon, alt = _mission_points(points, home, altitude)
    if speed is not None and not (math.isfinite(float(speed)) and float(speed) > 0):
        raise ValueError(f"speed must be > 0 and finite, got {speed!r}")
    if not (math.isfinite(float(acceptance_radius)) and float(acceptance_radius) >= 0):
        raise ValueError(f"acceptance_radius must be >= 0, got {acceptance_radius!r}")
    items = []
    if speed is not None:
        items.append({"type": "SimpleItem", "autoContinue": True, "command": MAV_CMD_DO_CHANGE_SPEED,
                      "doJumpId": 1, "frame": MAV_FRAME_MISSION,
                      "params": [1, float(speed), -1, 0, 0, 0, 0]})  # fmt: skip
    for la, lo in zip(lat, lon):
        items.append({"type": "SimpleItem", "autoContinue": True, "command": MAV_CMD_NAV_WAYPOINT,
                      "doJumpId": len(items) + 1, "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
                      "AMSLAltAboveTerrain": None, "Altitude": alt, "AltitudeMode": 1,
                      "params": [0, float(acceptance_radius), 0, None, float(la), float(lo), alt]})  # fmt: skip
    return {
        "fileType": "Plan",
        "groundStation": "phjax",
        "version": 1,
        "mission": {
            "version": 2,
            "firmwareType": int(firmware_type),
            "vehicleType": int(vehicle_type),
            "cruiseSpeed": float(speed) if speed is not None else 15.0,
            "hoverSpeed": 5.0,
            "globalPlanAltitudeMode": 1,
            "plannedHomePosition": [lat0, lon0, alt0],
            "items": items,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }


def qgc_wpl(points, home: Sequence[float], altitude: float = 50.0, acceptance_radius: float = 0.0) -> str:
    """The same waypoints as a ``QGC WPL 110`` text file (home is item 0, absolute altitude)."""
    lat0, lon0, alt0 = _check_home(home)
    lat, lon, alt = _mission_points(points, home, altitude)
    if not (math.isfinite(float(acceptance_radius)) and float(acceptance_radius) >= 0):
        raise ValueError(f"acceptance_radius must be >= 0, got {acceptance_radius!r}")
    row = lambda *f: "\t".join(str(v) for v in f)  # noqa: E731
    lines = ["QGC WPL 110",
             row(0, 1, MAV_FRAME_GLOBAL, MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, f"{lat0:.10f}", f"{lon0:.10f}",
                 f"{alt0:.3f}", 1)]  # fmt: skip
    for i, (la, lo) in enumerate(zip(lat, lon), start=1):
        lines.append(row(i, 0, MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_CMD_NAV_WAYPOINT, 0, float(acceptance_radius),
                         0, 0, f"{la:.10f}", f"{lo:.10f}", f"{alt:.3f}", 1))  # fmt: skip
    return "\n".join(lines) + "\n"


def write_mission(curve, out_dir, home: Sequence[float], altitude: float = 50.0, spacing: float = 10.0,
                  speed: float | None = None, stem: str = "mission") -> list:
    """Write ``<stem>.plan`` (QGroundControl) and ``<stem>.waypoints`` (QGC WPL 110) for one
    curve into ``out_dir``; returns the two paths."""
    from pathlib import Path

    pts = path_waypoints(curve, spacing)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plan_path, wpl_path = out / f"{stem}.plan", out / f"{stem}.waypoints"
    plan_path.write_text(json.dumps(qgc_plan(pts, home, altitude, speed), indent=2, allow_nan=False))
    wpl_path.write_text(qgc_wpl(pts, home, altitude))
    return [plan_path, wpl_path]
