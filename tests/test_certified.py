"""Certified measures (docs/geometry.md): the maximum curvature is never under-reported, cusps are
+inf in both dtypes, the measures are scale-free, the energy meets its stated tolerance, and
values beyond the dtype's range are refused by name.  References are independent: companion-
matrix roots of the stationarity quintic (NumPy/LAPACK) with dense samples, and adaptive
quadrature."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

import phjax as P
from phjax import ph

F32, F64 = np.float32, np.float64
N = 512  # curves per batch: one compiled shape per dtype for the whole file


def _c128(c):
    z = lambda a: np.asarray(a, F64)[..., 0] + 1j * np.asarray(a, F64)[..., 1]  # noqa: E731
    return z(c.w0).ravel(), z(c.w1).ravel(), z(c.w2).ravel()


def _kappa(w, t):
    w0, w1, w2 = (x[:, None] for x in w)
    one_t = 1 - t
    ww = w0 * one_t**2 + 2 * w1 * one_t * t + w2 * t * t
    dw = 2 * ((w1 - w0) * one_t + (w2 - w1) * t)
    s = np.abs(ww) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(s > 0, 2 * np.abs((np.conj(ww) * dw).imag) / (s * s), np.inf)


def reference_max_curvature(w):
    """max |kappa| over the companion-matrix roots of P = n' s - 2 n s' in [0, 1] (polished in
    long double), the end points and 2001 samples."""
    w0, w1, w2 = w
    m = len(w0)
    A = (w0, 2 * (w1 - w0), w0 - 2 * w1 + w2)
    a = np.stack([x.real for x in A], -1)
    b = np.stack([x.imag for x in A], -1)
    pm = np.polynomial.polynomial
    roots = np.zeros((m, 5))
    for k in range(m):
        n = pm.polysub(pm.polymul(a[k], pm.polyder(b[k])), pm.polymul(pm.polyder(a[k]), b[k]))
        s = pm.polyadd(pm.polymul(a[k], a[k]), pm.polymul(b[k], b[k]))
        p = pm.polysub(pm.polymul(pm.polyder(n), s), 2 * pm.polymul(n, pm.polyder(s)))
        r = pm.polyroots(p) if np.any(p != 0) else np.array([])
        r = r[(np.abs(r.imag) < 1e-6) & (r.real > -1e-9) & (r.real < 1 + 1e-9)].real
        roots[k, : min(5, r.size)] = np.clip(r[:5], 0, 1)
    W = tuple(x.astype(np.clongdouble) for x in w)
    t = np.concatenate([roots, np.linspace(0, 1, 2001)[None].repeat(m, 0)], -1).astype(np.longdouble)
    ddw = 2 * (W[0] - 2 * W[1] + W[2])[:, None]
    for _ in range(4):  # Newton on P in long double, the roots only
        tr = t[:, :5]
        one_t = 1 - tr
        ww = W[0][:, None] * one_t**2 + 2 * W[1][:, None] * one_t * tr + W[2][:, None] * tr * tr
        dw = 2 * ((W[1] - W[0])[:, None] * one_t + (W[2] - W[1])[:, None] * tr)
        cw = np.conj(ww)
        s, ds = (ww * cw).real, 2 * (cw * dw).real
        d2s = 2 * ((dw * np.conj(dw)).real + (cw * ddw).real)
        n, dn, d2n = (cw * dw).imag, (cw * ddw).imag, (np.conj(dw) * ddw).imag
        with np.errstate(divide="ignore", invalid="ignore"):
            tn = tr - (dn * s - 2 * n * ds) / (d2n * s - dn * ds - 2 * n * d2s)
        t[:, :5] = np.where(np.isfinite(tn) & (np.abs(tn - tr) < 1e-3), np.clip(tn, 0, 1), tr)
    return np.max(_kappa(W, t), axis=-1).astype(F64)


def random_problems(seed, n=N // 4):
    """Planner-box problems and harder ones (short tangents, loops): (start, goal, eps0, eps1)."""
    rng = np.random.default_rng(seed)
    d = rng.uniform(200, 1000, n)
    b = rng.uniform(-np.pi, np.pi, n)
    start = np.c_[rng.uniform(-500, 500, (n, 2)), rng.uniform(-np.pi, np.pi, n)]
    goal = np.c_[start[:, 0] + d * np.cos(b), start[:, 1] + d * np.sin(b), rng.uniform(-np.pi, np.pi, n)]
    box = rng.uniform(1 / 15, 2 / 3, (n, 2))  # the planner's box, and wild lengths for half
    e = d[:, None] * np.where(rng.random((n, 1)) < 0.5, box, 10.0 ** rng.uniform(-4, 0.7, (n, 2)))
    return start, goal, e[:, 0], e[:, 1]


@pytest.mark.parametrize("dtype,tol", [(F64, 1e-9), (F32, 1e-4)])
def test_max_curvature_is_never_under_reported(dtype, tol):
    c = P.from_poses(*(jnp.asarray(x, dtype) for x in random_problems(3)))
    km = np.asarray(P.max_curvature(c), F64).ravel()
    ref = reference_max_curvature(_c128(c))
    fin = np.isfinite(ref)
    assert np.all(km[fin] >= ref[fin] * (1 - tol))
    # and tight where the curve is regular (the rounding bound's margin only)
    length = np.asarray(P.arc_length(c), F64).ravel()
    regular = fin & (ref * length < 50.0)  # no near-cusp peak: turning radius above L / 50
    assert regular.sum() > 100
    np.testing.assert_allclose(km[regular], ref[regular], rtol=1e-9 if dtype == F64 else 2e-3)


def test_narrow_peak_next_to_an_end_point_is_found():
    """The issue's F1 reproducer: sampling kept the end point (110.048)."""
    c = P.from_poses(jnp.array([-0.006823231391772961, 0.0020166922451683705, -2.7922334519457617]),
                     jnp.array([-0.04655392726551316, -0.008568156670230012, -2.9425548497197345]),
                     3.244207788365553e-05, 0.016926317206415575)  # fmt: skip
    km = np.asarray(P.max_curvature(c))
    ref = reference_max_curvature(_c128(c))
    assert km[0] == pytest.approx(ref[0], rel=1e-9) and km[0] > 118.447
    assert np.all(km >= ref * (1 - 1e-9))


