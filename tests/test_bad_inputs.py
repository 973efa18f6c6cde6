"""Issue 19 item 5: every bad input is a ValueError naming the field, raised before compilation."""

import math
import re
from pathlib import Path

import jax
import numpy as np
import pytest

import phjax
from phjax import cli
from phjax.export import build_mission, write_mission
from phjax.obstacles import obstacle

S, G = [0.0, 0.0, 0.5236], [200.0, 500.0, 3.927]
OB = obstacle([150.0, 250.0], 10.0, [0.0, 0.0])
OB_PAIR = obstacle([[150.0, 250.0], [10.0, 400.0]], [10.0, 5.0])  # made here: building one is traced work
OB_SETS = obstacle(np.full((3, 1, 2), 50.0), np.ones((3, 1)))


def _tiny():
    import jax.numpy as jnp

    return float(np.finfo(jnp.result_type(float)).tiny)


CONFIGS = Path(__file__).resolve().parents[1] / "configs"
HOME = (47.0, 8.0, 400.0)


#: key arrays made at import: a key made inside a case would be traced work of its own
KEYS = {n: jax.random.split(jax.random.key(0), n) for n in (2, 3)}
KEY = jax.random.key(1)


def _keys(n):
    return KEYS[n]


def _curve(batch=()):
    """A PH quintic of host arrays (no compiled work), straight from (0, 0) along x."""
    from phjax.ph import PHQuintic

    z = np.zeros(batch + (2,))
    one = np.broadcast_to(np.array([1.0, 0.0]), batch + (2,))
    return PHQuintic(z, one, one, one, np.ones(batch, bool))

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
    # the neighbouring entry points: NaN, shapes that do not broadcast, types, keys, empty input
    "obstacle lengths": (lambda: obstacle([[50, 0], [60, 0]], [1.0, 2.0, 3.0]),
                         "obstacle.center \\(2,\\).*obstacle.radius \\(3,\\)"),
    "plan seed 2**32": (lambda: phjax.plan(S, G, seed=2**32), "seed must be in \\[0, 2\\*\\*32 - 1\\].*4294967296"),
    "plan seed -1": (lambda: phjax.plan(S, G, seed=-1), "seed must be in"),
    "replan seed 2**70": (lambda: phjax.replan(S, G, OB, seed=2**70), "seed must be in"),
    "plan_fleet key batch": (lambda: phjax.plan_fleet([S], [G], key=_keys(2)), "key must be one PRNG key.*\\(2,\\)"),
    "plan_fleet raw key batch": (lambda: phjax.plan_fleet([S], [G], key=np.zeros((5, 2), np.uint32)),
                                 "key must be one PRNG key.*\\(5,\\)"),
    "replan key batch": (lambda: phjax.replan(S, G, OB, key=_keys(3)), "key must be one PRNG key"),
    "plan key int32 pair": (lambda: phjax.plan(S, G, key=np.array([0, 1], np.int32)), "key must be a JAX PRNG key"),
    "plan key float": (lambda: phjax.plan(S, G, key=1.5), "key must be a JAX PRNG key"),
    "plan empty batch": (lambda: phjax.plan(np.zeros((0, 3)), np.ones((0, 3))), "at least one problem.*start \\(0,\\)"),
    "plan kappa_max shape": (lambda: phjax.plan(np.zeros((2, 3)), np.ones((2, 3)), kappa_max=[0.1, 0.2, 0.3]),
                             "start \\(2,\\).*kappa_max \\(3,\\)"),
    "plan kappa_max inf": (lambda: phjax.plan(S, G, kappa_max=math.inf), "kappa_max must be positive and finite"),
    "plan lam2 nan": (lambda: phjax.plan(S, G, lam2=math.nan), "lam2"),
    "plan bounds str": (lambda: phjax.plan(S, G, bounds=("a", 0.5)), "bounds must be two numbers"),
    "plan bounds three": (lambda: phjax.plan(S, G, bounds=(0.1, 0.5, 0.7)), "bounds must be two numbers"),
    "plan params field str": (lambda: phjax.plan(S, G, params=phjax.EDAParams(sigma="x")), "params.sigma"),
    "plan params not params": (lambda: phjax.plan(S, G, params=3), "params must be an EDAParams"),
    "plan obstacle batch": (lambda: phjax.plan(np.zeros((2, 3)), np.ones((2, 3)),
                                               obstacles=OB_SETS),
                            "start \\(2,\\).*obstacles.center \\(3,\\)"),
    "plan obstacle nan": (lambda: phjax.plan(S, G, obstacles=OB._replace(center=np.array([math.nan, 0.0]))),
                          "obstacles.center must be finite"),
    "plan clearance nan": (lambda: phjax.plan(S, G, obstacles=OB, clearance=math.nan), "clearance"),
    "plan constraint": (lambda: phjax.plan(S, G, constraint=3), "constraint must be None or a callable"),
    "plan vaccine str": (lambda: phjax.plan(S, G, vaccine="no"), "vaccine must be True or False, got 'no'"),
    "replan statics not a pair": (lambda: phjax.replan(S, G, OB, statics=[[50, 0]]), "statics must be a"),
    "replan statics triple": (lambda: phjax.replan(S, G, OB, statics=([[50, 0]], [1.0], 3)), "statics must be a"),
    "replan statics radius nan": (lambda: phjax.replan(S, G, OB, statics=([[50, 0]], [math.nan])), "statics.radii"),
    "replan statics obstacle nan": (lambda: phjax.replan(S, G, OB, statics=obstacle([50, 0], 1.0)._replace(
        center=np.array([math.inf, 0.0]))), "statics.center must be finite"),  # fmt: skip
    "replan obstacle radius nan": (lambda: phjax.replan(S, G, OB._replace(radius=np.array(math.nan))),
                                   "obstacle.radius"),
    "replan obstacle velocity inf": (lambda: phjax.replan(S, G, OB._replace(velocity=np.array([math.inf, 0.0]))),
                                     "obstacle.velocity must be finite"),
    "replan obstacle batch": (lambda: phjax.replan(S, G, OB_PAIR),
                              "single obstacle: obstacle.center must have shape \\(2,\\), got \\(2, 2\\)"),
    "replan nominal batch": (lambda: phjax.replan(S, G, OB, nominal=_curve((2,))), "nominal.*batch shape \\(2,\\)"),
    "replan n_pop str": (lambda: phjax.replan(S, G, OB, n_pop="10"), "n_pop"),
    "replan n_gen 0": (lambda: phjax.replan(S, G, OB, n_gen=0), "n_gen"),
    "replan stall -1": (lambda: phjax.replan(S, G, OB, stall=-1), "stall"),
    "replan start is goal": (lambda: phjax.replan(S, S, OB), "start and goal positions must differ"),
    "plan_fleet obstacle list batched": (lambda: phjax.plan_fleet([S], [G], obstacles=[OB_PAIR]),
                                         "obstacles\\[0\\] must be one circle"),
    "plan_fleet obstacle list nan": (lambda: phjax.plan_fleet([S], [G], obstacles=[OB._replace(radius=np.array(
        math.nan))]), "obstacles.radii"),  # fmt: skip
    "plan_fleet eda_params dict": (lambda: phjax.plan_fleet([S], [G], eda_params={"sigma": 1.0}), "eda_params"),
    "plan_fleet eda_params str": (lambda: phjax.plan_fleet([S], [G], eda_params=phjax.EDAParams(mu="x")),
                                  "eda_params.mu"),
    "plan_fleet starts nan": (lambda: phjax.plan_fleet([[math.nan, 0, 0]], [G]), "starts must be finite"),
    "plan_fleet v_max inf": (lambda: phjax.plan_fleet([S], [G], v_max=math.inf), "v_max"),
    "sweep relative str": (lambda: phjax.sweep(S, G, eps=0.1, relative="yes"), "relative must be True or False"),
    "sweep theta_f inf": (lambda: phjax.sweep(S, G, eps=0.1, theta_f=[0.0, math.inf]), "theta_f must be finite"),
    "sweep eps str": (lambda: phjax.sweep(S, G, eps="0.1"), "eps must be numeric"),
    "sweep pose shapes": (lambda: phjax.sweep(np.zeros((3, 3)), np.ones((2, 3)), eps=0.1),
                          "start and goal must broadcast"),
    "build_mission altitude str": (lambda: build_mission(_curve(), HOME, "50"), "altitude must be a number, got '50'"),
    "build_mission speed bool": (lambda: build_mission(_curve(), HOME, speed=True), "speed must be a number, got True"),
    "build_mission spacing nan": (lambda: build_mission(_curve(), HOME, spacing=math.nan), "spacing"),
    "build_mission chord_tolerance": (lambda: build_mission(_curve(), HOME, chord_tolerance=-1), "chord_tolerance"),
    "build_mission firmware str": (lambda: build_mission(_curve(), HOME, firmware_type="px4"), "firmware_type"),
    "build_mission home nan": (lambda: build_mission(_curve(), (math.nan, 8.0, 400.0)), "home latitude"),
    "write_mission out_dir file": (lambda: write_mission(_curve(), __file__, HOME), "out_dir .* existing file"),
    "write_mission stem": (lambda: write_mission(_curve(), "/nonexistent", HOME, stem="a/b"), "stem must be a plain"),
}
#: Cases whose checks are in phjax/ph.py (they convert with jnp.asarray first: a tiny program).
TRACES = {"from_poses eps0 underflow", "from_poses eps shape"}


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

    for mod, name in ((P, "_plan_batch"), (R, "replan_at"), (F, "_plan"), (SW, "_chunk"), (ph, "_from_poses"),
                      (ph, "_hermite"), (ph, "arc_length"), (ph, "max_curvature")):  # fmt: skip
        monkeypatch.setattr(mod, name, reached)


