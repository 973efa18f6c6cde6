"""Geometry of the planar PH quintic against independent references."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

import phjax as P
from phjax import ph
from phjax.ph import _curv_polys

F64 = jnp.float64
F32 = jnp.float32
# dtype-aware relative tolerances: (interpolation, measures)
TOL = {F64: (1e-10, 1e-9), F32: (2e-5, 2e-4)}

FAROUKI = dict(p0=[0.8, 1.4], p5=[4.2, 3.6], d0=[8.0, -3.0], d1=[8.0, -3.0])


def random_hermite(seed, n, dtype=F64):
    rng = np.random.default_rng(seed)
    p0 = rng.normal(size=(n, 2))
    p5 = p0 + rng.normal(size=(n, 2)) * 3
    d0 = rng.normal(size=(n, 2)) * rng.uniform(0.5, 8, (n, 1))
    d1 = rng.normal(size=(n, 2)) * rng.uniform(0.5, 8, (n, 1))
    return [jnp.asarray(a, dtype) for a in (p0, p5, d0, d1)]


def one(c, *idx):
    return jax.tree.map(lambda a: a[idx], c)


# ------------------------------------------------------------------------------------------------
# Farouki's published case (ACM TOMS Algorithm 952), PH_NOTES.md


def test_farouki_reference_case_all_branches():
    c = P.hermite(**{k: jnp.asarray(v, F64) for k, v in FAROUKI.items()})
    m = P.metrics(c)
    good = int(jnp.argmin(m.rotation_index))
    assert good == int(jnp.argmin(m.energy))
    np.testing.assert_allclose(c.w1[good], [0.213597, 3.018512], atol=1e-6)
    cp = P.control_points(c)[good]
    np.testing.assert_allclose(cp[2], [2.837719, 2.514034], atol=1e-6)
    np.testing.assert_allclose(cp[3], [2.162281, 2.485966], atol=1e-6)
    assert m.length[good] == pytest.approx(4.824164, abs=1e-6)
    assert m.energy[good] == pytest.approx(2.825699, abs=1e-6)
    assert m.max_curvature[good] == pytest.approx(1.056, abs=5e-4)
    others = sorted(set(range(4)) - {good})
    lengths = sorted(float(m.length[i]) for i in others)
    energies = sorted(float(m.energy[i]) for i in others)
    assert lengths[0] == pytest.approx(4.824164, abs=1e-6)
    assert lengths[1] == pytest.approx(6.130954, abs=1e-6)
    assert lengths[2] == pytest.approx(6.130954, abs=1e-6)
    assert energies[0] == pytest.approx(20.79, abs=0.01)
    assert energies[1] == pytest.approx(20.79, abs=0.01)
    assert energies[2] == pytest.approx(380, rel=0.01)


# ------------------------------------------------------------------------------------------------
# interpolation and the Pythagorean identity


@pytest.mark.parametrize("dtype", [F64, F32])
def test_interpolates_hermite_data(dtype):
    p0, p5, d0, d1 = random_hermite(0, 200, dtype)
    c = P.hermite(p0, p5, d0, d1)
    assert c.batch_shape == (200, 4) and c.p0.dtype == dtype
    tol = TOL[dtype][0]
    ends = P.evaluate(c, jnp.asarray([0.0, 1.0], dtype))
    hod = P.hodograph(c, jnp.asarray([0.0, 1.0], dtype))
    scale = lambda a: np.maximum(np.abs(np.asarray(a)), 1.0)  # noqa: E731
    for got, want in [
        (ends[..., 0, :], p0[:, None]),
        (ends[..., 1, :], p5[:, None]),
        (hod[..., 0, :], d0[:, None]),
        (hod[..., 1, :], d1[:, None]),
    ]:
        want = np.broadcast_to(np.asarray(want), got.shape)
        assert np.max(np.abs(np.asarray(got) - want) / scale(want)) < 50 * tol
    # control-point form: 5 (p1 - p0) = d0, 5 (p5 - p4) = d1
    cp = P.control_points(c)
    want_d0 = np.broadcast_to(d0[:, None], (200, 4, 2))
    want_p5 = np.broadcast_to(p5[:, None], (200, 4, 2))
    np.testing.assert_allclose(5 * (cp[..., 1, :] - cp[..., 0, :]), want_d0, rtol=tol * 10, atol=tol * 10)
    np.testing.assert_allclose(cp[..., 5, :], want_p5, rtol=tol * 50, atol=tol * 50)


def test_four_branches_are_distinct_and_sign_flip_invariant():
    p0, p5, d0, d1 = random_hermite(1, 50)
    c = P.hermite(p0, p5, d0, d1)
    cp = np.asarray(P.control_points(c))
    for i in range(4):
        for j in range(i + 1, 4):
            assert np.all(np.max(np.abs(cp[:, i] - cp[:, j]), axis=(-1, -2)) > 1e-6)
    # -w gives the same curve
    neg = c._replace(w0=-c.w0, w1=-c.w1, w2=-c.w2)
    np.testing.assert_allclose(P.control_points(neg), cp, atol=1e-12)


def test_speed_equals_hodograph_norm():
    c = P.hermite(*random_hermite(2, 100))
    t = jnp.linspace(0.0, 1.0, 101)
    h = P.hodograph(c, t)
    sig = P.speed(c, t)
    rel = np.abs(np.hypot(h[..., 0], h[..., 1]) - sig) / sig
    assert rel.max() < 1e-12


# ------------------------------------------------------------------------------------------------
# length, curvature, energy, rotation against independent references


def _bezier_derivs(cp, t):
    """r', r'' from Bezier control points by the standard difference formulas (independent of w)."""
    d1 = 5 * np.diff(cp, axis=0)
    d2 = 4 * np.diff(d1, axis=0)
    b4 = np.array([math.comb(4, k) * t**k * (1 - t) ** (4 - k) for k in range(5)])
    b3 = np.array([math.comb(3, k) * t**k * (1 - t) ** (3 - k) for k in range(4)])
    return b4.T @ d1, b3.T @ d2


