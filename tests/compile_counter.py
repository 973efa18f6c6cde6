"""JAX's compile counter for the tests that obstacles are data: the tracing and compilation events
reported while a function runs."""

import jax
import numpy as np

_EVENTS = ("/jax/core/compile/jaxpr_trace_duration", "/jax/core/compile/backend_compile_duration")


def compiles(fn):
    """``(fn(), events)``: the tracing and compilation events JAX reports while ``fn`` runs (a
    fresh function traced afterwards proves the listener live)."""
    events = []

    def listen(event, duration, **kwargs):
        if event in _EVENTS:
            events.append(event)

    jax.monitoring.register_event_duration_secs_listener(listen)
    try:
        out = fn()
        jax.block_until_ready(out)
        seen = list(events)
        jax.jit(lambda x: x + 1.0)(np.float64(2.0))  # the listener is live: a new function traces
    finally:
        jax.monitoring.unregister_event_duration_listener(listen)
    assert _EVENTS[0] in events[len(seen) :]
    return out, seen
