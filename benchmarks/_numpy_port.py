"""Running phjax's kernels on NumPy arrays: the baseline of ``geometry.py`` and ``spatial.py``
(the very same functions, with NumPy in place of ``jax.numpy``)."""

from __future__ import annotations

import types

import numpy as np


class NumpyNamespace(types.SimpleNamespace):
    """``jax.numpy`` names the kernels use, as NumPy functions."""

    def __getattr__(self, name):
        return getattr(np, name)


def fori_loop(lo, hi, body, init, unroll=1):
    """``jax.lax.fori_loop`` as a Python loop."""
    for i in range(lo, hi):
        init = body(i, init)
    return init
