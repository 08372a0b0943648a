"""MuJoCo's control callback, one for the whole process, shared with care.

``mjcb_control`` is a single global: every ``mj_step`` of every model in
every thread calls it. Two kinds of user install it here:

- :func:`shared` installs the compiled coupling's C callback
  (:mod:`terramech.vehicle.callback_run`). It answers only the copies whose
  ``userdata`` marks them as its own and returns at once for any other data,
  so batches in several threads can share it: the first to enter installs
  it, the last to leave restores what was there before.
- :func:`exclusive` installs a Python callback for one run (a single RK4 run,
  :func:`~terramech.vehicle.simulate.coupled_control`, the plugin's
  ``installed``): MuJoCo calls it for every model, so nothing else may use
  the callback meanwhile.

Each refuses, with :class:`~terramech.errors.InputError`, to replace a
callback the other kind holds: replacing it would make the other run's
steps call the wrong function (and ``mujoco.batch`` raises on a Python
callback in the middle of a run).

:func:`no_timer` takes MuJoCo's timer callback out while runs step: the
Python bindings install one (``mjcb_time``, a clock read at every stage of
every step) that costs a third of the 7-DOF car's step, for profiling
statistics (``MjData.timer``) that no run here reads.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import glob
import os
import threading
from collections.abc import Iterator

import mujoco

from terramech.errors import InputError

__all__ = ["exclusive", "no_timer", "shared"]

_lock = threading.Lock()
_shared = {"callback": None, "users": 0, "previous": None}
_exclusive = {"owner": None}


def _busy(wanted: str, holder: str) -> InputError:
    return InputError(
        "mjcb_control",
        f"is held by {holder} while {wanted} asks for it: MuJoCo has one control "
        "callback for the whole process. Run the two one after the other, or in "
        "separate processes (a process executor).",
    )


@contextlib.contextmanager
def shared(callback, owner: str = "a compiled batch") -> Iterator[None]:
    """Install the C ``callback`` (a ctypes function) for the ``with`` block.

    Nested and concurrent blocks with the same callback share one
    installation. Raises InputError while a Python callback is held by
    :func:`exclusive`, or while another C callback is shared.
    """
    with _lock:
        if _exclusive["owner"] is not None:
            raise _busy(owner, _exclusive["owner"])
        if _shared["users"] == 0:
            _shared["previous"] = mujoco.get_mjcb_control()
            mujoco.set_mjcb_control(callback)
            _shared["callback"] = callback
        elif _shared["callback"] is not callback:
            raise _busy(owner, "another compiled callback")
        _shared["users"] += 1
    try:
        yield
    finally:
        with _lock:
            _shared["users"] -= 1
            if _shared["users"] == 0:
                mujoco.set_mjcb_control(_shared["previous"])
                _shared["callback"] = _shared["previous"] = None


@contextlib.contextmanager
def exclusive(callback, owner: str) -> Iterator[None]:
    """Install ``callback`` (Python or C) for the block; restore the previous one.

    Raises:
        terramech.errors.InputError: while :func:`shared` or another
            :func:`exclusive` block holds the callback.
    """
    with _lock:
        if _shared["users"]:
            raise _busy(owner, "a compiled batch")
        if _exclusive["owner"] is not None:
            raise _busy(owner, _exclusive["owner"])
        _exclusive["owner"] = owner
        previous = mujoco.get_mjcb_control()
        mujoco.set_mjcb_control(callback)
    try:
        yield
    finally:
        with _lock:
            mujoco.set_mjcb_control(previous)
            _exclusive["owner"] = None


_timer = {"users": 0, "saved": None}


@functools.cache
def _timer_slot() -> ctypes.c_void_p | None:
    """MuJoCo's ``mjcb_time`` global, or None where the library is not found."""
    folder = os.path.dirname(mujoco.__file__)
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        for path in sorted(glob.glob(os.path.join(folder, pattern))):
            try:
                return ctypes.c_void_p.in_dll(ctypes.CDLL(path), "mjcb_time")
            except (OSError, ValueError):
                continue
    return None


@contextlib.contextmanager
def no_timer() -> Iterator[None]:
    """MuJoCo's timer callback out for the block (nested, threads: counted).

    Left alone where a timer of the user's is set (``mujoco.set_mjcb_time``)
    or the library's global cannot be found. The timers only fill
    ``MjData.timer``; the physics is the same bit for bit.
    """
    slot = _timer_slot()
    with _lock:
        mine = slot is not None and mujoco.get_mjcb_time() is None
        if _timer["users"] == 0 and mine and slot.value:
            _timer["saved"] = slot.value
            slot.value = None
        _timer["users"] += 1
    try:
        yield
    finally:
        with _lock:
            _timer["users"] -= 1
            if _timer["users"] == 0 and _timer["saved"] is not None:
                slot.value = _timer["saved"]
                _timer["saved"] = None
