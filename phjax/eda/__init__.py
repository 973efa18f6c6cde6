r"""The estimation-of-distribution algorithm (EDA) of Zhang, Yang & Zhou (2014), Sec. 2.3, and
phjax's improved variant: generic, jit/vmap-safe minimisers of a box-constrained
:class:`Problem`, with no knowledge of paths or UAVs.

* :class:`Problem`: the box and ``fitness(x) -> (f, v)`` (objective, constraint violation), with
  optional ``vaccine`` and :class:`Projection` hooks of system information;
* the algorithms, each in its own module with its own ``State`` and ``Params``:
  :class:`~phjax.eda.paper.PaperEDA` (the paper's operators, faithful) and
  :class:`~phjax.eda.improved.ImprovedEDA` (the paper's operators plus a local model: the default),
  built by :func:`make` from their static sizes;
* one loop, :func:`minimize` ``(key, problem, algorithm, params)``: the initialisation and the
  generations over PRNG keys in one ``lax.scan`` (a ``while_loop`` with a stall stop), each an
  ``ask`` (candidates), one vaccine and fitness call, and a ``tell`` (the new state), so the
  problem is compiled once; ``init`` and ``step`` compose the same parts for a hand-written loop;
* the operators, each a pure function tested on its own.

Example:
  >>> import jax, jax.numpy as jnp
  >>> from phjax import eda
  >>> problem = eda.Problem(jnp.zeros(2), jnp.ones(2), lambda x: jnp.sum((x - 0.3) ** 2, axis=-1))
  >>> r = eda.minimize(jax.random.key(0), problem, eda.make("improved", n_pop=10, n_gen=20))
  >>> bool(r.f < 1e-4)
  True
"""

from phjax.eda import improved, paper
from phjax.eda._base import Algorithm, Ask, Draws, check_params, draw
from phjax.eda._local_model import (
    archive_size,
    elite_shape,
    fit_quadratic,
    gaussian_model_sample,
    model_box,
    n_quadratic_coefficients,
    rank_one_update,
    success_rule,
    surrogate_step,
)
from phjax.eda._loop import ALGORITHMS, DEFAULT_VARIANT, VARIANTS, EDAResult, evals_per_run, make, minimize
from phjax.eda._operators import (
    chaos_substitution,
    chaotic_init,
    chaotic_sequence,
    diversity_threshold,
    elite_mask,
    gaussian_perturbation,
    interval_entropy,
    interval_index,
    interval_probabilities,
    logistic_map,
    sample_intervals,
    vaccinate,
)
from phjax.eda._problem import Problem, Projection, check_problem, evaluate_fitness, evaluate_with_aux
from phjax.eda.improved import ImprovedEDA
from phjax.eda.paper import PaperEDA

#: The numeric parameters every algorithm accepts (the improved variant's: the paper's and
#: ``shrink``; the paper's EDA reads the fields it has).
EDAParams = improved.Params

__all__ = [
    "Problem",
    "Projection",
    "Algorithm",
    "Ask",
    "PaperEDA",
    "ImprovedEDA",
    "EDAParams",
    "EDAResult",
    "ALGORITHMS",
    "VARIANTS",
    "DEFAULT_VARIANT",
    "make",
    "minimize",
    "evals_per_run",
    "check_problem",
    "check_params",
    "evaluate_fitness",
    "evaluate_with_aux",
    "draw",
    "Draws",
    "paper",
    "improved",
    "logistic_map",
    "chaotic_sequence",
    "chaotic_init",
    "elite_mask",
    "interval_index",
    "interval_probabilities",
    "sample_intervals",
    "interval_entropy",
    "diversity_threshold",
    "chaos_substitution",
    "vaccinate",
    "gaussian_perturbation",
    "model_box",
    "gaussian_model_sample",
    "success_rule",
    "elite_shape",
    "rank_one_update",
    "n_quadratic_coefficients",
    "fit_quadratic",
    "surrogate_step",
    "archive_size",
]
