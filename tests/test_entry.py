"""Entry points keep their traced programs beside the compilation cache (phjax/_entry.py): a
second call site (or process) loads the program instead of tracing; results are the plain jit's
bit for bit; what cannot be named stably, or is traced, takes the plain jit."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from phjax import _entry, eda, runtime

TRACES = []


def _Cfg(power, fn=None):  # a static argument: a phjax dataclass (and a function)
    return (eda.make("paper", n_pop=power + 1), fn)


def _fun(x, y, *, cfg):
    alg, fn = cfg
    TRACES.append(alg.n_pop)
    out = jnp.sin(x) ** (alg.n_pop - 1) + y
    return out if fn is None else fn(out)


@pytest.fixture
def cache(tmp_path):
    before = runtime.compilation_cache_dir()
    assert runtime.enable_compilation_cache(tmp_path) == str(tmp_path)
    yield tmp_path
    if before is None:
        runtime.disable_compilation_cache()
    else:
        runtime.enable_compilation_cache(before)


def _programs(path):
    return sorted((path / _entry.PROGRAMS_SUBDIR).glob("_fun-*.pkl"))


def test_program_is_kept_and_loaded_without_tracing(cache):
    TRACES.clear()
    x = jnp.linspace(0.0, 1.0, 5)
    y = jnp.asarray(2.0, x.dtype)
    plain = jax.jit(_fun, static_argnames="cfg")(x, y, cfg=_Cfg(3))
    a = _entry.EntryPoint(_fun, ("cfg",))
    first = a(x, y, cfg=_Cfg(3))
    assert len(_programs(cache)) == 1
    n = len(TRACES)
    b = _entry.EntryPoint(_fun, ("cfg",))  # a new entry point: as a new process sees it
    second = b(x, y, cfg=_Cfg(3))
    assert len(TRACES) == n  # loaded, not traced
    np.testing.assert_array_equal(np.asarray(first), np.asarray(plain))
    np.testing.assert_array_equal(np.asarray(second), np.asarray(plain))
    b(x, y, cfg=_Cfg(2))  # another static value: another program
    b(jnp.ones(7), y, cfg=_Cfg(2))  # another shape: another program
    assert len(_programs(cache)) == 3


def test_damaged_program_is_replaced(cache):
    x = jnp.ones(3)
    y = jnp.asarray(1.0, x.dtype)
    _entry.EntryPoint(_fun, ("cfg",))(x, y, cfg=_Cfg(4))
    (path,) = _programs(cache)
    path.write_bytes(b"not a program")
    out = _entry.EntryPoint(_fun, ("cfg",))(x, y, cfg=_Cfg(4))
    np.testing.assert_array_equal(np.asarray(out), np.sin(np.ones(3, np.asarray(x).dtype)) ** 4 + 1.0)
    assert path.read_bytes() != b"not a program"


def test_unstable_static_or_traced_call_takes_the_plain_jit(cache):
    x = jnp.ones(3)
    y = jnp.asarray(1.0, x.dtype)
    ep = _entry.EntryPoint(_fun, ("cfg",))
    out = ep(x, y, cfg=_Cfg(2, lambda v: v * 2))  # a lambda has no name across processes
    np.testing.assert_allclose(np.asarray(out), 2 * (np.sin(1.0) ** 2 + 1.0), rtol=1e-6)
    assert _programs(cache) == []
    traced = jax.jit(lambda x: ep(x, y, cfg=_Cfg(2)))(x)  # tracers: the plain jit inside
    np.testing.assert_allclose(np.asarray(traced), np.sin(1.0) ** 2 + 1.0, rtol=1e-6)
    assert _programs(cache) == []


def test_without_the_cache_nothing_is_written(tmp_path):
    runtime.disable_compilation_cache()
    ep = _entry.EntryPoint(_fun, ("cfg",))
    ep(jnp.ones(2), jnp.zeros((), jnp.ones(2).dtype), cfg=_Cfg(1))
    assert _entry.programs_dir() is None


@pytest.mark.parametrize(
    "value, stable",
    [
        ((1, 2.5, "a", None, True), True),
        (_entry.EntryPoint, True),
        (functools.partial(_entry.entry_point, static_argnames=("a",)), True),
        (np.dtype("float32"), True),
        (lambda: 0, False),
        (object(), False),
        (print, False),  # not phjax's: its code is not covered by the source hash
    ],
)
def test_stable_names(value, stable):
    if stable:
        assert isinstance(_entry._stable(value), str)
    else:
        with pytest.raises(_entry._Unstable):
            _entry._stable(value)


def _bound(cfg):  # a latency rule of the static arguments: n_pop == 2 is "one problem"
    return cfg[0].n_pop == 2


@pytest.fixture(params=[False, True], ids=["no-cache", "cache"])
def cache_on_or_off(request, tmp_path):
    """Each test twice: with the compilation cache off and on (a fresh directory)."""
    before = runtime.compilation_cache_dir()
    if request.param:
        runtime.enable_compilation_cache(tmp_path)
    else:
        runtime.disable_compilation_cache()
    yield request.param
    if before is None:
        runtime.disable_compilation_cache()
    else:
        runtime.enable_compilation_cache(before)


def test_latency_bound_calls_compile_with_the_latency_options(cache_on_or_off, monkeypatch):
    """The options reach XLA on both paths (plain jit and the kept program), and only for the
    calls the rule names: an option XLA does not know fails that call's compilation alone."""
    x = jnp.ones(3)
    y = jnp.asarray(1.0, x.dtype)
    monkeypatch.setattr(_entry, "latency_options", lambda: (("xla_cpu_no_such_option", True),))
    ep = _entry.EntryPoint(_fun, ("cfg",), latency_bound=_bound)
    np.testing.assert_allclose(np.asarray(ep(x, y, cfg=_Cfg(2))), np.sin(1.0) ** 2 + 1.0, rtol=1e-6)
    with pytest.raises(Exception, match="xla_cpu_no_such_option"):
        ep(x, y, cfg=_Cfg(1))
    monkeypatch.undo()
    ep = _entry.EntryPoint(_fun, ("cfg",), latency_bound=_bound)
    plain = jax.jit(_fun, static_argnames="cfg")(x, y, cfg=_Cfg(1))
    np.testing.assert_array_equal(np.asarray(ep(x, y, cfg=_Cfg(1))), np.asarray(plain))
    assert _entry.latency_options() in ep._jits
    # under an outer transformation the call is inlined (jit refuses options on a nested jit)
    inner = jax.jit(lambda x: ep(x, y, cfg=_Cfg(1)))(x)
    np.testing.assert_allclose(np.asarray(inner), np.asarray(plain), rtol=1e-6)
    np.testing.assert_allclose(np.asarray(jax.vmap(lambda x: ep(x, y, cfg=_Cfg(1)))(x[:, None]))[:, 0],
                               np.asarray(plain), rtol=1e-6)  # fmt: skip


