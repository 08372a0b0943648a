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

Importing this package loads nothing heavy: each name loads its module on
first use (a single run's plots do not pay for the study plots' scipy.stats,
the renderer or the viewers). The figures load matplotlib (without choosing
its backend); an OpenGL backend loads only when a frame is rendered.
"""

from terramech.lazy import lazy_exports

_EXPORTS = {
    "terramech.viz.plots": (
        "plot_chassis", "plot_comparison", "plot_demo", "plot_run", "plot_sweep",
        "plot_wheel",
    ),
    "terramech.viz.recording": ("Recording", "decimate", "load_recording"),
    "terramech.viz.render": ("Renderer", "render_file", "render_frames"),
    "terramech.viz.replay": ("Replay",),
    "terramech.viz.study_plots": (
        "plot_bands", "plot_modes", "plot_pdfs", "plot_study",
    ),
}  # fmt: skip

__getattr__, __dir__ = lazy_exports("terramech.viz", _EXPORTS, globals())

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
