"""Uncertainty studies: a model copy per node, lock-step chunks, statistics.

A scenario with an ``[uncertainty]`` table (:mod:`terramech.scenario.uncertainty`)
is a study: the car is run at every node (collocation) or sample (Monte
Carlo), in chunks (:mod:`terramech.study.nodes`) on an executor
(:mod:`terramech.study.executors`), each finished chunk saved
(:mod:`terramech.study.checkpoints`). The deterministic run (the scenario as
written) rides along in the first chunk as one more copy. The statistics
over the nodes are :mod:`terramech.study.moments`'; the results files
(``results.nc``, ``summary.json``) :mod:`terramech.study.datasets`' and
:mod:`terramech.study.write`'.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

import pc
from terramech.errors import InputError, check_integer
from terramech.folders import hold_folder
from terramech.progress import ProgressBar
from terramech.scenario.build import terrain_info
from terramech.scenario.document import Scenario
from terramech.scenario.nodes import nominal
from terramech.scenario.uncertainty import Nodes, Uncertainty
from terramech.study.checkpoints import Checkpoints, study_key
from terramech.study.executors import Executor, make_executor
from terramech.study.moments import moments, rms, sample_quantiles
from terramech.study.nodes import (
    NOMINAL_ID,
    ChunkFile,
    ChunkJob,
    ChunkReceipt,
    every_of,
    run_chunk,
)
from terramech.study.refine import Refinement, refine
from terramech.vehicle.run import run_heightfield
from terramech.vehicle.terrain import Stochastic
from terramech.wheel.lookup import IMPLEMENTATION
from terramech.wheel.state import Mode

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "QUANTILES",
    "QUANTILE_NAMES",
    "QUANTILE_SAMPLES",
    "TASK_COPY_STEPS",
    "StudyResult",
    "batches_per_task",
    "run_study",
]

#: The quantiles a study reports per output and time, and their suffixes in
#: the results files (``<name>_q05``, ...).
QUANTILES = (0.05, 0.5, 0.95)
QUANTILE_NAMES = ("q05", "q50", "q95")

#: Surrogate samples behind a collocation study's quantiles (a power of 2:
#: scrambled Sobol points): their sampling error is about 0.5 % of
#: probability at q = 5 %, and sorting them is most of the cost of writing
#: a small study's results.
QUANTILE_SAMPLES = 2048

#: Nodes per lock-step batch. Per node the soil solve costs little more in a
#: batch of 256 than of 64, and a chunk is what a checkpoint saves.
DEFAULT_CHUNK_SIZE = 64


@dataclass(frozen=True, eq=False)
class StudyResult:
    """A finished (or partly failed) study.

    Attributes:
        scenario: the scenario (with its ``uncertainty``).
        nodes: the nodes.
        time: recorded times [s], (T,).
        raw: per-node arrays by name, (n, T[, 4]) (see
            :func:`terramech.study.nodes.run_nodes`).
        deterministic: the deterministic run's arrays, (T[, 4]).
        wall_time_s: wall-clock time of this invocation [s].
        nodes_resumed: nodes loaded from checkpoints instead of run.
        compute_time_s: summed chunk run times, resumed chunks included [s].
        terrain: :func:`terramech.scenario.build.terrain_info` of the nominal grid.
        refinement: an adaptive study's refinement (what it reached and why
            it stopped), else None.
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
    refinement: Refinement | None = None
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

        The accuracy estimate is the std's change from the nested rule of
        the level below (sparse, adaptive), from the expansion truncated at
        half its order (tensor; NaN at order 0), or the standard error of the
        mean (Monte Carlo); :mod:`terramech.study.moments`. Samples where a
        node has no value are NaN.
        """
        if name not in self._stats:
            self._stats[name] = moments(self.uncertainty, self.nodes, self.raw[name])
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

        Collocation: the relative change of the std of
        :meth:`moments`' estimate. Monte Carlo: the relative standard error
        of the mean, 1 / sqrt(n).
        """
        mean, std, error = self.moments(name)
        scale = rms(std)
        if not np.isfinite(scale) or not np.isfinite(rms(error)):
            return None
        if scale <= 1e-12 * rms(mean):  # no spread: rounding noise, as in pc
            return 0.0
        return float(rms(error) / scale)

    def expansion(self, name: str, index: tuple[int, ...]) -> pc.Expansion:
        """The collocation expansion of one output element, e.g. (t, wheel)."""
        if self.method != "collocation":
            raise InputError(
                "method",
                f"must be 'collocation' for an expansion; got {self.method!r}. Use "
                "the node values (raw) of a Monte Carlo study directly.",
            )
        values = self.raw[name][(slice(None), *index)]
        return self.surrogate(values)

    def surrogate(self, values: np.ndarray) -> pc.Expansion:
        """The collocation surrogate of any values at the nodes, (n, ...).

        The adaptive grid's Smolyak pseudo-spectral expansion, else the
        pseudo-spectral projection on the study's grid with its degree and
        basis (what :meth:`expansion` fits to an output).

        Raises:
            terramech.errors.InputError: a Monte Carlo study.
        """
        spec = self.uncertainty
        if spec.method != "collocation":
            raise InputError(
                "method",
                f"must be 'collocation' for a surrogate; got {spec.method!r}. Use "
                "the runs (raw) of a Monte Carlo study directly.",
            )
        if spec.rule == "adaptive":
            return self.nodes.adaptive.expansion(values)
        return pc.fit_quadrature(
            spec.joint, self.nodes.grid, values, spec.degree(), spec.basis()
        )

    def quantiles(self, name: str) -> np.ndarray:
        """The 5, 50 and 95 % quantiles of an output, (3, T[, 4]).

        Monte Carlo: of the runs. Collocation: of :data:`QUANTILE_SAMPLES`
        scrambled-Sobol samples of the surrogate (seeded: the same study gives
        the same quantiles), whose own sampling error is at most about
        ``sqrt(q (1 - q) / n)`` of probability: 0.5 % at q = 5 %.
        NaN where a node has no value.
        """
        key = ("quantiles", name)
        if key not in self._stats:
            values = np.asarray(self.raw[name], dtype=float)
            valid = np.all(np.isfinite(values), axis=0)
            filled = np.where(np.isfinite(values), values, 0.0)
            if self.method == "montecarlo":
                samples = filled
            else:
                samples = self.surrogate(filled).sample(
                    QUANTILE_SAMPLES, seed=0, rule="sobol"
                )
            q = sample_quantiles(samples, QUANTILES)
            self._stats[key] = np.where(valid, q, np.nan)
        return self._stats[key]

    def samples(self, name: str, index: tuple[int, ...], n: int = 10_000):
        """Samples of an output element: the runs (Monte Carlo) or the surrogate.

        NaN where a node has no value there (it stopped early).
        """
        if self.method == "montecarlo":
            return self.raw[name][(slice(None), *index)]
        if not np.all(np.isfinite(self.raw[name][(slice(None), *index)])):
            return np.full(n, np.nan)
        return self.expansion(name, index).sample(n, seed=0, rule="sobol")


