r"""Monte-Carlo studies of online re-planning: random encounters, chunked, on any executor.

A study flies one nominal path (:func:`phjax.plan` from ``start`` to ``goal``) ``n`` times, each
time meeting one moving obstacle drawn at random (:class:`Encounters`): the UAV speed ``V``, the
sensor range ``S_t``, where on the nominal path the obstacle is seen (curve parameter), its
bearing from the UAV heading, radius, speed and heading (from the UAV heading) are uniform on
their ranges.  At detection the obstacle centre is ``S_t`` from the UAV on that bearing; the
UAV re-plans with :func:`phjax.replanning.replan_at` (paper sec. 2.4) and the flown path is
checked exactly (clearance from the moving obstacle, curvature).

Encounter ``i`` uses the key ``fold_in(key(seed), i)`` for its draws and its EDA, so it depends
on ``(config, i)`` only: the study is cut into chunks of consecutive encounters
(:mod:`phjax._chunkstore`), each chunk one vmapped, compiled call, run here or on a
:class:`concurrent.futures.Executor` (a process pool, Dask: :mod:`phjax.distributed`) with the
same bits, kept in a resumable chunk directory.  :func:`statistics` reports the outcomes
(avoided, no avoidance needed, no feasible avoidance, emergency overlaps), collisions
(clearance < 0), safety violations (clearance < ``R_s``) and curvature violations
(``max|kappa| > kappa_max``) of the flown paths, and the clearance distribution;
:func:`figure` draws them.  ``phjax montecarlo CONFIG --out DIR`` runs a study from a TOML
config (``configs/montecarlo.toml``).
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from phjax import runtime as _runtime
from phjax._chunkstore import ChunkStore, run_chunks
from phjax._entry import entry_point

__all__ = ["Encounters", "MonteCarloResult", "run", "statistics", "figure", "DRAWS", "FIELDS"]

#: Per-encounter draws, in the order of the uniform variates.
DRAWS = ("t_detect", "speed", "detect_distance", "bearing", "radius", "obstacle_speed", "obstacle_heading")
#: Per-encounter fields of a result (besides :data:`DRAWS`).
FIELDS = ("detect_time", "status", "needed", "feasible", "min_clearance", "max_curvature", "turn_angle",
          "flown_turn", "curvature_continuous", "join_curvature_gap")  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Encounters:
    """A Monte-Carlo study: the mission, the ranges of the random encounters, the re-planner.

    Attributes:
      start, goal: ``(x, y, heading rad)`` of the nominal path (planned by :func:`phjax.plan`).
      n: encounters.  seed: integer seed of the nominal plan and of every encounter.
      kappa_max: curvature bound (1/m).  safety_radius: ``R_s`` (m).
      speed: ``(lo, hi)`` UAV speed ``V`` (m/s).  detect_distance: ``(lo, hi)`` sensor range ``S_t`` (m).
      detect_at: ``(lo, hi)`` curve parameter of the detection point on the nominal path, in ``[0, 1]``.
      bearing: ``(lo, hi)`` obstacle bearing from the UAV heading at detection (rad).
      radius: ``(lo, hi)`` obstacle radius ``R_o`` (m).
      obstacle_speed: ``(lo, hi)`` (m/s).  obstacle_heading: ``(lo, hi)`` from the UAV heading (rad).
      n_pop, n_gen, stall, turn_order, variant: the re-planner (:func:`phjax.replanning.replan_at`).
    """

    start: tuple = (0.0, 0.0, 0.0)
    goal: tuple = (600.0, 0.0, 0.0)
    n: int = 1000
    seed: int = 0
    kappa_max: float = 0.02
    safety_radius: float = 5.0
    speed: tuple = (50.0, 50.0)
    detect_distance: tuple = (100.0, 100.0)
    detect_at: tuple = (0.05, 0.5)
    bearing: tuple = (-math.pi / 3, math.pi / 3)
    radius: tuple = (5.0, 25.0)
    obstacle_speed: tuple = (0.0, 45.0)
    obstacle_heading: tuple = (-math.pi, math.pi)
    n_pop: int = 10
    n_gen: int = 10
    stall: int | None = None
    turn_order: str = "behind"
    variant: str = "improved"

    def check(self) -> Encounters:
        """Raise ``ValueError`` naming the first bad field; return ``self``."""
        from phjax import eda
        from phjax.replanning import TURN_ORDERS

        for name in ("start", "goal"):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(float(x)) for x in v):
                raise ValueError(f"{name} must be a finite pose (x, y, heading), got {v!r}")
        if math.hypot(self.goal[0] - self.start[0], self.goal[1] - self.start[1]) == 0:
            raise ValueError("start and goal positions must differ")
        for name in ("n", "n_pop", "n_gen", "seed"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (0 if name == "seed" else 1):
                raise ValueError(f"{name} must be a {'non-negative' if name == 'seed' else 'positive'} integer, "
                                 f"got {v!r}")  # fmt: skip
        if not 0 <= self.seed < 2**32:
            raise ValueError(f"seed must be in [0, 2**32 - 1], got {self.seed}")
        if not (math.isfinite(self.kappa_max) and self.kappa_max > 0):
            raise ValueError(f"kappa_max must be finite and > 0, got {self.kappa_max!r}")
        if not (math.isfinite(self.safety_radius) and self.safety_radius >= 0):
            raise ValueError(f"safety_radius must be finite and >= 0, got {self.safety_radius!r}")
        lows = {"speed": 0.0, "detect_distance": 0.0, "radius": 0.0, "obstacle_speed": 0.0}
        for name in ("speed", "detect_distance", "detect_at", "bearing", "radius", "obstacle_speed",
                     "obstacle_heading"):  # fmt: skip
            r = getattr(self, name)
            if len(r) != 2 or not all(math.isfinite(float(x)) for x in r) or r[0] > r[1]:
                raise ValueError(f"{name} must be a finite range (lo, hi) with lo <= hi, got {r!r}")
            if name in lows and r[0] < 0 or name in ("speed", "detect_distance") and r[0] <= 0:
                raise ValueError(f"{name} must be {'> 0' if name in ('speed', 'detect_distance') else '>= 0'}, "
                                 f"got {r!r}")  # fmt: skip
        if not 0 <= self.detect_at[0] <= self.detect_at[1] <= 1:
            raise ValueError(f"detect_at must lie in [0, 1], got {self.detect_at!r}")
        if self.turn_order not in TURN_ORDERS:
            raise ValueError(f"turn_order must be one of {TURN_ORDERS}, got {self.turn_order!r}")
        if self.variant not in eda.VARIANTS:
            raise ValueError(f"variant must be one of {eda.VARIANTS}, got {self.variant!r}")
        if self.stall is not None and (isinstance(self.stall, bool) or not isinstance(self.stall, int)
                                       or self.stall < 1):  # fmt: skip
            raise ValueError(f"stall must be None or a positive integer, got {self.stall!r}")
        return self

    def ranges(self) -> np.ndarray:
        """``(7, 2)`` the ranges of :data:`DRAWS`."""
        return np.asarray([self.detect_at, self.speed, self.detect_distance, self.bearing, self.radius,
                           self.obstacle_speed, self.obstacle_heading], dtype=float)  # fmt: skip


@dataclasses.dataclass(frozen=True)
class MonteCarloResult:
    """Result of :func:`run`.

    Attributes:
      config: the :class:`Encounters`.
      data: per-encounter arrays ``(n, ...)``: :data:`DRAWS` then :data:`FIELDS`.
      summary: :func:`statistics` of ``data``.
      nominal: the nominal :class:`phjax.PHQuintic` (NumPy leaves).
    """

    config: Encounters
    data: dict[str, np.ndarray]
    summary: dict[str, Any]
    nominal: Any

    def __getitem__(self, name):
        return self.data[name]

    def to_npz(self, path) -> Path:
        """Every per-encounter array, one NPZ entry each."""
        path = Path(path)
        np.savez_compressed(path, **self.data)
        return path

    def to_csv(self, path) -> Path:
        """One row per encounter: the index, the draws and the scalar fields (joins as two columns)."""
        import csv

        path = Path(path)
        cols: dict[str, np.ndarray] = {"encounter": np.arange(self.config.n)}
        for k, v in self.data.items():
            v = np.asarray(v)
            if v.ndim == 1:
                cols[k] = v
            elif v.ndim == 2:
                for j in range(v.shape[1]):
                    cols[f"{k}_{('detection', 'interrupt')[j] if v.shape[1] == 2 else j}"] = v[:, j]
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(list(cols))
            w.writerows(np.stack([np.asarray(c, dtype=object) for c in cols.values()], axis=1).tolist())
        return path


def _lerp(r, u):
    return r[0] + (r[1] - r[0]) * u


@entry_point(static_argnames=("n_pop", "n_gen", "stall", "turn_order", "variant"))
def _encounter_chunk(index, nominal, ranges, seed, kappa_max, safety_radius, *, n_pop, n_gen, stall, turn_order,
                     variant):  # fmt: skip
    """The encounters ``index`` (``(C,)`` flat indices): draws, re-plan, exact check."""
    from phjax import obstacles as ob
    from phjax import ph
    from phjax import replanning as rp
    from phjax.objective import ObjectiveParams

    dtype = nominal.dtype
    base = jax.random.key(seed)

    def one(i):
        k_draw, k_replan = jax.random.split(jax.random.fold_in(base, i))
        u = jax.random.uniform(k_draw, (len(DRAWS),), dtype)
        t_d, v, s_t, bearing, radius, vo, ho = (_lerp(ranges[j], u[j]) for j in range(len(DRAWS)))
        heading = ph.tangent_angle(nominal, t_d)
        p_d = ph.evaluate(nominal, t_d)
        tau_d = ph.arc_length_at(nominal, t_d) / v
        center = p_d + s_t * jnp.stack([jnp.cos(heading + bearing), jnp.sin(heading + bearing)])
        vel = vo * jnp.stack([jnp.cos(heading + ho), jnp.sin(heading + ho)])
        obstacle = ob.Obstacle(center, radius, vel)
        params = rp.ReplanParams(v, safety_radius, ObjectiveParams(kappa_max=kappa_max))
        res = rp.replan_at(nominal, t_d, tau_d, obstacle, k_replan, params, n_pop=n_pop, n_gen=n_gen, stall=stall,
                           turn_order=turn_order, variant=variant)  # fmt: skip
        draws = dict(zip(DRAWS, (t_d, v, s_t, bearing, radius, vo, ho), strict=True))
        return {**draws, "detect_time": tau_d, **{k: getattr(res, k) for k in FIELDS if k != "detect_time"}}

    return jax.vmap(one)(index)


@dataclasses.dataclass(frozen=True)
class _EncounterTask:
    """A study's chunk task (picklable): ``task(i0)`` runs encounters ``[i0, i0 + chunk)``."""

    nominal: Any
    config: Encounters
    chunk: int
    x64: bool
    cache_dir: str | None

    def __call__(self, i0: int) -> dict[str, np.ndarray]:
        from phjax.sweeps import _setup_worker

        _setup_worker(self.x64, self.cache_dir)
        return self.local(i0)

    def local(self, i0: int) -> dict[str, np.ndarray]:
        c = self.config
        nominal = jax.tree.map(jnp.asarray, self.nominal)
        dtype = nominal.dtype
        idx = np.minimum(np.arange(i0, i0 + self.chunk), c.n - 1)  # padding repeats the last encounter
        idx = jnp.asarray(idx.astype(np.int64 if self.x64 else np.int32))
        out = _encounter_chunk(idx, nominal, jnp.asarray(c.ranges(), dtype), jnp.asarray(c.seed, jnp.uint32),
                               jnp.asarray(c.kappa_max, dtype), jnp.asarray(c.safety_radius, dtype),
                               n_pop=c.n_pop, n_gen=c.n_gen, stall=c.stall, turn_order=c.turn_order,
                               variant=c.variant)  # fmt: skip
        n = min(self.chunk, c.n - i0)
        return {k: np.asarray(v)[:n] for k, v in out.items()}


