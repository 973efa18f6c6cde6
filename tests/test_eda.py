"""The improved EDA (Sec. 2.3): each operator on its own, then the loop (determinism, vmap,
elitism, stall stop, bad parameters)."""

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from phjax import eda

KEY = jax.random.key(0)


def minimize(fitness, lower, upper, key, params=None, *, variant="paper", predraw=True, vaccine=None,
             projection=None, **config):
    """One run through the problem interface (``eda.Problem`` + ``eda.make`` + ``eda.minimize``)."""
    problem = eda.Problem(lower, upper, fitness, vaccine, projection)
    return eda.minimize(key, problem, eda.make(variant, **config), params, predraw=predraw)


def init_state(key, fitness, lower, upper, params=None, *, variant="paper", n_pop=10, vaccine=None):
    return eda.make(variant, n_pop=n_pop).init(key, eda.Problem(lower, upper, fitness, vaccine), params)


def step_state(state, key, fitness, lower, upper, params=None, *, variant="paper", vaccine=None, projection=None,
         **config):
    algorithm = eda.make(variant, n_pop=state.x.shape[0], **config)
    return algorithm.step(key, state, eda.Problem(lower, upper, fitness, vaccine, projection), params)


def sphere(x):
    return jnp.sum((x - 0.3) ** 2, axis=-1)


# ----------------------------------------------------------------------------- operators


def test_logistic_map_range_and_coverage():
    seq = np.asarray(eda.chaotic_sequence(KEY, (64,), 200, 3.6, jnp.float64))
    assert seq.shape == (200, 64)
    assert np.all(seq > 0) and np.all(seq <= 3.6 / 4 + 1e-12)
    # after the transient the mu = 3.6 attractor is two bands, [c2, c4] and [c3, c1], with
    # c1 = mu/4 and c_{k+1} = f(c_k): the paper's mu leaves the gap (c4, c3) = (0.600, 0.789)
    f = lambda r: 3.6 * r * (1 - r)  # noqa: E731
    c1 = 0.9
    c2 = f(c1)
    c3 = f(c2)
    c4 = f(c3)
    tail = seq[50:].ravel()
    assert tail.min() >= c2 - 1e-9 and tail.max() <= c1 + 1e-9
    assert not np.any((tail > c4 + 1e-6) & (tail < c3 - 1e-6))
    for a, b in ((c2, c4), (c3, c1)):
        hist, _ = np.histogram(tail, bins=10, range=(a, b))
        assert np.count_nonzero(hist) == 10  # the iterates spread over each band
    # not periodic: many distinct values per sequence
    assert all(len(np.unique(np.round(seq[:, j], 9))) > 150 for j in range(8))
    # mu = 4 covers (0, 1)
    seq4 = np.asarray(eda.chaotic_sequence(KEY, (64,), 200, 4.0, jnp.float64))
    assert seq4.max() > 0.99 and seq4.min() < 0.01
    np.testing.assert_allclose(np.asarray(eda.logistic_map(0.5, 3.6)), 0.9)


def test_chaotic_init_in_box_and_follows_map():
    lo, hi = jnp.array([1.0, -2.0]), jnp.array([3.0, 6.0])
    x = np.asarray(eda.chaotic_init(KEY, lo, hi, 50, 3.6))
    assert x.shape == (50, 2)
    assert np.all(x >= np.asarray(lo)) and np.all(x <= np.asarray(hi))
    r = (x - np.asarray(lo)) / np.asarray(hi - lo)
    np.testing.assert_allclose(r[1:], 3.6 * r[:-1] * (1 - r[:-1]), rtol=1e-10)  # eq. 20 per locus


def test_elite_mask():
    f = jnp.array([5.0, 1.0, jnp.inf, 3.0, 2.0, 4.0, 0.5, 7.0, 6.0, 8.0])
    m = np.asarray(eda.elite_mask(f, 1 / 3))
    np.testing.assert_array_equal(np.flatnonzero(m), [1, 3, 4, 6])  # ranks < 3.33
    f2 = jnp.array([jnp.inf, jnp.inf, 1.0, jnp.inf])
    np.testing.assert_array_equal(np.asarray(eda.elite_mask(f2, 0.75)), [False, False, True, False])
    f3 = jnp.full((6,), jnp.inf)
    assert int(np.sum(eda.elite_mask(f3, 1 / 3))) == 2  # none feasible: the first ranks


def test_interval_probabilities_sum_to_one_and_count():
    rng = np.random.default_rng(1)
    x = jnp.asarray(rng.uniform(0, 1, (30, 3)))
    w = jnp.asarray(rng.uniform(0, 1, 30) < 0.4)
    lo, hi = jnp.zeros(3), jnp.ones(3)
    p = np.asarray(eda.interval_probabilities(x, w, lo, hi, 7))
    assert p.shape == (3, 7)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, rtol=1e-12)
    xs = np.asarray(x)[np.asarray(w)]
    for j in range(3):
        counts = np.histogram(xs[:, j], bins=7, range=(0, 1))[0]
        np.testing.assert_allclose(p[j], counts / counts.sum())


