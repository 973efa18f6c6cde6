"""Process-level settings: XLA's CPU thread pool and JAX's persistent compilation cache.

:func:`enable_compilation_cache` keeps compiled executables on disk so that a later process
loads them instead of compiling again (the CLI turns it on; docs/runtime.md says how and why).

XLA sizes its CPU thread pool once, from the process's CPU affinity, when JAX first starts its
CPU backend (the JAX maintainers' recommended way to limit it, jax-ml/jax#1539).  On a small
machine the hand-offs between threads can cost more than they save for the small calls of a
single plan or re-plan (``docs/performance.md``).  Large batches and compilation are faster on
all cores, and so is running several processes side by side, each pinned to its own core, for a
parameter sweep.
"""

from __future__ import annotations

import os


def _backend_started() -> bool:
    try:
        from jax._src import xla_bridge
    except ImportError:  # pragma: no cover - jax always ships it
        return False
    return bool(xla_bridge.backends_are_initialized())


def limit_cpu_threads(n: int) -> tuple[int, ...]:
    """Pin this process to ``n`` of the CPU cores it may use, so XLA's CPU thread pool has ``n``
    threads.  Call it before the first JAX computation (the pool is sized once, when the CPU
    backend starts); the CLI's ``--cpu-threads`` does.

    Args:
      n: number of cores, ``1 <= n <=`` the cores this process may use now.

    Returns:
      The cores kept (the lowest-numbered ``n`` of the allowed ones).

    Raises:
      ValueError: ``n`` out of range, naming it.
      RuntimeError: JAX's backend has already started (the setting would have no effect), or the
        platform cannot set a CPU affinity.
    """
    if isinstance(n, bool) or not isinstance(n, int):
        raise ValueError(f"cpu_threads must be an integer, got {n!r}")
    if not hasattr(os, "sched_setaffinity"):
        raise RuntimeError("cpu_threads: this platform cannot set a CPU affinity (os.sched_setaffinity)")
    allowed = sorted(os.sched_getaffinity(0))
    if not 1 <= n <= len(allowed):
        raise ValueError(f"cpu_threads must be in [1, {len(allowed)}] (the cores this process may use), got {n}")
    if _backend_started():
        raise RuntimeError("cpu_threads: JAX's backend has already started; call limit_cpu_threads before "
                           "the first computation (XLA sizes its thread pool once)")  # fmt: skip
    keep = tuple(allowed[:n])
    os.sched_setaffinity(0, keep)
    return keep


# ---------------------------------------------------------------------------------------------
# Persistent compilation cache (docs/runtime.md)

CACHE_ENV = "PHJAX_CACHE_DIR"


def default_cache_dir() -> str:
    """The directory :func:`enable_compilation_cache` uses when given none.

    ``$PHJAX_CACHE_DIR`` when set, else the platform's user cache directory: ``%LOCALAPPDATA%\\phjax\\Cache``
    on Windows, ``~/Library/Caches/phjax`` on macOS, ``$XDG_CACHE_HOME/phjax`` (else
    ``~/.cache/phjax``) elsewhere.
    """
    env = os.environ.get(CACHE_ENV)
    if env:
        return os.path.expanduser(env)
    import sys

    home = os.path.expanduser("~")
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA") or os.path.join(home, "AppData", "Local")
        return os.path.join(base, "phjax", "Cache")
    if sys.platform == "darwin":
        return os.path.join(home, "Library", "Caches", "phjax")
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = xdg if xdg and os.path.isabs(xdg) else os.path.join(home, ".cache")  # XDG: relative paths are invalid
    return os.path.join(base, "phjax")


def _writable_dir(path: str) -> str | None:
    """Create ``path`` and write a probe file in it; ``None`` on success, else why not."""
    import tempfile

    try:
        os.makedirs(path, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".probe-"):
            pass
    except OSError as exc:
        return exc.strerror or str(exc)
    return None


def enable_compilation_cache(path: str | os.PathLike | None = None) -> str | None:
    """Keep JAX's compiled executables on disk, so a later process loads them instead of compiling.

    Every executable is cached, however quick its compilation (JAX's default skips those under
    a second).  A directory that cannot be created or written gives a ``RuntimeWarning`` and no
    cache, never an error.  The CLI calls this unless given ``--no-cache``.

    Args:
      path: cache directory; ``None`` means ``$PHJAX_CACHE_DIR``, else a directory JAX was
        already given (``JAX_COMPILATION_CACHE_DIR``, ``jax.config``), else the user's cache
        directory (:func:`default_cache_dir`).

    Returns:
      The absolute directory in use, or ``None`` when it could not be used.

    Example:
      >>> import phjax
      >>> phjax.enable_compilation_cache("/tmp/phjax-cache")  # doctest: +SKIP
      '/tmp/phjax-cache'
    """
    import warnings

    import jax

    if path is None and not os.environ.get(CACHE_ENV):
        path = jax.config.jax_compilation_cache_dir or default_cache_dir()  # an explicit JAX setting wins
    target = os.path.abspath(os.path.expanduser(os.fspath(path if path is not None else default_cache_dir())))
    why = _writable_dir(target)
    if why is not None:
        warnings.warn(f"phjax: cannot use the compilation cache directory {target!r} ({why}); "
                      "running without the cache (set PHJAX_CACHE_DIR to a writable directory, "
                      "or pass --no-cache)", RuntimeWarning, stacklevel=2)  # fmt: skip
        disable_compilation_cache()  # also when JAX was pointed there: one warning, not one per executable
        return None
    _reset_jax_cache()  # JAX opens its cache (and decides whether to use it) once per process
    jax.config.update("jax_enable_compilation_cache", True)
    jax.config.update("jax_compilation_cache_dir", target)
    # cache every executable: phjax's small ones (one plan: 8 executables) each compile in well
    # under JAX's 1 s default threshold, but together they are most of a short run
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)  # -1: no size floor, no override
    return target


def disable_compilation_cache() -> None:
    """Stop reading and writing the persistent compilation cache in this process."""
    import jax

    jax.config.update("jax_enable_compilation_cache", False)
    _reset_jax_cache()


def compilation_cache_dir() -> str | None:
    """The persistent compilation cache directory in use in this process, or ``None``."""
    if "jax" not in __import__("sys").modules:
        return None
    import jax

    if not jax.config.jax_enable_compilation_cache:
        return None
    return jax.config.jax_compilation_cache_dir


def _reset_jax_cache() -> None:
    try:
        from jax._src import compilation_cache
    except ImportError:  # pragma: no cover
        return
    compilation_cache.reset_cache()
