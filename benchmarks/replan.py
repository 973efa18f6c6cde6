"""Monte-Carlo benchmark of online re-planning: random encounters, batched.

    python benchmarks/replan.py --n 1000 [--x64] [--compare-orders] [--json OUT]

Each encounter: nominal straight PH path (0,0,0) -> (600,0,0) at V = 50 m/s, detection at a random
point of its first half; the obstacle sits at distance S_t = 100 m on a random bearing within
+-60 deg of the heading with a random radius in [5, 25] m and a random velocity of speed up to
0.9 V on a random heading.  Reports: share needing avoidance, share avoided, share with no
feasible avoidance (reported, not hidden), collisions (distance < R_o) and safety violations
(clearance < R_s) of the flown paths (exact closest approach), curvature violations, the
clearance distribution, and the warm compute time per re-plan (by outcome: avoided, clear, no
feasible avoidance) against a single planner call (phjax.planner.plan) measured in the same run.

``--compare-orders`` also re-plans the same encounters with the other ``turn_order`` and prints
how the two schedules differ (docs/replan.md, "Turn order"): per encounter needing avoidance,
whether its smaller minimal turn passes behind the obstacle or in front of it (the cone edge,
``replanning.first_turn``) and how often the ``"smallest"`` order flies that turn; how many
avoidances the ``"behind"`` order flies with its first turn (one EDA run); the encounters where
the two orders fly different turns.  ``--json OUT`` writes what is printed as rows for
``benchmarks/run_all.py``.
"""

from __future__ import annotations

import argparse
import time