def test_sampling_follows_interval_model():
    p = jnp.array([[0.0, 0.75, 0.0, 0.25], [1.0, 0.0, 0.0, 0.0]])
    lo, hi = jnp.array([0.0, 10.0]), jnp.array([4.0, 14.0])
    x = np.asarray(eda.sample_intervals(KEY, p, lo, hi, 20000))
    k = np.floor(x[:, 0]).astype(int)
    frac = np.bincount(k, minlength=4) / len(k)
    np.testing.assert_allclose(frac, [0, 0.75, 0, 0.25], atol=0.015)
    assert np.all((x[:, 1] >= 10) & (x[:, 1] < 11))


def test_entropy_bounds():
    n = 8
    rng = np.random.default_rng(2)
    p = rng.dirichlet(np.ones(n) * 0.3, size=50)
    H = np.asarray(eda.interval_entropy(jnp.asarray(p)))
    assert np.all(H >= 0) and np.all(H <= math.log(n) + 1e-12)
    np.testing.assert_allclose(float(eda.interval_entropy(jnp.full((1, n), 1 / n))[0]), math.log(n))
    assert float(eda.interval_entropy(jnp.eye(n)[:1])[0]) == 0.0


def test_threshold_schedule():
    t = jnp.arange(0, 11.0)
    phi = np.asarray(eda.diversity_threshold(t, 10, 10, 0.8, 0.8))
    np.testing.assert_allclose(phi, 0.8 * math.log(10) * np.exp(-0.8 * np.arange(11) / 10))
    assert np.all(np.diff(phi) < 0)


def test_chaos_substitution_touches_only_low_diversity_loci():
    rng = np.random.default_rng(3)
    x = jnp.asarray(rng.uniform(0, 1, (4000, 2)))
    lo, hi = jnp.zeros(2), jnp.ones(2)
    low = jnp.array([True, False])
    new, rep = eda.chaos_substitution(KEY, x, low, lo, hi, 0.6, 0.5, 3.6)
    new, rep, x = np.asarray(new), np.asarray(rep), np.asarray(x)
    assert not rep[:, 1].any() and np.array_equal(new[:, 1], x[:, 1])
    np.testing.assert_allclose(rep[:, 0].mean(), 0.3, atol=0.03)  # P_a * p_c
    r = np.clip(x[rep[:, 0], 0], 1e-6, 1 - 1e-6)
    np.testing.assert_allclose(new[rep[:, 0], 0], 3.6 * r * (1 - r), rtol=1e-12)


def test_vaccinate_probability():
    x = jnp.zeros((5000, 2))
    v = np.asarray(eda.vaccinate(KEY, x, lambda z: z + 1.0, 0.6))
    assert set(np.unique(v)) <= {0.0, 1.0}
    np.testing.assert_allclose(v[:, 0].mean(), 0.6, atol=0.03)
    assert np.array_equal(v[:, 0], v[:, 1])  # the whole individual is vaccinated
    assert eda.vaccinate(KEY, x, None, 0.6) is x


def test_gaussian_perturbation_scale_and_clip():
    lo, hi = jnp.array([0.0, 0.0]), jnp.array([100.0, 1.0])
    z = np.asarray(eda.gaussian_perturbation(KEY, jnp.array([50.0, 0.5]), 0.1, lo, hi, 20000))
    np.testing.assert_allclose(z.std(axis=0), [10.0, 0.1], rtol=0.05)  # sigma x box width
    z2 = np.asarray(eda.gaussian_perturbation(KEY, jnp.array([99.0, 0.99]), 0.1, lo, hi, 2000))
    assert np.all(z2 <= np.asarray(hi)) and np.all(z2 >= np.asarray(lo))


# ----------------------------------------------------------------------------- the loop


@pytest.mark.parametrize("variant", eda.VARIANTS)
def test_minimize_converges_and_elitism_never_worsens(variant):
    lo, hi = jnp.zeros(2), jnp.ones(2)
    r = minimize(sphere, lo, hi, KEY, n_pop=10, n_gen=15, variant=variant)
    h = np.asarray(r.history_f)
    assert h.shape == (16,) and r.history_x.shape == (16, 10, 2)
    assert np.all(np.diff(h) <= 0)
    assert float(r.f) == h[-1] and bool(r.feasible)
    np.testing.assert_allclose(float(sphere(r.x)), float(r.f))
    assert float(r.f) < 1e-2
    assert int(r.n_evals) == eda.evals_per_run(10, 15, variant)


