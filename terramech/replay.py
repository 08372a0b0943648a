"""Replays of a recorded car run: the data, the pose, and interactive viewers.

A run's ``results.nc`` holds the car's degrees of freedom and the wheel
states at every step, and the scenario's TOML text. :func:`load_recording`
turns it into a :class:`Recording`: the time series of one run (or of one
collocation node, or of the node mean) and the terrain heightfield rebuilt
from the scenario exactly as the run built it
(:func:`terramech.runner.scenario_heightfield`).
:meth:`Recording.pose` places a model's car at one sample the way
:func:`terramech.car.place_car` does (carrier at ``x0 + v t``, heave, pitch,
roll and suspension compressions, then ``mj_fwdPosition``).

:class:`Replay` is the interactive viewer (``terramech replay``). With a
working display it opens MuJoCo's viewer; without one it serves MuJoCo's web
viewer (``mujoco.studio``) on ``127.0.0.1`` only and prints the address.
Whether a display works is probed in a child process first, because
``mujoco.viewer.launch_passive`` ends the whole process (exit status 1, no
exception) when GLFW cannot open a window. Both viewers draw what
:mod:`terramech.render` draws: tires in their mode's colour, load and
drawbar-pull arrows, and the time, speed, loads and modes as text.

Keys in MuJoCo's viewer: space play/pause, right/left arrow one frame
forward/back, page up/down one second, home/end start/end, ``]``/``[``
double/halve the playback speed. The web viewer has the same controls in its
"Replay" window, with a time slider.

>>> from terramech.replay import load_recording
>>> load_recording("no/such/results.nc")
Traceback (most recent call last):
...
ValueError: results file 'no/such/results.nc' does not exist. Give the results.nc that `terramech run SCENARIO --out DIR` wrote (DIR/results.nc).
"""  # noqa: E501

import contextlib
import dataclasses
import os
import subprocess
import sys
import threading
import time as _time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "LOOPBACK",
    "TERRAIN_TOLERANCE",
    "Recording",
    "Replay",
    "decimate",
    "display_available",
    "load_recording",
]

#: The only interface the web viewer listens on.
LOOPBACK = "127.0.0.1"

#: Variables a recording needs, with their dimensions besides ``node``.
_VARIABLES = {
    "heave": ("time",),
    "pitch": ("time",),
    "roll": ("time",),
    "travel": ("time",),
    "compression": ("time", "wheel"),
    "bounce": ("time", "wheel"),
    "terrain_height": ("time", "wheel"),
    "wheel_load": ("time", "wheel"),
    "drawbar_pull": ("time", "wheel"),
    "mode": ("time", "wheel"),
}

#: Largest |rebuilt - recorded| terrain height under a wheel [m] counted as
#: the same terrain. The rebuilt grid is the run's own to float32 rounding.
TERRAIN_TOLERANCE = 1e-6


# --------------------------------------------------------------------------
# The recording.