def test_arc_length_against_quadrature_and_cumulative():
    c = P.hermite(*random_hermite(3, 10))
    S = np.asarray(P.arc_length(c))
    cp = np.asarray(P.control_points(c))
    for i in range(10):
        for b in range(4):
            f = lambda t, q=cp[i, b]: np.hypot(*_bezier_derivs(q, np.array([t]))[0][0])  # noqa: E731
            ref = quad(f, 0, 1, epsabs=0, epsrel=1e-13, limit=400)[0]
            assert S[i, b] == pytest.approx(ref, rel=1e-10)
    sa = P.arc_length_at(c, jnp.asarray([0.0, 0.3, 1.0]))
    np.testing.assert_allclose(sa[..., 2], S, rtol=1e-13)
    assert np.all(sa[..., 0] == 0)
    assert np.all(np.diff(np.asarray(sa), axis=-1) > 0)


def test_param_at_length_inverts_arc_length():
    c = P.hermite(*random_hermite(4, 50))
    frac = jnp.linspace(0.0, 1.0, 17)
    s = P.arc_length(c)[..., None] * frac
    t = jax.vmap(jax.vmap(lambda ci, si: P.param_at_length(ci, si)))(c, s)
    back = jax.vmap(jax.vmap(lambda ci, ti: P.arc_length_at(ci, ti)))(c, t)
    np.testing.assert_allclose(back, s, rtol=1e-12, atol=1e-12)
    # clamping outside [0, S]
    tt = P.param_at_length(one(c, 0, 0), jnp.asarray([-1.0, 1e9]))
    np.testing.assert_array_equal(tt, [0.0, 1.0])


def test_curvature_against_bezier_formula():
    c = P.hermite(*random_hermite(5, 20))
    t = np.linspace(0.0, 1.0, 33)
    k = np.asarray(P.curvature(c, jnp.asarray(t)))
    cp = np.asarray(P.control_points(c))
    for i in range(20):
        for b in range(4):
            r1, r2 = _bezier_derivs(cp[i, b], t)
            ref = (r1[:, 0] * r2[:, 1] - r1[:, 1] * r2[:, 0]) / np.hypot(r1[:, 0], r1[:, 1]) ** 3
            np.testing.assert_allclose(k[i, b], ref, rtol=1e-8, atol=1e-10)


def _reference_max_curvature(n, s):
    """Exact max |kappa| from the real roots of the quintic n' s - 2 n s' (companion matrix)."""
    N = np.polynomial.Polynomial(n)
    S = np.polynomial.Polynomial(s)
    g = N.deriv() * S - 2 * N * S.deriv()
    cand = [0.0, 1.0]
    for r in g.roots():
        if abs(r.imag) < 1e-7 and -1e-9 <= r.real <= 1 + 1e-9:
            x = float(np.clip(r.real, 0, 1))
            for _ in range(3):  # polish the root with Newton on g
                d = g.deriv()(x)
                if d != 0:
                    x = float(np.clip(x - g(x) / d, 0, 1))
            cand.append(x)
    return max(abs(2 * N(t) / S(t) ** 2) for t in cand)