def test_works_for_higher_dimension():
    lo, hi = jnp.zeros(6), jnp.ones(6)
    r = minimize(sphere, lo, hi, KEY, n_pop=20, n_gen=10)
    assert r.x.shape == (6,) and float(r.f) < float(r.history_f[0])


def test_determinism_bit_for_bit_and_jit():
    lo, hi = jnp.zeros(2), jnp.ones(2)
    run = jax.jit(lambda k: minimize(sphere, lo, hi, k, n_gen=8))
    a, b = run(jax.random.key(7)), run(jax.random.key(7))
    for u, v in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        assert np.array_equal(np.asarray(u), np.asarray(v))
    d = run(jax.random.key(8))
    assert not np.array_equal(np.asarray(a.history_x), np.asarray(d.history_x))


def test_vmap_over_keys_and_params_equals_loop():
    lo, hi = jnp.zeros(2), jnp.ones(2)
    keys = jax.random.split(KEY, 3)
    sig = jnp.array([0.05, 0.1, 0.2])
    vm = jax.jit(jax.vmap(lambda k, s: minimize(sphere, lo, hi, k, eda.EDAParams(sigma=s))))
    out = vm(keys, sig)
    one = jax.jit(lambda k, s: minimize(sphere, lo, hi, k, eda.EDAParams(sigma=s)))
    for i in range(3):
        ri = one(keys[i], sig[i])
        np.testing.assert_allclose(np.asarray(out.history_f[i]), np.asarray(ri.history_f), rtol=1e-12)
        np.testing.assert_allclose(np.asarray(out.x[i]), np.asarray(ri.x), rtol=1e-12)


def test_stall_stop_freezes_state():
    flat = lambda x: jnp.zeros(x.shape[:1])  # noqa: E731 - nothing ever improves
    r = minimize(flat, jnp.zeros(2), jnp.ones(2), KEY, n_pop=4, n_gen=10, stall=2)
    assert int(r.n_gen) == 2
    assert int(r.n_evals) == 4 + 2 * 5
    assert np.array_equal(np.asarray(r.history_x[2]), np.asarray(r.history_x[-1]))
    # nothing feasible: not a stall, the run goes on to n_gen
    inf = lambda x: jnp.full(x.shape[:1], jnp.inf)  # noqa: E731
    r = minimize(inf, jnp.zeros(2), jnp.ones(2), KEY, n_pop=4, n_gen=10, stall=2)
    assert int(r.n_gen) == 10


def test_all_infeasible_reports_infeasible_without_nan():
    inf = lambda x: jnp.full(x.shape[:1], jnp.inf)  # noqa: E731
    r = minimize(inf, jnp.zeros(2), jnp.ones(2), KEY, n_pop=5, n_gen=3)
    assert not bool(r.feasible) and np.isposinf(float(r.f))
    assert np.all(np.isfinite(np.asarray(r.history_x)))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"n_pop": 1}, "n_pop"),
        ({"n_gen": 0}, "n_gen"),
        ({"n_intervals": 1}, "n_intervals"),
        ({"stall": 0}, "stall"),
        ({"variant": "fast"}, "variant"),
        ({"params": eda.EDAParams(p_e=1.5)}, "p_e"),
        ({"params": eda.EDAParams(sigma=-0.1)}, "sigma"),
        ({"params": eda.EDAParams(A=1.2)}, "A"),
        ({"params": eda.EDAParams(mu=5.0)}, "mu"),
        ({"upper": jnp.array([1.0, 0.0])}, "bounds"),
        ({"lower": jnp.zeros((0,)), "upper": jnp.zeros((0,))}, "lower"),
        ({"lower": jnp.array([0.0, jnp.nan])}, "lower"),
    ],
)
def test_bad_parameters_name_the_field(kwargs, field):
    args = {"lower": jnp.zeros(2), "upper": jnp.ones(2)}
    args.update(kwargs)
    lower, upper = args.pop("lower"), args.pop("upper")
    with pytest.raises(ValueError, match=field):
        minimize(sphere, lower, upper, KEY, **args)


# ----------------------------------------------------------------------------- variant="improved"


def test_paper_variant_regression_values():
    # recorded when eda.draw became one uniform draw per generation (session 3; the random stream
    # changed, the operators did not): a change of any operator's arithmetic shows here
    f = lambda x: jnp.sum((x - 0.3) ** 2, axis=-1) + jnp.where(x[:, 0] + x[:, 1] < 0.5, jnp.inf, 0.0)  # noqa: E731, E501
    r = minimize(f, jnp.zeros(2), jnp.ones(2), jax.random.key(3), n_pop=10, n_gen=10)
    np.testing.assert_allclose(float(r.f), 1.2061080085507653e-05, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(r.x), [0.30103516704981975, 0.30331504287520916],
                               rtol=1e-12)  # fmt: skip
    np.testing.assert_allclose(float(np.sum(np.asarray(r.history_x))), float.fromhex("0x1.be3ece94c8995p+6"),
                               rtol=1e-12)  # fmt: skip


