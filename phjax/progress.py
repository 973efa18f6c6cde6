"""Progress on stderr: a bar for long loops, and a notice when a compilation takes a while.

:func:`bar` draws a tqdm bar when the stream is a terminal and tqdm is installed, and writes
plain lines otherwise (a log file, CI, a pipe), at most one every few seconds.
:func:`compile_notice` says what is being compiled once a compilation has run for a second,
and where its executables are cached; a run that loads them from the cache is quiet.
Nothing here imports JAX until it is needed (docs/runtime.md).
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import TextIO

__all__ = ["Bar", "bar", "compile_notice", "iterate"]


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # closed or not a file
        return False


class Bar:
    """A progress bar over ``total`` steps: ``update(done)`` with the number done so far.

    Also callable as ``bar(done, total)``, the hook form that :func:`phjax.sweep` takes.
    Closes itself when ``done`` reaches ``total``.
    """

    def __init__(self, total: int, desc: str, unit: str = "it", *, stream: TextIO | None = None,
                 enabled: bool = True, interval: float = 5.0, use_tqdm: bool | None = None):  # fmt: skip
        self.total, self.desc, self.unit = int(total), desc, unit
        self.stream = sys.stderr if stream is None else stream
        self.enabled, self.interval = enabled, interval
        self.done, self.closed = 0, False
        self._t0 = time.perf_counter()
        self._last = -float("inf")
        self._tqdm = None
        if enabled and (use_tqdm if use_tqdm is not None else _is_terminal(self.stream)):
            try:
                from tqdm import tqdm
            except ImportError:  # plain lines instead (tqdm is optional: docs/runtime.md)
                tqdm = None
            if tqdm is not None:
                self._tqdm = tqdm(total=self.total, desc=desc, unit=unit, file=self.stream,
                                  dynamic_ncols=True, unit_scale=self.total >= 10_000)  # fmt: skip

    def update(self, done: int) -> None:
        if not self.enabled or self.closed:
            return
        done = min(int(done), self.total)
        if self._tqdm is not None:
            self._tqdm.update(done - self.done)
            self.done = done
        else:
            self.done = done
            now = time.perf_counter()
            if done >= self.total or now - self._last >= self.interval:
                self._last = now
                self._line(now)
        if done >= self.total:
            self.close()

    def __call__(self, done: int, total: int | None = None) -> None:
        if total is not None and total != self.total:
            self.total = int(total)
            if self._tqdm is not None:
                self._tqdm.total = self.total
        self.update(done)

    def _line(self, now: float) -> None:
        elapsed = now - self._t0
        pct = 100.0 * self.done / max(self.total, 1)
        rate = f", {self.done / elapsed:.3g} {self.unit}/s" if elapsed > 0 and self.done else ""
        self.stream.write(f"{self.desc}: {self.done}/{self.total} {self.unit} ({pct:.0f}%) "
                          f"in {elapsed:.1f} s{rate}\n")  # fmt: skip
        self.stream.flush()

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        if self._tqdm is not None:
            self._tqdm.close()

    def __enter__(self) -> Bar:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def bar(total: int, desc: str, unit: str = "it", *, stream: TextIO | None = None, enabled: bool = True,
        interval: float = 5.0) -> Bar:  # fmt: skip
    """A :class:`Bar` on ``stream`` (default stderr): tqdm on a terminal, plain lines elsewhere.

    Args:
      total: number of steps.
      desc: what is counted, printed first (``"sweep"``).
      unit: name of one step (``"pts"``).
      enabled: ``False`` gives a bar that prints nothing.
      interval: least seconds between two plain lines (the last step always prints).
    """
    return Bar(total, desc, unit, stream=stream, enabled=enabled, interval=interval)


def iterate(items: Iterable, desc: str, unit: str = "it", *, total: int | None = None, **kw) -> Iterator:
    """Yield ``items`` with a :func:`bar` that counts them (``total`` defaults to ``len(items)``)."""
    if total is None:
        total = len(items)  # type: ignore[arg-type]
    with bar(total, desc, unit, **kw) as b:
        for i, item in enumerate(items):
            yield item
            b.update(i + 1)


# JAX records a scalar (the start time) when each phase of a compilation starts and its duration
# when it ends (jax._src.dispatch.log_elapsed_time); the persistent cache covers the last phase.
_PHASES = (
    "/jax/core/compile/jaxpr_trace_duration",
    "/jax/core/compile/jaxpr_to_mlir_module_duration",
    "/jax/core/compile/backend_compile_duration",
)


@contextmanager
def compile_notice(what: str, *, stream: TextIO | None = None, delay: float = 1.0, prefix: str = "phjax"):
    """Inside the block, say on ``stream`` what is compiling once a compilation has run ``delay`` s.

    The notice names the cache directory in use (or says the cache is off); after the block a
    second line gives the compile time, or says the executables came from the cache.  Quiet
    when nothing took ``delay`` seconds, and while every executable so far came from the cache.

    Args:
      what: what the block compiles, as a noun phrase (``"the planner for 1 problem"``).
      delay: seconds of compilation before the notice is printed.
    """
    import jax

    from phjax.runtime import compilation_cache_dir

    stream = sys.stderr if stream is None else stream
    lock = threading.Lock()
    state = {"depth": 0, "timer": None, "said": False, "hits": 0, "misses": 0, "backend": 0.0}
    cache = compilation_cache_dir()

    def say():
        with lock:
            # quiet while the cache is serving: every executable so far was loaded, none compiled
            if state["said"] or state["depth"] == 0 or (state["hits"] and not state["misses"]):
                return
            state["said"] = True
        where = (f"first run only; later runs load it from the cache at {cache}" if cache else
                 "the compilation cache is off, so every run compiles it again")  # fmt: skip
        stream.write(f"{prefix}: compiling {what} ({where}) ...\n")
        stream.flush()

    def on_start(event, value, **kw):
        if event not in _PHASES:
            return
        with lock:
            state["depth"] += 1
            if state["depth"] == 1 and not state["said"] and state["timer"] is None:
                t = threading.Timer(delay, say)
                t.daemon = True
                state["timer"] = t
                t.start()

    def on_end(event, duration, **kw):
        if event not in _PHASES:
            return
        with lock:
            if event == _PHASES[2]:
                state["backend"] += duration
            state["depth"] = max(state["depth"] - 1, 0)
            if state["depth"] == 0 and state["timer"] is not None:
                state["timer"].cancel()
                state["timer"] = None

    def on_event(event, **kw):
        if event == "/jax/compilation_cache/cache_hits":
            state["hits"] += 1
        elif event == "/jax/compilation_cache/cache_misses":
            state["misses"] += 1

    mon = jax.monitoring
    mon.register_scalar_listener(on_start)
    mon.register_event_duration_secs_listener(on_end)
    mon.register_event_listener(on_event)
    t0 = time.perf_counter()
    try:
        yield
    finally:
        mon.unregister_scalar_listener(on_start)
        mon.unregister_event_duration_listener(on_end)
        mon.unregister_event_listener(on_event)
        with lock:
            if state["timer"] is not None:
                state["timer"].cancel()
            said = state["said"]
        if said:
            took = time.perf_counter() - t0
            if state["misses"] == 0 and state["hits"] > 0:
                stream.write(f"{prefix}: loaded {what} from the cache ({took:.1f} s)\n")
            else:
                stream.write(f"{prefix}: compiled {what} ({state['backend']:.1f} s in XLA; {took:.1f} s "
                             "with its first run)\n")  # fmt: skip
            stream.flush()
