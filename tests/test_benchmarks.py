"""The speed benchmarks run, and report every figure under its stable key.

Timings are not asserted (the machine is shared and noisy: see
``benchmarks/run.py``); what is asserted is that each figure is measured
and means what its name says.
"""

import importlib.util
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

_PATH = Path(__file__).parents[1] / "benchmarks" / "run.py"
_SPEC = importlib.util.spec_from_file_location("benchmarks_run", _PATH)
run = importlib.util.module_from_spec(_SPEC)
sys.modules["benchmarks_run"] = run
_SPEC.loader.exec_module(run)


def test_the_batch_figures_are_measured():
    # The coupled step is a difference of two runs' times: long enough, and
    # the median of three, that the extra steps outweigh the noise of the
    # setup on a busy machine (0.3 s runs measured once failed here, run
    # beside the viewer tests, after the loads went in as J^T F: a cheaper
    # step, a smaller difference).
    f = run.bench_batch(32, 0.6, 3)
    for key in ("bare_step_us_per_copy", "coupled_step_us_per_copy",
                "coupled_over_bare_step", "batched_speedup_vs_loop",
                "coupled_run_over_bare_step"):  # fmt: skip
        assert f[key] > 0, key
    assert f["coupled_over_bare_step"] == pytest.approx(
        f["coupled_step_us_per_copy"] / f["bare_step_us_per_copy"]
    )
    # The setup is the run's time beyond its steps at the marginal step cost:
    # a difference of two timings, so on a noisy machine it may come out 0
    # (clamped), never negative. Asserted is what it is computed from.
    steps = run.Run(speed=20.0, duration=0.6).n_steps
    beyond = f["coupled_run_us_per_copy_step"] - f["coupled_step_us_per_copy"]
    assert f["coupled_setup_ms_per_copy"] == pytest.approx(
        max(0.0, beyond) * steps / 1e3, rel=1e-9, abs=1e-12
    )


def test_the_ode_comparison_is_at_equal_accuracy():
    f = run.bench_ode(0.1, 1)
    rows = f["mujoco_vs_ode_by_integrator"]
    assert set(rows) == {"euler 1 ms", "rk4 5 ms"}
    for row in rows.values():
        # The ODE got the loosest tolerance at least as accurate as MuJoCo.
        assert row["ode_error"] <= row["mujoco_error"]
    # RK4 at 5 ms is the more accurate MuJoCo run (fourth order).
    assert rows["rk4 5 ms"]["mujoco_error"] < rows["euler 1 ms"]["mujoco_error"]
    assert f["mujoco_speedup_vs_ode"] == max(
        r["mujoco_speedup_vs_ode"] for r in rows.values()
    )
    # The two models differ by more than either method's step error.
    assert f["mujoco_vs_ode_model_difference"] > rows["rk4 5 ms"]["mujoco_error"]


def test_the_machine_and_the_lookup_are_named():
    m = run.machine()
    assert m["cpus"] >= 1 and m["table_lookup"] in ("numba", "numpy")


def test_the_thread_figures_are_measured():
    f = run.bench_threads(4, 0.02, 1)
    assert 1 in f["batch_threads_bare_us_per_copy"]
    assert set(f["batch_threads_bare_us_per_copy"]) == set(
        f["batch_threads_coupled_run_us_per_copy_step"]
    )


def test_the_direct_fallbacks_are_counted():
    """Short and few runs: the share is a share, and the count is its numerator."""
    f = run.bench_fallbacks(8, 0.3)
    steps = run.Run(duration=0.3).n_steps
    assert 0.0 <= f["direct_fallback_share"] <= 1.0
    assert f["direct_fallback_share"] == pytest.approx(
        f["direct_fallback_wheel_steps"] / (9 * 4 * steps)
    )