@dataclass(frozen=True, eq=False)
class Recording:
    """A recorded run, ready to draw: one run, one node, or the node mean.

    The field names match :class:`terramech.car.CarResult` where they are
    the same quantity, so :func:`terramech.car.place_car` poses a model from
    a recording.

    Attributes:
        path: the results file.
        scenario: the scenario (:class:`terramech.scenario.Scenario`).
        heightfield: the terrain grid the run drove on
            (:class:`terramech.terrain.Heightfield`).
        time: t [s], (T,), increasing.
        travel: the centre of mass's x, ``x0 + v t`` [m], (T,).
        heave: z2 [m], (T,).
        pitch: theta [rad], (T,).
        roll: phi [rad], (T,).
        compression: suspension compressions [m], (T, 4).
        bounce: wheel-centre heights [m], (T, 4).
        terrain_height: h_i under the wheels [m], (T, 4).
        wheel_load: tire loads W [N], (T, 4).
        drawbar_pull: drawbar pulls Fd [N], (T, 4).
        mode: :class:`terramech.wheel.Mode` values, int8 (T, 4).
        wheels: the wheel labels, ("FL", "FR", "RL", "RR").
        node: None (a single run), a node index, or ``"mean"``.
        n_nodes: the number of collocation nodes in the file (0: none).
        terrain_error: max |rebuilt - recorded| terrain height under the
            wheels [m]; above :data:`TERRAIN_TOLERANCE` the terrain drawn is
            not exactly the one driven (see :attr:`notes`).
        notes: remarks worth telling the user (an incomplete run, a terrain
            that could not be rebuilt exactly), each one sentence.
    """

    path: Path
    scenario: Any
    heightfield: Any
    time: np.ndarray
    travel: np.ndarray
    heave: np.ndarray
    pitch: np.ndarray
    roll: np.ndarray
    compression: np.ndarray
    bounce: np.ndarray
    terrain_height: np.ndarray
    wheel_load: np.ndarray
    drawbar_pull: np.ndarray
    mode: np.ndarray
    wheels: tuple[str, ...] = ("FL", "FR", "RL", "RR")
    node: int | str | None = None
    n_nodes: int = 0
    terrain_error: float = 0.0
    notes: tuple[str, ...] = ()

    @property
    def start(self) -> float:
        """The first recorded time [s]."""
        return float(self.time[0])

    @property
    def end(self) -> float:
        """The last recorded time [s]."""
        return float(self.time[-1])

    @property
    def duration(self) -> float:
        """``end - start`` [s]."""
        return self.end - self.start

    @property
    def speed(self) -> np.ndarray:
        """Forward speed [m/s], (T,): the rate of :attr:`travel`."""
        if self.time.size < 2:
            return np.full(self.time.shape, float(self.scenario.run.speed))
        return np.gradient(self.travel, self.time)

    @property
    def label(self) -> str:
        """What the recording shows, for titles: the scenario and node."""
        name = str(self.scenario.name)
        if self.node == "mean":
            return f"{name}, mean of {self.n_nodes} nodes"
        if self.node is not None:
            return f"{name}, node {self.node} of {self.n_nodes}"
        return name

    def check_time(self, time: float, name: str = "time") -> float:
        """``time`` as a float if it lies within the run, else ValueError.

        Args:
            time: a time [s].
            name: how to call it in the message (``--time`` on the CLI).
        """
        try:
            value = float(time)
        except (TypeError, ValueError):
            value = float("nan")
        tol = 1e-9 * max(1.0, abs(self.end))
        if not (self.start - tol <= value <= self.end + tol):
            raise ValueError(
                f"{name} must lie within the run, [{self.start:g}, {self.end:g}] "
                f"s for {str(self.path)!r}; got {time!r}. Give a time inside the "
                "run."
            )
        return value

    def index(self, time) -> np.ndarray:
        """The samples nearest to times [s] (any shape); ValueError outside.

        >>> import numpy as np
        >>> r = Recording(None, None, None, np.array([0.0, 0.1, 0.2]),
        ...               *[np.zeros(3)] * 4, *[np.zeros((3, 4))] * 5,
        ...               np.zeros((3, 4), np.int8))
        >>> r.index([0.0, 0.04, 0.06, 0.2]).tolist()
        [0, 0, 1, 2]
        """
        t = np.asarray(time, dtype=float)
        for value in np.ravel(t):
            self.check_time(value)
        right = np.clip(np.searchsorted(self.time, t), 1, max(self.time.size - 1, 1))
        if self.time.size == 1:
            return np.zeros(t.shape, dtype=np.intp)
        left = right - 1
        nearer_left = (t - self.time[left]) <= (self.time[right] - t)
        return np.where(nearer_left, left, right).astype(np.intp)

    def model(self, terrain_stride: int = 1):
        """Compile the scene for this run's vehicle on its terrain.

        Args:
            terrain_stride: draw every k-th grid point of the heightfield
                (1: the driven grid itself). The drawn vertices are driven
                grid points either way; only what lies between them is
                interpolated more coarsely.

        Returns:
            The ``mujoco.MjModel``.
        """
        from terramech.car import load_model

        return load_model(
            self.scenario.vehicle, decimate(self.heightfield, terrain_stride)
        )

    def pose(self, model, data, index: int) -> None:
        """Place the car of ``model`` at sample ``index`` (``place_car``)."""
        from terramech.car import place_car

        place_car(model, data, self, int(index))  # reads the CarResult fields

    def values_at(self, index: int) -> dict[str, object]:
        """The values at one sample, for overlays: time, speed, per wheel."""
        from terramech.wheel import Mode

        i = int(index)
        return {
            "time": float(self.time[i]),
            "speed": float(self.speed[i]),
            "wheel_load": self.wheel_load[i].copy(),
            "drawbar_pull": self.drawbar_pull[i].copy(),
            "mode": [Mode(int(m)).name.lower() for m in self.mode[i]],
        }