import _json_out
import jax
import jax.numpy as jnp
import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--x64", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-pop", type=int, default=10, help="EDA population per candidate turn")
    ap.add_argument("--n-gen", type=int, default=10, help="EDA generations per candidate turn")
    ap.add_argument("--stall", type=int, default=-1, help="EDA stall stop per candidate turn (-1: the default)")
    ap.add_argument("--cpu-threads", type=int, default=None, help="pin to N cores first (phjax.limit_cpu_threads)")
    ap.add_argument("--variant", default=None, choices=("improved", "paper"),
                    help="EDA variant of each candidate turn (default: phjax's)")
    ap.add_argument("--turn-order", default=None, choices=("smallest", "behind"),
                    help="replan_at turn_order (default: phjax's)")
    ap.add_argument("--compare-orders", action="store_true",
                    help="also re-plan the encounters with the other turn order and print the differences")
    _json_out.add_json_argument(ap, "the printed figures as rows for benchmarks/run_all.py")
    a = ap.parse_args()
    if a.cpu_threads is not None:
        from phjax.runtime import limit_cpu_threads

        limit_cpu_threads(a.cpu_threads)
    if a.x64:
        jax.config.update("jax_enable_x64", True)
    from phjax import ph, planner
    from phjax import replanning as rp
    from phjax.progress import compile_notice, iterate

    V, S_t, R_s, kmax = 50.0, 100.0, 5.0, 0.02
    start, goal = jnp.array([0.0, 0.0, 0.0]), jnp.array([600.0, 0.0, 0.0])
    nominal = ph.select(ph._from_poses(start, goal, jnp.asarray(120.0), jnp.asarray(120.0)))
    n = a.n
    t_d, tau_d, obs = rp.random_encounters(nominal, n, a.seed, V, S_t)
    dt = nominal.dtype
    params = rp.ReplanParams(jnp.asarray(V, dt), jnp.asarray(R_s, dt))
    keys = jax.random.split(jax.random.key(a.seed), n)
    sizes = dict(n_pop=a.n_pop, n_gen=a.n_gen)
    if a.stall != -1:
        sizes["stall"] = a.stall if a.stall > 0 else None
    if a.turn_order is not None:
        sizes["turn_order"] = a.turn_order
    if a.variant is not None:
        sizes["variant"] = a.variant
    run = jax.jit(jax.vmap(lambda t, tau, o, k: rp.replan_at(nominal, t, tau, o, k, params, **sizes)))
    args = (t_d, tau_d, obs, keys)
    t0 = time.perf_counter()
    with compile_notice(f"the batched re-planner for {n} encounters", prefix="replan benchmark"):
        res = jax.block_until_ready(run(*args))
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = jax.block_until_ready(run(*args))
    batch_s = time.perf_counter() - t0
    one = jax.jit(lambda t, tau, o, k: rp.replan_at(nominal, t, tau, o, k, params, **sizes))
    pick = lambda i: jax.tree.map(lambda x: x[i], args)  # noqa: E731
    t0 = time.perf_counter()
    jax.block_until_ready(one(*pick(0)))
    compile1_s = time.perf_counter() - t0
    status = np.asarray(res.status)
    singles = {}  # warm single re-plan time by outcome (an avoidance costs far more than a clear check)
    for code in iterate((rp.AVOIDED, rp.CLEAR, rp.NO_AVOIDANCE), "single re-plan timings", "outcomes", interval=0):
        times = []
        for i in np.flatnonzero(status == code)[:20]:
            a_i = jax.block_until_ready(pick(int(i)))
            t0 = time.perf_counter()
            jax.block_until_ready(one(*a_i))
            times.append(time.perf_counter() - t0)
        singles[code] = times
    planner.plan(start, goal, kmax, jax.random.key(0))
    plans = []
    for i in range(20):
        t0 = time.perf_counter()
        jax.block_until_ready(planner.plan(start, goal, kmax, jax.random.key(i)).curve)
        plans.append(time.perf_counter() - t0)
    plan_s = float(np.median(plans))

    st = np.asarray(res.status)
    needed = np.asarray(res.needed)
    avoided = st == rp.AVOIDED
    none = st == rp.NO_AVOIDANCE
    cl = np.asarray(res.min_clearance)
    kap = np.asarray(res.max_curvature)
    stall = sizes.get("stall", rp.REPLAN_STALL)
    order = sizes.get("turn_order", rp.TURN_ORDER)
    rows = []

    def row(what, value, unit="count", **base):
        rows.append(dict(what=what, value=value, unit=unit, **base))

    print(f"encounters: {n}  (dtype {dt}, EDA n_pop {a.n_pop}, n_gen {a.n_gen}, stall {stall} per candidate turn, "
          f"turn order {order!r})")
    print(
        f"avoidance needed: {needed.mean():.3f}  avoided: {avoided.sum()}  "
        f"no feasible avoidance: {none.sum()} ({none.sum() / max(needed.sum(), 1):.3f} of needed)  "
        f"overlap at detection: {(st == rp.OVERLAP).sum()}"
    )
    row("encounters", n)
    row("encounters needing avoidance", int(needed.sum()))
    row(f"encounters avoided (of {n})", int(avoided.sum()))
    row("encounters with no feasible avoidance (reported)", int(none.sum()))
    row("encounters overlapping the obstacle at detection", int((st == rp.OVERLAP).sum()))
    ok = avoided | (st == rp.CLEAR)
    checks = (("collisions of the flown paths", "collisions (clearance < 0) where an avoidance was found or none "
               "needed", int((cl[ok] < 0).sum())),
              ("safety violations (clearance < R_s) of the flown paths", "safety violations (clearance < R_s - 1e-6) "
               "there", int((cl[ok] < R_s - 1e-6).sum())),
              ("curvature violations (> kappa_max) of the flown paths", "curvature violations (> kappa_max) there",
               int((kap[ok] > kmax * (1 + 1e-9)).sum())))  # fmt: skip
    for what, text, count in checks:
        print(f"{text}: {count}")
        row(what, count)
    cc = np.asarray(res.curvature_continuous)[avoided]
    print(
        f"curvature continuous (avoided): detection join {cc[:, 0].mean():.3f}, interrupt join "
        f"{cc[:, 1].mean():.3f}, both {cc.all(-1).mean():.3f}"
    )
    for k, join in enumerate(("detection", "interrupt")):
        row(f"avoided encounters curvature-continuous at the {join} join", float(cc[:, k].mean()), "share")
    levels = [0, 5, 25, 50, 75, 95, 100]
    q = np.percentile(cl[avoided], levels) if avoided.any() else []
    print("clearance of avoided encounters, percentiles 0/5/25/50/75/95/100:", np.round(q, 3))
    for level, v in zip(levels, q):
        row(f"clearance of avoided encounters, percentile {level}", float(v), "m")
    print(f"compile: batched {compile_s:.1f} s, single {compile1_s:.1f} s")
    row(f"compile, batched replan_at of {n}", compile_s, "s")
    row("compile, single replan_at", compile1_s, "s")
    base = dict(baseline=1e3 * plan_s, baseline_what="one warm phjax.plan, median of 20")
    print(f"batch of {n}: {batch_s:.2f} s = {1e3 * batch_s / n:.2f} ms/replan")
    row(f"{n} encounters re-planned in one call", 1e3 * batch_s / n, "ms per re-plan", **base)
    print(f"single planner.plan warm: median {1e3 * plan_s:.2f} ms, min {1e3 * min(plans):.2f} ms")
    for code, times in singles.items():
        if times:
            med = float(np.median(times))
            print(
                f"single replan warm, {rp.STATUS[code]!r} ({len(times)} calls): median {1e3 * med:.2f} ms, "
                f"min {1e3 * min(times):.2f} ms, ratio to plan {med / plan_s:.2f}"
            )
            row(f"warm single re-plan, {rp.STATUS[code]}, median of {len(times)}", 1e3 * med, "ms", **base)
    print(f"batched replan/plan = {batch_s / n / plan_s:.2f}")
    if a.compare_orders:
        rows += compare_orders(args, res, nominal, params, sizes, order)
    _json_out.write_json(a.json, rows)