def test_fit_quadratic_recovers_an_exact_quadratic():
    rng = np.random.default_rng(4)
    y = rng.normal(size=(15, 2))
    H = np.array([[3.0, 0.7], [0.7, 1.5]])
    g = np.array([-1.0, 0.4])
    f = 2.0 + y @ g + 0.5 * np.einsum("ki,ij,kj->k", y, H, y)
    w = np.ones(15)
    w[3] = 0.0  # a zero-weight row (e.g. infeasible) does not count, even with an inf value
    f[3] = np.inf
    c, g_fit, H_fit = (np.asarray(a) for a in eda.fit_quadratic(jnp.asarray(y), jnp.asarray(f),
                                                                  jnp.asarray(w)))  # fmt: skip
    np.testing.assert_allclose(c, 2.0, atol=1e-8)
    np.testing.assert_allclose(g_fit, g, atol=1e-8)
    np.testing.assert_allclose(H_fit, H, atol=1e-8)
    assert eda.n_quadratic_coefficients(2) == 6 and eda.n_quadratic_coefficients(3) == 10


def test_surrogate_step_finds_the_minimiser_and_respects_the_trust_region():
    lo, hi = jnp.array([0.0, 10.0]), jnp.array([2.0, 14.0])
    x_star = np.array([1.3, 11.0])
    A = np.array([[4.0, 1.0], [1.0, 2.0]])

    def q(x):
        u = (x - x_star) / np.array([2.0, 4.0])
        return 5.0 + 0.5 * np.einsum("ki,ij,kj->k", u, A, u)

    rng = np.random.default_rng(5)
    ax = np.c_[rng.uniform(0.8, 1.6, 18), rng.uniform(10.5, 12.5, 18)]
    af = q(ax)
    af[0] = np.inf  # infeasible archive entries are ignored
    centre = ax[np.argmin(af)]
    x = np.asarray(eda.surrogate_step(jnp.asarray(ax), jnp.asarray(af), jnp.asarray(centre), 10.0,
                                      lo, hi))  # fmt: skip
    np.testing.assert_allclose(x, x_star, atol=1e-7)  # the Newton step lands on the minimiser
    x_small = np.asarray(eda.surrogate_step(jnp.asarray(ax), jnp.asarray(af), jnp.asarray(centre),
                                            0.01, lo, hi))  # fmt: skip
    step = (x_small - centre) / np.array([2.0, 4.0])
    np.testing.assert_allclose(np.linalg.norm(step), 0.01, rtol=1e-9)  # cut to the radius
    assert float(q(x_small[None])[0]) < float(q(centre[None])[0])  # ... and still descends
    # fewer finite points than coefficients: no step
    af_few = np.full(18, np.inf)
    af_few[:4] = af[1:5]
    x_none = np.asarray(eda.surrogate_step(jnp.asarray(ax), jnp.asarray(af_few),
                                           jnp.asarray(centre), 1.0, lo, hi))  # fmt: skip
    np.testing.assert_array_equal(x_none, centre)


def test_surrogate_step_of_many_variables_fits_only_when_determined(monkeypatch):
    """Above ``LAZY_FIT_COEFFICIENTS`` the fit sits in a ``cond`` on the archive's finite count:
    the same proposals as the fit-and-discard form, bit for bit, alone and under ``vmap``."""
    from phjax.eda import _local_model

    d = 22
    n_q = eda.n_quadratic_coefficients(d)
    assert n_q > _local_model.LAZY_FIT_COEFFICIENTS
    rng = np.random.default_rng(3)
    lo, hi = jnp.zeros(d), jnp.full(d, 2.0)
    x_star = rng.uniform(0.8, 1.2, d)
    m = rng.normal(size=(d, d))
    a = m @ m.T / d + np.eye(d)

    def q(x):
        u = (x - x_star) / 2.0
        return 1.0 + 0.5 * np.einsum("ki,ij,kj->k", u, a, u)

    ax = rng.uniform(0.7, 1.3, (3 * n_q, d))
    af = q(ax)
    af_few = np.where(np.arange(3 * n_q) < n_q - 1, af, np.inf)  # one finite point short
    af_just = np.where(np.arange(3 * n_q) < n_q, af, np.inf)  # just determined
    centre = jnp.asarray(ax[np.argmin(af)])
    args = lambda f: (jnp.asarray(ax), jnp.asarray(f), centre, 10.0, lo, hi)  # noqa: E731

    def step(f):
        return np.asarray(jax.jit(eda.surrogate_step)(*args(f)))

    x_fit, x_none, x_just = step(af), step(af_few), step(af_just)
    np.testing.assert_allclose(x_fit, x_star, atol=1e-6)  # determined: the Newton step lands
    np.testing.assert_array_equal(x_none, np.asarray(centre))  # undetermined: no step
    fs = jnp.stack([jnp.asarray(af), jnp.asarray(af_few)])

    def pair():  # traced afresh: the threshold is read at trace time
        batched = jax.vmap(eda.surrogate_step, in_axes=(None, 0, None, None, None, None))
        return np.asarray(jax.jit(batched)(jnp.asarray(ax), fs, centre, 10.0, lo, hi))

    both = pair()
    np.testing.assert_allclose(both, np.stack([x_fit, x_none]), rtol=1e-12)  # batched linear algebra
    monkeypatch.setattr(_local_model, "LAZY_FIT_COEFFICIENTS", n_q)  # the fit always runs
    np.testing.assert_array_equal(step(af), x_fit)
    np.testing.assert_array_equal(step(af_few), x_none)
    np.testing.assert_array_equal(step(af_just), x_just)
    assert not np.array_equal(x_just, np.asarray(centre))
    np.testing.assert_array_equal(pair(), both)


