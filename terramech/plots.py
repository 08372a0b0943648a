"""Figures (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

import os
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from terramech._io import atomic_path
from terramech.sweep import Sweep
from terramech.wheel import Mode

__all__ = ["MODE_COLORS", "plot_demo", "plot_sweep"]

#: Colours of the wheel modes, shared by every figure and the renderer.
MODE_COLORS = {
    Mode.AIRBORNE: "#9e9e9e",
    Mode.RIGID: "#1f77b4",
    Mode.FLEXIBLE: "#d62728",
}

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


def _save(fig, path: str | os.PathLike) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)


def plot_sweep(sweep: Sweep, path: str | os.PathLike) -> None:
    """Save one sweep as a PNG: sinkage, forces, torque and Fd/W.

    Args:
        sweep: the sweep to draw.
        path: the PNG file (written atomically).
    """
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), constrained_layout=True)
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
    _save(fig, path)


def plot_demo(load_sweep: Sweep, slip_sweeps: Sequence[Sweep], path: str | os.PathLike):
    """The demo figure: against load (mode, sinkage, forces) and against slip.

    Args:
        load_sweep: a sweep over the load.
        slip_sweeps: sweeps over the slip, one per load.
        path: the PNG file (written atomically).
    """
    fig, axes = plt.subplots(2, 3, figsize=(15, 8), constrained_layout=True)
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
    _save(fig, path)
