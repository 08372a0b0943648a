"""How close to the limit, and against the alternatives: every speed figure.

Run: ``.venv/bin/python benchmarks/run.py [--quick] [--json FILE]``.

Everything is measured in one process, side by side, as medians of repeated
runs, because this machine is shared and noisy: ratios measured together
hold, absolute times drift. The figures, under stable keys in the JSON:

1. ``coupled_over_bare_step``: 64 copies of the car stepped by
   ``mujoco.batch`` with springs only (no soil, no Python per step) against
   the same 64 copies with the soil coupling (``terramech.vehicle.batch``), per
   step (the marginal cost: a run of twice the length less the run); goal
   <= 2. The one-time setup of a run is ``coupled_setup_ms_per_copy``, and
   ``coupled_run_over_bare_step`` counts it in for a 1 s run.
2. ``batched_speedup_vs_loop``: 64 nodes in lock step against the same 64
   run one copy at a time with ``terramech.vehicle.simulate.simulate``
   (whole runs); goal >= 10.
3. ``mujoco_speedup_vs_ode``: one MuJoCo run against the scipy ODE of the
   same scenario at equal accuracy: each method's error against its own
   converged run, the ODE at the loosest tolerance that is at least as
   accurate as MuJoCo; for MuJoCo's Euler at 1 ms and RK4 at 5 ms
   (``mujoco_vs_ode_by_integrator``; the key holds the better); goal >= 5.
   Also ``mujoco_batched_speedup_vs_ode``: MuJoCo's time per run when 64
   runs step in lock step, as a study runs them (Euler, 1 ms).
4. ``wheel_evals_per_s_vectorised``, ``wheel_evals_per_s_scalar`` and
   ``vectorised_speedup``: wheel solves per second, 10^4 wheels in one call
   against a loop of single wheels; and ``table_evals_per_s``, the same
   through the tabulated response (``table_evals_per_s_numpy`` without
   the compiled lookup).
5. ``collocation_vs_montecarlo``: Set C heavy cargo at 20 m/s with uncertain
   moisture, collocation (orders 2 to 6) against 500-run Monte Carlo
   (``benchmarks/bench_collocation.py``); ``study_wall_s_by_nodes``: a study's
   wall time for 16 to 1024 nodes; ``study_wall_s_by_workers``: in-process
   against two local processes; ``batch_threads_*``: MuJoCo's batch threads.
6. ``peak_memory_per_node_mb``: resident memory per lock-step node.
7. ``direct_fallback_share``: the share of wheel-steps the wheel table
   leaves to the direct root finds (cells that failed their certification,
   near bottoming out) in the heavy wet study: Set C heavy cargo at 20 m/s,
   moisture uniform on [0, 30] %, 64 Monte Carlo runs of 5 s (goal < 0.01,
   issue #13); ``direct_fallback_wheel_steps`` is the count.
8. ``drive_over_prescribed_step``: the car that drives itself
   (``mjcf/car_drive.xml``, its soil the plugin, a wheel-speed servo: its
   slips change every step) against the prescribed car, 64 copies in lock
   step, per copy-step (marginal); goal <= 1.5 (issue #12).

9. ``dask_overhead_share`` and ``dask_task_share``: a study of 10 000 short
   runs on a local dask cluster, each chunk streamed to its file: all that
   is not running chunks, and the scheduler's per-task cost, as shares of
   the work (goal < 0.01, issue #13).
10. ``coupled_over_floor``: 64 copies in lock step, 5 s runs, setup counted
    (``simulate_copies``, the coupling as MuJoCo's compiled callback,
    recording every 10 ms), against MuJoCo's own batch step of the same
    copies in C for the whole run (``nstep``, no Python per step), MuJoCo's
    timer callback off in both (goal <= 1.3, issue #13);
    ``coupled_over_timed_floor`` against the floor with the bindings' timer
    on, ``coupled_every_step_over_floor`` recording every step,
    ``loop_over_floor`` the Python loop; and ``coupled_thread_speedup``, the
    coupled runs on 2 MuJoCo threads against 1 (goal >= 1.7).
11. ``mc_runs_per_core_hour`` and ``mc_over_floor``: a Monte Carlo study of
    Set C heavy cargo (256 runs of 5 s at 1 ms, one thread), everything
    included, per copy-step against the floor of 10 (goals 240 000 on a
    2 us floor, and <= 1.5); ``mc_million_minutes_16_cores`` the projection.
12. ``study_rk4_speedup_vs_euler`` and ``study_rk4_speedup_equal_accuracy``:
    a 64-node study at RK4 5 ms against Euler 1 ms, and against Euler at the
    step as accurate (goals >= 1.2 and >= 10).
13. ``startup_s``: ``terramech run`` of a 0.1 s scenario in a fresh process,
    all but its step loop and plots (goal < 1).

The machine's description is under ``machine``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

from terramech import Soil, Tire, callbacks, solve_gap
from terramech.study.compare import dof_errors
from terramech.vehicle.batch import Copy, simulate_copies
from terramech.vehicle.model import load_model
from terramech.vehicle.ode import simulate_ode
from terramech.vehicle.params import Vehicle
from terramech.vehicle.run import Run, run_heightfield
from terramech.vehicle.simulate import simulate
from terramech.vehicle.terrain import Sinusoidal
from terramech.wheel import lookup
from terramech.wheel.ground import SoilGround
from terramech.wheel.table import WheelTable

HEAVY = Vehicle(cargo_mass=2000.0)


def _median(func, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def machine() -> dict[str, object]:
    """What ran the benchmark."""
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
        "table_lookup": lookup.IMPLEMENTATION,
    }


def _copies(n: int, run: Run, vehicle: Vehicle = HEAVY) -> list[Copy]:
    hf = run_heightfield(Sinusoidal(), vehicle, run)
    return [Copy(hf, vehicle, SoilGround(), run) for _ in range(n)]


def bench_batch(n: int, duration: float, repeats: int) -> dict[str, float]:
    """Figures 1 and 2: bare batch step, coupled batch step, and the loop.

    The coupled step is the marginal cost of a step: the time of a run of
    ``2 duration`` less that of ``duration``, over the extra steps, so that
    the one-time setup of a run (models, rest states, the wheel table) does
    not count as stepping; the setup per copy is reported on its own, and
    ``coupled_run_over_bare_step`` counts it in for a run of ``duration``.
    """
    short, long = (
        Run(speed=20.0, duration=duration),
        Run(speed=20.0, duration=2 * duration),
    )
    copies_short, copies_long = _copies(n, short), _copies(n, long)
    model = load_model(HEAVY, copies_short[0].heightfield)
    model.opt.timestep = short.timestep
    batch = mujoco.batch.Batch(model, n, nthread=1, persistent=True)
    batch.forward()

    def bare():  # MuJoCo's timer callback off, as the coupled runs step
        with callbacks.no_timer():
            for _ in range(short.n_steps):
                batch.step()

    t_bare = _median(bare, repeats) / (short.n_steps * n)
    # Once outside the timing: the wheel table and the compiled kernels for
    # these array layouts.
    simulate_copies(copies_short)
    t_short = _median(lambda: simulate_copies(copies_short), repeats)
    t_long = _median(lambda: simulate_copies(copies_long), repeats)
    extra = long.n_steps - short.n_steps
    t_coupled = (t_long - t_short) / (extra * n)
    setup = max(0.0, t_short - t_coupled * short.n_steps * n) / n
    t_run = t_short / (short.n_steps * n)
    loop_copies = copies_short[: max(4, n // 8)]
    ground = SoilGround()
    c = loop_copies[0]  # once outside the timing, as above
    simulate(c.heightfield, vehicle=c.vehicle, ground=ground, run=c.run)

    def loop():
        for c in loop_copies:
            simulate(c.heightfield, vehicle=c.vehicle, ground=ground, run=c.run)

    t_loop = _median(loop, repeats) / (short.n_steps * len(loop_copies))
    return {
        "copies": n,
        "bare_step_us_per_copy": t_bare * 1e6,
        "coupled_step_us_per_copy": t_coupled * 1e6,
        "coupled_over_bare_step": t_coupled / t_bare,
        "coupled_setup_ms_per_copy": setup * 1e3,
        "coupled_run_us_per_copy_step": t_run * 1e6,
        "coupled_run_over_bare_step": t_run / t_bare,
        "coupled_run_duration_s": duration,
        "loop_step_us_per_copy": t_loop * 1e6,
        "batched_speedup_vs_loop": t_loop / t_run,
    }


#: The ODE tolerances tried, loosest first (quarter decades).
_ODE_RTOLS = tuple(10.0 ** (-k / 4) for k in range(8, 33))


def _max_error(run, reference) -> float:
    """Largest error over the seven DOF, as a share of the reference's peak-to-peak."""
    errors = dof_errors(run, reference).values()
    return max(e["relative_error"] for e in errors if e["relative_error"] is not None)


