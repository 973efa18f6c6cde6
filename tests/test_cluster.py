"""Chunk tasks on executors, the resumable chunk store, and Dask clusters.

Every comparison is bit for bit (``np.array_equal``) against the sweep run in this process with
``executor=None`` and no chunk store.  The worker processes share the test compilation cache,
so each loads the chunk program compiled here instead of compiling it again.
"""

import concurrent.futures as cf
import functools
import math
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from phjax import _chunkstore as CS
from phjax.sweeps import sweep

START = [0.0, 0.0, 0.0]
GOAL = [600.0, 800.0, 2 * math.pi / 3]
KW = dict(theta_s=np.radians([0.0, 60.0, 150.0]), eps=np.array([1 / 15, 1 / 5, 2 / 3]), relative=True,
          kappa_max=0.02, chunk_size=2)  # fmt: skip
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def reference():
    return sweep(START, GOAL, **KW)


def same(a, b):
    assert a.axes == b.axes and a.shape == b.shape
    assert sorted(a.data) == sorted(b.data)
    for k in a.data:
        assert a.data[k].dtype == b.data[k].dtype, k
        assert np.array_equal(a.data[k], b.data[k]), k
    assert a.summary == b.summary


class Counting(cf.Executor):
    """Runs each task inline; counts the submissions (and refuses them when ``refuse``)."""

    def __init__(self, refuse=False):
        self.submitted, self.refuse = [], refuse

    def submit(self, fn, *args, **kwargs):
        if self.refuse:
            raise AssertionError(f"nothing should be computed, got a task for {args}")
        self.submitted.append(args[0])
        fut = cf.Future()
        fut.set_result(fn(*args, **kwargs))
        return fut


@pytest.fixture(scope="module")
def pool():
    with cf.ProcessPoolExecutor(2, mp_context=mp.get_context("spawn")) as ex:
        yield ex


def test_core_imports_do_not_import_dask(pool):
    # a fresh spawned process: phjax, its sweeps, the cluster helpers and the CLI leave Dask alone
    probe = "[__import__(m) for m in ('phjax', 'phjax.sweeps', 'phjax.distributed', 'phjax.cli')] and " \
            "sorted(m for m in __import__('sys').modules if m.split('.')[0] in ('dask', 'distributed'))"  # fmt: skip
    assert pool.submit(eval, probe).result() == []


def test_process_pool_equals_local_and_rerun_skips(reference, pool, tmp_path):
    r = sweep(START, GOAL, **KW, executor=pool, chunks=tmp_path / "c")
    same(r, reference)
    files = sorted(p.name for p in (tmp_path / "c").glob("chunk-*.npz"))
    assert len(files) == 5  # 9 points in chunks of 2
    same(sweep(START, GOAL, **KW, executor=Counting(refuse=True), chunks=tmp_path / "c"), reference)
    same(sweep(START, GOAL, **KW, chunks=tmp_path / "c"), reference)  # executor=None loads them too


def test_csv_same_with_executor(reference, pool, tmp_path):
    sweep(START, GOAL, **KW, csv=tmp_path / "a.csv")
    sweep(START, GOAL, **KW, executor=pool, csv=tmp_path / "b.csv", store=False)
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


@pytest.mark.parametrize("damage", ["truncate", "flip", "swap"])
def test_corrupted_chunk_recomputed(reference, tmp_path, damage):
    d = tmp_path / "c"
    sweep(START, GOAL, **KW, chunks=d)
    files = sorted(d.glob("chunk-*.npz"))
    victim = files[1]
    if damage == "truncate":
        victim.write_bytes(victim.read_bytes()[:100])
    elif damage == "flip":  # one value changed, the file still a valid NPZ: the checksum catches it
        with np.load(victim) as z:
            arrays = {k: z[k] for k in z.files}
        arrays["length"] = arrays["length"].copy()
        arrays["length"][0] += 1.0
        np.savez(victim, **arrays)
    else:  # a chunk file of other indices under this name
        victim.write_bytes(files[2].read_bytes())
    ex = Counting()
    with pytest.warns(RuntimeWarning, match=victim.name):
        r = sweep(START, GOAL, **KW, executor=ex, chunks=d)
    assert ex.submitted == [2]
    same(r, reference)


def test_changed_config_refused(reference, tmp_path):
    d = tmp_path / "c"
    sweep(START, GOAL, **KW, chunks=d)
    with pytest.raises(ValueError, match=r"kappa_max: stored 0\.02, now 0\.03"):
        sweep(START, GOAL, **{**KW, "kappa_max": 0.03}, chunks=d)
    with pytest.raises(ValueError, match="chunk: stored 2, now 3"):
        sweep(START, GOAL, **{**KW, "chunk_size": 3}, chunks=d)
    with pytest.raises(ValueError, match="theta_s"):
        sweep(START, GOAL, **{**KW, "theta_s": [0.0, 1.0, 2.0]}, chunks=d)


def test_read_chunks_partial(reference, tmp_path):
    d = tmp_path / "c"
    sweep(START, GOAL, **KW, chunks=d)
    for p in sorted(d.glob("chunk-*.npz"))[2:]:
        p.unlink()
    config, done, data = CS.read_chunks(d)
    assert config["total"] == 9 and done.tolist() == [True] * 4 + [False] * 5
    assert np.array_equal(data["length"][:4], reference["length"].reshape(-1)[:4])


