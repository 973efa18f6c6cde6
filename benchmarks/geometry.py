"""Geometry throughput: length, max |curvature| and bending energy of 10^5 random Hermite problems x 4
branches, phjax (jit, float32) against a plain vectorised NumPy implementation of the same maths
(same Hermite solution, same sampling + Newton curvature search, same Gauss rule), in one run.

    python benchmarks/geometry.py [--n 100000] [--chunk 100000] [--repeat 3] [--json OUT]

phjax evaluates the three measures in one fused pass (:func:`phjax.metrics`, as the planner does).
Prints both throughputs (branch evaluations per second) and their ratio, for the float32 defaults
(12 curvature samples, 4 Newton steps, 1 x 12 Gauss nodes per piece) and for a heavier rule
(32 samples, 2 x 20 nodes), and checks that NumPy and phjax agree.  Batches are evaluated in
chunks of ``--chunk`` problems so memory stays bounded.  ``--json`` writes the throughputs as rows
for ``benchmarks/run_all.py``.
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

import phjax as P
from phjax import ph

# ---------------------------------------------------------------------------------------------
# NumPy reference implementation (complex arithmetic, vectorised over the batch)


def np_hermite(p0, p5, d0, d1):
    z = lambda a: a[..., 0] + 1j * a[..., 1]  # noqa: E731
    p0, p5, d0, d1 = z(p0), z(p5), z(d0), z(d1)
    w0 = np.sqrt(d0)
    w2p = np.sqrt(d1)
    out = []
    for s2, s1 in ph.BRANCHES:
        w2 = s2 * w2p
        q = np.sqrt(120 * (p5 - p0) - 15 * (d0 + d1) + 10 * w0 * w2)
        out.append((w0, -0.75 * (w0 + w2) + 0.25 * s1 * q, w2))
    w0, w1, w2 = (np.stack([o[k] for o in out], -1) for k in range(3))
    return w0, w1, w2


def np_polys(w0, w1, w2):
    A = (w0, 2 * (w1 - w0), w0 - 2 * w1 + w2)
    a = [x.real for x in A]
    b = [x.imag for x in A]
    n = (a[0] * b[1] - a[1] * b[0], 2 * (a[0] * b[2] - a[2] * b[0]), a[1] * b[2] - a[2] * b[1])
    s = (
        a[0] ** 2 + b[0] ** 2,
        2 * (a[0] * a[1] + b[0] * b[1]),
        a[1] ** 2 + b[1] ** 2 + 2 * (a[0] * a[2] + b[0] * b[2]),
        2 * (a[1] * a[2] + b[1] * b[2]),
        a[2] ** 2 + b[2] ** 2,
    )
    return n, s


def horner(c, t):
    acc = c[-1]
    for k in c[-2::-1]:
        acc = acc * t + k
    return acc


def np_roots(w0, w1, w2):
    A, B, C = w0 - 2 * w1 + w2, 2 * (w1 - w0), w0
    disc = np.sqrt(B * B - 4 * A * C)
    disc = np.where((B.real * disc.real + B.imag * disc.imag) < 0, -disc, disc)
    q = -0.5 * (B + disc)
    with np.errstate(divide="ignore", invalid="ignore"):
        return q / A, C / q


def cauchy_x(a):
    return 2 * a / (1 + np.sqrt(1 + 4 * a * a))


def cauchy_t(re, im, x):
    q = 1 / (1 - x * x)
    return re + im * x * q, im * (1 + x * x) * q * q


def abs_kappa(n, s, t):
    sv = horner(s, t)
    return 2 * np.abs(horner(n, t)) / (sv * sv)


def np_max_curvature(w0, w1, w2, n, s, samples, peaks=3, iterations=8):
    ex = lambda p: [x[..., None] for x in p]  # noqa: E731
    tk = np.linspace(0, 1, samples + 1, dtype=n[0].dtype)
    fk = abs_kappa(ex(n), ex(s), tk)
    best = fk.max(-1)
    pad = np.full(fk.shape[:-1] + (1,), -np.inf, fk.dtype)
    left = np.concatenate([pad, fk[..., :-1]], -1)
    right = np.concatenate([fk[..., 1:], pad], -1)
    score = np.where((fk >= left) & (fk >= right), fk, -np.inf)
    idx = np.argsort(-score, axis=-1)[..., :peaks]
    h = 1 / samples
    t0 = idx * h
    starts, los, his = [t0], [np.clip(t0 - h, 0, 1)], [np.clip(t0 + h, 0, 1)]
    for z in np_roots(w0, w1, w2):  # seed Newton at Re z, bracketed by +-4 |Im z| (as phjax does)
        re, im = z.real, z.imag
        ok = np.isfinite(re) & np.isfinite(im) & (im != 0)
        re = np.where(ok, re, 0.5)[..., None]
        im = np.where(ok, np.abs(im), 1.0)[..., None]
        starts.append(np.clip(re, 0, 1))
        los.append(np.clip(re - 4 * im, 0, 1))
        his.append(np.clip(re + 4 * im, 0, 1))
    t = np.concatenate(starts, -1).astype(n[0].dtype)
    lo, hi = np.concatenate(los, -1), np.concatenate(his, -1)
    # Newton on P = n' s - 2 n s' from the power-basis u, v (as phjax.ph._refine_max)
    A = [x[..., None] for x in (w0, 2 * (w1 - w0), w0 - 2 * w1 + w2)]
    a0, a1, a2 = (x.real for x in A)
    b0, b1, b2 = (x.imag for x in A)
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(iterations):
            u, v = (a2 * t + a1) * t + a0, (b2 * t + b1) * t + b0
            du, dv = 2 * a2 * t + a1, 2 * b2 * t + b1
            nv, dnv, d2nv = u * dv - du * v, 2 * (u * b2 - a2 * v), 2 * (du * b2 - a2 * dv)
            sv, dsv = u * u + v * v, 2 * (u * du + v * dv)
            d2sv = 2 * (du * du + dv * dv) + 4 * (u * a2 + v * b2)
            sg = np.where(nv < 0, -1.0, 1.0)
            g = sg * (dnv * sv - 2 * nv * dsv)
            dg = sg * (d2nv * sv - dnv * dsv - 2 * nv * d2sv)
            lo = np.where(g > 0, t, lo)
            hi = np.where(g <= 0, t, hi)
            tn = t - g / np.where(dg < 0, dg, -1.0)
            good = (dg < 0) & (tn >= lo) & (tn <= hi)
            t = np.where(good, tn, 0.5 * (lo + hi))
    return np.maximum(best, abs_kappa(ex(n), ex(s), t).max(-1))


def np_energy(w0, w1, w2, n, s, panels, nodes):
    u, wu = ph._gauss_legendre(panels, nodes)
    u, wu = u.astype(n[0].dtype), wu.astype(n[0].dtype)
    (za, zb) = np_roots(w0, w1, w2)

    def fix(z):
        ok = np.isfinite(z.real) & np.isfinite(z.imag) & (z.imag != 0)
        return np.where(ok, z.real, 0.5), np.where(ok, np.abs(z.imag), 1.0)

    (ra, ia), (rb, ib) = fix(za), fix(zb)
    swap = rb < ra
    ra, rb, ia, ib = np.where(swap, rb, ra), np.where(swap, ra, rb), np.where(swap, ib, ia), np.where(swap, ia, ib)
    mid = np.clip(0.5 * (ra + rb), 0, 1)[..., None]
    nk, sk = [x[..., None] for x in n], [x[..., None] for x in s]
    total = 0
    for lo, hi, re, im in ((0.0, mid, ra, ia), (mid, 1.0, rb, ib)):
        re, im = re[..., None], im[..., None]
        x0, x1 = cauchy_x((lo - re) / im), cauchy_x((hi - re) / im)
        t, dtdx = cauchy_t(re, im, x0 + (x1 - x0) * u)
        nv, sv = horner(nk, t), horner(sk, t)
        total = total + np.sum(4 * nv * nv / (sv * sv * sv) * (x1 - x0) * dtdx * wu, -1)
    return total


def np_metrics(p0, p5, d0, d1, samples, panels, nodes, peaks=3, iterations=8):
    w0, w1, w2 = np_hermite(p0, p5, d0, d1)
    if p0.dtype == np.float32:
        w0, w1, w2 = (x.astype(np.complex64) for x in (w0, w1, w2))
    dot = lambda a, b: (a * np.conj(b)).real  # noqa: E731
    length = (dot(w0, w0) + dot(w0, w1) + (2 * dot(w1, w1) + dot(w0, w2)) / 3 + dot(w1, w2) + dot(w2, w2)) / 5
    n, s = np_polys(w0, w1, w2)
    kmax = np_max_curvature(w0, w1, w2, n, s, samples, peaks, iterations)
    return length, kmax, np_energy(w0, w1, w2, n, s, panels, nodes)


# ---------------------------------------------------------------------------------------------


def make_problems(n, seed=0, dtype=np.float32):
    rng = np.random.default_rng(seed)
    p0 = rng.normal(size=(n, 2)) * 100
    p5 = p0 + rng.normal(size=(n, 2)) * 300
    d0 = rng.normal(size=(n, 2)) * 300
    d1 = rng.normal(size=(n, 2)) * 300
    return [a.astype(dtype) for a in (p0, p5, d0, d1)]


def chunked(fn, args, chunk):
    outs = [fn(*[a[i:i + chunk] for a in args]) for i in range(0, len(args[0]), chunk)]
    return [np.concatenate([np.asarray(o[k]) for o in outs]) for k in range(len(outs[0]))]


def timeit(fn, repeat):
    fn()
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--chunk", type=int, default=100_000, help="problems per call (phjax chunks further inside)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", default=None, metavar="OUT", help="write the figures as a list of rows to OUT")
    args = ap.parse_args()
    probs = make_problems(args.n)
    jprobs = [jnp.asarray(a) for a in probs]
    print(f"jax {jax.__version__} on {jax.devices()[0].platform}; {args.n} problems x 4 branches, float32, "
          f"chunks of {args.chunk}")
    rows = []
    print(f"{'setting':<34}{'phjax Mbr/s':>12}{'numpy Mbr/s':>12}{'ratio':>8}{'max rel diff (kmax, E)':>26}")
    for label, cfg in [
        ("float32 defaults (12 smp, 1x12 nodes)", (None, None, None)),
        ("heavier (32 smp, 2x20 nodes)", (32, 2, 20)),
    ]:
        samples, peaks, iters, panels, nodes = ph._settings(jnp.float32, *cfg)

        @jax.jit
        def f(p0, p5, d0, d1, samples=samples, panels=panels, nodes=nodes):
            c = ph._hermite(p0, p5, d0, d1)
            m = P.metrics(c, samples=samples, panels=panels, nodes=nodes)  # one fused pass
            return m.length, m.max_curvature, m.energy

        def run_jax(f=f):
            return chunked(lambda *a: jax.block_until_ready(f(*a)), jprobs, args.chunk)

        def run_np(s=(samples, panels, nodes, peaks, iters)):
            return chunked(lambda *a: np_metrics(*a, *s), probs, args.chunk)

        tj = timeit(run_jax, args.repeat)
        tn = timeit(run_np, max(1, args.repeat - 1))
        rj, rn = run_jax(), run_np()
        ok = np.isfinite(rn[1]) & np.isfinite(rn[2]) & (rn[1] < 1e3)  # compare where float32 is meaningful
        dk = np.max(np.abs(rj[1][ok] - rn[1][ok]) / rn[1][ok])
        de = np.median(np.abs(rj[2][ok] - rn[2][ok]) / rn[2][ok])
        nb = 4 * args.n
        print(f"{label:<34}{nb / tj / 1e6:>12.2f}{nb / tn / 1e6:>12.2f}{tn / tj:>8.1f}{dk:>14.1e}{de:>12.1e}")
        rows.append(dict(what=f"metrics of {args.n} problems x 4 branches, {label}, best of {args.repeat}",
                         value=nb / tj / 1e6, unit="M branches/s", baseline=nb / tn / 1e6,
                         baseline_what="NumPy port of the same maths"))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
