"""Sweeps and Monte-Carlo runs on a Dask cluster (the optional ``phjax[cluster]`` extra).

:func:`phjax.sweep` and :func:`phjax.montecarlo.run` take any
:class:`concurrent.futures.Executor`; this module makes one from Dask (``dask.distributed``):
:func:`local_cluster` starts ``N`` worker processes on this machine, :func:`connect` joins a
running scheduler (``tcp://host:8786``, e.g. one started by ``dask-jobqueue`` on SLURM or PBS,
``docs/cluster.md``), and :func:`executor` is the context manager the CLI's ``--workers`` /
``--scheduler`` use.  The executor resubmits the chunk of a worker that dies (Dask reschedules
its tasks; ``retries`` more for a task that raises).  Importing this module does not import
Dask; the functions raise ``ImportError`` naming the extra when it is missing.

:func:`read_chunks` reads the chunks a run has written so far, also while it runs.
"""

from __future__ import annotations

import contextlib
import logging
import os

from phjax._chunkstore import read_chunks

__all__ = ["local_cluster", "connect", "executor", "read_chunks", "require_dask", "DEFAULT_TIMEOUT"]

#: Seconds to wait for a scheduler (and for a local cluster's workers) before giving up.
DEFAULT_TIMEOUT = 30.0


def require_dask():
    """``dask.distributed``, or ``ImportError`` naming the ``phjax[cluster]`` extra."""
    try:
        import dask.distributed as dd
    except ImportError as exc:
        raise ImportError(
            "running on a Dask cluster (--workers / --scheduler) needs dask.distributed: "
            "pip install 'phjax[cluster]' (or pip install 'dask[distributed]')"
        ) from exc
    return dd


def local_cluster(n_workers: int, *, threads_per_worker: int = 1, timeout: float = DEFAULT_TIMEOUT, **kwargs):
    """A :class:`dask.distributed.Client` on a new local cluster of ``n_workers`` processes.

    Args:
      n_workers: worker processes (>= 1).
      threads_per_worker: Dask threads per worker (1: each worker runs one chunk at a time; XLA
        uses the cores itself).
      timeout: seconds to wait for the workers.
      kwargs: more :class:`dask.distributed.LocalCluster` arguments.

    Returns:
      The client; ``client.close(); client.cluster.close()`` (or ``with``) stops the cluster.
    """
    if isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1:
        raise ValueError(f"workers must be a positive integer, got {n_workers!r}")
    dd = require_dask()
    kwargs.setdefault("dashboard_address", None)
    kwargs.setdefault("silence_logs", logging.ERROR)
    cluster = dd.LocalCluster(n_workers=n_workers, threads_per_worker=threads_per_worker, processes=True,
                              **kwargs)  # fmt: skip
    client = dd.Client(cluster, timeout=timeout)
    client.wait_for_workers(n_workers, timeout=timeout)
    return client


def connect(address: str, *, timeout: float = DEFAULT_TIMEOUT):
    """A :class:`dask.distributed.Client` connected to the scheduler at ``address``.

    Raises:
      ValueError: the address is malformed, or no scheduler answers within ``timeout`` seconds
        (the message names the address and the timeout).
    """
    if not isinstance(address, str) or not address.strip():
        raise ValueError(f"scheduler address must be a non-empty string such as 'tcp://host:8786', got {address!r}")
    dd = require_dask()
    try:
        return dd.Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise ValueError(
            f"cannot connect to the Dask scheduler at {address!r} within {timeout:g} s ({type(exc).__name__}: {exc})"
        ) from exc


@contextlib.contextmanager
def executor(workers: int | None = None, scheduler: str | None = None, *, timeout: float = DEFAULT_TIMEOUT,
             retries: int = 3):  # fmt: skip
    """A :class:`concurrent.futures.Executor` on Dask for the duration of a ``with`` block.

    ``workers`` starts a local cluster of that many processes (stopped at the end);
    ``scheduler`` joins a running one (left running); neither yields ``None`` (run in this
    process).  The tasks carry this process's compilation cache directory and each worker uses
    it, so workers on other machines need that path on a shared file system (``docs/cluster.md``).

    Args:
      workers: local worker processes, or None.
      scheduler: scheduler address, or None (give at most one of the two).
      timeout: seconds to wait for the scheduler or the workers.
      retries: resubmissions of a chunk whose task raised (a chunk of a dead worker is
        rescheduled by Dask in any case).
    """
    if workers is not None and scheduler is not None:
        raise ValueError("give either workers (a local cluster) or scheduler (an existing one), not both")
    if workers is None and scheduler is None:
        yield None
        return
    if workers is not None:
        client = local_cluster(workers, timeout=timeout)
    else:
        client = connect(scheduler, timeout=timeout)
    try:
        yield client.get_executor(retries=retries, pure=False)
    finally:
        cluster = client.cluster if workers is not None else None
        with contextlib.suppress(Exception):
            client.close()
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close()


def _worker_pid() -> int:
    """This worker's process id (tests kill one with it)."""
    return os.getpid()
