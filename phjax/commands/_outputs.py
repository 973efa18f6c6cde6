"""What the plan commands (planar and 3D) write and print: the progress lines, ``result.json``,
the figures and the mission export; one helper for each, shared by :mod:`phjax.commands.plan`
and :mod:`phjax.commands.plan3d`."""

from __future__ import annotations

import json
import sys
from pathlib import Path


def progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def report_history(history_f, n_evals, wall: float) -> list[float]:
    """Print the best ``J`` per generation and the run time; the history as floats."""
    hist = [float(f) for f in history_f]
    for g, f in enumerate(hist):
        progress(f"  generation {g:3d}: best J = {f:.6f}")
    progress(f"  done in {wall:.2f} s ({int(n_evals)} fitness evaluations)")
    return hist


def write_outputs(out, report: dict, figures=None) -> Path:
    """Write ``report`` as ``out/result.json`` and each figure of ``figures()`` (a callable giving
    ``{file name: matplotlib figure}``, None: no figures) into ``out``; the path of the JSON."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "result.json"
    path.write_text(json.dumps(report, indent=2, default=float))
    progress(f"  wrote {path}")
    if figures is not None:
        for name, fig in figures().items():
            fig.savefig(out / name, dpi=120)
            progress(f"  wrote {out / name}")
    return path


def export_outputs(curve, feasible: bool, out, export: dict, report: dict, path: Path) -> None:
    """Write the mission of ``curve`` (:func:`phjax.export.write_mission` with the options of
    :func:`phjax.commands.plan.export_options`) into ``out`` and record it in ``report["export"]``
    and the JSON at ``path``."""
    from phjax.commands.plan import _mission_report
    from phjax.export import write_mission

    if not feasible:
        progress("  note: the planned path is infeasible; exporting it anyway")
    opts = dict(export)
    mission = write_mission(curve, out, opts.pop("home"), opts.pop("altitude"), **opts)
    if mission.requested_speed is not None:
        progress(f"  export: speed lowered from {mission.requested_speed:g} to {mission.vehicle.speed:g} m/s "
                 f"so that V^2 max|kappa| <= {mission.vehicle.limit_text}")  # fmt: skip
    progress(f"  export: {mission.summary()}")
    for f in mission.paths:
        progress(f"  wrote {f}")
    report["export"] = _mission_report(mission)
    path.write_text(json.dumps(report, indent=2, default=float))