def nominal_path(config: Encounters):
    """The nominal path of a study: :func:`phjax.plan` with ``key(seed)`` (``ValueError`` when
    it is infeasible)."""
    from phjax import planner

    r = planner.plan(jnp.asarray(config.start), jnp.asarray(config.goal), config.kappa_max, seed=config.seed,
                     variant=config.variant)  # fmt: skip
    if not bool(r.feasible):
        raise ValueError(f"no feasible nominal path from {config.start} to {config.goal} with kappa_max "
                         f"{config.kappa_max}")  # fmt: skip
    return r.curve


def run(
    config: Encounters,
    *,
    chunk_size: int = 256,
    executor: concurrent.futures.Executor | None = None,
    chunks: str | Path | None = None,
    progress: bool | Callable[[int, int], None] = False,
) -> MonteCarloResult:
    """Run a Monte-Carlo study of re-planning encounters (module docstring).

    Args:
      config: :class:`Encounters` (checked).
      chunk_size: encounters per compiled call (and per chunk file).
      executor: a :class:`concurrent.futures.Executor` for the chunks (a process pool with the
        ``"spawn"`` context, ``dask.distributed.Client.get_executor()``), or None (here).  The
        result is the same bit for bit.
      chunks: a directory keeping every finished chunk; a rerun loads them (see
        :func:`phjax.sweep`).
      progress: ``True`` for a progress bar, or a callable ``progress(done, total)``.

    Returns:
      :class:`MonteCarloResult`.
    """
    from phjax import progress as _progress

    config.check()
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    nominal = jax.tree.map(np.asarray, nominal_path(config))
    chunk = min(chunk_size, config.n)
    task = _EncounterTask(nominal, config, chunk, bool(jax.config.jax_enable_x64), _runtime.compilation_cache_dir())
    store = None
    if chunks is not None:
        store_config = {"kind": "montecarlo", "config": dataclasses.asdict(config), "nominal": list(nominal),
                        "dtype": str(nominal.dtype)}  # fmt: skip
        store = ChunkStore(chunks, store_config, config.n, chunk)
    data: dict[str, np.ndarray] = {}
    bar = progress if callable(progress) else _progress.bar(config.n, "montecarlo", "enc", enabled=bool(progress))

    def consume(i0, out):
        n = len(next(iter(out.values())))
        for k, v in out.items():
            if k not in data:
                data[k] = np.empty((config.n,) + v.shape[1:], v.dtype)
            data[k][i0 : i0 + n] = v
        bar(i0 + n, config.n)

    run_chunks(task if executor is not None else task.local, config.n, chunk, consume, executor=executor,
               store=store)  # fmt: skip
    return MonteCarloResult(config, data, statistics(data, config), nominal)


