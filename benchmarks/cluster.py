"""Scale figures: sweeps and Monte-Carlo studies in one process vs a local Dask cluster.

    python benchmarks/cluster.py --part geometry [--n 100000] [--chunks 2048 8192 32768] [--workers 2]
    python benchmarks/cluster.py --part plan [--n 10000] [--chunks 1024]
    python benchmarks/cluster.py --part replan [--n 1024] [--chunks 256]
    python benchmarks/cluster.py --part overhead

Each part runs the same chunked work with ``executor=None`` (this process; XLA uses every core)
and on a local Dask cluster of ``--workers`` processes (``phjax.distributed.local_cluster``), checks
that the results are equal bit for bit, and reports the throughput of both.  The overhead ``o``
per chunk is the wall time per chunk of tasks that return a chunk's result (8 fields of 16384
float64) without computing, through the same ``run_chunks`` loop (submission, scheduling,
transfer, the driver's merge); the chunk size where it falls under 5 % of a chunk's time is
``c_5 = 19 o / t``, with ``t`` the compute time per point in one process.  The issue's sizes
(10^6 geometry points, 10^5 plans, 10^4 encounters) are the defaults scaled down by 10 so that
each part runs in a few minutes on a 2-core machine; ``--n`` sets them.  Every program is
compiled once in this process first (the workers load it from the shared compilation cache,
``--cache``); the timed runs are warm.
Float64 throughout (``--x32`` for float32).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np


def _timed(fn, repeat=1):
    best, out = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best


def _same(a, b):
    return all(np.array_equal(a.data[k], b.data[k]) for k in a.data) and a.summary == b.summary


def geometry(ex, n, chunks, workers, o):
    from phjax.sweeps import sweep

    side = int(round(math.sqrt(n)))
    kw = dict(theta_s=np.linspace(0.0, math.pi, side), eps=np.linspace(1 / 15, 2 / 3, side), relative=True,
              kappa_max=0.02)  # fmt: skip
    args = ([0.0, 0.0, 0.0], [600.0, 800.0, 2 * math.pi / 3])
    n = side * side
    rows = []
    for c in chunks:
        local = sweep(*args, **kw, chunk_size=c)  # compiles (once per chunk size)
        local, t_local = _timed(lambda c=c: sweep(*args, **kw, chunk_size=c))
        sweep(*args, **kw, chunk_size=c, executor=ex)  # the workers load the program
        dist, t_dist = _timed(lambda c=c: sweep(*args, **kw, chunk_size=c, executor=ex))
        rows.append((c, -(-n // c), t_local, t_dist, _same(local, dist)))
        t_chunk = t_local / rows[-1][1]
        print(f"geometry {n} points, chunk {c:7d} ({rows[-1][1]:4d} chunks): 1 process {t_local:6.2f} s "
              f"({n / t_local:9.0f} pts/s), {workers} workers {t_dist:6.2f} s ({n / t_dist:9.0f} pts/s), "
              f"ratio {t_local / t_dist:.2f}, equal {rows[-1][4]}; chunk compute {1e3 * t_chunk:.1f} ms, "
              f"overhead share {o / (o + t_chunk):.1%}", flush=True)  # fmt: skip
    _report_overhead("geometry", o, rows[-1][2] / n)  # the per-point time of the largest chunk
    return rows


def _report_overhead(what, o, t_pt):
    """The chunk size where an overhead ``o`` per chunk is under 5 % of the chunk's time."""
    print(f"{what}: overhead {1e3 * o:.1f} ms per chunk, compute {1e6 * t_pt:.1f} us per point (1 process) "
          f"-> overhead < 5 % from chunk {math.ceil(19 * o / t_pt):,d} points", flush=True)  # fmt: skip


