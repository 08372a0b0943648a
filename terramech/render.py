"""Pictures and videos of a recorded car run, rendered offscreen.

A frame shows the terrain heightfield the run drove on, the car placed at
each recorded time where its wheels read the terrain, each tire in the
colour of its mode (:data:`terramech.plots.MODE_COLORS`: airborne grey, rigid
blue, flexible red), an arrow up from each contact point for the tire load W
and one along the ground for the drawbar pull Fd (both scaled once per run,
the scale in the legend), and a text overlay with the time, the speed and
each wheel's load, pull and mode. The default camera ``"track"`` follows the
chassis from the scene's default viewing angle.

>>> import numpy as np
>>> from terramech.render import nice_scale
>>> nice_scale(9000.0), nice_scale(2.3e3), nice_scale(0.0)
(10000.0, 2500.0, 0.0)
>>> nice_scale(5.9e3 / 1.5)
4000.0

Typical use::

    with Renderer("out/results.nc", width=640, height=480) as r:
        png = r.render(1.25)                      # (480, 640, 3) uint8
    frames = render_frames("out/results.nc", [0.0, 0.5, 1.0])  # (3, 480, 640, 3)
    render_file("out/results.nc", "run.mp4", fps=20)

Choosing the OpenGL backend
---------------------------
MuJoCo picks the GL context class of ``mujoco.Renderer`` from ``MUJOCO_GL``
once, when ``mujoco`` is first imported, and terramech's car and terrain
modules import mujoco (so does pytest collecting this package). This module
does not depend on that: :class:`Renderer` creates its own context from the
backend module named in :data:`BACKENDS` (``mujoco.egl``, ``mujoco.osmesa``,
``mujoco.glfw``) whatever mujoco chose at import, and draws through its own
``MjrContext`` (which the text overlay needs anyway). One constraint is left,
PyOpenGL's: a process can use one GL platform only, fixed by the first
backend module imported (it sets ``PYOPENGL_PLATFORM``). So
:func:`choose_backend` takes, in order: the ``backend`` argument;
``MUJOCO_GL`` when it names a backend (the user's choice); the platform
already fixed by ``PYOPENGL_PLATFORM``; else the first of EGL then OSMesa
that opens a context in a child process (about 0.5 s each, once per
process). When none works, :class:`BackendError` says what each attempt
reported and which packages provide them. Setting ``MUJOCO_GL`` in
``terramech/__init__.py`` is therefore unnecessary; on a desktop it would
also move users' own ``mujoco.Renderer`` off their display's GLFW. The
interactive viewers (:mod:`terramech.replay`) use GLFW through MuJoCo's C++
viewer and are unaffected either way.

Speed
-----
The heightfield's triangles dominate the cost of a frame on a software
renderer. Measured on this project's 2-vCPU machine (Mesa llvmpipe through
EGL, shared and noisy) at 640 x 480 with ``benchmarks/bench_render.py`` on
Set C light cargo at 20 m/s (5 s, a 133 x 2153 heightfield): the ``"fast"``
quality (the default: no shadows, no multisampling, the terrain drawn from
every k-th grid point so that at most :data:`FAST_TERRAIN_POINTS` are drawn,
k = 3 here) renders about 30 frames per second, 18 to 24 with k = 2 and
about 9 with every point; ``"high"`` (shadows, 4x multisampling, every grid
point) about 2, for stills. Each drawn vertex is a driven grid height
whatever k; between vertices the drawn surface is interpolated over k cells
instead of one, which on the default 0.05 m grid with k = 3 moves it by under
0.1 mm on the built-in sine and under 1 cm on the built-in 0.1 m bumps.
``terrain_stride=1`` (``--terrain-stride 1``) draws the driven grid itself.
"""

from __future__ import annotations

import contextlib
import importlib
import math
import os
import subprocess
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from terramech.replay import Recording, load_recording

__all__ = [
    "ARROW_LENGTH",
    "AUTO_BACKENDS",
    "BACKENDS",
    "CAMERAS",
    "FAST_TERRAIN_POINTS",
    "QUALITIES",
    "SUFFIXES",
    "ArrowScales",
    "Backend",
    "BackendError",
    "Quality",
    "Renderer",
    "add_decorations",
    "auto_stride",
    "check_camera",
    "check_output",
    "choose_backend",
    "legend_text",
    "nice_scale",
    "overlay_text",
    "render_file",
    "render_frames",
    "rgba",
    "set_camera",
    "video_times",
]

