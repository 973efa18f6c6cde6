"""Compile-time benchmark: each entry point in a fresh process, cold and from the persistent cache.

    python benchmarks/compile.py [--only plan,replan] [--json rows.json] [--detail-json out.json] [--repeat 1]

For each entry point two fresh processes run on one temporary cache directory: *cold* (the
directory empty: everything compiles, and the executables are written) and *cached* (a second
process on the same directory).  Each process reports its own JAX monitoring figures (compile
time = jaxpr tracing + lowering to MLIR + XLA backend compilation, the last of which becomes the
cache load on a hit; cache hits and misses) and its peak RSS; the parent measures the wall time
of the whole process (interpreter start, imports, compile, run, figures).  The cache is switched
on through JAX's own environment variables (and ``PHJAX_CACHE_DIR`` for the CLI), so a baseline on
older code measures the same thing; phjax's entry points see the cache on and keep their traced
programs beside it (``phjax/_entry.py``), which is what removes tracing from a cached run.

The targets it reports against are the project's (docs/runtime.md).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# Runs first in every child: records JAX's monitoring events and writes them, with the peak RSS,
# to $PHJAX_BENCH_REPORT at exit (also after sys.exit, so the CLI's exit code passes through).
PRELUDE = r"""
import atexit, json, os, resource, sys, time
import jax
_events, _durations = {}, {}
jax.monitoring.register_event_listener(lambda e, **k: _events.__setitem__(e, _events.get(e, 0) + 1))
jax.monitoring.register_event_duration_secs_listener(
    lambda e, d, **k: _durations.__setitem__(e, _durations.get(e, 0.0) + d))