def test_float32_near_cusp_is_infinite():
    """F2: a float32 branch whose speed vanishes to rounding: +inf curvature and energy."""
    start = np.array([2.1956146, 10.344118, 1.8889148], F32)
    goal = np.array([-21.462349, 61.319248, 2.2320671], F32)
    c = P.from_poses(start, goal, np.float32(33.171814), np.float32(10.107295))
    m = P.metrics(c)
    assert np.isinf(m.max_curvature[2]) and np.isinf(m.energy[2])
    assert np.all(np.isfinite(np.asarray(m.rotation_index)))


def test_float32_cusp_beyond_the_root_tolerance_has_infinite_energy():
    """Two float32 branches of the fuzz campaign (near_cusp kind) whose root of w is 1.3e-9 and
    2.8e-11 from [0, 1] but computed in float32 ~100 eps away (beyond CUSP_TOLERANCE): the
    certified curvature bound is +inf, and so must be the energy, in metrics and bending_energy."""
    ws = [[(-0.9667105674743652, 1.0612126588821411), (0.20319075882434845, 2.1848883628845215),
           (-0.04270658642053604, -0.971595048904419)],
          [(-0.09705527871847153, -0.0028043228667229414), (-0.18097858130931854, -8.644445915706456e-05),
           (0.006053268909454346, 3.6558692499966128e-06)]]  # fmt: skip
    w0, w1, w2 = (np.array([w[k] for w in ws], F32) for k in range(3))
    c = ph.PHQuintic(np.zeros_like(w0), w0, w1, w2, np.ones(2, bool))
    m = P.metrics(c)
    assert np.all(np.isinf(m.max_curvature)) and np.all(np.isinf(m.energy))
    assert np.all(np.isinf(P.bending_energy(c)))