def statistics(data: dict[str, np.ndarray], config: Encounters) -> dict[str, Any]:
    """Outcome counts and safety figures of a study.

    ``flown_ok`` are the encounters that were avoided or needed no avoidance; collisions
    (``min_clearance < 0``), safety violations (``< R_s - 1e-6``) and curvature violations
    (``max_curvature > kappa_max (1 + 1e-9)``) are counted there and over all encounters.

    Returns:
      dict of plain numbers: ``n``, ``needed``, ``avoided``, ``clear``, ``no_feasible_avoidance``,
      ``overlap``, their shares, ``no_feasible_share_of_needed``, the violation counts, the
      clearance percentiles (0/5/25/50/75/95/100) of the avoided encounters and the share of
      avoided encounters with curvature-continuous joins.
    """
    from phjax import replanning as rp

    st = np.asarray(data["status"])
    n = int(st.size)
    cl, kap = np.asarray(data["min_clearance"]), np.asarray(data["max_curvature"])
    avoided, clear = st == rp.AVOIDED, st == rp.CLEAR
    none, overlap = st == rp.NO_AVOIDANCE, st == rp.OVERLAP
    needed = np.asarray(data["needed"])
    ok = avoided | clear
    coll, unsafe = cl < 0, cl < config.safety_radius - 1e-6
    bent = kap > config.kappa_max * (1 + 1e-9)
    out: dict[str, Any] = {
        "n": n,
        "needed": int(needed.sum()),
        "avoided": int(avoided.sum()),
        "clear": int(clear.sum()),
        "no_feasible_avoidance": int(none.sum()),
        "overlap": int(overlap.sum()),
        "needed_share": float(needed.mean()) if n else 0.0,
        "no_feasible_share_of_needed": float(none.sum() / max(int(needed.sum()), 1)),
        "no_feasible_share": float(none.mean()) if n else 0.0,
        "collisions": int((coll & ok).sum()),
        "safety_violations": int((unsafe & ok).sum()),
        "curvature_violations": int((bent & ok).sum()),
        "collisions_all": int(coll.sum()),
        "safety_violations_all": int(unsafe.sum()),
        "curvature_violations_all": int(bent.sum()),
    }
    if avoided.any():
        q = np.percentile(cl[avoided], [0, 5, 25, 50, 75, 95, 100])
        out["clearance_avoided_percentiles"] = dict(zip(("0", "5", "25", "50", "75", "95", "100"),
                                                        map(float, q), strict=True))  # fmt: skip
        cc = np.asarray(data["curvature_continuous"])[avoided]
        out["curvature_continuous_share"] = float(cc.all(-1).mean())
    return out


