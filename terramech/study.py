"""Uncertainty studies: a model copy per node, lock-step chunks, statistics.

A scenario with an ``[uncertainty]`` table (:mod:`terramech.uncertainty`)
is a study: the car is run at every node (collocation) or sample (Monte
Carlo), each node a deterministic scenario (:func:`terramech.scenario.scenarios_at`)
with its own model copy and, for a stochastic terrain, its own heightfield.
Nodes go out in chunks; each chunk is one lock-step batch
(:func:`terramech.batch.simulate_copies`) on an executor
(:mod:`terramech.executors`), and each finished chunk is saved
(:mod:`terramech.checkpoint`). The deterministic run (the scenario as
written) rides along in the first chunk as one more copy.

From the node values come, for every output, the mean and standard
deviation over (time, wheel) or (time):

- collocation: the pseudo-spectral projection :func:`pc.fit_quadrature` on
  the grid (a tensor basis of the grid's order on a tensor grid, a total one
  on a sparse grid); its accuracy estimate is the change of the std when
  the expansion drops its highest order (``<name>_std_error``);
- Monte Carlo: the sample mean and standard deviation; its accuracy is the
  standard error of the mean, std / sqrt(n) (``<name>_mean_error``).

``results.nc`` holds the raw runs with a ``node`` dimension (the nodes'
parameter values, standard coordinates and weights), the statistics, the
deterministic run (``<name>_deterministic``) and the probability of each
wheel mode over time; ``summary.json`` the method, the node counts, the
wall time and the accuracy per output. See :func:`write_study`.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

import pc
from terramech._io import atomic_path, write_text
from terramech._progress import ProgressBar
from terramech.batch import Copy, simulate_copies
from terramech.car import run_heightfield
from terramech.checkpoint import Checkpoints, study_key
from terramech.executors import Executor, make_executor
from terramech.runner import ground_of, terrain_info
from terramech.scenario import Scenario, nominal, scenarios_at
from terramech.terrain import Heightfield, Stochastic, karhunen_loeve, sample
from terramech.uncertainty import Nodes, Uncertainty
from terramech.wheel import Mode

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "OUTPUTS",
    "ChunkJob",
    "StudyResult",
    "node_copies",
    "run_chunk",
    "run_nodes",
    "run_study",
    "study_summary",
    "to_study_dataset",
    "write_study",
]

#: Nodes per lock-step batch. Per node the soil solve costs little more in a
#: batch of 256 than of 64, and a chunk is what a checkpoint saves.
DEFAULT_CHUNK_SIZE = 64

#: Id of the deterministic run among the nodes of a chunk.
NOMINAL_ID = -1

# name -> (per wheel?, units, long name, CopiesResult attribute or wheel field)
OUTPUTS: dict[str, tuple[bool, str, str]] = {
    "heave": (False, "m", "sprung-mass heave z2 (centre of mass)"),
    "pitch": (False, "rad", "sprung-mass pitch, positive nose down"),
    "roll": (False, "rad", "sprung-mass roll, positive left side up"),
    "bounce": (True, "m", "unsprung-mass (wheel-centre) height Z"),
    "compression": (True, "m", "suspension compression"),
    "terrain_height": (True, "m", "terrain height under wheel"),
    "wheel_load": (True, "N", "tire load W on the unsprung mass"),
    "normal_load": (True, "N", "normal load N from the contact integrals"),
    "sinkage": (True, "m", "sinkage z0"),
    "deflection": (True, "m", "tire deflection delta"),
    "critical_pressure": (True, "Pa", "critical pressure p_cr"),
    "tractive_force": (True, "N", "tractive force F"),
    "drawbar_pull": (True, "N", "drawbar pull Fd"),
    "torque": (True, "N m", "tractive torque T"),
    "resistance": (True, "N", "compaction resistance Rc"),
}
"""Outputs with statistics: name -> (per wheel, units, long name)."""

_RAW_EXTRA = ("travel", "mode", "status", "converged")


# --------------------------------------------------------------------------
# Nodes as model copies.


def _grid_key(s: Scenario):
    v = s.vehicle
    return (
        float(v.cg_to_front_axle),
        float(v.cg_to_rear_axle),
        float(v.track_width),
        s.run,
        float(s.tire.radius),
        float(s.resolution),
    )


def node_copies(scenarios: list[Scenario]) -> list[Copy]:
    """The model copies of deterministic scenarios, as :func:`run_scenario` builds them.

    Each copy's heightfield is :func:`terramech.car.run_heightfield` of its
    terrain; copies with the same terrain and extent share one, and the
    Karhunen-Loeve expansion of a stochastic terrain is computed once per
    grid and evaluated at each copy's coordinates xi (as
    :func:`terramech.terrain.sample` does).
    """
    shared: dict = {}
    fields: dict = {}
    copies = []
    for s in scenarios:
        key = (s.terrain, *_grid_key(s))
        hf = shared.get(key)
        if hf is None and isinstance(s.terrain, Stochastic) and s.terrain.sigma > 0:
            base_key = (replace(s.terrain, xi=None), *_grid_key(s))
            if base_key not in fields:
                flat = run_heightfield(
                    replace(s.terrain, sigma=0.0),
                    s.vehicle,
                    s.run,
                    radius=float(s.tire.radius),
                    resolution=s.resolution,
                )
                x, y = flat.x, flat.y
                kl = karhunen_loeve(s.terrain, (x[0], x[-1]), (y[0], y[-1]))
                fields[base_key] = (flat, x, y, sample(s.terrain.mean, x, y), kl)
            flat, x, y, mean, kl = fields[base_key]
            hf = Heightfield.from_heights(
                mean + kl.field(x, y, s.terrain.xi), flat.x_range, flat.y_range
            )
            shared[key] = hf
        elif hf is None:
            hf = run_heightfield(
                s.terrain,
                s.vehicle,
                s.run,
                radius=float(s.tire.radius),
                resolution=s.resolution,
            )
            shared[key] = hf
        copies.append(Copy(hf, s.vehicle, ground_of(s), s.run))
    return copies


def _every(scenario: Scenario) -> int:
    spec = scenario.uncertainty
    interval = spec.output_interval if spec is not None else scenario.run.timestep
    return max(1, round(interval / scenario.run.timestep))


def run_nodes(
    scenario: Scenario,
    values: list[dict],
    *,
    every: int | None = None,
    progress: Callable[[float], None] | None = None,
    threads: int = 1,
) -> dict[str, np.ndarray]:
    """Run nodes of a scenario as one lock-step batch.

    Args:
        scenario: the study's scenario (parsed from TOML).
        values: one ``{key path: value}`` per node (``{}``: the scenario as
            written).
        every: steps between recorded samples (default: the study's
            ``output_interval``).
        progress: called with the fraction of steps done.
        threads: MuJoCo's batch threads (the results do not depend on it).

    Returns:
        Per-node arrays by name, each (m, ...): the :data:`OUTPUTS`, travel,
        mode, status, converged (m, T[, 4]), ``complete``, ``n_valid``,
        ``message`` (m,) and ``time`` (m, T).
    """
    every = _every(scenario) if every is None else every
    copies = node_copies(scenarios_at(scenario, values))
    result = simulate_copies(copies, every=every, progress=progress, nthread=threads)
    arrays = {
        "time": np.broadcast_to(result.time, (result.n_copies, result.time.size)),
        "travel": result.travel,
        "heave": result.heave,
        "pitch": result.pitch,
        "roll": result.roll,
        "bounce": result.bounce,
        "compression": result.compression,
        "terrain_height": result.terrain_height,
        "complete": result.complete,
        "n_valid": result.n_valid,
        "message": np.array(result.messages, dtype=str),
    }
    for name, array in result.wheel.items():
        arrays["wheel_load" if name == "load" else name] = array
    return arrays


@dataclass(frozen=True, eq=False)
class ChunkJob:
    """One chunk of a study, as an executor ships it.

    Attributes:
        scenario: the study's scenario.
        node_ids: the nodes' ids (:data:`NOMINAL_ID` for the deterministic
            run), (m,).
        values: the nodes' ``{key path: value}``.
        every: steps between recorded samples.
        threads: MuJoCo's batch threads in the worker.
    """

    scenario: Scenario
    node_ids: np.ndarray
    values: list[dict]
    every: int
    threads: int = 1


def run_chunk(job: ChunkJob, progress=None) -> dict[str, np.ndarray]:
    """Run one chunk (the function executors call); adds ``wall_time_s``."""
    start = time.perf_counter()
    arrays = run_nodes(
        job.scenario, job.values, every=job.every, progress=progress,
        threads=job.threads,
    )  # fmt: skip
    m = len(job.values)
    arrays["wall_time_s"] = np.full(m, (time.perf_counter() - start) / m)
    return arrays


# --------------------------------------------------------------------------
# The study.


@dataclass(frozen=True, eq=False)
class StudyResult:
    """A finished (or partly failed) study.

    Attributes:
        scenario: the scenario (with its ``uncertainty``).
        nodes: the nodes.
        time: recorded times [s], (T,).
        raw: per-node arrays by name, (n, T[, 4]) (see :func:`run_nodes`).
        deterministic: the deterministic run's arrays, (T[, 4]).
        wall_time_s: wall-clock time of this invocation [s].
        nodes_resumed: nodes loaded from checkpoints instead of run.
        compute_time_s: summed chunk run times, resumed chunks included [s].
        terrain: :func:`terramech.runner.terrain_info` of the nominal grid.
    """

    scenario: Scenario
    nodes: Nodes
    time: np.ndarray
    raw: dict[str, np.ndarray]
    deterministic: dict[str, np.ndarray]
    wall_time_s: float
    nodes_resumed: int = 0
    compute_time_s: float = 0.0
    terrain: dict = field(default_factory=dict)
    _stats: dict = field(default_factory=dict, repr=False)

    @property
    def uncertainty(self) -> Uncertainty:
        """The scenario's ``[uncertainty]``."""
        return self.scenario.uncertainty

    @property
    def method(self) -> str:
        """``"collocation"`` or ``"montecarlo"``."""
        return self.uncertainty.method

    @property
    def complete(self) -> bool:
        """Whether every node and the deterministic run ran to the end."""
        return bool(np.all(self.raw["complete"])) and bool(
            self.deterministic["complete"]
        )

    def failures(self) -> dict[int, str]:
        """The nodes that stopped early, and why ({node id: message})."""
        out = {
            i: str(m)
            for i, (ok, m) in enumerate(
                zip(self.raw["complete"], self.raw["message"], strict=True)
            )
            if not ok
        }
        if not self.deterministic["complete"]:
            out[NOMINAL_ID] = str(self.deterministic["message"])
        return out

    def moments(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Mean, std and accuracy estimate of an output, each (T[, 4]).

        The accuracy estimate is the std's change from order - 1
        (collocation; NaN at order 0) or the standard error of the mean
        (Monte Carlo). Samples where a node has no value are NaN.
        """
        if name not in self._stats:
            self._stats[name] = _moments(self.uncertainty, self.nodes, self.raw[name])
        return self._stats[name]

    def mean(self, name: str) -> np.ndarray:
        """The mean of an output over the nodes, (T[, 4])."""
        return self.moments(name)[0]

    def std(self, name: str) -> np.ndarray:
        """The standard deviation of an output over the nodes, (T[, 4])."""
        return self.moments(name)[1]

    def mode_probability(self, mode: Mode) -> np.ndarray:
        """Probability of each wheel being in a mode, (T, 4).

        The weighted share of nodes (quadrature weights; ``1 / n`` for Monte
        Carlo). A sparse grid's negative weights can push it slightly out of
        [0, 1].
        """
        on = (self.raw["mode"] == mode).astype(float)
        return np.tensordot(self.nodes.weights, on, axes=(0, 0))

    def accuracy(self, name: str) -> float | None:
        """The accuracy estimate's rms over the std's (None if undefined).

        Collocation: the relative change of the std from order - 1.
        Monte Carlo: the relative standard error of the mean, 1 / sqrt(n).
        """
        mean, std, error = self.moments(name)
        scale = _rms(std)
        if not np.isfinite(scale) or not np.isfinite(_rms(error)):
            return None
        if scale <= 1e-12 * _rms(mean):  # no spread: rounding noise, as in pc
            return 0.0
        return float(_rms(error) / scale)

    def expansion(self, name: str, index: tuple[int, ...]) -> pc.Expansion:
        """The collocation expansion of one output element, e.g. (t, wheel)."""
        if self.method != "collocation":
            raise ValueError(
                f"expansion needs a collocation study; got method = {self.method!r}. "
                "Use the node values (raw) of a Monte Carlo study directly."
            )
        values = self.raw[name][(slice(None), *index)]
        spec = self.uncertainty
        return pc.fit_quadrature(
            spec.joint, self.nodes.grid, values, spec.degree(), spec.basis()
        )

    def samples(self, name: str, index: tuple[int, ...], n: int = 10_000):
        """Samples of an output element: the runs (Monte Carlo) or the surrogate.

        NaN where a node has no value there (it stopped early).
        """
        if self.method == "montecarlo":
            return self.raw[name][(slice(None), *index)]
        if not np.all(np.isfinite(self.raw[name][(slice(None), *index)])):
            return np.full(n, np.nan)
        return self.expansion(name, index).sample(n, seed=0)


def _rms(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return 0.0
    return float(np.sqrt(np.mean(x**2)))


def _moments(spec: Uncertainty, nodes: Nodes, values: np.ndarray):
    values = np.asarray(values, dtype=float)
    valid = np.all(np.isfinite(values), axis=0)
    filled = np.where(np.isfinite(values), values, 0.0)
    if spec.method == "collocation":
        fit = pc.fit_quadrature(
            spec.joint, nodes.grid, filled, spec.degree(), spec.basis()
        )
        mean, std = fit.mean, fit.std
        if spec.degree() == 0:
            error = np.full(mean.shape, np.nan)
        else:
            idx = fit.indices
            order = idx.max(axis=1) if spec.basis() == "tensor" else idx.sum(axis=1)
            lower = (order <= spec.degree() - 1) & (idx.sum(axis=1) > 0)
            std_lower = np.sqrt(np.sum(fit.coefficients[lower] ** 2, axis=0))
            error = np.abs(std - std_lower)
    else:
        n = values.shape[0]
        mean = filled.mean(axis=0)
        std = filled.std(axis=0, ddof=1) if n > 1 else np.zeros(mean.shape)
        error = std / np.sqrt(n)
    nan = np.where(valid, 1.0, np.nan)
    return mean * nan, std * nan, error * nan


def _chunks(ids: list[int], size: int) -> list[list[int]]:
    return [ids[i : i + size] for i in range(0, len(ids), size)]


def run_study(
    scenario: Scenario,
    out: str | os.PathLike | None = None,
    *,
    executor: str | Executor | None = None,
    chunk_size: int | None = None,
    threads: int = 1,
    quiet: bool = True,
    log: Callable[[str], None] | None = None,
) -> StudyResult:
    """Run an uncertainty study; with ``out``, checkpoint it and resume from it.

    Args:
        scenario: a scenario with an ``[uncertainty]`` table.
        out: the output folder: finished chunks are saved under
            ``out/checkpoints`` and reused by the next run of the same study
            (nothing is written without it; call :func:`write_study` for the
            results).
        executor: a name for :func:`terramech.executors.make_executor`
            (default in-process) or an executor (not closed here).
        chunk_size: nodes per lock-step batch (default 64).
        threads: MuJoCo's batch threads per worker (default 1): they share
            out MuJoCo's part of each step (about half the step's time at
            64 copies); the results are the same bit for bit.
        quiet: no progress bar (it is drawn only on a terminal anyway).
        log: called with one-line messages (resumed nodes, discarded
            checkpoints).

    Returns:
        The study. Nodes that stopped early are NaN after their stop and
        listed by :meth:`StudyResult.failures`.

    Raises:
        ValueError: a scenario without ``[uncertainty]``, a bad chunk size
            or executor.
    """
    spec = scenario.uncertainty
    if spec is None:
        raise ValueError(
            "run_study needs a scenario with an [uncertainty] table; got a "
            "deterministic one. Use terramech.runner.run_scenario for it."
        )
    chunk_size = DEFAULT_CHUNK_SIZE if chunk_size is None else chunk_size
    if (
        isinstance(chunk_size, bool)
        or not isinstance(chunk_size, int)
        or chunk_size < 1
    ):
        raise ValueError(
            f"--chunk-size must be an integer >= 1; got {chunk_size!r}. Give the "
            "number of nodes per lock-step batch (default 64)."
        )
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(
            f"--threads must be an integer >= 1; got {threads!r}. Give MuJoCo's "
            "threads per lock-step batch (at most the machine's cores)."
        )
    log = log or (lambda message: None)
    start = time.perf_counter()
    nodes = spec.nodes()
    every = _every(scenario)
    n = nodes.n_nodes
    done: dict[int, dict[str, np.ndarray]] = {}
    checkpoints = None
    if out is not None:
        key = study_key(scenario.text, nodes.points, every)
        checkpoints = Checkpoints(Path(out) / "checkpoints", key, n)
        done = checkpoints.open()
        if checkpoints.discarded:
            log(
                f"removed {checkpoints.discarded} checkpoint files of another study "
                f"in {checkpoints.folder}"
            )
    resumed = sum(1 for i in done if i >= 0)
    if resumed:
        log(f"reused {resumed} nodes from checkpoints in {checkpoints.folder}")
    todo = [i for i in range(n) if i not in done]
    groups = _chunks(todo, chunk_size)
    if NOMINAL_ID not in done:
        if groups:
            groups[0] = [NOMINAL_ID, *groups[0]]
        else:
            groups = [[NOMINAL_ID]]
    jobs = [
        ChunkJob(
            scenario=scenario,
            node_ids=np.array(g),
            values=[{} if i == NOMINAL_ID else nodes.values(i) for i in g],
            every=every,
            threads=threads,
        )
        for g in groups
    ]
    bar = ProgressBar(n, resumed, enabled=not quiet)
    finished = float(resumed)

    def progress(index: int, fraction: float) -> None:
        real = sum(1 for i in groups[index] if i >= 0)
        bar.update(finished + fraction * real)

    own = not isinstance(executor, Executor)
    ex = make_executor(executor) if own else executor
    try:
        for index, arrays in ex.map(run_chunk, jobs, progress):
            ids = jobs[index].node_ids
            if checkpoints is not None:
                checkpoints.save(ids, arrays)
            for j, node in enumerate(ids.tolist()):
                done[int(node)] = {k: v[j] for k, v in arrays.items()}
            finished += sum(1 for i in ids if i >= 0)
            bar.update(finished, force=True)
    finally:
        bar.close()
        if own:
            ex.close()
    raw = {k: np.stack([done[i][k] for i in range(n)]) for k in done[NOMINAL_ID]}
    deterministic = done[NOMINAL_ID]
    time_axis = np.asarray(deterministic.pop("time"))
    raw.pop("time")
    compute = float(np.sum(raw["wall_time_s"])) + float(deterministic["wall_time_s"])
    terrain = _terrain_info(scenario)
    return StudyResult(
        scenario=scenario,
        nodes=nodes,
        time=time_axis,
        raw=raw,
        deterministic=deterministic,
        wall_time_s=time.perf_counter() - start,
        nodes_resumed=resumed,
        compute_time_s=compute,
        terrain=terrain,
    )


def _terrain_info(scenario: Scenario) -> dict:
    s = nominal(scenario)
    hf = run_heightfield(
        replace(s.terrain, sigma=0.0)
        if isinstance(s.terrain, Stochastic)
        else s.terrain,
        s.vehicle,
        s.run,
        radius=float(s.tire.radius),
        resolution=s.resolution,
    )
    info = terrain_info(s, hf)
    return info


# --------------------------------------------------------------------------
# Outputs.


def _flags() -> dict:
    return {
        "flag_values": np.array([m.value for m in Mode], dtype=np.int8),
        "flag_meanings": " ".join(m.name.lower() for m in Mode),
        "units": "1",
    }


def to_study_dataset(result: StudyResult):
    """The study as a labelled ``xarray.Dataset`` (dimensions node, time, wheel).

    Variables: the raw runs (``heave (node, time)``, ``sinkage (node, time,
    wheel)``, ..., ``mode``, ``converged``), the nodes (``node_value`` and
    ``node_standard`` (node, parameter), ``node_weight``, ``node_complete``),
    for every output ``<name>_mean``, ``<name>_std``, ``<name>_deterministic``
    and ``<name>_std_error`` (collocation) or ``<name>_mean_error`` (Monte
    Carlo), and ``<mode>_probability`` (time, wheel) for each wheel mode.
    """
    import xarray as xr

    from terramech.results import WHEEL_LABELS

    spec = result.uncertainty
    ds = xr.Dataset(
        coords={
            "node": ("node", np.arange(result.nodes.n_nodes), {"long_name": "node"}),
            "time": ("time", result.time, {"units": "s", "long_name": "time"}),
            "wheel": ("wheel", list(WHEEL_LABELS), {"long_name": "wheel"}),
            "parameter": (
                "parameter",
                list(result.nodes.labels),
                {"long_name": "uncertain input (scenario key path)"},
            ),
        }
    )
    ds["node_value"] = xr.Variable(
        ("node", "parameter"),
        result.nodes.points,
        {"long_name": "uncertain inputs at the node, in the scenario's SI units"},
    )
    ds["node_standard"] = xr.Variable(
        ("node", "parameter"),
        result.nodes.standard,
        {"long_name": "the node in pc's standard variables (U(-1, 1) or N(0, 1))"},
    )
    ds["node_weight"] = xr.Variable(
        ("node",),
        result.nodes.weights,
        {"long_name": "quadrature weight (collocation) or 1/n (Monte Carlo)"},
    )
    ds["node_complete"] = xr.Variable(
        ("node",),
        result.raw["complete"].astype(np.int8),
        {"long_name": "the node's run reached the end (1) or stopped (0)"},
    )
    travel = {"units": "m", "long_name": "x of the centre of mass, x0 + v t"}
    ds["travel"] = xr.Variable(("node", "time"), result.raw["travel"], travel)
    ds["travel_mean"] = xr.Variable(
        ("time",), np.tensordot(result.nodes.weights, result.raw["travel"], 1), travel
    )
    ds["travel_deterministic"] = xr.Variable(
        ("time",), result.deterministic["travel"], travel
    )
    error_kind = "std_error" if result.method == "collocation" else "mean_error"
    error_text = (
        "change of the std when the expansion drops its highest order"
        if result.method == "collocation"
        else "standard error of the mean, std / sqrt(n)"
    )
    for name, (per_wheel, units, long_name) in OUTPUTS.items():
        dims = ("time", "wheel") if per_wheel else ("time",)
        mean, std, error = result.moments(name)
        attrs = {"units": units, "long_name": long_name}
        ds[name] = xr.Variable(("node", *dims), result.raw[name], attrs)
        ds[f"{name}_mean"] = xr.Variable(
            dims, mean, {**attrs, "long_name": f"mean of {long_name}"}
        )
        accuracy = result.accuracy(name)
        ds[f"{name}_std"] = xr.Variable(
            dims,
            std,
            {
                **attrs,
                "long_name": f"standard deviation of {long_name}",
                "relative_accuracy": np.nan if accuracy is None else accuracy,
            },
        )
        ds[f"{name}_{error_kind}"] = xr.Variable(
            dims, error, {**attrs, "long_name": f"{error_text}: {long_name}"}
        )
        ds[f"{name}_deterministic"] = xr.Variable(
            dims,
            result.deterministic[name],
            {**attrs, "long_name": f"{long_name}, deterministic run"},
        )
    ds["mode"] = xr.Variable(
        ("node", "time", "wheel"),
        result.raw["mode"],
        {"long_name": "wheel model in use", **_flags()},
    )
    ds["mode_deterministic"] = xr.Variable(
        ("time", "wheel"),
        result.deterministic["mode"],
        {"long_name": "wheel model in use, deterministic run", **_flags()},
    )
    ds["converged"] = xr.Variable(
        ("node", "time", "wheel"),
        result.raw["converged"].astype(np.int8),
        {"long_name": "root finds converged (1) or not (0)", "units": "1"},
    )
    for mode in Mode:
        ds[f"{mode.name.lower()}_probability"] = xr.Variable(
            ("time", "wheel"),
            result.mode_probability(mode),
            {"units": "1", "long_name": f"probability of the {mode.name.lower()} mode"},
        )
    attrs = {
        "title": f"terramech study: {result.scenario.name}",
        "Conventions": "CF-1.8",
        "scenario_name": result.scenario.name,
        "scenario_toml": result.scenario.text,
        "method": spec.method,
        "nodes_total": result.nodes.n_nodes,
        "nodes_resumed": result.nodes_resumed,
        "wall_time_s": float(result.wall_time_s),
        "complete": int(result.complete),
        "source": "terramech (MuJoCo 7-DOF car on Bekker/Janosi-Hanamoto soil)",
    }
    if spec.method == "collocation":
        attrs.update(rule=spec.rule, order=spec.order)
    else:
        attrs.update(samples=spec.samples, seed=spec.seed, sampling=spec.sampling)
    ds.attrs.update(attrs)
    return ds


def study_summary(result: StudyResult) -> dict:
    """The study in a few numbers (``summary.json``).

    Keys: ``scenario``, ``method`` (and ``rule``, ``order`` or ``samples``,
    ``seed``, ``sampling``), ``parameters``, ``nodes_total``,
    ``nodes_resumed``, ``nodes_failed``, ``complete``, ``failures`` (up to 10
    node ids and messages), ``wall_time_s``, ``compute_time_s``,
    ``accuracy`` (per output: see :meth:`StudyResult.accuracy`),
    ``accuracy_kind``, ``flexible_fraction`` (per wheel, the mean share of
    time in the flexible mode over the nodes, and in the deterministic run)
    and ``terrain``.
    """
    from terramech.results import WHEEL_LABELS

    spec = result.uncertainty
    failures = result.failures()
    out: dict = {
        "scenario": result.scenario.name,
        "method": spec.method,
    }
    if spec.method == "collocation":
        out.update(rule=spec.rule, order=spec.order)
    else:
        out.update(samples=spec.samples, seed=spec.seed, sampling=spec.sampling)
    out.update(
        parameters=[
            {"name": p.name, **_distribution(p.distribution), "inputs": p.size}
            for p in spec.parameters
        ],
        nodes_total=result.nodes.n_nodes,
        nodes_resumed=result.nodes_resumed,
        nodes_failed=sum(1 for i in failures if i >= 0),
        complete=result.complete,
        failures={str(i): m for i, m in list(failures.items())[:10]},
        wall_time_s=float(result.wall_time_s),
        compute_time_s=float(result.compute_time_s),
        accuracy_kind=(
            "relative change of the std from order - 1 (rms over time and wheels)"
            if spec.method == "collocation"
            else "relative standard error of the mean, 1 / sqrt(n)"
        ),
        accuracy={name: result.accuracy(name) for name in OUTPUTS},
    )
    flexible = result.mode_probability(Mode.FLEXIBLE).mean(axis=0)
    det = (result.deterministic["mode"] == Mode.FLEXIBLE).mean(axis=0)
    out["flexible_fraction"] = {
        w: {"expected": float(flexible[i]), "deterministic": float(det[i])}
        for i, w in enumerate(WHEEL_LABELS)
    }
    out["terrain"] = result.terrain
    return _finite_json(out)


def _distribution(d) -> dict:
    if isinstance(d, pc.Uniform):
        return {"distribution": "uniform", "low": d.low, "high": d.high}
    return {"distribution": "normal", "mean": d.mean, "std": d.std}


def _finite_json(value):
    if isinstance(value, dict):
        return {k: _finite_json(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite_json(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def write_study(out: str | os.PathLike, result: StudyResult) -> dict[str, Path]:
    """Write ``results.nc``, ``summary.json`` and the plots into ``out``.

    Every file is written to a temporary name and moved into place.

    Returns:
        The paths written, by kind.
    """
    from terramech.study_plots import plot_study

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ds = to_study_dataset(result)
    paths = {"results": out / "results.nc", "summary": out / "summary.json"}
    raw = {"node", "travel", "mode", "converged", *OUTPUTS}
    encoding = {
        name: {"zlib": True, "complevel": 1, "shuffle": True}
        for name in ds.data_vars
        if name in raw and "node" in ds[name].dims
    }
    with atomic_path(paths["results"]) as tmp:
        ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding)
    write_text(paths["summary"], json.dumps(study_summary(result), indent=2) + "\n")
    paths.update(plot_study(result, out))
    return paths
