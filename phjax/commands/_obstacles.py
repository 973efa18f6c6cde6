"""The ``[obstacles]`` table of a config, shared by ``phjax sweep``, ``phjax plan`` and ``phjax
fleet``: its schema (:data:`SCHEMA`; :data:`CIRCLES` for the fleet), its parser (:func:`parse`,
the :func:`phjax.plan` / :func:`phjax.sweep` kwargs; :func:`circles`, the circles alone) and what
``result.json`` records of it (:func:`report`).

Keys: ``center = [x, y]`` or ``centers = [[x, y], ...]``, ``radius`` or ``radii``, optionally
``velocity`` or ``velocities`` (m/s; zero: static), ``clearance`` (the safety radius ``R_s``,
default 0) and ``speed`` (the UAV's, m/s, required when an obstacle moves).  A fleet's table has
the circle keys only (:data:`CIRCLES`): its safety radius is ``fleet.safety_radius`` and each
UAV's speed is the planner's.  The circles are planar: a 3D config with the table is refused
(:func:`refuse_3d`).
"""

from __future__ import annotations

from phjax.config import Field

#: The keys of the circles themselves (a fleet's whole table).
CIRCLES = {
    "center": Field("point", None),
    "centers": Field("points", None),
    "radius": Field(float, None, lambda v: v >= 0, "must be >= 0"),
    "radii": Field("floats", None, lambda v: min(v) >= 0, "must all be >= 0"),
    "velocity": Field("point", None),
    "velocities": Field("points", None),
}

SCHEMA = {
    **CIRCLES,
    "clearance": Field(float, 0.0, lambda v: v >= 0, "must be >= 0"),
    "speed": Field(float, None, lambda v: v > 0, "must be positive"),
}


def refuse_3d(data: dict, what: str) -> None:
    """Raise a ValueError when the raw config ``data`` of a 3D ``what`` has an ``[obstacles]`` table."""
    if isinstance(data, dict) and "obstacles" in data:
        raise ValueError(f"the [obstacles] table holds circles in the plane; a 3D {what} has none")


def circles(table: dict):
    """The circles of a parsed (:data:`CIRCLES`- or :data:`SCHEMA`-checked) ``[obstacles]``
    table: one :class:`phjax.Obstacle` of ``K`` circles (``center (K, 2)``, ``radius (K,)``,
    ``velocity (K, 2)``, zeros when not given); a single ``radius`` or ``velocity`` is every
    circle's.  A ValueError names the key as written."""
    import numpy as np

    from phjax.obstacles import Obstacle

    def one_of(single, many, required=True):
        if table[single] is not None and table[many] is not None:
            raise ValueError(f"give either obstacles.{single} or obstacles.{many}, not both")
        if required and table[single] is None and table[many] is None:
            raise ValueError(f"the [obstacles] table needs obstacles.{single} or obstacles.{many}")
        return ([table[single]], single) if table[single] is not None else (table[many], many)

    centers, _ = one_of("center", "centers")
    radii, radius_key = one_of("radius", "radii")
    velocities, velocity_key = one_of("velocity", "velocities", required=False)
    k = len(centers)
    if radius_key == "radius":
        radii = radii * k
    if velocities is None:
        velocities = [[0.0, 0.0]] * k
    elif velocity_key == "velocity":
        velocities = velocities * k
    for key, vals in (("radii", radii), ("velocities", velocities)):
        if len(vals) != k:
            raise ValueError(f"obstacles.{key} must have one entry per centre ({k}), got {len(vals)}")
    return Obstacle(np.asarray(centers, float), np.asarray(radii, float), np.asarray(velocities, float))


def parse(table: dict) -> dict:
    """The parsed (:data:`SCHEMA`-checked) ``[obstacles]`` table as kwargs of :func:`phjax.plan`
    and :func:`phjax.sweeps.sweep` (``obstacles``: :func:`circles`; ``clearance``, and ``speed``
    when given); a ValueError names the key as written."""
    import numpy as np

    obstacles = circles(table)
    if table["speed"] is None and np.any(obstacles.velocity != 0):
        velocity_key = "velocity" if table["velocity"] is not None else "velocities"
        raise ValueError(f"obstacles.speed (the UAV speed, m/s) is required when an obstacle moves, got "
                         f"obstacles.{velocity_key} = {table[velocity_key]!r}")  # fmt: skip
    out = {"obstacles": obstacles, "clearance": table["clearance"]}
    if table["speed"] is not None:
        out["speed"] = table["speed"]
    return out


def report(kwargs: dict) -> dict:
    """What ``result.json`` records of the :func:`parse` kwargs: ``centers``, ``radii``,
    ``velocities``, ``clearance`` and ``speed`` (None when not given)."""
    obs = kwargs["obstacles"]
    return {"centers": obs.center.tolist(), "radii": obs.radius.tolist(), "velocities": obs.velocity.tolist(),
            "clearance": kwargs["clearance"], "speed": kwargs.get("speed")}  # fmt: skip
