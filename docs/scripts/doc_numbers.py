"""The numbers the docs quote next to a command are the numbers that command prints.

Each check names a page, the command shown on it (a ``phjax`` command, or a ``python`` script
of ``docs/scripts/`` or ``benchmarks/``) and how to read the quoted figures from the command's
output (``result.json``, ``replan.json``, ``fleet.json``, ``sweep.csv``, ``summary.json``,
``seeds.json``, or the one file a script writes with ``--json`` / ``--detail-json``:
:data:`FILE_OUTPUT`), formatted as the page writes them.  ``doc_numbers.json`` records them.

    python docs/scripts/doc_numbers.py                 # every recorded figure is on its page (fast)
    python docs/scripts/doc_numbers.py --run           # run the commands, compare with the record
    python docs/scripts/doc_numbers.py --run fleet-swap8 --write   # ... and update the record
    python docs/scripts/doc_numbers.py --output baselines DIR --write  # read a long run made before

Exit 1 on a mismatch, listing it.  ``tests/test_doc_numbers.py`` runs the first form (default
suite) and ``--run`` (slow set; ``baselines``, ``fuzz-full`` and the two ``replan-*`` checks take tens of minutes
on a small CPU).  A change that moves a figure: ``--run NAME --write`` (or run the command with
its output in DIR, then ``--output NAME DIR --write``), then quote the new figures on the page.
Timings (:data:`TIMINGS`) are quoted from the recorded run and not compared by ``--run``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RECORD = Path(__file__).with_name("doc_numbers.json")


def _sim1(out):
    r = json.loads((out / "result.json").read_text())["result"]
    e0, e1 = r["eps"]
    return {"J": f"J = {r['J']:.4f}", "eps": f"({e0:.2f}, {e1:.2f})", "length": f"{r['length']:.2f}",
            "max_curvature": f"{r['max_curvature']:.5f}"}


def _sim1_x64(out):
    """Simulation 1 in float64, with the printed eps evaluated on the printed problem."""
    got = _sim1(out)
    j = json.loads((out / "result.json").read_text())
    lo, hi = j["bounds"]
    printed = j["paper_eps_on_printed_problem"]
    got["box"] = f"(`d = {j['distance']:.2f}`, box `[{lo:.2f}, {hi:.2f}]`)"
    got["printed_lengths"] = " / ".join(f"{s:.2f}" for s in printed["length"])
    got["printed_kappa"] = " / ".join(f"{k:#.3g}".rstrip(".") for k in printed["max_curvature"])
    return got


def _sim1_seeds(out):
    j = json.loads((out / "seeds.json").read_text())
    p, i, g = j["paper"], j["improved"], j["grid"]
    gap = lambda J: 100 * (J / g["J"] - 1)  # noqa: E731
    return {"medians": f"J = {p['median_J']:.4f} (paper variant, {p['n_evals']} evaluations), "
                       f"{i['median_J']:.4f} (improved, {i['n_evals']} evaluations)",
            "seeds": f"seeds 0-{j['seeds'] - 1}",
            "seed0": f"seed 0 of the batch J = {p['seed0_J']:.4f}",
            "grid": f"({g['eps'][0]:.2f}, {g['eps'][1]:.2f}) | {g['length']:.2f} | {g['max_curvature']:.5f}",
            "grid_J": f"J = {g['J']:.5f} (grid)",
            "gap_paper": f"within {gap(p['median_J']):.3f}%", "gap_improved": f"within {gap(i['median_J']):.3f}%"}


def _replan(out, study=True):
    j = json.loads((out / "replan.json").read_text())
    e = j["events"]
    dx, dy = e["detect_point"]
    ix, iy = e["interrupt_point"]
    got = {
        "detect_point": f"({dx:.1f}, {dy:.1f}), {j['detect_point_offset_from_config']:.2f} m away",
        "detect_heading": f"heading {e['detect_heading_deg']:.1f} deg",
        "detect_time": f"detection time {e['detect_time']:.2f} s",
        "turn": f"turn of {e['turn_angle_deg']:.2f} deg",
        "interrupt_point": f"interrupt point ({ix:.1f}, {iy:.1f})",
        "min_clearance": f"minimum clearance {e['min_clearance']:.3f} m",
        "max_curvature": f"max curvature {e['max_curvature']:.4f}",
        "detect_join_gap": f"gap {e['join_curvature_gap'][0]:.4f} 1/m",
    }
    if study and j.get("study"):
        got.update(_study_rows(j["study"]))
    return got


#: The study table of docs/replan.md, row by row: headings, kappa_max values, the kappa cell as
#: written, then (format, collapse) of the turn, the min clearance and the max kappa.  collapse
#: "all": one value for the row (all equal), "kappa": one per heading (equal over kappa_max),
#: None: every value; a turn of format None is written 0.
_STUDY_ROWS = (
    ((135, 180, 200, 300), (0.015,), "0.015", (None, None), ("#.3g", None), ("#.3g", "all")),
    ((135, 180, 200, 300), (0.02, 0.03), "0.02, 0.03", (None, None), ("#.3g", "kappa"), ("#.3g", "all")),
    ((215,), (0.015,), "0.015", ("#.3g", None), (".5g", None), ("#.2g", None)),
    ((215,), (0.02, 0.03), "0.02 / 0.03", ("#.3g", "all"), (".3f", None), ("#.3g", None)),
    ((230,), (0.015,), "0.015", ("#.3g", None), ("#.3g", None), ("#.3g", None)),
    ((230,), (0.02, 0.03), "0.02, 0.03", ("#.3g", "all"), ("#.3g", "all"), ("#.3g", "all")),
    ((260,), (0.015, 0.02, 0.03), "0.015 / 0.02 / 0.03", ("#.3g", None), (".3f", None), ("#.3g", None)),
)
_STATUS = {"no avoidance needed": "no avoidance needed", "avoided": "avoided",
           "no feasible avoidance found": "**no feasible avoidance**"}


def _study_rows(study):
    """Each row of the study table as docs/replan.md writes it, from ``replan.json["study"]``."""
    cell = {(r["obstacle_heading_deg"], r["kappa_max"]): r for r in study}
    got = {}
    for headings, kappas, kcell, *columns in _STUDY_ROWS:
        grid = [[cell[(float(h), k)] for k in kappas] for h in headings]
        rows = [r for per_heading in grid for r in per_heading]
        infeasible = rows[0]["status"].startswith("no feasible")
        texts = []
        for key, (fmt, collapse) in zip(("turn_angle_deg", "min_clearance", "max_curvature"), columns):
            if fmt is None:
                texts.append("0")
                continue
            v = [[format(r[key], fmt).rstrip(".") for r in per_heading] for per_heading in grid]
            flat = [x for per_heading in v for x in per_heading]
            if collapse == "all" and len(set(flat)) == 1:
                flat = flat[:1]
            elif collapse == "kappa" and all(len(set(per_heading)) == 1 for per_heading in v):
                flat = [per_heading[0] for per_heading in v]
            text = " / ".join(flat)
            texts.append(f"({text})" if infeasible and key != "turn_angle_deg" else text)
        status = " or ".join(sorted({_STATUS[r["status"]] for r in rows}))
        label = " / ".join(map(str, headings))
        got[f"study_{label}_{kcell}"] = f"| {label} | {kcell} | {status} | " + " | ".join(texts) + " |"
    avoided = [r for r in study if r["status"] == "avoided"]
    n_int = sum(r["curvature_continuous"][1] for r in avoided)
    n_det = sum(r["curvature_continuous"][0] for r in avoided)
    gaps = [r["join_curvature_gap"][0] for r in avoided]
    got["study_continuity"] = (
        "the interrupt join is curvature-continuous in "
        + (f"all {len(avoided)}" if n_int == len(avoided) else f"{n_int} of {len(avoided)}")
        + " avoided rows and the detection join in " + ("none" if n_det == 0 else str(n_det))
        + f" (gaps {min(gaps):.4f}-{max(gaps):.4f} 1/m)")
    return got


def _fleet(out):
    j = json.loads((out / "fleet.json").read_text())
    uavs = j["uavs"]
    arrivals = [u["arrival_time_s"] for u in uavs]
    digits = 3 if j["mode"] == "free" else 2
    got = {
        "cost": f"| {j['cost']:.2f} |",
        "separation": f"{j['min_separation_m']:.{digits}f} m ({j['min_separation_bound_m']:.{digits}f} m)",
    }
    if j["mode"] == "simultaneous":
        got["arrival"] = f"T = {j['common_arrival_time_s']:.2f} s"
        got["speeds"] = "speeds " + ", ".join(f"{u['speed_mps']:.1f}" for u in uavs) + " m/s"
        got["obstacle_clearance"] = f"obstacle clearance {min(u['obstacle_clearance_m'] for u in uavs):.1f} m"
    else:
        got["closest_pair"] = "UAVs {}-{} near the centre".format(*j["closest_pair"])
        got["arrival"] = f"arrivals {min(arrivals):.2f}-{max(arrivals):.2f} s"
    return got


def _fleet3d(out):
    """The line ``phjax fleet`` prints for a 3-D fleet, from ``fleet.json``."""
    j = json.loads((out / "fleet.json").read_text())
    lo = min(u["climb_range_deg"][0] for u in j["uavs"])
    hi = max(u["climb_range_deg"][1] for u in j["uavs"])
    return {"status": f"3D fleet of {j['n_uavs']} ({j['mode']}): {'feasible' if j['feasible'] else 'INFEASIBLE'}, "
                      f"climb [{lo:.1f}, {hi:.1f}] deg, cost {j['cost']:.4g}",
            "separation": f"min separation {j['min_separation_m']} m (certified >= {j['min_separation_bound_m']} m"}


def _sweep_counts(out):
    """The point and feasible counts ``phjax sweep`` prints, from ``summary.json``."""
    s = json.loads((out / "summary.json").read_text())
    return {"points": f"sweep: {s['n_points']} points", "feasible": f"sweep: {s['n_feasible']} feasible"}


def _sweep_plans(out):
    with open(out / "sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    J = {(round(math.degrees(float(r["theta_f"]))), round(float(r["kappa_max"]), 4)): float(r["J"]) for r in rows}
    best = min(J, key=J.get)
    hi, lo = J[(180, 0.005)], J[(180, 0.04)]
    return {"best_heading": f"theta_f = {best[0]} deg", "ratio": f"{100 * (hi / lo - 1):.0f} % more",
            "J_180": f"J = {hi:.2f} against {lo:.2f}"}


def _sweep_table1(out):
    """docs/reproduction.md's Table 1 rows: max curvature per start heading, eps d/15 ... 2d/3."""
    with open(out / "sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    table = {}
    for r in rows:
        table.setdefault(round(math.degrees(float(r["theta_s"]))), []).append(
            (float(r["eps"]), float(r["max_curvature"])))
    return {f"row_{h}": f"| {h} | " + " | ".join(f"{k:.4f}" for _, k in sorted(cells)) + " |"
            for h, cells in sorted(table.items())}


def _fuzz(out):
    """docs/geometry.md's fuzz figures, from ``benchmarks/fuzz.py --json``."""
    j = json.loads((out / "fuzz.json").read_text())
    rows = j["measures"]
    n = lambda v: f"{v:,}".replace(",", " ")  # noqa: E731
    e = lambda v: re.sub(r"e([+-])0(\d)", r"e\1\2", f"{v:.1e}")  # noqa: E731  (8.0e-6, as the page)
    total = lambda key, dtype=None: sum(r[key] for r in rows if dtype in (None, r["dtype"]))  # noqa: E731
    kind = {(r["dtype"], r["kind"]): r for r in rows}
    worst = max((r for r in rows if r["dtype"] == "float64"), key=lambda r: r["worst_under"])
    straight, cusp = kind[("float32", "straight")], kind[("float32", "near_cusp")]
    scale = {s["dtype"]: s for s in j["scales"]}
    dev = lambda d: max((v, k[:-4]) for k, v in scale[d].items() if k.endswith("_dev"))  # noqa: E731
    (d32, f32), (d64, _) = dev("float32"), dev("float64")
    def energy_row(r):  # "[0, 1e-05)" / "[0.1, inf)" as the page writes them: "[0, 1e-5)" / ">= 1e-1"
        lo, hi = (float(x) for x in r["dist"].strip("[)").split(","))
        b = lambda x: "0" if x == 0 else f"1e{round(math.log10(x))}"  # noqa: E731
        where = f">= {b(lo)}" if math.isinf(hi) else f"[{b(lo)}, {b(hi)})"
        return f"| {r['dtype']} | {where} | {r['n']} | {e(r['median'])} | {e(r['p99'])} | {e(r['max'])} |"

    energy = {f"energy_{r['dtype']}_{k}": energy_row(r) for k, r in enumerate(j["energy"])}
    return {
        "curves": f"{n(total('curves'))} valid curves): {total('nan')} NaN, {total('under')} maxima under-reported",
        "worst": (f"(the worst float64 shortfall {e(worst['worst_under'])}, {worst['kind']} kind), "
                  if worst["worst_under"] > 0 else "(not one float64 maximum below the reference), ")
                 + f"{total('finite_cusps')} cusps with a finite measure",
        "straight": f"({n(straight['inf_near_cusp'])} of {n(straight['curves'])} branches; "
                    f"{n(straight['cusps'])} of them cusps",
        "near_cusp": f"({n(cusp['inf_near_cusp'])} of {n(cusp['curves'])}; {n(cusp['cusps'])} cusps)",
        "inf_far": f"on {total('inf_far', 'float32')} float32 branches",
        "scale": f"float32 deviation from `d = 1` at most {e(d32)} ({f32.replace('max_', '')}), "
                 f"float64 {e(d64)}",
        **energy,
    }


def _fuzz_full(out):
    """docs/geometry.md's figures of the full campaign (``benchmarks/fuzz.py`` at its defaults)."""
    j = json.loads((out / "fuzz.json").read_text())
    rows = j["measures"]
    n = lambda v: f"{v:,}".replace(",", " ")  # noqa: E731
    e = lambda v: re.sub(r"e([+-])0(\d)", r"e\1\2", f"{v:.1e}")  # noqa: E731
    total = lambda key: sum(r[key] for r in rows)  # noqa: E731
    band = {(r["dtype"], r["dist"]): r["max"] for r in j["energy"]}
    return {
        "totals": f"{n(total('curves'))} valid curves: {total('nan')} NaN, {total('under')} maxima under-reported "
                  f"beyond the tolerance and {total('finite_cusps')} cusps with a finite measure",
        "tol64": f"float64 at most {e(band[('float64', '[0.1, inf)')])} where every root of `w` is at least "
                 f"`1e-1` from `[0, 1]`, {e(max(band[('float64', '[0.001, 0.01)')], band[('float64', '[0.01, 0.1)')]))}"
                 f" down to `1e-3`",
        "tol32": f"float32 {e(band[('float32', '[0.1, inf)')])} beyond `1e-1` and "
                 f"{e(max(band[('float32', '[0.001, 0.01)')], band[('float32', '[0.01, 0.1)')]))} down to `1e-3`",
        "near32": f"float32 up to {e(band[('float32', '[1e-05, 0.0001)')])} between `1e-5` and `1e-4`",
    }


def _gap(v, sign=False, relative=None):
    """A relative gap as docs/eda.md writes it: in % (3 digits), or as a relative number
    (``-3.5e-9``) below 1e-6 (``relative``: True / False forces one form)."""
    if not math.isfinite(v):
        return "+inf" if v > 0 else "-inf"
    if abs(v) < 1e-6 if relative is None else relative:
        return "0" if v == 0 else re.sub(r"e([+-])0*(\d)", r"e\1\2", f"{v:{'+' if sign else ''}.1e}").replace("e+", "e")
    return f"{100 * v:{'+' if sign else ''}#.3g}".rstrip(".") + "%"


def _share(v):
    return f"{100 * v:#.3g}".rstrip(".") + "%"


def _baselines(out):
    """docs/eda.md's baseline tables, from ``benchmarks/baselines.py --detail-json``."""
    j = json.loads((out / "baselines.json").read_text())
    ref = j["_reference"]
    got = {"problems": " + ".join(map(str, ref["feasible_per_seed"])) + f" = {ref['feasible_problems']}"}
    for key, r in j.items():
        if key.startswith("_") or key.startswith("paired:"):
            continue
        name, budget = key.split("@")
        seeds = [f"{_gap(s['median_gap'])} / {_gap(s['p90_gap'])} / {_share(s['feasible'])}"
                 for s in j["_per_seed"][key]]  # fmt: skip
        got[f"table_{key}"] = (f"| {name} | {budget} | {r['evals']} | {_gap(r['median_gap'])} | {_gap(r['p90_gap'])} "
                               f"| {_share(r['feasible'])} | " + " | ".join(seeds) + " |")  # fmt: skip
    for key, p in j.items():
        if not key.startswith("paired:"):
            continue
        name, budget = key[len("paired:"):].split("@")
        cells = []
        for stat in ("median", "p90"):  # one form per cell: relative when all three are below 1e-5
            d, (lo, hi) = p[f"d_{stat}"], p[f"d_{stat}_ci"]
            rel = max(abs(d), abs(lo), abs(hi)) < 1e-5
            cells.append(f"{_gap(d, True, rel)} [{_gap(lo, True, rel)}, {_gap(hi, True, rel)}]")
        lo, hi = p["d_feasible_ci"]
        cells.append(f"{100 * p['d_feasible']:+.1f} [{100 * lo:+.1f}, {100 * hi:+.1f}] pp")
        got[f"paired_{name}@{budget}"] = (f"| {name} | {budget} | {100 * p['better']:.0f}% | {100 * p['worse']:.0f}% | "
                                          + " | ".join(cells) + " |")  # fmt: skip
    st = j["_streams"]["eda-improved@100"]
    per, pooled = st["streams"], st["pooled"]
    got["streams_100"] = (
        "median " + " / ".join(_gap(r["median_gap"]) for r in per)
        + ", p90 " + " / ".join(_gap(r["p90_gap"]) for r in per)
        + ", feasible " + " / ".join(_share(r["feasible"]) for r in per)
        + f" (pooled {_gap(pooled['median_gap'])} / {_gap(pooled['p90_gap'])} / {_share(pooled['feasible'])})")
    return got


def _evosax(out):
    """docs/eda.md's evosax CMA-ES table, from ``benchmarks/evosax_cmaes.py --json``."""
    j = json.loads((out / "evosax.json").read_text())
    ref = j["_reference"]
    got = {"problems": f"{ref['feasible']} of the {ref['problems']} with a feasible reference J*",
           "runs": f"{ref['feasible'] * ref['streams']} runs per row"}
    for key, r in j.items():
        if key.startswith("_"):
            continue
        name, budget = key.split("@")
        got[f"table_{key}"] = (f"| {name} | {budget} | {r['evals']} | {_gap(r['median_gap'])} | {_gap(r['p90_gap'])} "
                               f"| {_share(r['feasible'])} | {_gap(r['sim1_gap'])} |")  # fmt: skip
    e, c = j["eda-improved@100"], j["evosax-cma-es@100"]
    got["ratio"] = (f"median gap is {c['median_gap'] / e['median_gap']:.0f}x smaller and its p90 "
                    f"{c['p90_gap'] / e['p90_gap']:.0f}x smaller")  # fmt: skip
    return got


def _dubins(out):
    """docs/spatial.md's Dubins-airplane comparison, from ``benchmarks/spatial.py --json``."""
    d = json.loads((out / "spatial.json").read_text())["dubins"]
    return {"low": f"which {d['low_altitude']} of the {d['n']} are",
            "ratio": f"{100 * (d['ratio_median'] - 1):.1f} % longer in the median, {100 * (d['ratio_min'] - 1):.1f} % "
                     f"to {100 * (d['ratio_max'] - 1):.0f} % over the {d['feasible']} feasible plans",
            "infeasible": f"{d['n'] - d['feasible']} of the {d['n']} had no feasible PH member"}  # fmt: skip


def _rows(out, name):
    return {r["what"]: r for r in json.loads((out / name).read_text())}


def _replan_mc(out):
    """docs/replan.md's Monte-Carlo figures, from ``benchmarks/replan.py --json`` (rows)."""
    r = _rows(out, "montecarlo.json")
    v = lambda what: r[what]["value"]  # noqa: E731
    n, needed = v("encounters"), v("encounters needing avoidance")
    avoided, none = v(f"encounters avoided (of {n})"), v("encounters with no feasible avoidance (reported)")
    q = [v(f"clearance of avoided encounters, percentile {p}") for p in (0, 5, 25, 50, 75, 95, 100)]
    ratio = lambda outcome: next(x["value"] / x["baseline"] for w, x in r.items()  # noqa: E731
                                 if w.startswith(f"warm single re-plan, {outcome}, "))
    batched = next(x["value"] for w, x in r.items() if w.startswith("compile, batched"))
    single = v("compile, single replan_at")
    return {
        "encounters": f"{n} random encounters",
        "needed": f"{100 * needed / n:.1f} % needed avoidance ({needed})",
        "outcome": f"{avoided} avoided, {none} no feasible avoidance found ({100 * none / needed:.1f} % of needed",
        "overlap": f"{v('encounters overlapping the obstacle at detection')} overlaps at detection",
        "violations": f"Collisions {v('collisions of the flown paths')}, safety violations (clearance < R_s - 1e-6) "
                      f"{v('safety violations (clearance < R_s) of the flown paths')}, curvature violations "
                      f"{v('curvature violations (> kappa_max) of the flown paths')}",
        "clearance": " / ".join(f"{x:#.4g}" for x in q),
        "continuity": f"interrupt join **{100 * v('avoided encounters curvature-continuous at the interrupt join'):.0f}"
                      f" %**, detection join "
                      f"**{100 * v('avoided encounters curvature-continuous at the detection join'):.0f} %**",
        "ratio_avoided": f"| avoided | {ratio('avoided'):.3g} |",
        "ratio_clear": f"| no avoidance needed | {ratio('no avoidance needed'):.3g} |",
        "ratio_none": f"one after another) | {ratio('no feasible avoidance found'):.3g} |",
        "compile": f"{batched / single:.1f}x as long as a single one ({batched:.1f} s and {single:.1f} s",
        "target": f"takes under {5 / ratio('avoided'):.1f} ms (5 ms / {ratio('avoided'):.3g})",
    }  # fmt: skip


def _turn_order(out):
    """docs/replan.md's turn-order figures, from ``benchmarks/replan.py --compare-orders --json``."""
    r = _rows(out, "turn_order.json")
    v = lambda what: r[what]["value"]  # noqa: E731
    n_b = v("encounters whose smaller minimal turn passes behind the obstacle")
    n_f = v("encounters whose smaller minimal turn passes in front of it")
    s_b = v("smallest order: encounters where it flies the smaller turn, which passes behind")
    s_f = v("smallest order: encounters where it flies the smaller turn, which passes in front")
    one, avoided = v("behind order: avoidances flown with its first turn (one EDA run)"), v("behind order: avoidances")
    got = {
        "needed": f"({n_b + n_f} encounters needing avoidance)",
        "smaller": f"flies the smaller minimal turn in **{s_b} of the {n_b}** encounters where it passes behind and "
                   f"in **{s_f} of the {n_f}** where it passes in front",
        "one_run": f"flies its first turn, one EDA run, in {one} of its {avoided} avoidances",
        "differ": f"a different turn in {v('encounters where the two turn orders fly different turns')} of "
                  f"{v('encounters')} encounters",
    }  # fmt: skip
    for what, x in r.items():
        m = re.match(r"encounter (\d+), (\w+) order: (flown turn|min clearance)", what)
        if m:
            deg = m.group(3) == "flown turn"
            got[f"encounter_{m.group(1)}_{m.group(2)}_{m.group(3).replace(' ', '_')}"] = (
                f"{x['value']:.1f} deg" if deg else f"{x['value']:.2f} m")
    return got


def _fleet_symmetric(out):
    j = json.loads((out / "fleet_symmetric.json").read_text())
    return {"symmetric": f"would give {j['min_separation_m']:.1f} m at a higher cost, {j['cost']:.2f} against"}


def _sweep_obstacle(out):
    with open(out / "sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    feasible = [r for r in rows if r["feasible"] == "True"]
    worst = max(feasible, key=lambda r: float(r["J"]))
    best = min(float(r["J"]) for r in feasible)
    return {"infeasible": f"{len(rows) - len(feasible)} of {len(rows)} positions",
            "J_range": f"J = {best:.2f} to {float(worst['J']):.2f}",
            "worst_at": "({:.0f}, {:.0f})".format(float(worst["obstacle_x"]), float(worst["obstacle_y"]))}  # fmt: skip


def _mc_study(out):
    """docs/cluster.md's Monte-Carlo figures, from ``summary.json``."""
    j = json.loads((out / "summary.json").read_text())
    n = lambda v: f"{v:,}".replace(",", " ")  # noqa: E731
    many = lambda k, word: f"{k} {word}" + ("" if k == 1 else "s")  # noqa: E731
    pct = j["clearance_avoided_percentiles"]
    return {
        "clear": f"| no avoidance needed | {n(j['clear'])} |",
        "avoided": f"| avoided | {n(j['avoided'])} |",
        "none": f"| no feasible avoidance found | {j['no_feasible_avoidance']} "
                f"({100 * j['no_feasible_share_of_needed']:.1f} % of the {n(j['needed'])} that needed one; "
                f"{100 * j['no_feasible_share']:.1f} % of all) |",
        "overlap": f"| emergency overlap at detection | {j['overlap']} |",
        "flown": f"{n(j['avoided'] + j['clear'])} encounters avoided or needing no avoidance: "
                 f"{many(j['collisions'], 'collision')}",
        "flown_violations": f"{j['safety_violations']} safety violations (clearance < R_s) and "
                            f"{j['curvature_violations']} curvature violations",
        "percentiles": " / ".join(f"{pct[q]:.3f}" for q in ("0", "5", "25", "50", "75"))
                       + " / " + " / ".join(f"{pct[q]:.1f}" for q in ("95", "100")) + " m",
        "all": f"({many(j['collisions_all'], 'collision')}, {j['safety_violations_all']} safety and "
               f"{j['curvature_violations_all']} curvature violations)",
    }


#: name -> (page, command as the page shows it, extractor); the command runs with ``--out DIR``
#: (a ``phjax`` command as ``python -m phjax``, a ``python SCRIPT`` with this Python)
CHECKS = {
    "sim1-float32": ("docs/simulation1.md", "phjax plan", _sim1),
    "sim1-float64": ("docs/simulation1.md", "phjax --x64 plan", _sim1_x64),
    "sim1-seeds": ("docs/simulation1.md", "python docs/scripts/sim1_seeds.py", _sim1_seeds),
    "replan-sim2-float64": ("docs/replan.md", "phjax --x64 replan configs/paper_sim2.toml", _replan),
    "replan-sim2-float32": ("docs/replan.md", "phjax replan configs/paper_sim2.toml",
                            lambda out: _replan(out, study=False)),
    "fleet-converge3": ("docs/fleet.md", "phjax fleet configs/fleet_converge3.toml", _fleet),
    "fleet-swap8": ("docs/fleet.md", "phjax fleet configs/fleet_swap8.toml", _fleet),
    "sweep-plans": ("docs/sweep.md", "phjax sweep configs/sweep_plans.toml", _sweep_plans),
    "sweep-obstacle": ("docs/sweep.md", "phjax sweep configs/sweep_obstacle.toml", _sweep_obstacle),
    "sweep-table1": ("docs/reproduction.md", "phjax --x64 sweep configs/sweep_table1.toml", _sweep_table1),
    "fuzz": ("docs/geometry.md", "python benchmarks/fuzz.py --n32 100000 --n64 20000 --energy 20000", _fuzz),
    "fuzz-full": ("docs/geometry.md", "python benchmarks/fuzz.py", _fuzz_full),
    "fleet3d": ("docs/spatial.md", "phjax fleet configs/fleet3d.toml", _fleet3d),
    "sweep3d": ("docs/spatial.md", "phjax sweep configs/sweep3d.toml", _sweep_counts),
    "dubins": ("docs/spatial.md", "python benchmarks/spatial.py --skip-geometry --skip-plan --dubins 64", _dubins),
    "evosax": ("docs/eda.md", "python benchmarks/evosax_cmaes.py", _evosax),
    "baselines": ("docs/eda.md", "python benchmarks/baselines.py --seeds 0 3 --eda-streams 3 --detail-json "
                  "baselines.json", _baselines),
    "replan-montecarlo": ("docs/replan.md", "python benchmarks/replan.py --n 1000 --x64", _replan_mc),
    "replan-turn-order": ("docs/replan.md", "python benchmarks/replan.py --n 1000 --x64 --compare-orders", _turn_order),
    "fleet-symmetric": ("docs/fleet.md", "python docs/scripts/fleet_symmetric.py", _fleet_symmetric),
    "montecarlo": ("docs/cluster.md", "phjax --x64 montecarlo configs/montecarlo.toml", _mc_study),
}


#: checks whose command writes one file (``OPTION FILE``) instead of taking ``--out DIR``:
#: ``(OPTION, the file's name in DIR)``; a command that names the option on its page has that
#: file name replaced by the path in DIR
FILE_OUTPUT = {
    "fuzz": ("--json", "fuzz.json"),
    "fuzz-full": ("--json", "fuzz.json"),
    "dubins": ("--json", "spatial.json"),
    "evosax": ("--json", "evosax.json"),
    "baselines": ("--detail-json", "baselines.json"),
    "replan-montecarlo": ("--json", "montecarlo.json"),
    "replan-turn-order": ("--json", "turn_order.json"),
    "fleet-symmetric": ("--json", "fleet_symmetric.json"),
}

#: figures that are timings: quoted from the recorded run (the machine of docs/benchmarks.md);
#: a rerun prints them again but does not compare them (they move with the machine and its load)
TIMINGS = {"replan-montecarlo": ("ratio_avoided", "ratio_clear", "ratio_none", "compile", "target")}


def comparable(name: str, figures: dict) -> dict:
    """The figures of check ``name`` that a rerun must reproduce exactly (all but its timings)."""
    return {k: v for k, v in figures.items() if k not in TIMINGS.get(name, ())}


def _page(doc: str) -> str:
    return re.sub(r"\s+", " ", (ROOT / doc).read_text())


def check(record: dict | None = None) -> list[str]:
    """Problems with the record: a check without a record, a command or a figure not on its page."""
    record = json.loads(RECORD.read_text()) if record is None else record
    problems = []
    for name, (doc, command, _) in CHECKS.items():
        page = _page(doc)
        if command not in page:
            problems.append(f"{name}: the command {command!r} is not on {doc}")
        if name not in record:
            problems.append(f"{name}: no recorded figures (run --run {name} --write)")
            continue
        for key, text in record[name].items():
            if text not in page:
                problems.append(f"{name}: {doc} does not quote {key} = {text!r}")
    return problems


def run(name: str) -> dict:
    """Run one check's command in a temporary directory; its figures as the page would quote them."""
    doc, command, extract = CHECKS[name]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        words = command.split()  # "phjax ARGS" runs this Python's phjax; "python SCRIPT ARGS" the script
        argv = [sys.executable, *(["-m", "phjax"] if words[0] == "phjax" else []), *words[1:]]
        if name in FILE_OUTPUT:  # a script that writes one file
            out.mkdir()
            option, filename = FILE_OUTPUT[name]
            if option in argv:
                argv[argv.index(option) + 1] = str(out / filename)
            else:
                argv += [option, str(out / filename)]
        else:
            argv += ["--out", str(out)]
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
        proc = subprocess.run(argv, cwd=ROOT, env=env, capture_output=True, text=True)
        if proc.returncode not in (0, 1):  # 1: an infeasible result, still written
            raise RuntimeError(f"{command} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
        return extract(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", nargs="*", default=None, metavar="NAME", help="run these checks' commands (default all)")
    ap.add_argument("--output", nargs=2, action="append", default=[], metavar=("NAME", "DIR"),
                    help="read a check's figures from DIR, the --out of its command run before (or the "
                         "directory of the file it wrote, named as in FILE_OUTPUT)")
    ap.add_argument("--write", action="store_true", help="with --run / --output: update the record")
    args = ap.parse_args(argv)
    record = json.loads(RECORD.read_text()) if RECORD.exists() else {}
    problems = []
    for name, out in args.output:
        record[name] = CHECKS[name][2](Path(out))
        print(f"{name}: {record[name]}")
    if args.run is not None:
        for name in args.run or list(CHECKS):
            got = run(name)
            print(f"{name}: {got}")
            old = record.get(name) or {}
            if comparable(name, got) != comparable(name, old):
                problems.append(f"{name}: the command prints {got}, the record has {record.get(name)}")
            # the page quotes the recorded timings until --write records the new run's
            keep = {} if args.write else {k: old[k] for k in TIMINGS.get(name, ()) if k in old}
            record[name] = {**got, **keep}
    if args.write:
        RECORD.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
        problems = []
    problems += check(record)
    for p in problems:
        print(p)
    print(f"{len(CHECKS)} checks: " + ("all figures match" if not problems else f"{len(problems)} mismatches"))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
