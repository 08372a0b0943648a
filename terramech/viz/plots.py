"""Figures of single wheels and single runs (PNG; no display, no backend switch).

- :func:`plot_sweep`, :func:`plot_demo`: one wheel against slip, load or
  moisture (:mod:`terramech.wheel.sweep`);
- :func:`plot_chassis`, :func:`plot_wheel`, :func:`plot_run`: a run's
  results, as a dataset (:func:`terramech.study.datasets.to_dataset`, or
  ``results.nc`` opened with xarray) or as its contents
  (:func:`terramech.study.datasets.run_contents`: no xarray needed);
- :func:`plot_comparison`: the MuJoCo car against the hand-coded ODE.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from terramech.vehicle.outputs import WHEEL_LABELS
from terramech.vehicle.result import CarResult
from terramech.viz.figures import MODE_COLORS, axis, figure, save_figure
from terramech.wheel.state import Mode
from terramech.wheel.sweep import Sweep

__all__ = [
    "plot_chassis",
    "plot_comparison",
    "plot_demo",
    "plot_run",
    "plot_sweep",
    "plot_wheel",
]

_LABELS = {
    "slip": "slip i [-]",
    "load": "wheel load W [kN]",
    "moisture": "moisture [%]",
}


def _x(sweep: Sweep) -> np.ndarray:
    return sweep.values / 1e3 if sweep.variable == "load" else sweep.values


def _mode_scatter(ax, sweep: Sweep, y: np.ndarray) -> None:
    for mode, color in MODE_COLORS.items():
        on = sweep.state.mode == mode
        if np.any(on):
            ax.scatter(
                _x(sweep)[on],
                y[on],
                s=10,
                color=color,
                label=mode.name.lower(),
                zorder=3,
            )


def plot_sweep(sweep: Sweep, path: str | os.PathLike) -> None:
    """Save one sweep as a PNG: sinkage, forces, torque and Fd/W.

    Args:
        sweep: the sweep to draw.
        path: the PNG file (written atomically).
    """
    fig, axes = figure(2, 2, (10, 7))
    s, x = sweep.state, _x(sweep)
    ax = axes[0, 0]
    ax.plot(x, s.sinkage * 1e3, color="k", lw=1)
    _mode_scatter(ax, sweep, s.sinkage * 1e3)
    ax.set_ylabel("sinkage z0 [mm]")
    ax.legend(title="mode")
    ax = axes[0, 1]
    ax.plot(x, s.tractive_force / 1e3, label="tractive force F")
    ax.plot(x, s.drawbar_pull / 1e3, label="drawbar pull Fd")
    ax.plot(x, s.resistance / 1e3, label="compaction resistance Rc")
    ax.set_ylabel("force [kN]")
    ax.legend()
    ax = axes[1, 0]
    ax.plot(x, s.torque / 1e3, color="C2")
    ax.set_ylabel("torque T [kN m]")
    ax = axes[1, 1]
    ax.plot(x, sweep.drawbar_pull_coefficient, color="C4")
    ax.set_ylabel("drawbar pull coefficient Fd/W [-]")
    for ax in axes.flat:
        ax.set_xlabel(_LABELS[sweep.variable])
        ax.grid(alpha=0.3)
    fig.suptitle(f"One wheel on {sweep.soil_name}: sweep over {sweep.variable}")
    save_figure(fig, path)


def plot_demo(load_sweep: Sweep, slip_sweeps: Sequence[Sweep], path: str | os.PathLike):
    """The demo figure: against load (mode, sinkage, forces) and against slip.

    Args:
        load_sweep: a sweep over the load.
        slip_sweeps: sweeps over the slip, one per load.
        path: the PNG file (written atomically).
    """
    fig, axes = figure(2, 3, (15, 8))
    s, x = load_sweep.state, _x(load_sweep)
    ax = axes[0, 0]
    ax.plot(
        x, s.critical_pressure / 1e3, color="k", lw=1, label="critical pressure p_cr"
    )
    p_agp = np.broadcast_to(load_sweep.tire.ground_pressure, x.shape) / 1e3
    ax.plot(x, p_agp, color="C1", ls="--", label="ground pressure p_agp")
    _mode_scatter(ax, load_sweep, s.critical_pressure / 1e3)
    ax.set_ylabel("p_cr [kPa]")
    ax.set_title("mode: rigid where p_cr < p_agp")
    ax.legend()
    ax = axes[0, 1]
    ax.plot(x, s.sinkage * 1e3, label="sinkage z0")
    ax.plot(x, s.deflection * 1e3, label="tire deflection")
    ax.set_ylabel("[mm]")
    ax.legend()
    ax = axes[0, 2]
    ax.plot(x, s.tractive_force / 1e3, label="tractive force F")
    ax.plot(x, s.drawbar_pull / 1e3, label="drawbar pull Fd")
    ax.plot(x, s.torque / 1e3, label="torque T [kN m]")
    ax.set_ylabel("[kN]")
    ax.legend()
    for ax in axes[0]:
        ax.set_xlabel(_LABELS["load"])
    for sw in slip_sweeps:
        label = f"W = {sw.load[0] / 1e3:.1f} kN"
        axes[1, 0].plot(sw.values, sw.drawbar_pull_coefficient, label=label)
        axes[1, 1].plot(sw.values, sw.state.tractive_force / 1e3, label=label)
        axes[1, 2].plot(sw.values, sw.state.torque / 1e3, label=label)
    axes[1, 0].set_ylabel("drawbar pull coefficient Fd/W [-]")
    axes[1, 1].set_ylabel("tractive force F [kN]")
    axes[1, 2].set_ylabel("torque T [kN m]")
    for ax in axes[1]:
        ax.set_xlabel(_LABELS["slip"])
        ax.legend()
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    fig.suptitle(f"One wheel on {load_sweep.soil_name}")
    save_figure(fig, path)


def _values(ds, name: str) -> np.ndarray:
    """A variable's values, of a dataset or of its contents (``Contents``)."""
    return np.asarray(ds[name])


