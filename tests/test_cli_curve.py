"""``phjax curve``: JSON and PNG from a config or flags, errors that name the field."""

import json
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

import phjax as P
from phjax.cli import main

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "curve_fig3.toml"


def test_curve_config_writes_json_and_png(tmp_path):
    assert main(["curve", str(CONFIG), "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / "curve.json").read_text())
    assert (tmp_path / "curve.png").stat().st_size > 10_000
    c = P.from_poses(jnp.asarray([0.0, 0.0, np.pi / 6]), jnp.asarray([600.0, 800.0, 2 * np.pi / 3]), 200.0, 200.0)
    m = P.metrics(c)
    assert len(report["branches"]) == 4
    for b, br in enumerate(report["branches"]):
        assert br["length"] == pytest.approx(float(m.length[b]), rel=1e-10)
        assert br["max_curvature"] == pytest.approx(float(m.max_curvature[b]), rel=1e-10)
        assert br["bending_energy"] == pytest.approx(float(m.energy[b]), rel=1e-10)
        assert br["rotation_index"] == pytest.approx(float(m.rotation_index[b]), rel=1e-10)
        np.testing.assert_allclose(br["control_points"], P.control_points(c)[b], rtol=1e-12)
        assert br["feasible"] == (br["max_curvature"] <= 0.02)
    assert report["selected"]["energy"] == int(np.argmin(np.asarray(m.energy)))


def test_curve_flags_equal_config(tmp_path):
    args = ["curve", "--start", "0", "0", "30", "--goal", "600", "800", "120", "--degrees", "--eps", "200", "200"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert main(["curve", str(CONFIG), "--out", str(tmp_path / "b")]) == 0
    a = json.loads((tmp_path / "a" / "curve.json").read_text())["branches"]
    b = json.loads((tmp_path / "b" / "curve.json").read_text())["branches"]
    for x, y in zip(a, b):
        assert x["length"] == pytest.approx(y["length"], rel=1e-12)


@pytest.mark.parametrize(
    "args, field",
    [
        (["--start", "0", "0", "0", "--goal", "1", "1", "0", "--eps", "0", "1"], "eps0"),
        (["--start", "0", "0", "0", "--goal", "0", "0", "1", "--eps", "1", "1"], "start and goal"),
        (["--goal", "1", "1", "0", "--eps", "1", "1"], "start"),
    ],
)
def test_curve_bad_input_names_the_field(args, field, tmp_path, capsys):
    assert main(["curve", *args, "--out", str(tmp_path)]) == 2
    assert field in capsys.readouterr().err


def test_curve_config_unknown_key(tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text('start = [0, 0, 0]\ngoal = [1, 1, 0]\neps0 = 1.0\neps1 = 1.0\nepsilon = 3\n')
    assert main(["curve", str(cfg), "--out", str(tmp_path)]) == 2
    assert "epsilon" in capsys.readouterr().err
