"""Executed XLA kernels ("thunks") per call of a warm single plan and a warm avoided re-plan.

    python benchmarks/profile_thunks.py [--calls 5]

On a CPU at EDA population sizes a call's cost is dominated by how many small kernels XLA runs
(each launch costs ~0.5 us of fixed overhead), not by the arithmetic, and the kernel count is
deterministic where wall times on a shared 2-core machine vary by +-25 %.  The count comes from
the JAX profiler's trace (``jax.profiler.ProfileData``): every executed kernel on the XLA CPU
worker threads, averaged over ``--calls`` calls; the most frequent kernel kinds are listed too.
"""

from __future__ import annotations

import argparse
import collections
import glob
import re
import tempfile

import jax
import numpy as np


def count(fn, calls: int):
    from jax.profiler import ProfileData

    for _ in range(3):
        jax.block_until_ready(fn())
    with tempfile.TemporaryDirectory() as d:
        with jax.profiler.trace(d):
            for _ in range(calls):
                jax.block_until_ready(fn())
        pd = ProfileData.from_file(glob.glob(f"{d}/**/*.xplane.pb", recursive=True)[0])
    kinds = collections.Counter()
    for plane in pd.planes:
        for line in plane.lines:
            if line.name.startswith("tf_XLAEigen"):
                for ev in line.events:
                    if ev.name.startswith("end:"):
                        kinds[re.sub(r"[.\d]+$", "", ev.name[5:])] += 1
    total = sum(kinds.values()) / calls
    return total, [(k, v / calls) for k, v in kinds.most_common(5)]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=5)
    a = ap.parse_args()
    import phjax
    from phjax import obstacles as ob
    from phjax import ph
    from phjax import replanning as rp

    start, goal = np.array([0, 0, np.pi / 6], np.float32), np.array([200, 500, 5 * np.pi / 4], np.float32)
    total, top = count(lambda: phjax.plan(start, goal, 0.02, jax.random.key(1)).J, a.calls)
    print(f"single plan (float32, N = G = 10): {total:.0f} kernels/call; most frequent {top}")

    jax.config.update("jax_enable_x64", True)
    V, S_t, R_s = 50.0, 100.0, 5.0
    s0, g0 = np.array([0.0, 0.0, 0.0]), np.array([600.0, 0.0, 0.0])
    nominal = ph.select(ph._from_poses(s0, g0, np.float64(120.0), np.float64(120.0)))
    params = rp.ReplanParams(np.float64(V), np.float64(R_s))
    one = jax.jit(lambda t, tau, o, k: rp.replan_at(nominal, t, tau, o, k, params))
    rng = np.random.default_rng(0)
    for _ in range(200):  # the first random encounter that needs (and finds) an avoidance
        t_d = rng.uniform(0.05, 0.5)
        p_d = np.asarray(ph.evaluate(nominal, t_d))
        tau = float(ph.arc_length_at(nominal, t_d)) / V
        b = rng.uniform(-np.pi / 3, np.pi / 3)
        vel = rng.uniform(0, 0.9 * V) * np.array([np.cos(h := rng.uniform(-np.pi, np.pi)), np.sin(h)])
        obs = ob.Obstacle(p_d + S_t * np.array([np.cos(b), np.sin(b)]), np.float64(rng.uniform(5, 25)), vel)
        args = (np.float64(t_d), np.float64(tau), obs, jax.random.key(0))
        if int(one(*args).status) == rp.AVOIDED:
            break
    total, top = count(lambda: one(*args).status, a.calls)
    print(f"avoided re-plan (float64, n_pop = n_gen = 10): {total:.0f} kernels/call; most frequent {top}")


if __name__ == "__main__":
    main()
