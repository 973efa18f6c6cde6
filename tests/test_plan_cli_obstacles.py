"""``phjax plan`` with an ``[obstacles]`` table: the table (phjax/commands/_obstacles.py, shared
with ``phjax sweep``) parsed into phjax.plan's ``obstacles``/``clearance``/``speed``, bad keys named
on one line with exit 2 before any compiled work, 3D configs refused, and one small run of the
CLI whose result.json records the obstacles and a clearance >= the configured one."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from phjax import cli
from phjax.commands import plan as cmd

ROOT = Path(__file__).resolve().parents[1]
HEAD = """[problem]
start_deg = [0.0, 0.0, 30.0]
goal_deg = [200.0, 500.0, 225.0]
"""


def _config(tmp_path, obstacles: str, head: str = HEAD, extra: str = "") -> Path:
    path = tmp_path / "c.toml"
    path.write_text(head + "\n[obstacles]\n" + obstacles + "\n" + extra)
    return path


def test_the_plan_obstacle_config_parses():
    cfg, _ = cmd.load(str(ROOT / "configs" / "plan_obstacle.toml"))
    kw = cfg["obstacles"]
    np.testing.assert_array_equal(kw["obstacles"].center, [[290.0, 325.0]])
    np.testing.assert_array_equal(kw["obstacles"].radius, [25.0])
    np.testing.assert_array_equal(kw["obstacles"].velocity, [[0.0, 0.0]])
    assert kw["clearance"] == 5.0 and "speed" not in kw
    assert cmd.load(None)[0]["obstacles"] is None  # the embedded default has none
    assert cmd.load(str(ROOT / "configs" / "paper_sim1.toml"))[0]["obstacles"] is None


def test_several_and_moving_obstacles_parse(tmp_path):
    path = _config(tmp_path, "centers = [[100, 200], [50, 60]]\nradius = 20\nvelocities = [[1, 0], [0, 0]]\n"
                             "clearance = 4.0\nspeed = 18.0")  # fmt: skip
    kw = cmd.load(str(path))[0]["obstacles"]
    np.testing.assert_array_equal(kw["obstacles"].radius, [20.0, 20.0])
    np.testing.assert_array_equal(kw["obstacles"].velocity, [[1.0, 0.0], [0.0, 0.0]])
    assert kw["clearance"] == 4.0 and kw["speed"] == 18.0


@pytest.mark.parametrize(
    "obstacles, match",
    [
        ("center = [1, 2]\nradius = -1", r"obstacles\.radius must be >= 0, got -1$"),
        ("radius = 20", r"the \[obstacles\] table needs obstacles\.center or obstacles\.centers"),
        ("center = [1, 2]", r"needs obstacles\.radius or obstacles\.radii"),
        ("center = [1, 2]\ncenters = [[1, 2]]\nradius = 1", r"give either obstacles\.center or obstacles\.centers"),
        ("center = [1, 2, 3]\nradius = 1", r"obstacles\.center must have 2 numbers, got 3"),
        ("centers = [[1, 2], [3]]\nradius = 1", r"obstacles\.centers\[1\] must have 2 numbers"),
        ("centers = [[1, 2], [3, 4]]\nradii = [1, 2, 3]", r"obstacles\.radii must have one entry per centre \(2\)"),
        ("center = [1, 2]\nradius = 1\nvelocity = [3, 0]", r"obstacles\.speed .* is required when an obstacle moves"),
        ("center = [1, 2]\nradius = 1\nspeed = 0", r"obstacles\.speed must be positive, got 0"),
        ("center = [1, 2]\nradius = 1\nclearance = -5", r"obstacles\.clearance must be >= 0, got -5"),
        ("center = [1, 2]\nradius = 1\nsize = 3", r"unknown key 'obstacles\.size'"),
        ("center = [1, 2]\nradius = 'big'", r"obstacles\.radius must be a finite number"),
    ],
)
def test_bad_obstacle_table_exits_2_on_one_line_naming_the_key(tmp_path, capsys, monkeypatch, obstacles, match):
    import phjax.planner as P

    monkeypatch.setattr(P, "_plan_batch", lambda *a, **k: pytest.fail("planned before the config check"))
    path = _config(tmp_path, obstacles)
    assert cli.main(["--no-cache", "plan", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    assert err[0].startswith("phjax plan: error: ")
    assert re.search(match, err[0]), err[0]


def test_3d_plan_with_obstacles_is_refused(tmp_path, capsys):
    head = "[problem]\nstart = [0, 0, 0, 0, 0]\ngoal = [100, 100, 10, 0, 0]\nclimb_deg = [-20, 20]\n"
    path = _config(tmp_path, "center = [1, 2]\nradius = 1", head=head)
    assert cli.main(["--no-cache", "plan", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["phjax plan: error: the [obstacles] table holds circles in the plane; a 3D plan has none"]


def test_cli_plan_around_a_static_and_a_moving_circle(tmp_path, capsys):
    """A small plan (n_pop 6, n_gen 3) around the free optimum's midpoint and a crossing circle:
    result.json records both, and its clearance is >= the configured 5 m; fig9 is written."""
    obstacles = ("centers = [[290.0, 325.0], [60.0, 120.0]]\nradii = [25.0, 15.0]\n"
                 "velocities = [[0.0, 0.0], [2.0, -1.0]]\nclearance = 5.0\nspeed = 20.0")  # fmt: skip
    eda = '[eda]\nn_pop = 6\nn_gen = 3\nvariant = "improved"\n'
    path = _config(tmp_path, obstacles, extra=eda)
    out = tmp_path / "out"
    assert cli.main(["plan", str(path), "--out", str(out)]) == 0
    report = json.loads((out / "result.json").read_text())
    want = {"centers": [[290.0, 325.0], [60.0, 120.0]], "radii": [25.0, 15.0],
            "velocities": [[0.0, 0.0], [2.0, -1.0]], "clearance": 5.0, "speed": 20.0}  # fmt: skip
    assert report["obstacles"] == want
    r = report["result"]
    assert r["feasible"] and r["clearance"] >= 5.0
    assert f"clearance = {r['clearance']:.2f}" in capsys.readouterr().out
    assert (out / "fig9_trajectories.png").stat().st_size > 0