#: Offscreen GL backends by name: the module providing each ``GLContext``.
BACKENDS = {"egl": "mujoco.egl", "osmesa": "mujoco.osmesa", "glfw": "mujoco.glfw"}

#: What :func:`choose_backend` tries, in order, when nothing else decides.
AUTO_BACKENDS = ("egl", "osmesa")

#: Where each backend comes from on Debian, for the error message.
_PACKAGES = {
    "egl": "libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1",
    "osmesa": "libosmesa6",
    "glfw": "a display (DISPLAY) and libglfw3",
}

#: Cameras besides the model's own: ``"track"`` follows the chassis.
CAMERAS = ("track",)

#: Output suffixes and what they hold.
SUFFIXES = {".png": "one frame", ".gif": "the whole run", ".mp4": "the whole run"}

#: Most heightfield points the "fast" quality draws.
FAST_TERRAIN_POINTS = 40_000

#: Longest arrow [m]: the run's largest load (or pull) is at most this long.
ARROW_LENGTH = 1.5

#: Distance of the tracking camera from the chassis [m].
TRACK_DISTANCE = 8.0

_LOAD_RGBA = (0.98, 0.82, 0.15, 1.0)
_PULL_RGBA = (0.2, 0.85, 0.35, 1.0)


class BackendError(RuntimeError):
    """No offscreen OpenGL backend works; the message says what each reported."""


@dataclass(frozen=True)
class Quality:
    """How well to draw.

    Attributes:
        shadows: cast shadows (about half the frame rate).
        multisamples: MSAA samples of the offscreen buffer (0: none).
        terrain_points: most heightfield points drawn (None: all).
    """

    shadows: bool
    multisamples: int
    terrain_points: int | None


#: The qualities by name.
QUALITIES = {
    "fast": Quality(shadows=False, multisamples=0, terrain_points=FAST_TERRAIN_POINTS),
    "high": Quality(shadows=True, multisamples=4, terrain_points=None),
}


# --------------------------------------------------------------------------
# The backend.


@dataclass(frozen=True)
class Backend:
    """The OpenGL backend chosen.

    Attributes:
        name: a key of :data:`BACKENDS`.
        renderer: the GL renderer string the probe saw ("" if not probed).
        skipped: ``(name, reason)`` of the backends tried before it.
    """

    name: str
    renderer: str = ""
    skipped: tuple[tuple[str, str], ...] = ()


_PROBE = """
import os, sys
os.environ["MUJOCO_GL"] = sys.argv[1]
os.environ.pop("PYOPENGL_PLATFORM", None)
import mujoco
ctx = mujoco.GLContext(16, 16)
ctx.make_current()
con = mujoco.MjrContext(mujoco.MjModel.from_xml_string("<mujoco/>"), 100)
from OpenGL import GL
print(GL.glGetString(GL.GL_RENDERER).decode())
con.free()
ctx.free()
"""

_chosen: Backend | None = None


def _probe(name: str, timeout: float = 60.0) -> tuple[bool, str]:
    """Try a backend in a child process: ``(ok, renderer or reason)``."""
    env = dict(os.environ)
    env.pop("PYOPENGL_PLATFORM", None)
    try:
        done = subprocess.run(
            [sys.executable, "-c", _PROBE, name],
            capture_output=True,
            text=True,
            timeout=timeout,
            env=env,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired) as error:
        return False, f"{type(error).__name__}: {error}"
    if done.returncode == 0:
        return True, done.stdout.strip()
    lines = [s for s in done.stderr.strip().splitlines() if s.strip()]
    return False, (lines[-1] if lines else f"exit status {done.returncode}")


