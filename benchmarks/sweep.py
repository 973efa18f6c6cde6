"""Sweep throughput: one device vs N forced host devices (same machine, same run), and chunking.

    python benchmarks/sweep.py [--points 20000] [--devices 4] [--json OUT]

Each configuration runs in a fresh subprocess (XLA_FLAGS must be set before jax starts); the
first call (compile) is excluded, the best of 3 warm calls is reported, and the ratio to the
single-device baseline of the same run is printed (``--json`` writes them as rows for
``benchmarks/run_all.py``).  On a CPU the forced host devices share the
same cores, so the ratio mostly measures sharding overhead; on several GPUs it is the speed-up.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import textwrap

CODE = """
import json, math, time, jax, numpy as np
jax.config.update("jax_enable_x64", True)
from phjax.sweeps import sweep
n = {n}
th = np.linspace(0, 150, 10) * math.pi / 180
eps = np.linspace(1 / 15, 2 / 3, n // 10)
kw = dict(theta_s=th, eps=eps, relative=True, kappa_max=0.02, chunk_size={chunk}, store=False)
sweep([0, 0, 0], [600, 800, 2 * math.pi / 3], **kw)
best = math.inf
for _ in range(3):
    t = time.perf_counter()
    sweep([0, 0, 0], [600, 800, 2 * math.pi / 3], **kw)
    best = min(best, time.perf_counter() - t)
print(json.dumps(dict(devices=len(jax.devices()), seconds=best, points=len(th) * len(eps))))
"""


def run(n: int, chunk: int, devices: int) -> dict:
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    if devices > 1:
        env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}"
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(CODE.format(n=n, chunk=chunk))],
                         env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=20000)
    ap.add_argument("--devices", type=int, default=4)
    ap.add_argument("--chunk", type=int, default=8192)
    ap.add_argument("--json", default=None, metavar="OUT", help="write the figures as a list of rows to OUT")
    a = ap.parse_args()
    base = run(a.points, a.chunk, 1)
    rows = [("1 device", base), (f"{a.devices} forced host devices", run(a.points, a.chunk, a.devices)),
            ("1 device, chunk 1024", run(a.points, 1024, 1))]
    print(f"{'config':28s} {'points':>8s} {'s':>8s} {'pts/s':>10s} {'ratio':>6s}")
    for name, r in rows:
        print(f"{name:28s} {r['points']:8d} {r['seconds']:8.3f} {r['points'] / r['seconds']:10.0f}"
              f" {base['seconds'] / r['seconds']:6.2f}")
    if a.json:
        rate = lambda r: r["points"] / r["seconds"]  # noqa: E731
        out = [dict(what=f"{name}, {r['points']} Table-1 points, best of 3", value=rate(r), unit="points/s",
                    baseline=None if r is base else rate(base), baseline_what=None if r is base else "1 device")
               for name, r in rows]
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
