"""Simulation 1 over many seeds, and its dense-grid optimum (the figures of docs/simulation1.md).

    python docs/scripts/sim1_seeds.py --out DIR [--seeds 200] [--grid 400]

float64.  The problem and the EDA settings are those of ``phjax plan`` (the embedded
``phjax/data/paper_sim1.toml``, ``variant = "paper"``).  Seeds ``0 .. seeds-1`` are planned in one
batched call per variant (``key`` = ``jax.random.key(seed)`` per problem, as ``phjax plan --seed``),
once with the config's variant and once with ``variant="improved"`` at the same ``N`` and ``G``.
The grid evaluates J of every branch at the cell centres of a ``grid x grid`` lattice of the
tangent-length box (``phjax.objective.candidate_fitness``: ``+inf`` where infeasible) and keeps
the smallest.  Writes ``DIR/seeds.json`` and prints it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--seeds", type=int, default=200)
    ap.add_argument("--grid", type=int, default=400)
    args = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    import phjax
    from phjax import eda
    from phjax import objective as O
    from phjax.commands.plan import load

    cfg, _ = load(None)
    prob, obj, e = cfg["problem"], cfg["objective"], dict(cfg["eda"])
    params = eda.EDAParams(*(e[name] for name in eda.EDAParams._fields))
    n = args.seeds
    start = jnp.broadcast_to(jnp.asarray(prob["start"]), (n, 3))
    goal = jnp.broadcast_to(jnp.asarray(prob["goal"]), (n, 3))
    keys = jax.vmap(jax.random.key)(jnp.arange(n))
    report = {"seeds": n}
    for variant in (e["variant"], "improved"):
        res = phjax.plan(start, goal, prob["kappa_max"], keys, params, lam1=obj["lam1"], lam2=obj["lam2"],
                         n_pop=e["n_pop"], n_gen=e["n_gen"], n_intervals=e["n_intervals"],
                         stall=e["stall"] or None, variant=variant)
        J = np.asarray(res.J)
        report[variant] = {"median_J": float(np.median(J)), "seed0_J": float(J[0]),
                           "n_evals": int(np.asarray(res.n_evals).max()),
                           "feasible": float(np.mean(np.asarray(res.feasible)))}

    s, g = jnp.asarray(prob["start"]), jnp.asarray(prob["goal"])
    lo, hi = (np.asarray(b) for b in O.eps_bounds(s, g))
    u = (np.arange(args.grid) + 0.5) / args.grid
    e0, e1 = (lo[k] + (hi[k] - lo[k]) * u for k in (0, 1))
    E = np.stack(np.broadcast_arrays(e0[:, None], e1[None, :]), -1).reshape(-1, 2)
    p = O.ObjectiveParams(obj["lam1"], obj["lam2"], prob["kappa_max"])
    J = np.concatenate([np.asarray(O.candidate_fitness(s[None], g[None], jnp.asarray(E[c:c + 8192]), p)[0])
                        for c in range(0, len(E), 8192)])
    i = int(np.argmin(J))
    Jb, _, _, m = O.candidate_fitness(s, g, jnp.asarray(E[i]), p)
    report["grid"] = {"side": args.grid, "eps": [float(E[i, 0]), float(E[i, 1])], "J": float(Jb),
                      "length": float(m.length), "max_curvature": float(m.max_curvature)}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "seeds.json").write_text(json.dumps(report, indent=1) + "\n")
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
