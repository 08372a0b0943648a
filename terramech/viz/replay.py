"""Interactive replays of a recorded car run: MuJoCo's viewer, or its web viewer.

:class:`Replay` is the interactive viewer (``terramech replay``). With a
working display it opens MuJoCo's viewer; without one it serves MuJoCo's web
viewer (``mujoco.studio``) on ``127.0.0.1`` only and prints the address.
Whether a display works is probed in a child process first, because
``mujoco.viewer.launch_passive`` ends the whole process (exit status 1, no
exception) when GLFW cannot open a window. Both viewers draw what
:mod:`terramech.viz.render` draws (:mod:`terramech.viz.decorations`): tires
in their mode's colour, load and drawbar-pull arrows, and the time, speed,
loads and modes as text.

Keys in MuJoCo's viewer: space play/pause, right/left arrow one frame
forward/back, page up/down one second, home/end start/end, ``]``/``[``
double/halve the playback speed. The web viewer has the same controls in its
"Replay" window, with a time slider.
"""

# No ``from __future__ import annotations`` here: mujoco.studio dispatches
# the plugins' messages by their handlers' evaluated annotations.
import contextlib
import os
import subprocess
import sys
import threading
import time as _time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from terramech.errors import InputError
from terramech.viz import decorations
from terramech.viz.figures import MODE_COLORS
from terramech.viz.recording import Recording, load_recording
from terramech.wheel.state import Mode

__all__ = ["LOOPBACK", "Replay", "display_available"]

#: The only interface the web viewer listens on.
LOOPBACK = "127.0.0.1"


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
        self.recording = (
            recording
            if isinstance(recording, Recording)
            else load_recording(recording, node=node)
        )
        if not (isinstance(speed, int | float) and 0 < speed <= 100):
            raise InputError(
                "speed", f"must be in (0, 100] times real time; got {speed!r}."
            )
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port < 65536:
            raise InputError(
                "port",
                f"must be an integer in [0, 65535] (0: pick a free one); got {port!r}.",
            )
        stride = decorations.auto_stride(self.recording.heightfield, terrain_stride)
        self.model = self.recording.model(terrain_stride=stride)
        decorations.check_camera(self.model, camera)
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
                raise InputError(
                    "results",
                    f"MuJoCo's viewer needs a display: {why}. Use the web viewer "
                    "(web=True; `terramech replay` without --native) or set DISPLAY.",
                    label="",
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

        scales = decorations.ArrowScales.of(self.recording)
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

        model, data, rec = self.model, self.data, self.recording
        legend = decorations.legend_text(scales)
        decorations.set_camera(viewer.cam, model, self.camera)
        while viewer.is_running():
            started = _time.monotonic()
            self.clock.tick()
            i = self.clock.index()
            with viewer.lock():
                rec.pose(model, data, i)
                viewer.user_scn.ngeom = 0
                decorations.add_decorations(
                    viewer.user_scn, model, data, rec, i, scales
                )
            # set_texts takes the viewer's lock itself: call it outside.
            left, right = decorations.overlay_text(rec, i, self.clock)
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

    rec, clock = replay.recording, replay.clock
    scales = decorations.ArrowScales.of(rec)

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
            decorations.add_decorations(self._scratch, model, data, rec, i, scales)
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
            decorations.set_camera(self.viewer.camera, event.model, replay.camera)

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
                    imgui.Vec4(*decorations.rgba(MODE_COLORS[Mode[mode.upper()]])),
                    f"{wheel}  {values['wheel_load'][k] / 1e3:6.2f} kN  "
                    f"Fd {values['drawbar_pull'][k] / 1e3:6.2f} kN  {mode}",
                )
            for line in decorations.legend_text(scales).splitlines():
                imgui.Text(line)
            imgui.End()

    return ReplaySim(), ReplayViewer()


def _copy_geom(geom):
    import copy

    return copy.copy(geom)