def plan(ex, n, chunk, workers, o):
    from phjax.sweeps import plan_point, sweep

    side = int(round(math.sqrt(n)))
    kw = dict(point_fn=plan_point(), theta_f=np.linspace(0.0, math.pi, side),
              kappa_max=np.linspace(0.005, 0.04, side), lambda1=0.008, lambda2=40.0, chunk_size=chunk)  # fmt: skip
    args = ([0.0, 0.0, 0.0], [600.0, 800.0, 0.0])
    n = side * side
    sweep(*args, **{**kw, "theta_f": kw["theta_f"][:1]})  # compile (a chunk is `chunk` points whatever the grid)
    local, t_local = _timed(lambda: sweep(*args, **kw))
    sweep(*args, **{**kw, "theta_f": kw["theta_f"][:2]}, executor=ex)  # the workers load the program
    dist, t_dist = _timed(lambda: sweep(*args, **kw, executor=ex))
    print(f"plan sweep {n} points, chunk {chunk}: 1 process {t_local:.2f} s ({n / t_local:.0f} plans/s), "
          f"{workers} workers {t_dist:.2f} s ({n / t_dist:.0f} plans/s), ratio {t_local / t_dist:.2f}, "
          f"equal {_same(local, dist)}, feasible {local.summary['n_feasible']}/{n}", flush=True)  # fmt: skip
    _report_overhead("plan sweep", o, t_local / n)


def replan(ex, n, chunk, workers, o):
    import dataclasses

    from phjax import montecarlo as mc

    cfg = mc.Encounters(n=n)
    mc.run(dataclasses.replace(cfg, n=chunk), chunk_size=chunk)  # compile
    local, t_local = _timed(lambda: mc.run(cfg, chunk_size=chunk))
    mc.run(dataclasses.replace(cfg, n=chunk), chunk_size=chunk, executor=ex)
    dist, t_dist = _timed(lambda: mc.run(cfg, chunk_size=chunk, executor=ex))
    same = all(np.array_equal(local.data[k], dist.data[k]) for k in local.data)
    print(f"re-planning {n} encounters, chunk {chunk}: 1 process {t_local:.2f} s ({1e3 * t_local / n:.2f} ms/enc), "
          f"{workers} workers {t_dist:.2f} s ({1e3 * t_dist / n:.2f} ms/enc), ratio {t_local / t_dist:.2f}, "
          f"equal {same}", flush=True)  # fmt: skip
    _report_overhead("re-planning", o, t_local / n)


def _noop(i):
    return {"x": np.zeros(1)}


def _payload(i, size):
    return {f"f{j}": np.zeros(size) for j in range(8)}


def overhead(ex, workers, n=400):
    from concurrent.futures import wait

    from phjax._chunkstore import run_chunks

    for label, task, size in (("no-op task", _noop, 0), ("8 x 16384 float64 result", _payload, 16384)):
        fn = task if size == 0 else __import__("functools").partial(_payload, size=size)
        wait([ex.submit(fn, i) for i in range(20)])
        _, t = _timed(lambda fn=fn: run_chunks(fn, n, 1, lambda i0, out: None, executor=ex), repeat=2)
        print(f"overhead: {n} chunks of a {label}: {1e3 * t / n:.2f} ms per chunk (wall, {workers} workers)",
              flush=True)  # fmt: skip
    return t / n  # the round trip of a 16384-point chunk's result


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--part", choices=("geometry", "plan", "replan", "overhead"), required=True)
    ap.add_argument("--n", type=int, default=None)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--chunks", type=int, nargs="+", default=None, help="chunk sizes")
    ap.add_argument("--x32", action="store_true")
    ap.add_argument("--cache", default=None, help="compilation cache directory (default phjax's)")
    a = ap.parse_args()
    import jax

    jax.config.update("jax_enable_x64", not a.x32)
    from phjax import distributed, runtime

    print("cache:", runtime.enable_compilation_cache(a.cache))
    t0 = time.perf_counter()
    client = distributed.local_cluster(a.workers, timeout=120)
    print(f"local cluster of {a.workers} workers up in {time.perf_counter() - t0:.1f} s", flush=True)
    ex = client.get_executor(retries=2, pure=False)
    try:
        o = overhead(ex, a.workers, 400 if a.part == "overhead" else 100)
        if a.part == "geometry":
            geometry(ex, a.n or 10**5, a.chunks or [2048, 8192, 32768], a.workers, o)
        elif a.part == "plan":
            plan(ex, a.n or 10**4, (a.chunks or [1024])[0], a.workers, o)
        elif a.part == "replan":
            replan(ex, a.n or 1024, (a.chunks or [256])[0], a.workers, o)
    finally:
        client.close()
        client.cluster.close()


if __name__ == "__main__":
    main()