def test_max_curvature_against_companion_roots():
    c = P.hermite(*random_hermite(6, 300))
    km = np.asarray(P.max_curvature(c)).ravel()
    n, s = _curv_polys(c)
    n = np.stack([np.asarray(x).ravel() for x in n], 1)
    s = np.stack([np.asarray(x).ravel() for x in s], 1)
    errs = [abs(km[k] - ref) / ref for k in range(len(km)) for ref in [_reference_max_curvature(n[k], s[k])]]
    assert max(errs) < 1e-6, max(errs)


def test_max_curvature_bounds_dense_samples():
    """Never below a dense sample (the refinement only raises the sampled maximum)."""
    c = P.hermite(*random_hermite(7, 100))
    dense = jnp.max(jnp.abs(P.curvature(c, jnp.linspace(0.0, 1.0, 20001))), axis=-1)
    km = P.max_curvature(c)
    assert np.all(np.asarray(km) >= np.asarray(dense) * (1 - 1e-12))


def test_bending_energy_against_adaptive_quadrature():
    p = random_hermite(8, 40)
    c_all = P.hermite(*p)
    c = P.select(c_all, "rotation")
    E = np.asarray(P.bending_energy(c))
    E_all = np.asarray(P.bending_energy(c_all))
    cp_all = np.asarray(P.control_points(c_all))
    cp_sel = np.asarray(P.control_points(c))
    worst_sel, worst_all = 0.0, 0.0
    for i in range(40):
        for b in range(4):
            cp = cp_all[i, b]

            def f(t, cp=cp):
                r1, r2 = _bezier_derivs(cp, np.array([t]))
                cr = r1[0, 0] * r2[0, 1] - r1[0, 1] * r2[0, 0]
                sp = np.hypot(r1[0, 0], r1[0, 1])
                return cr * cr / sp**5  # kappa^2 * sigma

            ref = quad(f, 0, 1, epsabs=0, epsrel=1e-13, limit=500)[0]
            worst_all = max(worst_all, abs(E_all[i, b] - ref) / ref)
            if np.allclose(cp_all[i, b], cp_sel[i]):
                worst_sel = max(worst_sel, abs(E[i] - ref) / ref)
    assert worst_sel < 1e-8, worst_sel
    assert worst_all < 1e-5, worst_all


def test_rotation_index_against_quadrature():
    c = P.hermite(*random_hermite(9, 15))
    R = np.asarray(P.rotation_index(c))
    cp_all = np.asarray(P.control_points(c))
    for i in range(15):
        for b in range(4):
            def f(t, cp=cp_all[i, b]):
                r1, r2 = _bezier_derivs(cp, np.array([t]))
                return abs(r1[0, 0] * r2[0, 1] - r1[0, 1] * r2[0, 0]) / (r1[0, 0] ** 2 + r1[0, 1] ** 2)

            ref = quad(f, 0, 1, epsabs=0, epsrel=1e-12, limit=500)[0] / (2 * np.pi)
            assert R[i, b] == pytest.approx(ref, rel=1e-8)


def test_select_by_each_criterion():
    c = P.hermite(*random_hermite(10, 30))
    m = P.metrics(c)
    for by, score in [("energy", m.energy), ("rotation", m.rotation_index), ("length", m.length)]:
        sel = P.select(c, by)
        assert sel.batch_shape == (30,)
        idx = np.argmin(np.asarray(score), axis=-1)
        np.testing.assert_array_equal(sel.w1, np.asarray(c.w1)[np.arange(30), idx])
    with pytest.raises(ValueError, match="by"):
        P.select(c, "shortest")


# ------------------------------------------------------------------------------------------------
# invariances (property tests)

_pose_metrics = jax.jit(lambda s, g, e0, e1: P.metrics(P.from_poses(s, g, e0, e1)))
finite = st.floats(-50, 50, allow_nan=False)
positive = st.floats(0.5, 20)
angle = st.floats(-math.pi, math.pi)