def test_success_rule_moves_the_scale_the_right_way():
    s = jnp.asarray(0.1)
    assert float(eda.success_rule(s, 0.0, 0.7)) == pytest.approx(0.07)  # no success: shrink
    assert float(eda.success_rule(s, 1.0, 0.7)) == pytest.approx(0.1 / 0.7**4)  # all: grow
    assert float(eda.success_rule(s, 0.2, 0.7)) == pytest.approx(0.1)  # one fifth: keep
    assert float(eda.success_rule(s, 0.1, 0.7)) < 0.1 < float(eda.success_rule(s, 0.4, 0.7))
    assert float(eda.success_rule(jnp.asarray(0.9), 1.0, 0.7)) == 1.0  # at most a box width


def test_gaussian_model_sample_is_mirrored_and_has_the_model_covariance():
    lo, hi = jnp.array([0.0, 0.0]), jnp.array([100.0, 1.0])
    C = jnp.array([[1.6, 0.6], [0.6, 0.4]])
    centre = jnp.array([50.0, 0.5])
    x = np.asarray(eda.gaussian_model_sample(KEY, centre, C, 0.05, lo, hi, 20001))
    assert x.shape == (20001, 2)
    half = 10001
    pair_sum = x[:10000] + x[half:]
    np.testing.assert_allclose(pair_sum, np.broadcast_to(2 * np.asarray(centre), pair_sum.shape),
                               rtol=1e-12)  # fmt: skip
    y = (x - np.asarray(centre)) / np.array([100.0, 1.0]) / 0.05
    np.testing.assert_allclose(np.cov(y.T), np.asarray(C), atol=0.05)
    xc = np.asarray(eda.gaussian_model_sample(KEY, jnp.array([99.0, 0.99]), C, 0.5, lo, hi, 500))
    assert np.all(xc >= 0) and np.all(xc <= np.array([100.0, 1.0]))


def test_elite_shape_and_rank_one_follow_the_elites():
    lo, hi = jnp.zeros(2), jnp.array([1.0, 10.0])
    t = np.linspace(-1, 1, 8)
    x = np.c_[0.5 + 0.1 * t, 5.0 + 1.0 * t]  # elites on the box diagonal direction (1, 1)
    f = np.abs(t)
    centre = jnp.asarray(x[np.argmin(f)])
    C = np.asarray(eda.elite_shape(jnp.asarray(x), jnp.asarray(f), centre, lo, hi, 6,
                                   jnp.eye(2)))  # fmt: skip
    np.testing.assert_allclose(np.trace(C), 2.0, rtol=1e-12)
    ev, evec = np.linalg.eigh(C)
    assert ev[0] > 0 and ev[1] / ev[0] > 5
    assert abs(abs(evec[:, 1] @ np.array([1, 1]) / math.sqrt(2)) - 1) < 1e-9
    old = jnp.array([[1.5, 0.2], [0.2, 0.5]])  # no spread: the old shape is kept
    same = eda.elite_shape(jnp.asarray(np.tile(x[:1], (8, 1))), jnp.asarray(f), jnp.asarray(x[0]),
                           lo, hi, 6, old)  # fmt: skip
    np.testing.assert_array_equal(np.asarray(same), np.asarray(old))
    R = np.asarray(eda.rank_one_update(jnp.eye(2), jnp.array([0.0, 0.3]), 0.5))
    np.testing.assert_allclose(R, [[0.5, 0.0], [0.0, 1.5]], rtol=1e-12)
    np.testing.assert_array_equal(np.asarray(eda.rank_one_update(old, jnp.zeros(2), 0.5)), old)


