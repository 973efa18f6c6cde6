"""Run every benchmark and write the benchmarks page (``docs/benchmarks.md``): one table.

    python benchmarks/run_all.py [--quick] [--only planner,geometry] [--out docs/benchmarks.md]

Each benchmark runs as a subprocess of the same Python with ``--json TMP`` and writes a list of
rows ``{"what", "value", "unit", "baseline", "baseline_what"}``; the baseline is the one that
benchmark measures in the same run (a per-candidate Python loop, a NumPy port, scipy, one device).
A benchmark whose script is missing or that fails is listed under the table with the reason; the
others still make the page.

The page records beside the figures the CPU model, the core counts (``os.cpu_count`` and the
process's affinity), the JAX devices, the jax / jaxlib versions, the git commit (``-dirty`` when
the work tree has changes) and the date.  ``--quick`` uses small sizes so the whole page is made in
a few minutes; its figures are smoke-test numbers, not the ones to quote.
"""

from __future__ import annotations

import argparse
import datetime
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HERE = ROOT / "benchmarks"

# name -> (script, what it measures, arguments of the full run, arguments of --quick)
BENCHMARKS = {
    "geometry": ("geometry.py", "PH measures of random Hermite problems against the same kernels run on NumPy",
                 [], ["--n", "20000", "--chunk", "20000", "--repeat", "2"]),
    "planner": ("planner.py", "phjax.plan: one warm plan and a batch in one call, against a per-candidate loop",
                [], ["--batch", "1000", "--repeat", "50", "--baseline-plans", "2", "--batch-repeat", "2"]),
    "baselines": ("baselines.py", "search quality at equal budgets against differential evolution (float64)",
                  ["--seeds", "0", "3", "--methods", "eda-paper", "eda-improved", "de"],
                  ["--problems", "8", "--grid", "24", "--budgets", "100", "--methods", "eda-improved", "de"]),
    "replan": ("replan.py", "Monte-Carlo online re-planning (float64), against one phjax.plan",
               ["--n", "1000", "--x64"], ["--n", "40", "--x64"]),
    "fleet": ("fleet.py", "phjax.plan_fleet against independent single-UAV EDAs",
              [], ["--sizes", "2", "4", "--repeat", "2", "--n-pop", "20", "--n-gen", "20"]),
    "sweep": ("sweep.py", "Table-1 sweep throughput, 1 device against forced host devices",
              [], ["--points", "2000", "--devices", "2"]),
    "compile": ("compile.py", "compilation time, cold and from the persistent cache",
                [], ["--quick"]),
}


def run_one(name: str, quick: bool, timeout: float | None) -> tuple[list[dict], str, float]:
    """Run one benchmark; returns its rows, a note ('' when it went well) and its wall time."""
    script, _, full, small = BENCHMARKS[name]
    path = HERE / script
    if not path.exists():
        return [], f"skipped: `benchmarks/{script}` is not in this tree", 0.0
    args = list(small if quick else full)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "rows.json"
        cmd = [sys.executable, str(path), *args, "--json", str(out)]
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return [], f"failed: ran past the {timeout:.0f} s limit", time.perf_counter() - t0
        wall = time.perf_counter() - t0
        shown = " ".join(["python", f"benchmarks/{script}", *args])
        if proc.returncode != 0:
            tail = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
            return [], f"failed (exit {proc.returncode}): `{shown}`: {tail}", wall
        if not out.exists():
            return [], f"failed: `{shown}` wrote no rows", wall
        rows = json.loads(out.read_text())
    for r in rows:
        r.setdefault("baseline", None)
        r.setdefault("baseline_what", None)
    return rows, "" if rows else f"`{shown}` gave no rows", wall


def _fmt(x) -> str:
    if x is None:
        return ""
    if isinstance(x, int):
        return str(x)
    x = float(x)
    if x != x or x in (float("inf"), float("-inf")):
        return str(x)
    if abs(x) >= 1000:
        return f"{x:,.0f}".replace(",", " ")
    if abs(x) >= 100:
        return f"{x:.1f}"
    return f"{x:.4g}"


def _cell(text) -> str:
    return str(text).replace("|", "\\|")