@settings(max_examples=100, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(x0=finite, y0=finite, dx=st.floats(5, 100), dy=st.floats(-100, 100), th0=angle, th1=angle,
       e0=positive, e1=positive, rot=angle, tx=finite, ty=finite, lam=st.floats(0.1, 10))
def test_rigid_motion_and_scaling(x0, y0, dx, dy, th0, th1, e0, e1, rot, tx, ty, lam):
    # Both headings along the chord make w real for every branch: the curves are straight
    # segments, some traversed through a stop (an exact cusp), and rounding after a rotation
    # turns those into near-cusps. That degenerate family is ill-conditioned: leave it out.
    phi = math.atan2(dy, dx)
    off = lambda a: abs(math.remainder(a - phi, 2 * math.pi))  # noqa: E731
    assume(off(th0) > 1e-3 or off(th1) > 1e-3)
    start = jnp.asarray([x0, y0, th0])
    goal = jnp.asarray([x0 + dx, y0 + dy, th1])
    m = _pose_metrics(start, goal, e0, e1)
    cr, sr = math.cos(rot), math.sin(rot)

    def move(p):
        x, y, th = float(p[0]), float(p[1]), float(p[2])
        return jnp.asarray([cr * x - sr * y + tx, sr * x + cr * y + ty, th + rot])

    mr = _pose_metrics(move(start), move(goal), e0, e1)
    for field in (*m[:4], *mr[:4]):
        assert not np.any(np.isnan(np.asarray(field)))
    # Compare the minimum-energy branch (the branch order may permute under rotation, and the
    # other branches can be near-cusps whose measures are ill-conditioned).
    b, br = int(np.argmin(np.asarray(m.energy))), int(np.argmin(np.asarray(mr.energy)))
    chord = math.hypot(dx, dy)
    # exactly collinear data (headings along the chord) makes w real: branches with an exact
    # cusp whose measures are undefined and flip between 0 and inf under rounding; skip those
    assume(float(m.max_curvature[b]) * chord < 1e6 and float(mr.max_curvature[br]) * chord < 1e6)
    assert mr.length[br] == pytest.approx(float(m.length[b]), rel=1e-9)
    assert mr.energy[br] == pytest.approx(float(m.energy[b]), rel=1e-6, abs=1e-9 / chord)
    assert mr.max_curvature[br] == pytest.approx(float(m.max_curvature[b]), rel=1e-6, abs=1e-9 / chord)
    assert mr.rotation_index[br] == pytest.approx(float(m.rotation_index[b]), rel=1e-6, abs=1e-9)
    ms = _pose_metrics(start * jnp.asarray([lam, lam, 1.0]), goal * jnp.asarray([lam, lam, 1.0]),
                       e0 * lam, e1 * lam)
    np.testing.assert_allclose(ms.length, m.length * lam, rtol=1e-9)
    # near-cusp branches (kappa * chord >> 1) are ill-conditioned: compare the others
    ok = np.asarray(m.max_curvature) * chord < 1e6
    np.testing.assert_allclose(np.asarray(ms.max_curvature)[ok], np.asarray(m.max_curvature / lam)[ok], rtol=1e-7)
    np.testing.assert_allclose(np.asarray(ms.energy)[ok], np.asarray(m.energy / lam)[ok], rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(np.asarray(ms.rotation_index)[ok], np.asarray(m.rotation_index)[ok], rtol=1e-9,
                               atol=1e-12)


# ------------------------------------------------------------------------------------------------
# float32 against float64


def test_float32_matches_float64():
    p64 = random_hermite(11, 200, F64)
    p32 = [a.astype(F32) for a in p64]
    m64 = P.metrics(P.select(P.hermite(*p64), "rotation"))
    c32 = P.select(P.hermite(*p32), "rotation")
    m32 = P.metrics(c32)
    assert m32.length.dtype == F32 and m32.energy.dtype == F32
    np.testing.assert_allclose(m32.length, m64.length, rtol=1e-5)
    np.testing.assert_allclose(m32.max_curvature, m64.max_curvature, rtol=2e-3)
    np.testing.assert_allclose(m32.energy, m64.energy, rtol=2e-3)


def test_float32_curvature_at_float32_rounding_level():
    """The float32 certified maximum against the float64 one of the SAME float32 coefficients, on
    planner-like curves (random poses, d in [200, 1000], eps in the box, max |kappa| < 0.1): never
    below it by more than float32's tolerance, and above it only by the rounding bound, for both
    evaluation paths."""
    rng = np.random.default_rng(5)
    n = 1500
    d = rng.uniform(200, 1000, n)
    b = rng.uniform(-np.pi, np.pi, n)
    S = np.c_[np.zeros((n, 2)), rng.uniform(-np.pi, np.pi, n)]
    G = np.c_[d * np.cos(b), d * np.sin(b), rng.uniform(-np.pi, np.pi, n)]
    E = rng.uniform(1 / 15, 2 / 3, (n, 2)) * d[:, None]
    c32 = P.from_poses(*(jnp.asarray(x, F32) for x in (S, G, E[:, 0], E[:, 1])))
    c64 = jax.tree.map(lambda a: a.astype(F64) if a.dtype == F32 else a, c32)
    truth = np.asarray(P.max_curvature(c64))
    ok = np.isfinite(truth) & (truth < 0.1)
    assert ok.sum() > 2000
    for k32 in (P.max_curvature(c32), ph._metrics_small(c32).max_curvature):
        assert k32.dtype == F32
        rel = (np.asarray(k32, F64)[ok] - truth[ok]) / truth[ok]
        assert rel.min() > -1e-4 and np.percentile(np.abs(rel), 99) < 5e-4


# ------------------------------------------------------------------------------------------------
# jit / vmap / compilation


def test_jit_equals_eager_equals_vmap():
    p = random_hermite(12, 4)
    with jax.disable_jit():
        eager = P.metrics(P.hermite(*p))
    jitted = jax.jit(lambda *a: P.metrics(P.hermite(*a)))(*p)
    vmapped = jax.vmap(lambda *a: P.metrics(P.hermite(*a)))(*p)
    for a, b, c in zip(eager, jitted, vmapped):
        np.testing.assert_allclose(a, b, rtol=1e-10)
        np.testing.assert_allclose(a, c, rtol=1e-10)


def test_second_call_does_not_recompile():
    traces = []

    @jax.jit
    def f(p0, p5, d0, d1):
        traces.append(1)
        return P.metrics(P.hermite(p0, p5, d0, d1)).energy

    p = random_hermite(13, 8)
    f(*p)
    q = random_hermite(14, 8)
    f(*q)
    assert len(traces) == 1
    assert f._cache_size() == 1


# ------------------------------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(p0=[np.nan, 0.0]), "p0"),
        (dict(p5=[np.inf, 0.0]), "p5"),
        (dict(d0=[0.0, 0.0]), "d0"),
        (dict(d1=[0.0, 0.0]), "d1"),
        (dict(p5=[0.8, 1.4]), "p0 and p5"),
        (dict(p0=[0.0, 0.0, 1.0]), "p0"),
        (dict(d1="x"), "d1"),
    ],
)
def test_bad_hermite_input_names_the_field(kwargs, field):
    args = {**FAROUKI, **kwargs}
    with pytest.raises(ValueError, match=field):
        P.hermite(**args)


