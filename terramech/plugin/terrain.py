"""The ground under lock-step copies, each copy on its own heightfield.

A study's nodes may each drive on their own terrain (a random field per
node): :class:`CopiesTerrain` answers the plugin's ``height(x, y)`` for the
wheels of n copies, each copy from its heightfield, with MuJoCo's own
interpolation (:meth:`terramech.vehicle.terrain.Heightfield.height`; a
compiled loop with the ``fast`` extra, tested equal), and says which copies
have a wheel off their grid.
"""

from __future__ import annotations

import numpy as np

from terramech.plugin import _contact_kernel

__all__ = ["CopiesTerrain"]


class CopiesTerrain:
    """The ground under n copies' wheels, each copy on its own heightfield.

    Points off a copy's grid are read at the grid's edge and flagged: the
    loop stops such a copy (it drove off its terrain) after the step.

    Args:
        heightfields: (n,) the copies' heightfields (the same object for
            copies that share one).

    Attributes:
        off: (n,) the copies with a wheel off their grid at the last call.
    """

    def __init__(self, heightfields):
        self.heightfields = list(heightfields)
        groups: dict[int, list[int]] = {}
        for i, hf in enumerate(self.heightfields):
            groups.setdefault(id(hf), []).append(i)
        self._groups = [(self.heightfields[rows[0]], np.array(rows)) for rows in
                        groups.values()]  # fmt: skip
        self.off = np.zeros(len(self.heightfields), dtype=bool)
        grids = [hf for hf, _ in self._groups]
        sizes = [hf.ncol * hf.nrow for hf in grids]
        self.grid_of = np.empty(len(self.heightfields), dtype=np.int64)
        for g, (_, rows) in enumerate(self._groups):
            self.grid_of[rows] = g
        #: The heightfields for :func:`~terramech.plugin._contact_kernel.grid_heights`:
        #: ``(heights, offset, ncol, nrow, box)``, the grids one after another.
        self.grids = (
            np.ascontiguousarray(np.concatenate([hf.flat_heights for hf in grids])),
            np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64),
            np.array([hf.ncol for hf in grids], dtype=np.int64),
            np.array([hf.nrow for hf in grids], dtype=np.int64),
            np.array([[*hf.x_range, *hf.y_range] for hf in grids], dtype=float),
        )

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Heights [m] at the wheels' (x, y) [m], (n, W)."""
        out = np.empty(np.shape(x))
        self.off[:] = False
        if _contact_kernel.AVAILABLE and np.ndim(x) == 2:
            _contact_kernel.grid_heights(
                *self.grids, self.grid_of, np.ascontiguousarray(x, dtype=float),
                np.ascontiguousarray(y, dtype=float), out, self.off,
            )  # fmt: skip
            return out
        for hf, rows in self._groups:
            xs, ys = x[rows], y[rows]
            (x0, x1), (y0, y1) = hf.x_range, hf.y_range
            xc, yc = np.clip(xs, x0, x1), np.clip(ys, y0, y1)
            self.off[rows] = np.any((xc != xs) | (yc != ys), axis=1)
            out[rows] = hf.height(xc, yc)
        return out