def decimate(hf, stride: int):
    """Every ``stride``-th point of a heightfield, as a heightfield.

    The points kept are the grid's own float32 values with the same
    ``z_min`` and ``elevation``, so each drawn vertex is a driven height; the
    far edges may move in by less than ``stride`` cells.

    Args:
        hf: a :class:`terramech.terrain.Heightfield`.
        stride: k >= 1.

    Returns:
        The heightfield (``hf`` itself for k = 1).
    """
    from terramech.terrain import Heightfield

    if isinstance(stride, bool) or not isinstance(stride, int | np.integer):
        raise ValueError(f"terrain_stride must be an integer >= 1; got {stride!r}.")
    k = int(stride)
    if k < 1:
        raise ValueError(f"terrain_stride must be an integer >= 1; got {stride!r}.")
    if k == 1:
        return hf
    k = min(k, hf.nrow - 1, hf.ncol - 1)
    data = np.ascontiguousarray(hf.data[::k, ::k])
    dx = (hf.x_range[1] - hf.x_range[0]) / (hf.ncol - 1)
    dy = (hf.y_range[1] - hf.y_range[0]) / (hf.nrow - 1)
    x0, y0 = hf.x_range[0], hf.y_range[0]
    return Heightfield(
        data=data,
        x_range=(x0, x0 + (data.shape[1] - 1) * k * dx),
        y_range=(y0, y0 + (data.shape[0] - 1) * k * dy),
        z_min=hf.z_min,
        elevation=hf.elevation,
        base=hf.base,
    )


def _results_path(path) -> Path:
    p = Path(path)
    if p.is_dir() and (p / "results.nc").is_file():
        return p / "results.nc"
    if not p.exists():
        raise ValueError(
            f"results file {str(p)!r} does not exist. Give the results.nc that "
            "`terramech run SCENARIO --out DIR` wrote (DIR/results.nc)."
        )
    if not p.is_file():
        raise ValueError(
            f"results file {str(p)!r} is not a file (and holds no results.nc). Give "
            "the results.nc that `terramech run SCENARIO --out DIR` wrote."
        )
    return p


def _open(path: Path):
    import xarray as xr

    try:
        with xr.open_dataset(
            path, engine="netcdf4", decode_times=False, decode_timedelta=False
        ) as ds:
            return ds.load()
    except Exception as error:  # any decoding failure means a damaged file
        reason = f"{type(error).__name__}: {error}".strip().rstrip(".")
        raise ValueError(
            f"cannot read results file {str(path)!r} as NetCDF ({reason}). Give a "
            "results.nc written by `terramech run`; re-run the scenario if the "
            "file is damaged."
        ) from None


def _node_choice(node, n_nodes: int, path: Path) -> int | str | None:
    if node is None:
        return "mean" if n_nodes else None
    if not n_nodes:
        raise ValueError(
            f"node = {node!r} was given, but results file {str(path)!r} has no "
            "'node' dimension (it holds one run). Drop the node choice."
        )
    if isinstance(node, str) and node.strip().lower() == "mean":
        return "mean"
    if isinstance(node, bool) or not isinstance(node, int | np.integer):
        raise ValueError(
            f"node must be a node index or 'mean'; got {node!r}. Give an integer "
            f"in [0, {n_nodes - 1}] or 'mean'."
        )
    if not 0 <= int(node) < n_nodes:
        raise ValueError(
            f"node must be in [0, {n_nodes - 1}] or 'mean' ({str(path)!r} has "
            f"{n_nodes} nodes); got {node}. Give a node index in range."
        )
    return int(node)


def _select(ds, name: str, node, path: Path) -> np.ndarray:
    """One variable for the chosen node, dims ordered as in ``_VARIABLES``."""
    dims = _VARIABLES[name]
    if node == "mean":
        mean = f"{name}_mean"
        if mean in ds:
            var = ds[mean]
        elif name in ds and "node" not in ds[name].dims:
            var = ds[name]
        elif name == "mode" and name in ds:
            # The mean of a mode means nothing: show the mode most nodes are in.
            modes = ds[name].transpose("node", *dims).values
            counts = np.stack([(modes == k).sum(axis=0) for k in range(3)])
            return counts.argmax(axis=0).astype(np.int8)
        else:
            raise ValueError(
                f"results file {str(path)!r} has no {mean!r} for the node mean. "
                "Choose one node instead (--node K)."
            )
    else:
        var = ds[name]
        if "node" in var.dims:
            var = var.isel(node=int(node))
    if set(var.dims) != set(dims):
        raise ValueError(
            f"variable {var.name!r} of results file {str(path)!r} has dimensions "
            f"{var.dims}, expected {dims}. The file was not written by `terramech "
            "run`; re-run the scenario."
        )
    return np.asarray(var.transpose(*dims).values)