def _every(result, k: int):
    """Every k-th sample of a run (to compare with a run of a k times larger step)."""
    names = ("time", *type(result).car_fields(), "wheel")
    return type(result)(**{name: getattr(result, name)[::k] for name in names})


def bench_ode(duration: float, repeats: int = 3) -> dict[str, object]:
    """Figure 3: MuJoCo against the ODE at equal accuracy.

    Accuracy is each method's own discretisation error: the largest error
    over the seven DOF, as a share of their peak-to-peak, against its own
    converged run (MuJoCo: RK4 at 0.25 ms; the ODE: RK45 at rtol 1e-10).
    Measured against each other the two differ by the model difference
    (MuJoCo's exact rotations against the ODE's small angles, reported as
    ``mujoco_vs_ode_model_difference``), which no step size removes. For
    each MuJoCo integrator the ODE gets the loosest tolerance (quarter
    decades) that is at least as accurate.
    """
    base = Run(speed=20.0, duration=duration)
    hf = run_heightfield(Sinusoidal(), HEAVY, base)
    ground = SoilGround()

    def mj(timestep: float, integrator: str):
        run = dataclasses.replace(base, timestep=timestep, integrator=integrator)
        result = simulate(hf, vehicle=HEAVY, ground=ground, run=run)
        wall = _median(
            lambda: simulate(hf, vehicle=HEAVY, ground=ground, run=run), repeats
        )
        return result, wall

    def ode(rtol: float):
        def go():
            return simulate_ode(
                hf, vehicle=HEAVY, ground=ground, run=base, rtol=rtol, atol=rtol * 1e-3
            )

        return go(), _median(go, repeats)

    mj_reference, _ = mj(2.5e-4, "rk4")
    ode_reference = simulate_ode(
        hf, vehicle=HEAVY, ground=ground, run=base, rtol=1e-10, atol=1e-13
    )
    ode_runs: dict[float, tuple[float, float]] = {}  # rtol: (error, wall)

    def ode_at(error: float) -> tuple[float, float, float]:
        for rtol in _ODE_RTOLS:
            if rtol not in ode_runs:
                result, wall = ode(rtol)
                ode_runs[rtol] = (_max_error(result, ode_reference), wall)
            if ode_runs[rtol][0] <= error:
                return rtol, *ode_runs[rtol]
        return rtol, *ode_runs[rtol]

    by_integrator = {}
    for integrator, timestep in (("euler", 1e-3), ("rk4", 5e-3)):
        result, wall = mj(timestep, integrator)
        k = round(timestep / 2.5e-4)
        error = _max_error(result, _every(mj_reference, k))
        rtol, ode_error, ode_wall = ode_at(error)
        by_integrator[f"{integrator} {timestep * 1e3:g} ms"] = {
            "mujoco_run_s": wall,
            "mujoco_error": error,
            "ode_rtol_at_equal_accuracy": rtol,
            "ode_error": ode_error,
            "ode_run_s": ode_wall,
            "mujoco_speedup_vs_ode": ode_wall / wall,
        }
    euler = by_integrator["euler 1 ms"]
    # What a study does: many runs in lock step (Euler). The time per run of
    # 64 copies of the same scenario, against the ODE at the Euler accuracy.
    copies = [Copy(hf, HEAVY, ground, base) for _ in range(64)]
    t_batched = _median(lambda: simulate_copies(copies), repeats) / len(copies)
    best = max(by_integrator, key=lambda k: by_integrator[k]["mujoco_speedup_vs_ode"])
    return {
        "ode_duration_s": duration,
        "mujoco_vs_ode_model_difference": _max_error(
            _every(mj_reference, 4), ode_reference
        ),
        "mujoco_vs_ode_by_integrator": by_integrator,
        "mujoco_speedup_vs_ode": by_integrator[best]["mujoco_speedup_vs_ode"],
        "mujoco_speedup_vs_ode_integrator": best,
        "mujoco_batched_run_s": t_batched,
        "mujoco_batched_speedup_vs_ode": euler["ode_run_s"] / t_batched,
    }


