"""Generate the notebooks 00-03 and, with --execute, run every notebook at full settings.

    python notebooks/_build.py --execute             # all: stores outputs, writes docs/img/*.png
    python notebooks/_build.py --execute 04_eda      # one (04 and 05 are edited as .ipynb)

The notebooks are stored with their outputs (figures inline, the kernel's own matplotlib
backend).  The test suite (tests/test_notebooks.py) executes each one with PHJAX_FAST=1 (small
settings) and, in the slow set, at full settings.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent

SETUP = """\
import os, sys, math
from pathlib import Path
import numpy as np
import jax
jax.config.update("jax_enable_x64", True)
from IPython.display import Image, display
from phjax import ph
from phjax import sweep
from phjax.plot import curves as pc
FAST = os.environ.get("PHJAX_FAST", "") not in ("", "0")
ROOT = Path.cwd().parent if Path.cwd().name == "notebooks" else Path.cwd()
IMG = ROOT / "docs" / "img"
SAVE = (not FAST) and IMG.is_dir()
def save(fig, name, dpi=72):
    if SAVE:
        fig.savefig(IMG / name, dpi=dpi)
def view(fig, dpi=60):
    import io
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    display(Image(buf.getvalue()))
np.set_printoptions(precision=4, suppress=True, linewidth=120)
START, GOAL = (0.0, 0.0), (600.0, 800.0)
D = 1000.0
FRACS = np.array([1/15, 1/10, 1/5, 1/3, 1/2, 2/3])
FRAC_NAMES = ["d/15", "d/10", "d/5", "d/3", "d/2", "2d/3"]
"""

PAPER = """\
# The paper's Table 1 (rows theta_s = 0, 30, ..., 150 deg; theta_f = 120 deg; columns eps = FRACS * d)
PAPER = np.array([
    [0.0235, 0.0118, 0.0034, 0.0038, 0.0076, 0.0157],
    [0.0249, 0.0128, 0.0042, 0.0056, 0.0129, 0.0273],
    [0.0270, 0.0143, 0.0055, 0.0074, 0.0144, 0.0215],
    [0.0297, 0.0161, 0.0067, 0.0079, 0.0118, 0.0141],
    [0.0324, 0.0180, 0.0076, 0.0075, 0.0092, 0.0099],
    [0.0408, 0.0221, 0.0111, 0.0113, 0.0138, 0.0154],
])
THETAS = np.radians(np.arange(0, 151, 30.0))
"""


QUICK_SETUP = """\
%matplotlib inline
import os, math, tempfile
from pathlib import Path
import numpy as np
import jax, jax.numpy as jnp
import phjax
from phjax.plot import replan as rplot, fleet as fplot
phjax.enable_compilation_cache()   # compiled programs kept on disk: a second run starts in seconds
FAST = os.environ.get("PHJAX_FAST", "") not in ("", "0")   # the test suite's small settings
N_GEN = 4 if FAST else 10                                    # EDA generations per plan
print("JAX", jax.__version__, "on", jax.devices()[0].platform)
"""


def nb00():
    cells = [
        new_markdown_cell(
            "# 00 - Quick start: plan, plot, batch, obstacles, re-plan, fleet, export\n\n"
            "Ten minutes with phjax.  Each section is one call; everything runs in float32 on a CPU "
            "(the first call of each kind compiles, seconds to a minute; the compilation cache keeps "
            "the compiled programs for the next run).  Poses are "
            "`(x m, y m, heading rad)`; the curvature bound `kappa_max` is in 1/m.  With "
            "`PHJAX_FAST=1` (the test suite) the EDA runs fewer generations and the batch is small."
        ),
        new_code_cell(QUICK_SETUP),
        new_markdown_cell(
            "## One plan\n\n"
            "`phjax.plan` searches the two tangent lengths `eps = (eps0, eps1)` of a PH quintic for the "
            "least `J = lam1 s + lam2 E` (length s, bending energy E) with `max|kappa| <= kappa_max`.  "
            "The same seed gives the same plan bit for bit."
        ),
        new_code_cell(
            "start = jnp.array([0.0, 0.0, jnp.pi / 6])\n"
            "goal = jnp.array([200.0, 500.0, 5 * jnp.pi / 4])\n"
            "res = phjax.plan(start, goal, kappa_max=0.02, seed=0, n_gen=N_GEN)\n"
            "print(f'eps = {np.asarray(res.eps).round(1)} m, J = {float(res.J):.4f}, length = {float(res.length):.1f} m, '\n"
            "      f'max|kappa| = {float(res.max_curvature):.4f} 1/m, feasible = {bool(res.feasible)}')\n"
            "res.to_pandas()"
        ),
        new_code_cell(
            "ax = phjax.plot.path(res, label='PH path')   # an Axes in metres, pose arrows\n"
            "ax.set_title('one plan (kappa_max = 0.02 1/m)'); ax.legend()\n"
            "ax.figure"
        ),
        new_code_cell(
            "p = phjax.path_samples(res, n=200)   # numpy arrays along the path\n"
            "from matplotlib.figure import Figure\n"
            "fig = Figure(figsize=(6, 2.6), layout='constrained'); a = fig.add_subplot()\n"
            "a.plot(p.s, p.curvature); a.axhline(0.02, color='r', ls='--', label='kappa_max'); a.axhline(-0.02, color='r', ls='--')\n"
            "a.set(xlabel='arc length s (m)', ylabel='curvature (1/m)', title='curvature along the path'); a.legend()\n"
            "fig"
        ),
        new_markdown_cell(
            "## A batch\n\n"
            "Leading axes are batch axes: one call plans every problem (one compiled program, the "
            "key split over the batch)."
        ),
        new_code_cell(
            "n = 16 if FAST else 1000\n"
            "rng = np.random.default_rng(0)\n"
            "bearing, dist = rng.uniform(-np.pi, np.pi, n), rng.uniform(200, 1000, n)\n"
            "starts = np.c_[np.zeros((n, 2)), rng.uniform(-np.pi, np.pi, n)].astype(np.float32)\n"
            "goals = np.c_[dist * np.cos(bearing), dist * np.sin(bearing), rng.uniform(-np.pi, np.pi, n)].astype(np.float32)\n"
            "batch = phjax.plan(starts, goals, kappa_max=0.02, seed=0, n_gen=N_GEN)\n"
            "print('eps', batch.eps.shape, '| feasible', int(batch.feasible.sum()), 'of', n,\n"
            "      '| median length', float(np.median(np.asarray(batch.length))).__round__(1), 'm')\n"
            "ax = phjax.plot.path(jax.tree.map(lambda a: a[:50], phjax.path_samples(batch, n=100)), lw=0.8, poses=False)\n"
            "ax.set_title(f'{min(n, 50)} of the {n} plans, all from the origin'); ax.figure"
        ),
        new_markdown_cell(
            "## Static obstacles\n\n"
            "Circles are data: a branch is feasible only if its exact clearance from every circle is at "
            "least `clearance` (m).  Moving the circles does not recompile.  Here a circle sits on the "
            "free path."
        ),
        new_code_cell(
            "mid = np.asarray(phjax.evaluate(res.curve, 0.5)).reshape(2)   # an obstacle on the free path's midpoint\n"
            "centers, radii = jnp.asarray(mid[None], jnp.float32), jnp.array([20.0])\n"
            "obs = phjax.obstacles.obstacle(centers, radii)\n"
            "avoid = phjax.plan(start, goal, kappa_max=0.02, obstacles=obs, clearance=5.0, seed=0, n_gen=N_GEN)\n"
            "print('free path clearance', float(phjax.obstacles.min_clearance(res.curve, centers, radii).min()).__round__(1),\n"
            "      'm | with the obstacle: feasible', bool(avoid.feasible), ', length', round(float(avoid.length), 1), 'm')\n"
            "from matplotlib.patches import Circle\n"
            "ax = phjax.plot.path(res, color='0.6', label='free plan')\n"
            "phjax.plot.path(avoid, ax=ax, label='plan with the obstacle')\n"
            "ax.add_patch(Circle(np.asarray(centers[0]), float(radii[0]), color='r', alpha=0.3, label='obstacle'))\n"
            "ax.legend(); ax.figure"
        ),
        new_markdown_cell(
            "## Re-planning around a moving obstacle\n\n"
            "The UAV flies the nominal path until its sensor (range `detect_distance`) sees the "
            "obstacle, turns out of the collision cone and rejoins the path at an interrupt point.  "
            "The figure shows both at the closest approach with their safety discs."
        ),
        new_code_cell(
            "from phjax.replanning import STATUS\n"
            "obstacle = phjax.Obstacle(center=jnp.array([150.0, 60.0]), radius=jnp.array(20.0),\n"
            "                          velocity=jnp.array([-30.0, 0.0]))\n"
            "r = phjax.replan(start, goal, obstacle, speed=50.0, detect_distance=100.0, safety_radius=5.0,\n"
            "                 seed=0, n_gen=N_GEN)\n"
            "print(STATUS[int(r.status)], '| interrupt point', np.asarray(r.interrupt_point).round(1),\n"
            "      '| min clearance', round(float(r.min_clearance), 3), 'm | feasible', bool(r.feasible))\n"
            "rplot.result_figure(r, obstacle, speed=50.0, safety_radius=5.0, nominal=res.curve)"
        ),
        new_markdown_cell(
            "## A fleet\n\n"
            "One EDA over all tangent lengths; the pairwise separation `>= 2 R_s` is certified between "
            "time samples, and `mode='simultaneous'` gives every UAV the same arrival time."
        ),
        new_code_cell(
            "fl = phjax.plan_fleet([[0, 0, 0], [0, 50, 0]], [[300, 0, 0], [300, 50, 0]], kappa_max=0.02,\n"
            "                      safety_radius=5.0, mode='simultaneous', seed=0,\n"
            "                      n_pop=10 if FAST else 40, n_gen=N_GEN if FAST else 40)\n"
            "print('feasible', bool(fl.feasible), '| certified min separation', round(float(fl.min_separation_bound), 2),\n"
            "      'm | arrival times', np.asarray(fl.arrival_time).round(2), 's')\n"
            "fplot.paths(fl)"
        ),
        new_markdown_cell(
            "## Export a mission\n\n"
            "`write_mission` writes the path as a QGroundControl `.plan` and a `QGC WPL 110` "
            "`.waypoints` file (takeoff at `home`, waypoints at equal arc length, return to launch), "
            "after checking that the vehicle can fly it: V^2 max|kappa| <= g tan(bank)."
        ),
        new_code_cell(
            "out = Path(tempfile.mkdtemp()) / 'mission'\n"
            "m = phjax.write_mission(res.curve, out, home=(47.3977, 8.5456, 488.0), altitude=50.0,\n"
            "                        vehicle='fixed-wing', speed=15.0, max_bank_deg=30.0)\n"
            "print(m.summary())\n"
            "print(sorted(p.name for p in out.iterdir()))\n"
            "print((out / 'mission.waypoints').read_text().splitlines()[:4])"
        ),
        new_markdown_cell(
            "## Next\n\n"
            "The command line runs the paper's simulations from TOML configs (`phjax plan`, "
            "`phjax replan configs/paper_sim2.toml`, `phjax fleet`, `phjax sweep`); notebooks 01-05 "
            "reproduce the paper's figures and tables; `docs/` explains the method."
        ),
        new_code_cell(
            "assert bool(res.feasible) and float(res.max_curvature) <= 0.02\n"
            "assert bool(avoid.feasible) and float(phjax.obstacles.min_clearance(avoid.curve, centers, radii).min()) >= 5.0 - 1e-3\n"
            "assert bool(r.feasible) and float(r.min_clearance) >= 5.0 - 1e-3\n"
            "assert bool(fl.feasible) and float(fl.min_separation_bound) >= 2 * 5.0\n"
            "assert (out / 'mission.plan').is_file() and (out / 'mission.waypoints').is_file()\n"
            "print('all checks passed')"
        ),
    ]
    return cells


def nb01():
    cells = [
        new_markdown_cell(
            "# 01 - PH paths and their curvature (paper Figs 1-6)\n\n"
            "theta_s = pi/6, theta_f = 2pi/3, start (0, 0), goal (600, 800) (d = 1000 m, as in "
            "Table 1), eps0 = eps1 in {d/15, d/10, d/5, d/3, d/2, 2d/3} with eps the control-"
            "polygon leg |p1 - p0|.  For each eps: the four Hermite interpolants and the one the "
            "paper picks (minimum bending energy, bold)."
        ),
        new_code_cell(SETUP),
        new_code_cell(
            "ts, tf = math.pi / 6, 2 * math.pi / 3\n"
            "fracs = FRACS[[0, 2]] if FAST else FRACS\n"
            "names = [n for f, n in zip(FRACS, FRAC_NAMES) if f in fracs]\n"
            "c = ph.from_poses([0.0, 0.0, ts], [600.0, 800.0, tf], fracs * D, fracs * D)  # (n, 4)\n"
            "m = jax.jit(ph.metrics)(c)\n"
            "chosen_energy = np.argmin(np.asarray(m.energy), -1)\n"
            "chosen_rotation = np.argmin(np.asarray(m.rotation_index), -1)\n"
            "kmax_sel = np.take_along_axis(np.asarray(m.max_curvature), chosen_energy[:, None], -1)[:, 0]\n"
            "for i, n in enumerate(names):\n"
            "    print(f'eps = {n:5s}: energies {np.asarray(m.energy)[i]}, '\n"
            "          f'min-energy branch {chosen_energy[i]}, min-rotation branch {chosen_rotation[i]}, '\n"
            "          f'max|kappa| {kmax_sel[i]:.4f} 1/m, length {np.asarray(m.length)[i, chosen_energy[i]]:.1f} m')"
        ),
        new_code_cell(
            "for i, n in enumerate(names):\n"
            "    ci = ph.PHQuintic(*(a[i] for a in c))\n"
            "    fig = pc.branches(ci, highlight='energy', kappa_max=0.02, control_polygon=True,\n"
            "                      title=f'theta_s = pi/6, theta_f = 2pi/3, eps0 = eps1 = {n}')\n"
            "    save(fig, f'fig{i + 1}_eps_{n.replace(\"/\", \"_\")}.png')\n"
            "    view(fig)"
        ),
        new_code_cell(
            "sel = ph.take_branch(c, chosen_energy)\n"
            "fig = pc.family(sel, [f'eps = {n}' for n in names], title='min-energy branch for each eps')\n"
            "save(fig, 'figs1-6_family.png')\n"
            "view(fig)"
        ),
        new_markdown_cell("## Checks"),
        new_code_cell(
            "# the selected curves interpolate the poses (Hermite data) to 1e-9 m / 1e-9 rad\n"
            "ends = np.asarray(ph.evaluate(sel, np.array([0.0, 1.0])))\n"
            "assert np.allclose(ends[:, 0], START, atol=1e-9) and np.allclose(ends[:, 1], GOAL, atol=1e-9)\n"
            "ang = np.asarray(ph.tangent_angle(sel, np.array([0.0, 1.0])))\n"
            "assert np.allclose(ang[:, 0], ts, atol=1e-9) and np.allclose(ang[:, 1], tf, atol=1e-9)\n"
            "# minimum energy and minimum rotation index pick the same branch here\n"
            "assert np.array_equal(chosen_energy, chosen_rotation)\n"
            "# Fig. 1 (eps = d/15) and Table 1 row 30 deg, column d/15: 0.0249 1/m, to 1 %\n"
            "assert abs(kmax_sel[0] / 0.0249 - 1) < 0.01, kmax_sel[0]\n"
            "# the text: curvature is large for short eps and small at d/5\n"
            "assert kmax_sel[0] > 0.02 and kmax_sel[names.index('d/5')] < 0.005\n"
            "print('all checks passed')"
        ),
    ]
    return cells


def nb02():
    cells = [
        new_markdown_cell(
            "# 02 - Table 1: max curvature of the minimum-energy PH path\n\n"
            "Start (0, 0), goal (600, 800), theta_f = 120 deg, theta_s in {0, 30, ..., 150} deg, "
            "eps0 = eps1 = fraction of d = 1000 m.  Computed with `phjax.sweep`, then set next to the "
            "paper's values with the relative difference per cell, followed by the hypotheses tested "
            "for the cells that differ."
        ),
        new_code_cell(SETUP + PAPER),
        new_code_cell(
            "r = sweep([0.0, 0.0, 0.0], [600.0, 800.0, 2 * math.pi / 3], theta_s=THETAS, eps=FRACS,\n"
            "          relative=True, kappa_max=0.02)\n"
            "OURS = r['max_curvature'][0]\n"
            "REL = OURS / PAPER - 1\n"
            "def show(a, fmt='{:8.4f}'):\n"
            "    print('theta_s  ' + ''.join(f'{n:>9s}' for n in FRAC_NAMES))\n"
            "    for th, row in zip(np.degrees(THETAS), a):\n"
            "        print(f'{th:5.0f}    ' + ''.join(' ' + fmt.format(v) for v in row))\n"
            "print('phjax (eps = control-polygon leg, min-energy branch):'); show(OURS)\n"
            "print('paper:'); show(PAPER)\n"
            "print('relative difference (ours / paper - 1):'); show(REL, '{:+8.1%}')"
        ),
        new_code_cell(
            "import matplotlib.pyplot as plt\n"
            "from matplotlib.figure import Figure\n"
            "fig = Figure(figsize=(9, 3.6), layout='constrained')\n"
            "ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)\n"
            "for i, th in enumerate(np.degrees(THETAS)):\n"
            "    l, = ax1.plot(FRACS, OURS[i], 'o-', ms=3, label=f'{th:.0f} deg')\n"
            "    ax1.plot(FRACS, PAPER[i], 'x--', color=l.get_color(), ms=4)\n"
            "ax1.set(xlabel='eps / d', ylabel='max curvature (1/m)', yscale='log',\n"
            "        title='Table 1: phjax (o, solid) vs paper (x, dashed)')\n"
            "ax1.legend(fontsize=6, title='theta_s', title_fontsize=6)\n"
            "im = ax2.imshow(100 * REL, cmap='RdBu', vmin=-100, vmax=100)\n"
            "for (i, j), v in np.ndenumerate(REL):\n"
            "    ax2.text(j, i, f'{100 * v:+.0f}', ha='center', va='center', fontsize=7)\n"
            "ax2.set(xticks=range(6), xticklabels=FRAC_NAMES, yticks=range(6),\n"
            "        yticklabels=[f'{t:.0f}' for t in np.degrees(THETAS)], xlabel='eps',\n"
            "        ylabel='theta_s (deg)', title='relative difference (%)')\n"
            "fig.colorbar(im, ax=ax2, shrink=0.8)\n"
            "save(fig, 'table1.png')\n"
            "view(fig)"
        ),
        new_markdown_cell(
            "## Hypotheses for the columns d/5 ... 2d/3\n\n"
            "1. **Meaning of eps**: |r'(0)| instead of the leg |p1 - p0| (= |r'(0)|/5).\n"
            "2. **Another branch**: does any of the four interpolants match each cell?\n"
            "3. **Selection by rotation index** (Farouki & Neff) instead of energy.\n"
            "4. **Coarse curvature sampling** (11 samples).\n"
            "5. **The printed equations (3)-(16) taken literally**, and every subset of their "
            "corrections (7 switches, 128 variants, `docs/scripts/paper_equations.py`, plain numpy, "
            "dense sampling), selected by energy or by length.\n"
            "6. **A different eps per column**: is there any tied eps that gives the paper's value?"
        ),
        new_code_cell(
            "th, f = np.meshgrid(THETAS, FRACS, indexing='ij')\n"
            "starts = np.stack([0 * th, 0 * th, th], -1); goal = np.array([600.0, 800.0, 2 * math.pi / 3])\n"
            "metrics = jax.jit(ph.metrics)\n"
            "m_all = metrics(ph.from_poses(starts, goal, f * D, f * D))   # (6, 6, 4)\n"
            "K = np.asarray(m_all.max_curvature)\n"
            "within = lambda a, tol=0.05: int(np.sum(np.abs(a / PAPER - 1) < tol))\n"
            "# 1. eps = |r'(0)|  (leg = eps / 5)\n"
            "m_rp = metrics(ph.select(ph.from_poses(starts, goal, f * D / 5, f * D / 5)))\n"
            "K_rp = np.asarray(m_rp.max_curvature)\n"
            "# 2. best branch per cell\n"
            "best_branch = np.argmin(np.abs(K / PAPER[..., None] - 1), -1)\n"
            "K_best = np.take_along_axis(K, best_branch[..., None], -1)[..., 0]\n"
            "# 3. rotation index selection\n"
            "rot = np.argmin(np.asarray(m_all.rotation_index), -1)\n"
            "K_rot = np.take_along_axis(K, rot[..., None], -1)[..., 0]\n"
            "# 4. coarse sampling: 11 samples of |kappa| on the selected branch\n"
            "sel = ph.select(ph.from_poses(starts, goal, f * D, f * D))\n"
            "K_coarse = np.abs(np.asarray(ph.curvature(sel, np.linspace(0, 1, 11)))).max(-1)\n"
            "H = {\n"
            "    'phjax (leg, min energy)': OURS,\n"
            "    \"1. eps = |r'(0)|\": K_rp,\n"
            "    '2. best of 4 branches per cell': K_best,\n"
            "    '3. min rotation index': K_rot,\n"
            "    '4. 11 curvature samples': K_coarse,\n"
            "}\n"
            "for k, v in H.items():\n"
            "    print(f'{k:34s} cells within 5%: {within(v):2d}/36, within 1%: {within(v, 0.01):2d}/36,'\n"
            "          f' median |rel diff| {np.median(np.abs(v / PAPER - 1)):.1%}')\n"
            "print('rotation index and energy pick the same branch in', int(np.sum(rot == np.asarray(np.argmin(m_all.energy, -1)))), 'of 36 cells')\n"
            "print('best-matching branch per cell:'); print(best_branch)"
        ),
        new_code_cell(
            "sys.path.insert(0, str(ROOT / 'docs' / 'scripts'))\n"
            "import paper_equations as PE\n"
            "samples = 401 if FAST else 2001\n"
            "def lit(fixes, select='energy', scale=1.0):\n"
            "    pts = PE.control_points(starts, goal, scale * f * D, scale * f * D, fixes)\n"
            "    L, Kl, E = PE.measures(pts, samples)\n"
            "    score = np.where(np.isfinite({'energy': E, 'length': L}[select]), {'energy': E, 'length': L}[select], np.inf)\n"
            "    return np.take_along_axis(Kl, np.argmin(score, -1)[..., None], -1)[..., 0]\n"
            "K_printed = lit(PE.PRINTED)\n"
            "print('printed eqs (3)-(16) literally, eps = |Delta|:'); show(K_printed)\n"
            "print('LEG-corrected reference vs phjax, max rel diff:', np.max(np.abs(lit(PE.LEG) / OURS - 1)))\n"
            "variants = []\n"
            "# FAST: the printed set, the two corrected sets and each single correction undone\n"
            "fix_sets = ([PE.PRINTED, PE.LEG, PE.RPRIME] + [PE.LEG - {f} for f in PE.LEG]) if FAST else list(PE.all_fix_sets())\n"
            "for fixes in fix_sets:\n"
            "    for select in (('energy',) if FAST else ('energy', 'length')):\n"
            "        k = lit(fixes, select)\n"
            "        variants.append((within(k), -np.median(np.abs(k / PAPER - 1)), sorted(fixes), select))\n"
            "variants.sort(key=lambda v: (v[0], v[1]), reverse=True)\n"
            "print(f'{len(variants)} variants; the best five (cells within 5%, median |rel diff|):')\n"
            "for v in variants[:5]:\n"
            "    print(f'  {v[0]:2d}/36  {-v[1]:6.1%}  {v[3]:6s} fixes={v[2]}')"
        ),
        new_code_cell(
            "# 6. for each cell, the tied eps (fraction of d) at which the min-energy branch reaches the paper's value\n"
            "fr = np.linspace(0.03, 1.5, 100 if FAST else 600)\n"
            "T2, F2 = np.meshgrid(THETAS, fr, indexing='ij')\n"
            "st2 = np.stack([0 * T2, 0 * T2, T2], -1)\n"
            "k2 = np.asarray(metrics(ph.select(ph.from_poses(st2, goal, F2 * D, F2 * D))).max_curvature)\n"
            "reach = np.zeros((6, 6), bool)\n"
            "for i in range(6):\n"
            "    for j in range(6):\n"
            "        reach[i, j] = np.any(np.diff(np.sign(k2[i] - PAPER[i, j]))[fr[1:] > 0.2] != 0)\n"
            "print('paper value reachable by some tied eps > 0.2 d (min-energy branch):'); print(reach.astype(int))\n"
            "print('minimum over eps of max curvature, per row:', k2.min(-1).round(4), 'at eps/d =', fr[k2.argmin(-1)].round(3))"
        ),
        new_markdown_cell(
            "## Findings (asserted below)\n\n"
            "* Columns d/15 and d/10 (12 cells) agree to about 1 % in every row with eps = leg: the paper "
            "used the leg |p1 - p0|, i.e. eqs (14)-(15) with the factor 5 under the root.\n"
            "* The reading eps = |r'(0)| (as eqs (9), (12) say) matches no column.\n"
            "* The printed equations taken literally do not even interpolate the end pose; of the 128 "
            "combinations of corrections the best is the fully corrected one (it *is* phjax), and no "
            "variant matches more than the d/15 and d/10 columns.\n"
            "* Rotation index and energy pick the same branch; no other branch explains the rest; "
            "coarse sampling can only lower a maximum, while the paper's values are *higher*.\n"
            "* For theta_s = 120 and 150 deg the min-energy curvature falls monotonically for eps > 0.2 d "
            "and never comes back up to the paper's values: those cells are not produced by this curve "
            "family with eps0 = eps1 at all.  The paper's d/5 ... 2d/3 columns therefore come from a "
            "computation the text does not describe (the table is not reproducible from the paper)."
        ),
        new_code_cell(
            "assert np.all(np.abs(REL[:, :2]) < 0.015), REL[:, :2]          # d/15, d/10 within 1.5 %\n"
            "assert within(OURS) <= 14 and within(K_rp) <= 2                  # the rest does not match\n"
            "assert np.array_equal(rot, np.argmin(np.asarray(m_all.energy), -1)) or within(K_rot) <= within(OURS)\n"
            "assert np.max(np.abs(lit(PE.LEG) / OURS - 1)) < 1e-3              # literal-corrected == phjax\n"
            "assert variants[0][0] == within(lit(PE.LEG)) and variants[0][0] <= 14\n"
            "assert within(K_printed) < within(OURS)\n"
            "# the figures of docs/reproduction.md's hypothesis table\n"
            "assert [within(v) for v in H.values()] == [13, 2, 15, 13, 13] and within(K_printed) == 0\n"
            "assert int(np.sum(rot == np.asarray(np.argmin(m_all.energy, -1)))) == 35\n"
            "assert FAST or len(variants) == 256                                # 128 fix sets x 2 selections\n"
            "assert np.all(K_coarse <= OURS * (1 + 1e-9))                     # sampling only lowers\n"
            "assert not reach[4, 2:].any() and not reach[5, 2:].any()\n"
            "print('all checks passed')"
        ),
    ]
    return cells


def nb03():
    cells = [
        new_markdown_cell(
            "# 03 - Fig. 7: max curvature against the initial heading\n\n"
            "theta_s = 0, pi/6, ..., 5pi/6, theta_f = 2pi/3, start (0, 0), goal (600, 800), eps0 x eps1 "
            "from {d/15, d/5, d/3, 2d/3} (16 combinations), min-energy branch; one `phjax.sweep` call."
        ),
        new_code_cell(SETUP + PAPER),
        new_code_cell(
            "E = np.array([1/15, 1/5, 1/3, 2/3]) if not FAST else np.array([1/15, 1/5, 2/3])\n"
            "EN = {1/15: 'd/15', 1/5: 'd/5', 1/3: 'd/3', 2/3: '2d/3'}\n"
            "theta = np.arange(6) * math.pi / 6\n"
            "r = sweep([0.0, 0.0, 0.0], [600.0, 800.0, 2 * math.pi / 3], theta_s=theta, eps0=E, eps1=E,\n"
            "          relative=True, kappa_max=0.02)\n"
            "print(r.axes, r.shape)\n"
            "K = r['max_curvature'][0]            # (theta_s, eps0, eps1)\n"
            "rows = K.reshape(6, -1).T\n"
            "labels = [f'eps0={EN[a]}, eps1={EN[b]}' for a in E for b in E]\n"
            "fig = pc.max_curvature_vs_heading(theta, rows, labels, title='max curvature vs theta_s (theta_f = 120 deg)')\n"
            "fig.axes[0].axhline(0.02, color='k', ls=':', lw=1)\n"
            "save(fig, 'fig7.png')\n"
            "view(fig)\n"
            "feasible = r['feasible'][0]\n"
            "print('feasible (kappa_max = 0.02) combinations per heading:', feasible.reshape(6, -1).sum(-1))"
        ),
        new_code_cell(
            "# eps0 = eps1 lines equal Table 1's columns (computed independently)\n"
            "for j, e in enumerate(E):\n"
            "    c = ph.select(ph.from_poses(np.stack([0 * theta, 0 * theta, theta], -1), [600.0, 800.0, 2 * math.pi / 3], e * D, e * D))\n"
            "    assert np.allclose(K[:, j, j], ph.max_curvature(c), rtol=1e-10)\n"
            "# short tangents: curvature grows with the heading change and breaks kappa_max = 0.02\n"
            "assert np.all(np.diff(K[:, 0, 0]) > 0) and K[0, 0, 0] > 0.02\n"
            "assert abs(K[0, 0, 0] / PAPER[0, 0] - 1) < 0.015\n"
            "# d/5 tangents satisfy the bound at every heading (the paper's 'appropriate interval')\n"
            "i5 = list(E).index(1/5)\n"
            "assert np.all(K[:, i5, i5] < 0.02)\n"
            "print('all checks passed')"
        ),
    ]
    return cells


GENERATED = {"00_quickstart": nb00, "01_ph_curves": nb01, "02_table1": nb02, "03_fig7": nb03}


def build(execute: bool, names=None) -> None:
    import time

    paths = sorted(HERE.glob("[0-9]*.ipynb")) + [HERE / f"{n}.ipynb" for n in GENERATED]
    for path in sorted(set(paths)):
        name = path.stem
        if names and name not in names:
            continue
        if name in GENERATED:
            nb = new_notebook(cells=GENERATED[name]())
            nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
        elif execute:
            nb = nbformat.read(path, as_version=4)
        else:
            continue
        if execute:
            from nbclient import NotebookClient

            t0 = time.perf_counter()
            NotebookClient(nb, timeout=900, kernel_name="python3",
                           resources={"metadata": {"path": str(HERE)}}).execute()
            print(f"executed {name} in {time.perf_counter() - t0:.0f} s")
        nbformat.write(nb, path)
        print("wrote", path, f"{path.stat().st_size / 1e3:.0f} kB")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--execute", action="store_true")
    ap.add_argument("names", nargs="*", help="notebook names (default: all)")
    a = ap.parse_args()
    if a.execute:
        os.environ.pop("PHJAX_FAST", None)
        os.environ.pop("MPLBACKEND", None)  # the kernel's inline backend stores the figures
    build(a.execute, a.names)