@pytest.mark.parametrize("dtype", [F32, F64])
@pytest.mark.parametrize("root", [0.0, 0.37, 1.0])
def test_exact_cusp_is_infinite_and_a_near_one_is_a_bound(dtype, root):
    """w = a (t - z1)(t - z2) with z1 on [0, 1] (a cusp) or 1e-3 above it (a near-cusp)."""
    z2, a = 0.4 + 1.3j, 0.7 - 0.2j
    ws = []
    for z1 in (root, root + 1e-3j):
        w0 = a * z1 * z2
        ws.append((w0, w0 - 0.5 * a * (z1 + z2), a * (1 - z1) * (1 - z2)))
    pair = lambda z: np.array([[z[0].real, z[0].imag], [z[1].real, z[1].imag]], dtype)  # noqa: E731
    w0, w1, w2 = (pair([ws[0][k], ws[1][k]]) for k in range(3))
    c = ph.PHQuintic(np.zeros_like(w0), w0, w1, w2, np.ones(2, bool))
    m = P.metrics(c)
    assert np.isinf(m.max_curvature[0]) and np.isinf(m.energy[0])
    assert np.isfinite(m.max_curvature[1])
    ref = reference_max_curvature(_c128(c))[1]
    assert float(m.max_curvature[1]) >= ref * (1 - (1e-9 if dtype == F64 else 1e-4))


def _quad_energy(w, i):
    W = tuple(x[i] for x in w)

    def f(t):
        ww = W[0] * (1 - t) ** 2 + 2 * W[1] * (1 - t) * t + W[2] * t * t
        dw = 2 * ((W[1] - W[0]) * (1 - t) + (W[2] - W[1]) * t)
        return 4 * ((np.conj(ww) * dw).imag) ** 2 / np.abs(ww) ** 6

    a, b, c0 = W[0] - 2 * W[1] + W[2], 2 * (W[1] - W[0]), W[0]
    pts = sorted({min(max(z.real, 0.0), 1.0) for z in np.roots([a, b, c0])} - {0.0, 1.0})
    return quad(f, 0, 1, points=pts or None, limit=500, epsabs=0, epsrel=1e-12)[0]


def test_energy_on_the_shared_root_branch():
    """F3: both roots of w with real part 1/2, one far (Im 20) and one near (Im 0.0125): the far
    root's Cauchy map took a piece (+1.29e-4); each piece now uses the nearer root."""
    c = P.from_poses(jnp.array([0.0, 0.0, np.pi / 2]), jnp.array([0.0, 1.0, np.pi / 2]), 0.6006, 0.6006)
    e = np.asarray(P.bending_energy(c))
    w = _c128(c)
    assert e[2] == pytest.approx(_quad_energy(w, 2), rel=1e-10)


def test_float32_energy_with_a_root_far_from_its_piece_next_to_the_axis():
    """A float32 curve of the fuzz campaign (seed 23, kind "loops") whose root of w at
    -0.339 + 3.4e-6 i takes the piece [0, 0.18]: its Cauchy variable is within 5e-6 of 1, and
    1 - x^2 formed from x put the 12 nodes on 28 representable values (energy 1.7e-4 off).  With
    1 - x and 1 + x carried from the piece's ends the energy is float32-exact."""
    w = [(53.1854, 41.97146), (88.59938, 87.62958), (-129.3497, 37.75154)]
    pair = lambda z: jnp.asarray([z], F32)  # noqa: E731
    c = P.PHQuintic(jnp.zeros((1, 2), F32), *(pair(z) for z in w), jnp.ones((1,), bool))
    roots = np.roots([complex(*w[0]) - 2 * complex(*w[1]) + complex(*w[2]),
                      2 * (complex(*w[1]) - complex(*w[0])), complex(*w[0])])  # fmt: skip
    near = roots[np.argmin(np.abs(roots.imag))]
    assert near.real < -0.3 and abs(near.imag) < 1e-5  # far from [0, 1], next to the real axis
    ref = _quad_energy(_c128(c), 0)
    assert float(P.bending_energy(c)[0]) == pytest.approx(ref, rel=2e-6)
    assert float(P.metrics(c, small=True).energy[0]) == pytest.approx(ref, rel=2e-6)


