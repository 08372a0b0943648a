"""Figures of uncertainty studies, in the style of Li & Sandu's Figs. 8-21.

- :func:`plot_bands`: mean with a +-1 std band over time beside the
  deterministic run, for several studies at once (collocation beside Monte
  Carlo);
- :func:`plot_pdfs`: probability densities of an output at chosen times,
  Monte Carlo (a kernel density of the runs) beside collocation (a kernel
  density of 10 000 samples of the surrogate), as Fig. 12;
- :func:`plot_modes`: the probability of the flexible mode over time, per
  wheel, beside the deterministic run's mode;
- :func:`plot_study`: the standard set for one study.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from scipy.stats import gaussian_kde

from terramech.study.runner import StudyResult
from terramech.vehicle.outputs import WHEEL_LABELS
from terramech.viz.figures import MODE_COLORS, axis, figure, save_figure
from terramech.wheel.state import Mode

__all__ = ["plot_bands", "plot_modes", "plot_pdfs", "plot_study"]

_WHEELS = WHEEL_LABELS

_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")


def _label(result: StudyResult) -> str:
    spec = result.uncertainty
    if spec.method == "collocation":
        return f"PC {spec.rule} order {spec.order} ({result.nodes.n_nodes} nodes)"
    return f"MC {result.nodes.n_nodes} runs"


def _series(result: StudyResult, name: str, wheel: int | None, what: str):
    if what == "deterministic":
        values = result.deterministic[name]
    elif what == "mean":
        values = result.mean(name)
    else:
        values = result.std(name)
    return values if values.ndim == 1 else values[:, wheel]


def plot_bands(
    studies: Mapping[str, StudyResult] | StudyResult,
    names: Sequence[str],
    path: str | os.PathLike,
    *,
    wheel: str = "FL",
    title: str = "",
) -> None:
    """Mean +- std over time of some outputs, beside the deterministic run.

    Args:
        studies: one study, or several by legend label (e.g. PC and MC of one
            case); the deterministic run is taken from the first.
        names: outputs (:data:`terramech.vehicle.outputs.STATISTICS`), one
            panel each.
        path: the PNG file (written atomically).
        wheel: the wheel of the per-wheel outputs.
        title: the figure's title.
    """
    if isinstance(studies, StudyResult):
        studies = {_label(studies): studies}
    w = _WHEELS.index(wheel)
    rows = (len(names) + 1) // 2
    fig, axes = figure(rows, 2 if len(names) > 1 else 1, (11, 2.8 * rows + 0.6),
                       sharex=True)  # fmt: skip
    first = next(iter(studies.values()))
    for ax, name in zip(axes.flat, names, strict=False):
        scale, ylabel = axis(name)
        t = first.time
        det = _series(first, name, w, "deterministic") * scale
        ax.plot(t, det, color="k", lw=1.0, label="deterministic")
        for k, (label, study) in enumerate(studies.items()):
            mean = _series(study, name, w, "mean") * scale
            std = _series(study, name, w, "std") * scale
            color = _COLORS[k % len(_COLORS)]
            ax.plot(study.time, mean, color=color, lw=1.2, ls="--" if k else "-",
                    label=f"{label}: mean")  # fmt: skip
            ax.fill_between(study.time, mean - std, mean + std, color=color,
                            alpha=0.25 if k == 0 else 0.15, lw=0,
                            label=f"{label}: mean +- std")  # fmt: skip
        per_wheel = first.deterministic[name].ndim == 2
        ax.set_ylabel(f"{ylabel}{f' ({wheel})' if per_wheel else ''}")
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(names) :]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=7, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or f"Mean +- std: {first.scenario.name}")
    save_figure(fig, path)


def plot_pdfs(
    studies: Mapping[str, StudyResult] | StudyResult,
    name: str,
    times: Sequence[float],
    path: str | os.PathLike,
    *,
    wheel: str = "FL",
    title: str = "",
) -> None:
    """Probability densities of one output at chosen times (Fig. 12).

    Monte Carlo: a Gaussian kernel density of the runs; collocation: one of
    10 000 samples of the surrogate
    (:meth:`~terramech.study.runner.StudyResult.samples`). An output
    that is constant over the nodes at a time is drawn as a vertical line.

    Args:
        studies: one study, or several by legend label.
        name: the output.
        times: the times [s] (the nearest recorded samples are used).
        path: the PNG file.
        wheel: the wheel of a per-wheel output.
        title: the figure's title.
    """
    if isinstance(studies, StudyResult):
        studies = {_label(studies): studies}
    w = _WHEELS.index(wheel)
    scale, xlabel = axis(name)
    fig, axes = figure(1, len(times), (3.6 * len(times), 3.4))
    for ax, t in zip(axes[0], times, strict=True):
        for k, (label, study) in enumerate(studies.items()):
            i = int(np.argmin(np.abs(study.time - t)))
            index = (i, w) if study.raw[name].ndim == 3 else (i,)
            x = np.asarray(study.samples(name, index), dtype=float) * scale
            color = _COLORS[k % len(_COLORS)]
            if not np.all(np.isfinite(x)):  # a node stopped before this time
                ax.plot([], [], color=color, label=f"{label}: no value (a run stopped)")
                continue
            if x.size < 2 or np.ptp(x) <= 1e-12 * max(np.max(np.abs(x)), 1e-300):
                ax.axvline(x[0], color=color, label=label)
                continue
            grid = np.linspace(x.min(), x.max(), 200)
            pad = 0.1 * (grid[-1] - grid[0])
            grid = np.linspace(grid[0] - pad, grid[-1] + pad, 240)
            ax.plot(grid, gaussian_kde(x)(grid), color=color, ls="--" if k else "-",
                    label=label)  # fmt: skip
        ax.set_title(f"t = {study.time[i]:.2f} s", fontsize=9)
        ax.set_xlabel(xlabel)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("probability density")
    axes[0, 0].legend(fontsize=7)
    first = next(iter(studies.values()))
    fig.suptitle(title or f"PDF of {name}: {first.scenario.name}")
    save_figure(fig, path)


def plot_modes(study: StudyResult, path: str | os.PathLike, *, title: str = "") -> None:
    """The rigid/flexible mode over time: P(flexible) per wheel, and deterministic.

    Args:
        study: the study.
        path: the PNG file.
        title: the figure's title.
    """
    fig, axes = figure(4, 1, (10, 7), sharex=True)
    axes = axes[:, 0]
    t = study.time
    p_flex = study.mode_probability(Mode.FLEXIBLE)
    p_rigid = study.mode_probability(Mode.RIGID)
    det = study.deterministic["mode"]
    for w, ax in enumerate(axes):
        ax.plot(t, p_flex[:, w], color=MODE_COLORS[Mode.FLEXIBLE],
                label="P(flexible)")  # fmt: skip
        ax.plot(t, p_rigid[:, w], color=MODE_COLORS[Mode.RIGID], lw=0.8,
                label="P(rigid)")  # fmt: skip
        flexible = (det[:, w] == Mode.FLEXIBLE).astype(float)
        ax.step(t, flexible, where="mid", color="k", lw=0.8, ls=":",
                label="deterministic: flexible = 1")  # fmt: skip
        ax.set_ylim(-0.05, 1.05)
        ax.set_ylabel(_WHEELS[w])
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3, loc="upper right")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title or f"Wheel mode over time: {study.scenario.name}")
    save_figure(fig, path)


def plot_study(
    study: StudyResult, out: str | os.PathLike, prefix: str = ""
) -> dict[str, Path]:
    """The standard figures of one study into a folder.

    ``chassis.png`` (heave, pitch, roll, rear-right bounce), ``wheel_fl.png``
    (the front-left wheel's sinkage, resistance, tractive force, drawbar pull,
    torque and load), ``modes.png`` and ``pdf_fl.png`` (the front-left
    drawbar pull's densities at three times).

    Returns:
        The paths, by kind.
    """
    out = Path(out)
    paths = {
        "chassis": out / f"{prefix}chassis.png",
        "wheel": out / f"{prefix}wheel_fl.png",
        "modes": out / f"{prefix}modes.png",
        "pdf": out / f"{prefix}pdf_fl.png",
    }
    plot_bands(study, ["heave", "pitch", "roll", "bounce"], paths["chassis"],
               wheel="RR")  # fmt: skip
    plot_bands(
        study,
        ["sinkage", "resistance", "tractive_force", "drawbar_pull", "torque",
         "wheel_load"],
        paths["wheel"],
    )  # fmt: skip
    plot_modes(study, paths["modes"])
    t_end = float(study.time[-1])
    times = [t_end / 4, t_end / 2, t_end]
    plot_pdfs(study, "drawbar_pull", times, paths["pdf"])
    return paths
