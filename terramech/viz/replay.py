"""Interactive replays of a recorded car run: MuJoCo's viewer, or its web viewer.

:class:`Replay` is the interactive viewer (``terramech replay``). With a
working display it opens MuJoCo's viewer; without one it serves MuJoCo's web
viewer (``mujoco.studio``) and prints the address. Whether a display works
is probed in a child process first, because
``mujoco.viewer.launch_passive`` ends the whole process (exit status 1, no
exception) when GLFW cannot open a window. Both viewers draw what
:mod:`terramech.viz.render` draws (:mod:`terramech.viz.decorations`): tires
in their mode's colour, load and drawbar-pull arrows, and the time, speed,
loads and modes as text (the web viewer in an overlay at the top left).
With ``[soil] ruts = true`` MuJoCo's viewer also carves the ruts the wheels
have left up to the replay's time into the terrain
(:mod:`terramech.viz.ruts`, uploaded with the viewer's ``update_hfield``);
the web viewer cannot update a heightfield once its page has the model, so
it draws the terrain without them and says so (:data:`WEB_RUTS_NOTE`).

The web viewer is for its user only. It listens on ``127.0.0.1`` only, and
its address carries a random token (``http://127.0.0.1:PORT/?token=...``).
Every request must name that server in ``Host`` (``127.0.0.1:PORT`` or
``localhost:PORT``: a DNS-rebinding page names its own host, 421), come from
its own origin (``Origin`` and ``Sec-Fetch-Site``, checked on every request
that carries them and required on WebSocket upgrades, 403) and carry the
token (in the address, then in a SameSite=Strict cookie the page sends with
its own requests; other users of the machine reach 127.0.0.1 too, 403).
mujoco's wildcard ``Access-Control-Allow-Origin`` is dropped and models
dropped onto the page are refused (:mod:`terramech.viz.web_guard`). A busy ``--port`` is
one clear error before anything starts.

Keys in MuJoCo's viewer: space play/pause, right/left arrow one frame
forward/back, page up/down one second, home/end start/end, ``]``/``[``
double/halve the playback speed. The web viewer has the same keys, and
buttons and a time slider in its "Replay" window; it starts to play when
the first page shows, and the page loaded last has the controls (an older
page goes on watching).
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
from terramech.viz.ruts import Ruts, hfield_view
from terramech.viz.web_guard import (
    LOOPBACK,
    Guard,
    check_port_free,
    guarded_server,
    wait_listening,
)
from terramech.wheel.state import Mode

__all__ = ["LOOPBACK", "WEB_RUTS_NOTE", "Replay", "display_available"]

#: Why the web replay draws no ruts. Its browser page gets the model once
#: (an MJB at page load) and then only the state, the camera and extra
#: geoms (``mujoco.studio``'s state payload): a changed heightfield cannot
#: reach it short of a new model, which reloads the page.
WEB_RUTS_NOTE = (
    "The web viewer draws the terrain without the ruts: it cannot update a "
    "heightfield while it plays. MuJoCo's viewer (--native, with a display) "
    "and `terramech render` draw them."
)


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

    def play(self) -> None:
        """Play (from the start where it stands at the end)."""
        with self._lock:
            if self.time >= self.recording.end:
                self.time = self.recording.start
            self.playing = True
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
    interrupted (web viewer). The web replay waits at the start until the
    first page shows, then plays.

    Args:
        recording: a :class:`Recording` or a results file.
        node: the node, for a results file (see :func:`load_recording`).
        web: True for the web viewer, False for MuJoCo's viewer (ValueError
            without a working display), None to choose by the display.
        port: web viewer port (0: the first free one from 8080, else any
            free one). A port in use is an InputError, raised at once.
        speed: playback speed, times real time, in (0, 100].
        camera: "track" (follows the chassis) or a camera of the model.
        terrain_stride: draw every k-th terrain grid point (None: automatic).

    Attributes:
        kind: "native" or "web".
        ruts: the :class:`~terramech.viz.ruts.Ruts` carved into the
            terrain up to the replay's time (MuJoCo's viewer), or None: no
            ``[soil] ruts`` in the scenario, or the web viewer, which cannot
            update a heightfield (:data:`WEB_RUTS_NOTE`).
        notes: remarks for the user (the web viewer's missing ruts).
        frames: frames posed so far (the loop's iterations).
        address: the web viewer's URL with its token
            (``http://127.0.0.1:PORT/?token=...``), or None.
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
        self.ruts = Ruts.of(self.recording, stride)
        self.model = self.recording.model(
            terrain_stride=stride,
            heightfield=None if self.ruts is None else self.ruts.heightfield,
        )
        decorations.check_camera(self.model, camera)
        self.camera = camera
        self.clock = _Clock(self.recording, speed)
        self.kind = "web"
        self.frames = 0
        self.address: str | None = None
        self.reason = ""
        self.notes: tuple[str, ...] = ()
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
            if self.ruts is not None:
                self.ruts = None
                self.notes = (WEB_RUTS_NOTE,)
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

        model, data, rec, ruts = self.model, self.data, self.recording, self.ruts
        legend = decorations.legend_text(scales)
        decorations.set_camera(viewer.cam, model, self.camera)
        if ruts is not None:
            hfield, terrain = hfield_view(model)
        carved = 0  # the sample whose ruts the model holds (none at 0)
        while viewer.is_running():
            started = _time.monotonic()
            self.clock.tick()
            i = self.clock.index()
            changed = False
            with viewer.lock():
                rec.pose(model, data, i)
                if ruts is not None and i != carved:
                    changed, carved = ruts.write(terrain, i), i
                viewer.user_scn.ngeom = 0
                decorations.add_decorations(
                    viewer.user_scn, model, data, rec, i, scales
                )
            if changed:  # it takes the viewer's lock itself: call it outside
                viewer.update_hfield(hfield)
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

        check_port_free(port)  # before anything starts: one clear error
        self.clock.playing = False  # it plays once the first page shows
        guard = Guard()
        sim_plugin, viewer_plugin = _web_plugins(self)
        config = viewer_protocol.ViewerConfig(
            title=f"terramech replay: {self.recording.label}",
            gfx="web",
            http_port=port,
            open_browser=False,
        )
        with guarded_server(guard):
            handle = launch_web.launch(config, plugins=[viewer_plugin, sim_plugin])
            try:
                host, bound_port = guard.wait_bound(timeout=30.0)
                if host != LOOPBACK:  # never serve beyond this machine
                    raise RuntimeError(
                        f"the web viewer bound {host}:{bound_port}, not {LOOPBACK}; "
                        "refusing to serve it."
                    )
                if not guard.wait_serving(timeout=30.0):  # through our checks
                    raise RuntimeError(
                        "the web viewer's server started without terramech's "
                        "origin checks; refusing to serve it."
                    )
                wait_listening(bound_port, timeout=30.0)
            except BaseException:
                with contextlib.suppress(Exception):
                    handle.close()
                raise
        self.address = f"http://{LOOPBACK}:{bound_port}/?token={guard.token}"
        handle.set_model(self.model, data=self.data)
        self._handle = handle
        self._viewer_plugin = viewer_plugin
        self._close = handle.close

        def run() -> None:
            from mujoco.studio import viewer_handle

            viewer_handle.run_sim_loop(handle)

        self._run = run


# --------------------------------------------------------------------------
# The web replay's plugins.


def _web_plugins(replay: Replay):
    """The sim-side and viewer-side plugins of the web replay."""
    import mujoco
    from mujoco.studio import messages, plugin
    from mujoco.studio.dear_imgui import dear_imgui as imgui

    rec, clock = replay.recording, replay.clock
    scales = decorations.ArrowScales.of(rec)
    ruts_note = WEB_RUTS_NOTE in getattr(replay, "notes", ())

    def decorate(model, data, index: int, scene) -> tuple:
        """The decoration geoms at one sample, as copies."""
        scene.ngeom = 0
        decorations.add_decorations(scene, model, data, rec, index, scales)
        return tuple(_copy_geom(scene.geoms[k]) for k in range(scene.ngeom))

    @dataclass(frozen=True)
    class FrameSnapshot(messages.Snapshot):
        """Sim to viewer: what to draw on top of the state."""

        index: int
        geoms: tuple

    @dataclass(frozen=True)
    class ControlEvent(messages.Event):
        """Viewer to sim: a button, a key or the time slider."""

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
            geoms = decorate(model, data, i, self._scratch)
            self.handle.send_to_viewer(FrameSnapshot(index=i, geoms=geoms))
            replay.frames += 1
            _time.sleep(1 / 60)

        @messages.handler
        def on_control(self, event: ControlEvent) -> None:
            if event.action == "toggle":
                clock.toggle()
            elif event.action == "play":
                clock.play()
            elif event.action == "step":
                clock.step(int(event.value))
            elif event.action == "seek":
                clock.seek(event.value)
            elif event.action == "speed":
                clock.speed = float(np.clip(event.value, 1 / 64, 100.0))

    flags = imgui.WindowFlags
    overlay_flags = 0
    for flag in (
        flags.NoDecoration,
        flags.AlwaysAutoResize,
        flags.NoInputs,
        flags.NoSavedSettings,
        flags.NoFocusOnAppearing,
        flags.NoNav,
    ):
        overlay_flags |= int(flag)  # fmt: skip
    keys = {
        imgui.Key.Space: lambda i: ControlEvent("toggle"),
        imgui.Key.RightArrow: lambda i: ControlEvent("step", 1),
        imgui.Key.LeftArrow: lambda i: ControlEvent("step", -1),
        imgui.Key.PageUp: lambda i: ControlEvent("seek", rec.time[i] + 1.0),
        imgui.Key.PageDown: lambda i: ControlEvent("seek", rec.time[i] - 1.0),
        imgui.Key.Home: lambda i: ControlEvent("seek", rec.start),
        imgui.Key.End: lambda i: ControlEvent("seek", rec.end),
        imgui.Key.RightBracket: lambda i: ControlEvent("speed", clock.speed * 2.0),
        imgui.Key.LeftBracket: lambda i: ControlEvent("speed", clock.speed / 2.0),
    }

    class ReplayViewer(plugin.ViewerPlugin):
        """Viewer side: tire colours and arrows, the overlay, the Replay window.

        Attributes:
            overlay: the overlay's rows as last drawn (:func:`overlay_rows`).
            rects: where the windows and buttons were last drawn, by name
                ("overlay", "legend", "Replay", "play/pause", "< step",
                "step >"):
                ``(x, y, width, height)`` [px] from the page's top left.
        """

        def __init__(self) -> None:
            self._index = 0
            self._started = False
            self.overlay: tuple = ()
            self.rects: dict[str, tuple[float, float, float, float]] = {}

        @messages.handler
        def on_post_model(self, event: messages.PostModelEvent) -> None:
            decorations.set_camera(self.viewer.camera, event.model, replay.camera)
            # The state the page first receives is published now, before any
            # frame of the sim: pose and decorate it, or its tires are black.
            i = clock.index()
            rec.pose(event.model, event.data, i)
            scene = mujoco.MjvScene(event.model, maxgeom=64)
            self.viewer.extra_geoms = list(decorate(event.model, event.data, i, scene))

        @messages.handler
        def on_frame(self, snapshot: FrameSnapshot) -> None:
            self._index = snapshot.index
            self.viewer.extra_geoms = list(snapshot.geoms)

        @messages.handler
        def on_gui(self, event: messages.BuildGuiEvent) -> None:
            del event
            send = self.viewer.send_to_sim
            if not self._started:  # the first page shows: play from the start
                self._started = True
                send(ControlEvent("play"))
            i = self._index
            if not imgui.GetIO().WantCaptureKeyboard:
                for key, make in keys.items():
                    if imgui.IsKeyPressed(key, key != imgui.Key.Space):
                        send(make(i))
            self._draw_overlay(i)
            self._draw_controls(i, send)

        def _rect(self, name: str, window: bool = False) -> None:
            if window:
                pos, size = imgui.GetWindowPos(), imgui.GetWindowSize()
            else:
                pos, size = imgui.GetItemRectMin(), imgui.GetItemRectSize()
            self.rects[name] = (pos.x, pos.y, size.x, size.y)

        def _draw_overlay(self, i: int) -> None:
            """As the offscreen renderer's: time, speed, each wheel; the legend."""
            imgui.SetNextWindowPos(imgui.Vec2(10.0, 10.0), int(imgui.Cond.Always))
            dark, white = imgui.Vec4(0.1, 0.1, 0.1, 0.7), imgui.Vec4(1.0, 1.0, 1.0, 1.0)
            imgui.PushStyleColor(int(imgui.Col.WindowBg), dark)
            imgui.PushStyleColor(int(imgui.Col.Text), white)
            imgui.Begin("terramech overlay", None, overlay_flags)
            imgui.Text(rec.label)
            if ruts_note:
                imgui.Text("ruts: not drawn in the web viewer (see --native, render)")
            rows = decorations.overlay_rows(rec, i, clock)
            if imgui.BeginTable("overlay rows", 2):
                for label, value, mode in rows:
                    imgui.TableNextRow()
                    imgui.TableNextColumn()
                    imgui.Text(label)
                    imgui.TableNextColumn()
                    if mode is None:
                        imgui.Text(value)
                    else:
                        colour = decorations.rgba(MODE_COLORS[Mode(mode)])
                        imgui.TextColored(imgui.Vec4(*_lighter(colour)), value)
                imgui.EndTable()
            self._rect("overlay", window=True)
            imgui.End()
            # The legend, bottom left: the modes' colours, the arrows' scales.
            height = imgui.GetIO().DisplaySize.y
            imgui.SetNextWindowPos(
                imgui.Vec2(10.0, height - 10.0),
                int(imgui.Cond.Always),
                imgui.Vec2(0.0, 1.0),
            )
            imgui.Begin("terramech legend", None, overlay_flags)
            items = decorations.legend_items(scales)
            imgui.Text("tires:")
            for text, colour in items[:3]:
                imgui.SameLine()
                imgui.TextColored(imgui.Vec4(*_lighter(colour)), text)
            for text, colour in items[3:]:
                imgui.TextColored(imgui.Vec4(*_lighter(colour)), text)
            self._rect("legend", window=True)
            imgui.End()
            imgui.PopStyleColor(2)
            self.overlay = tuple(rows)

        def _draw_controls(self, i: int, send) -> None:
            """The Replay window: the time slider, play/pause, steps, speed."""
            width = imgui.GetIO().DisplaySize.x
            imgui.SetNextWindowPos(
                imgui.Vec2(width - 10.0, 10.0),
                int(imgui.Cond.FirstUseEver),
                imgui.Vec2(1.0, 0.0),
            )
            imgui.Begin("Replay")
            changed, t = imgui.SliderFloat(
                "time [s]", float(rec.time[i]), rec.start, rec.end, "%.3f"
            )
            if changed:
                send(ControlEvent("seek", t))
            buttons = (
                ("play/pause", ControlEvent("toggle")),
                ("< step", ControlEvent("step", -1)),
                ("step >", ControlEvent("step", 1)),
            )
            for k, (label, control) in enumerate(buttons):
                if k:
                    imgui.SameLine()
                if imgui.Button(label):
                    send(control)
                self._rect(label)
            changed, s = imgui.SliderFloat("speed [x]", clock.speed, 0.05, 4.0, "%.2f")
            if changed:
                send(ControlEvent("speed", s))
            imgui.Text("keys: space play/pause, arrows step,")
            imgui.Text("page up/down +-1 s, home/end, [ ] speed")
            self._rect("Replay", window=True)
            imgui.End()

    return ReplaySim(), ReplayViewer()


def _lighter(rgba: tuple) -> tuple:
    """A colour halfway to white, readable on the overlay's dark background."""
    r, g, b, a = rgba
    return (0.5 + r / 2, 0.5 + g / 2, 0.5 + b / 2, a)


def _copy_geom(geom):
    import copy

    return copy.copy(geom)
