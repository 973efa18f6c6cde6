"""Issue 19 item 5: every bad input is a ValueError naming the field, raised before compilation."""

import math
import re
from pathlib import Path

import numpy as np
import pytest

import phjax
from phjax import cli
from phjax.obstacles import obstacle

S, G = [0.0, 0.0, 0.5236], [200.0, 500.0, 3.927]
OB = obstacle([150.0, 250.0], 10.0, [0.0, 0.0])


def _tiny():
    import jax.numpy as jnp

    return float(np.finfo(jnp.result_type(float)).tiny)


CONFIGS = Path(__file__).resolve().parents[1] / "configs"

API = {
    "sweep kappa_max -1": (lambda: phjax.sweep(S, G, eps=0.1, relative=True, kappa_max=-1), "kappa_max"),
    "sweep kappa_max nan": (lambda: phjax.sweep(S, G, eps=0.1, relative=True, kappa_max=math.nan), "kappa_max"),
    "sweep kappa_max 0": (lambda: phjax.sweep(S, G, eps=0.1, relative=True, kappa_max=0), "kappa_max"),
    "sweep lambda1 -1": (lambda: phjax.sweep(S, G, eps=0.1, relative=True, lambda1=-1), "lambda1"),
    "sweep lambda2 axis": (lambda: phjax.sweep(S, G, eps=0.1, relative=True, lambda2=[1, -1]), "lambda2"),
    "sweep dtype": (lambda: phjax.sweep(S, G, eps=0.1, dtype="foo"), "dtype"),
    "sweep empty": (lambda: phjax.sweep(np.zeros((0, 3)), np.zeros((0, 3)), eps=0.1), "start"),
    "replan statics nan": (lambda: phjax.replan(S, G, OB, statics=([[math.nan, 0]], [1.0])), "statics.centers"),
    "replan statics lengths": (lambda: phjax.replan(S, G, OB, statics=([[50, 0], [60, 0]], [1.0, 2.0, 3.0])),
                               "statics.radii.*\\(2,\\).*\\(3,\\)"),
    "replan key": (lambda: phjax.replan(S, G, OB, key="abc"), "key"),
    "replan kappa_max str": (lambda: phjax.replan(S, G, OB, kappa_max="0.02"), "kappa_max"),
    "replan speed list": (lambda: phjax.replan(S, G, OB, speed=[50, 60]), "speed"),
    "replan nominal": (lambda: phjax.replan(S, G, OB, nominal="x"), "nominal"),
    "from_poses eps0 underflow": (lambda: phjax.from_poses(S, G, _tiny() / 10, 1.0), "eps0 = .* underflows"),
    "from_poses eps shape": (lambda: phjax.from_poses(np.zeros((5, 3)), np.ones((5, 3)), np.ones(3), 1.0),
                             "eps0 \\(3,\\)"),
    "plan batch shapes": (lambda: phjax.plan(np.zeros((2, 3)), np.ones((3, 3))), "start \\(2,\\).*goal \\(3,\\)"),
    "plan key": (lambda: phjax.plan(S, G, key="abc"), "key"),
    "plan_fleet key": (lambda: phjax.plan_fleet([S], [G], key="abc"), "key"),
    "plan_fleet obstacle lengths": (lambda: phjax.plan_fleet([S], [G], obstacles=([[50, 0], [60, 0]], [1.0, 2, 3])),
                                    "obstacles.radii.*\\(2,\\).*\\(3,\\)"),
    "start overflows float32": (lambda: phjax.sweep([1e300, 0.0, 0.0], G, eps=0.1, dtype="float32"),
                                "start\\[0\\] = 1e\\+300 does not fit in float32"),
}


@pytest.fixture
def no_compile(monkeypatch):
    """Any compiled work reached is a failure: the checks must come first."""
    import phjax.fleet as F
    import phjax.planner as P
    import phjax.replanning as R
    import phjax.sweeps as SW
    from phjax import ph

    def reached(*a, **k):
        raise AssertionError("reached compiled work before the boundary check")

    for mod, name in ((P, "_plan_batch"), (R, "replan_at"), (F, "_plan"), (SW, "_chunk"), (ph, "_from_poses")):
        monkeypatch.setattr(mod, name, reached)


