"""Process-level settings of the XLA CPU runtime.

XLA sizes its CPU thread pool once, from the process's CPU affinity, when JAX first starts its
CPU backend (the JAX maintainers' recommended way to limit it, jax-ml/jax#1539).  On a small
machine the hand-offs between threads can cost more than they save for the small calls of a
single plan or re-plan: measured on a 2-core VM, one warm ``phjax.plan`` 0.80-0.83 ms pinned to
one core against 1.03-1.05 ms on both, the re-plan fitness call 324-349 us against 618-664 us
median.  Large batches and compilation are faster on all cores (10^4 plans in one call: 2 900-
4 200 plans/s pinned against 6 700-7 900), and so is running several processes side by side,
each pinned to its own core, for a parameter sweep.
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