def test_the_drive_figure_is_the_ratio_of_its_parts():
    f = run.bench_drive(8, 0.1, 1)
    # One repeat: the best times are that repeat's, and the median ratio is
    # its ratio. (Each figure is a difference of two short timings on a
    # noisy machine: its sign is not asserted, only what it is made of.)
    assert f["drive_copies"] == 8
    ratio = f["drive_step_us_per_copy"] / f["prescribed_step_us_per_copy"]
    assert f["drive_over_prescribed_step"] == pytest.approx(ratio)
    assert f["drive_over_prescribed_step_median"] == pytest.approx(ratio)
    in_c = f["drive_step_us_per_copy"] / f["prescribed_in_c_step_us_per_copy"]
    assert f["drive_over_prescribed_in_c_step"] == pytest.approx(in_c)


@pytest.mark.subprocess
def test_the_dask_figures_are_measured():
    pytest.importorskip("dask.distributed")
    f = run.bench_dask(130, 0.02, 1)  # 131 runs with the nominal: 3 chunks of 64
    assert f["dask_tasks"] == 3 and f["dask_nodes"] == 130
    assert 0.0 < f["dask_compute_s"]
    assert f["dask_overhead_share"] == pytest.approx(
        1.0 - f["dask_compute_s"] / (f["dask_wall_s"] * f["dask_workers"])
    )
    assert f["dask_task_share"] == pytest.approx(
        f["dask_tasks"] * f["dask_task_ms"] / 1e3 / f["dask_compute_s"]
    )


def test_the_floor_figures_are_their_parts():
    f = run.bench_floor(8, 0.1, 1)
    assert f["coupled_over_floor"] == pytest.approx(
        f["floor_coupled_us_per_copy_step"] / f["floor_us_per_copy_step"]
    )
    assert f["coupled_over_timed_floor"] == pytest.approx(
        f["floor_coupled_us_per_copy_step"] / f["floor_timed_us_per_copy_step"]
    )
    assert f["bindings_timer_share"] == pytest.approx(
        1 - f["floor_us_per_copy_step"] / f["floor_timed_us_per_copy_step"]
    )
    assert f["coupled_every_step_over_floor"] > 0 and f["loop_over_floor"] > 0
    assert f["coupled_threads"] in (1, 2) and f["coupled_thread_speedup"] > 0


def test_the_monte_carlo_figures_count_every_run():
    f = run.bench_mc(4, 0.05, 1)
    steps = 5 * 50  # four samples and the deterministic run, 50 steps each
    assert f["mc_us_per_copy_step"] == pytest.approx(f["mc_wall_s"] / steps * 1e6)
    assert f["mc_runs_per_core_hour"] == pytest.approx(3600 * 4 / f["mc_wall_s"])
    assert f["mc_million_minutes_16_cores"] == pytest.approx(
        1e6 / (16 * f["mc_runs_per_core_hour"]) * 60
    )
    assert f["mc_over_floor"] > 1  # the study does more than MuJoCo alone


def test_the_rk4_study_is_compared_at_equal_accuracy():
    f = run.bench_rk4(0.1, 1)
    # RK4 at 5 ms is more accurate than Euler at 1 ms; the Euler step found
    # is at least as accurate as RK4, and the first such step of the list.
    assert f["study_rk4_error"] < f["study_euler_error"]
    assert f["study_euler_equal_error"] <= f["study_rk4_error"]
    assert f["study_euler_equal_step_s"] in run._EULER_STEPS
    assert f["study_rk4_speedup_equal_accuracy"] == pytest.approx(
        f["study_euler_equal_wall_s"] / f["study_rk4_wall_s"]
    )


def test_the_startup_figure_leaves_out_the_loop_and_the_plots():
    f = run.bench_startup(1)
    assert f["startup_s"] == pytest.approx(
        f["startup_wall_s"] - f["startup_loop_s"] - f["startup_plots_s"]
    )
    assert 0 < f["startup_loop_s"] < f["startup_s"] and f["startup_plots_s"] > 0