def machine() -> dict:
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cpu = cpu or platform.processor() or platform.machine()
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        affinity = os.cpu_count()

    def version(pkg):
        try:
            return importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            return "not installed"

    def git(*a):
        out = subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True)
        return out.stdout.strip() if out.returncode == 0 else ""

    commit = git("rev-parse", "--short", "HEAD") or "unknown"
    if git("status", "--porcelain", "--untracked-files=no"):
        commit += "-dirty"
    devices = subprocess.run([sys.executable, "-c", "import jax; print(', '.join(map(str, jax.devices())))"],
                             capture_output=True, text=True).stdout.strip() or "unknown"
    return {
        "CPU": cpu,
        "cores": f"{os.cpu_count()} (this process may use {affinity})",
        "JAX devices": devices,
        "jax / jaxlib": f"{version('jax')} / {version('jaxlib')}",
        "Python": platform.python_version(),
        "commit": commit,
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
    }


def page(results: dict, info: dict, quick: bool, total: float) -> str:
    lines = [
        "# Benchmarks",
        "",
        "Written by `python benchmarks/run_all.py" + (" --quick" if quick else "") + "`; do not edit by hand.",
        "Every ratio is value / baseline, both taken in the same run on the machine below.",
    ]
    if quick:
        lines += ["", "**Quick run** (`--quick`: small sizes, a smoke test of the benchmarks). Regenerate",
                  "without `--quick` for the figures to quote."]
    lines += ["", "| machine | |", "|---|---|"]
    lines += [f"| {k} | {_cell(v)} |" for k, v in info.items()]
    lines += [f"| time to make this page | {total / 60:.1f} min |", ""]
    lines += ["| benchmark | what | value | unit | baseline (same run) | ratio |", "|---|---|---:|---|---|---:|"]
    for name, (rows, _, _) in results.items():
        for r in rows:
            v, b = r["value"], r.get("baseline")
            base = f"{_fmt(b)} ({_cell(r.get('baseline_what'))})" if b is not None else ""
            ok = b is not None and v is not None and float(b) != 0
            ratio = f"{float(v) / float(b):.3g}x" if ok else ""
            lines.append(f"| `{name}` | {_cell(r['what'])} | {_fmt(v)} | {r['unit']} | {base} | {ratio} |")
    lines += ["", "## What each benchmark measures", ""]
    for name, (_rows, note, wall) in results.items():
        script, what, full, small = BENCHMARKS[name]
        cmd = " ".join(["python", f"benchmarks/{script}", *(small if quick else full)])
        status = note if note else f"{wall:.0f} s"
        lines.append(f"- `{name}`: {what}. `{cmd}` ({status}).")
    lines += ["", "The baselines, sizes and timing rules of each benchmark are in its module docstring.",
              "[performance.md](performance.md) explains the figures (why one core can beat two, the",
              "float32 rules, compilation).", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes: the whole page in a few minutes")
    ap.add_argument("--only", default=None, metavar="NAME,...", help=f"run only these ({', '.join(BENCHMARKS)})")
    ap.add_argument("--out", default=str(ROOT / "docs" / "benchmarks.md"), help="page to write")
    ap.add_argument("--timeout", type=float, default=None, help="seconds allowed to each benchmark")
    args = ap.parse_args(argv)
    names = list(BENCHMARKS)
    if args.only:
        names = [n.strip() for n in args.only.split(",") if n.strip()]
        bad = [n for n in names if n not in BENCHMARKS]
        if bad:
            ap.error(f"--only: unknown benchmark(s) {', '.join(bad)}; choose from {', '.join(BENCHMARKS)}")
    info = machine()  # before the runs: the commit and date of the code that is measured
    t0 = time.perf_counter()
    results = {}
    for name in names:
        print(f"[run_all] {name} ...", file=sys.stderr, flush=True)
        results[name] = run_one(name, args.quick, args.timeout)
        rows, note, wall = results[name]
        print(f"[run_all] {name}: {len(rows)} rows in {wall:.0f} s {note}", file=sys.stderr, flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page(results, info, args.quick, time.perf_counter() - t0))
    print(f"[run_all] wrote {out}", file=sys.stderr)
    return 0 if all(not note or note.startswith("skipped") for _, note, _ in results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