def bench_wheels(n_vec: int, n_loop: int, repeats: int) -> dict[str, float]:
    """Figure 4: wheel solves per second, one call against a loop."""
    rng = np.random.default_rng(0)
    gaps = rng.uniform(0.005, 0.12, n_vec)
    tire, soil, k1 = Tire(), Soil.michigan_sandy_loam(15.0), 250e3
    t_vec = _median(lambda: solve_gap(gaps, tire, soil, k1), repeats) / n_vec

    def loop():
        for g in gaps[:n_loop]:
            solve_gap(g, tire, soil, k1)

    t_loop = _median(loop, repeats) / n_loop
    table = WheelTable.build(tire, soil, k1)
    t_table = _median(lambda: table.solve(gaps), repeats) / n_vec
    args = (gaps, *table.kernel(gaps.shape))
    t_numpy = _median(lambda: lookup.lookup_numpy(*args), repeats) / n_vec
    return {
        "table_evals_per_s_numpy": 1 / t_numpy,
        "wheel_evals_per_s_vectorised": 1 / t_vec,
        "wheel_evals_per_s_scalar": 1 / t_loop,
        "vectorised_speedup": t_loop / t_vec,
        "table_evals_per_s": 1 / t_table,
    }


def bench_threads(n: int, duration: float, repeats: int) -> dict[str, object]:
    """Figure 5c: MuJoCo's batch threads, bare and coupled (64 copies).

    The batch runs MuJoCo on a C thread pool; the coupling between two
    steps is one compiled call in this thread, so only MuJoCo's part of a
    step is shared out.
    """
    run = Run(speed=20.0, duration=duration)
    copies = _copies(n, run)
    simulate_copies(copies)  # the table and the kernels, outside the timing
    model = load_model(HEAVY, copies[0].heightfield)
    model.opt.timestep = run.timestep
    out: dict[str, dict[int, float]] = {"bare": {}, "coupled": {}}
    for threads in sorted({1, min(2, os.cpu_count() or 1), os.cpu_count() or 1}):
        batch = mujoco.batch.Batch(model, n, nthread=threads, persistent=True)
        batch.forward()

        def bare(batch=batch):  # the timer off, as the coupled runs step
            with callbacks.no_timer():
                for _ in range(run.n_steps):
                    batch.step()

        steps = run.n_steps * n
        out["bare"][threads] = _median(bare, repeats) / steps * 1e6
        coupled = _median(lambda t=threads: simulate_copies(copies, nthread=t), repeats)
        out["coupled"][threads] = coupled / steps * 1e6
    return {
        "batch_threads_bare_us_per_copy": out["bare"],
        "batch_threads_coupled_run_us_per_copy_step": out["coupled"],
    }


_STUDY = """[vehicle]
cargo_mass = 2000
[run]
speed = 20
duration = {duration}
[uncertainty]
method = "montecarlo"
samples = {samples}
seed = 0
[[uncertainty.parameter]]
name = "soil.moisture"
distribution = "uniform"
low = 0.0
high = 30.0
"""


