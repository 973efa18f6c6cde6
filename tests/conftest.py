"""Test set-up: float64 by default (float32 tests pass explicit dtypes) and strict dtype promotion,
so that an accidental float32/float64 mix is an error rather than a silent upcast.

XLA compilation dominates the suite's time, so compiled programs are cached on disk
(``PHJAX_TEST_CACHE``, default ``~/.cache/phjax-jax-tests``); a cold cache only costs time.
"""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update(
    "jax_compilation_cache_dir",
    os.environ.get("PHJAX_TEST_CACHE", os.path.expanduser("~/.cache/phjax-jax-tests")),
)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