@pytest.mark.parametrize(
    "start, goal, e0, e1, field",
    [
        ([0, 0], [1, 1, 0], 1, 1, "start"),
        ([0, 0, 0], [1, 1, np.nan], 1, 1, "goal"),
        ([0, 0, 0], [1, 1, 0], 0, 1, "eps0"),
        ([0, 0, 0], [1, 1, 0], 1, -2, "eps1"),
        ([0, 0, 0], [0, 0, 1], 1, 1, "start and goal"),
    ],
)
def test_bad_poses_name_the_field(start, goal, e0, e1, field):
    with pytest.raises(ValueError, match=field):
        P.from_poses(start, goal, e0, e1)


def test_invalid_inside_jit_is_flagged_not_nan():
    f = jax.jit(lambda *a: P.hermite(*a))
    p0 = jnp.asarray([[0.0, 0.0], [0.0, 0.0], [np.nan, 0.0], [0.0, 0.0]])
    p5 = jnp.asarray([[1.0, 1.0], [0.0, 0.0], [1.0, 1.0], [1.0, 1.0]])
    d0 = jnp.asarray([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    d1 = jnp.asarray([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
    c = f(p0, p5, d0, d1)
    np.testing.assert_array_equal(c.valid[:, 0], [True, False, False, False])
    m = P.metrics(c)
    for field in (m.length, m.energy, m.max_curvature, m.rotation_index):
        arr = np.asarray(field)
        assert not np.any(np.isnan(arr))
        assert np.all(np.isinf(arr[1:])) and np.all(np.isfinite(arr[0]))
    # eps <= 0 inside jit
    g = jax.jit(lambda e: P.from_poses(jnp.asarray([0.0, 0, 0]), jnp.asarray([1.0, 1, 0]), e, 1.0).valid)
    np.testing.assert_array_equal(g(jnp.asarray(-1.0)), [False] * 4)


def test_large_batches_are_chunked_without_changing_results():
    """More than 2 x CHUNK curves go through lax.map in padded chunks: same values as two
    unchunked halves."""
    from phjax import ph

    n = (2 * ph.CHUNK) // 4 + 1001  # problems; x 4 branches > 2 * CHUNK curves, not a multiple
    c = P.hermite(*random_hermite(15, n))
    assert math.prod(c.batch_shape) > 2 * ph.CHUNK
    full = P.metrics(c)
    half = n // 2
    parts = [P.metrics(jax.tree.map(lambda a, sl=sl: a[sl], c)) for sl in (slice(0, half), slice(half, n))]
    # Different array sizes vectorise differently; near-cusp branches amplify those 1-ulp
    # differences by their conditioning, so: 1e-12 on moderate branches, 1e-7 on all.
    moderate = np.asarray(full.max_curvature) < 1e3
    for k, field in enumerate(full):
        got = np.asarray(field)
        want = np.concatenate([np.asarray(p[k]) for p in parts])
        np.testing.assert_allclose(got, want, rtol=1e-7)
        np.testing.assert_allclose(got[moderate], want[moderate], rtol=1e-12)


def test_vmap_folds_into_the_flat_chunked_batch():
    """Under vmap the mapped axes join the flat batch (ph._flat_map's rule): nested vmaps and
    unbatched leaves give the unvmapped values bit for bit, and a vmapped batch that is large only
    in total is still chunked (lax.map appears in the program)."""
    from phjax import ph

    n = (2 * ph.CHUNK) // (3 * 4) + 7  # 3 x n x 4 branches > 2 * CHUNK, each slice below it
    c = P.hermite(*random_hermite(21, 3 * n))
    c = jax.tree.map(lambda a: a.reshape((3, n) + a.shape[1:]), c)
    assert math.prod(c.batch_shape[1:]) <= 2 * ph.CHUNK < math.prod(c.batch_shape)
    full = P.metrics(c)
    nested = jax.jit(jax.vmap(jax.vmap(P.metrics)))(c)
    for a, b in zip(full, nested):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    block = f"tensor<{ph.CHUNK}xf64>"  # the loop body's chunk of curves
    assert block in jax.jit(jax.vmap(P.metrics)).lower(c).as_text()
    assert block not in jax.jit(P.metrics).lower(one(c, 0)).as_text()
    # an unbatched leaf (the start point) is broadcast, not dropped
    first = one(c, 0, slice(0, 5))
    axes = P.PHQuintic(None, 0, 0, 0, 0)
    moved = first._replace(p0=first.p0[0, 0])
    got = jax.vmap(P.metrics, in_axes=(axes,))(moved)
    want = P.metrics(first._replace(p0=jnp.broadcast_to(first.p0[0, 0], first.p0.shape)))
    for a, b in zip(want, got):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # max_curvature and bending_energy share the rule (XLA fuses the three programs differently,
    # so a product may or may not be contracted into an FMA: equal to rounding, not bit for bit;
    # near-cusp maxima, whose Newton iterations amplify an ulp, agree to 1e-14)
    np.testing.assert_allclose(np.asarray(jax.vmap(P.max_curvature)(c)), np.asarray(full.max_curvature), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(jax.vmap(P.bending_energy)(c)), np.asarray(full.energy), rtol=1e-12)


def test_small_batch_metrics_match_metrics():
    """ph.metrics(small=True) (unrolled Newton, Gauss nodes summed at once; used by the re-plan's exact
    checks) gives the measures of ph.metrics: same length and rotation, max |kappa| and energy
    to rounding of the changed summation order."""
    c = P.hermite(*random_hermite(11, 400))
    a, b = P.metrics(c), P.metrics(c, small=True)
    for name, rtol in (("length", 0.0), ("rotation_index", 0.0), ("max_curvature", 1e-10), ("energy", 1e-8)):
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        assert np.array_equal(np.isfinite(x), np.isfinite(y)), name
        ok = np.isfinite(x)
        np.testing.assert_allclose(y[ok], x[ok], rtol=rtol, atol=0, err_msg=name)
