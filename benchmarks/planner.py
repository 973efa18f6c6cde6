"""Benchmark: warm latency of one ``phjax.plan`` (N = 10, G = 10) and batched throughput.

Baseline, in the same run: a straightforward implementation of the same algorithm, a Python loop
over generations and candidates that scores each candidate with one call of the jit-compiled
:func:`phjax.objective.candidate_fitness` on a single ``eps`` (the "per-candidate Python loop").
It uses numpy for the EDA operators (the same operators, same budget: 120 evaluations), so its
cost is dominated by the 120 dispatches of the compiled objective per plan.

Second baseline, in the same run (skip with ``--no-sampled``): the same planner with the maximum
curvature of before the certified search, a sampled search that can miss narrow peaks
(``benchmarks/_sampled_max.py``), and the full fitness; the ratios say what certification costs.
The two planners' compiled programs alternate in rounds in one process (a shared machine drifts
by more than they differ).

Reported: compile time, warm single-plan latency (median, p10 and p90 of ``--repeat`` calls with fresh keys,
made before the timed calls: creating a key is a dispatch of its own, ~33 us),
the throughput of ``--batch`` problems planned in one call (median of ``--batch-repeat`` calls),
the baseline's per-plan time
(median over ``--baseline-plans`` plans) and the ratios.  float32 unless ``--x64``.
Usage: ``python benchmarks/planner.py [--batch 10000] [--repeat 300] [--x64] [--json OUT]``
(``--json`` writes the figures as rows for ``benchmarks/run_all.py``).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np


def baseline_plan(start, goal, kmax, rng, fit1, n_pop=10, n_gen=10, n_int=10):
    """The paper's loop written plainly: numpy operators, one compiled objective call per candidate."""
    d = float(np.hypot(goal[0] - start[0], goal[1] - start[1]))
    lo, hi = np.full(2, d / 15), np.full(2, 2 * d / 3)

    def f(e):
        return float(fit1(start, goal, np.asarray(e, start.dtype), kmax))

    r = rng.uniform(1e-3, 1 - 1e-3, 2)
    X = []
    for _ in range(n_pop):
        r = 3.6 * r * (1 - r)
        X.append(lo + (hi - lo) * r)
    X = np.array(X)
    F = np.array([f(x) for x in X])
    for _ in range(n_gen):
        elite = X[np.argsort(F)[: max(1, int(np.ceil(n_pop / 3)))]]
        k = np.clip(((elite - lo) / (hi - lo) * n_int).astype(int), 0, n_int - 1)
        new = np.empty_like(X)
        for j in range(2):
            p = np.bincount(k[:, j], minlength=n_int) / len(k)
            kk = rng.choice(n_int, size=n_pop, p=p)
            new[:, j] = lo[j] + (kk + rng.uniform(size=n_pop)) * (hi[j] - lo[j]) / n_int
        Fn = np.array([f(x) for x in new])
        b = np.argmin(F)
        if F[b] < Fn.min():
            w = np.argmax(Fn)
            new[w], Fn[w] = X[b], F[b]
        X, F = new, Fn
        b = np.argmin(F)
        xp = np.clip(X[b] + rng.normal(size=2) * 0.1 * (hi - lo), lo, hi)
        fp = f(xp)
        if fp < F[b]:
            w = np.argmax(F)
            X[w], F[w] = xp, fp
    return X[np.argmin(F)], F.min()


def _time_planner(phjax, start, goal, S, G, K, args):
    """(compile s, warm single-plan times, batch compile s, batch times, last batched result)."""
    import jax

    t0 = time.perf_counter()
    phjax.plan(start, goal, 0.02, jax.random.key(0)).J.block_until_ready()
    t_compile = time.perf_counter() - t0
    times = []
    keys = [jax.block_until_ready(jax.random.key(i + 1)) for i in range(args.repeat)]  # made before timing
    for k in keys:
        t0 = time.perf_counter()
        phjax.plan(start, goal, 0.02, k).J.block_until_ready()
        times.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    phjax.plan(S, G, K, jax.random.key(0)).J.block_until_ready()
    t_bcompile = time.perf_counter() - t0
    bts = []
    for r in range(args.batch_repeat):  # one batched call is long; on a shared VM it varies 1.5-2x
        key_b = jax.block_until_ready(jax.random.key(r + 1))
        t0 = time.perf_counter()
        rb = phjax.plan(S, G, K, key_b)
        rb.J.block_until_ready()
        bts.append(time.perf_counter() - t0)
    return t_compile, times, t_bcompile, bts, rb


