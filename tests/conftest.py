"""Test set-up: float64 by default (float32 tests pass explicit dtypes) and strict dtype promotion,
so that an accidental float32/float64 mix is an error rather than a silent upcast."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
