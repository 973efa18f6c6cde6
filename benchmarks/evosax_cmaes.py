"""evosax's CMA-ES on phjax's planning problem, through the problem interface, against the EDA.

Another optimiser drives a :class:`phjax.eda.Problem` with its own ask/tell loop: it asks for
candidates, :meth:`phjax.eda.Problem.evaluate` returns ``(f, v)`` (the objective J, ``+inf`` where
infeasible, and the relative curvature excess ``v``), and it is told a penalised fitness
``f`` where feasible, ``PENALTY + v`` elsewhere.  Nothing of phjax's optimiser is used.

Problems: the paper's simulation 1 (``(0, 0, 30 deg)`` to ``(200, 500, 225 deg)``,
``kappa_max = 0.02``) and ``--problems`` random ones (``benchmarks/baselines.py``'s
``problems(n, seed)``: goal at 200-1000 m, ``kappa_max`` cycling 0.01, 0.02, 0.05), each
:func:`phjax.objective.planning_problem` (the paper's box ``[d/15, 2d/3]^2``, J = 0.008 s + 40 E).
Reference J*: the best of a ``--grid`` x ``--grid`` grid and two 33 x 33 zoom grids, evaluated
through the same ``Problem.evaluate``.  Methods at each budget (evaluations per run):

* ``eda-improved``: :func:`phjax.eda.minimize`, ``variant="improved"`` with the sizes of
  ``baselines.IMPROVED_SIZES`` (98 and 990 evaluations), graded fitness and projection, as
  :func:`phjax.plan`.
* ``evosax-cma-es``: ``evosax.algorithms.CMA_ES`` on the unit square mapped onto the box
  (candidates clipped to it), population 6 (16 generations = 96 evaluations) or 10 (99 = 990),
  initial mean the box centre, ``std_init`` 0.3.

Each is one jitted, vmapped call over the problems and ``--streams`` key streams (the seeds
``seed, seed + 1, ...``); reported: median and p90 of the relative gap (J - J*) / J* over all
(problem, stream) runs (an infeasible result is an infinite gap), the feasible share, and the
gap on simulation 1 (median over the streams).  Usage::

    pip install evosax   # or phjax[bench]
    python benchmarks/evosax_cmaes.py [--problems 20] [--streams 3] [--budgets 100 1000] [--json OUT]

(float64; ``--json`` writes the table with full-precision gaps).  :func:`cmaes_minimize` is the
adapter; ``tests/test_evosax_example.py`` runs it.
"""

from __future__ import annotations

import argparse
import functools
import math
import time

import _json_out
import numpy as np

PENALTY = 1e6  # fitness of an infeasible candidate: PENALTY + its violation
CMAES_SIZES = {100: (6, 16), 1000: (10, 99)}  # (population, generations) per budget
SIM1 = ([0.0, 0.0, math.pi / 6], [200.0, 500.0, 5 * math.pi / 4], 0.02)


def cmaes_minimize(key, problem, population_size: int, n_gen: int, std_init: float = 0.3):
    """Minimise ``problem`` (a :class:`phjax.eda.Problem`) with evosax's CMA-ES; traceable.

    The search space is the unit cube, mapped affinely onto the problem's box; each generation
    asks ``population_size`` candidates, clips them to the box, evaluates them with
    :meth:`~phjax.eda.Problem.evaluate` and tells ``f`` (feasible) or ``PENALTY + v``.

    Returns:
      ``(x_best (D,), f_best ())``: the best feasible candidate seen (``f_best = inf`` if none).
    """
    import jax

    # evosax mixes dtypes implicitly; phjax's tests run with strict promotion
    with jax.numpy_dtype_promotion("standard"):
        return _cmaes_minimize(key, problem, population_size, n_gen, std_init)


def _cmaes_minimize(key, problem, population_size, n_gen, std_init):
    import jax
    import jax.numpy as jnp
    from evosax.algorithms import CMA_ES

    dim, dtype = problem.dim, problem.dtype
    es = CMA_ES(population_size=population_size, solution=jnp.zeros(dim, dtype))
    params = es.default_params.replace(std_init=std_init)
    key_init, key_run = jax.random.split(key)
    state = es.init(key_init, jnp.full(dim, 0.5, dtype), params)
    span = problem.upper - problem.lower

    def generation(carry, key):
        state, x_best, f_best = carry
        key_ask, key_tell = jax.random.split(key)
        u, state = es.ask(key_ask, state, params)
        u = jnp.clip(u, 0.0, 1.0)
        x = problem.lower + u * span
        f, v = problem.evaluate(x)
        state, _ = es.tell(key_tell, u, jnp.where(jnp.isfinite(f), f, PENALTY + jnp.minimum(v, PENALTY)), state, params)
        i = jnp.argmin(f)
        better = f[i] < f_best
        return (state, jnp.where(better, x[i], x_best), jnp.where(better, f[i], f_best)), None

    init = (state, jnp.full(dim, jnp.nan, dtype), jnp.asarray(jnp.inf, dtype))
    (_, x_best, f_best), _ = jax.lax.scan(generation, init, jax.random.split(key_run, n_gen))
    return x_best, f_best