def _compiled_plans(phjax, problems):
    """The compiled programs ``phjax.plan`` runs for each ``(start, goal, kappa_max)`` problem,
    with the arguments it passes them (compiled ahead of time, so two planners can alternate
    in one process)."""
    import jax

    from phjax import planner

    class Seen(Exception):
        pass

    def capture(*a, **kw):
        raise Seen(a, kw)

    out, inner = [], planner._plan_batch
    for start, goal, kmax in problems:
        planner._plan_batch = capture
        try:
            phjax.plan(start, goal, kmax, jax.random.key(0))
        except Seen as e:
            a, kw = e.args
        finally:
            planner._plan_batch = inner
        out.append((inner.lower(*a, **kw).compile(), a))
    return out


def _interleaved_ab(phjax, start, goal, S, G, K, args, rounds=10):
    """Certified vs sampled maximum in alternating rounds of the same compiled calls (a single
    plan, ``args.repeat`` calls in all per planner, and ``args.batch_repeat`` batched calls):
    ``(sampled single s, sampled batch s, certified single s, certified batch s, single
    quartiles)``, medians, and the quartiles of the single plan's speed ratio round by round
    (sampled / certified per-round median times: a pair of rounds sees the same state of a
    shared machine, so the spread says how far the ratio can be trusted).  Interleaving cancels
    the drift of a shared machine that separate blocks of timings take in (the two planners
    differ by less than that drift)."""
    import jax
    from _sampled_max import sampled_planner

    problems = [(start, goal, 0.02), (S, G, K)]
    cert = _compiled_plans(phjax, problems)
    with sampled_planner():
        samp = _compiled_plans(phjax, problems)
    keys = [jax.block_until_ready(jax.random.key(i + 1)) for i in range(args.repeat)]
    per = max(1, args.repeat // rounds)
    single = _alternate([s[0] for s in (samp, cert)], lambda r: keys[r * per:(r + 1) * per], rounds)
    batch = _alternate([s[1] for s in (samp, cert)], lambda r: keys[r:r + 1], args.batch_repeat)
    paired = np.array(single[2][0]) / np.array(single[2][1])
    return single[0], batch[0], single[1], batch[1], tuple(np.percentile(paired, [25, 50, 75]))


def _alternate(programs, keys_of_round, rounds):
    """Median seconds per call of two compiled plans ``(program, args)``, called with each of
    ``keys_of_round(r)`` in ``rounds`` rounds whose order alternates (A B, B A, ...), and each
    program's per-round medians: ``(median A, median B, (rounds A, rounds B))``."""
    import jax

    times, per_round = ([], []), ([], [])
    for r in range(rounds):
        for which in (0, 1) if r % 2 == 0 else (1, 0):
            program, a = programs[which]
            this = []
            for k in keys_of_round(r):
                t0 = time.perf_counter()
                jax.block_until_ready(program(*a[:3], k, *a[4:]))
                this.append(time.perf_counter() - t0)
            times[which].extend(this)
            per_round[which].append(statistics.median(this))
    return statistics.median(times[0]), statistics.median(times[1]), per_round


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batch", type=int, default=10000)
    ap.add_argument("--repeat", type=int, default=300)
    ap.add_argument("--baseline-plans", type=int, default=5)
    ap.add_argument("--batch-repeat", type=int, default=3, help="timed batched calls (median reported)")
    ap.add_argument("--x64", action="store_true")
    ap.add_argument("--no-sampled", action="store_true",
                    help="skip the same planner with the sampled (uncertified) maximum curvature")
    ap.add_argument("--cpu-threads", type=int, default=None, help="pin to N cores first (phjax.limit_cpu_threads)")
    ap.add_argument("--json", default=None, metavar="OUT", help="write the figures as a list of rows to OUT")
    args = ap.parse_args(argv)
    if args.cpu_threads is not None:
        from phjax.runtime import limit_cpu_threads

        limit_cpu_threads(args.cpu_threads)

    import jax

    if args.x64:
        jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    import phjax
    from phjax import objective as O

    dt = np.float64 if args.x64 else np.float32
    start = np.array([0.0, 0.0, np.pi / 6], dt)
    goal = np.array([200.0, 500.0, 5 * np.pi / 4], dt)

    rng = np.random.default_rng(0)
    n = args.batch
    S = np.c_[np.zeros((n, 2)), rng.uniform(-np.pi, np.pi, n)].astype(dt)
    dist = rng.uniform(200, 1000, n)
    bear = rng.uniform(-np.pi, np.pi, n)
    G = np.c_[dist * np.cos(bear), dist * np.sin(bear), rng.uniform(-np.pi, np.pi, n)].astype(dt)
    K = np.array([0.01, 0.02, 0.05], dt)[np.arange(n) % 3]

    t_compile, times, t_bcompile, bts, rb = _time_planner(phjax, start, goal, S, G, K, args)
    t_single = statistics.median(times)
    t_p10, t_p90 = np.percentile(times, [10, 90])
    t_batch = statistics.median(bts)
    sampled = None
    if not args.no_sampled:  # the same planner with the sampled maximum of before (benchmarks/_sampled_max.py)
        sampled = _interleaved_ab(phjax, start, goal, S, G, K, args)

    fit1 = jax.jit(lambda s, g, e, k: O.candidate_fitness(s, g, e, O.ObjectiveParams(0.008, 40.0, k))[0])
    fit1(jnp.asarray(start), jnp.asarray(goal), jnp.asarray([100.0, 100.0], dt), dt(0.02)).block_until_ready()
    bt = []
    for i in range(args.baseline_plans):
        t0 = time.perf_counter()
        baseline_plan(start, goal, dt(0.02), np.random.default_rng(i), fit1)
        bt.append(time.perf_counter() - t0)
    t_base = statistics.median(bt)

    print(f"dtype {np.dtype(dt).name}, devices {jax.devices()}")
    print(f"compile (single plan)            : {t_compile:8.2f} s")
    print(f"warm single plan (N=10, G=10)    : {1e3 * t_single:8.3f} ms  (target <= 1 ms; median of {len(times)}, "
          f"p10 {1e3 * t_p10:.3f}, p90 {1e3 * t_p90:.3f})")
    print(f"baseline per-candidate loop plan : {1e3 * t_base:8.3f} ms  -> speed-up {t_base / t_single:6.1f}x")
    print(f"compile (batch of {n})         : {t_bcompile:8.2f} s")
    print(f"batched {n} plans in one call   : {t_batch:8.3f} s = {n / t_batch:10.0f} plans/s "
          f"(median of {len(bts)}, best {n / min(bts):.0f}; target >= 1e4); "
          f"feasible {100 * float(np.mean(np.asarray(rb.feasible))):.1f}%")
    print(f"baseline throughput              : {1 / t_base:10.1f} plans/s -> batched speed-up "
          f"{(n / t_batch) * t_base:8.1f}x")
    if sampled is not None:
        print(f"certified vs sampled maximum, interleaved compiled calls: single {1e3 * sampled[2]:.3f} vs "
              f"{1e3 * sampled[0]:.3f} ms, batched {n / sampled[3]:.0f} vs {n / sampled[1]:.0f} plans/s -> "
              f"certified/sampled speed: single {sampled[0] / sampled[2]:.3f}x, batched "
              f"{sampled[1] / sampled[3]:.3f}x; single round by round: median {sampled[4][1]:.3f}x, "
              f"quartiles {sampled[4][0]:.3f}-{sampled[4][2]:.3f}x")
    if args.json:
        loop = f"per-candidate Python loop, median of {len(bt)} plans"
        rows = [
            dict(what=f"warm single plan (N=10, G=10), median of {len(times)}", value=1e3 * t_single,
                 unit="ms", baseline=1e3 * t_base, baseline_what=loop),
            dict(what="warm single plan, p90", value=1e3 * t_p90, unit="ms", baseline=None, baseline_what=None),
            dict(what=f"{n} problems planned in one call, median of {len(bts)}", value=n / t_batch,
                 unit="plans/s", baseline=1 / t_base, baseline_what=loop),
            dict(what="compile, single plan", value=t_compile, unit="s", baseline=None, baseline_what=None),
            dict(what=f"compile, batch of {n}", value=t_bcompile, unit="s", baseline=None, baseline_what=None),
        ]
        if sampled is not None:
            what = "the same planner with the sampled, uncertified maximum curvature"
            rows[0:0] = [
                dict(what="certified curvature: single plan (compiled call, interleaved)", value=1e3 * sampled[2],
                     unit="ms", baseline=1e3 * sampled[0], baseline_what=what),
                dict(what=f"certified curvature: {n} problems in one call (interleaved)", value=n / sampled[3],
                     unit="plans/s", baseline=n / sampled[1], baseline_what=what),
                dict(what=(f"certified/sampled single-plan speed, round by round (median; quartiles "
                           f"{sampled[4][0]:.3f}-{sampled[4][2]:.3f})"), value=sampled[4][1], unit="x",
                     baseline=None, baseline_what=None),
            ]
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)
    return dict(single_ms=1e3 * t_single, baseline_ms=1e3 * t_base, batch_per_s=n / t_batch,
                compile_s=t_compile)


if __name__ == "__main__":
    main()
