"""phjax: curvature-constrained UAV trajectories from Pythagorean-hodograph quintics, in JAX."""

import importlib as _importlib

__version__ = "0.1.0"

# Public names, imported on first use so that ``import phjax`` (and ``phjax --help``) does not
# load JAX.
_LAZY = {
    # geometry (planar PH quintics)
    "BRANCHES": "phjax.ph",
    "CurveMetrics": "phjax.ph",
    "PHQuintic": "phjax.ph",
    "arc_length": "phjax.ph",
    "arc_length_at": "phjax.ph",
    "bending_energy": "phjax.ph",
    "control_points": "phjax.ph",
    "curvature": "phjax.ph",
    "evaluate": "phjax.ph",
    "from_poses": "phjax.ph",
    "hermite": "phjax.ph",
    "hodograph": "phjax.ph",
    "max_curvature": "phjax.ph",
    "metrics": "phjax.ph",
    "param_at_length": "phjax.ph",
    "rotation_index": "phjax.ph",
    "select": "phjax.ph",
    "speed": "phjax.ph",
    "take_branch": "phjax.ph",
    "tangent_angle": "phjax.ph",
    # timing (constant-speed flight along a PH path)
    "FlightState": "phjax.timing",
    "state_at_time": "phjax.timing",
    "state_at_length": "phjax.timing",
    "flight_time": "phjax.timing",
    # objective and optimiser
    "ObjectiveParams": "phjax.objective",
    "EDAParams": "phjax.eda",
    "EDAResult": "phjax.eda",
    "minimize": "phjax.eda",
    # planners
    "plan": "phjax.planner",
    "PlanResult": "phjax.planner",
    "sweep": "phjax.sweeps",
    "SweepResult": "phjax.sweeps",
    "replan": "phjax.replanning",
    "ReplanResult": "phjax.replanning",
    "Obstacle": "phjax.obstacles",
    "plan_fleet": "phjax.fleet",
    "FleetParams": "phjax.fleet",
    "fleet_states": "phjax.fleet",
    "FleetResult": "phjax.fleet",
    "write_mission": "phjax.export",
    "build_mission": "phjax.export",
    "Vehicle": "phjax.export",
    "path_samples": "phjax.sampling",
    "PathSamples": "phjax.sampling",
    "jsonable": "phjax._results",
    "limit_cpu_threads": "phjax.runtime",
    "enable_compilation_cache": "phjax.runtime",
    # submodules (no submodule shares a name with a function: ``phjax.replan`` is the function,
    # ``phjax.replanning`` its module)
    "ph": "phjax.ph",
    "eda": "phjax.eda",
    "obstacles": "phjax.obstacles",
    "timing": "phjax.timing",
    "planner": "phjax.planner",
    "replanning": "phjax.replanning",
    "fleet": "phjax.fleet",
    "sweeps": "phjax.sweeps",
    "montecarlo": "phjax.montecarlo",
    "distributed": "phjax.distributed",
    "sampling": "phjax.sampling",
    "plot": "phjax.plot",
    "config": "phjax.config",
    "export": "phjax.export",
    "runtime": "phjax.runtime",
    "spatial": "phjax.spatial",
}


def __getattr__(name):
    if name in _LAZY:
        mod = _importlib.import_module(_LAZY[name])
        value = mod if mod.__name__ == f"phjax.{name}" else getattr(mod, name)
        globals()[name] = value  # resolved once: later lookups are plain attribute reads
        return value
    raise AttributeError(f"module 'phjax' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


__all__ = [*_LAZY]