@pytest.mark.slow
def test_driver_killed_and_restarted(reference, tmp_path):
    """A driver killed (SIGKILL) after two chunks; the rerun computes only the rest."""
    d = tmp_path / "c"
    code = f"""
    import os, signal, math, numpy as np, jax
    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_compilation_cache_dir", {jax_cache()!r})
    from phjax.sweeps import sweep
    seen = []
    def progress(done, total):
        seen.append(done)
        if len(seen) == 2:
            os.kill(os.getpid(), signal.SIGKILL)
    sweep({START}, {GOAL}, theta_s=np.radians([0.0, 60.0, 150.0]), eps=np.array([1 / 15, 1 / 5, 2 / 3]),
          relative=True, kappa_max=0.02, chunk_size=2, chunks={str(d)!r}, progress=progress)
    """
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=_env(), capture_output=True,
                          text=True, timeout=300)  # fmt: skip
    assert proc.returncode == -signal.SIGKILL, proc.stderr[-2000:]
    assert len(list(d.glob("chunk-*.npz"))) == 2
    ex = Counting()
    same(sweep(START, GOAL, **KW, executor=ex, chunks=d), reference)
    assert ex.submitted == [4, 6, 8]


def jax_cache():
    import jax

    return jax.config.jax_compilation_cache_dir


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["JAX_PLATFORMS"] = "cpu"
    return env


# ---------------------------------------------------------------------------------------------
# Dask

dd = pytest.importorskip("dask.distributed")


@pytest.fixture(scope="module")
def dask_client():
    from phjax import distributed

    client = distributed.local_cluster(2, timeout=120)
    yield client
    client.close()
    client.cluster.close()


def test_dask_equals_local(reference, dask_client, tmp_path):
    from phjax import distributed

    ex = dask_client.get_executor(retries=2, pure=False)
    same(sweep(START, GOAL, **KW, executor=ex, chunks=tmp_path / "c"), reference)
    _, done, _ = distributed.read_chunks(tmp_path / "c")
    assert done.all()


def _delayed(fn, delay, i0):
    time.sleep(delay)
    return fn(i0)


class Delayed(cf.Executor):
    """Each task sleeps ``delay`` seconds in the worker first (so a kill finds tasks in flight)."""

    def __init__(self, inner, delay):
        self.inner, self.delay = inner, delay

    def submit(self, fn, *args, **kwargs):
        return self.inner.submit(functools.partial(_delayed, fn, self.delay), *args, **kwargs)


@pytest.mark.slow
def test_dask_worker_killed_mid_sweep(reference, dask_client, tmp_path):
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # _delayed runs in the workers
    before = dask_client.run(os.getpid)
    killed = []

    def progress(done, total):
        if not killed:  # the first chunk is in: kill a worker while the others run
            killed.append(os.kill(next(iter(before.values())), signal.SIGKILL))

    ex = Delayed(dask_client.get_executor(retries=2, pure=False), 1.0)
    r = sweep(START, GOAL, **KW, executor=ex, chunks=tmp_path / "c", progress=progress)
    same(r, reference)
    assert killed
    dask_client.wait_for_workers(2, timeout=120)
    assert set(dask_client.run(os.getpid).values()) != set(before.values())  # a new worker took over


def test_bad_scheduler_address_fails_fast():
    import socket

    from phjax import distributed

    with socket.socket() as s:  # a port with nothing listening
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=rf"tcp://127\.0\.0\.1:{port}.*within 2 s"):
        distributed.connect(f"tcp://127.0.0.1:{port}", timeout=2)
    assert time.perf_counter() - t0 < 15
    with pytest.raises(ValueError, match="nonsense"):
        distributed.connect("nonsense", timeout=2)
    with pytest.raises(ValueError, match="non-empty"):
        distributed.connect("", timeout=2)


CONFIG = """
[problem]
start_deg = [0, 0, 0]
goal_deg = [600, 800, 120]
[grid]
theta_s_deg = [0, 60, 150]
eps = [0.0666666666666666667, 0.2, 0.6666666666666667]
relative = true
kappa_max = 0.02
[run]
chunk_size = 2
progress = false
"""


def test_cli_scheduler_equals_local(dask_client, tmp_path, capsys):
    from phjax.cli import main

    cfg = tmp_path / "s.toml"
    cfg.write_text(CONFIG)
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "a")]) == 0
    address = dask_client.scheduler.address
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "b"), "--scheduler", address]) == 0
    za, zb = np.load(tmp_path / "a" / "sweep.npz"), np.load(tmp_path / "b" / "sweep.npz")
    for k in za.files:
        assert np.array_equal(za[k], zb[k]), k
    assert (tmp_path / "a" / "sweep.csv").read_bytes() == (tmp_path / "b" / "sweep.csv").read_bytes()
    assert len(list((tmp_path / "b" / "chunks").glob("chunk-*.npz"))) == 5
    capsys.readouterr()
    cfg.write_text(CONFIG.replace("kappa_max = 0.02", "kappa_max = 0.03"))  # same --out, changed config
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "a")]) == 2
    assert "kappa_max: stored 0.02, now 0.03" in capsys.readouterr().err


def test_cli_bad_scheduler(tmp_path, capsys):
    from phjax.cli import main

    cfg = tmp_path / "s.toml"
    cfg.write_text(CONFIG)
    t0 = time.perf_counter()
    rc = main(["sweep", str(cfg), "--out", str(tmp_path / "a"), "--scheduler", "tcp://127.0.0.1:1",
               "--connect-timeout", "2"])  # fmt: skip
    assert rc == 2 and time.perf_counter() - t0 < 15
    assert "cannot connect to the Dask scheduler at 'tcp://127.0.0.1:1' within 2 s" in capsys.readouterr().err


def test_cli_workers_without_dask(tmp_path, capsys, monkeypatch):
    from phjax.cli import main

    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # as if the extra were not installed
    cfg = tmp_path / "s.toml"
    cfg.write_text(CONFIG)
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "a"), "--workers", "2"]) == 2
    assert "pip install 'phjax[cluster]'" in capsys.readouterr().err
