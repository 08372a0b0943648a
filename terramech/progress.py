"""A one-line progress bar on stderr: work done, elapsed, remaining.

Hand-written rather than tqdm's: measured side by side
(``benchmarks/bench_library_choices.py``), tqdm costs 50-65 ms more to
import, a dependency more, and needs ``disable=None``, ``smoothing=0``, a
custom ``bar_format`` and a wrapper round its relative ``update`` to show
what this one shows; the cost per update is under a microsecond for both.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["ProgressBar"]


def _clock(seconds: float) -> str:
    seconds = max(0, round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class ProgressBar:
    """``nodes 12.5/500 [##        ]  elapsed 00:10  remaining 06:30``.

    Drawn only when ``stream`` is a terminal and ``enabled``; at most a few
    times a second. Remaining time is extrapolated from the work done in
    this session (resumed work costs nothing).

    Args:
        total: the work in all (nodes of a study, frames of a video).
        done: work already done (resumed) at the start.
        unit: what is counted (``"nodes"``, ``"frames"``).
        label: what the work is, shown first (``"rendering run.mp4"``), or "".
        enabled: False draws nothing (``--quiet``).
        stream: where to draw (default stderr).
    """

    def __init__(
        self,
        total: int,
        done: float = 0.0,
        *,
        unit: str = "nodes",
        label: str = "",
        enabled: bool = True,
        stream: TextIO | None = None,
    ):
        self.unit = unit
        self.prefix = f"{label}: " if label else ""
        self.stream = sys.stderr if stream is None else stream
        isatty = getattr(self.stream, "isatty", lambda: False)
        self.enabled = bool(enabled and isatty())
        self.total = max(int(total), 1)
        self.start_done = float(done)
        self.done = float(done)
        self.start = time.perf_counter()
        self._last = 0.0

    def update(self, done: float, *, force: bool = False) -> None:
        """Set the work done (fractions allowed) and redraw now and then."""
        self.done = min(float(done), self.total)
        now = time.perf_counter()
        if not self.enabled or (not force and now - self._last < 0.25):
            return
        self._last = now
        elapsed = now - self.start
        ran = self.done - self.start_done
        left = self.total - self.done
        remaining = elapsed / ran * left if ran > 0 else float("nan")
        width = 24
        filled = int(width * self.done / self.total)
        bar = "#" * filled + " " * (width - filled)
        rest = _clock(remaining) if remaining == remaining else "--:--"
        done = f"{self.done:.0f}" if self.done.is_integer() else f"{self.done:.1f}"
        self.stream.write(
            f"\r{self.prefix}{self.unit} {done}/{self.total} [{bar}]  elapsed "
            f"{_clock(elapsed)}  remaining {rest} "
        )
        self.stream.flush()

    def close(self) -> None:
        """Draw the final state and end the line (idempotent)."""
        if self.enabled:
            self.update(self.done, force=True)
            self.stream.write("\n")
            self.stream.flush()
            self.enabled = False