def figure(result: MonteCarloResult):
    """Two panels: the encounters by obstacle bearing and speed, coloured by outcome; the
    distribution of the flown paths' clearance with ``R_s`` marked.

    Returns:
      :class:`matplotlib.figure.Figure`.
    """
    from matplotlib.figure import Figure

    from phjax import replanning as rp

    d, c = result.data, result.config
    st = np.asarray(d["status"])
    fig = Figure(figsize=(10, 4), layout="constrained")
    a, b = fig.subplots(1, 2)
    colours = {rp.CLEAR: "0.7", rp.AVOIDED: "tab:blue", rp.NO_AVOIDANCE: "tab:red", rp.OVERLAP: "k"}
    for code, col in colours.items():
        m = st == code
        if m.any():
            a.scatter(np.degrees(d["bearing"][m]), d["obstacle_speed"][m], s=6, c=col,
                      label=f"{rp.STATUS[code]} ({int(m.sum())})")  # fmt: skip
    a.set_xlabel("obstacle bearing from the UAV heading (deg)")
    a.set_ylabel("obstacle speed (m/s)")
    a.legend(fontsize=7, loc="upper right")
    a.set_title(f"{st.size} encounters")
    cl = np.asarray(d["min_clearance"])
    fin = np.isfinite(cl)
    for code, col in ((rp.AVOIDED, "tab:blue"), (rp.NO_AVOIDANCE, "tab:red")):
        m = (st == code) & fin
        if m.any():
            b.hist(np.clip(cl[m], -50, 200), bins=40, color=col, alpha=0.6, label=rp.STATUS[code])
    b.axvline(c.safety_radius, color="k", ls="--", lw=1, label=f"R_s = {c.safety_radius:g} m")
    b.set_xlabel("minimum clearance of the flown path (m, clipped to [-50, 200])")
    b.set_ylabel("encounters")
    b.legend(fontsize=7)
    s = result.summary
    b.set_title(f"collisions {s['collisions']}, safety {s['safety_violations']}, "
                f"curvature {s['curvature_violations']}")  # fmt: skip
    return fig
