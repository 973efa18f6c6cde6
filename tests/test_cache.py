"""The persistent compilation cache: a second process loads what the first compiled, bit for bit;
a directory that cannot be written warns and runs without it; ``--no-cache`` writes nothing."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from phjax import runtime

ROOT = Path(__file__).resolve().parents[1]

# a child process counting JAX's cache events (jax/_src/compiler.py, compilation_cache.py)
COUNT = """
import jax
counts = {"hits": 0, "misses": 0}
def _count(event, **kw):
    if event == "/jax/compilation_cache/cache_hits":
        counts["hits"] += 1
    elif event == "/jax/compilation_cache/cache_misses":
        counts["misses"] += 1
jax.monitoring.register_event_listener(_count)
"""

PLAN = COUNT + """
import json, math
import jax.numpy as jnp
import numpy as np
import phjax
used = phjax.enable_compilation_cache()
r = phjax.plan(jnp.array([0.0, 0.0, math.pi / 6]), jnp.array([200.0, 500.0, 5 * math.pi / 4]), 0.02,
               jax.random.key(3))
out = {k: np.asarray(getattr(r, k)).tobytes().hex() for k in ("eps", "J", "length", "max_curvature")}
print(json.dumps({"dir": used, **counts, **out}))
"""


def _child(code: str, cache_dir, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_")}
    env["PHJAX_CACHE_DIR"] = str(cache_dir)
    return subprocess.run([sys.executable, "-c", code, *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=900)  # fmt: skip


def test_second_process_loads_the_plan_from_the_cache_bit_for_bit(tmp_path):
    cache = tmp_path / "cache"
    first = _child(PLAN, cache)
    assert first.returncode == 0, first.stderr
    cold = json.loads(first.stdout.splitlines()[-1])
    assert cold["dir"] == str(cache)
    assert cold["hits"] == 0 and cold["misses"] > 0  # every executable written
    assert any(p.name.endswith("-cache") for p in cache.iterdir())
    second = _child(PLAN, cache)
    assert second.returncode == 0, second.stderr
    warm = json.loads(second.stdout.splitlines()[-1])
    # nothing compiled again; the traced program is loaded too (phjax/_entry.py), so the small
    # executables that only tracing needs are not even looked up
    assert warm["misses"] == 0 and 1 <= warm["hits"] <= cold["misses"]
    assert any((cache / "programs").glob("_plan_batch-*.pkl"))
    for k in ("eps", "J", "length", "max_curvature"):
        assert warm[k] == cold[k], k  # the loaded program and executables give the same bits
    # (the program path against the plain jit, bit for bit: tests/test_entry.py)


CLI = COUNT + """
import sys
from phjax.cli import main
rc = main(sys.argv[1:])
print("COUNTS", counts["hits"], counts["misses"])
sys.exit(rc)
"""


def _counts(proc):
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("COUNTS")][-1]
    return tuple(int(v) for v in line.split()[1:])


def test_cli_uses_the_cache_by_default_and_is_quiet_when_it_hits(tmp_path):
    cache = tmp_path / "cache"
    args = ["curve", "configs/curve_fig3.toml", "--out"]
    first = _child(CLI, cache, *args, str(tmp_path / "a"))
    assert first.returncode == 0, first.stderr
    second = _child(CLI, cache, *args, str(tmp_path / "b"))
    assert second.returncode == 0, second.stderr
    hits0, misses0 = _counts(first)
    hits1, misses1 = _counts(second)
    assert misses0 > 0 and (hits1, misses1) == (misses0, 0)
    assert "phjax curve: compiled" not in second.stderr  # quiet, or "loaded ... from the cache" under load
    assert (tmp_path / "a" / "curve.json").read_text() == (tmp_path / "b" / "curve.json").read_text()


def test_no_cache_flag_reads_and_writes_nothing(tmp_path):
    cache = tmp_path / "cache"
    proc = _child(CLI, cache, "--no-cache", "curve", "configs/curve_fig3.toml", "--out", str(tmp_path / "o"))
    assert proc.returncode == 0, proc.stderr
    assert _counts(proc) == (0, 0)
    assert not cache.exists() or not any(cache.iterdir())


def test_unwritable_cache_dir_warns_once_and_runs_without_it(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    bad = blocker / "cache"  # root ignores permission bits; a file as the parent stops everyone
    proc = _child(CLI, bad, "curve", "configs/curve_fig3.toml", "--out", str(tmp_path / "o"))
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.count("warning: cannot use the compilation cache directory") == 1
    assert str(bad) in proc.stderr and "Traceback" not in proc.stderr
    assert "Error reading persistent compilation cache" not in proc.stderr  # JAX never tried
    assert _counts(proc) == (0, 0)
    assert (tmp_path / "o" / "curve.json").exists()


def test_enable_compilation_cache_on_a_bad_path_returns_none(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    code = ("import warnings, jax, phjax\nwith warnings.catch_warnings(record=True) as w:\n"
            "    warnings.simplefilter('always')\n    d = phjax.enable_compilation_cache(%r)\n"
            "print(d, jax.config.jax_enable_compilation_cache, len(w), w[0].category.__name__)")  # fmt: skip
    proc = _child(code % str(blocker / "x"), tmp_path / "unused")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["None", "False", "1", "RuntimeWarning"]


@pytest.mark.parametrize(
    "platform, env, expected",
    [
        ("linux", {"PHJAX_CACHE_DIR": "/x/y"}, "/x/y"),
        ("linux", {"PHJAX_CACHE_DIR": "~/c"}, "{home}/c"),
        ("linux", {"XDG_CACHE_HOME": "/xdg"}, "/xdg/phjax"),
        ("linux", {"XDG_CACHE_HOME": "relative"}, "{home}/.cache/phjax"),  # XDG: ignore relative paths
        ("linux", {}, "{home}/.cache/phjax"),
        ("darwin", {"XDG_CACHE_HOME": "/xdg"}, "{home}/Library/Caches/phjax"),
        ("win32", {"LOCALAPPDATA": "C:/Users/u/AppData/Local"}, "C:/Users/u/AppData/Local/phjax/Cache"),
    ],
)
def test_default_cache_dir_rules(monkeypatch, platform, env, expected):
    for k in ("PHJAX_CACHE_DIR", "XDG_CACHE_HOME", "LOCALAPPDATA"):
        monkeypatch.delenv(k, raising=False)
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    monkeypatch.setenv("HOME", "/home/u")
    monkeypatch.setattr(sys, "platform", platform)
    got = runtime.default_cache_dir().replace("\\", "/")
    assert got == expected.format(home="/home/u")
