"""The swap fleet of docs/fleet.md with the symmetric tangent lengths ``eps = d/3`` for every UAV.

    python docs/scripts/fleet_symmetric.py [--json OUT]

Reads ``configs/fleet_swap8.toml`` as ``phjax fleet`` does (``phjax.commands.fleet.load``),
sets ``eps0 = eps1 = d/3`` for each UAV (``d`` its start-goal distance) and evaluates that fleet
with :func:`phjax.fleet.evaluate_fleet` at the config's check resolution (``n_check`` time
steps, the final check of ``phjax.plan_fleet``), in float32 (the CLI's default).  Prints the
cost (sum of ``J_i``), the smallest pairwise distance over the sampled chords and its certified
bound: what the EDA's coupled choice is compared with in docs/fleet.md.  ``--json`` writes them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default=str(ROOT / "configs" / "fleet_swap8.toml"))
    ap.add_argument("--json", default=None, metavar="OUT")
    args = ap.parse_args(argv)

    import jax.numpy as jnp
    import numpy as np

    from phjax import fleet
    from phjax.commands.fleet import load

    cfg = load(args.config)
    f, opt = cfg["fleet"], cfg["optimizer"]
    start, goal = jnp.asarray(f["starts"], jnp.float32), jnp.asarray(f["goals"], jnp.float32)
    d = jnp.hypot(goal[:, 0] - start[:, 0], goal[:, 1] - start[:, 1])
    eps = jnp.stack([d / 3, d / 3], -1)
    params = fleet.FleetParams(f["lam1"], f["lam2"], f["kappa_max"], f["safety_radius"], f["v_min"], f["v_max"])
    ev = fleet.evaluate_fleet(start, goal, eps, params, jnp.zeros((0, 2), jnp.float32), jnp.zeros((0,), jnp.float32),
                              mode=f["mode"], n_samples=opt["n_check"])  # fmt: skip
    out = {
        "config": Path(args.config).name,
        "n_uavs": int(start.shape[0]),
        "cost": float(ev.cost),
        "feasible": bool(ev.feasible),
        "min_separation_m": float(np.min(ev.pair_separation)),
        "min_separation_bound_m": float(np.min(ev.pair_separation_bound)),
    }
    print(f"{out['config']}, eps = d/3 for all {out['n_uavs']} UAVs: cost {out['cost']:.2f}, min separation "
          f"{out['min_separation_m']:.1f} m (certified >= {out['min_separation_bound_m']:.1f} m), "
          f"{'feasible' if out['feasible'] else 'infeasible'}")  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
