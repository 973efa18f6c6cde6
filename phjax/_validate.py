"""Input checks at the Python boundary.

Every public entry point calls these before doing any work.  Shape checks always run (shapes are
static, so they are known even under ``jit``); value checks (finite, positive, ...) run only when
the value is concrete.  Inside ``jit`` the same conditions are carried by an explicit ``valid`` /
``feasible`` flag instead, so traced code never raises and never returns a silent NaN.
"""

from __future__ import annotations

from functools import lru_cache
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
    "check_bool",
    "check_broadcast",
    "check_single_key",
    "prng_key",
    "SEED_MAX",
]

#: The largest seed: ``jax.random.key(seed)`` keeps 32 bits of a seed without x64 (``2**32`` is
#: then the key of 0), so a seed in ``[0, SEED_MAX]`` names the same key in both modes.
SEED_MAX = 2**32 - 1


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
    if xp is jnp and not isinstance(x, (jax.Array, jax.core.Tracer)):
        # a host value is converted (and overflow-checked) on the host, then moved
        return jnp.asarray(_as_float(name, x, dtype, np))
    try:
        arr = xp.asarray(x)
    except Exception as exc:
        raise ValueError(f"{name} must be numeric array-like, got {x!r}") from exc
    kind = arr.dtype.kind
    if kind not in "biuf":  # the common kinds are decided here; the rest (bfloat16, ...) by JAX
        if arr.dtype == object or not jnp.issubdtype(arr.dtype, jnp.number):
            raise ValueError(f"{name} must be numeric array-like, got {x!r}")
        if jnp.issubdtype(arr.dtype, jnp.complexfloating):
            raise ValueError(f"{name} must be real, got complex dtype {arr.dtype}")
        floating = jnp.issubdtype(arr.dtype, jnp.floating)
    else:
        floating = kind == "f"
    if dtype is None:
        dtype = arr.dtype if floating else jnp.result_type(float)
    target = _canonical(np.dtype(dtype), bool(jax.config.jax_enable_x64))
    if arr.dtype == target:
        return arr
    if floating and isinstance(arr, np.ndarray) and target.kind == "f" and target.itemsize < arr.dtype.itemsize:
        with np.errstate(over="ignore"):  # an overflow is the ValueError below, not a warning
            out = arr.astype(target)
        _check_fits(name, arr, out, target)
        return out
    return arr.astype(target)


def _check_fits(name: str, arr: np.ndarray, out: np.ndarray, target) -> None:
    """A finite host value that overflows the narrower ``target`` (1e300 in float32) is named as
    given, not reported later as a non-finite value."""
    lost = np.isfinite(arr) & ~np.isfinite(out)
    if lost.any():
        i = np.unravel_index(int(np.argmax(lost)), arr.shape)
        at = f"{name}[{', '.join(map(str, i))}]" if arr.ndim else name
        raise ValueError(f"{at} = {float(arr[i]):g} does not fit in {np.dtype(target)} (max "
                         f"{float(np.finfo(target).max):.4g}); pass --x64 (jax_enable_x64) or use smaller values")


@lru_cache(maxsize=64)
def _canonical(dtype, x64: bool):  # x64 in the key: the flag may change between calls
    return np.dtype(jax.dtypes.canonicalize_dtype(dtype))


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


def _host_values(x: Any):
    """A concrete ``x`` as a NumPy array (a float stays a float: comparing it costs no ufunc),
    or None for a tracer."""
    if not is_concrete(x):
        return None
    if isinstance(x, np.ndarray) and x.ndim == 0:
        return x.item()
    return x if isinstance(x, (int, float)) else np.asarray(x)


#: Finite values are also bounded: at most ``finfo(dtype).max * 2**-20`` in magnitude (about 3.2e32
#: in float32, 1.7e302 in float64), so that every construction and measure of a curve built from
#: them (``120 (p5 - p0)``, squared tangents, lengths) stays finite: a value between that and the
#: dtype's own limit would turn into a NaN or inf inside the compiled code instead of an error.
RANGE_MARGIN = 2.0**-20


def check_finite(name: str, x: Any) -> None:
    """Raise when a concrete ``x`` has a NaN or infinite entry, or one beyond the range its dtype
    carries through the geometry (:data:`RANGE_MARGIN`)."""
    arr = _host_values(x)
    if arr is None:
        return
    if not bool(np.isfinite(arr).all()):
        raise ValueError(f"{name} must be finite, got {_describe(arr)}")
    if isinstance(arr, (int, float)):  # a plain number: checked again once converted
        return
    if arr.dtype.kind == "f" and arr.size:
        limit = float(np.finfo(arr.dtype).max) * RANGE_MARGIN
        big = np.abs(arr) > limit
        if bool(big.any()):
            raise ValueError(f"{name} = {float(arr[big].flat[0]):g} is beyond the {arr.dtype} range phjax carries "
                             f"through the geometry (|value| <= {limit:.3g}); use larger units or x64")


