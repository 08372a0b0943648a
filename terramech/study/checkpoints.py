"""Checkpoints of a study: every finished chunk of nodes, saved as it arrives.

A study writes into ``OUT/checkpoints/``:

- ``study.json``: the study's key (a hash of the scenario text, the node
  points, the recording interval, the wheel code path and the format
  version) and its size;
- ``chunk-FIRST-nCOUNT.npz``: the raw time series of one finished chunk, with
  the ids of its nodes (id -1 is the deterministic run) and the study's key.

Each file is written to a temporary name and renamed into place, so a process
killed at any moment (SIGKILL included) leaves only whole chunk files; the
next run of the same command loads them and runs only the nodes still
missing. Checkpoints of a different study (another scenario, other nodes) are
removed when a study starts in that folder. The folder is one study's at a
time (:class:`terramech.folders.FolderLock`, taken by the study runner), and
every chunk is checked on load: one that cannot be read (truncated, empty,
a bad CRC), that carries another study's key, or whose arrays do not have
the study's shapes is named, moved to ``checkpoints/damaged/`` and its nodes
run again, so the results equal those of an uninterrupted run.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from terramech.errors import InputError
from terramech.files import atomic_path, write_text

__all__ = ["FORMAT_VERSION", "Checkpoints", "study_key"]

#: Bumped whenever the content of a chunk file changes meaning.
FORMAT_VERSION = 2


def study_key(text: str, points: np.ndarray, every: int, extra: str = "") -> str:
    """A hash naming a study: same key, same nodes and same runs.

    Args:
        text: the scenario's TOML text.
        points: the nodes in physical units, (n, d).
        every: steps between recorded samples.
        extra: anything else that changes the runs.
    """
    h = hashlib.sha256()
    h.update(f"terramech-study-v{FORMAT_VERSION}\n{every}\n{extra}\n".encode())
    h.update(text.encode())
    h.update(np.ascontiguousarray(points, dtype=np.float64).tobytes())
    return h.hexdigest()[:32]


class Checkpoints:
    """The finished chunks of one study in a folder.

    Args:
        folder: ``OUT/checkpoints``.
        key: :func:`study_key` of the study.
        n_nodes: its number of nodes (for study.json).
        n_samples: recorded samples per node (T): every per-node array of a
            chunk is (T,), (T, 4) or a scalar.
        log: called with a line for every chunk set aside.
    """

    def __init__(
        self,
        folder: str | os.PathLike,
        key: str,
        n_nodes: int,
        n_samples: int | None = None,
        log: Callable[[str], None] | None = None,
    ):
        self.folder = Path(folder)
        self.key = key
        self.n_nodes = n_nodes
        self.n_samples = n_samples
        self.log = log or (lambda message: None)
        self.discarded = 0
        self.damaged: list[Path] = []

    def _chunk_files(self) -> list[Path]:
        if not self.folder.is_dir():
            return []
        return sorted(self.folder.glob("chunk-*.npz"))

    def open(self) -> dict[int, dict[str, np.ndarray]]:
        """Start (or resume) the study: the saved chunks, by node id.

        Removes checkpoints of another study and the temporary files of a
        killed write (the folder is held by this study, so no one else is
        writing them), sets damaged chunks aside, and writes ``study.json``.

        Returns:
            ``{node_id: {name: array of that node}}`` for every saved node.
        """
        self.folder.mkdir(parents=True, exist_ok=True)
        for pattern in (".chunk-*.npz", ".study.*.json"):  # atomic_path's names
            for stray in self.folder.glob(pattern):
                if stray.is_file():
                    stray.unlink()
        meta = self.folder / "study.json"
        same = False
        if meta.is_file():
            try:
                same = json.loads(meta.read_text()).get("key") == self.key
            except (OSError, ValueError, AttributeError):
                same = False
        if not same:
            for old in self._chunk_files():
                old.unlink()
                self.discarded += 1
            write_text(
                meta,
                json.dumps(
                    {
                        "key": self.key,
                        "nodes": self.n_nodes,
                        "format_version": FORMAT_VERSION,
                    },
                    indent=2,
                )
                + "\n",
            )
            return {}
        done: dict[int, dict[str, np.ndarray]] = {}
        layout: dict[str, tuple] | None = None
        for path in self._chunk_files():
            try:
                ids, arrays = self._load(path)
                found = {k: (v.shape[1:], v.dtype.kind) for k, v in arrays.items()}
                if layout is not None and found != layout:
                    raise _ChunkError("its arrays differ from the other chunks'")
            except _ChunkError as why:
                self._set_aside(path, str(why))
                continue
            layout = found
            for j, node in enumerate(ids.tolist()):
                done.setdefault(int(node), {k: v[j] for k, v in arrays.items()})
        return done

    def load(self, path: str | os.PathLike) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """A chunk a worker saved: its node ids and arrays, checked as on resume.

        Raises:
            terramech.errors.InputError: (named ``executor``) where the file
                cannot be used here: the workers did not write into this
                folder (another machine's disk), or it is damaged.
        """
        try:
            return self._load(Path(path))
        except _ChunkError as why:
            raise InputError(
                "executor",
                f"wrote a chunk this process cannot use: {path} ({why}). The "
                "workers save each chunk into the output folder, so they must "
                "see it at the same path (a shared filesystem); else run with "
                "--executor processes. The chunks saved so far are kept.",
            ) from None

    def _load(self, path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """A chunk's node ids and arrays, or :class:`_ChunkError` saying why not."""
        try:
            with np.load(path, allow_pickle=False) as npz:
                arrays = {name: npz[name] for name in npz.files}
        except (
            OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error,
        ) as error:  # fmt: skip
            raise _ChunkError(f"unreadable: {error or type(error).__name__}") from None
        key = arrays.pop("study_key", None)
        if key is None or key.shape != () or str(key) != self.key:
            raise _ChunkError("it belongs to another study")
        ids = arrays.pop("node_ids", None)
        if ids is None or ids.ndim != 1 or ids.dtype.kind not in "iu" or ids.size == 0:
            raise _ChunkError("it has no node ids")
        if (
            ids.min() < -1
            or ids.max() >= self.n_nodes
            or np.unique(ids).size != ids.size
        ):
            raise _ChunkError(
                f"its node ids are not distinct ids in [-1, {self.n_nodes})"
            )
        t = self.n_samples
        for name, array in arrays.items():
            shape = array.shape[1:]
            if array.shape[:1] != ids.shape or (
                t is not None and shape not in ((), (t,), (t, 4))
            ):
                raise _ChunkError(
                    f"{name} has shape {array.shape}; expected ({ids.size},), "
                    f"({ids.size}, {t}) or ({ids.size}, {t}, 4)"
                )
        return ids, arrays

    def _set_aside(self, path: Path, why: str) -> None:
        aside = self.folder / "damaged"
        aside.mkdir(exist_ok=True)
        target, k = aside / path.name, 1
        while target.exists():
            target, k = aside / f"{path.stem}-{k}{path.suffix}", k + 1
        os.replace(path, target)
        self.damaged.append(target)
        self.log(
            f"set aside checkpoint {path.name} ({why}); moved to {target}, its nodes "
            "run again"
        )

    def save(self, node_ids: np.ndarray, arrays: dict[str, np.ndarray]) -> Path:
        """Save one finished chunk atomically; returns its path.

        Args:
            node_ids: the chunk's node ids, (m,).
            arrays: per-node arrays, each (m, ...).
        """
        ids = np.asarray(node_ids, dtype=np.int64)
        first = int(ids[ids >= 0].min()) if (ids >= 0).any() else 0
        stem = f"chunk-{first:06d}-n{ids.size}"
        path, k = self.folder / f"{stem}.npz", 1
        while path.exists():  # never overwrite a chunk (ids differ after a resume)
            path, k = self.folder / f"{stem}-{k}.npz", k + 1
        with atomic_path(path) as tmp:
            np.savez(tmp, node_ids=ids, study_key=np.array(self.key), **arrays)
        return path


class _ChunkError(Exception):
    """A chunk file that cannot be used (the message says why)."""
