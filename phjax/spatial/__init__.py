"""Spatial PH quintic paths: the geometry (:mod:`phjax.spatial._geometry`) and the planner with
curvature, torsion and climb-angle bounds (:mod:`phjax.spatial._planner`)."""

from phjax.spatial import _geometry
from phjax.spatial._geometry import *  # noqa: F403 (the public names of _geometry.__all__)
from phjax.spatial._planner import (
    PHI_HIGH,
    PHI_LOW,
    SpatialConstraints,
    SpatialPlanResult,
    constraint_violation,
    plan,
    spatial_problem,
)

__all__ = [*_geometry.__all__, "plan", "SpatialPlanResult", "SpatialConstraints", "spatial_problem",
           "constraint_violation", "PHI_LOW", "PHI_HIGH"]