@pytest.mark.parametrize("case", list(API))
def test_api_bad_input_names_field(case, no_compile):
    fn, pattern = API[case]
    with pytest.raises(ValueError, match=pattern):
        fn()


def _sweep_toml(grid: str) -> str:
    return f'[problem]\nstart = [0, 0, 0]\ngoal = [600, 800, 2.0]\n[grid]\nrelative = true\n{grid}\n'


def _edit(name: str, old: str, new: str) -> str:
    text = (CONFIGS / name).read_text()
    out, n = re.subn(old, new, text, count=1, flags=re.M)
    assert n == 1, old
    return out


CLI = {
    "sweep kappa_max": ("sweep", _sweep_toml("eps = [0.1, 0.2]\nkappa_max = -0.02"), [], "kappa_max"),
    "sweep huge range": ("sweep", _sweep_toml("eps_range = [0.1, 0.2, 1000000000000]"), [], "grid.eps_range"),
    "sweep huge grid": ("sweep", _sweep_toml("eps_range = [0.1, 0.2, 1000000]\ntheta_s_range = [0, 1, 1000]"), [],
                        "10000000"),
    "plan seed overflow": ("plan", _edit("paper_sim1.toml", r"^seed = 0", "seed = 1180591620717411303424"), [],
                           "seed"),
    "plan seed uint32": ("plan", _edit("paper_sim1.toml", r"^seed = 0", "seed = 4294967296"), [], "seed"),
    "plan --seed": ("plan", (CONFIGS / "paper_sim1.toml").read_text(), ["--seed", "-1"], "--seed"),
    "plan start 1e300": ("plan", _edit("paper_sim1.toml", r"^start_deg = .*", "start = [1e300, 0.0, 0.5]"), [],
                         r"start\[0\] = 1e\+300 does not fit in float32"),
    "replan study.kappa_max": ("replan", _edit("paper_sim2.toml", r"^kappa_max = \[.*", "kappa_max = [-0.01]"), [],
                               "study.kappa_max"),
    "replan seed": ("replan", _edit("paper_sim2.toml", r"^seed = 0", "seed = 1180591620717411303424"), [], "seed"),
    "fleet seed": ("fleet", _edit("fleet_converge3.toml", r"^seed = 0", "seed = 1180591620717411303424"), [],
                   "seed"),
    "out is a file": ("sweep", _sweep_toml("eps = 0.1"), ["--out", "{file}"], "--out"),
    "out under a file": ("plan", (CONFIGS / "paper_sim1.toml").read_text(), ["--out", "{file}/sub"], "--out"),
    "config is a directory": ("curve", None, ["{dir}"], "is a directory"),
}


@pytest.mark.parametrize("case", list(CLI))
def test_cli_bad_input_exits_2_one_line(case, tmp_path, capsys, no_compile):
    command, text, extra, pattern = CLI[case]
    afile = tmp_path / "afile"
    afile.write_text("")
    cfg = tmp_path / "c.toml"
    if text is not None:
        cfg.write_text(text)
    extra = [a.format(file=afile, dir=tmp_path) for a in extra]
    argv = [command]
    if "{dir}" not in " ".join(CLI[case][2]):
        argv.append(str(cfg))
    argv += extra
    if "--out" not in extra:
        argv += ["--out", str(tmp_path / "out")]
    if case == "plan start 1e300":  # the float32 default of the CLI (the test session runs in x64)
        import jax

        with jax.enable_x64(False):
            assert cli.main(["--no-cache", *argv]) == 2
    else:
        assert cli.main(["--no-cache", *argv]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "error:" in line or "Traceback" in line]
    assert len(err) == 1, err
    assert re.search(pattern, err[0]), err[0]
    assert f"phjax {command}: " in err[0] and "error: " in err[0]
