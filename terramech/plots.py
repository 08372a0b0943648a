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


def plot_chassis(ds, path: str | os.PathLike) -> None:
    """Chassis response of a run: heave, pitch, roll and the four bounces.

    Args:
        ds: a results dataset (:func:`terramech.results.to_dataset`).
        path: the PNG file (written atomically).
    """
    t = ds["time"].values
    fig, axes = plt.subplots(
        2, 2, figsize=(11, 7), sharex=True, constrained_layout=True
    )
    axes[0, 0].plot(t, ds["heave"].values * 1e3)
    axes[0, 0].set_ylabel("heave z2 [mm]")
    axes[0, 1].plot(t, np.degrees(ds["pitch"].values))
    axes[0, 1].set_ylabel("pitch [deg], + nose down")
    axes[1, 0].plot(t, np.degrees(ds["roll"].values))
    axes[1, 0].set_ylabel("roll [deg], + left up")
    for k, wheel in enumerate(ds["wheel"].values):
        axes[1, 1].plot(t, ds["bounce"].values[:, k] * 1e3, label=str(wheel))
    axes[1, 1].set_ylabel("wheel-centre height Z [mm]")
    axes[1, 1].legend(ncol=4)
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"Chassis response: {ds.attrs.get('scenario_name', '')}")
    _save(fig, path)


def plot_wheel(ds, path: str | os.PathLike, wheel: str = "FL") -> None:
    """One wheel's forces and mode over time.

    Args:
        ds: a results dataset.
        path: the PNG file (written atomically).
        wheel: FL, FR, RL or RR.
    """
    w = ds.sel(wheel=wheel)
    t = ds["time"].values
    fig, axes = plt.subplots(
        3, 2, figsize=(11, 9), sharex=True, constrained_layout=True
    )
    panels = [
        ("wheel_load", 1e-3, "tire load W [kN]"),
        ("sinkage", 1e3, "sinkage z0 [mm]"),
        ("tractive_force", 1e-3, "tractive force F [kN]"),
        ("drawbar_pull", 1e-3, "drawbar pull Fd [kN]"),
        ("torque", 1e-3, "torque T [kN m]"),
    ]
    for ax, (name, scale, label) in zip(axes.flat, panels, strict=False):
        ax.plot(t, w[name].values * scale, color="k", lw=1)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    ax = axes.flat[5]
    mode = w["mode"].values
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
    _save(fig, path)


def plot_comparison(mj, ode, path: str | os.PathLike, title: str = "") -> None:
    """Overlay the seven DOF of a MuJoCo run and an ODE run.

    Args:
        mj: the MuJoCo :class:`~terramech.car.CarResult`.
        ode: the ODE :class:`~terramech.car.CarResult`.
        path: the PNG file (written atomically).
        title: a title.
    """
    a, b = mj.dofs(), ode.dofs()
    fig, axes = plt.subplots(
        4, 2, figsize=(11, 11), sharex=True, constrained_layout=True
    )
    for ax, name in zip(axes.flat, a, strict=False):
        scale, unit = (
            (1e3, "mm") if name != "pitch" and name != "roll" else (57.29578, "deg")
        )
        ax.plot(mj.time, a[name] * scale, label="MuJoCo", lw=1.5)
        ax.plot(ode.time, b[name] * scale, "--", label="ODE", lw=1.2)
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(alpha=0.3)
    axes.flat[0].legend()
    axes.flat[-1].axis("off")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"MuJoCo against the hand-coded ODE: {title}")
    _save(fig, path)