def _half_plane(x):
    # a quadratic whose minimiser (0.3, 0.3) is cut off by x0 + x1 >= 0.8: the optimum (0.4, 0.4),
    # J* = 0.02, sits on the constraint (the common case of the planner: kappa_max binds)
    return jnp.where(x[:, 0] + x[:, 1] >= 0.8, jnp.sum((x - 0.3) ** 2, axis=-1), jnp.inf)


def test_improved_beats_paper_on_a_constrained_optimum():
    lo, hi = jnp.zeros(2), jnp.ones(2)
    # medians over 128 keys: over 32 keys the improved median ranged 0.07-0.20 between key sets
    # (256 keys: improved 0.116, paper 0.256)
    keys = jax.random.split(KEY, 128)
    imp = jax.vmap(lambda k: minimize(_half_plane, lo, hi, k, n_pop=4, n_gen=8, n_local=8,
                                          variant="improved").f)(keys)  # fmt: skip
    pap = jax.vmap(lambda k: minimize(_half_plane, lo, hi, k, n_pop=10, n_gen=8).f)(keys)
    gap_imp, gap_pap = np.asarray(imp) / 0.02 - 1, np.asarray(pap) / 0.02 - 1  # both 100 evals
    assert np.all(np.isfinite(gap_imp)) and np.all(gap_imp >= -1e-12)
    assert np.median(gap_imp) < 0.15 and np.median(gap_imp) < 0.6 * np.median(gap_pap)


def test_improved_scale_widens_while_nothing_is_feasible():
    inf = lambda x: jnp.full(x.shape[:1], jnp.inf)  # noqa: E731
    lo, hi = jnp.zeros(2), jnp.ones(2)
    s, s1 = jax.jit(lambda k: (s := init_state(k, inf, lo, hi, n_pop=4, variant="improved"),
                               step_state(s, k, inf, lo, hi, variant="improved", n_local=4)))(KEY)
    assert float(s1.scale) > float(s.scale)
    assert np.all(np.isfinite(np.asarray(s1.x))) and np.isposinf(float(s1.best_f))


def test_improved_determinism_vmap_equals_loop_and_exact_evals():
    lo, hi = jnp.zeros(2), jnp.ones(2)
    keys = jax.random.split(KEY, 3)
    kw = dict(n_pop=4, n_gen=6, n_local=5, variant="improved")
    one = jax.jit(lambda k: minimize(_half_plane, lo, hi, k, **kw))
    out = jax.jit(jax.vmap(lambda k: minimize(_half_plane, lo, hi, k, **kw)))(keys)
    for i in range(3):
        a, b = one(keys[i]), one(keys[i])
        for u, v in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
            assert np.array_equal(np.asarray(u), np.asarray(v))  # bit for bit
        # batched and unbatched solve/eigh/cholesky round differently (1e-12 relative, grown to
        # 1e-8 over 6 generations on the ill-conditioned fits of a linear objective)
        np.testing.assert_allclose(np.asarray(out.history_f[i]), np.asarray(a.history_f), rtol=1e-7)
        np.testing.assert_allclose(np.asarray(out.x[i]), np.asarray(a.x), rtol=1e-7)
        assert int(a.n_evals) == eda.evals_per_run(4, 6, "improved", 5) == 4 + 6 * 9
        assert np.all(np.diff(np.asarray(a.history_f)) <= 0)  # the best never worsens
    r = minimize(lambda x: jnp.zeros(x.shape[:1]), lo, hi, KEY, stall=2, **kw)
    assert int(r.n_gen) == 2 and int(r.n_evals) == 4 + 2 * 9  # stall stop counts exactly


@pytest.mark.parametrize("variant", ["paper", "improved"])
def test_predrawn_random_numbers_equal_stepwise_draws(variant):
    """eda.minimize draws every generation's random numbers before its loop (eda.draw, vmapped over
    the generation keys); the run equals init + a scan of step(state, key), which draws inside
    each generation, bit for bit."""
    lo, hi = jnp.zeros(3), jnp.ones(3)
    key = jax.random.key(11)

    @jax.jit
    def stepwise(key):
        keys = jax.random.split(key, 7)
        s = init_state(keys[0], sphere, lo, hi, n_pop=8, variant=variant)
        body = lambda s, k: (step_state(s, k, sphere, lo, hi, n_gen=6, variant=variant), None)  # noqa: E731
        return jax.lax.scan(body, s, keys[1:])[0]

    s = stepwise(key)
    for predraw in (True, False):
        r = jax.jit(lambda k, p=predraw: minimize(sphere, lo, hi, k, n_pop=8, n_gen=6, variant=variant,
                                                     predraw=p))(key)  # fmt: skip
        assert np.array_equal(np.asarray(s.best_x), np.asarray(r.x))
        assert np.array_equal(np.asarray(s.x), np.asarray(r.history_x[-1]))