TRACED = []


def _on_event(name, secs, **kwargs):
    if name == "/jax/core/compile/jaxpr_trace_duration":
        TRACED.append(secs)


@pytest.fixture(scope="module")
def tracing():
    """The number of JAX traces so far (each compiled program, however small, is traced first)."""
    jax.monitoring.register_event_duration_secs_listener(_on_event)
    yield lambda: len(TRACED)
    jax.monitoring.unregister_event_duration_listener(_on_event)


@pytest.mark.parametrize("case", list(API))
def test_api_bad_input_names_field(case, no_compile, tracing):
    fn, pattern = API[case]
    before = tracing()
    with pytest.raises(ValueError, match=pattern):
        fn()
    if case not in TRACES:  # refused on host values: nothing traced, nothing compiled
        assert tracing() == before


def test_replan_nan_statics_refused_at_once(tracing):
    """F5: NaN static obstacles are refused before the nominal plan (which compiles for minutes)."""
    import time

    before, t0 = tracing(), time.perf_counter()
    with pytest.raises(ValueError, match=r"statics.centers must be finite, got \[\[nan"):
        phjax.replan(S, G, OB, statics=([[math.nan, 0]], [1.0]))
    assert tracing() == before and time.perf_counter() - t0 < 1.0


GOOD_KEYS = {
    "seed": lambda: {"seed": 3},
    "numpy seed": lambda: {"seed": np.uint32(2**32 - 1)},
    "typed key": lambda: {"key": KEY},
    "raw key": lambda: {"key": np.array([0, 7], np.uint32)},
}