def check_positive(name: str, x: Any, allow_inf: bool = False) -> None:
    """Raise when a concrete ``x`` has an entry <= 0 (or non-finite unless ``allow_inf``)."""
    arr = _host_values(x)
    if arr is None:
        return
    if isinstance(arr, (int, float)):
        bad = not (arr > 0 and (allow_inf or arr != float("inf")))
    else:
        bad = bool((~(arr > 0) if allow_inf else ~((arr > 0) & np.isfinite(arr))).any())
    if bad:
        raise ValueError(f"{name} must be positive and finite, got {_describe(arr)}")


def check_nonnegative(name: str, x: Any) -> None:
    """Raise when a concrete ``x`` has an entry < 0 or non-finite."""
    arr = _host_values(x)
    if arr is None:
        return
    if isinstance(arr, (int, float)):
        bad = not (0 <= arr < float("inf"))
    else:
        bad = bool((~((arr >= 0) & np.isfinite(arr))).any())
    if bad:
        raise ValueError(f"{name} must be non-negative and finite, got {_describe(arr)}")


def check_bool(name: str, x: Any) -> None:
    """Raise unless ``x`` is a Python or NumPy bool (a string such as ``"no"`` is truthy)."""
    if not isinstance(x, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {x!r}")


def check_broadcast(shapes: dict) -> tuple:
    """The broadcast of the batch shapes ``{field name: shape}``, or a ValueError naming each:
    ``check_broadcast({"start": (2,), "goal": (3,)})`` raises "batch shapes must broadcast, got
    start (2,) and goal (3,)"."""
    try:
        return tuple(np.broadcast_shapes(*shapes.values()))
    except ValueError:
        named = [f"{k} {tuple(v)}" for k, v in shapes.items()]
        raise ValueError(f"batch shapes must broadcast, got {', '.join(named[:-1])} and {named[-1]}") from None


def check_single_key(key: Any) -> None:
    """Raise unless ``key`` is one PRNG key (a typed key of shape ``()`` or raw data ``(2,)``)."""
    if key is None:
        return
    typed = jnp.issubdtype(key.dtype, jax.dtypes.prng_key)
    shape = tuple(key.shape) if typed else tuple(key.shape[:-1])
    if shape != ():
        raise ValueError(f"key must be one PRNG key, got a key array of shape {shape}")


def prng_key(key: Any, seed: Any):
    """The PRNG key of an entry point that takes ``key=`` or ``seed=`` (at most one of them).

    ``seed`` (a Python or NumPy integer in ``[0, 2**32 - 1]``, :data:`SEED_MAX`) gives
    ``jax.random.key(seed)``; ``key`` must be a JAX key:
    a typed key array (``jax.random.key``) or raw ``uint32`` key data with a trailing axis of 2
    (``jax.random.PRNGKey``).  An integer passed as ``key`` (``key=0``) is the usual slip: the
    error names ``key`` and suggests ``seed=``.  Returns ``key`` unchanged when ``seed`` is None
    (None included: the caller's default applies), so the common path costs two checks.
    """
    if seed is None:
        if key is None or (isinstance(key, jax.Array) and jnp.issubdtype(key.dtype, jax.dtypes.prng_key)):
            return key
    elif key is not None:
        raise ValueError("give key= or seed=, not both")
    else:
        if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
            raise ValueError(f"seed must be an integer, got {seed!r}")
        if not 0 <= int(seed) <= SEED_MAX:
            raise ValueError(f"seed must be in [0, 2**32 - 1] (without x64 JAX keeps 32 bits of a seed), "
                             f"got {int(seed)}")  # fmt: skip
        return jax.random.key(int(seed))
    if isinstance(key, (bool, np.bool_)) or isinstance(key, (int, np.integer)):
        raise ValueError(f"key must be a JAX PRNG key such as jax.random.key({int(key)}), got the integer "
                         f"{int(key)}; pass seed={int(key)} instead")  # fmt: skip
    dtype, shape = getattr(key, "dtype", None), getattr(key, "shape", None)
    if dtype is not None and np.dtype(dtype) == np.uint32 and shape and shape[-1] == 2:
        return key  # raw key data (jax.random.PRNGKey)
    if dtype is not None and np.dtype(dtype).kind in "iu" and shape == ():
        seed = int(key) if is_concrete(key) else "<int>"
        raise ValueError(f"key must be a JAX PRNG key such as jax.random.key(seed), got an integer scalar; "
                         f"pass seed={seed} instead")  # fmt: skip
    raise ValueError(f"key must be a JAX PRNG key (jax.random.key(seed)) or raw uint32 key data of shape (..., 2), "
                     f"got {type(key).__name__} {_describe(key)}; or pass seed=<int>")  # fmt: skip
