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
  :mod:`phjax.eda`), ``(N, G, n_local)`` from ``IMPROVED_SIZES``: ``(2, 12, 6)`` -> 98,
  ``(10, 49, 10)`` -> 990 evaluations (``(2, 12, 6)`` chosen on the ``--seeds 1 2`` problems
  over three EDA key streams, ``(10, 49, 10)`` on ``--seed 1``; the table in ``docs/eda.md`` is
  on the held-out ``--seeds 0 3`` problems).  ``--improved-100 N G L`` /
  ``--improved-1000 N G L`` override them (a setting over the budget is refused).
* ``grid``: the best of a ``k x k`` grid, ``k = floor(sqrt(B))``.
* ``random``: the best of ``B`` uniform samples.
* ``cma-es``: ``cma`` (pycma), sigma0 = 0.3 of the box, infeasible -> 1e6 + J of the best branch.
* ``de``: ``scipy.optimize.differential_evolution`` (vectorised, no polish), popsize x D x
  (maxiter + 1) = B.

Reported per method and budget, over the problems whose J* is finite: the median and 90th
percentile of the relative gap ``(J - J*) / J*`` (an infeasible answer counts as an infinite gap)
and the feasibility rate.  Usage: ``python benchmarks/baselines.py [--problems 100] [--grid 128]
[--seed 0]`` (float64; ``--seed`` draws another problem set and the EDA keys).  ``--json OUT``
writes the EDA's figures as rows for ``benchmarks/run_all.py`` (each against differential evolution
at the same budget), ``--detail-json PATH`` the table data (full-precision gaps; per seed under
``_per_seed``, every problem's gap under ``_gaps``, the key streams under ``_streams``),
``--save-reference PATH.npz`` the reference optimum.  ``--eda-streams K`` also runs eda-improved
with ``K - 1`` further key streams, ``jax.random.key(1000 k + seed)`` (the table's stream is
``jax.random.key(seed)``), and prints each stream's figures and the pooled ones: the EDA's
key-stream noise beside the table (docs/eda.md).

Paired statistics (``--seeds 0 3`` pools the problem sets of several seeds and prints them;
``--paired`` prints them for one seed): for each method against eda-improved at the same budget,
on the same problems, the share of problems where the method is better / worse (ties within
``TIE = 1e-9`` relative) and bootstrap 95% intervals (2000 resamples of the problems, paired) of
the differences method - eda-improved of the median gap, the p90 gap and the feasibility rate;
an interval that contains 0 is a difference within the noise of the problem draw.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

# (n_pop, n_gen, n_local) of eda-improved per budget: n_pop + n_gen (n_pop + n_local) <= budget
IMPROVED_SIZES = {100: (2, 12, 6), 1000: (10, 49, 10)}
METHODS = ["eda-paper", "eda-improved", "grid", "random", "cma-es", "de"]
TIE = 1e-9  # paired comparisons: relative gaps closer than this are a tie
INF_GAP = 1e9  # an infeasible answer's gap in the bootstrap (ranks above every finite gap)
_EDA_RUNS = {}  # (variant, n_pop, n_gen, n_local) -> the jitted, vmapped run (one compile per size)


def problems(n, seed=0):
    rng = np.random.default_rng(seed)
    d = rng.uniform(200, 1000, n)
    bearing = rng.uniform(-np.pi, np.pi, n)
    start = np.c_[np.zeros((n, 2)), rng.uniform(-np.pi, np.pi, n)]
    goal = np.c_[d * np.cos(bearing), d * np.sin(bearing), rng.uniform(-np.pi, np.pi, n)]
    kmax = np.array([0.01, 0.02, 0.05])[np.arange(n) % 3]
    return start, goal, kmax


class Suite:
    """One problem set (``problems(n, seed)``) with its jitted objectives, the reference optimum
    and :meth:`run` for each method; ``benchmarks/baselines.py`` loops over seeds with it."""

    def __init__(self, n, seed=0, grid=128):
        import jax

        jax.config.update("jax_enable_x64", True)
        import jax.numpy as jnp

        from phjax import objective as O

        self.jax, self.jnp, self.O = jax, jnp, O
        self.n, self.seed = n, seed
        start, goal, kmax = problems(n, seed)
        self.S, self.Gl, self.K = jnp.asarray(start), jnp.asarray(goal), jnp.asarray(kmax)
        lo, hi = O.eps_bounds(self.S, self.Gl)
        self.lo, self.hi = np.asarray(lo), np.asarray(hi)

        @jax.jit
        def fit_many(s, g, k, eps):  # eps (n, m, 2) -> J (n, m)
            p = O.ObjectiveParams(0.008, 40.0, k[:, None])
            return O.candidate_fitness(s[:, None], g[:, None], eps, p)[0]

        @jax.jit
        def fit_one(s, g, k, eps):  # one problem, eps (m, 2) -> (J, raw best) (m,)
            p = O.ObjectiveParams(0.008, 40.0, k)
            ev = O.branch_objective(s, g, eps, p)
            return jnp.min(ev.J, -1), jnp.min(ev.raw, -1)

        self.fit_many, self.fit_one = fit_many, fit_one
        t0 = time.perf_counter()
        x_ref, J_ref = self.grid_eval(grid)
        half = (self.hi - self.lo) / grid * 2
        for _ in range(2):
            x2, J2 = self.grid_eval(33, x_ref, half)
            better = J2 < J_ref
            x_ref, J_ref = np.where(better[:, None], x2, x_ref), np.where(better, J2, J_ref)
            half = half / 8
        self.t_ref = time.perf_counter() - t0
        self.x_ref, self.J_ref = x_ref, J_ref
        self.ok = np.isfinite(J_ref)

    def grid_eval(self, k_side, centre=None, half=None):
        lo, hi, n = self.lo, self.hi, self.n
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
            out.append(np.asarray(self.fit_many(self.S, self.Gl, self.K,
                                                self.jnp.asarray(E[:, c:c + 4096]))))
        J = np.concatenate(out, 1)
        i = np.argmin(J, 1)
        return E[np.arange(n), i], J[np.arange(n), i]

    def gaps(self, J):
        """Relative gaps ``(J - J*) / J*`` over the problems with a finite J* (inf: infeasible)."""
        with np.errstate(invalid="ignore"):
            return np.where(np.isfinite(J), (J - self.J_ref) / self.J_ref, np.inf)[self.ok]

    def run(self, name, budget, sizes=None, key=None):
        """``(J (n,), evals)`` of ``name`` at ``budget``; ``sizes`` = (N, G, n_local) of an EDA."""
        jax, jnp, O = self.jax, self.jnp, self.O
        from phjax import eda

        n, lo, hi = self.n, self.lo, self.hi
        S, Gl, K = self.S, self.Gl, self.K
        if name.startswith("eda"):
            variant = name.split("-")[1]
            n_pop, n_gen, n_local = sizes or (10, max(1, (budget - 10) // 11), None)
            if eda.evals_per_run(n_pop, n_gen, variant, n_local) > budget:
                raise ValueError(f"{name} sizes {(n_pop, n_gen, n_local)} exceed budget {budget}")
            key = jax.random.key(self.seed) if key is None else key
            size = (variant, n_pop, n_gen, n_local)
            if size not in _EDA_RUNS:

                def one(s, g, k, kk):
                    p = O.ObjectiveParams(0.008, 40.0, k)
                    improved = variant == "improved"  # as phjax.plan
                    problem = O.planning_problem(s, g, p, graded=improved, projection=improved)
                    r = eda.minimize(kk, problem, eda.make(variant, n_pop=n_pop, n_gen=n_gen, n_local=n_local))
                    return r.f, r.n_evals

                _EDA_RUNS[size] = jax.jit(jax.vmap(one))
            J, ev = _EDA_RUNS[size](S, Gl, K, jax.random.split(key, n))
            return np.asarray(J), int(np.max(ev))
        if name == "grid":
            k_side = int(math.isqrt(budget))
            return self.grid_eval(k_side)[1], k_side * k_side
        if name == "random":
            rng = np.random.default_rng(self.seed + 1)
            E = lo[:, None] + (hi - lo)[:, None] * rng.uniform(size=(n, budget, 2))
            return np.min(np.asarray(self.fit_many(S, Gl, K, jnp.asarray(E))), 1), budget
        if name == "cma-es":
            import cma

            J = np.full(n, np.inf)
            for i in range(n):
                def f(x, i=i):
                    eps = lo[i] + (hi[i] - lo[i]) * np.asarray(x)
                    Jc, raw = (np.asarray(a) for a in self.fit_one(S[i], Gl[i], K[i], jnp.asarray(eps)))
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
            return J, budget
        if name == "de":
            import warnings

            from scipy.optimize import differential_evolution

            popsize = 5 if budget <= 100 else 10
            maxiter = budget // (popsize * 2) - 1
            J = np.full(n, np.inf)
            for i in range(n):
                def f(X, i=i):
                    X = np.atleast_2d(np.asarray(X).T)
                    Jc, raw = (np.asarray(a) for a in self.fit_one(S[i], Gl[i], K[i], jnp.asarray(X)))
                    return np.where(np.isfinite(Jc), Jc, 1e6 + np.minimum(raw, 1e6))
                with warnings.catch_warnings():  # vectorized -> updating="deferred", as intended
                    warnings.simplefilter("ignore", UserWarning)
                    r = differential_evolution(f, list(zip(lo[i], hi[i])), popsize=popsize,
                                               maxiter=maxiter, polish=False, vectorized=True,
                                               seed=i + 1, tol=0, atol=0, init="latinhypercube")
                J[i] = r.fun if r.fun < 1e6 else np.inf
            return J, popsize * 2 * (maxiter + 1)
        raise ValueError(f"unknown method {name!r}")


def summary(gap):
    """Median and 90th percentile of the gaps (inf = infeasible) and the feasibility rate."""
    return dict(median_gap=float(np.median(gap)), p90_gap=float(np.percentile(gap, 90)),
                feasible=float(np.mean(np.isfinite(gap))))


def paired(gap_b, gap_e, n_boot=2000, seed=0):
    """Paired comparison of a baseline's gaps ``gap_b`` with eda-improved's ``gap_e`` (same
    problems): the share of problems where the baseline is better / worse (by more than
    ``TIE``, relative), and bootstrap 95% intervals (problems resampled with replacement, the
    same resample for both) of the differences baseline - eda of the median, the p90 and the
    feasibility rate (negative: the baseline is better on that statistic)."""
    b = np.where(np.isfinite(gap_b), gap_b, INF_GAP)
    e = np.where(np.isfinite(gap_e), gap_e, INF_GAP)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(b), size=(n_boot, len(b)))
    out = dict(n=int(len(b)), better=float(np.mean(b < e - TIE)), worse=float(np.mean(b > e + TIE)))
    for stat, fn in (("median", lambda a: np.median(a, -1)),
                     ("p90", lambda a: np.percentile(a, 90, axis=-1)),
                     ("feasible", lambda a: np.mean(a < INF_GAP, -1))):
        d = fn(b[idx]) - fn(e[idx])
        out[f"d_{stat}"] = float(fn(b) - fn(e))
        out[f"d_{stat}_ci"] = [float(np.percentile(d, 2.5)), float(np.percentile(d, 97.5))]
    return out  # d_median, d_p90 < 0: the method is better; d_feasible > 0: the method is better


def _pct(v):
    return f"{100 * v:.3g}%" if abs(v) < INF_GAP / 10 else ("+inf" if v > 0 else "-inf")


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problems", type=int, default=100)
    ap.add_argument("--grid", type=int, default=128)
    ap.add_argument("--budgets", type=int, nargs="+", default=[100, 1000])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seeds", type=int, nargs="+", default=None,
                    help="pool the problem sets of these seeds (each --problems problems; "
                         "overrides --seed) and print the paired statistics")
    ap.add_argument("--paired", action="store_true",
                    help="print the paired statistics of each method against eda-improved")
    ap.add_argument("--methods", nargs="+", default=METHODS)
    ap.add_argument("--json", default=None, metavar="OUT", help="write the EDA's figures as a list of rows to OUT")
    ap.add_argument("--detail-json", default=None, metavar="PATH", help="write the full table data to PATH")
    ap.add_argument("--save-reference", default=None,
                    help="write J* and its eps to this .npz (the seeds' problems concatenated)")
    ap.add_argument("--improved-100", type=int, nargs=3, default=None, metavar=("N", "G", "L"),
                    help="override (n_pop, n_gen, n_local) of eda-improved at budget 100")
    ap.add_argument("--improved-1000", type=int, nargs=3, default=None, metavar=("N", "G", "L"),
                    help="override (n_pop, n_gen, n_local) of eda-improved at budget 1000")
    ap.add_argument("--eda-streams", type=int, default=1, metavar="K",
                    help="also run eda-improved with K - 1 further key streams, jax.random.key(1000 k + seed) "
                         "for k = 1 ... K - 1 (stream 0 is the table's, jax.random.key(seed)), and print each")
    args = ap.parse_args(argv)
    seeds = args.seeds if args.seeds is not None else [args.seed]

    sizes = {("eda-paper", 100): (10, 8, None), ("eda-paper", 1000): (30, 31, None),
             ("eda-improved", 100): IMPROVED_SIZES[100],
             ("eda-improved", 1000): IMPROVED_SIZES[1000]}
    for budget, ngl in ((100, args.improved_100), (1000, args.improved_1000)):
        if ngl is not None:
            sizes[("eda-improved", budget)] = tuple(ngl)

    gaps, evals, walls, refs, streams = {}, {}, {}, [], {}
    n_ok, t_ref, ok_per_seed = 0, 0.0, []
    for seed in seeds:
        suite = Suite(args.problems, seed, args.grid)
        refs.append((suite.J_ref, suite.x_ref))
        n_ok += int(suite.ok.sum())
        ok_per_seed.append(int(suite.ok.sum()))
        t_ref += suite.t_ref
        print(f"seed {seed} reference: {args.grid}^2 grid + 2 zooms, {suite.t_ref:.1f} s; "
              f"{suite.ok.sum()}/{args.problems} problems feasible")
        for budget in args.budgets:
            print(f"budget {budget}:")
            for name in args.methods:
                t0 = time.perf_counter()
                J, ev = suite.run(name, budget, sizes.get((name, budget)))
                wall = time.perf_counter() - t0
                g = suite.gaps(J)
                gaps.setdefault((name, budget), []).append(g)
                evals[(name, budget)] = max(evals.get((name, budget), 0), ev)
                walls[(name, budget)] = walls.get((name, budget), 0.0) + wall
                r = summary(g)
                print(f"  {name:13s} B={budget:5d} evals={ev:5d} median gap "
                      f"{100 * r['median_gap']:8.4f}% p90 {100 * r['p90_gap']:8.4f}% "
                      f"feasible {100 * r['feasible']:5.1f}%  ({wall:.1f} s)")
            if args.eda_streams > 1 and "eda-improved" in args.methods:
                runs = streams.setdefault(budget, [[] for _ in range(args.eda_streams)])
                runs[0].append(gaps[("eda-improved", budget)][-1])
                for k in range(1, args.eda_streams):
                    J, _ = suite.run("eda-improved", budget, sizes[("eda-improved", budget)],
                                     key=suite.jax.random.key(1000 * k + seed))
                    runs[k].append(suite.gaps(J))
                    r = summary(runs[k][-1])
                    print(f"  eda-improved B={budget:5d} key stream {k} (key {1000 * k + seed}): median gap "
                          f"{100 * r['median_gap']:8.4f}% p90 {100 * r['p90_gap']:8.4f}% "
                          f"feasible {100 * r['feasible']:5.1f}%")
    if args.save_reference:
        np.savez(args.save_reference, J=np.concatenate([r[0] for r in refs]),
                 x=np.concatenate([r[1] for r in refs]))

    results = {}
    for key, gl in gaps.items():
        g = np.concatenate(gl)
        results[key] = dict(summary(g), evals=evals[key], wall_s=walls[key])
    label = f"seed{'s' if len(seeds) > 1 else ''} {' '.join(map(str, seeds))}"
    print(f"\n{label}, {n_ok} feasible problems:")
    print("| method | budget | evals | median gap | p90 gap | feasible |")
    print("|---|---:|---:|---:|---:|---:|")
    for (name, budget), r in results.items():
        print(f"| {name} | {budget} | {r['evals']} | {100 * r['median_gap']:.4f}% | "
              f"{100 * r['p90_gap']:.4f}% | {100 * r['feasible']:.1f}% |")

    pairs = {}
    if args.paired or len(seeds) > 1:
        for budget in args.budgets:
            if ("eda-improved", budget) not in gaps:
                continue
            e = np.concatenate(gaps[("eda-improved", budget)])
            for name in args.methods:
                if name == "eda-improved":
                    continue
                pairs[(name, budget)] = paired(np.concatenate(gaps[(name, budget)]), e)
        if pairs:
            print(f"\npaired against eda-improved ({label}; difference = method - eda-improved, "
                  f"bootstrap 95% CI over problems; better/worse: share of problems, ties "
                  f"within {TIE:g} relative)")
            print("| method | budget | better | worse | d median [95% CI] | d p90 [95% CI] | "
                  "d feasible [95% CI] |")
            print("|---|---:|---:|---:|---|---|---|")
            for (name, budget), p in pairs.items():
                cells = []
                for stat in ("median", "p90", "feasible"):
                    lo_, hi_ = p[f"d_{stat}_ci"]
                    if stat == "feasible":
                        cells.append(f"{100 * p['d_' + stat]:+.1f} [{100 * lo_:+.1f}, {100 * hi_:+.1f}] pp")
                    else:
                        cells.append(f"{_pct(p['d_' + stat])} [{_pct(lo_)}, {_pct(hi_)}]")
                print(f"| {name} | {budget} | {100 * p['better']:.0f}% | {100 * p['worse']:.0f}% | "
                      + " | ".join(cells) + " |")

    stream_stats = {}
    for budget, runs in streams.items():
        per = [summary(np.concatenate(r)) for r in runs]
        pooled = summary(np.concatenate([g for r in runs for g in r]))
        stream_stats[f"eda-improved@{budget}"] = dict(streams=per, pooled=pooled)
        print(f"\neda-improved at {budget}, {len(runs)} key streams ({label}): median / p90 / feasible "
              + "; ".join(f"{100 * r['median_gap']:.4f}% / {100 * r['p90_gap']:.4f}% / {100 * r['feasible']:.1f}%"
                          for r in per)
              + f"; pooled {100 * pooled['median_gap']:.4f}% / {100 * pooled['p90_gap']:.4f}% / "
                f"{100 * pooled['feasible']:.1f}%")

    out = {f"{k[0]}@{k[1]}": v for k, v in results.items()}
    out.update({f"paired:{k[0]}@{k[1]}": v for k, v in pairs.items()})
    out["_reference"] = dict(grid=args.grid, problems=args.problems * len(seeds), seeds=seeds,
                             feasible_problems=n_ok, feasible_per_seed=ok_per_seed, wall_s=t_ref)
    out["_per_seed"] = {f"{k[0]}@{k[1]}": [summary(g) for g in gl] for k, gl in gaps.items()}
    out["_streams"] = stream_stats
    out["_gaps"] = {f"{k[0]}@{k[1]}": np.concatenate(v).tolist() for k, v in gaps.items()}
    if args.detail_json:
        with open(args.detail_json, "w") as fh:
            json.dump(out, fh, indent=2)
    if args.json:
        rows = []
        for (name, budget), r in results.items():
            if not name.startswith("eda-"):
                continue
            de = results.get(("de", budget))
            for stat, label, unit in (("median_gap", "median gap", "%"), ("p90_gap", "p90 gap", "%"),
                                      ("feasible", "feasible", "%")):
                rows.append(dict(
                    what=f"{name}, {budget} evaluations: {label} ({n_ok} problems)",
                    value=100 * r[stat], unit=unit, baseline=None if de is None else 100 * de[stat],
                    baseline_what=None if de is None else f"scipy differential evolution at {budget} evaluations"))
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)  # an infinite gap is Infinity
    return out


if __name__ == "__main__":
    main()