def _chunks(ids: list[int], size: int) -> list[list[int]]:
    return [ids[i : i + size] for i in range(0, len(ids), size)]


#: Copy-steps a task sent to other processes holds at least, where there
#: are enough nodes: a chunk of 64 nodes of 5 s runs at 1 ms, about a second
#: of work, some 300 times a dask task's round trip (3 ms).
TASK_COPY_STEPS = 64 * 5000

#: Tasks per worker a study is cut into at least (if it has the nodes): so
#: that the last tasks' tail, when fewer are left than workers, stays short.
TASKS_PER_SLOT = 4


def _tasks(batches: list, k: int, slots: int) -> list[list]:
    """The batches in tasks of ``k``, the last ``2 slots`` batches one to a task.

    The short tasks at the end keep the tail short, where fewer tasks are
    left than workers: it is one batch, not one task of ``k``.
    """
    if k == 1:
        return [[b] for b in batches]
    tail = min(len(batches), 2 * slots)
    head = batches[: len(batches) - tail]
    return [head[i : i + k] for i in range(0, len(head), k)] + [
        [b] for b in batches[len(batches) - tail :]
    ]


def batches_per_task(n_nodes: int, chunk_size: int, n_steps: int, slots: int) -> int:
    """Lock-step batches in one task of a study sent to ``slots`` workers.

    A task holds at least :data:`TASK_COPY_STEPS` copy-steps, so that the
    scheduler's cost per task stays under 1 % of the work even for short
    runs (64 nodes of 0.05 s are 0.15 s of work: 2 % for dask), and the
    study is still cut into :data:`TASKS_PER_SLOT` tasks per worker where
    it has the nodes. 1 for runs of 5 s at 1 ms.

    Args:
        n_nodes: nodes to run.
        chunk_size: nodes per lock-step batch.
        n_steps: steps of each run.
        slots: jobs the executor runs at once.
    """
    want = -(-TASK_COPY_STEPS // max(1, chunk_size * n_steps))
    most = n_nodes // max(1, chunk_size * TASKS_PER_SLOT * max(1, slots))
    return max(1, min(want, most))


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
            ``out/checkpoints`` and reused by the next run of the same study;
            the folder is held for the run (a second study there is refused,
            :class:`terramech.folders.FolderLock`). Nothing is written without
            it; call
            :func:`terramech.study.write.write_study` for the results).
        executor: a name for :func:`terramech.study.executors.make_executor`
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
        terramech.errors.InputError: a scenario without ``[uncertainty]``, a
            bad chunk size, thread count or executor; an ``out`` that cannot
            be written or is another run's.
    """
    spec = scenario.uncertainty
    if spec is None:
        raise InputError(
            "scenario",
            "needs an [uncertainty] table for a study; got a deterministic one. Use "
            "terramech.study.single.run_scenario for it.",
        )
    chunk_size = DEFAULT_CHUNK_SIZE if chunk_size is None else chunk_size
    check_integer(
        "chunk_size", chunk_size, 1,
        fix="Give the number of nodes per lock-step batch (default 64).",
    )  # fmt: skip
    check_integer(
        "threads", threads, 1,
        fix="Give MuJoCo's threads per lock-step batch (at most the machine's cores).",
    )  # fmt: skip
    log = log or (lambda message: None)
    start = time.perf_counter()
    every = every_of(scenario)
    own = not isinstance(executor, Executor)
    ex = make_executor(executor) if own else executor  # refused before any file
    folder = hold_folder(out, "out", log) if out is not None else None
    with contextlib.ExitStack() as stack:
        if own:
            stack.callback(ex.close)
        stack.enter_context(folder or contextlib.nullcontext())  # one study there
        runner = _NodeRunner(scenario, out, ex, chunk_size, threads, every, quiet,
                             log)  # fmt: skip
        refinement = None
        if spec.rule == "adaptive" and spec.method == "collocation":
            nodes, done, refinement = refine(spec, runner, log)
        else:
            nodes = spec.nodes()
            done = runner.run(nodes.points, [nodes.values(i) for i in
                                             range(nodes.n_nodes)])  # fmt: skip
        n = nodes.n_nodes
        raw = {k: np.stack([done[i][k] for i in range(n)]) for k in done[NOMINAL_ID]}
        deterministic = done[NOMINAL_ID]
        time_axis = np.asarray(deterministic.pop("time"))
        raw.pop("time")
        compute = float(np.sum(raw["wall_time_s"])) + float(
            deterministic["wall_time_s"]
        )
        terrain = _terrain_info(scenario)
        return StudyResult(
            scenario=scenario,
            nodes=nodes,
            time=time_axis,
            raw=raw,
            deterministic=deterministic,
            wall_time_s=time.perf_counter() - start,
            nodes_resumed=runner.resumed,
            compute_time_s=compute,
            terrain=terrain,
            refinement=refinement,
        )


class _NodeRunner:
    """Runs batches of a study's nodes in lock-step chunks, checkpointing each.

    A fixed-rule study runs one batch (all its nodes); an adaptive one a
    batch per refinement, each checkpointed in a folder of its own
    (``checkpoints`` for the first, ``checkpoints/refine-K`` for the K-th)
    under the key of its own nodes, so a resumed study reuses every batch
    that the same refinements ask for again. The deterministic run rides
    along in the first batch. Node ids are global: a batch's nodes follow
    those of the batches before it.
    """

    def __init__(self, scenario, out, ex, chunk_size, threads, every, quiet, log):
        self.scenario, self.out, self.ex = scenario, out, ex
        self.chunk_size, self.threads, self.every = chunk_size, threads, every
        self.quiet, self.log = quiet, log
        self.done: dict[int, dict[str, np.ndarray]] = {}
        self.batches = 0
        self.resumed = 0

    def run(self, points: np.ndarray, values: list[dict]) -> dict:
        """Run the nodes not run yet: ``points`` (n, d) are all nodes so far.

        Args:
            points: every node so far, in physical units; the batch is the
                rows from the number already done on.
            values: their scenario values, one dict per row.

        Returns:
            Every node's arrays so far, by global id (-1: the deterministic
            run).
        """
        first = sum(1 for i in self.done if i >= 0)
        batch = list(range(first, len(values)))
        scenario, log = self.scenario, self.log
        checkpoints, done = None, {}
        if self.out is not None:
            key = study_key(
                scenario.text, points[first:], self.every, f"wheel={IMPLEMENTATION}"
            )
            samples = scenario.run.n_steps // self.every + 1
            sub = "checkpoints" if self.batches == 0 else (
                f"checkpoints/refine-{self.batches}"
            )  # fmt: skip
            checkpoints = Checkpoints(Path(self.out) / sub, key, len(batch), samples,
                                      log)  # fmt: skip
            done = {(i + first if i >= 0 else i): v
                    for i, v in checkpoints.open().items()}  # fmt: skip
            if checkpoints.discarded:
                log(
                    f"removed {checkpoints.discarded} checkpoint files of another "
                    f"study in {checkpoints.folder}"
                )
        self.batches += 1
        resumed = sum(1 for i in done if i >= 0)
        if resumed:
            log(f"reused {resumed} nodes from checkpoints in {checkpoints.folder}")
        self.resumed += resumed
        todo = [i for i in batch if i not in done]
        groups = _chunks(todo, self.chunk_size)
        if NOMINAL_ID not in self.done and NOMINAL_ID not in done:
            if groups:
                groups[0] = [NOMINAL_ID, *groups[0]]
            else:
                groups = [[NOMINAL_ID]]
        # Where the chunks run in other processes, each saves its own
        # checkpoint and sends back only its path: the results stream to
        # per-chunk files, not through the executor.
        stream = checkpoints is not None and self.ex.ships_results

        def local(ids: np.ndarray) -> np.ndarray:  # the ids a chunk is stored by
            return np.where(ids >= 0, ids - first, ids)

        def save_to(g: list[int]) -> ChunkFile | None:
            if not stream:
                return None
            return ChunkFile(str(checkpoints.folder), checkpoints.key,
                             local(np.array(g)))  # fmt: skip

        k = 1
        if stream:  # tasks of several batches where the runs are short
            k = batches_per_task(len(todo), self.chunk_size, scenario.run.n_steps,
                                 self.ex.slots)  # fmt: skip
        tasks = _tasks(groups, k, self.ex.slots)
        groups = [[node for g in task for node in g] for task in tasks]
        jobs = [
            ChunkJob(
                scenario=scenario,
                node_ids=np.array(g),
                values=[{} if i == NOMINAL_ID else values[i] for i in g],
                every=self.every,
                threads=self.threads,
                save_to=save_to(g),
                batches=None if k == 1 else tuple(len(b) for b in task),
            )
            for g, task in zip(groups, tasks, strict=True)
        ]
        bar = ProgressBar(len(batch), resumed, enabled=not self.quiet)
        finished = float(resumed)

        def progress(index: int, fraction: float) -> None:
            real = sum(1 for i in groups[index] if i >= 0)
            bar.update(finished + fraction * real)

        try:
            for index, arrays in self.ex.map(run_chunk, jobs, progress):
                ids = jobs[index].node_ids
                if isinstance(arrays, ChunkReceipt):  # saved by the worker
                    _, arrays = checkpoints.load(arrays.path)
                elif checkpoints is not None:
                    checkpoints.save(local(ids), arrays)
                for j, node in enumerate(ids.tolist()):
                    done[int(node)] = {k: v[j] for k, v in arrays.items()}
                finished += sum(1 for i in ids if i >= 0)
                bar.update(finished, force=True)
        finally:
            bar.close()
        self.done.update(done)
        return self.done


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