def compare_orders(args, res, nominal, params, sizes, order):
    """``args`` (the encounters) re-planned with the other turn order: how the two schedules differ (module
    docstring); printed, and returned as rows."""
    from phjax import replanning as rp

    other = "smallest" if order == "behind" else "behind"
    run_other = jax.jit(jax.vmap(lambda t, tau, o, k: rp.replan_at(nominal, t, tau, o, k, params,
                                                                  **dict(sizes, turn_order=other))))  # fmt: skip
    res_other = jax.block_until_ready(run_other(*args))
    by_order = {order: res, other: res_other}

    def turns(t, o):  # the two minimal turns, which is smaller, which one "behind" evaluates first
        det = rp.detection(nominal, t)
        alphas, _ = rp.candidate_turns(det, o, params)
        first, _ = rp.first_turn(det, o, alphas, "behind")
        return alphas[:2], jnp.where(jnp.abs(alphas[0]) <= jnp.abs(alphas[1]), 0, 1), first

    pair, smaller, first = (np.asarray(x) for x in jax.jit(jax.vmap(turns))(args[0], args[2]))
    idx = np.arange(pair.shape[0])
    st = {k: np.asarray(r.status) for k, r in by_order.items()}
    flown = {k: np.asarray(r.flown_turn) for k, r in by_order.items()}
    cl = {k: np.asarray(r.min_clearance) for k, r in by_order.items()}
    attempted = np.asarray(res.needed) & (st[order] != rp.OVERLAP)
    behind = smaller == first  # the smaller minimal turn passes behind the obstacle
    flies_smaller = (st["smallest"] == rp.AVOIDED) & np.isclose(flown["smallest"], pair[idx, smaller], atol=1e-9)
    one_run = (st["behind"] == rp.AVOIDED) & np.isclose(flown["behind"], pair[idx, first], atol=1e-9)
    differ = (st["behind"] != st["smallest"]) | ~np.isclose(flown["behind"], flown["smallest"], atol=1e-9)
    n_b, n_f = int((attempted & behind).sum()), int((attempted & ~behind).sum())
    s_b, s_f = int((attempted & behind & flies_smaller).sum()), int((attempted & ~behind & flies_smaller).sum())
    n_av, n_one = int((st["behind"] == rp.AVOIDED).sum()), int(one_run.sum())
    print(f"turn orders ({attempted.sum()} encounters needing avoidance): the smaller minimal turn passes behind "
          f"the obstacle in {n_b}, in front in {n_f}; 'smallest' flies it in {s_b} of the {n_b} and {s_f} of the "
          f"{n_f}")  # fmt: skip
    print(f"'behind' flies its first turn (one EDA run) in {n_one} of its {n_av} avoidances; the two orders fly "
          f"different turns in {int(differ.sum())} of {len(differ)} encounters")  # fmt: skip
    for i in np.flatnonzero(differ):
        print(f"  encounter {i}: " + "; ".join(
            f"{k!r} {rp.STATUS[int(st[k][i])]}, turn {np.degrees(flown[k][i]):.2f} deg, clearance {cl[k][i]:.3f} m"
            for k in ("smallest", "behind")))  # fmt: skip
    counts = {
        "encounters whose smaller minimal turn passes behind the obstacle": n_b,
        "encounters whose smaller minimal turn passes in front of it": n_f,
        "smallest order: encounters where it flies the smaller turn, which passes behind": s_b,
        "smallest order: encounters where it flies the smaller turn, which passes in front": s_f,
        "behind order: avoidances flown with its first turn (one EDA run)": n_one,
        "behind order: avoidances": n_av,
        "encounters where the two turn orders fly different turns": int(differ.sum()),
    }
    rows = [dict(what=what, value=count, unit="count") for what, count in counts.items()]
    for i in np.flatnonzero(differ):
        for k in ("smallest", "behind"):
            rows.append(dict(what=f"encounter {i}, {k} order: flown turn", value=float(np.degrees(flown[k][i])),
                             unit="deg"))  # fmt: skip
            rows.append(dict(what=f"encounter {i}, {k} order: min clearance", value=float(cl[k][i]), unit="m"))
    return rows


if __name__ == "__main__":
    main()
