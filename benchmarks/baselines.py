"""Benchmark: the EDA against baselines on the same objective, at equal evaluation budgets.

Problems: ``--problems`` random single-UAV problems (start at the origin with a random heading,
goal at a random bearing and distance 200-1000 m with a random heading, ``kappa_max`` cycling
through 0.01, 0.02, 0.05).  Objective: :func:`phjax.objective.candidate_fitness` (eq. 19, best
feasible branch, ``inf`` if infeasible) on the paper's box ``[d/15, 2d/3]^2``.

Reference optimum J*: a dense grid (``--grid`` x ``--grid``) refined by two zoom grids of 33 x 33
around the best cell (the "blind iteration" the paper argues against, at a budget ~200x larger).
Methods at budgets 100 and 1000 evaluations:

* ``eda-paper``: :func:`phjax.eda.minimize`, faithful operators, with the boundary vaccine;
  ``(N, G) = (10, 8)`` -> 98 evaluations, ``(30, 31)`` -> 991.
* ``eda-improved``: ``variant="improved"`` (Gaussian model + surrogate + pattern move, see
  :mod:`phjax.eda`), ``(N, G, n_local)`` from ``IMPROVED_SIZES``: ``(4, 8, 8)`` -> 100,
  ``(10, 49, 10)`` -> 990 evaluations (chosen on the ``--seed 1`` problems; the table in
  ``docs/eda.md`` is on the default ``--seed 0`` problems).  ``--improved-100 N G L`` /
  ``--improved-1000 N G L`` override them (a setting over the budget is refused).
* ``grid``: the best of a ``k x k`` grid, ``k = floor(sqrt(B))``.
* ``random``: the best of ``B`` uniform samples.
* ``cma-es``: ``cma`` (pycma), sigma0 = 0.3 of the box, infeasible -> 1e6 + J of the best branch.
* ``de``: ``scipy.optimize.differential_evolution`` (vectorised, no polish), popsize x D x
  (maxiter + 1) = B.

Reported per method and budget, over the problems whose J* is finite: the median and 90th
percentile of the relative gap ``(J - J*) / J*`` (an infeasible answer counts as an infinite gap)
and the feasibility rate.  Usage: ``python benchmarks/baselines.py [--problems 100] [--grid 128]
[--seed 0]`` (float64; ``--seed`` draws another problem set and the EDA keys).  ``--json PATH``
writes the table data (full-precision gaps), ``--save-reference PATH.npz`` the reference optimum.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

# (n_pop, n_gen, n_local) of eda-improved per budget: n_pop + n_gen (n_pop + n_local) <= budget
IMPROVED_SIZES = {100: (4, 8, 8), 1000: (10, 49, 10)}


def problems(n, seed=0):
    rng = np.random.default_rng(seed)
    d = rng.uniform(200, 1000, n)
    bearing = rng.uniform(-np.pi, np.pi, n)
    start = np.c_[np.zeros((n, 2)), rng.uniform(-np.pi, np.pi, n)]
    goal = np.c_[d * np.cos(bearing), d * np.sin(bearing), rng.uniform(-np.pi, np.pi, n)]
    kmax = np.array([0.01, 0.02, 0.05])[np.arange(n) % 3]
    return start, goal, kmax


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problems", type=int, default=100)
    ap.add_argument("--grid", type=int, default=128)
    ap.add_argument("--budgets", type=int, nargs="+", default=[100, 1000])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--methods", nargs="+",
                    default=["eda-paper", "eda-improved", "grid", "random", "cma-es", "de"])
    ap.add_argument("--json", default=None)
    ap.add_argument("--save-reference", default=None, help="write J* and its eps to this .npz")
    ap.add_argument("--improved-100", type=int, nargs=3, default=None, metavar=("N", "G", "L"),
                    help="override (n_pop, n_gen, n_local) of eda-improved at budget 100")
    ap.add_argument("--improved-1000", type=int, nargs=3, default=None, metavar=("N", "G", "L"),
                    help="override (n_pop, n_gen, n_local) of eda-improved at budget 1000")
    args = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    from phjax import eda
    from phjax import objective as O

    start, goal, kmax = problems(args.problems, args.seed)
    n = args.problems
    S, Gl, K = jnp.asarray(start), jnp.asarray(goal), jnp.asarray(kmax)
    lo, hi = O.eps_bounds(S, Gl)
    lo, hi = np.asarray(lo), np.asarray(hi)

    @jax.jit
    def fit_many(s, g, k, eps):  # eps (n, m, 2) -> J (n, m)
        p = O.ObjectiveParams(0.008, 40.0, k[:, None])
        return O.candidate_fitness(s[:, None], g[:, None], eps, p)[0]

    @jax.jit
    def fit_one(s, g, k, eps):  # one problem, eps (m, 2) -> (J, raw best) (m,)
        p = O.ObjectiveParams(0.008, 40.0, k)
        ev = O.branch_objective(s, g, eps, p)
        return jnp.min(ev.J, -1), jnp.min(ev.raw, -1)

    def grid_eval(k_side, centre=None, half=None):
        u = (np.arange(k_side) + 0.5) / k_side if centre is None else np.linspace(-1, 1, k_side)
        if centre is None:
            e0 = lo[:, :1] + (hi[:, :1] - lo[:, :1]) * u[None]
        else:
            e0 = np.clip(centre[:, :1] + half[:, :1] * u[None], lo[:, :1], hi[:, :1])
        e1 = e0 if centre is None else np.clip(centre[:, 1:] + half[:, 1:] * u[None], lo[:, 1:],
                                               hi[:, 1:])
        E = np.stack(np.broadcast_arrays(e0[:, :, None], e1[:, None, :]), -1).reshape(n, -1, 2)
        out = []
        for c in range(0, E.shape[1], 4096):  # chunks keep memory small
            out.append(np.asarray(fit_many(S, Gl, K, jnp.asarray(E[:, c:c + 4096]))))
        J = np.concatenate(out, 1)
        i = np.argmin(J, 1)
        return E[np.arange(n), i], J[np.arange(n), i]

    t0 = time.perf_counter()
    x_ref, J_ref = grid_eval(args.grid)
    half = (hi - lo) / args.grid * 2
    for _ in range(2):
        x2, J2 = grid_eval(33, x_ref, half)
        better = J2 < J_ref
        x_ref, J_ref = np.where(better[:, None], x2, x_ref), np.where(better, J2, J_ref)
        half = half / 8
    t_ref = time.perf_counter() - t0
    ok = np.isfinite(J_ref)
    if args.save_reference:
        np.savez(args.save_reference, J=J_ref, x=x_ref)
    print(f"reference: {args.grid}^2 grid + 2 zooms, {t_ref:.1f} s; "
          f"{ok.sum()}/{n} problems feasible")

    results = {}

    def record(name, budget, J, evals, wall):
        gap = np.where(np.isfinite(J), (J - J_ref) / J_ref, np.inf)[ok]
        results[(name, budget)] = dict(
            median_gap=float(np.median(gap)), p90_gap=float(np.percentile(gap, 90)),
            feasible=float(np.mean(np.isfinite(J[ok]))), evals=int(evals), wall_s=wall,
        )
        r = results[(name, budget)]
        print(f"  {name:13s} B={budget:5d} evals={evals:5d} median gap {100 * r['median_gap']:8.4f}% "
              f"p90 {100 * r['p90_gap']:8.4f}% feasible {100 * r['feasible']:5.1f}%  ({wall:.1f} s)")

    sizes = {("eda-paper", 100): (10, 8, None), ("eda-paper", 1000): (30, 31, None),
             ("eda-improved", 100): IMPROVED_SIZES[100],
             ("eda-improved", 1000): IMPROVED_SIZES[1000]}
    for budget, ngl in ((100, args.improved_100), (1000, args.improved_1000)):
        if ngl is not None:
            sizes[("eda-improved", budget)] = tuple(ngl)
    key = jax.random.key(args.seed)
    for budget in args.budgets:
        print(f"budget {budget}:")
        for name in args.methods:
            t0 = time.perf_counter()
            if name.startswith("eda"):
                variant = name.split("-")[1]
                n_pop, n_gen, n_local = sizes.get((name, budget),
                                                  (10, max(1, (budget - 10) // 11), None))
                if eda.evals_per_run(n_pop, n_gen, variant, n_local) > budget:
                    raise ValueError(f"{name} sizes {(n_pop, n_gen, n_local)} exceed budget {budget}")

                def one(s, g, k, kk, variant=variant, n_pop=n_pop, n_gen=n_gen, n_local=n_local):
                    p = O.ObjectiveParams(0.008, 40.0, k)
                    lo1, hi1 = O.eps_bounds(s, g)
                    r = eda.minimize(O.fitness_function(s, g, p), lo1, hi1, kk, n_pop=n_pop,
                                     n_gen=n_gen, vaccine=O.boundary_vaccine(s, g, p, lo1, hi1),
                                     variant=variant, n_local=n_local)
                    return r.f, r.n_evals

                J, ev = jax.jit(jax.vmap(one))(S, Gl, K, jax.random.split(key, n))
                J, evals = np.asarray(J), int(np.max(ev))
            elif name == "grid":
                k_side = int(math.isqrt(budget))
                _, J = grid_eval(k_side)
                evals = k_side * k_side
            elif name == "random":
                rng = np.random.default_rng(args.seed + 1)
                E = lo[:, None] + (hi - lo)[:, None] * rng.uniform(size=(n, budget, 2))
                J = np.min(np.asarray(fit_many(S, Gl, K, jnp.asarray(E))), 1)
                evals = budget
            elif name == "cma-es":
                import cma

                J = np.full(n, np.inf)
                for i in range(n):
                    def f(x, i=i):
                        eps = lo[i] + (hi[i] - lo[i]) * np.asarray(x)
                        Jc, raw = (np.asarray(a) for a in fit_one(S[i], Gl[i], K[i], jnp.asarray(eps)))
                        return np.where(np.isfinite(Jc), Jc, 1e6 + np.minimum(raw, 1e6)), Jc
                    es = cma.CMAEvolutionStrategy([0.5, 0.5], 0.3, {
                        "bounds": [0, 1], "maxfevals": budget, "verbose": -9, "seed": i + 1,
                        "popsize": 6 if budget <= 100 else 10})
                    used = 0
                    while not es.stop() and used < budget:
                        X = es.ask()
                        X = X[: budget - used]
                        pen, Jc = f(np.asarray(X))
                        used += len(X)
                        J[i] = min(J[i], float(np.min(Jc)))
                        if len(X) == es.popsize:
                            es.tell(X, list(pen))
                        else:
                            break
                evals = budget
            elif name == "de":
                from scipy.optimize import differential_evolution

                popsize = 5 if budget <= 100 else 10
                maxiter = budget // (popsize * 2) - 1
                J = np.full(n, np.inf)
                for i in range(n):
                    def f(X, i=i):
                        X = np.atleast_2d(np.asarray(X).T)
                        Jc, raw = (np.asarray(a) for a in fit_one(S[i], Gl[i], K[i], jnp.asarray(X)))
                        return np.where(np.isfinite(Jc), Jc, 1e6 + np.minimum(raw, 1e6))
                    r = differential_evolution(f, list(zip(lo[i], hi[i])), popsize=popsize,
                                               maxiter=maxiter, polish=False, vectorized=True,
                                               seed=i + 1, tol=0, atol=0, init="latinhypercube")
                    J[i] = r.fun if r.fun < 1e6 else np.inf
                evals = popsize * 2 * (maxiter + 1)
            else:
                raise ValueError(f"unknown method {name!r}")
            record(name, budget, np.asarray(J), evals, time.perf_counter() - t0)

    print("\n| method | budget | evals | median gap | p90 gap | feasible |")
    print("|---|---:|---:|---:|---:|---:|")
    for (name, budget), r in results.items():
        print(f"| {name} | {budget} | {r['evals']} | {100 * r['median_gap']:.4f}% | "
              f"{100 * r['p90_gap']:.4f}% | {100 * r['feasible']:.0f}% |")
    out = {f"{k[0]}@{k[1]}": v for k, v in results.items()}
    out["_reference"] = dict(grid=args.grid, problems=n, feasible_problems=int(ok.sum()), wall_s=t_ref)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return out


if __name__ == "__main__":
    main()