@pytest.mark.parametrize("dtype", [F32, F64])
def test_energy_within_its_stated_tolerance(dtype):
    c = P.from_poses(*(jnp.asarray(x, dtype) for x in random_problems(4, 16)))
    e = np.asarray(P.bending_energy(c), F64).ravel()
    length = np.asarray(P.arc_length(c), F64).ravel()
    w = _c128(c)
    roots = np.stack([np.roots([a, b, c0]) if abs(a) > 0 else np.array([np.inf, np.inf])
                      for a, b, c0 in zip(w[0] - 2 * w[1] + w[2], 2 * (w[1] - w[0]), w[0])])  # fmt: skip
    dist = np.min(np.hypot(np.maximum(np.maximum(-roots.real, roots.real - 1), 0), roots.imag), axis=-1)
    checked = 0
    for i in range(len(e)):
        # docs/geometry.md: float64 1e-8 beyond 1e-1 from a cusp and 1e-2 down to 1e-3; float32
        # 5e-5 beyond 1e-1 (nearer, float32's error follows the curve's conditioning: no bound)
        if not np.isfinite(e[i]) or dist[i] < (1e-3 if dtype == F64 else 1e-1):
            continue
        ref = _quad_energy(w, i)
        err = abs(e[i] - ref) / max(ref, 1.0 / length[i])
        tol = (1e-8 if dist[i] >= 0.1 else 1e-2) if dtype == F64 else 5e-5
        assert err < tol, (i, dist[i], e[i], ref)
        checked += 1
    assert checked > (30 if dtype == F64 else 12)


