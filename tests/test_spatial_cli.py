"""``phjax plan`` with a 3D config: dispatch, degree keys, errors naming the key; the full run (a
plan compile) is slow."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from phjax.commands import plan3d
from phjax.config import Field, climb_field, parse_config

ROOT = Path(__file__).resolve().parents[1]


def test_3d_configs_are_recognised_and_parsed():
    for name in ("climb3d.toml", "terrain3d.toml"):
        data = plan3d.read_toml(ROOT / "configs" / name)
        assert plan3d.is_3d(data)
        cfg, _ = plan3d.load(ROOT / "configs" / name)
        assert len(cfg["problem"]["start"]) == 5 and cfg["problem"]["climb"][0] < cfg["problem"]["climb"][1]
    assert not plan3d.is_3d(plan3d.read_toml(ROOT / "configs" / "paper_sim1.toml"))
    cfg, _ = plan3d.load(ROOT / "configs" / "climb3d.toml")
    assert cfg["problem"]["goal"][3] == pytest.approx(2.356194490192345)  # 135 degrees
    assert cfg["problem"]["torsion_max"] is None


@pytest.mark.parametrize(
    "problem, match",
    [
        ({"start": [0, 0, 0, 0], "goal": [1, 0, 0, 0, 0]}, "problem.start"),
        ({"start": [0, 0, 0, 0, 0], "goal": [1, 0, 0, 0, 0], "climb_deg": [10, -10]}, "problem.climb"),
        ({"start": [0, 0, 0, 0, 0], "goal": [1, 0, 0, 0, 0], "kappa_max": -1.0}, "problem.kappa_max"),
        ({"start_deg": [0, 0, 0, 0, 0], "start": [0, 0, 0, 0, 0], "goal": [1, 0, 0, 0, 0]}, "either"),
    ],
)
def test_bad_3d_config_names_the_key(tmp_path, problem, match):
    lines = ["[problem]"] + [f"{k} = {v}" for k, v in problem.items()]
    path = tmp_path / "bad.toml"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=match):
        plan3d.load(path)


def test_3d_pose_and_angle_fields_convert_degrees_and_name_the_key():
    schema = {"p": {"start": Field("pose3d"), "starts": Field("poses3d", None), "climb": Field("angles", None)}}
    cfg = parse_config({"p": {"start_deg": [1, 2, 3, 90, -45], "starts_deg": [[0, 0, 5, 180, 10]],
                              "climb_deg": [-30, 60]}}, schema)["p"]  # fmt: skip
    assert cfg["start"] == pytest.approx([1, 2, 3, math.pi / 2, -math.pi / 4])
    assert cfg["starts"] == [pytest.approx([0, 0, 5, math.pi, math.radians(10)])]
    assert cfg["climb"] == pytest.approx([-math.pi / 6, math.pi / 3])
    for data, match in [({"start": [0, 0, 0, 0]}, r"p\.start must have 5 numbers, got 4"),
                        ({"start": [0, 0, 0, 0, 0], "starts": [[0, 0, 0]]}, r"p\.starts\[0\] must have 5 numbers"),
                        ({"start_deg": [0, 0, math.nan, 0, 0]}, r"p\.start_deg must be finite"),
                        ({"start": [0, 0, 0, 0, 0], "starts": []}, "x, y, z, heading, flight_path_angle")]:  # fmt: skip
        with pytest.raises(ValueError, match=match):
            parse_config({"p": data}, schema)
    checked = {"climb": climb_field(None)}
    with pytest.raises(ValueError, match=r"climb_deg must be \[gamma_min, gamma_max\].*got \[10, -10\]"):
        parse_config({"climb_deg": [10, -10]}, checked)  # named as written, in degrees


@pytest.mark.slow
def test_phjax_plan_climb3d_writes_result_and_figures(tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "phjax", "plan", str(ROOT / "configs" / "climb3d.toml"), "--out", str(out),
           "--n-gen", "4"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    r = json.loads((out / "result.json").read_text())["result"]
    assert set(r) >= {"eps", "phi", "J", "max_curvature", "max_torsion", "climb_range", "feasible"}
    assert len(r["control_points"]) == 6 and len(r["control_points"][0]) == 3
    for name in ("path3d.png", "profiles.png"):
        assert (out / name).stat().st_size > 10_000


def test_fleet3d_config_is_recognised_and_parsed():
    from phjax.commands import fleet

    assert fleet.is_3d(fleet.read_toml(ROOT / "configs" / "fleet3d.toml"))
    assert not fleet.is_3d(fleet.read_toml(ROOT / "configs" / "fleet_converge3.toml"))
    f = fleet.load(ROOT / "configs" / "fleet3d.toml")["fleet"]
    assert [len(p) for p in f["starts"] + f["goals"]] == [5] * 6
    assert f["starts"][1][3] == pytest.approx(math.pi / 2) and f["climb"] == pytest.approx([-0.13962634, 0.13962634])
    assert "climb" not in fleet.load(ROOT / "configs" / "fleet_converge3.toml")["fleet"]


@pytest.mark.slow
def test_phjax_fleet_fleet3d_writes_json_and_figure(tmp_path):
    text = (ROOT / "configs" / "fleet3d.toml").read_text().replace("n_gen = 20", "n_gen = 3")
    cfg, out = tmp_path / "fleet3d.toml", tmp_path / "out"
    cfg.write_text(text)
    proc = subprocess.run([sys.executable, "-m", "phjax", "fleet", str(cfg), "--out", str(out)], capture_output=True,
                          text=True, cwd=ROOT)  # fmt: skip
    assert proc.returncode in (0, 1), proc.stderr
    assert proc.stdout.startswith("3D fleet of 3 (simultaneous): ")
    data = json.loads((out / "fleet.json").read_text())
    assert data["dimension"] == 3 and data["climb_deg"] == [-8.0, 8.0]
    u = data["uavs"][0]
    assert set(u["samples"]) == {"t_s", "x_m", "y_m", "z_m"} and len(u["phi"]) == 2
    assert u["samples"]["z_m"][0] == pytest.approx(100.0) and u["samples"]["z_m"][-1] == pytest.approx(130.0, abs=1e-3)
    assert (out / "fleet.png").stat().st_size > 10_000 and not (out / "fleet.gif").exists()


def test_sweep3d_config_gives_the_spatial_sweep_arguments():
    from phjax.commands import sweep

    data = sweep.read_toml(ROOT / "configs" / "sweep3d.toml")
    assert sweep.is_3d(data) and not sweep.is_3d(sweep.read_toml(ROOT / "configs" / "sweep_table1.toml"))
    kw, want_csv = sweep.config_to_kwargs(data)
    assert want_csv and len(kw["start"]) == 5 and kw["goal"][3] == pytest.approx(math.radians(135))
    assert kw["gamma_min"] == pytest.approx(math.radians(-5)) and kw["gamma_max"] == pytest.approx(math.radians(18))
    assert kw["phi0"] == 0.0 and len(kw["phi2"]) == 13 and kw["phi2"][-1] == pytest.approx(math.pi / 2)
    assert len(kw["eps"]) == 10 and kw["relative"]
    with pytest.raises(ValueError, match=r"unknown key 'grid\.phi0'"):  # a planar sweep has no spatial axes
        sweep.config_to_kwargs({"problem": {"start": [0, 0, 0], "goal": [1, 1, 0]}, "grid": {"eps": 0.1, "phi0": 0}})
    with pytest.raises(ValueError, match="give either problem.climb or grid.gamma_max"):
        sweep.config_to_kwargs({**data, "grid": {**data["grid"], "gamma_max_deg": 10.0}})
    with pytest.raises(ValueError, match='a 3D sweep evaluates metrics'):
        sweep.config_to_kwargs({**data, "run": {"point": "plan"}})


@pytest.mark.slow
def test_phjax_sweep_sweep3d_writes_csv_and_figure(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "phjax", "sweep", str(ROOT / "configs" / "sweep3d.toml"), "--out",
                           str(out), "--no-progress"], capture_output=True, text=True, cwd=ROOT)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "sweep: 130 points, axes {'problem': 1, 'eps': 10, 'phi2': 13}" in proc.stdout
    header = (out / "sweep.csv").read_text().splitlines()[0].split(",")
    assert {"start_z", "goal_gamma", "phi2", "max_torsion", "climb_max", "feasible"} <= set(header)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_points"] == 130 and 0 < summary["n_feasible"] < 130
    assert (out / "sweep.png").stat().st_size > 10_000
