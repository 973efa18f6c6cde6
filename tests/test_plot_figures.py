"""The figures of re-planning, fleets and sweeps from synthetic data (no planner, no compile):
they draw, carry the marks they promise, and the GIFs are at least 480 px."""

from types import SimpleNamespace

import numpy as np
import pytest

PIL = pytest.importorskip("PIL.Image")


def _encounter():
    t = np.linspace(0.0, 10.0, 101)
    x, y = 50.0 * t, 20.0 * np.sin(t / 3)
    samples = np.column_stack([t, x, y, np.zeros_like(t), np.zeros_like(t)])
    center0, velocity, radius = np.array([500.0, -60.0]), np.array([-20.0, 10.0]), 20.0
    events = {"detect_point": samples[20, 1:3], "interrupt_point": samples[60, 1:3], "detect_time": 2.0}
    return samples, center0, velocity, radius, events


def test_closest_approach_is_the_minimum_clearance():
    from phjax.plot.replan import closest_approach

    samples, c0, v, r, _ = _encounter()
    cl, k = closest_approach(samples, c0, v, r)
    track = c0 + np.outer(samples[:, 0], v)
    assert np.allclose(cl, np.linalg.norm(samples[:, 1:3] - track, axis=1) - r)
    assert cl[k] == cl.min()


def test_encounter_figure_marks_the_closest_approach(tmp_path):
    from phjax.plot.replan import closest_approach, encounter

    samples, c0, v, r, events = _encounter()
    nominal = samples[:, 1:3] + [0.0, 5.0]
    fig = encounter(samples, nominal, c0, v, r, events, safety_radius=5.0)
    cl, k = closest_approach(samples, c0, v, r)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    for want in ("flown path", "nominal PH path", "detection point", "interrupt point", "UAV at closest approach",
                 "UAV safety disc (R_s = 5 m)", f"clearance {cl[k]:.3f} m"):
        assert want in labels, (want, labels)
    assert any(lab.startswith("obstacle at closest approach") for lab in labels)
    texts = [t.get_text() for a in fig.axes for t in a.texts]
    assert any(f"{cl[k]:.3f} m" in s for s in texts)  # the annotation
    time_ax = [a for a in fig.axes if a.get_xlabel() == "time (s)"]
    assert time_ax and time_ax[0].get_ylabel() == "clearance (m)"
    fig.savefig(tmp_path / "replan.png", dpi=60)
    assert (tmp_path / "replan.png").stat().st_size > 1000


def test_encounter_on_given_axes_has_a_clearance_inset():
    from matplotlib.figure import Figure

    from phjax.plot.replan import encounter

    samples, c0, v, r, events = _encounter()
    ax = Figure().add_subplot()
    fig = encounter(samples, None, c0, v, r, events, ax=ax)
    assert fig is ax.figure and any(a.get_ylabel() == "clearance (m)" for a in ax.child_axes)


def test_encounter_gif_is_at_least_480_px(tmp_path):
    from phjax.plot.replan import encounter_animation

    samples, c0, v, r, _ = _encounter()
    path = encounter_animation(samples, c0, v, r, tmp_path / "replan.gif", frames=3, safety_radius=5.0)
    with PIL.open(path) as im:
        assert min(im.size) >= 480 and im.n_frames == 3


def _fake_fleet(monkeypatch):
    from phjax.plot import fleet as fplot

    times = np.linspace(0.0, 10.0, 21)
    xy = np.stack([np.column_stack([20 * times, 0 * times]), np.column_stack([20 * times, 100 - 8 * times])])
    dist = np.full((2, 2, len(times)), np.inf)
    dist[0, 1] = dist[1, 0] = np.linalg.norm(xy[0] - xy[1], axis=-1)
    monkeypatch.setattr(fplot, "fleet_samples", lambda result, n: (times, xy, dist))
    return SimpleNamespace(
        centers=np.array([[100.0, 40.0]]), radii=np.array([10.0]), start=np.array([[0, 0, 0], [0, 100, 0.0]]),
        goal=np.array([[200, 0, 0], [200, 20, 0.0]]), params=SimpleNamespace(safety_radius=5.0),
        feasible=True, mode="free", min_separation_bound=20.0)


def test_fleet_paths_and_gif(tmp_path, monkeypatch):
    from phjax.plot import fleet as fplot

    result = _fake_fleet(monkeypatch)
    fig = fplot.paths(result)
    assert fig.axes[0].get_ylabel() == "y (m)" and fig.axes[1].get_ylabel() == "distance (m)"
    path = fplot.animate(result, tmp_path / "fleet.gif", frames=3)
    with PIL.open(path) as im:
        assert min(im.size) >= 480
        frame = np.asarray(im.convert("L"))
    # the y label is inside the frame: the leftmost columns carry ink (the rotated label), not a cut
    assert frame[:, :3].min() == 255 and frame[:, : frame.shape[1] // 10].min() < 128


def test_fleet_moving_obstacle_track_and_frames(tmp_path, monkeypatch):
    """A moving obstacle: drawn at time 0 with its dashed track in the paths figure, and where it
    is at each frame's time in the GIF (c + v t)."""
    from phjax.plot import fleet as fplot

    result = _fake_fleet(monkeypatch)
    result.velocities = np.array([[0.0, -4.0]])
    fig = fplot.paths(result)
    ax = fig.axes[0]
    dashed = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
    assert len(dashed) == 1
    np.testing.assert_allclose(dashed[0].get_xydata()[[0, -1]], [[100.0, 40.0], [100.0, 0.0]])
    assert tuple(ax.patches[0].center) == (100.0, 40.0)
    np.testing.assert_allclose(fplot._obstacle_centers(result, [0.0, 2.5])[:, 0], [[100.0, 40.0], [100.0, 30.0]])
    path = fplot.animate(result, tmp_path / "fleet.gif", frames=3)
    with PIL.open(path) as im:
        assert min(im.size) >= 480 and im.n_frames == 21  # the fake samples: 21 times


def _sweep(feasible):
    from phjax.sweeps import SweepResult

    k = np.array([[0.01, 0.02, np.inf], [0.005, 0.03, 0.04]])[None]
    return SweepResult(axes=("problem", "eps0", "eps1"), coords={"problem": np.arange(1), "eps0": np.array([50.0, 100]),
                       "eps1": np.array([50.0, 100, 200])}, data={"max_curvature": k, "feasible": feasible},
                       summary={}, starts=np.zeros((1, 3)), goals=np.ones((1, 3)), shape=(1, 2, 3))


def test_sweep_heatmap_annotates_cells_marks_infeasible_and_has_units():
    from phjax.plot.sweep import heatmap

    feasible = np.array([[[True, False, False], [True, False, False]]])
    fig = heatmap(_sweep(feasible), "max_curvature")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "eps1 (m)" and ax.get_ylabel() == "eps0 (m)"
    assert sorted(t.get_text() for t in ax.texts) == sorted(["0.01", "0.02", "0.005", "0.03", "0.04"])
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["infeasible (4 of 6)"]
    assert fig.axes[1].get_ylabel() == "max curvature (1/m)"
    rel = heatmap(_sweep(feasible), "max_curvature", eps_unit="fraction of d", annotate=False)
    assert rel.axes[0].get_xlabel() == "eps1 (fraction of d)" and not rel.axes[0].texts
