"""The offscreen OpenGL backend a renderer draws with: EGL, OSMesa or GLFW.

MuJoCo picks the GL context class of ``mujoco.Renderer`` from ``MUJOCO_GL``
once, when ``mujoco`` is first imported. A :class:`~terramech.viz.render.Renderer`
does not depend on that: it creates its own context from the backend module
named in :data:`BACKENDS` (``mujoco.egl``, ``mujoco.osmesa``,
``mujoco.glfw``) whatever mujoco chose at import, and draws through its own
``MjrContext``. One constraint is left, PyOpenGL's: a process can use one GL
platform only, fixed by the first backend module imported (it sets
``PYOPENGL_PLATFORM``). So :func:`choose_backend` takes, in order: the
``backend`` argument; ``MUJOCO_GL`` when it names a backend (the user's
choice); the platform already fixed by ``PYOPENGL_PLATFORM``; else the
first of EGL then OSMesa that opens a context in a child process (about
0.5 s each, once per process). When none works, :class:`BackendError` says
what each attempt reported and which packages provide them. Setting
``MUJOCO_GL`` at import would be unnecessary, and on a desktop it would move
users' own ``mujoco.Renderer`` off their display's GLFW.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass

from terramech.errors import InputError

__all__ = [
    "AUTO_BACKENDS",
    "BACKENDS",
    "Backend",
    "BackendError",
    "choose_backend",
    "gl_context",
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


class BackendError(RuntimeError):
    """No offscreen OpenGL backend works; the message says what each reported."""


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
        terramech.errors.InputError: for an unknown backend name (argument or
            ``MUJOCO_GL``).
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
        raise InputError(
            what,
            f"must be one of {', '.join(BACKENDS)}; got {name!r}. Unset it to choose "
            "automatically (EGL, else OSMesa).",
        )
    return key


def gl_context(backend: Backend, width: int, height: int):
    """An OpenGL context of a backend, made current (``BackendError`` if not)."""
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