def choose_backend(
    backend: str | None = None, candidates: Sequence[str] = AUTO_BACKENDS
) -> Backend:
    """The offscreen OpenGL backend to render with (see the module docstring).

    Args:
        backend: a key of :data:`BACKENDS` to use as it is, or None.
        candidates: what to probe, in order, when nothing else decides.

    Returns:
        The backend; an automatic choice is cached for the process.

    Raises:
        ValueError: for an unknown backend name (argument or ``MUJOCO_GL``).
        BackendError: when no candidate opens a context.
    """
    global _chosen
    if backend is not None:
        return Backend(_backend_name(backend, "backend"))
    env = os.environ.get("MUJOCO_GL", "").strip().lower()
    if env:
        return Backend(_backend_name(env, "MUJOCO_GL"))
    platform = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    if platform in BACKENDS:
        return Backend(platform)
    if _chosen is not None and tuple(candidates) == AUTO_BACKENDS:
        return _chosen
    skipped = []
    for name in candidates:
        ok, text = _probe(_backend_name(name, "candidates"))
        if ok:
            chosen = Backend(name, renderer=text, skipped=tuple(skipped))
            if tuple(candidates) == AUTO_BACKENDS:
                _chosen = chosen
            return chosen
        skipped.append((name, text))
    tried = "; ".join(f"{n}: {why}" for n, why in skipped)
    need = "; ".join(f"{n} needs {_PACKAGES[n]}" for n, _ in skipped)
    raise BackendError(
        f"no offscreen OpenGL backend works here ({tried}). Install one ({need} "
        "on Debian), or set MUJOCO_GL to egl, osmesa or glfw."
    )


def _backend_name(name: str, what: str) -> str:
    key = str(name).strip().lower()
    if key not in BACKENDS:
        raise ValueError(
            f"{what} must be one of {', '.join(BACKENDS)}; got {name!r}. Unset it to "
            "choose automatically (EGL, else OSMesa)."
        )
    return key


def _gl_context(backend: Backend, width: int, height: int):
    try:
        module = importlib.import_module(BACKENDS[backend.name])
        context = module.GLContext(width, height)
        context.make_current()
    except Exception as error:  # the GL stack's errors are of many kinds
        raise BackendError(
            f"the {backend.name} OpenGL backend failed in this process "
            f"({type(error).__name__}: {error}). Set MUJOCO_GL to another of "
            f"{', '.join(BACKENDS)}, or install {_PACKAGES[backend.name]}."
        ) from None
    return context


# --------------------------------------------------------------------------
# Drawing helpers, shared with the interactive replay.


def rgba(color: str, alpha: float = 1.0) -> tuple[float, float, float, float]:
    """A ``#rrggbb`` colour as RGBA floats in [0, 1].

    >>> rgba("#ff8000")
    (1.0, 0.5019607843137255, 0.0, 1.0)
    """
    h = color.lstrip("#")
    return (int(h[0:2], 16) / 255, int(h[2:4], 16) / 255, int(h[4:6], 16) / 255, alpha)


def _mode_rgba() -> dict[int, tuple[float, float, float, float]]:
    from terramech.plots import MODE_COLORS

    return {int(mode): rgba(color) for mode, color in MODE_COLORS.items()}


def nice_scale(force: float) -> float:
    """The smallest round number (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 x 10^n) >= ``force``.

    Zero for zero (or a non-finite value).
    """
    force = abs(float(force))
    if not force > 0.0 or not math.isfinite(force):
        return 0.0
    exponent = math.floor(math.log10(force))
    for mantissa in (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0):
        value = mantissa * 10.0**exponent
        if value >= force * (1 - 1e-12):
            return value
    return 10.0 ** (exponent + 1)


@dataclass(frozen=True)
class ArrowScales:
    """Newtons per metre of arrow, fixed for a whole run (0: no arrows).

    Round numbers (:func:`nice_scale`) chosen so that the run's largest force
    is drawn at most :data:`ARROW_LENGTH` long.

    Attributes:
        load: tire load per metre of arrow [N/m].
        pull: drawbar pull per metre of arrow [N/m].
    """

    load: float
    pull: float

    @classmethod
    def of(cls, recording: Recording) -> ArrowScales:
        """Scales so that the run's largest force is at most an arrow long."""
        return cls(
            load=nice_scale(
                np.max(np.abs(recording.wheel_load), initial=0.0) / ARROW_LENGTH
            ),
            pull=nice_scale(
                np.max(np.abs(recording.drawbar_pull), initial=0.0) / ARROW_LENGTH
            ),
        )


def _kn(force: float) -> str:
    return f"{force / 1e3:g} kN"


def legend_text(scales: ArrowScales) -> str:
    """The legend as text lines (for viewers without coloured swatches)."""
    lines = ["tires: airborne grey, rigid blue, flexible red"]
    if scales.load:
        lines.append(f"yellow arrow: wheel load, 1 m = {_kn(scales.load)}")
    if scales.pull:
        lines.append(f"green arrow: drawbar pull, 1 m = {_kn(scales.pull)}")
    return "\n".join(lines)