def bench_scaling(counts: tuple[int, ...], duration: float) -> dict[str, object]:
    """Figure 5b: study wall time against node count and against workers."""
    from terramech.scenario import parse_scenario
    from terramech.study.runner import run_study

    def wall(samples: int, **kw) -> float:
        scenario = parse_scenario(_STUDY.format(duration=duration, samples=samples))
        start = time.perf_counter()
        run_study(scenario, **kw)
        return time.perf_counter() - start

    by_nodes = {n: wall(n) for n in counts}
    n = counts[1] if len(counts) > 1 else counts[0]
    by_workers = {
        "inprocess": wall(n, chunk_size=max(1, n // 2)),
        "processes:2": wall(n, executor="processes:2", chunk_size=max(1, n // 2)),
    }
    return {
        "scaling_duration_s": duration,
        "study_wall_s_by_nodes": by_nodes,
        "study_wall_s_per_node": {k: v / k for k, v in by_nodes.items()},
        "study_nodes_for_workers": n,
        "study_wall_s_by_workers": by_workers,
    }


_MEMORY_PROBE = """
import sys
from terramech.vehicle.batch import Copy, simulate_copies
from terramech.vehicle.params import Vehicle
from terramech.vehicle.run import Run, run_heightfield
from terramech.vehicle.terrain import Sinusoidal
from terramech.wheel.ground import SoilGround
n, duration = int(sys.argv[1]), float(sys.argv[2])
v, run = Vehicle(cargo_mass=2000.0), Run(speed=20.0, duration=duration)
hf = run_heightfield(Sinusoidal(), v, run)
simulate_copies([Copy(hf, v, SoilGround(), run) for _ in range(n)])
# VmHWM, not ru_maxrss: Linux carries ru_maxrss over from the parent
# across exec, VmHWM belongs to the new address space.
with open("/proc/self/status") as status:
    print([line.split()[1] for line in status if line.startswith("VmHWM")][0])
"""


def bench_memory(small: int, large: int, duration: float) -> dict[str, float]:
    """Figure 6: peak resident memory per node, from two node counts."""
    rss = {}
    for n in (small, large):
        out = subprocess.run(
            [sys.executable, "-c", _MEMORY_PROBE, str(n), str(duration)],
            capture_output=True, text=True, check=True, timeout=1200,
        )  # fmt: skip
        rss[n] = int(out.stdout.strip().splitlines()[-1]) / 1024.0  # kB -> MB
    return {
        "peak_memory_mb_small": rss[small],
        "peak_memory_mb_large": rss[large],
        "peak_memory_per_node_mb": (rss[large] - rss[small]) / (large - small),
        "memory_duration_s": duration,
    }


def bench_fallbacks(samples: int, duration: float) -> dict[str, float]:
    """Wheel-steps left by the table to the direct solve in a wet heavy study.

    Counted where :meth:`~terramech.wheel.table.WheelTable.complete` solves
    them (compiled and numpy paths alike; a lazy table's cells built on the
    way are not direct solves), over every wheel of every node and the
    deterministic run.
    """
    from terramech.scenario.parse import load_scenario, parse_scenario
    from terramech.study.runner import run_study

    text = load_scenario("builtin:set-c-heavy-20-moisture").text
    text = text.replace(
        'method = "collocation"\norder = 4\nrule = "tensor"',
        f'method = "montecarlo"\nsamples = {samples}',
    ).replace("duration = 5.0", f"duration = {duration}")
    scenario = parse_scenario(text, name="heavy-wet")
    left = 0
    direct = WheelTable._direct  # the direct solves themselves

    def counting(self, idx, *args):
        nonlocal left
        left += int(np.size(idx))
        return direct(self, idx, *args)

    WheelTable._direct = counting
    try:
        study = run_study(scenario)
    finally:
        WheelTable._direct = direct
    total = (study.nodes.n_nodes + 1) * 4 * scenario.run.n_steps
    return {"direct_fallback_share": left / total, "direct_fallback_wheel_steps": left}


def bench_drive(n: int, duration: float, repeats: int) -> dict[str, float]:
    """The car that drives itself against the prescribed car, per copy-step.

    n copies in lock step on the sinusoidal terrain: the prescribed car at
    10 m/s, and the car of ``mjcf/car_drive.xml`` from 10 m/s under a
    wheel-speed servo to 10 m/s (its slips change every step, so every step
    solves the wheels at new slips). A step's cost is the time of a run's
    step loop alone, from its first progress report (step 0 done) to its
    last (the last step), over the steps between: setup and the results'
    assembly do not count, as they would not in a long run, and no
    difference of two noisy timings is taken. The runs alternate
    (prescribed, free, prescribed, ...); each kind's figure is its best
    over the repeats (what the machine can do: on a shared machine other
    work only ever adds time, as ``timeit`` reasons), the ratio that of the
    two bests; ``drive_over_prescribed_step_median`` is the median of the
    ratios of the runs side by side, for comparison. Both cars step in the
    Python loop (the free car has no C path yet);
    ``drive_over_prescribed_in_c_step`` is against the prescribed car in C.
    """
    kinds = {
        "prescribed": Run(speed=10.0, duration=duration),
        "drive": Run(speed=10.0, duration=duration, drive="speed", rim_speed=10.0),
    }
    # Like for like (#12's figure): the free car steps in the Python loop
    # (one compiled call per step), so the prescribed car does too; the
    # prescribed car in C (the default) is reported beside it.
    loops = {"prescribed": False, "drive": None, "prescribed_in_c": None}
    copies = {}
    for kind, r in kinds.items():
        hf = run_heightfield(Sinusoidal(), Vehicle(), r)
        copies[kind] = [Copy(hf, Vehicle(), SoilGround(), r) for _ in range(n)]
        simulate_copies(copies[kind])  # tables and kernels, outside the timing
    copies["prescribed_in_c"] = copies["prescribed"]

    def step_cost(kind: str) -> float:  # [s] per copy-step, the loop alone
        marks: list[tuple[float, float]] = []
        simulate_copies(
            copies[kind], progress=lambda f: marks.append((f, time.perf_counter())),
            compiled=loops[kind],
        )  # fmt: skip
        (f0, t0), (f1, t1) = marks[0], marks[-1]
        steps = kinds["drive" if kind == "drive" else "prescribed"].n_steps
        return (t1 - t0) / ((f1 - f0) * steps * n)

    per: dict[str, list[float]] = {kind: [] for kind in loops}
    for _ in range(repeats):
        for kind in loops:
            per[kind].append(step_cost(kind))
    best = {kind: min(t) for kind, t in per.items()}
    ratios = [d / p for d, p in zip(per["drive"], per["prescribed"], strict=True)]
    return {
        "drive_copies": n,
        "prescribed_step_us_per_copy": best["prescribed"] * 1e6,
        "prescribed_in_c_step_us_per_copy": best["prescribed_in_c"] * 1e6,
        "drive_step_us_per_copy": best["drive"] * 1e6,
        "drive_over_prescribed_step": best["drive"] / best["prescribed"],
        "drive_over_prescribed_step_median": statistics.median(ratios),
        "drive_over_prescribed_in_c_step": best["drive"] / best["prescribed_in_c"],
    }


#: Many short runs whose nodes share one wheel table (the cargo varies, not
#: the soil): the scheduler's share is measured against cheap nodes.
_DASK_STUDY = """[run]
speed = 20
duration = {duration}
[uncertainty]
method = "montecarlo"
samples = {samples}
seed = 0
output_interval = 0.01
[[uncertainty.parameter]]
name = "vehicle.cargo_mass"
distribution = "uniform"
low = 0.0
high = 2000.0
"""


def bench_dask(nodes: int, duration: float, workers: int) -> dict[str, float]:
    """A study of many nodes on a local dask cluster: what is not running nodes.

    A Monte Carlo study of ``nodes`` short runs (uncertain cargo: one wheel
    table for all) in lock-step batches of the default size, as many to a
    task as :func:`~terramech.study.runner.batches_per_task` puts there,
    on a local cluster of ``workers`` single-threaded processes, with an
    output folder (each worker saves its chunks there and sends back only
    the path). ``dask_overhead_share`` is the share of the workers' time
    not spent running chunks, ``1 - (summed chunk run time) / (wall x
    workers)``, the cluster's start not counted (nor the workers' first
    import of terramech and load of its compiled kernels,
    ``dask_worker_warm_s``, made before the study as the workers of a
    cluster kept for many studies have made it): it holds the scheduler's
    per-task cost, the chunk files, the tail where fewer chunks than
    workers are left, and the parent's loading and statistics (which share
    the machine's CPUs with the workers). ``dask_task_ms`` is the round
    trip of an empty task on the same cluster, the scheduler's cost alone;
    ``dask_task_share`` that cost times the tasks over the summed chunk run
    time.
    """
    import tempfile

    from terramech.scenario import parse_scenario
    from terramech.study.executors import DaskExecutor
    from terramech.study.nodes import run_nodes
    from terramech.study.runner import DEFAULT_CHUNK_SIZE, batches_per_task, run_study

    text = _DASK_STUDY.format(duration=duration, samples=nodes)
    scenario = parse_scenario(text)
    start = time.perf_counter()
    with DaskExecutor(workers=workers) as ex, tempfile.TemporaryDirectory() as out:
        started = time.perf_counter() - start
        ex.client.submit(abs, 0, pure=False).result()  # warm
        # Each worker imports terramech and loads its compiled kernels once
        # (1-2 s), as the workers of a cluster kept for many studies have:
        # the workers' start, counted with the cluster's, not the study's.
        t0 = time.perf_counter()
        ex.client.run(run_nodes, scenario, [{}])
        warmed = time.perf_counter() - t0
        t0 = time.perf_counter()
        empty = 200
        for f in [ex.client.submit(abs, -k, pure=False) for k in range(empty)]:
            f.result()
        task = (time.perf_counter() - t0) / empty
        sent, send = [], ex.map

        def counted(fn, jobs, progress=None):
            jobs = list(jobs)
            sent.append(len(jobs))
            return send(fn, jobs, progress)

        ex.map = counted  # the tasks the study sends
        t0 = time.perf_counter()
        study = run_study(scenario, out, executor=ex)
        wall = time.perf_counter() - t0
    tasks = sum(sent)
    per_task = batches_per_task(nodes, DEFAULT_CHUNK_SIZE, scenario.run.n_steps,
                                workers)  # fmt: skip
    compute = study.compute_time_s
    return {
        "dask_nodes": nodes,
        "dask_workers": workers,
        "dask_tasks": tasks,
        "dask_batches_per_task": per_task,
        "dask_cluster_start_s": started,
        "dask_worker_warm_s": warmed,
        "dask_wall_s": wall,
        "dask_compute_s": compute,
        "dask_overhead_share": 1.0 - compute / (wall * workers),
        "dask_task_ms": task * 1e3,
        "dask_task_share": tasks * task / compute,
    }


#: The study default's output interval at 1 ms: what studies record.
STUDY_EVERY = 10


def bench_floor(n: int, duration: float, repeats: int) -> dict[str, float]:
    """Figure 10: the coupled runs against MuJoCo's own batch step in C.

    Each figure is the best of ``repeats`` interleaved repeats (other work
    on a shared machine only adds time). The floor steps the same batch of
    copies (the heavy car on its heightfield) for the whole run in one
    ``Batch.step(nstep=)`` call: MuJoCo alone, no Python per step, no soil,
    with MuJoCo's timer callback off as the coupled runs have it
    (:func:`terramech.callbacks.no_timer`); ``floor_timed_*`` is the same
    floor as the Python bindings step it by default, their timer on.
    The coupled runs (``simulate_copies``, setup counted) record every 10
    steps, a study's default output interval (``coupled_every_step_*``:
    every step); ``loop_over_floor`` is the Python loop of the same batch.
    """
    run = Run(speed=20.0, duration=duration)
    copies = _copies(n, run)
    simulate_copies(copies)  # the table and the kernels, outside the timing
    model = load_model(HEAVY, copies[0].heightfield)
    model.opt.timestep = run.timestep
    threads = min(2, os.cpu_count() or 1)
    best: dict[str, float] = {}

    def time_it(name: str, func) -> None:
        start = time.perf_counter()
        func()
        t = time.perf_counter() - start
        best[name] = min(best.get(name, math.inf), t)

    def floor(timer: bool) -> None:
        batch = mujoco.batch.Batch(model, n, nthread=1, persistent=True)
        batch.forward()
        if timer:
            time_it("floor_timed", lambda: batch.step(nstep=run.n_steps))
        else:
            with callbacks.no_timer():
                time_it("floor", lambda: batch.step(nstep=run.n_steps))

    for _ in range(repeats):
        floor(False)
        floor(True)
        time_it("coupled", lambda: simulate_copies(copies, every=STUDY_EVERY))
        time_it("every", lambda: simulate_copies(copies))
        time_it(
            "threads",
            lambda: simulate_copies(copies, every=STUDY_EVERY, nthread=threads),
        )
        time_it(
            "loop", lambda: simulate_copies(copies, every=STUDY_EVERY, compiled=False)
        )
    steps = run.n_steps * n
    return {
        "floor_us_per_copy_step": best["floor"] / steps * 1e6,
        "floor_timed_us_per_copy_step": best["floor_timed"] / steps * 1e6,
        "bindings_timer_share": 1.0 - best["floor"] / best["floor_timed"],
        "floor_coupled_us_per_copy_step": best["coupled"] / steps * 1e6,
        "coupled_over_floor": best["coupled"] / best["floor"],
        "coupled_over_timed_floor": best["coupled"] / best["floor_timed"],
        "coupled_every_step_over_floor": best["every"] / best["floor"],
        "loop_over_floor": best["loop"] / best["floor"],
        "coupled_threads": threads,
        "coupled_thread_speedup": best["coupled"] / best["threads"],
    }


def bench_mc(samples: int, duration: float, repeats: int) -> dict[str, float]:
    """Figure 11: a Monte Carlo study, everything included, against the floor.

    Set C heavy cargo at 20 m/s, moisture uniform on [0, 30] %, ``samples``
    runs of ``duration`` s at 1 ms on one thread: parsing, the nodes' setup,
    stepping, recording, the statistics and writing ``results.nc`` and
    ``summary.json`` (no plots), against MuJoCo's floor for the same number
    of copy-steps (:func:`bench_floor`'s, 64 copies, timer off), best of
    ``repeats`` for each; each repeat builds its wheel tables afresh. The
    projection for a 16-core machine assumes the cores scale (processes,
    one study chunk each).
    """
    import tempfile

    from terramech.scenario import parse_scenario
    from terramech.study.runner import run_study
    from terramech.study.write import write_study
    from terramech.wheel import table as table_module

    scenario = parse_scenario(_STUDY.format(duration=duration, samples=samples))
    nodes = samples + 1  # and the deterministic run
    copy_steps = nodes * scenario.run.n_steps
    run = Run(speed=20.0, duration=duration)
    copies = _copies(64, run)
    model = load_model(HEAVY, copies[0].heightfield)
    model.opt.timestep = run.timestep
    best = {"study": math.inf, "floor": math.inf}
    for _ in range(repeats):
        # Every repeat builds its wheel tables, as a fresh study does (the
        # in-memory cache would hand the second repeat the first's).
        table_module._CACHE.clear()
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            scenario = parse_scenario(_STUDY.format(duration=duration, samples=samples))
            write_study(out, run_study(scenario))
            best["study"] = min(best["study"], time.perf_counter() - start)
        batch = mujoco.batch.Batch(model, 64, nthread=1, persistent=True)
        batch.forward()
        with callbacks.no_timer():
            start = time.perf_counter()
            batch.step(nstep=run.n_steps)
            best["floor"] = min(best["floor"], time.perf_counter() - start)
    floor = best["floor"] / (64 * run.n_steps)
    per_run_s = best["study"] / samples
    per_hour = 3600.0 / per_run_s
    return {
        "mc_samples": samples,
        "mc_duration_s": duration,
        "mc_wall_s": best["study"],
        "mc_us_per_copy_step": best["study"] / copy_steps * 1e6,
        "mc_runs_per_core_hour": per_hour,
        "mc_over_floor": best["study"] / copy_steps / floor,
        "mc_million_minutes_16_cores": 1e6 / (16 * per_hour) * 60.0,
    }


# The study of figure 5b with a time step and an integrator.
_RK4_STUDY = _STUDY.replace(
    "duration = {duration}\n",
    'duration = {duration}\ntimestep = {timestep}\nintegrator = "{integrator}"\n',
)
#: The Euler steps tried for the one as accurate as RK4 at 5 ms [s].
_EULER_STEPS = (1e-3, 5e-4, 2e-4, 1e-4, 5e-5, 2.5e-5, 1e-5)


def _study_error(result, reference) -> float:
    """The worst node's largest DOF error, over that node's peak-to-peak."""
    worst = 0.0
    for name in ("heave", "pitch", "roll", "bounce"):
        a, b = np.asarray(result.raw[name]), np.asarray(reference.raw[name])
        error = np.max(np.abs(a - b), axis=1)
        span = np.maximum(np.ptp(b, axis=1), 1e-12)
        worst = max(worst, float(np.max(error / span)))
    return worst


def bench_rk4(duration: float, repeats: int) -> dict[str, float]:
    """Figure 12: a 64-node study at RK4 5 ms against Euler, at equal accuracy.

    63 Monte Carlo nodes and the deterministic run (Set C heavy cargo,
    moisture uniform on [0, 30] %), recorded every 10 ms. Each study's
    accuracy is its worst node's largest DOF error over that node's
    peak-to-peak, against RK4 at 0.5 ms (converged: RK4 at 2.5 ms is
    within a quarter of 5 ms's error of it). Wall times are the best of
    ``repeats``; Euler at equal accuracy is the largest step of
    :data:`_EULER_STEPS` at least as accurate as RK4 at 5 ms, run once.
    """
    from terramech.scenario import parse_scenario
    from terramech.study.runner import run_study

    def study(integrator: str, timestep: float):
        text = _RK4_STUDY.format(
            duration=duration, timestep=timestep, integrator=integrator, samples=63
        )
        scenario = parse_scenario(text)
        start = time.perf_counter()
        result = run_study(scenario)
        return time.perf_counter() - start, result

    _, reference = study("rk4", 5e-4)
    best = {"rk4": math.inf, "euler": math.inf}
    errors = {}
    for _ in range(repeats):
        for name, timestep in (("rk4", 5e-3), ("euler", 1e-3)):
            wall, result = study(name, timestep)
            best[name] = min(best[name], wall)
            errors[name] = _study_error(result, reference)
    equal = equal_wall = equal_error = None
    for timestep in _EULER_STEPS:
        wall, result = study("euler", timestep)
        error = _study_error(result, reference)
        if error <= errors["rk4"]:
            equal, equal_wall, equal_error = timestep, wall, error
            break
    return {
        "study_rk4_duration_s": duration,
        "study_rk4_wall_s": best["rk4"],
        "study_euler_wall_s": best["euler"],
        "study_rk4_error": errors["rk4"],
        "study_euler_error": errors["euler"],
        "study_rk4_speedup_vs_euler": best["euler"] / best["rk4"],
        "study_euler_equal_step_s": equal,
        "study_euler_equal_error": equal_error,
        "study_euler_equal_wall_s": equal_wall,
        "study_rk4_speedup_equal_accuracy": (
            None if equal_wall is None else equal_wall / best["rk4"]
        ),
    }


_STARTUP_PROBE = """
import time
start = time.perf_counter()
import sys, tempfile
from terramech.cli import runs
from terramech.vehicle import simulate as sim
marks = {"loop": 0.0, "plots": 0.0}
def timed(name, func):
    def wrapper(*args, **kw):
        t = time.perf_counter()
        try:
            return func(*args, **kw)
        finally:
            marks[name] += time.perf_counter() - t
    return wrapper
sim._run_euler = timed("loop", sim._run_euler)
t = time.perf_counter()  # matplotlib and the figures' code: the plots' share
import terramech.viz.plots as plots
marks["plots"] += time.perf_counter() - t
plots.plot_run = timed("plots", plots.plot_run)
from terramech.cli.main import main
with tempfile.TemporaryDirectory() as out:
    sys.argv = ["terramech", "run", sys.argv[1], "--out", out, "--quiet"]
    code = main()  # as the command calls it
total = time.perf_counter() - start
print(total, marks["loop"], marks["plots"], code)
"""

_STARTUP_SCENARIO = "[run]\nduration = 0.1\nspeed = 20\n"


def bench_startup(repeats: int) -> dict[str, float]:
    """Figure 13: ``terramech run`` of a 0.1 s run, outside its step loop.

    A fresh process each time (its interpreter start measured from outside):
    everything but the step loop and the plots: imports, the scenario, the
    table, the model, the rest state, writing ``results.nc`` and
    ``summary.json``. The plots are reported apart. Best of ``repeats``.
    """
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "short.toml"
        path.write_text(_STARTUP_SCENARIO)
        best = None
        for _ in range(repeats):
            start = time.perf_counter()
            out = subprocess.run(
                [sys.executable, "-c", _STARTUP_PROBE, str(path)],
                capture_output=True, text=True, check=True, timeout=600,
            )  # fmt: skip
            wall = time.perf_counter() - start
            _, loop, plots, code = out.stdout.split()[-4:]
            if code != "0":
                raise RuntimeError(f"terramech run failed: {out.stdout}{out.stderr}")
            row = (wall - float(loop) - float(plots), float(loop), float(plots), wall)
            if best is None or row[0] < best[0]:
                best = row
    outside, loop, plots, wall = best
    return {
        "startup_s": outside,
        "startup_loop_s": loop,
        "startup_plots_s": plots,
        "startup_wall_s": wall,
    }


def _show(figures: dict, key: str, note: str = "") -> None:
    print(f"   {key:<30} {figures[key]:12.4g}  {note}".rstrip())


def main(argv: list[str] | None = None) -> dict[str, object]:
    """Measure, print and return every figure."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs (a minute)")
    parser.add_argument("--json", metavar="FILE", help="also write the figures here")
    args = parser.parse_args(argv)
    quick = args.quick
    figures: dict[str, object] = {"machine": machine(), "quick": quick}

    print("1-2. 64 copies: bare batch step, coupled step, one copy at a time")
    figures.update(bench_batch(64, 0.2 if quick else 1.0, 1 if quick else 3))
    for key in ("bare_step_us_per_copy", "coupled_step_us_per_copy"):
        _show(figures, key)
    _show(figures, "coupled_over_bare_step", "(goal <= 2)")
    _show(figures, "coupled_setup_ms_per_copy", "(once per run)")
    _show(figures, "coupled_run_us_per_copy_step", "(setup included)")
    _show(figures, "coupled_run_over_bare_step")
    _show(figures, "loop_step_us_per_copy")
    _show(figures, "batched_speedup_vs_loop", "(goal >= 10)")

    print("3. MuJoCo against the ODE at equal accuracy (Set C heavy, 20 m/s)")
    figures.update(bench_ode(0.5 if quick else 2.0, 1 if quick else 3))
    _show(figures, "mujoco_vs_ode_model_difference", "(not a step-size error)")
    for name, row in figures["mujoco_vs_ode_by_integrator"].items():
        print(
            f"   MuJoCo {name:<10} {row['mujoco_run_s']:7.3f} s, error "
            f"{row['mujoco_error']:.2e}; ODE rtol "
            f"{row['ode_rtol_at_equal_accuracy']:.1e} {row['ode_run_s']:7.3f} s, "
            f"error {row['ode_error']:.2e}: "
            f"{row['mujoco_speedup_vs_ode']:.2f}x"
        )
    _show(figures, "mujoco_speedup_vs_ode", "(goal >= 5)")
    _show(figures, "mujoco_batched_run_s", "(per run, 64 in lock step)")
    _show(figures, "mujoco_batched_speedup_vs_ode")

    print("4. wheel solves per second")
    figures.update(bench_wheels(2000 if quick else 10_000, 40 if quick else 200, 3))
    for key in ("wheel_evals_per_s_vectorised", "wheel_evals_per_s_scalar"):
        _show(figures, key)
    _show(figures, "table_evals_per_s", f"({lookup.IMPLEMENTATION})")
    _show(figures, "table_evals_per_s_numpy")
    _show(figures, "vectorised_speedup")

    print(
        "5. collocation against 500-run Monte Carlo (benchmarks/bench_collocation.py)"
    )
    sys.path.insert(0, str(Path(__file__).parent))
    import bench_collocation

    figures["collocation_vs_montecarlo"] = bench_collocation.main(
        ["--quick"] if quick else []
    )
    print("5b. study wall time against nodes and workers (Monte Carlo draws)")
    counts = (16, 64) if quick else (16, 64, 256, 1024)
    figures.update(bench_scaling(counts, 0.2 if quick else 0.5))
    for n, t in figures["study_wall_s_by_nodes"].items():
        print(f"   {n:5d} nodes  {t:8.1f} s  ({t / n * 1e3:7.1f} ms per node)")
    for name, t in figures["study_wall_s_by_workers"].items():
        print(f"   {figures['study_nodes_for_workers']} nodes on {name:<12} {t:8.1f} s")
    print("   (2 vCPUs: the processes' start-up is not repaid here)")
    print("5c. MuJoCo's batch threads, 64 copies (bare step; coupled 1 s runs)")
    figures.update(bench_threads(64, 0.2 if quick else 1.0, 1 if quick else 3))
    for t, bare in figures["batch_threads_bare_us_per_copy"].items():
        coupled = figures["batch_threads_coupled_run_us_per_copy_step"][t]
        print(
            f"   {t} thread(s): bare {bare:6.2f} us, coupled {coupled:6.2f} us per copy"
        )

    print("6. peak memory per node")
    figures.update(bench_memory(8, 64 if quick else 256, 0.1 if quick else 0.5))
    _show(figures, "peak_memory_per_node_mb")

    print("7. direct root finds in the heavy wet study (64 runs, moisture 0-30 %)")
    figures.update(bench_fallbacks(64, 1.0 if quick else 5.0))
    _show(figures, "direct_fallback_share", "(goal < 0.01)")

    print("8. the car that drives itself against the prescribed car (64 copies)")
    figures.update(bench_drive(64, 0.2 if quick else 1.0, 3 if quick else 9))
    _show(figures, "prescribed_step_us_per_copy")
    _show(figures, "drive_step_us_per_copy")
    _show(figures, "drive_over_prescribed_step", "(goal <= 1.5)")
    _show(figures, "drive_over_prescribed_step_median", "(each repeat's own)")
    _show(figures, "drive_over_prescribed_in_c_step", "(the prescribed car in C)")

    nodes = 1000 if quick else 10_000
    print(f"9. {nodes} nodes on a local dask cluster (chunks stream to files)")
    figures.update(bench_dask(nodes, 0.05, os.cpu_count() or 1))
    for key in ("dask_tasks", "dask_wall_s", "dask_compute_s", "dask_task_ms"):
        _show(figures, key)
    _show(figures, "dask_overhead_share", "(goal < 0.01, #13)")
    _show(figures, "dask_task_share", "(the scheduler alone)")

    seconds = 1.0 if quick else 5.0
    print(f"10. coupled runs against MuJoCo's floor (64 copies, {seconds:g} s runs)")
    figures.update(bench_floor(64, seconds, 1 if quick else 5))
    for key in ("floor_us_per_copy_step", "floor_timed_us_per_copy_step",
                "floor_coupled_us_per_copy_step"):  # fmt: skip
        _show(figures, key)
    _show(figures, "bindings_timer_share", "(MuJoCo's timer callback, off in runs)")
    _show(figures, "coupled_over_floor", "(goal <= 1.3, #13)")
    _show(figures, "coupled_over_timed_floor", "(the floor with the timer on)")
    _show(figures, "coupled_every_step_over_floor", "(recording every step)")
    _show(figures, "loop_over_floor", "(the Python loop)")
    _show(figures, "coupled_thread_speedup", "(goal >= 1.7, #13)")

    samples = 64 if quick else 256
    print(f"11. a Monte Carlo study of {samples} 5 s runs, everything included")
    figures.update(bench_mc(samples, 1.0 if quick else 5.0, 1 if quick else 3))
    for key in ("mc_wall_s", "mc_us_per_copy_step"):
        _show(figures, key)
    _show(figures, "mc_runs_per_core_hour", "(#13: 240 000 on a 2 us floor)")
    _show(figures, "mc_over_floor", "(goal <= 1.5, #13)")
    _show(figures, "mc_million_minutes_16_cores", "(goal 15)")

    print("12. a 64-node study at RK4 5 ms against Euler 1 ms and at equal accuracy")
    figures.update(bench_rk4(0.5 if quick else 2.0, 1 if quick else 3))
    for key in ("study_rk4_error", "study_euler_error", "study_euler_equal_step_s"):
        _show(figures, key)
    _show(figures, "study_rk4_speedup_vs_euler", "(goal >= 1.2, #13)")
    _show(figures, "study_rk4_speedup_equal_accuracy", "(goal >= 10, #13)")

    print("13. terramech run of a 0.1 s scenario: the time outside its step loop")
    figures.update(bench_startup(1 if quick else 3))
    _show(figures, "startup_s", "(goal < 1, #13; plots apart)")
    _show(figures, "startup_plots_s")

    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n")
    return figures


if __name__ == "__main__":
    main()