def _report():
    with open(os.environ["PHJAX_BENCH_REPORT"], "w") as fh:
        json.dump({"events": _events, "durations": _durations,
                   "rss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}, fh)
atexit.register(_report)
import math
import numpy as np
import jax.numpy as jnp
import phjax
"""

# One tiny script per entry point, through the public API only (README, phjax/__init__.py).
ENTRIES = {
    "plan": """
r = phjax.plan(jnp.array([0.0, 0.0, math.pi / 6]), jnp.array([200.0, 500.0, 5 * math.pi / 4]), 0.02,
               jax.random.key(0))
jax.block_until_ready(r.J)
""",
    "plan_batch": """
n = 10_000
rng = np.random.default_rng(0)
S = np.c_[np.zeros((n, 2)), rng.uniform(-np.pi, np.pi, n)].astype(np.float32)
dist, bear = rng.uniform(200, 1000, n), rng.uniform(-np.pi, np.pi, n)
G = np.c_[dist * np.cos(bear), dist * np.sin(bear), rng.uniform(-np.pi, np.pi, n)].astype(np.float32)
K = np.array([0.01, 0.02, 0.05], np.float32)[np.arange(n) % 3]
jax.block_until_ready(phjax.plan(S, G, K, jax.random.key(0)).J)
""",
    "sweep": """
phjax.sweep([0.0, 0.0, 0.0], [600.0, 800.0, 2 * math.pi / 3], theta_s=np.linspace(-np.pi, np.pi, 60),
            eps=np.linspace(1 / 15, 2 / 3, 100), relative=True, kappa_max=0.02, store=False)
""",
    # the paper's simulation 2 (configs/paper_sim2.toml): the obstacle at time 0 that the config's
    # detection geometry gives (phjax replan's scenario())
    "replan": """
obstacle = phjax.Obstacle(jnp.array([301.5767, 240.4714]), jnp.array(20.0), jnp.array([-32.7661, -22.9431]))
r = phjax.replan(jnp.array([0.0, 0.0, math.radians(20.0)]), jnp.array([200.0, 500.0, math.radians(170.0)]),
                 obstacle, speed=50.0, detect_distance=100.0, safety_radius=5.0, kappa_max=0.02,
                 key=jax.random.key(0))
jax.block_until_ready(r.min_clearance)
""",
    # configs/fleet_converge3.toml
    "fleet": """
d = math.radians
r = phjax.plan_fleet([[-500.0, 0.0, d(20)], [-300.0, -300.0, d(80)], [0.0, -600.0, d(110)]],
                     [[-40.0, 0.0, 0.0], [-28.2842712, -28.2842712, d(45)], [0.0, -40.0, d(90)]],
                     kappa_max=0.02, safety_radius=5.0, v_min=10.0, v_max=20.0, mode="simultaneous",
                     obstacles=([[-300.0, 5.0]], [20.0]), key=jax.random.key(0), n_pop=40, n_gen=40)
jax.block_until_ready(r.cost)
""",
    "curve": """
c = phjax.from_poses(jnp.array([0.0, 0.0, math.pi / 6]), jnp.array([600.0, 800.0, 2 * math.pi / 3]), 200.0, 200.0)
jax.block_until_ready(phjax.metrics(c))
jax.block_until_ready(phjax.select(c, by="energy"))
""",
    # the README's main job, on its embedded default (paper simulation 1, with its figures)
    "cli_plan": """
from phjax.cli import main
sys.exit(main(["plan", "--out", os.environ["PHJAX_BENCH_OUT"]]))
""",
    "cli_replan": """
from phjax.cli import main
sys.exit(main(["replan", "configs/paper_sim2.toml", "--out", os.environ["PHJAX_BENCH_OUT"]]))
""",
}

# (entry or "*", mode, column, limit): the project's targets
TARGETS = [
    ("cli_replan", "cold", "wall_s", 60.0),
    ("cli_replan", "cached", "wall_s", 15.0),
    ("cli_replan", "*", "rss_mb", 1024.0),
    ("plan", "cold", "compile_s", 4.0),
    ("*", "cached", "compile_s", 2.0),
    ("cli_plan", "cached", "wall_s", 6.0),
]

COMPILE_EVENTS = (
    "/jax/core/compile/jaxpr_trace_duration",
    "/jax/core/compile/jaxpr_to_mlir_module_duration",
    "/jax/core/compile/backend_compile_duration",
)


def run_child(entry: str, cache_dir: str, out_dir: str, timeout: float) -> dict:
    """One fresh process for ``entry`` on ``cache_dir``; its figures as a dict."""
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as fh:
        report = fh.name
    env = dict(os.environ)
    env.update(
        JAX_COMPILATION_CACHE_DIR=cache_dir,
        JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
        JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="-1",
        PHJAX_CACHE_DIR=cache_dir,
        PHJAX_BENCH_REPORT=report,
        PHJAX_BENCH_OUT=out_dir,
    )
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-c", PRELUDE + ENTRIES[entry]], cwd=ROOT, env=env,
                              capture_output=True, text=True, timeout=timeout)
        rc, tail = proc.returncode, proc.stderr[-2000:]
    except subprocess.TimeoutExpired:
        rc, tail = "timeout", ""
    wall = time.perf_counter() - t0
    try:
        data = json.loads(Path(report).read_text() or "{}")
    except (OSError, ValueError):
        data = {}
    finally:
        Path(report).unlink(missing_ok=True)
    ev, du = data.get("events", {}), data.get("durations", {})
    row = {
        "wall_s": wall,
        "compile_s": sum(du.get(k, 0.0) for k in COMPILE_EVENTS),
        "trace_lower_s": sum(du.get(k, 0.0) for k in COMPILE_EVENTS[:2]),
        "backend_s": du.get(COMPILE_EVENTS[2], 0.0),
        "cache_hits": ev.get("/jax/compilation_cache/cache_hits", 0),
        "cache_misses": ev.get("/jax/compilation_cache/cache_misses", 0),
        "rss_mb": data.get("rss_kb", 0) / 1024.0,
        "rc": rc,
    }
    if rc not in ((0, 1) if entry.startswith("cli_") else (0,)):  # the CLI exits 1 when infeasible
        row["stderr_tail"] = tail
    return row


def measure(entry: str, timeout: float) -> dict:
    with tempfile.TemporaryDirectory(prefix="phjax-bench-") as tmp:
        cache, out = os.path.join(tmp, "cache"), os.path.join(tmp, "out")
        cold = run_child(entry, cache, out, timeout)
        # after a cold run that did not finish, the "cached" run would find a partial cache
        cached = run_child(entry, cache, out, timeout) if cold["rc"] != "timeout" else dict(cold)
        return {"cold": cold, "cached": cached}


def verdicts(results: dict) -> list[str]:
    lines = []
    for entry, mode, col, limit in TARGETS:
        for e, modes in results.items():
            if entry not in ("*", e):
                continue
            for m, row in modes.items():
                if mode not in ("*", m):
                    continue
                v = row[col]
                failed = any(rc not in (0, 1) for rc in row["rc"])  # a timeout or crash measures nothing
                ok = "n/a " if failed else "ok  " if v <= limit else "MISS"
                lines.append(f"{ok} {e:<11} {m:<6} {col:<9} {v:8.2f} (target <= {limit:g})")
    return lines


def table_rows(results: dict) -> list[dict]:
    """The figures as rows of ``docs/benchmarks.md``: per entry point the cold wall and compile
    time, and the cached ones against the cold (the baseline of the same run); the peak RSS."""
    out = []
    for name, modes in results.items():
        cold = modes["cold"]
        for mode, row in modes.items():
            failed = any(rc not in (0, 1) for rc in row["rc"])
            for col, label in (("compile_s", "compilation"), ("wall_s", "process wall time")):
                base = None if mode == "cold" else cold[col]
                out.append(dict(what=f"{name}, {mode}: {label}" + (" (failed)" if failed else ""),
                                value=row[col], unit="s", baseline=base,
                                baseline_what=None if base is None else "cold, same run"))  # fmt: skip
            out.append(dict(what=f"{name}, {mode}: peak RSS", value=row["rss_mb"], unit="MB",
                            baseline=None, baseline_what=None))  # fmt: skip
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", default=None, help=f"comma-separated subset of {','.join(ENTRIES)}")
    ap.add_argument("--json", default=None, metavar="OUT",
                    help="write the figures as rows for benchmarks/run_all.py to OUT")
    ap.add_argument("--detail-json", default=None, metavar="OUT", help="write every process's figures to OUT")
    ap.add_argument("--quick", action="store_true", help="only the single plan (for run_all.py --quick)")
    ap.add_argument("--repeat", type=int, default=1, help="cold+cached pairs per entry (median reported)")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per process")
    a = ap.parse_args(argv)
    if a.quick and a.only is None:
        a.only = "plan"
    names = list(ENTRIES) if a.only is None else [n.strip() for n in a.only.split(",") if n.strip()]
    bad = [n for n in names if n not in ENTRIES]
    if bad:
        ap.error(f"unknown entry point(s) {bad}; choose from {list(ENTRIES)}")
    results, runs = {}, {}
    cols = ("wall_s", "compile_s", "trace_lower_s", "backend_s", "cache_hits", "cache_misses", "rss_mb")
    print(f"{'entry':<11} {'mode':<6} {'wall s':>8} {'compile s':>9} {'trace+lower':>11} {'backend':>8} "
          f"{'hits':>5} {'misses':>6} {'RSS MB':>7}", flush=True)
    for name in names:
        pairs = [measure(name, a.timeout) for _ in range(a.repeat)]
        runs[name] = pairs
        results[name] = {}
        for mode in ("cold", "cached"):
            rows = [p[mode] for p in pairs]
            med = {c: statistics.median(r[c] for r in rows) for c in cols}
            med["rc"] = [r["rc"] for r in rows]
            if a.repeat > 1:
                med["spread"] = {c: [min(r[c] for r in rows), max(r[c] for r in rows)]
                                 for c in ("wall_s", "compile_s")}
            results[name][mode] = med
            print(f"{name:<11} {mode:<6} {med['wall_s']:8.2f} {med['compile_s']:9.2f} {med['trace_lower_s']:11.2f} "
                  f"{med['backend_s']:8.2f} {med['cache_hits']:5.0f} {med['cache_misses']:6.0f} "
                  f"{med['rss_mb']:7.0f}  rc {med['rc']}", flush=True)
            for r in rows:
                if "stderr_tail" in r:
                    print("    " + r["stderr_tail"].strip().replace("\n", "\n    "), flush=True)
    print("\ntargets:")
    lines = verdicts(results)
    print("\n".join(lines))
    if a.json:
        Path(a.json).write_text(json.dumps(table_rows(results), indent=1))
    if a.detail_json:
        Path(a.detail_json).write_text(json.dumps({"python": sys.version, "results": results, "runs": runs,
                                            "targets": lines}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
