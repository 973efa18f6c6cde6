"""phjax: curvature-constrained UAV trajectories from Pythagorean-hodograph quintics, in JAX."""

import importlib as _importlib

from phjax.ph import (
    BRANCHES,
    CurveMetrics,
    PHQuintic,
    arc_length,
    arc_length_at,
    bending_energy,
    control_points,
    curvature,
    evaluate,
    from_poses,
    hermite,
    hodograph,
    max_curvature,
    metrics,
    param_at_length,
    rotation_index,
    select,
    speed,
    take_branch,
    tangent_angle,
)

__version__ = "0.1.0"

# Public names of the other parts, imported on first use so that ``import phjax`` stays cheap.
_LAZY = {
    # timing (constant-speed flight along a PH path)
    "FlightState": "phjax.timing",
    "state_at_time": "phjax.timing",
    "state_at_length": "phjax.timing",
    "flight_time": "phjax.timing",
    # objective and optimiser
    "ObjectiveParams": "phjax.objective",
    "EDAParams": "phjax.eda",
    "EDAState": "phjax.eda",
    "EDAResult": "phjax.eda",
    "minimize": "phjax.eda",
    # planners
    "plan": "phjax.planner",
    "PlanResult": "phjax.planner",
    "sweep": "phjax.sweep",
    "SweepResult": "phjax.sweep",
    "replan": "phjax.replan",
    "ReplanResult": "phjax.replan",
    "Obstacle": "phjax.obstacles",
    "plan_fleet": "phjax.fleet",
    "FleetParams": "phjax.fleet",
    "fleet_states": "phjax.fleet",
    "FleetResult": "phjax.fleet",
    "write_mission": "phjax.export",
    "limit_cpu_threads": "phjax.runtime",
    "enable_compilation_cache": "phjax.runtime",
    # submodules
    "plot": "phjax.plot",
    "config": "phjax.config",
    "export": "phjax.export",
}


def __getattr__(name):
    if name in _LAZY:
        mod = _importlib.import_module(_LAZY[name])
        value = mod if mod.__name__ == f"phjax.{name}" else getattr(mod, name)
        globals()[name] = value  # resolved once: later lookups are plain attribute reads
        return value
    raise AttributeError(f"module 'phjax' has no attribute {name!r}")


__all__ = [
    *_LAZY,
    "BRANCHES",
    "CurveMetrics",
    "PHQuintic",
    "arc_length",
    "arc_length_at",
    "bending_energy",
    "control_points",
    "curvature",
    "evaluate",
    "from_poses",
    "hermite",
    "hodograph",
    "max_curvature",
    "metrics",
    "param_at_length",
    "rotation_index",
    "select",
    "speed",
    "take_branch",
    "tangent_angle",
]