def plot_chassis(ds, path: str | os.PathLike) -> None:
    """Chassis response of a run: heave, pitch, roll and the four bounces.

    Args:
        ds: a run's results: a dataset (:func:`terramech.study.datasets.to_dataset`)
            or its contents (:func:`terramech.study.datasets.run_contents`).
        path: the PNG file (written atomically).
    """
    t = _values(ds, "time")
    fig, axes = figure(2, 2, (11, 7), sharex=True)
    for ax, name in zip(axes.flat[:3], ("heave", "pitch", "roll"), strict=True):
        scale, label = axis(name)
        ax.plot(t, _values(ds, name) * scale)
        ax.set_ylabel(label)
    scale, label = axis("bounce")
    bounce = _values(ds, "bounce")
    for k, wheel in enumerate(_values(ds, "wheel")):
        axes[1, 1].plot(t, bounce[:, k] * scale, label=str(wheel))
    axes[1, 1].set_ylabel(label)
    axes[1, 1].legend(ncol=4)
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"Chassis response: {ds.attrs.get('scenario_name', '')}")
    save_figure(fig, path)


def plot_wheel(ds, path: str | os.PathLike, wheel: str = "FL") -> None:
    """One wheel's forces and mode over time.

    Args:
        ds: a run's results (a dataset or its contents, as :func:`plot_chassis`).
        path: the PNG file (written atomically).
        wheel: FL, FR, RL or RR.

    Raises:
        ValueError: ``wheel`` is none of the run's wheels.
    """
    wheels = [str(w) for w in _values(ds, "wheel")]
    if wheel not in wheels:
        raise ValueError(f"wheel must be one of {wheels}; got {wheel!r}")
    k = wheels.index(wheel)
    t = _values(ds, "time")
    fig, axes = figure(3, 2, (11, 9), sharex=True)
    panels = ("wheel_load", "sinkage", "tractive_force", "drawbar_pull", "torque")
    for ax, name in zip(axes.flat, panels, strict=False):
        scale, label = axis(name)
        ax.plot(t, _values(ds, name)[:, k] * scale, color="k", lw=1)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    ax = axes.flat[5]
    mode = _values(ds, "mode")[:, k]
    for m, color in MODE_COLORS.items():
        on = mode == m
        if np.any(on):
            ax.scatter(t[on], mode[on], s=4, color=color, label=m.name.lower())
    ax.set_yticks([m.value for m in Mode], [m.name.lower() for m in Mode])
    ax.set_ylabel("mode")
    ax.grid(alpha=0.3)
    for ax in axes[2]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"Wheel {wheel}: {ds.attrs.get('scenario_name', '')}")
    save_figure(fig, path)


def plot_comparison(
    mj: CarResult, ode: CarResult, path: str | os.PathLike, title: str = ""
) -> None:
    """Overlay the seven DOF of a MuJoCo run and an ODE run.

    Args:
        mj: the MuJoCo :class:`~terramech.vehicle.result.CarResult`.
        ode: the ODE :class:`~terramech.vehicle.result.CarResult`.
        path: the PNG file (written atomically).
        title: a title.
    """
    a, b = mj.dofs(), ode.dofs()
    fig, axes = figure(4, 2, (11, 11), sharex=True)
    for ax, name in zip(axes.flat, a, strict=False):
        scale, label = axis(name.split("_")[0])
        ax.plot(mj.time, a[name] * scale, label="MuJoCo", lw=1.5)
        ax.plot(ode.time, b[name] * scale, "--", label="ODE", lw=1.2)
        wheel = f" ({name[-2:].upper()})" if name.startswith("bounce") else ""
        ax.set_ylabel(label + wheel)
        ax.grid(alpha=0.3)
    axes.flat[0].legend()
    axes.flat[-1].axis("off")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"MuJoCo against the hand-coded ODE: {title}")
    save_figure(fig, path)


def plot_run(ds, out: str | os.PathLike) -> dict[str, Path]:
    """The figures of one run into a folder: ``chassis.png`` and ``wheel_fl.png``.

    Args:
        ds: a run's results (a dataset or its contents, as :func:`plot_chassis`).
        out: the folder.

    Returns:
        The paths, by kind (``chassis``, ``wheel``).
    """
    out = Path(out)
    paths = {"chassis": out / "chassis.png", "wheel": out / "wheel_fl.png"}
    plot_chassis(ds, paths["chassis"])
    plot_wheel(ds, paths["wheel"], wheel=WHEEL_LABELS[0])
    return paths
