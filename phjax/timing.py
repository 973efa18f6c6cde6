r"""Time along a PH path flown at constant speed.

Because the cumulative arc length ``s(t)`` of a PH quintic is a polynomial, a UAV flying at
constant speed ``V`` is at parameter ``t = s^{-1}(V tau)`` at time ``tau`` (exactly, up to the
root-finder's rounding; :func:`phjax.ph.param_at_length`).  Position, heading and curvature at
any time follow from the curve.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from phjax import ph

__all__ = ["FlightState", "state_at_length", "state_at_time", "flight_time"]


class FlightState(NamedTuple):
    """Kinematic state, each field with shape ``batch + times.shape`` (``xy`` adds ``(2,)``)."""

    xy: jax.Array
    heading: jax.Array
    curvature: jax.Array
    arc_length: jax.Array
    t: jax.Array


@jax.jit
def state_at_length(c: ph.PHQuintic, s) -> FlightState:
    """State at arc length ``s`` (clamped to ``[0, S]``); outer product over ``s`` like :func:`phjax.evaluate`."""
    t = ph.param_at_length(c, s)
    # t has shape batch + s.shape; evaluate per element (not outer) with a flat vmap
    batch = c.batch_shape
    cb = jax.tree.map(lambda a: a.reshape((-1,) + a.shape[len(batch):]), c)
    tf = t.reshape((cb.valid.shape[0], -1))

    def one(ci, ti):
        return ph.evaluate(ci, ti), ph.tangent_angle(ci, ti), ph.curvature(ci, ti)

    xy, head, kap = jax.vmap(one)(cb, tf)
    shape = t.shape
    total = ph.arc_length(c)[(...,) + (None,) * (len(shape) - len(batch))]
    s_arr = jnp.broadcast_to(jnp.clip(jnp.asarray(s, c.dtype), 0.0, total), shape)
    return FlightState(xy.reshape(shape + (2,)), head.reshape(shape), kap.reshape(shape), s_arr, t)


@jax.jit
def state_at_time(c: ph.PHQuintic, speed, times) -> FlightState:
    """State at ``times`` for a UAV leaving ``r(0)`` at time 0 with constant ``speed``.

    Args:
      c: curve(s), batch shape ``B``.
      speed: scalar or array broadcastable to ``B``.
      times: times; result shape ``B + times.shape``.  Times past arrival hold the end state.
    """
    times = jnp.asarray(times, c.dtype)
    speed = jnp.asarray(speed, c.dtype)
    speed = jnp.broadcast_to(speed, c.batch_shape)[(...,) + (None,) * times.ndim]
    s = speed * times
    # per-curve s: go through the batch explicitly
    batch = c.batch_shape
    if len(batch) == 0:
        return state_at_length(c, s)
    cb = jax.tree.map(lambda a: a.reshape((-1,) + a.shape[len(batch):]), c)
    sf = s.reshape((cb.valid.shape[0],) + times.shape)
    st = jax.vmap(state_at_length)(cb, sf)
    return jax.tree.map(lambda a: a.reshape(batch + a.shape[1:]), st)


def flight_time(c: ph.PHQuintic, speed) -> jax.Array:
    """Time to fly the whole curve at constant ``speed``: ``S / V``."""
    return ph.arc_length(c) / jnp.asarray(speed, c.dtype)