def _scenario_text(ds, node, path: Path) -> str:
    if "scenario_toml" in ds.data_vars and "node" in ds["scenario_toml"].dims:
        texts = ds["scenario_toml"].values
        return str(texts[0 if node == "mean" else int(node)])
    text = ds.attrs.get("scenario_toml")
    if not isinstance(text, str) or not text.strip():
        raise ValueError(
            f"results file {str(path)!r} has no scenario_toml attribute, so its "
            "terrain cannot be rebuilt. Give a results.nc written by `terramech "
            "run`."
        )
    return text


def load_recording(path, node: int | str | None = None) -> Recording:
    """Read a results file into a :class:`Recording`.

    Args:
        path: ``results.nc`` (or the folder holding it).
        node: for a file with a ``node`` dimension (one run per collocation
            node), the node index, or ``"mean"`` for the ``<name>_mean``
            variables (the wheel mode is then the one most nodes are in);
            None picks ``"mean"`` there. A file without that dimension
            refuses a node.

    Returns:
        The recording, with the terrain rebuilt from the stored scenario by
        :func:`terramech.runner.scenario_heightfield`, as the run built it.

    Raises:
        ValueError: for a missing or unreadable file, one that lacks the
            variables or the scenario, or a bad node; the message names the
            file and the fix.
    """
    from terramech.runner import scenario_heightfield
    from terramech.scenario import parse_scenario

    p = _results_path(path)
    ds = _open(p)
    n_nodes = int(ds.sizes.get("node", 0))
    chosen = _node_choice(node, n_nodes, p)
    missing = [
        n
        for n in _VARIABLES
        if n not in ds and not (chosen == "mean" and f"{n}_mean" in ds)
    ]
    if missing or "time" not in ds.coords:
        what = ", ".join(missing or ["the time coordinate"])
        raise ValueError(
            f"results file {str(p)!r} lacks {what}. Give a results.nc written by "
            "`terramech run` (re-run the scenario to rewrite an old file)."
        )
    arrays = {name: _select(ds, name, chosen, p) for name in _VARIABLES}
    time = np.asarray(ds["time"].values, dtype=float)
    if time.ndim != 1 or time.size < 1 or np.any(np.diff(time) <= 0):
        raise ValueError(
            f"results file {str(p)!r} has no increasing time coordinate. Re-run the "
            "scenario to rewrite it."
        )
    name = str(ds.attrs.get("scenario_name", p.parent.name or p.stem))
    try:
        scenario = parse_scenario(_scenario_text(ds, chosen, p), name=name)
    except ValueError as error:
        raise ValueError(
            f"the scenario stored in results file {str(p)!r} does not parse: {error}"
        ) from None
    scenario = _node_scenario(scenario, chosen, n_nodes)
    hf = scenario_heightfield(scenario)  # the one the run built
    notes = []
    if not int(ds.attrs.get("complete", 1)):
        notes.append(
            f"The run stopped early at t = {time[-1]:g} s: "
            f"{ds.attrs.get('message', '')}".rstrip(": ")
            + "."
        )
    error = _terrain_error(
        hf, scenario.vehicle, arrays["travel"], arrays["terrain_height"]
    )
    if error > TERRAIN_TOLERANCE:
        notes.append(
            f"The terrain rebuilt from the stored scenario differs from the heights "
            f"recorded under the wheels by up to {error:.3g} m; it is drawn as "
            "rebuilt."
        )
    labels = tuple(str(w).upper() for w in ds["wheel"].values) if "wheel" in ds else ()
    return Recording(
        path=p,
        scenario=scenario,
        heightfield=hf,
        time=time,
        **{k: np.asarray(v, dtype=float) for k, v in arrays.items() if k != "mode"},
        mode=np.asarray(arrays["mode"]).astype(np.int8),
        wheels=labels if len(labels) == 4 else ("FL", "FR", "RL", "RR"),
        node=chosen,
        n_nodes=n_nodes,
        terrain_error=error,
        notes=tuple(notes),
    )


