"""Test set-up: float64 by default (float32 tests pass explicit dtypes) and strict dtype promotion,
so that an accidental float32/float64 mix is an error rather than a silent upcast.

XLA compilation dominates the suite's time, so compiled programs are cached on disk
(``PHJAX_TEST_CACHE``, default ``~/.cache/phjax-jax-tests``); a cold cache only costs time.
"""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update(
    "jax_compilation_cache_dir",
    os.environ.get("PHJAX_TEST_CACHE", os.path.expanduser("~/.cache/phjax-jax-tests")),
)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


#: Compile-heavy tests (each over 20 s on the 2-core CI machine, by `pytest --durations`): marked
#: slow here so the default suite stays under 10 minutes; `pytest -m slow` runs them.
HEAVY = {
    # over 18 s each in a cold clean-clone run (pytest --durations, 2 workers)
    "tests/test_eda.py::test_stall_stop_ends_the_loop_and_equals_masked_steps[improved]",
    "tests/test_plan_obstacles.py::test_obstacle_violation_is_graded_and_falls_as_it_moves_away",
    "tests/test_eda.py::test_improved_beats_paper_on_a_constrained_optimum",
    "tests/test_ph.py::test_select_by_each_criterion",
    "tests/test_eda.py::test_predrawn_random_numbers_equal_stepwise_draws[improved]",
    "tests/test_eda.py::test_improved_backtracks_an_infeasible_surrogate_step",
    "tests/test_cli_curve.py::test_curve_flags_equal_config",
    "tests/test_sweep.py::test_four_devices_equal_single_device",
    "tests/test_eda.py::test_stall_stop_ends_the_loop_and_equals_masked_steps[paper]",
    "tests/test_cli_curve.py::test_curve_config_writes_json_and_png",
    "tests/test_plan_cli_obstacles.py::test_cli_plan_around_a_static_and_a_moving_circle",  # 134 s cold
    "tests/test_notebooks.py::test_notebook_runs[04_eda]",
    "tests/test_notebooks.py::test_notebook_runs[00_quickstart]",  # 5 entry points: 68 s with a warm cache
    "tests/test_notebooks.py::test_notebook_runs[02_table1]",
    "tests/test_notebooks.py::test_notebook_runs[03_fig7]",
    "tests/test_replan.py::test_fast_decoder_equals_reference_decoder",
    "tests/test_objective.py::test_improved_planner_reaches_a_vertex_optimum",
    "tests/test_objective.py::test_screened_objective_equals_the_full_evaluation[False]",
    "tests/test_certified.py::test_max_curvature_where_equals_max_curvature_where_asked[float64]",
    "tests/test_planner.py::test_host_fast_path_equals_general_path",
    "tests/test_fleet.py::test_planned_fleet_is_separated",
    "tests/test_ph.py::test_vmap_folds_into_the_flat_chunked_batch",
    "tests/test_cache.py::test_second_process_loads_the_plan_from_the_cache_bit_for_bit",
    "tests/test_plan_obstacles.py::test_obstacle_on_the_free_path_is_avoided",
    "tests/test_export.py::test_cli_plan_exports_a_mission",
    "tests/test_ph.py::test_large_batches_are_chunked_without_changing_results",
    "tests/test_ph.py::test_jit_equals_eager_equals_vmap",
    "tests/test_conveniences.py::test_plan_seed_is_key_of_that_seed",
    "tests/test_sweep.py::test_list_mode_and_problem_axis",
    "tests/test_fleet.py::test_float32_matches_float64",
    "tests/test_cache.py::test_cli_uses_the_cache_by_default_and_is_quiet_when_it_hits",
    "tests/test_planner.py::test_plan_under_jit_equals_eager_and_default_key",
    "tests/test_cache.py::test_unwritable_cache_dir_warns_once_and_runs_without_it",
    "tests/test_objective.py::test_constraint_is_anded",
    "tests/test_replan.py::test_fast_measures_close_to_exact",
    "tests/test_ph.py::test_small_batch_metrics_match_metrics",
    "tests/test_fleet.py::test_certified_bound_is_a_lower_bound",
    "tests/test_progress.py::test_sweep_progress_hook_gets_done_and_total",
    "tests/test_objective.py::test_end_curvature_projection_lands_on_the_violated_bounds",
    "tests/test_cache.py::test_no_cache_flag_reads_and_writes_nothing",
    "tests/test_ph.py::test_float32_matches_float64",
    "tests/test_fleet.py::test_cli_writes_outputs",
    "tests/test_export.py::test_cli_export_config_keys",
    "tests/test_eda.py::test_logistic_map_range_and_coverage",
    "tests/test_notebooks.py::test_notebook_runs[01_ph_curves]",  # 45 s cold; full settings run slow
    "tests/test_eda.py::test_improved_determinism_vmap_equals_loop_and_exact_evals",
    "tests/test_sweep.py::test_equals_single_calls",
    "tests/test_ph.py::test_float32_curvature_at_float32_rounding_level",
    "tests/test_ph.py::test_bending_energy_against_adaptive_quadrature",  # test_certified keeps one in the default set
}


def pytest_collection_modifyitems(config, items):
    import pytest

    for item in items:
        if item.nodeid in HEAVY:
            item.add_marker(pytest.mark.slow)