def overlay_text(recording: Recording, index: int, clock=None) -> tuple[str, str]:
    """The text overlay at one sample: (labels, values) columns."""
    v = recording.values_at(index)
    labels = ["time", "speed"]
    values = [f"{v['time']:.3f} s", f"{v['speed']:.1f} m/s"]
    for k, wheel in enumerate(recording.wheels):
        labels.append(wheel)
        load, pull = v["wheel_load"][k] / 1e3, v["drawbar_pull"][k] / 1e3
        values.append(f"W {load:5.2f} kN  Fd {pull:5.2f} kN  {v['mode'][k]}")
    if clock is not None:
        labels.append("playback")
        state = "playing" if clock.playing else "paused"
        values.append(f"{state} x{clock.speed:g} (space, arrows, [ ])")
    return "\n".join(labels), "\n".join(values)


def check_camera(model, camera: str) -> int:
    """The model camera id of ``camera`` (-1 for "track"); ValueError if unknown."""
    names = [model.camera(i).name for i in range(model.ncam)]
    if camera in CAMERAS:
        return -1
    if camera in names:
        return names.index(camera)
    raise ValueError(
        f"camera must be one of {', '.join((*CAMERAS, *names))}; got {camera!r}. "
        "'track' follows the chassis."
    )


def set_camera(cam, model, camera: str) -> None:
    """Point an ``MjvCamera`` at the car: tracking, or a model camera."""
    import mujoco

    cid = check_camera(model, camera)
    if cid < 0:
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = model.body("chassis").id
        cam.fixedcamid = -1
        cam.distance = TRACK_DISTANCE
        cam.azimuth = float(model.vis.global_.azimuth)
        cam.elevation = float(model.vis.global_.elevation)
    else:
        cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        cam.fixedcamid = cid


def auto_stride(
    hf, stride: int | None, points: int | None = FAST_TERRAIN_POINTS
) -> int:
    """The terrain stride: ``stride`` if given, else the least k drawing <= points.

    >>> from types import SimpleNamespace
    >>> auto_stride(SimpleNamespace(nrow=133, ncol=2153), None)
    3
    """
    if stride is not None:
        if isinstance(stride, bool) or not isinstance(stride, int | np.integer):
            raise ValueError(f"terrain_stride must be an integer >= 1; got {stride!r}.")
        if stride < 1:
            raise ValueError(f"terrain_stride must be an integer >= 1; got {stride!r}.")
        return int(stride)
    if points is None:
        return 1
    k = 1
    while math.ceil(hf.nrow / k) * math.ceil(hf.ncol / k) > points:
        k += 1
    return k


def _next_geom(scene):
    if scene.ngeom >= scene.maxgeom:
        raise RuntimeError(
            f"the scene holds {scene.maxgeom} geoms and is full; cannot add the "
            "decorations. Build the scene with a larger maxgeom."
        )
    geom = scene.geoms[scene.ngeom]
    scene.ngeom += 1
    return geom


def _label(geom, objid: int, segid: int, category) -> None:
    import mujoco

    geom.objtype = (
        mujoco.mjtObj.mjOBJ_GEOM if objid >= 0 else mujoco.mjtObj.mjOBJ_UNKNOWN
    )
    geom.objid = objid
    geom.category = category
    geom.segid = segid


