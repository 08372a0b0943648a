"""Visualisation: figures, offscreen rendering and interactive replays.

- :mod:`~terramech.viz.figures`: what every figure shares (no pyplot, no
  backend switch: a figure is rendered by Agg when it is written);
- :mod:`~terramech.viz.plots`: single wheels and single runs;
- :mod:`~terramech.viz.study_plots`: uncertainty studies, in the style of the
  paper's figures;
- :mod:`~terramech.viz.recording`: a recorded run, ready to draw;
- :mod:`~terramech.viz.gl`, :mod:`~terramech.viz.decorations`,
  :mod:`~terramech.viz.render`: offscreen frames, GIFs and MP4s;
- :mod:`~terramech.viz.replay`: MuJoCo's viewer, or its web viewer.

Importing this package loads matplotlib (without choosing its backend) and,
through the study layer, MuJoCo; an OpenGL backend loads only when a frame
is rendered.
"""

from terramech.viz.plots import (
    plot_chassis,
    plot_comparison,
    plot_demo,
    plot_run,
    plot_sweep,
    plot_wheel,
)
from terramech.viz.recording import Recording, decimate, load_recording
from terramech.viz.render import Renderer, render_file, render_frames
from terramech.viz.replay import Replay
from terramech.viz.study_plots import plot_bands, plot_modes, plot_pdfs, plot_study

__all__ = [
    "Recording",
    "Renderer",
    "Replay",
    "decimate",
    "load_recording",
    "plot_bands",
    "plot_chassis",
    "plot_comparison",
    "plot_demo",
    "plot_modes",
    "plot_pdfs",
    "plot_run",
    "plot_study",
    "plot_sweep",
    "plot_wheel",
    "render_file",
    "render_frames",
]