def test_draw_fields_have_their_distributions():
    """eda.draw cuts one uniform draw into the generation's numbers: the uniform fields lie in
    [0, 1) with mean 1/2 and variance 1/12, the Gaussian field (inverse normal CDF) is N(0, 1)
    (moments and a Kolmogorov-Smirnov test), and different keys give different numbers."""
    from scipy import stats

    keys = jax.random.split(jax.random.key(5), 400)
    r = jax.vmap(lambda k: eda.make("improved", n_pop=10).draw(k, 2, jnp.float64))(keys)
    for u in (r.sample, r.chosen, r.gene, r.vacc):
        u = np.asarray(u).ravel()
        assert u.min() >= 0.0 and u.max() < 1.0
        assert abs(u.mean() - 0.5) < 0.01 and abs(u.var() - 1 / 12) < 0.005
    z = np.asarray(r.gauss).ravel()
    assert z.size == 400 * 2 * 2 and np.all(np.isfinite(z))  # improved, n_pop 10: 2 pairs of D = 2
    assert abs(z.mean()) < 0.06 and abs(z.std() - 1.0) < 0.05
    assert stats.kstest(z, "norm").pvalue > 1e-3
    assert not np.array_equal(np.asarray(r.sample[0]), np.asarray(r.sample[1]))


def test_improved_backtracks_an_infeasible_surrogate_step():
    """state.probe holds the last surrogate candidate exactly when the fitness rejected it (the
    next surrogate candidate is then the midpoint toward the best); the paper variant never sets
    it.  Fitness: a quadratic whose unconstrained optimum lies beyond a linear constraint."""

    def f(x):
        v = jnp.sum((x - jnp.array([0.1, 0.4])) ** 2, -1)
        return jnp.where(x[..., 0] + 0.5 * x[..., 1] >= 0.5, v, jnp.inf)

    lo, hi = jnp.zeros(2), jnp.ones(2)
    step = jax.jit(lambda s, k: step_state(s, k, f, lo, hi, variant="improved", n_local=6, n_gen=12))
    st = init_state(jax.random.key(1), f, lo, hi, n_pop=2, variant="improved")
    assert np.all(np.isnan(np.asarray(st.probe)))
    set_ = 0
    for i in range(12):
        st = step(st, jax.random.key(10 + i))
        probe = np.asarray(st.probe)
        assert np.all(np.isnan(probe)) or (np.all(np.isfinite(probe)) and not np.isfinite(float(f(st.probe))))
        set_ += bool(np.all(np.isfinite(probe)))
    assert set_ >= 3
    sp = init_state(jax.random.key(1), f, lo, hi, n_pop=4)
    for i in range(4):
        sp = step_state(sp, jax.random.key(10 + i), f, lo, hi)
    assert "probe" not in eda.paper.State._fields  # the paper's EDA has no surrogate to backtrack


def _small_disc(x):
    """A quadratic feasible only in a disc of radius 0.03 (0.28 % of the unit box) away from its
    unconstrained optimum; returns ``(f, v)`` with ``v`` the distance outside the disc."""
    d = jnp.sqrt(jnp.sum((x - jnp.array([0.83, 0.77])) ** 2, -1))
    return jnp.where(d <= 0.03, jnp.sum((x - 0.5) ** 2, -1), jnp.inf), d - 0.03


def test_graded_fitness_leads_the_improved_variant_into_a_small_feasible_set():
    """A fitness returning (f, v) ranks infeasible individuals by v (Deb's rules): the improved
    variant's local model then walks into a feasible set its samples would rarely hit.  With f
    alone the same budget finds it in about a quarter of the runs (256 keys: 0.94 vs 0.25)."""
    lo, hi = jnp.zeros(2), jnp.ones(2)
    keys = jax.random.split(jax.random.key(7), 256)
    kw = dict(n_pop=2, n_gen=12, n_local=6, variant="improved")
    run = lambda fn: jax.jit(jax.vmap(lambda k: minimize(fn, lo, hi, k, **kw).f))(keys)  # noqa: E731
    graded = np.isfinite(np.asarray(run(_small_disc))).mean()
    plain = np.isfinite(np.asarray(run(lambda x: _small_disc(x)[0]))).mean()
    assert graded >= 0.85 and graded >= 2.5 * plain


