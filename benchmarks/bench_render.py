"""Offscreen rendering speed: frames per second at 640 x 480.

Run: ``.venv/bin/python benchmarks/bench_render.py [--quick] [--results FILE]
[--json FILE]``.

Renders frames of a recorded run (by default Set C light cargo at 20 m/s,
5 s, simulated first: its heightfield is 133 x 2153 points; ``--quick``
simulates 1 s) with :class:`terramech.viz.render.Renderer` and reports frames
per second for:

1. ``fast``: the default quality, shadows off, no multisampling, the terrain
   thinned to at most 40 000 drawn points (the aim: 20 fps or more);
2. ``fast_full_terrain``: the same with every terrain grid point drawn;
3. ``high``: shadows, 4x multisampling, every grid point;
4. ``mp4``: a whole-run MP4 at 20 fps through :func:`render_file`
   (rendering and H.264 encoding together).

Every frame includes the decorations and the text overlay. One run of
each; the machine is shared and noisy.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from terramech.scenario import load_scenario, parse_scenario
from terramech.study.datasets import to_dataset
from terramech.study.single import run_scenario
from terramech.viz.recording import load_recording
from terramech.viz.render import Renderer, render_file

WIDTH, HEIGHT = 640, 480


def _results(folder: Path, quick: bool) -> Path:
    scenario = load_scenario("builtin:set-c-light-20")
    if quick:
        scenario = parse_scenario(
            scenario.text.replace("duration = 5.0", "duration = 1.0"),
            name=scenario.name,
        )
    run = run_scenario(scenario)
    path = folder / "results.nc"
    to_dataset(run[0], scenario, wall_time_s=run[1]).to_netcdf(path, engine="netcdf4")
    return path


def _fps(recording, frames: int, **options) -> tuple[float, Renderer]:
    times = np.linspace(recording.start, recording.end, frames)
    with Renderer(recording, width=WIDTH, height=HEIGHT, **options) as r:
        r.render(times[0])  # warm up: the first frame uploads the scene
        start = time.perf_counter()
        for t in times:
            r.render(t)
        return frames / (time.perf_counter() - start), r


def main(argv: list[str] | None = None) -> dict[str, float]:
    """Measure and print; returns the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a 1 s run, 20 frames")
    parser.add_argument("--results", metavar="FILE", help="render this results.nc")
    parser.add_argument("--json", metavar="FILE", help="also write the figures here")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(args.results) if args.results else _results(Path(tmp), args.quick)
        rec = load_recording(path)
        frames = 20 if args.quick else 60
        fast, r = _fps(rec, frames)
        full, _ = _fps(rec, frames, terrain_stride=1)
        high, _ = _fps(rec, max(5, frames // 4), quality="high")
        start = time.perf_counter()
        n = render_file(rec, Path(tmp) / "run.mp4", fps=20, width=WIDTH, height=HEIGHT)
        mp4 = n / (time.perf_counter() - start)

    hf = rec.heightfield
    figures = {
        "width": WIDTH,
        "height": HEIGHT,
        "terrain_points": hf.nrow * hf.ncol,
        "fast_terrain_stride": r.terrain_stride,
        "fast_fps": fast,
        "fast_full_terrain_fps": full,
        "high_fps": high,
        "mp4_frames": n,
        "mp4_fps": mp4,
    }
    print(
        f"{rec.label}: {rec.duration:g} s, heightfield {hf.nrow} x {hf.ncol}; "
        f"{WIDTH} x {HEIGHT}, {r.backend.name} ({r.backend.renderer or 'not probed'})"
    )
    print(f"  fast (no shadows, terrain every {r.terrain_stride}) {fast:6.1f} fps")
    print(f"  fast, every terrain point           {full:6.1f} fps")
    print(f"  high (shadows, 4x MSAA, every point) {high:6.1f} fps")
    print(f"  MP4 of the run ({n} frames, render + encode) {mp4:6.1f} fps")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=2)
    return figures


if __name__ == "__main__":
    main()
