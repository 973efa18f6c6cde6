"""Result objects as plain values: the helpers behind the ``to_dict()`` / ``to_pandas()`` methods
of :class:`phjax.PlanResult`, :class:`phjax.ReplanResult`, :class:`phjax.FleetResult` and
:class:`phjax.SweepResult`, and :func:`jsonable`.

No JAX at import time (the result modules import this one)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["plain", "jsonable", "curve_dict", "columns", "dataframe"]


def _is_curve(x) -> bool:
    return type(x).__name__ == "PHQuintic" and hasattr(x, "w0")


def curve_dict(c) -> dict:
    """A :class:`phjax.PHQuintic` as its Bezier control points ``(..., 6, 2)`` and ``valid``."""
    from phjax import ph

    return {"control_points": np.asarray(ph.control_points(c)), "valid": plain(c.valid)}


def plain(x: Any) -> Any:
    """``x`` with every array as a NumPy array (0-d arrays and NumPy scalars as Python numbers),
    every NamedTuple and mapping as a dict (a PH curve as :func:`curve_dict`), sequences as lists."""
    if _is_curve(x):
        return curve_dict(x)
    if isinstance(x, tuple) and hasattr(x, "_fields"):
        return {k: plain(getattr(x, k)) for k in x._fields}
    if isinstance(x, Mapping):
        return {k: plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    if isinstance(x, (str, bool, int, float)) or x is None:
        return x
    if isinstance(x, np.generic):
        return x.item()
    if hasattr(x, "__array__") or hasattr(x, "dtype"):
        arr = np.asarray(x)
        return arr.item() if arr.ndim == 0 else arr
    return x


def jsonable(x: Any, strict: bool = False) -> Any:
    """``x`` (e.g. a result's ``to_dict()``) with NumPy arrays as nested lists and NumPy scalars
    as Python numbers, so that ``json.dumps`` takes it.

    Non-finite floats stay floats (``json.dumps`` writes ``Infinity`` / ``NaN``, which Python and
    JavaScript read but strict JSON does not); with ``strict=True`` they become ``None``.

    Example:
      >>> import json, numpy as np
      >>> json.dumps(jsonable({"eps": np.array([1.5, 2.0]), "J": np.float32(0.5)}))
      '{"eps": [1.5, 2.0], "J": 0.5}'
    """
    x = plain(x)
    if isinstance(x, dict):
        return {str(k): jsonable(v, strict) for k, v in x.items()}
    if isinstance(x, list):
        return [jsonable(v, strict) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist(), strict)
    if isinstance(x, float) and strict and not math.isfinite(x):
        return None
    return x


def columns(fields: Mapping[str, Any], batch_ndim: int, suffixes: Mapping[str, tuple] | None = None) -> dict:
    """One column per scalar of each row: ``fields`` are arrays with ``batch_ndim`` leading row
    axes (flattened, C order); a trailing axis of a field becomes columns ``<name>_<suffix>``
    (``suffixes[name]``, default the index); more trailing axes are flattened the same way."""
    suffixes = suffixes or {}
    out = {}
    for name, value in fields.items():
        arr = np.asarray(value)
        rows = int(np.prod(arr.shape[:batch_ndim], dtype=int))
        flat = arr.reshape((rows, -1)) if arr.ndim > batch_ndim else arr.reshape(rows, 1)
        if arr.ndim == batch_ndim:
            out[name] = flat[:, 0]
            continue
        names = suffixes.get(name)
        if names is None or len(names) != flat.shape[1]:
            names = [
                "_".join(str(i) for i in idx) for idx in np.ndindex(*arr.shape[batch_ndim:])
            ]  # fmt: skip
        for j, suffix in enumerate(names):
            out[f"{name}_{suffix}"] = flat[:, j]
    return out


def dataframe(cols: Mapping[str, Any], index_name: str | None = None):
    """A ``pandas.DataFrame`` of ``cols``; an ``ImportError`` that says how to get pandas when it
    is not installed (pandas is optional: ``pip install pandas`` or ``pip install "phjax[pandas]"``)."""
    try:
        import pandas as pd
    except ImportError as exc:
        raise ImportError(
            "to_pandas() needs pandas, which is not installed: pip install pandas "
            '(or pip install "phjax[pandas]"); to_dict() needs nothing'
        ) from exc
    df = pd.DataFrame(dict(cols))
    if index_name is not None:
        df.index.name = index_name
    return df
