"""What every figure shares: a figure without a backend, its colours, its labels.

Figures are ``matplotlib.figure.Figure`` objects made and saved without
pyplot, so drawing one neither needs a display nor switches the backend of
a notebook or an application (nothing here calls ``matplotlib.use``); the
PNG is rendered by Agg when it is written (:func:`save_figure`). Axis
labels and their scales come from the outputs' declarations
(:data:`terramech.vehicle.outputs.OUTPUTS`).
"""

from __future__ import annotations

import os

from matplotlib.figure import Figure

from terramech.files import atomic_path
from terramech.vehicle.outputs import OUTPUTS
from terramech.wheel.state import Mode

__all__ = ["MODE_COLORS", "axis", "figure", "save_figure"]

#: Colours of the wheel modes, shared by every figure and the renderer.
MODE_COLORS = {
    Mode.AIRBORNE: "#9e9e9e",
    Mode.RIGID: "#1f77b4",
    Mode.FLEXIBLE: "#d62728",
}


def figure(rows: int, cols: int, figsize: tuple[float, float], **subplots):
    """A constrained-layout figure and its axes (a 2-D array: ``squeeze=False``).

    Args:
        rows: rows of axes.
        cols: columns of axes.
        figsize: (width, height) [in].
        **subplots: passed to ``Figure.subplots`` (``sharex``, ...).
    """
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.subplots(rows, cols, squeeze=False, **subplots)


def axis(name: str) -> tuple[float, str]:
    """``(scale, label)`` to plot an output in readable units (SI times scale).

    >>> axis("sinkage")
    (1000.0, 'sinkage z0 [mm]')
    """
    output = OUTPUTS.get(name)
    if output is None:
        return 1.0, name
    return output.scale, output.label


def save_figure(fig: Figure, path: str | os.PathLike, dpi: int = 120) -> None:
    """Write a figure to a PNG atomically (a temporary file moved into place)."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi)