def test_latency_options_unknown_to_jaxlib_are_dropped(monkeypatch):
    monkeypatch.setattr(_entry, "LATENCY_OPTIONS", (("xla_cpu_no_such_option", True),))
    _entry.latency_options.cache_clear()
    try:
        assert _entry.latency_options() == ()
    finally:
        monkeypatch.undo()
        _entry.latency_options.cache_clear()
    assert _entry.latency_options() == _entry.LATENCY_OPTIONS


def test_single_plan_and_replan_are_latency_bound():
    from phjax import planner, replanning

    lat, plan = _entry.latency_options(), planner._plan_batch._options
    assert plan(dict(settings=None, batch=(), split_key=True)) == lat
    assert plan(dict(settings=None, batch=(1, 1), split_key=False)) == lat
    assert plan(dict(settings=None, batch=(2,), split_key=True)) == ()
    assert replanning.replan_at._options(dict(n_pop=10, n_gen=10, stall=None, turn_order="behind",
                                              variant="improved")) == lat  # fmt: skip


def _host_double(v):  # a callback: its custom call cannot be exported
    return jax.pure_callback(lambda a: np.asarray(a) * 2, jax.ShapeDtypeStruct(v.shape, v.dtype), v)


def test_latency_bound_call_that_cannot_be_exported_takes_the_plain_jit(cache_on_or_off):
    x = jnp.ones(3)
    y = jnp.asarray(1.0, x.dtype)
    ep = _entry.EntryPoint(_fun, ("cfg",), latency_bound=_bound)
    out = ep(x, y, cfg=_Cfg(1, _host_double))
    np.testing.assert_allclose(np.asarray(out), 2 * (np.sin(1.0) + 1.0), rtol=1e-6)