@pytest.mark.parametrize("entry", ["plan", "replan", "plan_fleet"])
@pytest.mark.parametrize("form", list(GOOD_KEYS))
def test_key_forms_accepted(entry, form, no_compile):
    """An int seed, a typed key and raw uint32 key data pass the checks (and reach the work)."""
    call = {"plan": lambda **k: phjax.plan(S, G, **k), "replan": lambda **k: phjax.replan(S, G, OB, **k),
            "plan_fleet": lambda **k: phjax.plan_fleet([S], [G], **k)}[entry]  # fmt: skip
    with pytest.raises(AssertionError, match="reached compiled work"):
        call(**GOOD_KEYS[form]())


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
    "fleet3d pose length": ("fleet", _edit("fleet3d.toml", r"\[\[-300\.0, 0\.0, 100\.0, 0\.0, 0\.0\]",
                                           "[[-300.0, 0.0, 100.0, 0.0]"), [],
                            r"fleet\.starts_deg\[0\] must have 5 numbers, got 4"),
    "fleet3d goal nan": ("fleet", _edit("fleet3d.toml", r"\[\[300\.0, 40\.0, 130\.0", "[[300.0, 40.0, nan"), [],
                         r"fleet\.goals_deg\[0\] must be finite, got \[300\.0, 40\.0, nan"),
    "fleet3d climb order": ("fleet", _edit("fleet3d.toml", r"^climb_deg = .*", "climb_deg = [8.0, -8.0]"), [],
                            r"fleet\.climb_deg must be \[gamma_min, gamma_max\].*got \[8\.0, -8\.0\]"),
    "fleet3d pose outside climb": ("fleet", _edit("fleet3d.toml", r"^climb_deg = .*", "climb_deg = [1.0, 8.0]"), [],
                                   r"fleet\.starts_deg\[0\] has a flight-path angle outside fleet\.climb"),
    "fleet3d obstacles": ("fleet", (CONFIGS / "fleet3d.toml").read_text() + "[obstacles]\ncenters = [[0.0, 0.0]]\n"
                          "radii = [5.0]\n", [], "a 3D fleet has no obstacles"),
    "sweep3d pose length": ("sweep", _edit("sweep3d.toml", r"^goal_deg = .*", "goal_deg = [450, 350, 220, 135]"),
                            [], r"problem\.goal_deg must have 5 numbers, got 4"),
    "sweep3d start nan": ("sweep", _edit("sweep3d.toml", r"^start_deg = .*", "start_deg = [0.0, nan, 100.0, 0.0, 0.0]"),
                          [], r"problem\.start_deg must be finite, got \[0\.0, nan"),
    "sweep3d climb order": ("sweep", _edit("sweep3d.toml", r"^climb_deg = .*", "climb_deg = [18.0, -5.0]"), [],
                            r"problem\.climb_deg must be \[gamma_min, gamma_max\].*got \[18\.0, -5\.0\]"),
    "sweep3d gamma axes": ("sweep", _edit("sweep3d.toml", r"^climb_deg = .*", "[grid]\ngamma_min_deg = [0, 10]\n"
                                          "gamma_max_deg = [5, 20]").replace("[grid]\neps_range", "eps_range"), [],
                           r"grid\.gamma_min_deg must lie below grid\.gamma_max_deg.* = 10 >= .* = 5"),
    "sweep3d gamma_f": ("sweep", _edit("sweep3d.toml", r"^phi0_deg = .*", "gamma_f_deg = [0, 95]"), [],
                        r"grid\.gamma_f_deg must be within \[-90, 90\] deg, got 95"),
    "out is a file": ("sweep", _sweep_toml("eps = 0.1"), ["--out", "{file}"], "--out"),
    "out under a file": ("plan", (CONFIGS / "paper_sim1.toml").read_text(), ["--out", "{file}/sub"], "--out"),
    "config is a directory": ("curve", None, ["{dir}"], "is a directory"),
    "out not creatable": ("sweep", _sweep_toml("eps = 0.1"), ["--out", "/proc/phjax-out"],
                          "--out .* cannot be created"),
    "plan --export-altitude": ("plan", (CONFIGS / "paper_sim1.toml").read_text(),
                               ["--export-home", "47,8,400", "--export-altitude", "-1"], "altitude must be > 0"),
    "plan --chord-tolerance": ("plan", (CONFIGS / "paper_sim1.toml").read_text(),
                               ["--export-home", "47,8,400", "--chord-tolerance", "nan"], "chord_tolerance"),
    "plan --takeoff-altitude": ("plan", (CONFIGS / "paper_sim1.toml").read_text(),
                                ["--export-home", "47,8,400", "--takeoff-altitude", "80"], "takeoff_altitude"),
    "curve --kappa-max": ("curve", None, ["--start", "0", "0", "0", "--goal", "1", "1", "0", "--eps", "1", "1",
                                          "--kappa-max", "-1"], "--kappa-max"),  # fmt: skip
}


@pytest.mark.parametrize("case", list(CLI))
def test_cli_bad_input_exits_2_one_line(case, tmp_path, capsys, no_compile):
    command, text, extra, pattern = CLI[case]
    if "/proc/" in " ".join(extra) and not Path("/proc/self").exists():
        pytest.skip("needs /proc")
    afile = tmp_path / "afile"
    afile.write_text("")
    cfg = tmp_path / "c.toml"
    if text is not None:
        cfg.write_text(text)
    extra = [a.format(file=afile, dir=tmp_path) for a in extra]
    argv = [command]
    if text is not None:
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


@pytest.mark.parametrize("name", ["control_points", "arc_length", "max_curvature", "bending_energy", "rotation_index",
                                  "metrics", "evaluate", "curvature", "speed", "param_at_length"])
@pytest.mark.parametrize("bad", ["abc", [1.0, 2.0], None])
def test_curve_measures_name_a_curve_that_is_not_one(name, bad):
    from phjax import ph

    fn = getattr(ph, name)
    args = (0.5,) if name in ("evaluate", "curvature", "speed", "param_at_length") else ()
    with pytest.raises(ValueError, match=r"c must be a phjax\.PHQuintic .*got (str|list|NoneType)"):
        fn(bad, *args)
