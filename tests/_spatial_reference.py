"""Random spatial Hermite problems of the planner's box, shared by ``tests/test_spatial.py`` and
``benchmarks/spatial.py`` (the benchmark measures the geometry on the curves the tests check)."""

import numpy as np


def random_problems(seed, n):
    """``(start, goal, eps0, eps1, phi0, phi2)`` of ``n`` random problems: poses ``(n, 5)`` about
    300 m apart with flight-path angles in ``[-0.6, 0.6]``, ``eps`` in ``[d/15, 2d/3]`` and free
    angles in ``[-pi, pi]``."""
    rng = np.random.default_rng(seed)
    start = np.c_[rng.normal(size=(n, 3)) * 100, rng.uniform(-np.pi, np.pi, n), rng.uniform(-0.6, 0.6, n)]
    goal = np.c_[rng.normal(size=(n, 3)) * 100 + 300, rng.uniform(-np.pi, np.pi, n), rng.uniform(-0.6, 0.6, n)]
    d = np.linalg.norm(goal[:, :3] - start[:, :3], axis=1)
    eps0, eps1 = d * rng.uniform(1 / 15, 2 / 3, n), d * rng.uniform(1 / 15, 2 / 3, n)
    phi0, phi2 = rng.uniform(-np.pi, np.pi, n), rng.uniform(-np.pi, np.pi, n)
    return start, goal, eps0, eps1, phi0, phi2
