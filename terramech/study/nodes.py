"""A study's nodes as model copies, run in lock-step chunks.

Each node is a deterministic scenario (:func:`terramech.scenario.nodes.scenarios_at`)
with its own model copy and, for a stochastic terrain, its own heightfield;
a chunk of nodes is one lock-step batch
(:func:`terramech.vehicle.batch.simulate_copies`). :func:`run_chunk` is what
an executor runs (:mod:`terramech.study.executors`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from terramech.errors import InputError
from terramech.scenario.build import ground_of
from terramech.scenario.document import Scenario
from terramech.scenario.nodes import scenarios_at
from terramech.vehicle.batch import Copy, simulate_copies
from terramech.vehicle.outputs import WHEEL_OUTPUTS
from terramech.vehicle.run import run_heightfield
from terramech.vehicle.terrain import Heightfield, Stochastic, karhunen_loeve, sample

__all__ = [
    "NOMINAL_ID",
    "ChunkFile",
    "ChunkJob",
    "ChunkReceipt",
    "every_of",
    "node_copies",
    "run_chunk",
    "run_nodes",
]

#: Id of the deterministic run among the nodes of a chunk.
NOMINAL_ID = -1

#: The results name of each wheel field a batch records (``load`` is
#: ``wheel_load``).
_WHEEL_NAMES = {o.field: o.name for o in WHEEL_OUTPUTS.values()}


def _grid_key(s: Scenario):
    v = s.vehicle
    return (
        float(v.cg_to_front_axle),
        float(v.cg_to_rear_axle),
        float(v.track_width),
        s.run,
        float(s.tire.radius),
        float(s.resolution),
        float(s.grade),
    )


def node_copies(scenarios: list[Scenario]) -> list[Copy]:
    """The model copies of deterministic scenarios, as a single run builds them.

    Each copy's heightfield is :func:`terramech.vehicle.run.run_heightfield` of its
    terrain; copies with the same terrain and extent share one, and the
    Karhunen-Loeve expansion of a stochastic terrain is computed once per
    grid and evaluated at each copy's coordinates xi (as
    :func:`terramech.vehicle.terrain.sample` does).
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
                kl = _node_kl(s.terrain, x, y)
                fields[base_key] = (flat, x, y, sample(s.terrain.mean, x, y), kl)
            flat, x, y, mean, kl = fields[base_key]
            heights = mean + kl.field(x, y, s.terrain.xi) + s.grade * x
            hf = Heightfield.from_heights(heights, flat.x_range, flat.y_range)
            shared[key] = hf
        elif hf is None:
            hf = run_heightfield(
                s.terrain,
                s.vehicle,
                s.run,
                radius=float(s.tire.radius),
                resolution=s.resolution,
                grade=s.grade,
            )
            shared[key] = hf
        copies.append(Copy(hf, s.vehicle, ground_of(s), s.run, grade=s.grade))
    return copies


def _node_kl(terrain: Stochastic, x: np.ndarray, y: np.ndarray):
    """The KL expansion on a node's grid; too many terms named by scenario key.

    The scenario's own grid was checked when it was parsed; a node with other
    correlation lengths or another extent resolves another number of terms.
    """
    try:
        return karhunen_loeve(terrain, (x[0], x[-1]), (y[0], y[-1]))
    except InputError as error:
        if error.parameter == "terrain.n_terms":
            raise error.named("terrain.kl_terms") from None
        raise


def every_of(scenario: Scenario) -> int:
    """Steps between recorded samples: the ``output_interval``, or every step."""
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
        Per-node arrays by name, each (m, ...): the outputs
        (:data:`~terramech.vehicle.outputs.OUTPUTS`), travel,
        mode, status, converged (m, T[, 4]), ``complete``, ``n_valid``,
        ``message`` (m,) and ``time`` (m, T).
    """
    every = every_of(scenario) if every is None else every
    copies = node_copies(scenarios_at(scenario, values))
    result = simulate_copies(copies, every=every, progress=progress, nthread=threads)
    arrays = {
        "time": np.broadcast_to(result.time, (result.n_copies, result.time.size)),
        "message": np.array(result.messages, dtype=str),
    }
    for name, array in result.arrays().items():
        arrays[_WHEEL_NAMES.get(name, name)] = array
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
        save_to: where the worker saves the chunk's arrays (and returns a
            :class:`ChunkReceipt`), or None to return them.
        batches: the sizes of the lock-step batches the chunk runs one
            after another (the same numbers: a node's run does not depend on
            its batch); None: one batch of all its nodes.
    """

    scenario: Scenario
    node_ids: np.ndarray
    values: list[dict]
    every: int
    threads: int = 1
    save_to: ChunkFile | None = None
    batches: tuple[int, ...] | None = None


@dataclass(frozen=True, eq=False)
class ChunkFile:
    """Where a worker saves its chunk (as ``Checkpoints.save`` does).

    Attributes:
        folder: the study's checkpoint folder, as the workers see it.
        key: the study's key.
        node_ids: the ids the chunk is stored by, (m,).
    """

    folder: str
    key: str
    node_ids: np.ndarray


@dataclass(frozen=True)
class ChunkReceipt:
    """What a worker sends back for a chunk it saved: the file, not the arrays.

    Attributes:
        path: the checkpoint file.
        wall_time_s: the chunk's run time [s].
    """

    path: str
    wall_time_s: float


def run_chunk(job: ChunkJob, progress=None) -> dict[str, np.ndarray] | ChunkReceipt:
    """Run one chunk (the function executors call); adds ``wall_time_s``.

    Returns:
        The chunk's arrays, or, for a job with ``save_to``, the receipt of
        the checkpoint file the arrays were saved in (where the executor
        runs the chunk in another process: its results stream to a file,
        not back through the executor).
    """
    start = time.perf_counter()
    m = len(job.values)
    sizes = (m,) if job.batches is None else job.batches
    if sum(sizes) != m:
        raise ValueError(f"a chunk of {m} nodes cut into batches of {sizes}")
    parts, first = [], 0
    for n in sizes:
        part, report = job.values[first : first + n], None
        if progress is not None:  # the fraction of the whole chunk done

            def report(f, first=first, n=n):
                progress((first + f * n) / m)

        parts.append(run_nodes(job.scenario, part, every=job.every, progress=report,
                               threads=job.threads))  # fmt: skip
        first += n
    arrays = parts[0] if len(parts) == 1 else {
        k: np.concatenate([p[k] for p in parts]) for k in parts[0]
    }  # fmt: skip
    arrays["wall_time_s"] = np.full(m, (time.perf_counter() - start) / m)
    if job.save_to is None:
        return arrays
    from terramech.study.checkpoints import Checkpoints

    f = job.save_to
    path = Checkpoints(f.folder, f.key, 0).save(f.node_ids, arrays)
    return ChunkReceipt(str(path), float(arrays["wall_time_s"].sum()))
