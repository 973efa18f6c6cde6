"""phjax.progress: plain lines off a terminal, tqdm on one (or plain lines without tqdm), the
sweep hook, and the compile notice."""

import io
import sys
import time

import jax
import numpy as np
import pytest

from phjax import progress


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_plain_lines_when_not_a_terminal():
    out = io.StringIO()
    with progress.bar(3, "work", "cases", stream=out, interval=0.0) as b:
        for i in range(3):
            b.update(i + 1)
    lines = out.getvalue().splitlines()
    assert [ln.split(" (")[0] for ln in lines] == ["work: 1/3 cases", "work: 2/3 cases", "work: 3/3 cases"]
    assert "\r" not in out.getvalue()


def test_plain_lines_are_throttled_but_the_last_step_prints():
    out = io.StringIO()
    b = progress.bar(100, "sweep", "pts", stream=out, interval=3600.0)
    for i in range(100):
        b(i + 1, 100)
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and lines[-1].startswith("sweep: 100/100 pts (100%)")
    assert b.closed


def test_tqdm_on_a_terminal():
    pytest.importorskip("tqdm")
    out = _Terminal()
    with progress.bar(4, "fleet", "steps", stream=out) as b:
        assert b._tqdm is not None
        for i in range(4):
            b.update(i + 1)
    assert "fleet" in out.getvalue() and "4/4" in out.getvalue()


def test_plain_lines_on_a_terminal_without_tqdm(monkeypatch):
    monkeypatch.setitem(sys.modules, "tqdm", None)  # import tqdm -> ImportError
    out = _Terminal()
    b = progress.bar(2, "study", stream=out, interval=0.0)
    assert b._tqdm is None
    b.update(2)
    assert out.getvalue().startswith("study: 2/2 it (100%)")


def test_disabled_bar_prints_nothing_and_iterate_yields_everything():
    out = io.StringIO()
    b = progress.bar(5, "x", stream=out, enabled=False)
    b.update(5)
    assert out.getvalue() == ""
    out = io.StringIO()
    assert list(progress.iterate(["a", "b", "c"], "items", stream=out, interval=0.0)) == ["a", "b", "c"]
    assert out.getvalue().splitlines()[-1].startswith("items: 3/3 it")


PHASE = "/jax/core/compile/backend_compile_duration"


def test_compile_notice_after_the_delay_names_what_and_the_cache(monkeypatch):
    monkeypatch.setattr("phjax.runtime.compilation_cache_dir", lambda: "/some/cache")
    out = io.StringIO()
    with progress.compile_notice("the thing", stream=out, delay=0.0, prefix="test"):
        jax.monitoring.record_scalar(PHASE, time.time())  # a compilation starts ...
        time.sleep(0.3)
        jax.monitoring.record_event_duration_secs(PHASE, 0.3)  # ... and ends
    text = out.getvalue()
    assert text.startswith("test: compiling the thing (first run only; later runs load it from the cache "
                           "at /some/cache) ...\n")  # fmt: skip
    assert "test: compiled the thing" in text


def test_compile_notice_is_quiet_for_quick_compilations():
    out = io.StringIO()
    with progress.compile_notice("quick", stream=out, delay=30.0):
        jax.monitoring.record_scalar(PHASE, time.time())
        jax.monitoring.record_event_duration_secs(PHASE, 0.01)
    assert out.getvalue() == ""


def test_compile_notice_says_when_the_cache_is_off(monkeypatch):
    monkeypatch.setattr("phjax.runtime.compilation_cache_dir", lambda: None)
    out = io.StringIO()
    with progress.compile_notice("it", stream=out, delay=0.0):
        jax.monitoring.record_scalar(PHASE, time.time())
        time.sleep(0.3)
        jax.monitoring.record_event_duration_secs(PHASE, 0.3)
    assert "the compilation cache is off" in out.getvalue()


def test_compile_notice_on_a_real_compilation():
    out = io.StringIO()

    def slow_to_trace(x):
        for _ in range(300):  # a few hundred ops: tracing and compiling take a noticeable time
            x = jax.numpy.sin(x) * 1.0001 + 0.5
        return x

    with progress.compile_notice("a long function", stream=out, delay=0.0):
        jax.jit(slow_to_trace)(np.float64(np.random.default_rng().random())).block_until_ready()
    assert "compiling a long function" in out.getvalue()


def test_sweep_progress_hook_gets_done_and_total():
    from phjax.sweeps import sweep

    calls = []
    hook = lambda done, total: calls.append((done, total))  # noqa: E731
    sweep([0.0, 0.0, 0.0], [600.0, 800.0, 2.0], eps=np.linspace(0.1, 0.6, 10), theta_s=[0.0, 0.5, 1.0],
          relative=True, chunk_size=8, store=False, progress=hook)  # fmt: skip
    assert calls == [(8, 30), (16, 30), (24, 30), (30, 30)]


def test_compile_notice_is_quiet_while_the_cache_serves(monkeypatch):
    monkeypatch.setattr("phjax.runtime.compilation_cache_dir", lambda: "/some/cache")
    out = io.StringIO()
    with progress.compile_notice("cached", stream=out, delay=0.1):
        jax.monitoring.record_event("/jax/compilation_cache/cache_hits")
        jax.monitoring.record_scalar(PHASE, time.time())
        time.sleep(0.3)
        jax.monitoring.record_event_duration_secs(PHASE, 0.3)
    assert out.getvalue() == ""