def add_decorations(
    scene, model, data, recording: Recording, index: int, scales
) -> None:
    """Add tire colours and force arrows for one sample to an ``MjvScene``.

    Each tire gets a shell in its mode's colour, 1 cm larger than the tire
    (attributed to the tire geom, so segmentation finds it there); the load
    arrow rises from the contact point (the wheel's x, y and the recorded
    terrain height), beside the tire, and the drawbar-pull arrow runs along
    +x (forward) from there.

    Args:
        scene: the scene (after ``mjv_updateScene``, or a viewer's user scene).
        model: the model.
        data: its data, posed at the sample.
        recording: the recording.
        index: the sample.
        scales: :class:`ArrowScales`.

    Raises:
        RuntimeError: if the scene has no room left.
    """
    import mujoco

    from terramech.vehicle import WHEELS

    colours = _mode_rgba()
    decor = mujoco.mjtCatBit.mjCAT_DECOR
    eye = np.eye(3).ravel()
    for k, wheel in enumerate(WHEELS):
        tire = model.geom(f"tire_{wheel}")
        radius, half = (float(s) for s in model.geom_size[tire.id][:2])
        centre = data.geom_xpos[tire.id]
        g = _next_geom(scene)
        mujoco.mjv_initGeom(
            g,
            mujoco.mjtGeom.mjGEOM_CYLINDER,
            np.array([radius + 0.01, half + 0.002, 0.0]),
            centre,
            data.geom_xmat[tire.id],
            np.array(colours.get(int(recording.mode[index, k]), (1, 1, 1, 1)), float),
        )
        g.emission = 0.25
        _label(g, tire.id, scene.ngeom - 1, decor)

        side = 1.0 if centre[1] >= 0 else -1.0
        foot = np.array(
            [
                centre[0],
                centre[1] + side * (half + 0.09),
                recording.terrain_height[index, k],
            ]
        )
        up, forward = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
        arrows = (
            (recording.wheel_load[index, k], scales.load, up, _LOAD_RGBA),
            (recording.drawbar_pull[index, k], scales.pull, forward, _PULL_RGBA),
        )
        for force, scale, direction, colour in arrows:
            length = force / scale if scale else 0.0
            if abs(length) < 0.02:
                continue
            g = _next_geom(scene)
            mujoco.mjv_initGeom(
                g,
                mujoco.mjtGeom.mjGEOM_ARROW,
                np.zeros(3),
                np.zeros(3),
                eye,
                np.array(colour, float),
            )
            mujoco.mjv_connector(
                g, mujoco.mjtGeom.mjGEOM_ARROW, 0.05, foot, foot + length * direction
            )
            g.emission = 0.3
            _label(g, -1, scene.ngeom - 1, decor)


# --------------------------------------------------------------------------
# The renderer.


