"""Fuzz campaign for the curve measures: phjax against a float64 NumPy reference of its own.

    python benchmarks/fuzz.py [--n32 1000000] [--n64 100000] [--energy 100000] [--seed 0] [--json OUT]

Ten kinds of planar PH problems (below) are built with phjax in float32 and in float64 and
measured with :func:`phjax.metrics`.  The reference re-measures the *same* curves (phjax's
preimage coefficients, cast to float64) by an independent method:

* max |kappa|: every real root of the stationarity quintic ``n' sigma - 2 n sigma'`` in [0, 1]
  from the eigenvalues of its companion matrix (NumPy's LAPACK), polished by Newton, plus the end
  points, 513 uniform samples and 161 samples around each root of ``w`` near [0, 1];
* the distance of the roots of ``w`` from [0, 1] (complex128 quadratic formula): a cusp;
* the bending energy: composite 16-point Gauss-Legendre in ``t`` on a mesh graded geometrically
  towards the real part of each root of ``w`` (panel width ~ distance to the root, down to
  ``|Im z| / 4``), on a subset of ``--energy`` curves per dtype.

Printed tables: per kind and dtype the number of curves, NaN results, maxima under-reported
beyond the certified tolerance (float64 ``1e-9``, float32 ``1e-4`` relative), curvatures reported
``+inf`` at a near-cusp, cusps (reference distance below ``16 eps``) with a finite maximum or
energy; the energy's relative error quantiles by the distance to a cusp; float32 against float64
on the same problems; and the scale sweep ``d = 1e-30 .. 1e30`` (float32 and float64).
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

from phjax import ph  # noqa: E402

KINDS = (
    "planner",  # poses in a box, eps in the planner's box [d/15, 2d/3]
    "wide_eps",  # eps log-uniform in [d/1000, 10 d]
    "straight",  # headings along the chord, perturbed by up to 1e-3 rad
    "u_turn",  # the goal heading reversed
    "one_short",  # one tangent 1e-6..1e-2 d long: narrow peaks next to an end point
    "loops",  # both tangents 1..5 d
    "scales",  # planner box, d log-uniform in 1e-30..1e30
    "hermite",  # random complex Hermite data p0, p5, d0, d1
    "near_cusp",  # w = a (t - z1)(t - z2), z1 within 1e-12..1e-1 of [0, 1]
    "reproducers",  # the reproducers, each repeated
)
TOL = {np.float64: 1e-9, np.float32: 1e-4}


# ---------------------------------------------------------------------------------------------
# problems


def _poses(rng, n, d=None):
    d = rng.uniform(200.0, 1000.0, n) if d is None else d
    phi = rng.uniform(-np.pi, np.pi, n)
    start = np.stack([rng.uniform(-1, 1, n) * d, rng.uniform(-1, 1, n) * d, rng.uniform(-np.pi, np.pi, n)], -1)
    goal = start.copy()
    goal[:, 0] += d * np.cos(phi)
    goal[:, 1] += d * np.sin(phi)
    goal[:, 2] = rng.uniform(-np.pi, np.pi, n)
    return start, goal, d, phi


def problems(kind: str, n: int, rng):
    """``("poses", start, goal, eps0, eps1)``, ``("hermite", p0, p5, d0, d1)`` or
    ``("preimage", w0, w1, w2)`` (complex128) for one kind."""
    if kind in ("planner", "scales"):
        d = 10.0 ** rng.uniform(-30, 30, n) if kind == "scales" else None
        start, goal, d, _ = _poses(rng, n, d)
        if kind == "scales":
            start[:, :2] = 0.0
            goal[:, 0], goal[:, 1] = d * np.cos(goal[:, 2] * 0 + 0.9273), d * np.sin(0.9273)
        e0, e1 = rng.uniform(d / 15, 2 * d / 3), rng.uniform(d / 15, 2 * d / 3)
        return ("poses", start, goal, e0, e1)
    if kind == "wide_eps":
        start, goal, d, _ = _poses(rng, n)
        return ("poses", start, goal, d * 10.0 ** rng.uniform(-3, 1, n), d * 10.0 ** rng.uniform(-3, 1, n))
    if kind == "straight":
        start, goal, d, phi = _poses(rng, n)
        start[:, 2] = phi + rng.uniform(-1e-3, 1e-3, n)
        goal[:, 2] = phi + rng.uniform(-1e-3, 1e-3, n)
        return ("poses", start, goal, rng.uniform(d / 15, 2 * d / 3), rng.uniform(d / 15, 2 * d / 3))
    if kind == "u_turn":
        start, goal, d, _ = _poses(rng, n)
        goal[:, 2] = start[:, 2] + np.pi
        return ("poses", start, goal, rng.uniform(d / 15, 2 * d / 3), rng.uniform(d / 15, 2 * d / 3))
    if kind == "one_short":
        start, goal, d, _ = _poses(rng, n)
        short = d * 10.0 ** rng.uniform(-6, -2, n)
        other = rng.uniform(d / 15, 2 * d / 3)
        flip = rng.random(n) < 0.5
        return ("poses", start, goal, np.where(flip, short, other), np.where(flip, other, short))
    if kind == "loops":
        start, goal, d, _ = _poses(rng, n)
        return ("poses", start, goal, d * rng.uniform(1, 5, n), d * rng.uniform(1, 5, n))
    if kind == "hermite":
        z = lambda: rng.normal(size=n) + 1j * rng.normal(size=n)  # noqa: E731
        return ("hermite", z(), z() * 3, z() * 5, z() * 5)
    if kind == "near_cusp":
        r = rng.uniform(-0.05, 1.05, n)
        im = 10.0 ** rng.uniform(-12, -1, n) * rng.choice([-1, 1], n)
        z1 = r + 1j * im
        z2 = rng.uniform(-1, 2, n) + 1j * rng.uniform(-1, 1, n)
        a = (rng.normal(size=n) + 1j * rng.normal(size=n)) * 10.0 ** rng.uniform(-1, 1, n)
        # w = a (t - z1)(t - z2) in Bernstein form: w0 = w(0), w1 = w(0) + w'(0)/2, w2 = w(1)
        w0 = a * z1 * z2
        w1 = w0 - 0.5 * a * (z1 + z2)
        w2 = a * (1 - z1) * (1 - z2)
        return ("preimage", w0, w1, w2)
    if kind == "reproducers":
        rows = [  # (start, goal, eps0, eps1)
            ((-0.006823231391772961, 0.0020166922451683705, -2.7922334519457617),
             (-0.04655392726551316, -0.008568156670230012, -2.9425548497197345), 3.244207788365553e-05,
             0.016926317206415575),
            ((2.1956146, 10.344118, 1.8889148), (-21.462349, 61.319248, 2.2320671), 33.171814, 10.107295),
            ((0.0, 0.0, np.pi / 2), (0.0, 1.0, np.pi / 2), 0.6006, 0.6006),
            ((0.0, 0.0, 0.5236), (0.6, 0.8, 2.0944), 0.2, 0.2),
        ]  # fmt: skip
        idx = np.arange(n) % len(rows)
        start = np.array([rows[i][0] for i in idx])
        goal = np.array([rows[i][1] for i in idx])
        return ("poses", start, goal, np.array([rows[i][2] for i in idx]), np.array([rows[i][3] for i in idx]))
    raise ValueError(kind)


def build(prob, dtype):
    """phjax curves (flat batch) of a problem set in ``dtype``."""
    kind = prob[0]
    if kind == "poses":
        _, start, goal, e0, e1 = prob
        c = ph._from_poses(*(jnp.asarray(x, dtype) for x in (start, goal, e0, e1)))
    elif kind == "hermite":
        pair = lambda z: jnp.asarray(np.stack([z.real, z.imag], -1), dtype)  # noqa: E731
        c = ph._hermite(*(pair(z) for z in prob[1:]))
    else:
        pair = lambda z: jnp.asarray(np.stack([z.real, z.imag], -1), dtype)  # noqa: E731
        w0, w1, w2 = (pair(z) for z in prob[1:])
        c = ph.PHQuintic(jnp.zeros_like(w0), w0, w1, w2, jnp.ones(w0.shape[:-1], bool))
    return jax.tree.map(lambda a: a.reshape((-1,) + a.shape[len(c.batch_shape):]), c)


# ---------------------------------------------------------------------------------------------
# the float64 reference


def _polys(w0, w1, w2):
    A = (w0, 2 * (w1 - w0), w0 - 2 * w1 + w2)
    a = np.stack([x.real for x in A], -1)
    b = np.stack([x.imag for x in A], -1)
    # batched products (ascending coefficients)
    def mul(x, y):
        out = np.zeros(x.shape[:-1] + (x.shape[-1] + y.shape[-1] - 1,))
        for i in range(x.shape[-1]):
            for j in range(y.shape[-1]):
                out[..., i + j] += x[..., i] * y[..., j]
        return out

    def der(x):
        return x[..., 1:] * np.arange(1, x.shape[-1])

    n = mul(a, der(b)) - mul(der(a), b)  # u v' - u' v, degree 2 (stored with 3 terms)
    n = n[..., :3]
    s = mul(a, a) + mul(b, b)
    return a, b, n, s, mul, der


def _horner(c, t):
    acc = c[..., -1:]
    for k in range(c.shape[-1] - 2, -1, -1):
        acc = acc * t + c[..., k : k + 1]
    return acc


def _abs_kappa(n, s, t):
    sv = _horner(s, t)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(sv > 0, 2 * np.abs(_horner(n, t)) / (sv * sv), np.inf)


def w_roots(w0, w1, w2):
    """The two roots of w (complex128; +inf where w is linear or constant)."""
    a, b, c = w0 - 2 * w1 + w2, 2 * (w1 - w0), w0
    disc = np.sqrt(b * b - 4 * a * c)
    q = -0.5 * (b + np.where((np.conj(b) * disc).real >= 0, disc, -disc))
    with np.errstate(divide="ignore", invalid="ignore"):
        z1 = np.where(a != 0, q / a, np.inf)
        z2 = np.where(q != 0, c / q, np.inf)
    return z1, z2


def cusp_distance(w0, w1, w2):
    out = np.full(w0.shape, np.inf)
    for z in w_roots(w0, w1, w2):
        dx = np.maximum(np.maximum(-z.real, z.real - 1), 0)
        d = np.hypot(dx, z.imag)
        out = np.minimum(out, np.where(np.isfinite(d), d, np.inf))
    return out


def _kappa_ld(W, t):
    """|kappa| at t (trailing axis) from the Bernstein coefficients W (3 complex arrays), in the
    precision of W (complex long double for the float64 set)."""
    w0, w1, w2 = (x[:, None] for x in W)
    one_t = 1 - t
    w = w0 * one_t * one_t + 2 * w1 * one_t * t + w2 * t * t
    dw = 2 * ((w1 - w0) * one_t + (w2 - w1) * t)
    s = (w * np.conj(w)).real
    n = (np.conj(w) * dw).imag
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(s > 0, 2 * np.abs(n) / (s * s), np.inf)


def _polish_ld(W, t, steps=4):
    """Newton on P = n' s - 2 n s' in the precision of W."""
    w0, w1, w2 = (x[:, None] for x in W)
    ddw = 2 * (w0 - 2 * w1 + w2)
    for _ in range(steps):
        one_t = 1 - t
        w = w0 * one_t * one_t + 2 * w1 * one_t * t + w2 * t * t
        dw = 2 * ((w1 - w0) * one_t + (w2 - w1) * t)
        cw = np.conj(w)
        s, ds = (w * cw).real, 2 * (cw * dw).real
        d2s = 2 * ((dw * np.conj(dw)).real + (cw * ddw).real)
        n, dn, d2n = (cw * dw).imag, (cw * ddw).imag, (np.conj(dw) * ddw).imag
        p = dn * s - 2 * n * ds
        dp = d2n * s - dn * ds - 2 * n * d2s
        with np.errstate(divide="ignore", invalid="ignore"):
            tn = t - p / dp
        t = np.where(np.isfinite(tn) & (np.abs(tn - t) < 1e-3), np.clip(tn, 0, 1), t)
    return t


def _ref_kmax_chunk(w0, w1, w2, ld):
    a, b, n, s, mul, der = _polys(w0, w1, w2)
    p = mul(der(n), s) - 2 * mul(n, der(s))  # degree 5
    m = len(w0)
    lead = p[:, 5]
    scale = np.max(np.abs(p), axis=-1)
    ok = np.abs(lead) > 1e-14 * scale
    comp = np.zeros((m, 5, 5))
    comp[:, 1:, :-1] = np.eye(4)
    with np.errstate(divide="ignore", invalid="ignore"):
        comp[:, :, -1] = -p[:, :5] / np.where(ok, lead, 1.0)[:, None]
    roots = np.linalg.eigvals(np.where(ok[:, None, None], comp, np.eye(5)[None] * 0.5))
    real = (np.abs(roots.imag) <= 1e-6 * np.maximum(1, np.abs(roots))) & ok[:, None]
    t = np.where(real, np.clip(roots.real, 0, 1), 0.0)
    z = np.stack(w_roots(w0, w1, w2), -1)
    zr = np.where(np.isfinite(z), z, 0.5 + 0j)
    loc = (zr.real[..., None] + np.abs(zr.imag)[..., None] * np.linspace(-8, 8, 161)).reshape(m, -1)
    grid = np.broadcast_to(np.linspace(0, 1, 513), (m, 513))
    cand = np.clip(np.concatenate([t, np.clip(zr.real, 0, 1), grid, loc, np.zeros((m, 1)), np.ones((m, 1))], -1), 0, 1)
    if ld:  # the float64 set: candidates polished and evaluated in long double
        W = tuple(x.astype(np.clongdouble) for x in (w0, w1, w2))
        cand = cand.astype(np.longdouble)
        cand[:, :7] = _polish_ld(W, cand[:, :7])
    else:
        W = (w0, w1, w2)
        cand[:, :7] = _polish_ld(W, cand[:, :7])
    return np.max(_kappa_ld(W, cand), axis=-1).astype(np.float64)


def ref_max_curvature(w0, w1, w2, ld=True, chunk=5000):
    out = np.empty(w0.shape)
    for i in range(0, w0.size, chunk):
        sl = slice(i, i + chunk)
        out[sl] = _ref_kmax_chunk(w0[sl], w1[sl], w2[sl], ld)
    return out


def ref_energy(w0, w1, w2, chunk=2000):
    out = np.empty(w0.shape)
    for i in range(0, w0.size, chunk):
        sl = slice(i, i + chunk)
        out[sl] = _ref_energy_chunk(w0[sl], w1[sl], w2[sl])
    return out


def _ref_energy_chunk(w0, w1, w2, nodes=16, levels=56):
    """int 4 n^2 / s^3 dt on a mesh graded towards each root of w (see the module docstring):
    panel edges at Re z +- |Im z| 2^j / 4, j < levels, and 9 uniform edges."""
    m = len(w0)
    z = np.stack(w_roots(w0, w1, w2), -1)
    zr = np.where(np.isfinite(z), z, 0.5 + 0.5j)
    edges = [np.zeros((m, 1)), np.ones((m, 1)), np.linspace(0, 1, 9)[None].repeat(m, 0)]
    for k in range(2):
        r, h = zr[:, k].real[:, None], np.maximum(np.abs(zr[:, k].imag), 1e-300)[:, None]
        g = h * 0.25 * 2.0 ** np.arange(levels)[None]
        edges += [r, r - g, r + g]
    e = np.sort(np.clip(np.concatenate(edges, -1), 0, 1), axis=-1)
    x, wt = np.polynomial.legendre.leggauss(nodes)
    lo, hi = e[:, :-1, None], e[:, 1:, None]
    t = (lo + (x + 1) * 0.5 * (hi - lo)).reshape(m, -1)
    wts = (wt * 0.5 * (hi - lo)).reshape(m, -1)
    W = (w0[:, None], w1[:, None], w2[:, None])
    one_t = 1 - t
    w = W[0] * one_t * one_t + 2 * W[1] * one_t * t + W[2] * t * t
    dw = 2 * ((W[1] - W[0]) * one_t + (W[2] - W[1]) * t)
    sv = (w * np.conj(w)).real
    nv = (np.conj(w) * dw).imag
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        f = np.where(sv > 0, 4 * nv * nv / (sv * sv * sv), np.inf)
    return np.sum(np.where(wts > 0, f * wts, 0.0), axis=-1)


# ---------------------------------------------------------------------------------------------
# the campaign


def _c128(c):
    z = lambda a: np.asarray(a, np.float64)[..., 0] + 1j * np.asarray(a, np.float64)[..., 1]  # noqa: E731
    return z(c.w0), z(c.w1), z(c.w2)


def run_dtype(dtype, n_total, n_energy, rng, rows, kinds=KINDS, failures=None):
    per = max(1, n_total // len(kinds))
    e_per = max(1, n_energy // len(kinds))
    tol = TOL[dtype]
    eps = np.finfo(dtype).eps
    ctol = ph.CUSP_TOLERANCE[np.dtype(dtype).itemsize >= 8]
    energy_rows = []
    for kind in kinds:
        prob = problems(kind, per if kind != "reproducers" else 64, rng)
        c = build(prob, dtype)
        m = jax.block_until_ready(ph.metrics(c))
        km, en, le, ro = (np.asarray(x, np.float64) for x in (m.max_curvature, m.energy, m.length, m.rotation_index))
        valid = np.asarray(c.valid)
        w0, w1, w2 = _c128(c)
        ref = ref_max_curvature(w0, w1, w2, ld=np.dtype(dtype).itemsize >= 8)
        dist = cusp_distance(w0, w1, w2)
        nan = int(np.sum(valid & (np.isnan(km) | np.isnan(en) | np.isnan(le) | np.isnan(ro))))
        fin = valid & np.isfinite(km) & np.isfinite(ref)
        with np.errstate(divide="ignore", invalid="ignore"):
            under = np.where(fin, (ref - km) / ref, 0.0)
        cusp = valid & (dist <= 16 * eps)
        row = dict(dtype=np.dtype(dtype).name, kind=kind, curves=int(valid.sum()), nan=nan,
                   under=int(np.sum(under > tol)), worst_under=float(np.max(under, initial=0.0)),
                   inf_near_cusp=int(np.sum(valid & ~np.isfinite(km))),
                   inf_far=int(np.sum(valid & ~np.isfinite(km) & (dist > ctol) & np.isfinite(ref))),
                   finite_cusps=int(np.sum(cusp & (np.isfinite(km) | np.isfinite(en)))),
                   cusps=int(cusp.sum()))  # fmt: skip
        rows.append(row)
        if failures is not None:
            bad = (under > tol) | (cusp & (np.isfinite(km) | np.isfinite(en)))
            failures.append(dict(dtype=row["dtype"], kind=kind, w0=w0[bad], w1=w1[bad], w2=w2[bad],
                                 reported=km[bad], energy=en[bad], reference=ref[bad], distance=dist[bad]))
        sub = np.flatnonzero(valid & np.isfinite(en))[:e_per]
        if sub.size:
            er = ref_energy(w0[sub], w1[sub], w2[sub])
            with np.errstate(divide="ignore", invalid="ignore"):
                # relative error; for a nearly straight curve (E L < 1) relative to 1 / L instead
                rel = np.abs(en[sub] - er) / np.maximum(er, 1.0 / le[sub])
            energy_rows.append((dist[sub], rel))
    return energy_rows


def energy_table(dtype, energy_rows):
    dist = np.concatenate([d for d, _ in energy_rows])
    rel = np.concatenate([r for _, r in energy_rows])
    out = []
    bins = [0, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, np.inf]
    for lo, hi in zip(bins[:-1], bins[1:]):
        sel = (dist >= lo) & (dist < hi) & np.isfinite(rel)
        if sel.sum() == 0:
            continue
        r = rel[sel]
        out.append(dict(dtype=np.dtype(dtype).name, dist=f"[{lo:g}, {hi:g})", n=int(sel.sum()),
                        median=float(np.median(r)), p99=float(np.quantile(r, 0.99)), max=float(r.max())))
    return out


def f32_vs_f64(rng, n):
    out = []
    for kind in ("planner", "wide_eps", "u_turn", "loops"):
        prob = problems(kind, n, rng)
        m32 = ph.metrics(build(prob, np.float32))
        m64 = ph.metrics(build(prob, np.float64))
        for field in ("length", "max_curvature", "energy", "rotation_index"):
            a, b = np.asarray(getattr(m32, field), np.float64), np.asarray(getattr(m64, field))
            ok = np.isfinite(a) & np.isfinite(b) & (b != 0)
            r = np.abs(a[ok] - b[ok]) / np.abs(b[ok])
            out.append(dict(kind=kind, field=field, n=int(ok.sum()), median=float(np.median(r)),
                            p99=float(np.quantile(r, 0.99)), max=float(r.max())))
    return out


def scale_sweep():
    """One problem (start (0, 0, 30 deg), goal d (0.6, 0.8, 120 deg), eps d/5) at d = 1e-30..1e30."""
    out = []
    for dtype in (np.float32, np.float64):
        ds = 10.0 ** np.arange(-30, 31, dtype=np.float64)
        start = np.zeros((ds.size, 3))
        start[:, 2] = 0.5236
        goal = np.stack([0.6 * ds, 0.8 * ds, np.full(ds.size, 2.0944)], -1)
        c = ph._from_poses(*(jnp.asarray(x, dtype) for x in (start, goal, ds / 5, ds / 5)))
        m = ph.metrics(c)
        base = np.flatnonzero(ds == 1.0)[0]
        scale = {"length": ds, "max_curvature": 1 / ds, "energy": 1 / ds, "rotation_index": np.ones_like(ds)}
        row = dict(dtype=np.dtype(dtype).name)
        for field, sc in scale.items():
            v = np.asarray(getattr(m, field), np.float64) / sc[:, None]
            row[f"{field}_nan"] = int(np.isnan(v).sum())
            fin = np.isfinite(v[base])
            dev = np.abs(v[:, fin] - v[base, fin]) / np.abs(v[base, fin])
            row[f"{field}_dev"] = float(np.nanmax(dev)) if np.all(np.isfinite(v[:, fin])) else float("inf")
        out.append(row)
    return out


def _print(title, rows):
    if not rows:
        return
    print(f"\n## {title}\n")
    keys = list(rows[0])
    print("| " + " | ".join(keys) + " |")
    print("|" + "---|" * len(keys))
    for r in rows:
        print("| " + " | ".join(f"{v:.3g}" if isinstance(v, float) else str(v) for v in r.values()) + " |")


def _dump(path, failures):
    """The failing curves of every (dtype, kind) in one .npz, keys ``{dtype}_{kind}_{field}``."""
    arrays = {f"{f['dtype']}_{f['kind']}_{k}": v for f in failures for k, v in f.items() if k not in ("dtype", "kind")}
    np.savez(path, **arrays)
    print(f"failing curves: {sum(f['w0'].size for f in failures)} written to {path}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n32", type=int, default=1_000_000)
    ap.add_argument("--n64", type=int, default=100_000)
    ap.add_argument("--energy", type=int, default=100_000, help="curves per dtype with the energy reference")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    ap.add_argument("--kinds", nargs="+", choices=KINDS, default=list(KINDS), help="a subset of the kinds")
    ap.add_argument("--dump-failures", default=None, metavar="NPZ",
                    help="write the failing curves (preimage w0, w1, w2 as complex128, reported and "
                         "reference values) to this .npz file")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    rows, energy, failures = [], [], []
    for dtype, n in ((np.float64, args.n64), (np.float32, args.n32)):
        if n > 0:
            energy += energy_table(dtype, run_dtype(dtype, n, min(args.energy, n), rng, rows, args.kinds, failures))
    res = dict(measures=rows, energy=energy, f32_vs_f64=f32_vs_f64(rng, 2000), scales=scale_sweep())
    _print("max |kappa| and cusps (under: reported below the reference by more than the tolerance)", rows)
    _print("bending energy: relative error against the graded Gauss reference, by distance to a cusp", energy)
    _print("float32 against float64 on the same problems (relative difference)", res["f32_vs_f64"])
    _print("scale sweep d = 1e-30..1e30 (NaN count and max relative deviation from d = 1)", res["scales"])
    tot = lambda k: sum(r[k] for r in rows)  # noqa: E731
    print(f"\ntotal: NaN {tot('nan')}, under-reported {tot('under')}, finite cusps {tot('finite_cusps')}"
          f"  ({time.perf_counter() - t0:.0f} s)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1)
    if args.dump_failures:
        _dump(args.dump_failures, failures)
    return res


if __name__ == "__main__":
    main()
