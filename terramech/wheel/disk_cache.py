"""Wheel tables kept on disk, so that a new process does not build them again.

A table (:class:`~terramech.wheel.table.WheelTable`, 0.1-0.2 s to build;
:class:`~terramech.wheel.slip_table.SlipTable`, about 0.7 s) depends only on
its parameters and on the code that builds it. :func:`stored` keeps each
table in a file named by a hash of both: the parameters' key, the source of
every module of :mod:`terramech.wheel` and of :mod:`terramech.fields` (any
change to the physics or the tables makes new names) and the numpy
version. A command that starts a run then loads its table in
milliseconds; so does every worker process of a study.

The folder is ``$TERRAMECH_CACHE`` if set (``off`` or ``0``: no files at
all), else ``$XDG_CACHE_HOME/terramech/tables``, else
``~/.cache/terramech/tables``. A file is a pickle of the table's
constructor arguments (numba keeps its compiled functions the same way);
loading one builds the table from them as :meth:`build` does, each array
read-only where the built one was (so the compiled lookups see the same
types and compile nothing again).
Files are written to a temporary
name and renamed into place, so concurrent workers and killed processes
leave whole files only. A file that cannot be read or holds something else
is built again and replaced; a folder that cannot be written only costs
the time saved. The folder keeps the :data:`MAX_FILES` tables used last
(a slip table's file is about 4 MB, a wheel table's 0.1 MB); delete it to
start afresh.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import os
import pickle
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import TypeVar

import numpy as np

from terramech.files import atomic_path

__all__ = ["cache_folder", "code_version", "stored"]

T = TypeVar("T")

#: Bumped when what a file holds changes meaning.
FORMAT_VERSION = 1

#: Tables the folder keeps; the least recently used go first.
MAX_FILES = 32


def cache_folder() -> Path | None:
    """Where tables are kept; None: ``TERRAMECH_CACHE`` is off, or no home."""
    value = os.environ.get("TERRAMECH_CACHE")
    if value is not None:
        if value.strip().lower() in ("", "0", "off", "no", "false"):
            return None
        return Path(value).expanduser()
    base = os.environ.get("XDG_CACHE_HOME")
    if not base:
        try:
            base = Path.home() / ".cache"
        except (RuntimeError, KeyError):  # no home directory: no files
            return None
    return Path(base) / "terramech" / "tables"


@cache
def code_version() -> str:
    """A hash of the wheel modules' source (and ``fields.py``) and numpy's version."""
    h = hashlib.sha256(f"v{FORMAT_VERSION} numpy {np.__version__}\n".encode())
    here = Path(__file__).parent
    # The wheel package, and the fields module its states' layout comes from.
    for path in [*sorted(here.glob("*.py")), here.parent / "fields.py"]:
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def stored(kind: str, key: tuple, build: Callable[[], T], cls: type) -> T:
    """The table of ``key`` from its file, or ``build()`` and kept there.

    Args:
        kind: the kind of table, the file name's start (``"slip"``).
        key: the table's parameters: numbers, strings, bytes, None and
            tuples of them (their ``repr`` is hashed).
        build: makes the table when there is no usable file.
        cls: the table's class: a file holding anything else is replaced.
    """
    folder = cache_folder()
    if folder is None:
        return build()
    digest = hashlib.sha256(f"{code_version()}\n{key!r}".encode()).hexdigest()[:32]
    path = folder / f"{kind}-{digest}.pkl"
    try:
        with open(path, "rb") as file:
            name, state, writeable = pickle.load(file)
        if name == cls.__qualname__:
            arrays = _arrays(state)
            if len(arrays) == len(writeable):
                for array, flag in zip(arrays, writeable, strict=True):
                    array.setflags(write=bool(flag))
                table = cls(**state)
                os.utime(path)  # used: the last to go
                return table
    except (OSError, EOFError, pickle.UnpicklingError, AttributeError, ValueError,
            TypeError, ImportError, IndexError, KeyError):  # fmt: skip
        pass  # missing or unusable: build it again
    table = build()
    state = {f.name: getattr(table, f.name) for f in dataclasses.fields(table)
             if f.init}  # fmt: skip
    writeable = [a.flags.writeable for a in _arrays(state)]
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp, open(tmp, "wb") as file:
            pickle.dump((cls.__qualname__, state, writeable), file,
                        protocol=pickle.HIGHEST_PROTOCOL)  # fmt: skip
        _evict(folder)
    except OSError:
        pass  # a folder that cannot be written: the table is still good
    return table


def _arrays(value) -> list[np.ndarray]:
    """Every array in ``value`` (dicts, dataclasses, tuples), in a fixed order."""
    if isinstance(value, np.ndarray):
        return [value]
    if isinstance(value, dict):
        parts = list(value.values())
    elif dataclasses.is_dataclass(value):
        parts = [getattr(value, f.name) for f in dataclasses.fields(value)]
    elif isinstance(value, tuple | list):
        parts = list(value)
    else:
        return []
    return [a for part in parts for a in _arrays(part)]


def _evict(folder: Path) -> None:
    """Remove all but the :data:`MAX_FILES` tables used last."""
    files = []
    for path in folder.glob("*-*.pkl"):
        try:
            files.append((path.stat().st_mtime, path))
        except OSError:  # removed meanwhile by another process
            continue
    files.sort(reverse=True)
    for _, path in files[MAX_FILES:]:
        with contextlib.suppress(OSError):  # removed meanwhile
            path.unlink()
