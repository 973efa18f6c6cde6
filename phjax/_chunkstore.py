"""Chunked runs that survive their process: pure chunk tasks, any executor, a resumable store.

A chunked run (a parameter sweep, a Monte-Carlo study) is ``total`` points cut into chunks of
``chunk`` consecutive flat indices, ``[i0, min(i0 + chunk, total))``: the boundaries depend on
``total`` and ``chunk`` only, never on the executor.  A chunk task ``task(i0) -> {field: (n,)}``
is a pure function of the run's inputs and ``i0``, so the same chunk gives the same bits in the
driver, a local process pool or a Dask worker, and :func:`run_chunks` hands the chunks to the
consumer in index order whatever order they finish in: the merged result does not depend on
the executor.

:class:`ChunkStore` keeps each finished chunk as ``chunk-<i0>-<i1>.npz`` in a directory with a
``manifest.json`` (the run's canonical inputs and their SHA-256, ``total``, ``chunk``).  Each file
holds the field arrays and ``__meta__``: the index range, the config hash and a SHA-256 of the
arrays (names, dtypes, shapes, bytes).  A later run with the same inputs loads every verified
chunk instead of computing it; a file that is unreadable, truncated, from another run or whose
checksum does not match is computed again; a directory holding a different run is refused with
a ``ValueError`` that names the differing inputs.  Files are written atomically (a temporary
file, then ``os.replace``), so a run killed at any moment leaves only whole chunks.
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import json
import os
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ChunkStore", "canonical", "config_hash", "run_chunks", "read_chunks", "chunk_bounds", "MANIFEST"]

MANIFEST = "manifest.json"
_META = "__meta__"


def canonical(config: Mapping[str, Any]) -> str:
    """The canonical JSON text of a run's inputs (sorted keys, no whitespace, exact floats)."""
    return json.dumps(_plain(config), sort_keys=True, separators=(",", ":"), allow_nan=True)


def config_hash(config: Mapping[str, Any]) -> str:
    """SHA-256 (hex) of :func:`canonical`."""
    return hashlib.sha256(canonical(config).encode()).hexdigest()


def _plain(x):
    if isinstance(x, Mapping):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray) or hasattr(x, "__array__") and not isinstance(x, (str, bytes)):
        arr = np.asarray(x)
        return {"dtype": arr.dtype.str, "shape": list(arr.shape), "values": arr.reshape(-1).tolist()}
    if isinstance(x, np.generic):
        return x.item()
    if x is None or isinstance(x, (bool, int, float, str)):
        return x
    return repr(x)