def _size(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer number of pixels; got {value!r}.")
    if not 16 <= int(value) <= 4096:
        raise ValueError(
            f"{name} must be in [16, 4096] pixels; got {value}. 640 x 480 is the "
            "default."
        )
    return int(value)


class Renderer:
    """Offscreen frames of a recorded run.

    A context manager; :meth:`close` frees the GL context and is idempotent.

    Args:
        recording: a :class:`terramech.replay.Recording`, or a results file.
        node: the node, for a results file (see
            :func:`terramech.replay.load_recording`).
        width: image width [px], 16 to 4096. Default 640.
        height: image height [px], 16 to 4096. Default 480.
        camera: "track" (follows the chassis) or a camera of the model
            ("overview", "chase", "side", "close_fl").
        quality: a key of :data:`QUALITIES` ("fast" or "high").
        terrain_stride: draw every k-th terrain grid point (None: the
            quality decides).
        backend: a key of :data:`BACKENDS`, or None (:func:`choose_backend`).

    Attributes:
        recording: the recording.
        model: the compiled scene.
        backend: the :class:`Backend` in use.
        terrain_stride: the k drawn.
    """

    def __init__(
        self,
        recording: Recording | str | os.PathLike,
        *,
        node: int | str | None = None,
        width: int = 640,
        height: int = 480,
        camera: str = "track",
        quality: str = "fast",
        terrain_stride: int | None = None,
        backend: str | None = None,
    ):
        import mujoco

        self._closed = True  # until the context exists
        self.width, self.height = _size("width", width), _size("height", height)
        if quality not in QUALITIES:
            raise ValueError(
                f"quality must be one of {', '.join(QUALITIES)}; got {quality!r}."
            )
        self.quality = QUALITIES[quality]
        self.recording = (
            recording
            if isinstance(recording, Recording)
            else load_recording(recording, node=node)
        )
        self.terrain_stride = auto_stride(
            self.recording.heightfield, terrain_stride, self.quality.terrain_points
        )
        model = self.recording.model(terrain_stride=self.terrain_stride)
        self.camera_name = camera
        check_camera(model, camera)
        model.vis.global_.offwidth = max(self.width, model.vis.global_.offwidth)
        model.vis.global_.offheight = max(self.height, model.vis.global_.offheight)
        model.vis.quality.offsamples = self.quality.multisamples
        self.model = model
        self.data = mujoco.MjData(model)
        self.scales = ArrowScales.of(self.recording)
        self.backend = choose_backend(backend)

        self._gl = _gl_context(self.backend, self.width, self.height)
        self._closed = False
        font = (
            mujoco.mjtFontScale.mjFONTSCALE_100
            if self.height <= 600
            else mujoco.mjtFontScale.mjFONTSCALE_150
            if self.height <= 1000
            else mujoco.mjtFontScale.mjFONTSCALE_200
        )
        self._con = mujoco.MjrContext(model, font.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._con)
        self._scene = mujoco.MjvScene(model, maxgeom=model.ngeom + 64)
        self._option = mujoco.MjvOption()
        self._cam = mujoco.MjvCamera()
        set_camera(self._cam, model, camera)
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)

    # -- lifetime -----------------------------------------------------------

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # at exit the GL stack may be gone
            self.close()

    def close(self) -> None:
        """Free the GL context; safe to call more than once."""
        if getattr(self, "_closed", True):
            return
        self._closed = True
        try:
            self._gl.make_current()
            self._con.free()
        finally:
            self._gl.free()

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has run."""
        return self._closed

    # -- drawing ------------------------------------------------------------

    def _draw(self, index: int, *, overlays: bool, segment: bool) -> None:
        import mujoco

        if self._closed:
            raise RuntimeError("the renderer is closed; make a new Renderer.")
        rec = self.recording
        rec.pose(self.model, self.data, index)
        self._gl.make_current()
        scene = self._scene
        mujoco.mjv_updateScene(
            self.model,
            self.data,
            self._option,
            None,
            self._cam,
            mujoco.mjtCatBit.mjCAT_ALL,
            scene,
        )
        add_decorations(scene, self.model, self.data, rec, index, self.scales)
        flags = mujoco.mjtRndFlag
        scene.flags[flags.mjRND_SHADOW] = self.quality.shadows and not segment
        scene.flags[flags.mjRND_SEGMENT] = segment
        scene.flags[flags.mjRND_IDCOLOR] = segment
        mujoco.mjr_render(self._rect, scene, self._con)
        if overlays:
            self._overlays(index)

    def _overlays(self, index: int) -> None:
        import mujoco

        rec, con, rect = self.recording, self._con, self._rect
        font = mujoco.mjtFont.mjFONT_NORMAL
        left, right = overlay_text(rec, index)
        mujoco.mjr_overlay(
            font, mujoco.mjtGridPos.mjGRID_TOPLEFT, rect, left, right, con
        )
        mujoco.mjr_overlay(
            font, mujoco.mjtGridPos.mjGRID_TOPRIGHT, rect, rec.label, "", con
        )
        # The legend: a swatch and a label per line, bottom left.
        items = [(rgba_, name) for name, rgba_ in _legend_items(self.scales)]
        line = int(con.charHeight * 1.3) + 2
        pad, swatch = 8, max(6, int(con.charHeight * 0.8))
        text = max(sum(int(con.charWidth[ord(c) % 127]) for c in n) for _, n in items)
        width = pad * 3 + swatch + text
        box = mujoco.MjrRect(0, 0, min(width, self.width), pad + line * len(items))
        mujoco.mjr_rectangle(box, 0.1, 0.1, 0.1, 0.6)
        rows = [pad // 2 + k * line for k in range(len(items))]
        for y, (colour, _) in zip(rows, reversed(items), strict=True):
            mujoco.mjr_rectangle(mujoco.MjrRect(pad, y + 2, swatch, swatch), *colour)
        # mjr_rectangle leaves the viewport on its rectangle and mjr_text
        # places text relative to the viewport: restore the whole image.
        mujoco.mjr_rectangle(rect, 0.0, 0.0, 0.0, 0.0)
        for y, (_, name) in zip(rows, reversed(items), strict=True):
            x = (2 * pad + swatch) / self.width
            mujoco.mjr_text(font, name, con, x, (y + 3) / self.height, 1.0, 1.0, 1.0)

    def render_index(self, index: int) -> np.ndarray:
        """The frame at sample ``index``: (height, width, 3) uint8, a new array."""
        import mujoco

        self._draw(int(index), overlays=True, segment=False)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._con)
        return np.flipud(self._rgb).copy()

    def render(self, time: float) -> np.ndarray:
        """The frame at the sample nearest ``time`` [s]: (height, width, 3) uint8.

        Raises:
            ValueError: if ``time`` lies outside the run.
        """
        return self.render_index(int(self.recording.index(time)))

    def frames(self, times: Iterable[float]) -> Iterator[np.ndarray]:
        """Frames at several times, one new (height, width, 3) array each."""
        for t in times:
            yield self.render(t)

    def segment(self, time: float) -> np.ndarray:
        """Which object each pixel shows, at ``time`` [s], without overlays.

        Returns:
            (height, width, 2) int32: object id and ``mjtObj`` type per pixel,
            (-1, -1) for the background. Tire shells count as their tire geom.
        """
        import mujoco

        index = int(self.recording.index(time))
        self._draw(index, overlays=False, segment=True)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._con)
        image = np.flipud(self._rgb).astype(np.uint32)
        segid = image[..., 0] + (image[..., 1] << 8) + (image[..., 2] << 16)
        scene = self._scene
        table = np.full((scene.ngeom + 1, 2), -1, dtype=np.int32)
        for k in range(scene.ngeom):
            g = scene.geoms[k]
            if 0 <= g.segid < scene.ngeom:
                table[g.segid + 1] = (g.objid, g.objtype)
        return table[np.clip(segid, 0, scene.ngeom)]

    def project(self, points) -> np.ndarray:
        """Pixel (column, row) of world points [m], (..., 3) -> (..., 2).

        Uses the camera of the last frame drawn (row 0 is the top).
        """
        cam = self._scene.camera[0]
        pos, forward, up = (
            np.asarray(v, float) for v in (cam.pos, cam.forward, cam.up)
        )
        right = np.cross(forward, up)
        rel = np.asarray(points, float) - pos
        depth = rel @ forward
        x = rel @ right * cam.frustum_near / depth
        y = rel @ up * cam.frustum_near / depth
        # The frustum spans centre +- half; a zero width means "from the aspect".
        half = cam.frustum_width or (
            0.5 * (cam.frustum_top - cam.frustum_bottom) * self.width / self.height
        )
        col = (x - (cam.frustum_center - half)) / (2 * half) * self.width
        row = (
            (cam.frustum_top - y) / (cam.frustum_top - cam.frustum_bottom) * self.height
        )
        return np.stack([col, row], axis=-1)


def _legend_items(scales: ArrowScales):
    colours = _mode_rgba()
    items = [
        ("airborne", colours[0]),
        ("rigid", colours[1]),
        ("flexible", colours[2]),
    ]
    if scales.load:
        items.append((f"wheel load, 1 m = {_kn(scales.load)}", _LOAD_RGBA))
    if scales.pull:
        items.append((f"drawbar pull, 1 m = {_kn(scales.pull)}", _PULL_RGBA))
    return items


# --------------------------------------------------------------------------
# Frames and files.


def video_times(recording: Recording, fps: float) -> np.ndarray:
    """Frame times for a video of the whole run [s]: start, start + 1/fps, ...

    About ``duration * fps + 1`` frames, the last at or before the end.
    """
    fps = _fps(fps)
    n = math.floor(recording.duration * fps + 1e-9) + 1
    return recording.start + np.arange(n) / fps


def _fps(fps) -> float:
    try:
        value = float(fps)
    except (TypeError, ValueError):
        value = float("nan")
    if not 0.0 < value <= 240.0:
        raise ValueError(
            f"fps must be in (0, 240] frames per second; got {fps!r}. 20 is the "
            "default."
        )
    return value


def render_frames(
    recording: Recording | str | os.PathLike,
    times: Sequence[float] | np.ndarray,
    *,
    node: int | str | None = None,
    **options,
) -> np.ndarray:
    """Render frames of a run at given times into one array.

    Args:
        recording: a :class:`terramech.replay.Recording` or a results file.
        times: times [s] within the run, (n,).
        node: the node, for a results file with a ``node`` dimension.
        **options: :class:`Renderer` options (width, height, camera, ...).

    Returns:
        (n, height, width, 3) uint8.

    Raises:
        ValueError: for a time outside the run, or a bad option.
    """
    times = np.atleast_1d(np.asarray(times, dtype=float))
    with Renderer(recording, node=node, **options) as r:
        index = r.recording.index(times)
        out = np.empty((times.size, r.height, r.width, 3), dtype=np.uint8)
        for k, i in enumerate(index):
            out[k] = r.render_index(int(i))
    return out


def check_output(path: str | os.PathLike, width: int = 640, height: int = 480) -> str:
    """The output kind (".png", ".gif", ".mp4") of a path; ValueError if unknown."""
    suffix = Path(path).suffix.lower()
    if suffix not in SUFFIXES:
        raise ValueError(
            f"out must end in .png (one frame), .gif or .mp4 (the whole run); got "
            f"{str(path)!r}. Choose the format by the file name."
        )
    if suffix == ".mp4" and (width % 2 or height % 2):
        raise ValueError(
            f"an MP4 needs an even width and height (H.264 4:2:0); got {width} x "
            f"{height}. Use {width + width % 2} x {height + height % 2}."
        )
    return suffix


def render_file(
    recording: Recording | str | os.PathLike,
    out: str | os.PathLike,
    *,
    time: float | None = None,
    fps: float = 20.0,
    node: int | str | None = None,
    progress: Callable[[int, int], None] | None = None,
    renderer: Renderer | None = None,
    **options,
) -> int:
    """Write a PNG of one time, or a GIF or MP4 of the whole run.

    The format follows the suffix of ``out``. The file is written to a
    temporary name and moved into place, so a failure leaves no half file.

    Args:
        recording: a :class:`terramech.replay.Recording` or a results file.
        out: the output path (.png, .gif or .mp4).
        time: the time of a PNG [s] (default: the start of the run).
        fps: frames per second of a GIF or MP4, in (0, 240]. A GIF stores
            frame durations in hundredths of a second and is assembled in
            memory (about 1 MB a frame at 640 x 480); an MP4 is streamed to
            ffmpeg (imageio-ffmpeg, the ``video`` extra).
        node: the node, for a results file with a ``node`` dimension.
        progress: called as ``progress(done, total)`` after each frame.
        renderer: a :class:`Renderer` to use (then ``recording``, ``node``
            and ``options`` are ignored).
        **options: :class:`Renderer` options (width, height, camera, ...).

    Returns:
        The number of frames written.

    Raises:
        ValueError: for a bad suffix, time, fps or option.
    """
    from terramech._io import atomic_path

    width, height = options.get("width", 640), options.get("height", 480)
    if renderer is not None:
        width, height = renderer.width, renderer.height
    kind = check_output(out, width, height)
    if kind != ".png":
        fps = _fps(fps)
        if time is not None:
            raise ValueError(
                f"time selects the frame of a PNG; an {kind[1:].upper()} shows the "
                f"whole run; got time = {time!r}. Drop the time, or write a .png."
            )
    own = renderer is None
    r = Renderer(recording, node=node, **options) if own else renderer
    try:
        rec = r.recording
        if kind == ".png":
            t = rec.start if time is None else rec.check_time(time)
            frames: Iterable[np.ndarray] = [r.render(t)]
            n = 1
        else:
            index = rec.index(video_times(rec, fps))
            n = int(index.size)
            frames = (r.render_index(int(i)) for i in index)
        counted = _counting(frames, n, progress)
        with atomic_path(out) as tmp:
            _WRITERS[kind](tmp, counted, fps, r.width, r.height)
    finally:
        if own:
            r.close()
    return n


def _counting(frames, total: int, progress) -> Iterator[np.ndarray]:
    for k, frame in enumerate(frames, start=1):
        yield frame
        if progress is not None:
            progress(k, total)


def _write_png(path: Path, frames, fps, width, height) -> None:
    from PIL import Image

    (frame,) = list(frames)
    Image.fromarray(frame).save(path, format="PNG")


def _write_gif(path: Path, frames, fps, width, height) -> None:
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    images[0].save(
        path,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=max(20, round(1000.0 / fps)),
        loop=0,
        optimize=False,
    )


def _write_mp4(path: Path, frames, fps, width, height) -> None:
    try:
        import imageio_ffmpeg
    except ImportError:
        raise ValueError(
            "writing an MP4 needs imageio-ffmpeg: pip install 'terramech[video]'. "
            "Or write a .gif."
        ) from None
    writer = imageio_ffmpeg.write_frames(
        str(path),
        (width, height),
        fps=fps,
        codec="libx264",
        pix_fmt_out="yuv420p",
        macro_block_size=1,
        quality=8,
        ffmpeg_log_level="error",
        output_params=["-f", "mp4", "-preset", "veryfast"],
    )
    writer.send(None)
    try:
        for frame in frames:
            writer.send(np.ascontiguousarray(frame))
    finally:
        writer.close()


_WRITERS = {".png": _write_png, ".gif": _write_gif, ".mp4": _write_mp4}