def _node_scenario(scenario, node, n_nodes: int):
    """The deterministic scenario a node ran (or the nodes' mean input).

    A scenario with an ``[uncertainty]`` table rebuilds its nodes (they are
    deterministic: Gauss points, or seeded draws) and sets the node's inputs
    with :func:`terramech.scenario.scenario_at`; the mean takes the
    weighted mean of every input (the mean terrain, the KL field being
    linear in its coordinates). Without the table, the mean of a stochastic
    terrain is its mean field (every KL coordinate zero).
    """
    from terramech.terrain import Stochastic

    spec = getattr(scenario, "uncertainty", None)
    if node is None:
        return scenario
    if spec is None:
        if node == "mean" and isinstance(scenario.terrain, Stochastic):
            terrain = dataclasses.replace(scenario.terrain, xi=None)
            return dataclasses.replace(scenario, terrain=terrain)
        return scenario
    from terramech.scenario import scenario_at

    nodes = spec.nodes()
    if nodes.n_nodes != n_nodes:
        raise ValueError(
            f"the scenario's [uncertainty] table gives {nodes.n_nodes} nodes but the "
            f"results file has {n_nodes}; the file does not match its scenario. "
            "Re-run the study."
        )
    points = nodes.points[int(node)] if node != "mean" else nodes.weights @ nodes.points
    values: dict[str, object] = {}
    field_values = []
    for label, value in zip(nodes.labels, points, strict=True):
        if label.startswith("terrain.field["):
            field_values.append(float(value))
        else:
            values[label] = float(value)
    if field_values:
        values["terrain.field"] = tuple(field_values)
    return scenario_at(scenario, values)


def _terrain_error(hf, vehicle, travel, recorded) -> float:
    x = np.asarray(travel)[:, None] + vehicle.corner_x()
    y = np.broadcast_to(vehicle.corner_y(), x.shape)
    inside = hf.contains(x, y)
    if not np.all(inside):
        return float("inf")
    return float(np.max(np.abs(hf.height(x, y) - recorded), initial=0.0))


# --------------------------------------------------------------------------
# Playback clock shared by both viewers.


class _Clock:
    """Replay time: plays at ``speed`` x real time, pauses, steps, scrubs."""

    def __init__(self, recording: Recording, speed: float = 1.0):
        self.recording = recording
        self.time = recording.start
        self.speed = float(speed)
        self.playing = True
        self._last = _time.monotonic()
        self._lock = threading.Lock()

    def tick(self) -> float:
        """Advance by the wall time since the last tick (when playing)."""
        with self._lock:
            now = _time.monotonic()
            if self.playing:
                self.time += (now - self._last) * self.speed
                if self.time >= self.recording.end:
                    self.time = self.recording.end
                    self.playing = False
            self._last = now
            return self.time

    def seek(self, time: float) -> None:
        with self._lock:
            rec = self.recording
            self.time = float(np.clip(time, rec.start, rec.end))

    def step(self, frames: int) -> None:
        """Pause and move by whole samples."""
        with self._lock:
            self.playing = False
            rec = self.recording
            i = int(rec.index(np.clip(self.time, rec.start, rec.end)))
            i = int(np.clip(i + frames, 0, rec.time.size - 1))
            self.time = float(rec.time[i])

    def toggle(self) -> None:
        with self._lock:
            if not self.playing and self.time >= self.recording.end:
                self.time = self.recording.start  # replay from the start
            self.playing = not self.playing
            self._last = _time.monotonic()

    def index(self) -> int:
        rec = self.recording
        return int(rec.index(np.clip(self.time, rec.start, rec.end)))


# --------------------------------------------------------------------------
# Is there a display?

_DISPLAY_PROBE = """
import glfw, sys
if not glfw.init():
    sys.exit(3)
glfw.window_hint(glfw.VISIBLE, 0)
window = glfw.create_window(64, 64, "probe", None, None)
sys.exit(0 if window else 4)
"""


def display_available(timeout: float = 20.0) -> tuple[bool, str]:
    """Whether MuJoCo's viewer can open a window here, and why not.

    ``DISPLAY`` or ``WAYLAND_DISPLAY`` must be set and a child process must be
    able to open a hidden GLFW window with them: the viewer itself would end
    this process (exit status 1) where GLFW fails.

    Returns:
        ``(ok, reason)``; ``reason`` is empty when ok.
    """
    if sys.platform == "linux" and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        return False, "no display: DISPLAY and WAYLAND_DISPLAY are unset"
    try:
        done = subprocess.run(
            [sys.executable, "-c", _DISPLAY_PROBE],
            capture_output=True,
            timeout=timeout,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired) as error:
        return False, f"the display probe failed ({error})"
    if done.returncode != 0:
        where = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or ""
        return False, f"GLFW cannot open a window on display {where!r}"
    return True, ""