def test_graded_fitness_contract_and_an_ungraded_run_is_unchanged():
    lo, hi = jnp.zeros(2), jnp.ones(2)
    x = jnp.array([[0.83, 0.77], [0.1, 0.1], [0.5, 0.5]])
    nan_v = lambda x: (_small_disc(x)[0], jnp.array([5.0, jnp.nan, -1.0]))  # noqa: E731
    f, v, graded = eda.evaluate_fitness(nan_v, x)
    assert graded and np.isfinite(float(f[0])) and not np.any(np.isfinite(np.asarray(f[1:])))
    # feasible: 0 whatever v says; NaN -> inf; negative -> 0
    np.testing.assert_array_equal(np.asarray(v), [0.0, np.inf, 0.0])
    with pytest.raises(ValueError, match="violation v of shape"):
        eda.evaluate_fitness(lambda x: (_small_disc(x)[0], jnp.zeros(2)), x)
    with pytest.raises(ValueError, match=r"f or \(f, v\)"):
        eda.evaluate_fitness(lambda x: (*_small_disc(x), 0), x)
    # the best while nothing is feasible is the least violating individual
    far = lambda x: (jnp.full(x.shape[:1], jnp.inf), jnp.sum(x, -1))  # noqa: E731
    s = init_state(KEY, far, lo, hi, n_pop=6)
    assert float(s.best_v) == float(jnp.min(s.v))
    assert np.array_equal(np.asarray(s.best_x), np.asarray(s.x[jnp.argmin(s.v)]))
    # with f alone the violations are zeros and the run is that of a fitness returning (f, 0)
    for variant in ("paper", "improved"):
        a = minimize(_half_plane, lo, hi, KEY, n_pop=4, n_gen=5, n_local=4, variant=variant)
        b = minimize(lambda x: (_half_plane(x), jnp.zeros(x.shape[:1])), lo, hi, KEY, n_pop=4,
                         n_gen=5, n_local=4, variant=variant)  # fmt: skip
        assert np.array_equal(np.asarray(a.history_x), np.asarray(b.history_x)), variant


@pytest.mark.parametrize("variant", ["paper", "improved"])
def test_stall_stop_ends_the_loop_and_equals_masked_steps(variant):
    """With ``stall`` the loop ends at the stop (a while_loop); the result and the history equal
    init + every step (``step`` holds a finished state), bit for bit, also under vmap where the
    runs stop at different generations."""
    lo, hi = jnp.zeros(2), jnp.ones(2)
    coarse = lambda x: jnp.round(jnp.sum((x - 0.3) ** 2, -1), 2)  # noqa: E731 - plateaus: stalls
    kw = dict(n_pop=4, n_gen=12, stall=2, variant=variant)

    @jax.jit
    def stepwise(key):
        keys = jax.random.split(key, 13)
        s = init_state(keys[0], coarse, lo, hi, n_pop=4, variant=variant)

        def body(s, k):
            s = step_state(s, k, coarse, lo, hi, n_gen=12, stall=2, variant=variant)
            return s, (s.best_f, s.x)

        return jax.lax.scan(body, s, keys[1:])

    keys = jax.random.split(jax.random.key(21), 6)
    batched = jax.jit(jax.vmap(lambda k: minimize(coarse, lo, hi, k, **kw)))(keys)
    gens = []
    for i, k in enumerate(keys):
        s, (hf, hx) = stepwise(k)
        for predraw in (True, False):
            r = jax.jit(lambda k, p=predraw: minimize(coarse, lo, hi, k, predraw=p, **kw))(k)
            # drawn in the loop: bit for bit; predrawn and sliced in the while_loop, XLA fuses the
            # arithmetic on the slices differently (measured: 1 ulp in one of 6 runs)
            same = np.array_equal if not predraw else partial(np.allclose, rtol=1e-14, atol=0)
            assert same(np.asarray(r.history_f[1:]), np.asarray(hf))
            assert same(np.asarray(r.history_x[1:]), np.asarray(hx))
            assert same(np.asarray(r.x), np.asarray(s.best_x)) and int(r.n_gen) == int(s.gen)
        np.testing.assert_array_equal(np.asarray(batched.history_f[i]), np.asarray(r.history_f))
        gens.append(int(r.n_gen))
    assert min(gens) < 12 and len(set(gens)) > 1  # the runs stop early, at different generations


def test_problem_evaluate_is_the_optimisers_view_of_the_fitness():
    def fitness(x):
        f = jnp.sum((x - 0.3) ** 2, axis=-1)
        return jnp.where(x[:, 0] > 0.9, jnp.nan, f), jnp.where(x[:, 0] > 0.9, 2.0, -1.0)

    p = eda.Problem(jnp.zeros(2), jnp.ones(2), fitness)
    f, v = p.evaluate(jnp.array([[0.3, 0.3], [1.0, 0.0]]))
    assert f.tolist() == [0.0, float("inf")]  # NaN -> inf
    assert v.tolist() == [0.0, 2.0]  # 0 where feasible, the violation elsewhere
    f1, v1 = eda.Problem(jnp.zeros(2), jnp.ones(2), lambda x: x[:, 0]).evaluate(jnp.ones((3, 2)))
    assert f1.tolist() == [1.0] * 3 and v1.tolist() == [0.0] * 3  # ungraded: zeros
