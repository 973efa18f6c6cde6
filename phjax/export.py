r"""Export a planned path as a mission that a given vehicle can fly: QGroundControl ``.plan`` files
and MAVLink ``QGC WPL 110`` waypoint files, carrying the same items.

**Frame.**  phjax plans in a local planar frame in metres, **x east and y north** (headings from
east, counter-clockwise, as everywhere in phjax), with its origin at ``home = (latitude deg,
longitude deg, altitude m AMSL)``.  Local offsets are converted to geodetic coordinates exactly on
the WGS-84 ellipsoid (ENU -> ECEF -> geodetic, the latitude by fixed-point iteration to machine
precision), so a path of kilometres keeps its shape to millimetres.  Mission altitudes are
relative to home (``MAV_FRAME_GLOBAL_RELATIVE_ALT`` = 3).

**Flyability.**  At constant speed ``V`` a path of curvature ``kappa`` needs the lateral
acceleration ``V^2 |kappa|``.  A :class:`Vehicle` supplies at most ``a_max = g tan(phi_max)`` (a
coordinated turn at the largest bank angle ``phi_max``, default 30 deg; a multirotor's tilt plays
the same role) or a given ``max_lateral_accel``.  :func:`build_mission` refuses (``ValueError``,
one line with the numbers) a path with ``V^2 max|kappa| > a_max``, or with ``fit_speed=True``
lowers the speed to ``V = sqrt(a_max / max|kappa|)`` (rounded down to 0.01 m/s) and reports it.
The vehicle's tightest turn radius is ``R_v = V^2 / a_max``.

**Items**, in order (MAVLink ``MAV_CMD`` ids and parameters as in MAVLink's ``common.xml``):

1. ``NAV_TAKEOFF`` (22) at home to the takeoff altitude: param 1 the minimum pitch (15 deg for a
   fixed wing, QGroundControl's default; 0 for a multirotor), param 4 yaw NaN (unchanged).
2. ``DO_CHANGE_SPEED`` (178): param 1 speed type (0 airspeed for a fixed wing, 1 ground speed for
   a multirotor; phjax has no wind, so the two agree), param 2 ``V``, param 3 throttle -1 (no
   change).
3. Fixed wing with ``loiter_to_alt``: ``NAV_LOITER_TO_ALT`` (31) on the circle of radius
   ``1.2 R_v`` tangent to the start pose, turning the way the path starts to turn (param 2 the
   radius, positive clockwise), param 1 = 1 (leave only when heading to the next waypoint),
   param 4 = 1 (leave on the tangent towards it), at the mission altitude.
4. ``NAV_WAYPOINT`` (16) at points of the curve at equal arc length: param 2 the acceptance
   radius, params 1 and 3 zero (no hold, pass through), param 4 yaw NaN.
5. The end (``mission_end``): ``"land"`` ``NAV_LAND`` (21) at the goal (altitude 0, yaw NaN),
   ``"loiter"`` ``NAV_LOITER_UNLIM`` (17) at the goal (param 3 the radius ``1.2 R_v`` for a fixed
   wing, 0 for a multirotor; yaw NaN) or ``"return"`` ``NAV_RETURN_TO_LAUNCH`` (20, no
   parameters; the default).  A fixed-wing ``"land"`` writes the ``NAV_LAND`` item only: the
   approach (e.g. ``DO_LAND_START``, the autopilot's landing settings) is the operator's.

**Waypoint rules** (:func:`waypoint_layout`).  With path length ``L`` and curvature bound
``kappa = max|kappa|``:

* spacing: consecutive waypoints are ``Delta = L / n`` apart with ``n`` the fewest legs whose
  chord error -- the sagitta ``(1 - cos(Delta kappa / 2)) / kappa`` of an arc of the path's
  tightest curvature -- is at most ``chord_tolerance`` (default 1 m), or at most ``spacing`` when
  that is given; but never closer than ``min_leg_time`` (1 s) of flight, ``Delta >= V * 1 s``
  (an autopilot needs time to switch waypoints).  When the two conflict the 1 s rule wins and the
  larger chord error is reported; an explicit ``spacing`` under 1 s of flight is a ``ValueError``
  (a path shorter than 1 s of flight is one leg).
* acceptance radius: ``min(Delta / 2, max(V * 0.5 s, R_v (1 / cos(Delta kappa / 2) - 1)))``: half
  a second of flight, or more when the vehicle's tightest turn cuts a waypoint's corner by more,
  but at most half the spacing, so that reaching one waypoint never also reaches the next.  It is
  never 0 (0 would let the autopilot use its own default, which can exceed the spacing).
* the first waypoint is the first point of the curve at least ``V * min_leg_time`` from home, so
  that it does not sit on home (where the takeoff is); the goal is always the last waypoint.

**Formats.**  The ``.plan`` file follows QGroundControl's plan file format (``fileType "Plan"``,
``version 1``, ``mission.version 2``, ``SimpleItem`` items mapping one-to-one to MAVLink mission
items; https://docs.qgroundcontrol.com/v4.4.3/en/qgc-dev-guide/file_formats/plan.html).  The
waypoint file is MAVLink's plain-text mission format (``QGC WPL 110``, home as item 0, then 12
tab-separated fields per item: index, current, frame, command, params 1-7, autocontinue;
https://mavlink.io/en/file_formats/), read by QGroundControl, Mission Planner and MAVProxy.
Command ids and parameter meanings are those of the ``MAV_CMD`` enum
(https://mavlink.io/en/messages/common.html, ``message_definitions/v1.0/common.xml``).  Both files
carry the same items.  A parameter meaning "unchanged / the vehicle's default" is NaN in MAVLink;
it is written ``null`` in the ``.plan`` JSON and ``nan`` in the waypoint file, as in
QGroundControl's own files.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

__all__ = [
    "G",
    "VEHICLES",
    "MISSION_ENDS",
    "WGS84_A",
    "WGS84_F",
    "Vehicle",
    "Flyability",
    "WaypointLayout",
    "MissionItem",
    "Mission",
    "flyability",
    "check_flyable",
    "check_climb",
    "waypoint_layout",
    "build_mission",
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
#: Standard gravity (m/s^2).
G = 9.80665

#: Vehicle kinds, and their speeds when none is given (QGroundControl's default cruise and hover
#: speeds, m/s).
VEHICLES = ("fixed-wing", "multirotor")
DEFAULT_SPEED = {"fixed-wing": 15.0, "multirotor": 5.0}
#: Largest bank (or tilt) angle when neither it nor a lateral acceleration is given (deg).
DEFAULT_BANK_DEG = 30.0
#: How a mission ends.
MISSION_ENDS = ("land", "loiter", "return")
#: Fixed-wing takeoff pitch (deg, QGroundControl's default).
TAKEOFF_PITCH_DEG = 15.0
#: Loiter circles are this many times the vehicle's tightest turn radius.
LOITER_MARGIN = 1.2
#: Waypoint rules: the shortest leg in seconds of flight, the acceptance radius in seconds of
#: flight, the chord tolerance in metres (module docstring).
MIN_LEG_TIME = 1.0
ACCEPTANCE_TIME = 0.5
CHORD_TOLERANCE = 1.0

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_UNLIM = 17
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_NAV_LOITER_TO_ALT = 31
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_FRAME_GLOBAL = 0
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_TYPE_FIXED_WING = 1
MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_PX4 = 12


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


def _number(name: str, x, positive: bool = True) -> float:
    if isinstance(x, (str, bytes, bool, np.bool_)):  # float("50") and float(True) would pass
        raise ValueError(f"{name} must be a number, got {x!r}")
    try:
        v = float(x)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number, got {x!r}") from exc
    if not math.isfinite(v) or (positive and v <= 0):
        raise ValueError(f"{name} must be {'> 0 and ' if positive else ''}finite, got {x!r}")
    return v


# ---------------------------------------------------------------------------------------------
# the vehicle and the flyability check


@dataclasses.dataclass(frozen=True)
class Vehicle:
    """What the export needs to know of the vehicle.

    Attributes:
      kind: ``"fixed-wing"`` or ``"multirotor"``.
      speed: flight speed along the path (m/s > 0); default 15 for a fixed wing, 5 for a
        multirotor.
      max_bank_deg: largest bank (fixed wing) or tilt (multirotor) angle in degrees, in (0, 90);
        default 30 unless ``max_lateral_accel`` is given.
      max_lateral_accel: largest lateral acceleration (m/s^2 > 0), instead of ``max_bank_deg``.
      max_climb_deg: steepest climb or descent (flight-path angle, degrees in (0, 90)); None: not
        checked.  Only a 3D path climbs.
    """

    kind: str = "fixed-wing"
    speed: float | None = None
    max_bank_deg: float | None = None
    max_lateral_accel: float | None = None
    max_climb_deg: float | None = None

    def __post_init__(self):
        if self.kind not in VEHICLES:
            raise ValueError(f"vehicle must be one of {VEHICLES}, got {self.kind!r}")
        fill = object.__setattr__
        fill(self, "speed", _number("speed", DEFAULT_SPEED[self.kind] if self.speed is None else self.speed))
        if self.max_lateral_accel is not None:
            if self.max_bank_deg is not None:
                raise ValueError("give max_bank_deg or max_lateral_accel, not both")
            fill(self, "max_lateral_accel", _number("max_lateral_accel", self.max_lateral_accel))
        else:
            bank = _number("max_bank_deg", DEFAULT_BANK_DEG if self.max_bank_deg is None else self.max_bank_deg)
            if not bank < 90.0:
                raise ValueError(f"max_bank_deg must be in (0, 90) degrees, got {bank!r}")
            fill(self, "max_bank_deg", bank)
        if self.max_climb_deg is not None:
            climb = _number("max_climb_deg", self.max_climb_deg)
            if not climb < 90.0:
                raise ValueError(f"max_climb_deg must be in (0, 90) degrees, got {climb!r}")
            fill(self, "max_climb_deg", climb)

    @property
    def lateral_accel_limit(self) -> float:
        """``a_max`` (m/s^2): ``max_lateral_accel``, or ``g tan(max_bank_deg)``."""
        if self.max_lateral_accel is not None:
            return self.max_lateral_accel
        return G * math.tan(math.radians(self.max_bank_deg))

    @property
    def limit_text(self) -> str:
        if self.max_lateral_accel is not None:
            return f"the max lateral acceleration {self.max_lateral_accel:.3g} m/s^2"
        return f"g tan({self.max_bank_deg:g} deg) = {self.lateral_accel_limit:.3g} m/s^2"

    @property
    def min_turn_radius(self) -> float:
        """``R_v = V^2 / a_max`` (m): the tightest turn at this speed."""
        return self.speed**2 / self.lateral_accel_limit

    @property
    def mav_type(self) -> int:
        return MAV_TYPE_FIXED_WING if self.kind == "fixed-wing" else MAV_TYPE_QUADROTOR


def _vehicle(vehicle, speed, max_bank_deg, max_lateral_accel, max_climb_deg=None) -> Vehicle:
    if isinstance(vehicle, Vehicle):
        if any(v is not None for v in (speed, max_bank_deg, max_lateral_accel, max_climb_deg)):
            raise ValueError("give speed, max_bank_deg, max_lateral_accel and max_climb_deg in the Vehicle, "
                             "not beside it")  # fmt: skip
        return vehicle
    return Vehicle(vehicle, speed, max_bank_deg, max_lateral_accel, max_climb_deg)


class Flyability(NamedTuple):
    """Whether a vehicle flies a path of curvature bound ``max_curvature`` at its speed.

    Attributes:
      speed: ``V`` (m/s).  max_curvature: ``max|kappa|`` of the path (1/m).
      lateral_accel: ``V^2 max|kappa|`` (m/s^2).  lateral_accel_limit: ``a_max`` (m/s^2).
      max_speed: ``sqrt(a_max / max|kappa|)``, the fastest flyable speed (``inf`` when straight).
      flyable: ``lateral_accel <= lateral_accel_limit``.
    """

    speed: float
    max_curvature: float
    lateral_accel: float
    lateral_accel_limit: float
    max_speed: float
    flyable: bool


def flyability(max_curvature: float, vehicle: Vehicle) -> Flyability:
    """The lateral acceleration ``V^2 max|kappa|`` a path asks of ``vehicle``, against its limit."""
    kappa = abs(float(max_curvature))
    a_lim = vehicle.lateral_accel_limit
    a = vehicle.speed**2 * kappa if math.isfinite(kappa) else math.inf
    v_max = math.sqrt(a_lim / kappa) if kappa > 0 else math.inf
    return Flyability(vehicle.speed, kappa, a, a_lim, v_max, a <= a_lim)


def check_flyable(max_curvature: float, vehicle: Vehicle, fit_speed: bool = False) -> Vehicle:
    """``vehicle`` when it can fly a path of curvature bound ``max_curvature``; else, with
    ``fit_speed``, the vehicle at the speed ``sqrt(a_max / max|kappa|)`` (rounded down to
    0.01 m/s); else a ``ValueError`` whose one line names the numbers."""
    f = flyability(max_curvature, vehicle)
    if f.flyable:
        return vehicle
    if fit_speed and f.max_speed >= 0.01:
        return dataclasses.replace(vehicle, speed=math.floor(f.max_speed * 100.0) / 100.0)
    if not math.isfinite(f.max_curvature) or f.max_speed < 0.01:
        raise ValueError(f"path not flyable: max|kappa| = {f.max_curvature:.4g} 1/m (a cusp)")
    raise ValueError(
        f"path not flyable by a {vehicle.kind} at {f.speed:g} m/s: V^2 max|kappa| = {f.speed:g}^2 * "
        f"{f.max_curvature:.4g} 1/m = {f.lateral_accel:.3g} m/s^2 exceeds {vehicle.limit_text}; fly at "
        f"<= {math.floor(f.max_speed * 100) / 100:g} m/s (fit_speed, --fit-speed) or plan with kappa_max <= "
        f"{f.lateral_accel_limit / f.speed**2:.4g} 1/m"
    )


def check_climb(climb_range, vehicle: Vehicle) -> None:
    """A ``ValueError`` whose one line names the numbers when the path's steepest climb or
    descent, ``max |gamma|`` over ``climb_range = (gamma_min, gamma_max)`` (radians), exceeds
    ``vehicle.max_climb_deg``; nothing when the vehicle has no such limit."""
    if vehicle.max_climb_deg is None:
        return
    lo, hi = (math.degrees(float(g)) for g in climb_range)
    steepest = max(abs(lo), abs(hi))
    if not steepest <= vehicle.max_climb_deg:
        raise ValueError(
            f"path not flyable by a {vehicle.kind}: its flight-path angle spans [{lo:.3g}, {hi:.3g}] deg, "
            f"steeper than max_climb_deg = {vehicle.max_climb_deg:g} deg; plan with climb inside "
            f"[-{vehicle.max_climb_deg:g}, {vehicle.max_climb_deg:g}] deg"
        )


# ---------------------------------------------------------------------------------------------
# waypoint spacing and acceptance radius


class WaypointLayout(NamedTuple):
    """Where the waypoints go (module docstring, "Waypoint rules").

    Attributes:
      n_legs: number of equal arc-length legs (``n_legs + 1`` points of the curve).
      spacing: arc length of a leg, ``L / n_legs`` (m).
      chord_error: sagitta of a leg on an arc of the path's tightest curvature (m).
      acceptance_radius: NAV_WAYPOINT param 2 (m, > 0).
    """

    n_legs: int
    spacing: float
    chord_error: float
    acceptance_radius: float


def _sagitta(step: float, kappa: float) -> float:
    if kappa <= 0:
        return 0.0
    return (1.0 - math.cos(min(step * kappa / 2.0, math.pi / 2))) / kappa


def waypoint_layout(length: float, max_curvature: float, vehicle: Vehicle, *, spacing: float | None = None,
                    chord_tolerance: float = CHORD_TOLERANCE, min_leg_time: float = MIN_LEG_TIME,
                    acceptance_radius: float | None = None) -> WaypointLayout:  # fmt: skip
    """The waypoint spacing and acceptance radius for a path of ``length`` and ``max_curvature``
    flown by ``vehicle`` (rules in the module docstring)."""
    length = _number("length", length)
    kappa = abs(float(max_curvature))
    tol = _number("chord_tolerance", chord_tolerance)
    t_leg = _number("min_leg_time", min_leg_time)
    v = vehicle.speed
    shortest = v * t_leg
    if spacing is not None:
        longest = _number("spacing", spacing)
        if longest < shortest:
            raise ValueError(f"spacing {longest:g} m is under {t_leg:g} s of flight at {v:g} m/s "
                             f"(consecutive waypoints must be >= {shortest:g} m apart)")  # fmt: skip
    elif kappa > 0 and tol * kappa < 1.0:
        longest = 2.0 / kappa * math.acos(1.0 - tol * kappa)  # the arc whose sagitta is tol
    else:
        longest = math.pi / kappa if kappa > 0 else math.inf
    n = max(1, math.ceil(length / longest - 1e-9)) if math.isfinite(longest) else 1
    n = min(n, max(1, math.floor(length / shortest + 1e-9)))  # >= min_leg_time of flight a leg
    step = length / n
    turn = min(step * kappa / 2.0, math.pi / 3)
    corner = vehicle.min_turn_radius * (1.0 / math.cos(turn) - 1.0)
    rule = min(step / 2.0, max(v * ACCEPTANCE_TIME, corner))
    if acceptance_radius is not None:
        rule = _number("acceptance_radius", acceptance_radius)
        if rule > step / 2.0:
            raise ValueError(f"acceptance_radius {rule:g} m exceeds half the waypoint spacing ({step / 2:.3g} m): "
                             "reaching one waypoint would also reach the next")  # fmt: skip
    return WaypointLayout(n, step, _sagitta(step, kappa), rule)


# ---------------------------------------------------------------------------------------------
# mission items and the two file formats


class MissionItem(NamedTuple):
    """One MAVLink mission item: ``command`` (MAV_CMD), ``frame`` (MAV_FRAME) and the seven
    parameters (``None`` for NaN: unchanged / the vehicle's default; 5-7 are lat, lon, alt for
    items with a position)."""

    command: int
    frame: int
    params: tuple


def _positioned(command, lat, lon, alt, p1=0.0, p2=0.0, p3=0.0, p4=None) -> MissionItem:
    return MissionItem(command, MAV_FRAME_GLOBAL_RELATIVE_ALT, (p1, p2, p3, p4, float(lat), float(lon), float(alt)))


def _speed_item(speed: float, mav_type: int) -> MissionItem:
    speed_type = 0 if mav_type == MAV_TYPE_FIXED_WING else 1  # airspeed for a fixed wing, else ground speed
    return MissionItem(MAV_CMD_DO_CHANGE_SPEED, MAV_FRAME_MISSION, (speed_type, float(speed), -1, 0, 0, 0, 0))


def _wpl_number(v) -> str:
    if v is None:
        return "nan"
    return str(v) if isinstance(v, int) else repr(float(v))


@dataclasses.dataclass(frozen=True)
class Mission:
    """A mission: its items and, from :func:`build_mission`, what was decided on the way.

    Attributes:
      home: ``(lat deg, lon deg, alt m AMSL)``.  items: the :class:`MissionItem` s, in order.
      vehicle_type, firmware_type: MAV_TYPE and MAV_AUTOPILOT of the files.
      cruise_speed, hover_speed: the ``.plan`` mission's speeds (m/s).
      vehicle: the :class:`Vehicle`, at the speed flown (None for a plain waypoint list).
      requested_speed: the speed asked for, when ``fit_speed`` lowered it (else None).
      flyability: the :class:`Flyability` at the speed flown.  layout: the :class:`WaypointLayout`.
      length: path length (m).  paths: the files written (:func:`write_mission`).
    """

    home: tuple
    items: tuple
    vehicle_type: int = MAV_TYPE_FIXED_WING
    firmware_type: int = MAV_AUTOPILOT_PX4
    cruise_speed: float = DEFAULT_SPEED["fixed-wing"]
    hover_speed: float = DEFAULT_SPEED["multirotor"]
    vehicle: Vehicle | None = None
    requested_speed: float | None = None
    flyability: Flyability | None = None
    layout: WaypointLayout | None = None
    length: float | None = None
    paths: tuple = ()

    def to_plan(self) -> dict:
        """The QGroundControl ``.plan`` document (a dict; ``json.dumps`` it)."""
        items = []
        for seq, it in enumerate(self.items, start=1):
            d = {"type": "SimpleItem", "autoContinue": True, "command": it.command, "doJumpId": seq,
                 "frame": it.frame, "params": list(it.params)}  # fmt: skip
            if it.frame == MAV_FRAME_GLOBAL_RELATIVE_ALT:  # QGC's fields of an item with a position
                d.update({"AMSLAltAboveTerrain": None, "Altitude": it.params[6], "AltitudeMode": 1})
            items.append(d)
        lat0, lon0, alt0 = self.home
        return {
            "fileType": "Plan",
            "groundStation": "phjax",
            "version": 1,
            "mission": {
                "version": 2,
                "firmwareType": int(self.firmware_type),
                "vehicleType": int(self.vehicle_type),
                "cruiseSpeed": float(self.cruise_speed),
                "hoverSpeed": float(self.hover_speed),
                "globalPlanAltitudeMode": 1,
                "plannedHomePosition": [lat0, lon0, alt0],
                "items": items,
            },
            "geoFence": {"version": 2, "circles": [], "polygons": []},
            "rallyPoints": {"version": 2, "points": []},
        }

    def to_wpl(self) -> str:
        """The same items as a ``QGC WPL 110`` file: home (absolute altitude) as item 0."""
        lat0, lon0, alt0 = self.home
        rows = [(0, 1, MAV_FRAME_GLOBAL, MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, lat0, lon0, alt0, 1)]
        rows += [(i, 0, it.frame, it.command, *it.params, 1) for i, it in enumerate(self.items, start=1)]
        return "QGC WPL 110\n" + "".join("\t".join(_wpl_number(v) for v in r) + "\n" for r in rows)

    def summary(self) -> str:
        """One line: vehicle, speed, waypoints, spacing, acceptance radius, lateral acceleration."""
        if self.vehicle is None:
            return f"{len(self.items)} items"
        f, lay = self.flyability, self.layout
        n_wp = sum(it.command == MAV_CMD_NAV_WAYPOINT for it in self.items)
        lowered = f" (lowered from {self.requested_speed:g})" if self.requested_speed is not None else ""
        return (f"{self.vehicle.kind} at {self.vehicle.speed:g} m/s{lowered}: {n_wp} waypoints {lay.spacing:.3g} m "
                f"apart, acceptance radius {lay.acceptance_radius:.3g} m, chord error {lay.chord_error:.3g} m, "
                f"V^2 max|kappa| = {f.lateral_accel:.3g} <= {f.lateral_accel_limit:.3g} m/s^2")  # fmt: skip


def _geodetic(home, x, y):
    geo = enu_to_geodetic(np.asarray(x, float), np.asarray(y, float), np.zeros(np.shape(x)), home)
    return geo[..., 0], geo[..., 1]


def _waypoint_items(points, home, altitude, acceptance_radius) -> list:
    pts = np.asarray(points, float)
    if pts.ndim != 2 or pts.shape[1] < 2 or len(pts) < 1:
        raise ValueError(f"points must have shape (n, 2) or (n, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts[:, :2])):
        raise ValueError("points must be finite")
    altitude = _number("altitude", altitude, positive=False)
    if acceptance_radius is None:  # half the shortest leg: no two acceptance spheres overlap
        legs = np.linalg.norm(np.diff(pts[:, :2], axis=0), axis=1)
        if len(legs) == 0 or not np.all(legs > 0):
            raise ValueError("acceptance_radius must be given for a single point or repeated points")
        acceptance_radius = float(legs.min()) / 2.0
    acceptance_radius = _number("acceptance_radius", acceptance_radius)
    lat, lon = _geodetic(home, pts[:, 0], pts[:, 1])
    return [_positioned(MAV_CMD_NAV_WAYPOINT, la, lo, altitude, p2=acceptance_radius) for la, lo in zip(lat, lon)]


def _waypoint_mission(points, home, altitude, speed, acceptance_radius, vehicle_type, firmware_type) -> Mission:
    home = _check_home(home)
    items = _waypoint_items(points, home, altitude, acceptance_radius)
    if speed is not None:
        items.insert(0, _speed_item(_number("speed", speed), int(vehicle_type)))
    cruise = float(speed) if speed is not None else DEFAULT_SPEED["fixed-wing"]
    return Mission(home, tuple(items), int(vehicle_type), int(firmware_type), cruise)


def qgc_plan(points, home: Sequence[float], altitude: float = 50.0, speed: float | None = None,
             acceptance_radius: float | None = None, vehicle_type: int = MAV_TYPE_FIXED_WING,
             firmware_type: int = MAV_AUTOPILOT_PX4) -> dict:  # fmt: skip
    """A QGroundControl ``.plan`` document of plain waypoints through ``points`` (no takeoff or end:
    :func:`build_mission` makes a whole mission).

    Args:
      points: ``(n, 2|3)`` local ``(x east, y north[, heading])`` metres, e.g. :func:`path_waypoints`.
      home: ``(latitude deg, longitude deg, altitude m AMSL)`` of the local origin.
      altitude: flight altitude relative to home (m).
      speed: if given, a ``DO_CHANGE_SPEED`` item (m/s > 0) comes first.
      acceptance_radius: NAV_WAYPOINT param 2 (m > 0); default half the shortest leg.
      vehicle_type: MAV_TYPE (1 fixed wing, 2 quadrotor).  firmware_type: MAV_AUTOPILOT (12 PX4,
        3 ArduPilot).
    """
    return _waypoint_mission(points, home, altitude, speed, acceptance_radius, vehicle_type, firmware_type).to_plan()


def qgc_wpl(points, home: Sequence[float], altitude: float = 50.0, acceptance_radius: float | None = None,
            speed: float | None = None, vehicle_type: int = MAV_TYPE_FIXED_WING) -> str:  # fmt: skip
    """The items of :func:`qgc_plan` as a ``QGC WPL 110`` text file (home is item 0)."""
    return _waypoint_mission(points, home, altitude, speed, acceptance_radius, vehicle_type, MAV_AUTOPILOT_PX4).to_wpl()


class _Path(NamedTuple):
    """What a mission needs of one curve, planar (:class:`phjax.PHQuintic`) or spatial
    (:class:`phjax.spatial.SpatialPHQuintic`): its length, ``max kappa`` (the 3D curvature for a
    spatial curve), climb range (radians; ``(0, 0)`` in the plane), whether it starts and ends
    turning left (counter-clockwise seen from above) and its points at equal arc length."""

    curve: object
    length: float
    max_curvature: float
    climb_range: tuple
    left_start: bool
    left_goal: bool
    spatial: bool

    def samples(self, n_legs: int):
        """``(n_legs + 1, 3)`` points ``(x, y, heading)`` at equal arc length and their ``z``
        (``(n_legs + 1,)``; None for a planar curve)."""
        import jax.numpy as jnp

        if self.spatial:
            from phjax import spatial as geo
        else:
            from phjax import ph as geo
        c = self.curve
        t = geo.param_at_length(c, jnp.asarray(np.linspace(0.0, self.length, n_legs + 1), c.dtype))
        t = t.at[0].set(0.0).at[-1].set(1.0)  # the exact end points
        pts = np.asarray(geo.evaluate(c, t), float)
        if not self.spatial:
            return np.concatenate([pts, np.asarray(geo.tangent_angle(c, t), float)[:, None]], axis=1), None
        h = np.asarray(geo.hodograph(c, t), float)
        return np.c_[pts[:, :2], np.arctan2(h[:, 1], h[:, 0])], pts[:, 2]


def _curve_kind(curve) -> bool:
    """Whether ``curve`` is spatial; ValueError unless it is one valid planar or spatial curve
    (no compiled work)."""
    from phjax import ph
    from phjax import spatial as S

    spatial = isinstance(curve, S.SpatialPHQuintic)
    if not isinstance(curve, ph.PHQuintic) and not spatial or curve.batch_shape != ():
        raise ValueError("curve must be one PHQuintic or SpatialPHQuintic without batch axes (e.g. PlanResult.curve)")
    if not bool(curve.valid):
        raise ValueError("curve is not a valid curve (valid=False)")
    return spatial


def _path(curve, spatial: bool) -> _Path:
    """The :class:`_Path` of one curve checked by :func:`_curve_kind`."""
    from phjax import ph
    from phjax import spatial as S

    if not spatial:
        k_start, k_goal = (float(k) for k in np.asarray(ph.curvature(curve, np.array([0.0, 1.0]))))
        return _Path(curve, float(ph.arc_length(curve)), float(ph.max_curvature(curve)), (0.0, 0.0),
                     k_start >= 0, k_goal >= 0, False)  # fmt: skip
    m = S.metrics(curve)
    # the turn's sense seen from above: the z part of r' x r'' at the ends, from the control polygon
    # (r'(0) = 5 (p1 - p0), r''(0) = 20 (p2 - 2 p1 + p0), and their mirror images at t = 1)
    p = np.asarray(S.control_points(curve), float)
    cross = lambda a, b: a[0] * b[1] - a[1] * b[0]  # noqa: E731
    return _Path(curve, float(m.length), float(m.max_curvature), (float(m.climb_min), float(m.climb_max)),
                 cross(p[1] - p[0], p[2] - p[1]) >= 0, cross(p[4] - p[3], p[5] - p[4]) >= 0, True)  # fmt: skip


def check_options(altitude, takeoff_altitude=None, spacing=None, chord_tolerance=CHORD_TOLERANCE,
                  min_leg_time=MIN_LEG_TIME, acceptance_radius=None) -> tuple[float, float]:
    """The number checks of :func:`build_mission`'s options (each > 0 and finite where given;
    ``takeoff_altitude <= altitude``), on their own so that a command can run them before it plans.

    Returns:
      ``(altitude, takeoff_altitude)`` as floats (``takeoff_altitude`` defaults to ``altitude``).
    """
    altitude = _number("altitude", altitude)
    takeoff_altitude = altitude if takeoff_altitude is None else _number("takeoff_altitude", takeoff_altitude)
    if takeoff_altitude > altitude:
        raise ValueError(f"takeoff_altitude must be <= altitude ({altitude:g} m), got {takeoff_altitude:g}")
    for name, v in (("spacing", spacing), ("chord_tolerance", chord_tolerance), ("min_leg_time", min_leg_time),
                    ("acceptance_radius", acceptance_radius)):  # fmt: skip
        if v is not None:
            _number(name, v)
    return altitude, takeoff_altitude


def build_mission(
    curve,
    home: Sequence[float],
    altitude: float = 50.0,
    *,
    vehicle: str | Vehicle = "fixed-wing",
    speed: float | None = None,
    max_bank_deg: float | None = None,
    max_lateral_accel: float | None = None,
    max_climb_deg: float | None = None,
    fit_speed: bool = False,
    mission_end: str = "return",
    loiter_to_alt: bool = False,
    takeoff_altitude: float | None = None,
    spacing: float | None = None,
    chord_tolerance: float = CHORD_TOLERANCE,
    min_leg_time: float = MIN_LEG_TIME,
    acceptance_radius: float | None = None,
    firmware_type: int = MAV_AUTOPILOT_PX4,
) -> Mission:
    """The mission that flies ``curve`` with ``vehicle`` (items and rules: module docstring).

    Args:
      curve: one :class:`phjax.PHQuintic` or :class:`phjax.spatial.SpatialPHQuintic` (no batch
        axes), e.g. ``PlanResult.curve`` or ``SpatialPlanResult.curve``.
      home: ``(latitude deg, longitude deg, altitude m AMSL)`` of the planning frame's origin.
      altitude: mission altitude above home (m > 0) of a planar path.  A spatial path's ``z`` is
        its altitude above home: each waypoint flies at its own ``z`` (AMSL: home altitude + z),
        the loiters at the start's and the goal's ``z``; ``altitude`` is then not used.
      vehicle: ``"fixed-wing"`` / ``"multirotor"`` with ``speed``, ``max_bank_deg`` or
        ``max_lateral_accel`` and ``max_climb_deg`` (:class:`Vehicle`), or a :class:`Vehicle`.
      fit_speed: lower the speed to what the path's curvature allows instead of refusing.
      mission_end: ``"return"`` (default), ``"land"`` or ``"loiter"`` (at the goal).
      loiter_to_alt: fixed wing only: a loiter-to-altitude circle tangent to the start pose after
        the takeoff.
      takeoff_altitude: altitude of the takeoff item (m, in (0, altitude]; for a spatial path in
        (0, z of the start]); default ``altitude`` (the start's ``z``).
      spacing: largest waypoint spacing (m; default from ``chord_tolerance``).
      chord_tolerance: chord error allowed between waypoints (m).  min_leg_time: shortest leg (s
        of flight).  acceptance_radius: override of the rule (m, in (0, spacing / 2]).
      firmware_type: MAV_AUTOPILOT of the files (12 PX4, 3 ArduPilot).

    Returns:
      :class:`Mission`; ``ValueError`` (one line naming the numbers) when the vehicle cannot fly
      the path (``V^2 max kappa`` over its limit and ``fit_speed`` off, or a flight-path angle
      steeper than ``max_climb_deg``) or a spatial path reaches ``z <= 0``.
    """
    home = _check_home(home)
    vehicle = _vehicle(vehicle, speed, max_bank_deg, max_lateral_accel, max_climb_deg)
    spatial = _curve_kind(curve)
    asked_takeoff = takeoff_altitude
    altitude, takeoff_altitude = check_options(altitude, None if spatial else takeoff_altitude, spacing,
                                               chord_tolerance, min_leg_time, acceptance_radius)  # fmt: skip
    if mission_end not in MISSION_ENDS:
        raise ValueError(f"mission_end must be one of {MISSION_ENDS}, got {mission_end!r}")
    if loiter_to_alt and vehicle.kind != "fixed-wing":
        raise ValueError(f"loiter_to_alt is for a fixed wing, the vehicle is a {vehicle.kind}")
    if not isinstance(firmware_type, (int, np.integer)) or isinstance(firmware_type, bool):
        raise ValueError(f"firmware_type must be a MAV_AUTOPILOT integer (12 PX4, 3 ArduPilot), got {firmware_type!r}")

    path = _path(curve, spatial)
    length, kappa = path.length, path.max_curvature
    requested = vehicle.speed
    vehicle = check_flyable(kappa, vehicle, fit_speed)
    check_climb(path.climb_range, vehicle)
    fly = flyability(kappa, vehicle)
    lay = waypoint_layout(length, kappa, vehicle, spacing=spacing, chord_tolerance=chord_tolerance,
                          min_leg_time=min_leg_time, acceptance_radius=acceptance_radius)  # fmt: skip
    pts, z = path.samples(lay.n_legs)
    if z is None:  # planar: every waypoint at the mission altitude
        alt = np.full(len(pts), altitude)
    else:  # spatial: each waypoint at its own altitude above home
        alt = z
        low = int(np.argmin(z))
        if not z[low] > 0:
            raise ValueError(f"the path goes down to z = {z[low]:.3g} m at waypoint {low}: a 3D path's z is its "
                             "altitude above home and must stay > 0")  # fmt: skip
        takeoff_altitude = alt[0] if asked_takeoff is None else _number("takeoff_altitude", asked_takeoff)
        if takeoff_altitude > alt[0]:
            raise ValueError(f"takeoff_altitude must be <= the start's altitude ({alt[0]:g} m), got "
                             f"{takeoff_altitude:g}")  # fmt: skip
    # the first waypoint at least min_leg_time of flight from home (the takeoff point); the goal stays
    clear = np.hypot(pts[:-1, 0], pts[:-1, 1]) >= vehicle.speed * min_leg_time
    first = int(np.argmax(clear)) if clear.any() else len(pts) - 1
    lat, lon = _geodetic(home, pts[:, 0], pts[:, 1])
    radius = LOITER_MARGIN * vehicle.min_turn_radius
    fixed_wing = vehicle.kind == "fixed-wing"

    pitch = TAKEOFF_PITCH_DEG if fixed_wing else 0.0
    items = [_positioned(MAV_CMD_NAV_TAKEOFF, home[0], home[1], takeoff_altitude, p1=pitch),
             _speed_item(vehicle.speed, vehicle.mav_type)]  # fmt: skip
    if loiter_to_alt:
        left = path.left_start  # counter-clockwise when the path starts turning left
        x0, y0, h0 = pts[0]
        side = 1.0 if left else -1.0
        cla, clo = _geodetic(home, x0 - side * radius * math.sin(h0), y0 + side * radius * math.cos(h0))
        items.append(_positioned(MAV_CMD_NAV_LOITER_TO_ALT, cla, clo, alt[0], p1=1.0,
                                 p2=-radius if left else radius, p3=0.0, p4=1.0))  # fmt: skip
    items += [_positioned(MAV_CMD_NAV_WAYPOINT, la, lo, a, p2=lay.acceptance_radius)
              for la, lo, a in zip(lat[first:], lon[first:], alt[first:])]  # fmt: skip
    if mission_end == "land":
        items.append(_positioned(MAV_CMD_NAV_LAND, lat[-1], lon[-1], 0.0))
    elif mission_end == "loiter":
        r_end = (-radius if path.left_goal else radius) if fixed_wing else 0.0
        items.append(_positioned(MAV_CMD_NAV_LOITER_UNLIM, lat[-1], lon[-1], alt[-1], p3=r_end))
    else:
        items.append(MissionItem(MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_FRAME_MISSION, (0, 0, 0, 0, 0, 0, 0)))
    cruise = vehicle.speed if fixed_wing else DEFAULT_SPEED["fixed-wing"]
    hover = vehicle.speed if not fixed_wing else DEFAULT_SPEED["multirotor"]
    return Mission(home, tuple(items), vehicle.mav_type, int(firmware_type), cruise, hover, vehicle,
                   requested if vehicle.speed != requested else None, fly, lay, length)  # fmt: skip


def write_mission(
    curve,
    out_dir,
    home: Sequence[float],
    altitude: float = 50.0,
    spacing: float | None = None,
    speed: float | None = None,
    stem: str = "mission",
    *,
    vehicle: str | Vehicle = "fixed-wing",
    max_bank_deg: float | None = None,
    max_lateral_accel: float | None = None,
    max_climb_deg: float | None = None,
    fit_speed: bool = False,
    mission_end: str = "return",
    loiter_to_alt: bool = False,
    takeoff_altitude: float | None = None,
    chord_tolerance: float = CHORD_TOLERANCE,
    min_leg_time: float = MIN_LEG_TIME,
    acceptance_radius: float | None = None,
    firmware_type: int = MAV_AUTOPILOT_PX4,
) -> Mission:
    """Write ``<stem>.plan`` (QGroundControl) and ``<stem>.waypoints`` (QGC WPL 110) of
    :func:`build_mission` (the same options) into ``out_dir``.

    Returns:
      the :class:`Mission`, with ``paths`` the two files written; ``Mission.summary()`` says in
      one line what was decided (speed, waypoints, spacing, acceptance radius).
    """
    from pathlib import Path

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"out_dir {str(out)!r} is an existing file, not a directory")
    if not isinstance(stem, str) or not stem or Path(stem).name != stem or stem in (".", ".."):
        raise ValueError(f"stem must be a plain file name (no directory part), got {stem!r}")
    mission = build_mission(
        curve, home, altitude, vehicle=vehicle, speed=speed, max_bank_deg=max_bank_deg,
        max_lateral_accel=max_lateral_accel, max_climb_deg=max_climb_deg, fit_speed=fit_speed, mission_end=mission_end,
        loiter_to_alt=loiter_to_alt, takeoff_altitude=takeoff_altitude, spacing=spacing,
        chord_tolerance=chord_tolerance, min_leg_time=min_leg_time, acceptance_radius=acceptance_radius,
        firmware_type=firmware_type,
    )  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    plan_path, wpl_path = out / f"{stem}.plan", out / f"{stem}.waypoints"
    plan_path.write_text(json.dumps(mission.to_plan(), indent=2, allow_nan=False))
    wpl_path.write_text(mission.to_wpl())
    return dataclasses.replace(mission, paths=(plan_path, wpl_path))
