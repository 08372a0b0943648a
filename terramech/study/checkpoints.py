"""Checkpoints of a study: every finished chunk of nodes, saved as it arrives.

A study writes into ``OUT/checkpoints/``:

- ``study.json``: the study's key (a hash of the scenario text, the node
  points, the recording interval and the format version) and its size;
- ``chunk-FIRST-nCOUNT.npz``: the raw time series of one finished chunk, with
  the ids of its nodes (id -1 is the deterministic run).

Each file is written to a temporary name and renamed into place, so a process
killed at any moment (SIGKILL included) leaves only whole chunk files; the
next run of the same command loads them and runs only the nodes still
missing. Checkpoints of a different study (another scenario, other nodes) are
removed when a study starts in that folder.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from terramech.files import atomic_path, write_text

__all__ = ["FORMAT_VERSION", "Checkpoints", "study_key"]

#: Bumped whenever the content of a chunk file changes meaning.
FORMAT_VERSION = 1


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
    """

    def __init__(self, folder: str | os.PathLike, key: str, n_nodes: int):
        self.folder = Path(folder)
        self.key = key
        self.n_nodes = n_nodes
        self.discarded = 0

    def _chunk_files(self) -> list[Path]:
        if not self.folder.is_dir():
            return []
        return sorted(self.folder.glob("chunk-*.npz"))

    def open(self) -> dict[int, dict[str, np.ndarray]]:
        """Start (or resume) the study: the saved chunks, by node id.

        Removes checkpoints of another study and stray temporary files, and
        writes ``study.json``.

        Returns:
            ``{node_id: {name: array of that node}}`` for every saved node.
        """
        self.folder.mkdir(parents=True, exist_ok=True)
        for stray in self.folder.glob(".*"):  # a temporary file of a killed run
            if stray.is_file():
                stray.unlink()
        meta = self.folder / "study.json"
        same = False
        if meta.is_file():
            try:
                same = json.loads(meta.read_text()).get("key") == self.key
            except (OSError, ValueError):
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
        for path in self._chunk_files():
            try:
                with np.load(path, allow_pickle=False) as npz:
                    arrays = {name: npz[name] for name in npz.files}
            except (OSError, ValueError, KeyError):
                path.unlink()  # unreadable: run those nodes again
                continue
            ids = arrays.pop("node_ids")
            for j, node in enumerate(ids.tolist()):
                done.setdefault(int(node), {k: v[j] for k, v in arrays.items()})
        return done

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
            np.savez(tmp, node_ids=ids, **arrays)
        return path