def _problem_set(n, seed):
    import baselines

    start, goal, kmax = baselines.problems(n, seed)
    s, g, k = SIM1
    return (np.vstack([s, start]), np.vstack([g, goal]), np.concatenate([[k], kmax]))


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problems", type=int, default=20, help="random problems besides simulation 1")
    ap.add_argument("--seed", type=int, default=0, help="problem set (baselines.problems) and first key stream")
    ap.add_argument("--streams", type=int, default=3, help="key streams per method")
    ap.add_argument("--budgets", type=int, nargs="+", default=[100, 1000], choices=sorted(CMAES_SIZES))
    ap.add_argument("--grid", type=int, default=128)
    _json_out.add_json_argument(ap, "the table (full-precision gaps) and the reference's problem counts")
    args = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    import baselines
    import jax.numpy as jnp

    from phjax import eda
    from phjax import objective as O

    S, G, K = (jnp.asarray(a) for a in _problem_set(args.problems, args.seed))
    n = S.shape[0]

    def problem(s, g, k, projection=False):
        return O.planning_problem(s, g, O.ObjectiveParams(0.008, 40.0, k), graded=True,
                                  vaccine=projection, projection=projection)

    @functools.partial(jax.jit, static_argnames="side")
    def grid_best(s, g, k, lo, hi, side):  # best of a side x side grid on [lo, hi] per problem
        def one(s, g, k, lo, hi):
            u = jnp.linspace(0.0, 1.0, side)
            e = jnp.stack(jnp.meshgrid(u, u, indexing="ij"), -1).reshape(-1, 2)
            x = lo + e * (hi - lo)
            f, _ = problem(s, g, k).evaluate(x)
            return x[jnp.argmin(f)], jnp.min(f)

        return jax.vmap(one)(s, g, k, lo, hi)

    t0 = time.perf_counter()
    lo, hi = jax.vmap(lambda s, g, k: (problem(s, g, k).lower, problem(s, g, k).upper))(S, G, K)
    x_ref, J_ref = grid_best(S, G, K, lo, hi, args.grid)
    half = (hi - lo) * 2 / args.grid
    for _ in range(2):
        x2, J2 = grid_best(S, G, K, jnp.maximum(x_ref - half, lo), jnp.minimum(x_ref + half, hi), 33)
        x_ref, J_ref = jnp.where((J2 < J_ref)[:, None], x2, x_ref), jnp.minimum(J2, J_ref)
        half = half / 8
    J_ref = np.asarray(J_ref)
    print(f"reference J*: {n} problems, {int(np.isfinite(J_ref).sum())} feasible, "
          f"{time.perf_counter() - t0:.1f} s; simulation 1 J* = {J_ref[0]:.6f}")

    def run_eda(s, g, k, key, sizes):
        n_pop, n_gen, n_local = sizes
        r = eda.minimize(key, problem(s, g, k, projection=True),
                         eda.make("improved", n_pop=n_pop, n_gen=n_gen, n_local=n_local))
        return r.f

    def run_cmaes(s, g, k, key, sizes):
        return cmaes_minimize(key, problem(s, g, k), *sizes)[1]

    ok = np.isfinite(J_ref)
    rows = {}
    for budget in args.budgets:
        methods = {
            "eda-improved": (run_eda, baselines.IMPROVED_SIZES[budget],
                             eda.evals_per_run(*baselines.IMPROVED_SIZES[budget][:2], "improved",
                                               baselines.IMPROVED_SIZES[budget][2])),
            "evosax-cma-es": (run_cmaes, CMAES_SIZES[budget], math.prod(CMAES_SIZES[budget])),
        }
        for name, (fn, sizes, evals) in methods.items():
            keys = jnp.stack([jax.random.split(jax.random.key(args.seed + i), n) for i in range(args.streams)])
            run = jax.jit(jax.vmap(jax.vmap(lambda s, g, k, kk, fn=fn, sizes=sizes: fn(s, g, k, kk, sizes)),
                                   in_axes=(None, None, None, 0)))
            t0 = time.perf_counter()
            J = np.asarray(run(S, G, K, keys))  # (streams, n)
            wall = time.perf_counter() - t0
            with np.errstate(invalid="ignore"):
                gap = np.where(np.isfinite(J), (J - J_ref) / J_ref, np.inf)[:, ok]
            rows[(name, budget)] = dict(
                evals=evals, median_gap=float(np.median(gap)), p90_gap=float(np.percentile(gap, 90)),
                feasible=float(np.mean(np.isfinite(gap))), sim1_gap=float(np.median(gap[:, 0])), wall_s=wall)
    print(f"\n{int(ok.sum())} problems with a finite J* (simulation 1 + {args.problems} random, seed {args.seed}), "
          f"{args.streams} key streams each:")
    print("| method | budget | evals | median gap | p90 gap | feasible | simulation 1 gap | wall (s, with compile) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for (name, budget), r in rows.items():
        print(f"| {name} | {budget} | {r['evals']} | {100 * r['median_gap']:.4f}% | {100 * r['p90_gap']:.4f}% | "
              f"{100 * r['feasible']:.1f}% | {100 * r['sim1_gap']:.4f}% | {r['wall_s']:.1f} |")
    out = {f"{k[0]}@{k[1]}": v for k, v in rows.items()}
    _json_out.write_json(args.json, dict(out, _reference=dict(
        problems=n, feasible=int(ok.sum()), random_problems=args.problems, seed=args.seed, streams=args.streams)))
    return out


if __name__ == "__main__":
    main()