def checksum(arrays: Mapping[str, np.ndarray]) -> str:
    """SHA-256 over the arrays' names, dtypes, shapes and bytes, in name order."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def chunk_bounds(total: int, chunk: int) -> list[tuple[int, int]]:
    """``[(i0, i1), ...]``: consecutive chunks of ``chunk`` indices covering ``range(total)``."""
    return [(i0, min(i0 + chunk, total)) for i0 in range(0, total, chunk)]


def _differences(old: Mapping, new: Mapping, prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(old) | set(new)):
        name = f"{prefix}{k}"
        if k not in old:
            out.append(f"{name} (new)")
        elif k not in new:
            out.append(f"{name} (no longer given)")
        elif isinstance(old[k], Mapping) and isinstance(new[k], Mapping) and "values" not in new[k]:
            out.extend(_differences(old[k], new[k], name + "."))
        elif old[k] != new[k]:
            out.append(f"{name}: stored {_short(old[k])}, now {_short(new[k])}")
    return out


def _short(v) -> str:
    if isinstance(v, Mapping) and "values" in v:
        v = v["values"] if len(v["values"]) != 1 else v["values"][0]
    text = json.dumps(v)
    return text if len(text) <= 60 else text[:57] + "..."


class ChunkStore:
    """A directory of verified chunk files of one run (module docstring).

    Args:
      directory: created if absent.
      config: the run's inputs (anything :func:`canonical` accepts); with ``total`` and
        ``chunk`` it identifies the run.
      total, chunk: points and points per chunk.

    Raises:
      ValueError: the directory holds chunks of a different run (names the differences).
    """

    def __init__(self, directory: str | os.PathLike, config: Mapping[str, Any], total: int, chunk: int):
        self.dir = Path(directory)
        self.total, self.chunk = int(total), int(chunk)
        self.config = json.loads(canonical({**config, "total": self.total, "chunk": self.chunk}))
        self.hash = hashlib.sha256(canonical(self.config).encode()).hexdigest()
        self.dir.mkdir(parents=True, exist_ok=True)
        manifest = self.dir / MANIFEST
        if manifest.exists():
            try:
                stored = json.loads(manifest.read_text())
                old = stored["config"]
            except (OSError, ValueError, KeyError, TypeError):
                stored, old = None, None
            if stored is not None and stored.get("config_hash") != self.hash:
                diff = _differences(old, self.config) or ["(the inputs' canonical text)"]
                raise ValueError(
                    f"chunk directory {str(self.dir)!r} holds results of a different run; changed: "
                    + "; ".join(diff[:8])
                    + (f" (+{len(diff) - 8} more)" if len(diff) > 8 else "")
                    + ". Use another output directory, or delete this one to start again"
                )
            if stored is not None:
                return
        _atomic_write(manifest, json.dumps({"config_hash": self.hash, "config": self.config}, indent=1).encode())

    def path(self, i0: int, i1: int) -> Path:
        return self.dir / f"chunk-{i0:012d}-{i1:012d}.npz"

    def load(self, i0: int, i1: int) -> dict[str, np.ndarray] | None:
        """The verified arrays of chunk ``[i0, i1)``, or None when absent or not verified (a
        ``RuntimeWarning`` says why a present file is rejected)."""
        path = self.path(i0, i1)
        if not path.exists():
            return None
        why = None
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z[_META]))
                arrays = {k: z[k] for k in z.files if k != _META}
        except Exception as exc:  # noqa: BLE001 - any unreadable file is recomputed
            why = f"unreadable ({type(exc).__name__}: {exc})"
        else:
            if meta.get("config_hash") != self.hash:
                why = "written by a different run"
            elif (meta.get("i0"), meta.get("i1")) != (i0, i1):
                why = f"holds indices {meta.get('i0')}..{meta.get('i1')}"
            elif meta.get("checksum") != checksum(arrays):
                why = "checksum mismatch"
            elif any(np.shape(a)[:1] != (i1 - i0,) for a in arrays.values()):
                why = "wrong length"
        if why is not None:
            warnings.warn(f"phjax: chunk file {path.name} is {why}; computing it again", RuntimeWarning,
                          stacklevel=2)  # fmt: skip
            return None
        return arrays

    def save(self, i0: int, i1: int, arrays: Mapping[str, np.ndarray]) -> Path:
        """Write chunk ``[i0, i1)`` atomically."""
        arrays = {k: np.asarray(v) for k, v in arrays.items()}
        meta = {"i0": i0, "i1": i1, "config_hash": self.hash, "checksum": checksum(arrays)}
        path = self.path(i0, i1)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays, **{_META: np.asarray(json.dumps(meta))})
        os.replace(tmp, path)
        return path


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def read_chunks(directory: str | os.PathLike) -> tuple[dict, np.ndarray, dict[str, np.ndarray]]:
    """Read what a run has written so far (also while it runs).

    Returns:
      ``(config, done, data)``: the run's inputs from the manifest, a ``(total,)`` bool mask of
      the points whose chunk is written and verified, and per field a ``(total,)`` array (values
      where ``done``; zeros elsewhere).  Fields appear once one chunk is written.
    """
    d = Path(directory)
    stored = json.loads((d / MANIFEST).read_text())
    config = stored["config"]
    total, chunk = int(config["total"]), int(config["chunk"])
    store = ChunkStore.__new__(ChunkStore)
    store.dir, store.total, store.chunk, store.config, store.hash = d, total, chunk, config, stored["config_hash"]
    done = np.zeros(total, bool)
    data: dict[str, np.ndarray] = {}
    for i0, i1 in chunk_bounds(total, chunk):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            arrays = store.load(i0, i1) if store.path(i0, i1).exists() else None
        if arrays is None:
            continue
        for k, v in arrays.items():
            if k not in data:
                data[k] = np.zeros((total,) + v.shape[1:], v.dtype)
            data[k][i0:i1] = v
        done[i0:i1] = True
    return config, done, data


def run_chunks(
    task: Callable[[int], Mapping[str, np.ndarray]],
    total: int,
    chunk: int,
    consume: Callable[[int, Mapping[str, np.ndarray]], None],
    *,
    executor: cf.Executor | None = None,
    store: ChunkStore | None = None,
    max_in_flight: int = 64,
) -> dict[str, int]:
    """Run every chunk of ``range(total)`` and hand each to ``consume(i0, arrays)`` in index order.

    Chunks already in ``store`` (verified) are loaded, not computed; each computed chunk is saved
    to ``store`` as soon as it finishes.  With ``executor`` the tasks are submitted to it (at
    most ``max_in_flight`` at a time) and may finish in any order; without, they run here.

    Args:
      task: picklable ``task(i0) -> {field: (i1 - i0, ...)}`` (a pure function of ``i0``).
      total, chunk: points and points per chunk.
      consume: called once per chunk, in increasing ``i0``.
      executor: a :class:`concurrent.futures.Executor` (a process pool with the ``spawn``
        context, or ``dask.distributed.Client.get_executor()``), or None.
      store: a :class:`ChunkStore`, or None.
      max_in_flight: submitted but unfinished chunks at most.

    Returns:
      ``{"chunks", "loaded", "computed"}`` counts.
    """
    bounds = chunk_bounds(total, chunk)
    loaded: dict[int, Mapping[str, np.ndarray] | None] = {}
    todo = []
    for i0, i1 in bounds:
        got = store.load(i0, i1) if store is not None else None
        if got is None:
            todo.append((i0, i1))
        else:
            loaded[i0] = None  # reloaded when its turn comes (keeps memory bounded)
    stats = {"chunks": len(bounds), "loaded": len(loaded), "computed": len(todo)}
    ready: dict[int, Mapping[str, np.ndarray]] = {}
    order = iter(bounds)
    nxt = next(order, None)

    def flush():
        nonlocal nxt
        while nxt is not None and (nxt[0] in ready or nxt[0] in loaded):
            i0, i1 = nxt
            arrays = ready.pop(i0) if i0 in ready else store.load(i0, i1)
            if arrays is None:  # the file changed under us: compute it here
                arrays = _trim(task(i0), i1 - i0)
                store.save(i0, i1, arrays)
            consume(i0, arrays)
            nxt = next(order, None)

    def finished(i0, i1, arrays):
        arrays = _trim(arrays, i1 - i0)
        if store is not None:
            store.save(i0, i1, arrays)
        ready[i0] = arrays
        flush()

    flush()
    if executor is None:
        for i0, i1 in todo:
            finished(i0, i1, task(i0))
        return stats
    queue = iter(todo)
    running: dict[cf.Future, tuple[int, int]] = {}
    try:
        while True:
            while len(running) < max_in_flight:
                b = next(queue, None)
                if b is None:
                    break
                running[executor.submit(task, b[0])] = b
            if not running:
                break
            done, _ = cf.wait(list(running), return_when=cf.FIRST_COMPLETED)
            for fut in sorted(done, key=lambda f: running[f][0]):
                i0, i1 = running.pop(fut)
                finished(i0, i1, fut.result())
    finally:
        for fut in running:
            fut.cancel()
    flush()
    return stats


def _trim(arrays: Mapping[str, Any], n: int) -> dict[str, np.ndarray]:
    return {k: np.asarray(v)[:n] for k, v in arrays.items()}
