"""Input checks at the Python boundary.

Every public entry point calls these before doing any work.  Shape checks always run (shapes are
static, so they are known even under ``jit``); value checks (finite, positive, ...) run only when
the value is concrete.  Inside ``jit`` the same conditions are carried by an explicit ``valid`` /
``feasible`` flag instead, so traced code never raises and never returns a silent NaN.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "is_concrete",
    "as_float_array",
    "as_float_host",
    "check_trailing",
    "check_finite",
    "check_positive",
    "check_nonnegative",
]


def is_concrete(x: Any) -> bool:
    """True when ``x`` holds values now (not a tracer inside ``jit``/``vmap``)."""
    return not isinstance(x, jax.core.Tracer)


def _describe(x: Any) -> str:
    try:
        arr = np.asarray(x)
    except Exception:  # pragma: no cover - defensive
        return repr(x)
    if arr.size <= 6:
        return np.array2string(arr, precision=6, separator=", ")
    return f"array of shape {arr.shape}"


def _as_float(name: str, x: Any, dtype: Any, xp):
    """``x`` as a floating ``xp`` array (``xp`` is ``jnp`` or ``np``), naming ``name`` on failure."""
    if isinstance(x, (str, bytes)) or x is None:
        raise ValueError(f"{name} must be numeric, got {x!r}")
    try:
        arr = xp.asarray(x)
    except Exception as exc:
        raise ValueError(f"{name} must be numeric array-like, got {x!r}") from exc
    if arr.dtype == object or not (jnp.issubdtype(arr.dtype, jnp.number) or arr.dtype == bool):
        raise ValueError(f"{name} must be numeric array-like, got {x!r}")
    if jnp.issubdtype(arr.dtype, jnp.complexfloating):
        raise ValueError(f"{name} must be real, got complex dtype {arr.dtype}")
    if dtype is None:
        dtype = arr.dtype if jnp.issubdtype(arr.dtype, jnp.floating) else jnp.result_type(float)
    return arr.astype(jax.dtypes.canonicalize_dtype(dtype))


def as_float_array(name: str, x: Any, dtype: Any = None) -> jax.Array:
    """Convert ``x`` to a floating JAX array, naming ``name`` when that fails."""
    return _as_float(name, x, dtype, jnp)


def as_float_host(name: str, x: Any, dtype: Any = None):
    """Like :func:`as_float_array`, but a host value (number, list, NumPy array) stays a NumPy
    array of the canonical JAX dtype: boundary checks then cost no device dispatch (a JAX array or
    a tracer is passed to :func:`as_float_array`)."""
    return _as_float(name, x, dtype, jnp if isinstance(x, jax.Array) else np)


def check_trailing(name: str, x: jax.Array, size: int) -> None:
    """Require a trailing axis of length ``size`` (e.g. 2 for points, 3 for poses)."""
    if x.ndim < 1 or x.shape[-1] != size:
        raise ValueError(f"{name} must have shape (..., {size}), got shape {tuple(x.shape)}")


def check_finite(name: str, x: Any) -> None:
    """Raise when a concrete ``x`` has a NaN or infinite entry."""
    if is_concrete(x):
        arr = np.asarray(x)
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite, got {_describe(arr)}")


def check_positive(name: str, x: Any, allow_inf: bool = False) -> None:
    """Raise when a concrete ``x`` has an entry <= 0 (or non-finite unless ``allow_inf``)."""
    if is_concrete(x):
        arr = np.asarray(x)
        bad = ~(arr > 0) if allow_inf else ~((arr > 0) & np.isfinite(arr))
        if np.any(bad):
            raise ValueError(f"{name} must be positive and finite, got {_describe(arr)}")


def check_nonnegative(name: str, x: Any) -> None:
    """Raise when a concrete ``x`` has an entry < 0 or non-finite."""
    if is_concrete(x):
        arr = np.asarray(x)
        if np.any(~((arr >= 0) & np.isfinite(arr))):
            raise ValueError(f"{name} must be non-negative and finite, got {_describe(arr)}")