@pytest.mark.parametrize("dtype", [F32, F64])
def test_measures_are_scale_free(dtype):
    """One problem at d = 1e-30..1e30: no NaN, the same answer to the dtype's rounding, and at
    d = 4^k exactly the same bits (the normalisation scales by exact powers of two)."""
    d = np.concatenate([10.0 ** np.arange(-30, 31, 6), 4.0 ** np.arange(-40, 41, 20)])
    start = np.c_[np.zeros((d.size, 2)), np.full(d.size, 0.5236)]
    goal = np.c_[0.6 * d, 0.8 * d, np.full(d.size, 2.0944)]
    m = P.metrics(P.from_poses(*(np.asarray(x, dtype) for x in (start, goal, d / 5, d / 5))))
    scaled = {"length": 1 / d, "max_curvature": d, "energy": d, "rotation_index": np.ones_like(d)}
    base = np.flatnonzero(d == 1.0)[0]
    for field, sc in scaled.items():
        v = np.asarray(getattr(m, field), F64) * sc[:, None]
        assert np.all(np.isfinite(v)), field
        np.testing.assert_allclose(v, np.broadcast_to(v[base], v.shape), rtol=2e-3 if dtype == F32 else 1e-12)
        pow4 = np.flatnonzero(np.isin(d, 4.0 ** np.arange(-40, 41, 20)))
        got = np.asarray(getattr(m, field))[pow4] * np.asarray(sc[pow4, None], dtype)
        assert np.array_equal(got, np.broadcast_to(got[len(pow4) // 2], got.shape)), field


def test_values_beyond_the_dtype_range_are_refused_by_name():
    with pytest.raises(ValueError, match="goal"):
        P.from_poses(np.array([0, 0, 0.5236], F32), np.array([3e38, 0, 0], F32), np.float32(1.0), np.float32(1.0))
    with pytest.raises(ValueError, match="goal"):  # (float64 here: the suite runs with x64)
        P.plan(np.array([0, 0, 0.5236]), np.array([1e303, 0, 0]), kappa_max=0.02, seed=0)
    with pytest.raises(ValueError, match="eps0"):
        P.from_poses(np.array([0, 0, 0], F32), np.array([1, 0, 0], F32), np.float32(1e35), np.float32(1.0))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), log_scale=st.floats(-20, 20), f32=st.booleans())
def test_fuzz_no_nan_and_never_below_the_samples(seed, log_scale, f32):
    """Random Hermite data at any scale: no NaN in any measure, and the maximum curvature never
    below a dense float64 sample of the same curve's curvature (both dtypes; one compiled shape)."""
    dtype = F32 if f32 else F64
    rng = np.random.default_rng(seed)
    scale = 10.0**log_scale
    z = lambda k: rng.normal(size=(N // 4, 2)) * k * scale  # noqa: E731
    c = P.hermite(*(np.asarray(x, dtype) for x in (z(1), z(3) + scale, z(5), z(5))))
    m = P.metrics(c)
    for field in ("length", "max_curvature", "energy", "rotation_index"):
        assert not np.any(np.isnan(np.asarray(getattr(m, field)))), field
    # dense samples of the same coefficients in float64 (the float32 curvature() itself rounds)
    dense = np.max(_kappa(_c128(c), np.linspace(0, 1, 257)), axis=-1)
    km = np.asarray(m.max_curvature, F64).ravel()
    ok = np.isfinite(dense)
    assert np.all(km[ok] >= dense[ok] * (1 - (1e-9 if dtype == F64 else 1e-4)))


# Curves the full fuzz campaign (benchmarks/fuzz.py, near_cusp / one_short / straight kinds) found
# under-reported or with a finite maximum at a cusp before the root chain's Laguerre steps, its
# seeds beside a narrow peak and the stable square root of the roots of w: preimages (w0, w1, w2).
_CAMPAIGN_32 = [
    [(-0.0018187376, 0.0058215237), (-0.04856118, 0.15876271), (0.28328946, 0.18318881)],
    [(-0.4597947, -2.0297241), (0.7862939, -1.0541544), (0.04721828, -0.0628886)],
    [(0.06194961, 0.36263305), (-0.17304103, 0.15823427), (-0.005664255, 0.005142214)],
    [(-1.7895956, -0.47232568), (0.055430334, -0.036361545), (0.0055298973, 0.005737376)],
    [(-0.00018831142, -0.0001603055), (-0.0404224, -0.034411203), (-0.085855454, 0.035384882)],
    [(-0.031385947, -0.011272597), (-0.769103, -0.2763581), (-0.34337568, -1.2336006)],
    [(0.0019518771, 0.005218424), (-0.0041127433, -0.029553017), (-0.0015023664, 0.14546844)],
    [(-1.0784845, 4.9418135), (0.57485855, 3.5009072), (-0.30640867, -5.1091704)],
    [(1.1734914, -0.21986115), (0.11066981, -0.58506775), (0.0018810221, -0.009914819)],
    [(-0.30567685, -0.038388375), (-0.08044746, -0.17267583), (-0.0029837613, -0.0064408933)],
    [(-0.116065584, 0.10879912), (0.01724757, 0.09926226), (0.0005090662, 0.0029241021)],
    [(-0.3194612, -0.85768896), (0.44479245, -0.47675356), (-0.6192809, 2.9869905)],
    [(0.3459574, 0.13470092), (-0.022064809, -0.020127106), (-0.00080858945, -0.0006898087)],
    [(-0.89492476, 2.5272045), (0.60174376, -1.3169135), (-0.3843695, 0.6606842)],
    [(-0.4181477, 0.2300032), (0.029652992, -4.333753e-05), (-0.0005814666, -0.0023816116)],
    [(22.557074, -6.3510666), (16.274076, 1.5541584), (-8.919658, -0.3796733)],
    [(1.1440068e-05, 3.0063271e-05), (0.00010726359, 0.00032019085), (-0.0031021584, -0.005981634)],
    [(-0.20291448, 0.60039324), (0.060201496, 0.51368785), (-0.017857105, -0.35173854)],
    [(1.94609, -3.848311), (1.828823, -0.13005157), (0.034929823, -0.0024358814)],
    [(42.969353, -9.455904), (22.104637, 6.1474586), (0.609678, 0.16956832)],
    [(0.32290953, 0.11010162), (31.847782, 10.832911), (49.137688, -26.498953)],
    [(21.828278, 0.01171875), (15.923354, -0.008148108), (-24.087181, 0.0055242716)],
    [(34.366684, 0.0), (48.10986, -0.02631288), (-18.964153, 0.00956832)],
    [(25.252234, -0.0055242716), (63.597534, -0.045048986), (-30.827766, 0.021395413)],
]
_CAMPAIGN_64 = [
    [(-0.02123498811541322, -0.05485987820325357),
     (0.0021237438007517574, 0.012055688449686242), (-1.0362314915312193e-05, -0.00262510128851993)],
    [(-0.4032075870077806, -0.28466124425036),
     (1.8560734383749016, 0.7846271762036496), (-7.960177948332008, -2.04514438089004)],
]


def _cusp_distance(w):
    """Distance of the nearer root of w (complex128 quadratic formula) from [0, 1]."""
    w0, w1, w2 = w
    a, b, c = w0 - 2 * w1 + w2, 2 * (w1 - w0), w0
    disc = np.sqrt(b * b - 4 * a * c)
    q = -0.5 * (b + np.where((np.conj(b) * disc).real >= 0, disc, -disc))
    out = np.full(w0.shape, np.inf)
    for z in (q / a, c / q):
        out = np.minimum(out, np.hypot(np.maximum(np.maximum(-z.real, z.real - 1), 0), z.imag))
    return out


@pytest.mark.parametrize("small", [False, True], ids=["batched", "small"])
@pytest.mark.parametrize("dtype,rows,tol", [(F32, _CAMPAIGN_32, 1e-4), (F64, _CAMPAIGN_64, 1e-9)])
def test_fuzz_campaign_failures_are_certified(dtype, rows, tol, small):
    """Never below the reference beyond the tolerance, and +inf (curvature and energy) where the
    reference puts a root of w within 16 eps of [0, 1]; in both layouts of the root chain (the
    small one packs the intervals, as a single plan's population uses it)."""
    w0, w1, w2 = (np.array([r[k] for r in rows], dtype) for k in range(3))
    c = ph.PHQuintic(np.zeros_like(w0), w0, w1, w2, np.ones(len(rows), bool))
    m = P.metrics(c, small=small)
    km = np.asarray(m.max_curvature, F64)
    w = _c128(c)
    cusp = _cusp_distance(w) <= 16 * np.finfo(dtype).eps
    assert cusp.sum() < len(rows) and (cusp.sum() > 0 or dtype == F64)
    assert np.all(np.isinf(km[cusp])) and np.all(np.isinf(np.asarray(m.energy)[cusp]))
    ref = reference_max_curvature(w)
    fin = ~cusp & np.isfinite(ref)
    assert np.all(km[fin] >= ref[fin] * (1 - tol))


@pytest.mark.parametrize("dtype", [F32, F64])
def test_root_of_w_beside_the_real_axis_is_accurate(dtype):
    """The roots of w from a nearly real discriminant: |Im z| to a few eps of |z| (the textbook
    complex square root cancels there and loses half the digits), so the cusp test is sharp."""
    rng = np.random.default_rng(11)
    re = rng.uniform(0.05, 0.95, 64)
    im = 10.0 ** rng.uniform(-9, -3, 64) * rng.choice([-1, 1], 64)
    z1, z2 = re + 1j * im, rng.uniform(-2, 3, 64) + 1j * rng.uniform(0.5, 1, 64)
    a = rng.normal(size=64) + 1j * rng.normal(size=64)
    w0, w1, w2 = a * z1 * z2, a * z1 * z2 - 0.5 * a * (z1 + z2), a * (1 - z1) * (1 - z2)
    pair = lambda z: np.stack([z.real, z.imag], -1).astype(dtype)  # noqa: E731
    c = ph.PHQuintic(np.zeros((64, 2), dtype), pair(w0), pair(w1), pair(w2), np.ones(64, bool))
    exact = np.stack([z1, z2])
    wd = _c128(c)  # the rounded preimage: its own exact roots, to compare like with like
    a_, b_, c_ = wd[0] - 2 * wd[1] + wd[2], 2 * (wd[1] - wd[0]), wd[0]
    ref = np.stack([np.roots([a_[k], b_[k], c_[k]]) for k in range(64)], -1)
    got = ph._w_roots_real_parts(ph.power_coefficients(c))  # what near_cusp tests
    eps = np.finfo(dtype).eps
    for re_k, im_k in got:
        z = np.asarray(re_k, F64) + 1j * np.asarray(im_k, F64)
        err = np.min(np.abs(ref - z[None]), axis=0)
        assert np.all(err <= 64 * eps * np.max(np.abs(ref), axis=0))
    assert exact.shape == ref.shape


def test_screened_curvature_lower_bound_never_exceeds_the_certified_maximum():
    c = P.from_poses(*(jnp.asarray(x, F64) for x in random_problems(7)))
    low = np.asarray(ph.screening_metrics(c).max_curvature)
    full = P.metrics(c)
    assert np.all(low <= np.asarray(full.max_curvature))
    scr = ph.screening_metrics(c)
    for f in ("length", "energy", "rotation_index"):
        np.testing.assert_array_equal(np.asarray(getattr(scr, f)), np.asarray(getattr(full, f)))


@pytest.mark.parametrize("dtype", [F32, F64])
def test_max_curvature_where_equals_max_curvature_where_asked(dtype):
    import jax

    c = P.from_poses(*(jnp.asarray(x, dtype) for x in random_problems(8)))
    mask = np.random.default_rng(0).random(c.batch_shape) < 0.2
    got = np.asarray(ph.max_curvature_where(c, mask))
    full = np.asarray(P.max_curvature(c))
    np.testing.assert_array_equal(got[mask], full[mask])
    assert np.all(np.isinf(got[~mask]))
    # under vmap the mask is pooled over the mapped axis: the same values
    vm = jax.vmap(ph.max_curvature_where)(c, mask)
    np.testing.assert_array_equal(np.asarray(vm), got)


@pytest.mark.parametrize("dtype", [F32, F64])
def test_pow2_is_exact_over_the_normal_range(dtype):
    """ph.pow2 (the normalisation's power of two, from the exponent bits) equals np.ldexp over
    the normal exponents and overflows to inf above them."""
    info = np.finfo(dtype)
    k = np.arange(info.minexp, info.maxexp, dtype=np.int32)
    got = np.asarray(ph.pow2(jnp.asarray(k), dtype))
    assert got.dtype == dtype
    np.testing.assert_array_equal(got, np.ldexp(np.ones(k.shape, dtype), k))
    assert np.isinf(np.asarray(ph.pow2(jnp.asarray([info.maxexp, 2 * info.maxexp], jnp.int32), dtype))).all()


def _three_packed_levels(uv, n, s, iterations):
    """Reference: the small layout's chain as three packed levels run one after the other."""
    zero, one = jnp.zeros_like(n[0]), jnp.ones_like(n[0])
    r3a, r3b = ph._third_derivative_roots(n, s)
    knots = lambda inner: jnp.concatenate([zero[None], inner, one[None]])  # noqa: E731
    r2 = ph._monotone_roots_packed(ph._stationarity_fn(uv, 2), knots(jnp.stack([r3a, r3b])), iterations, 3)
    r1 = ph._monotone_roots_packed(ph._stationarity_fn(uv, 1), knots(r2), iterations, 4)
    r0 = ph._monotone_roots_packed(ph._stationarity_fn(uv), knots(r1), iterations, 5, ph.preimage_roots(uv))
    return r0, r1


@pytest.mark.parametrize("dtype", [F32, F64])
def test_small_chain_level_loop_equals_three_levels(dtype):
    """The small layout runs the chain's three levels as one loop over a level index (five
    intervals each, the unused ones empty): its roots of P and P' are those of the three levels
    run one after the other, up to how XLA contracts the same operations (a few ulps), on
    random curves.  (On the fuzz campaign's ill-conditioned curves an ulp can move a knot across
    a root; there both layouts are certified, test_fuzz_campaign_failures_are_certified.)"""
    rng = np.random.default_rng(5)
    w0, w1, w2 = (rng.normal(size=(256, 2)).astype(dtype) for _ in range(3))
    c = ph.PHQuintic(np.zeros_like(w0), w0, w1, w2, np.ones(len(w0), bool))
    uv, _ = ph.normalised_preimage(ph.power_coefficients(c))
    n, s = ph.curvature_polynomials(uv)
    it = ph.CURVATURE_STEPS[dtype == F64]
    r0, r1 = (np.stack(r) for r in ph.stationary_points(uv, n, s, it, small=True))
    e0, e1 = (np.asarray(e) for e in _three_packed_levels(uv, n, s, it))
    tol = 16 * np.finfo(dtype).eps  # the roots are parameters in [0, 1]
    np.testing.assert_allclose(r0, e0, rtol=0, atol=tol)
    np.testing.assert_allclose(r1, e1, rtol=0, atol=tol)
    assert np.sum((r0 > 0) & (r0 < 1)) > 100 and np.sum((r1 > 0) & (r1 < 1)) > 100  # interior roots