# --------------------------------------------------------------------------
# The interactive replay.


class Replay:
    """An interactive replay of a recording: MuJoCo's viewer or the web one.

    Use as a context manager; :meth:`close` is idempotent. :meth:`run`
    blocks until the window is closed (native viewer) or the process is
    interrupted (web viewer).

    Args:
        recording: a :class:`Recording` or a results file.
        node: the node, for a results file (see :func:`load_recording`).
        web: True for the web viewer, False for MuJoCo's viewer (ValueError
            without a working display), None to choose by the display.
        port: web viewer port (0: the first free one from 8080).
        speed: playback speed, times real time, in (0, 100].
        camera: "track" (follows the chassis) or a camera of the model.
        terrain_stride: draw every k-th terrain grid point (None: automatic).

    Attributes:
        kind: "native" or "web".
        frames: frames posed so far (the loop's iterations).
        address: the web viewer's URL (``http://127.0.0.1:PORT/``), or None.
        reason: why the web viewer was chosen, or "".
    """

    def __init__(
        self,
        recording,
        *,
        node=None,
        web: bool | None = None,
        port: int = 0,
        speed: float = 1.0,
        camera: str = "track",
        terrain_stride: int | None = None,
    ):
        from terramech import render

        self.recording = (
            recording
            if isinstance(recording, Recording)
            else load_recording(recording, node=node)
        )
        if not (isinstance(speed, int | float) and 0 < speed <= 100):
            raise ValueError(
                f"speed must be in (0, 100] times real time; got {speed!r}."
            )
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port < 65536:
            raise ValueError(
                f"port must be an integer in [0, 65535] (0: pick a free one); got "
                f"{port!r}."
            )
        stride = render.auto_stride(self.recording.heightfield, terrain_stride)
        self.model = self.recording.model(terrain_stride=stride)
        render.check_camera(self.model, camera)
        self.camera = camera
        self.clock = _Clock(self.recording, speed)
        self.kind = "web"
        self.frames = 0
        self.address: str | None = None
        self.reason = ""
        self._closed = False
        self._close: Callable[[], None] = lambda: None
        self._run: Callable[[], None] = lambda: None
        import mujoco

        self.data = mujoco.MjData(self.model)
        self.recording.pose(self.model, self.data, 0)
        if web is None:
            ok, self.reason = display_available()
            web = not ok
        elif not web:
            ok, why = display_available()
            if not ok:
                raise ValueError(
                    f"MuJoCo's viewer needs a display: {why}. Use the web viewer "
                    "(web=True; `terramech replay` without --native) or set DISPLAY."
                )
        if web:
            self._start_web(port)
        else:
            self.kind = "native"
            self._run = self._run_native

    # -- both ---------------------------------------------------------------

    def __enter__(self) -> "Replay":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop the viewer and its server; safe to call more than once."""
        if self._closed:
            return
        self._closed = True
        close, self._close = self._close, lambda: None
        close()

    def run(self) -> None:
        """Play until the viewer closes (or Ctrl+C / SIGTERM for the web)."""
        if self._closed:
            raise RuntimeError("run() cannot be called after close().")
        try:
            self._run()
        except KeyboardInterrupt:
            pass
        finally:
            self.close()

    # -- MuJoCo's viewer ----------------------------------------------------

    def _on_key(self, key: int) -> None:
        clock = self.clock
        actions = {
            32: clock.toggle,  # space
            262: lambda: clock.step(1),  # right
            263: lambda: clock.step(-1),  # left
            266: lambda: clock.seek(clock.time + 1.0),  # page up
            267: lambda: clock.seek(clock.time - 1.0),  # page down
            268: lambda: clock.seek(self.recording.start),  # home
            269: lambda: clock.seek(self.recording.end),  # end
            93: lambda: setattr(clock, "speed", min(clock.speed * 2.0, 100.0)),  # ]
            91: lambda: setattr(clock, "speed", max(clock.speed / 2.0, 1 / 64)),  # [
        }
        action = actions.get(key)
        if action is not None:
            action()

    def _run_native(self) -> None:
        import mujoco.viewer

        from terramech import render

        scales = render.ArrowScales.of(self.recording)
        before = set(threading.enumerate())
        viewer = mujoco.viewer.launch_passive(
            self.model, self.data, key_callback=self._on_key, show_left_ui=False
        )
        # The viewer's thread must finish tearing GLFW down before this
        # process exits, or the interpreter's shutdown can crash under it.
        started = [t for t in threading.enumerate() if t not in before]
        self._close = viewer.close
        try:
            self._loop_native(viewer, scales)
        finally:
            viewer.close()
            for thread in started:
                thread.join(timeout=10.0)

    def _loop_native(self, viewer, scales) -> None:
        """Pose, decorate and sync about 60 times a second until closed."""
        import mujoco

        from terramech import render

        model, data, rec = self.model, self.data, self.recording
        legend = render.legend_text(scales)
        render.set_camera(viewer.cam, model, self.camera)
        while viewer.is_running():
            started = _time.monotonic()
            self.clock.tick()
            i = self.clock.index()
            with viewer.lock():
                rec.pose(model, data, i)
                viewer.user_scn.ngeom = 0
                render.add_decorations(viewer.user_scn, model, data, rec, i, scales)
            # set_texts takes the viewer's lock itself: call it outside.
            left, right = render.overlay_text(rec, i, self.clock)
            viewer.set_texts(
                [
                    (None, mujoco.mjtGridPos.mjGRID_TOPLEFT, left, right),
                    (None, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT, legend, ""),
                ]
            )
            viewer.sync()
            self.frames += 1
            _time.sleep(max(0.0, 1 / 60 - (_time.monotonic() - started)))

    # -- the web viewer -----------------------------------------------------

    def _start_web(self, port: int) -> None:
        from mujoco.studio import launch_web, viewer_protocol

        sim_plugin, viewer_plugin = _web_plugins(self)
        config = viewer_protocol.ViewerConfig(
            title=f"terramech replay: {self.recording.label}",
            gfx="web",
            http_port=port,
            open_browser=False,
        )
        with _loopback_only():
            handle = launch_web.launch(config, plugins=[viewer_plugin, sim_plugin])
            try:
                bound = viewer_plugin.wait_bound(timeout=30.0)
            except BaseException:
                handle.close()
                raise
        host, bound_port = bound[:2]
        if host != LOOPBACK:  # never serve beyond this machine
            handle.close()
            raise RuntimeError(
                f"the web viewer bound {host}:{bound_port}, not {LOOPBACK}; refusing "
                "to serve it."
            )
        try:
            _wait_listening(bound_port, timeout=30.0)
        except BaseException:
            handle.close()
            raise
        self.address = f"http://{LOOPBACK}:{bound_port}/"
        handle.set_model(self.model, data=self.data)
        self._handle = handle
        self._close = handle.close

        def run() -> None:
            from mujoco.studio import viewer_handle

            viewer_handle.run_sim_loop(handle)

        self._run = run


def _wait_listening(port: int, timeout: float) -> None:
    """Return once the server accepts connections on 127.0.0.1:port.

    The socket is bound before the server thread listens on it; the address
    is printed only once a browser can connect.
    """
    import socket

    deadline = _time.monotonic() + timeout
    while True:
        try:
            with socket.create_connection((LOOPBACK, port), timeout=1.0):
                return
        except OSError:
            if _time.monotonic() > deadline:
                raise RuntimeError(
                    f"the web viewer bound {LOOPBACK}:{port} but does not accept "
                    f"connections after {timeout:g} s."
                ) from None
            _time.sleep(0.05)


@contextlib.contextmanager
def _loopback_only():
    """Make ``mujoco.studio``'s web server bind 127.0.0.1 instead of ``::``.

    ``WebViewer`` binds its socket in its constructor to the hard-coded host
    ``::`` (every interface) and prints a banner naming the machine. For the
    duration of the launch its bind function is wrapped to bind the
    loopback address and the banner is silenced (the replay prints its own
    address). The bound address is checked after.
    """
    from mujoco.studio import web_viewer
    from mujoco.studio.web import web_server

    bind, banner = web_server.bind_public_socket, web_viewer._print_url_banner

    def bind_loopback(host: str, port: int = 0):
        del host
        return bind(LOOPBACK, port)

    web_server.bind_public_socket = bind_loopback
    web_viewer._print_url_banner = lambda host, port: None
    try:
        yield
    finally:
        web_server.bind_public_socket = bind
        web_viewer._print_url_banner = banner


def _web_plugins(replay: Replay):
    """The sim-side and viewer-side plugins of the web replay."""
    import mujoco
    from mujoco.studio import messages, plugin, viewer_protocol
    from mujoco.studio.dear_imgui import dear_imgui as imgui

    from terramech import render
    from terramech.plots import MODE_COLORS
    from terramech.wheel import Mode

    rec, clock = replay.recording, replay.clock
    scales = render.ArrowScales.of(rec)

    @dataclass(frozen=True)
    class FrameSnapshot(messages.Snapshot):
        """Sim to viewer: what to draw on top of the state."""

        index: int
        geoms: tuple

    @dataclass(frozen=True)
    class ControlEvent(messages.Event):
        """Viewer to sim: a button or the time slider."""

        action: str
        value: float = 0.0

    class ReplaySim(plugin.SimPlugin):
        """Sim side: pose the car at the replay clock, about 60 times a second."""

        def __init__(self) -> None:
            self._scratch = None

        @messages.handler
        def on_step(self, event: messages.StepEvent) -> None:
            model, data = event.model, event.data
            clock.tick()
            i = clock.index()
            rec.pose(model, data, i)
            data.time = float(rec.time[i])
            if self._scratch is None:
                self._scratch = mujoco.MjvScene(model, maxgeom=64)
            self._scratch.ngeom = 0
            render.add_decorations(self._scratch, model, data, rec, i, scales)
            geoms = tuple(
                _copy_geom(self._scratch.geoms[k]) for k in range(self._scratch.ngeom)
            )
            self.handle.send_to_viewer(FrameSnapshot(index=i, geoms=geoms))
            replay.frames += 1
            _time.sleep(1 / 60)

        @messages.handler
        def on_control(self, event: ControlEvent) -> None:
            if event.action == "toggle":
                clock.toggle()
            elif event.action == "step":
                clock.step(int(event.value))
            elif event.action == "seek":
                clock.seek(event.value)
            elif event.action == "speed":
                clock.speed = float(np.clip(event.value, 1 / 64, 100.0))

    class ReplayViewer(plugin.ViewerPlugin):
        """Viewer side: arrows and tire colours, the Replay window."""

        def __init__(self) -> None:
            self._bound = threading.Event()
            self._address: tuple = ()
            self._index = 0

        def wait_bound(self, timeout: float) -> tuple:
            if not self._bound.wait(timeout):
                raise RuntimeError("the web viewer did not start within 30 s")
            return self._address

        @messages.handler
        def on_init(self, event: viewer_protocol.ViewerInitEvent) -> None:
            sock = getattr(event.viewer, "_http_sock", None)
            self._address = sock.getsockname() if sock is not None else ("", 0)
            self._bound.set()

        @messages.handler
        def on_post_model(self, event: messages.PostModelEvent) -> None:
            render.set_camera(self.viewer.camera, event.model, replay.camera)

        @messages.handler
        def on_frame(self, snapshot: FrameSnapshot) -> None:
            self._index = snapshot.index
            self.viewer.extra_geoms = list(snapshot.geoms)

        @messages.handler
        def on_gui(self, event: messages.BuildGuiEvent) -> None:
            del event
            i = self._index
            values = rec.values_at(i)
            send = self.viewer.send_to_sim
            imgui.Begin("Replay")
            imgui.Text(rec.label)
            changed, t = imgui.SliderFloat(
                "time [s]", float(rec.time[i]), rec.start, rec.end, "%.3f"
            )
            if changed:
                send(ControlEvent("seek", t))
            if imgui.Button("play/pause"):
                send(ControlEvent("toggle"))
            imgui.SameLine()
            if imgui.Button("< step"):
                send(ControlEvent("step", -1))
            imgui.SameLine()
            if imgui.Button("step >"):
                send(ControlEvent("step", 1))
            changed, s = imgui.SliderFloat("speed [x]", clock.speed, 0.05, 4.0, "%.2f")
            if changed:
                send(ControlEvent("speed", s))
            imgui.Text(f"speed {values['speed']:.1f} m/s")
            for k, wheel in enumerate(rec.wheels):
                mode = values["mode"][k]
                imgui.TextColored(
                    imgui.Vec4(*render.rgba(MODE_COLORS[Mode[mode.upper()]])),
                    f"{wheel}  {values['wheel_load'][k] / 1e3:6.2f} kN  "
                    f"Fd {values['drawbar_pull'][k] / 1e3:6.2f} kN  {mode}",
                )
            for line in render.legend_text(scales).splitlines():
                imgui.Text(line)
            imgui.End()

    return ReplaySim(), ReplayViewer()


def _copy_geom(geom):
    import copy

    return copy.copy(geom)
