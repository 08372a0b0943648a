"""The per-step lookup of :class:`terramech.wheel.table.WheelTable`, two ways.

:func:`lookup` answers every gap the table can answer: 4-point Lagrange
interpolation in ``log(gap)`` inside a certified cell (on the gap's side of
the switch in a switch cell), zeros for a wheel off the ground (gap <= 0),
and a flag for the gaps left to the direct solve (beyond the grid, or in a
cell that failed its certification).

Two implementations with the same arithmetic per element:

- numpy (always there): a dozen array operations for all the wheels of a
  call; each costs a microsecond or two whatever the size, so a call of
  four wheels costs about as much as one of 256.
- numba (the optional ``fast`` extra): one compiled loop, a few us per
  call plus about 50 ns per wheel. It is used when numba imports, unless
  the environment variable ``TERRAMECH_NUMBA`` is ``0`` (the kernels are
  still defined then, for the tests that compare the two).

The compiled per-wheel lookup, :func:`lookup_one`, is public so that the
step loops' compiled coupling (:mod:`terramech.vehicle.coupling`) can
inline it.

Each wheel's result is a fixed sequence of operations on its own inputs, so
it does not depend on the other wheels of the call: a copy of a batch gets
the numbers it gets alone. The two implementations agree to an ulp or two
(the logarithm comes from different libraries); one process uses one of
them throughout.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "IMPLEMENTATION",
    "Cells",
    "in_cells",
    "interpolate",
    "lookup",
    "lookup_numba",
    "lookup_numpy",
    "lookup_one",
    "lookup_rows",
]

_STENCIL = np.arange(4)


@dataclass(frozen=True, eq=False)
class Cells:
    """Per cell, flat over (P, K - 1): what a lookup needs, gathered once.

    Cell ``p (K - 1) + k`` is cell k (between grid points k and k + 1) of
    parameter set p. A gap in a cell is answered by the cubic through four
    grid points: ``start`` is the flat row (``p K + first point``) of the
    first and the position in stencil units is ``f + shift`` for the
    fraction f of the cell. A switch cell holds two stencils: the branch
    below the switch starts three points back (``shift`` 3), the one above
    at the cell's upper end (``start + 4``, position ``f - 1``).

    Attributes:
        start: int64, the first stencil row (below the switch in a switch
            cell).
        shift: float, minus the stencil offset (3 in a switch cell).
        mode: int8, the cell's mode (below the switch in a switch cell).
        upper_mode: int8, the mode above a switch.
        switch: float, the switch gap [m], NaN where there is none.
        good: bool, certified: the table answers there.
        fast: bool, certified and without a switch.
        n_points: K, grid points per parameter set.
    """

    start: np.ndarray
    shift: np.ndarray
    mode: np.ndarray
    upper_mode: np.ndarray
    switch: np.ndarray
    good: np.ndarray
    fast: np.ndarray
    n_points: int
    ints: np.ndarray = field(repr=False)
    floats: np.ndarray = field(repr=False)

    @classmethod
    def of(cls, mode, offset, switch, good) -> Cells:
        """From a table's (P, K) modes and (P, K - 1) offsets, switches and flags.

        The compiled lookup takes the cells packed in two arrays, ``ints``
        (4, n): start, mode, upper mode, good; and ``floats`` (2, n): shift,
        switch. The named attributes are views of them.
        """
        P, K = mode.shape
        cells = np.arange(K - 1)
        has_switch = ~np.isnan(switch)
        first = np.clip(cells + np.where(has_switch, -3, offset), 0, K - 4)
        ints = (
            np.stack(
                [np.arange(P)[:, None] * K + first, mode[:, :-1], mode[:, 1:], good]
            )
            .astype(np.int64)
            .reshape(4, -1)
        )
        floats = np.stack(
            [np.where(has_switch, 3.0, -offset.astype(float)), switch]
        ).reshape(2, -1)
        fast = (good & ~has_switch).reshape(-1)
        for array in (ints, floats, fast):
            array.setflags(write=False)
        return cls(
            start=ints[0], mode=ints[1].astype(np.int8),
            upper_mode=ints[2].astype(np.int8), good=ints[3].astype(bool),
            shift=floats[0], switch=floats[1], fast=fast, n_points=K, ints=ints,
            floats=floats,
        )  # fmt: skip


def interpolate(columns: np.ndarray, start: np.ndarray, t: np.ndarray) -> np.ndarray:
    """4-point Lagrange interpolation, (F, m).

    Args:
        columns: (F, P K) the fields at every grid point, row-flat.
        start: (m,) the flat row of each stencil's first point.
        t: (m,) the position in stencil units (nodes at 0, 1, 2, 3).
    """
    points = columns[:, start + _STENCIL[:, None]]  # (F, 4, m)
    b, c, d = t - 1.0, t - 2.0, t - 3.0
    bc, ad = b * c, t * d
    out = points[:, 0] * (bc * d * (-1.0 / 6.0))
    out += points[:, 1] * (ad * c * 0.5)
    out += points[:, 2] * (ad * b * -0.5)
    out += points[:, 3] * (bc * t * (1.0 / 6.0))
    return out


def in_cells(columns, cells, cell, f, gap) -> tuple[np.ndarray, np.ndarray]:
    """Values (F, m) and modes (m,) at fraction ``f`` of the flat cells ``cell``.

    A regular cell interpolates with its stencil; a switch cell extrapolates
    the branch on the gap's side of the switch from the four points there.
    """
    start, t, mode = cells.start[cell], f + cells.shift[cell], cells.mode[cell]
    upper = gap >= cells.switch[cell]  # False where there is no switch (NaN)
    if upper.any():
        # A switch in the last four cells has no four points above it: never
        # certified, so its value here (the table's build probes every cell)
        # only starts a root find; keep its stencil inside the row.
        K = cells.n_points
        last = (start // K) * K + K - 4
        start = np.where(upper, np.minimum(start + 4, last), start)
        t = np.where(upper, f - 1.0, t)
        mode = np.where(upper, cells.upper_mode[cell], mode)
    return interpolate(columns, start, t), mode


def lookup_numpy(g, base, log_gap0, step, columns, cells):
    """The table's answers for flat gaps, with numpy.

    Args:
        g: (m,) gaps [m].
        base: (m,) each gap's first flat cell, ``set (K - 1)``.
        log_gap0: log of the first grid gap.
        step: the grid step in log(gap).
        columns: (F, P K) the tabulated fields.
        cells: the table's :class:`Cells`.

    Returns:
        ``(out, codes, flags, n_left, n_nonfinite)``: (F, m) values; (2, m)
        int8 mode and status (0, OK); (2, m) bool whether the table
        answered (the rest is left to the direct solve, their values
        undefined) and converged (True); how many it did not answer; how
        many gaps are not finite (then nothing else is meaningful).
    """
    m, K = g.size, cells.n_points
    codes = np.zeros((2, m), dtype=np.int8)
    flags = np.ones((2, m), dtype=bool)
    finite = np.isfinite(g)
    if not finite.all():
        flags[0] = False
        return np.zeros((columns.shape[0], m)), codes, flags, m, m - finite.sum()
    if m and g.min() > 0.0:
        pos = np.log(g)
        pos -= log_gap0
        pos /= step
        if pos.min() >= 0.0 and pos.max() < K - 1:
            cell = pos.astype(np.int64)  # floor: pos >= 0
            flat = base + cell
            if cells.fast[flat].all():  # the common case: no switch, all certified
                t = (pos - cell) + cells.shift[flat]
                codes[0] = cells.mode[flat]
                return interpolate(columns, cells.start[flat], t), codes, flags, 0, 0
    out = np.zeros((columns.shape[0], m))
    on = g > 0.0
    pos = np.log(g, where=on, out=np.full(m, -np.inf))
    pos -= log_gap0
    pos /= step
    inside = on & (pos >= 0.0) & (pos < K - 1)
    idx = np.flatnonzero(inside)
    cell = pos[idx].astype(np.int64)
    flat = base[idx] + cell
    good = cells.good[flat]
    idx, cell, flat = idx[good], cell[good], flat[good]
    out[:, idx], codes[0, idx] = in_cells(columns, cells, flat, pos[idx] - cell, g[idx])
    flags[0] = ~on
    flags[0, idx] = True
    return out, codes, flags, m - int(np.count_nonzero(flags[0])), 0


#: Which implementation :func:`lookup` is: ``"numba"`` or ``"numpy"``.
IMPLEMENTATION = "numpy"
lookup = lookup_numpy
#: The compiled lookup of one wheel, or None without numba (see below).
lookup_one = None
lookup_rows = None
lookup_numba = None

try:
    import numba
except ImportError:  # the optional extra is not installed
    numba = None

if numba is not None:

    @numba.njit(cache=True, nogil=True, inline="always")
    def _locate(i, gi, b, log_gap0, step, K, ints, floats, codes, flags):
        """Wheel i's stencil: ``(r, s0, t, mode)``; r as :func:`lookup_one`'s.

        r is 3 where the wheel is off the ground (its fields are zeros).
        """
        codes[1, i] = 0
        flags[1, i] = True
        if not math.isfinite(gi):
            flags[0, i] = False
            return 2, 0, 0.0, 0
        if not gi > 0.0:  # off the ground
            codes[0, i] = 0
            flags[0, i] = True
            return 3, 0, 0.0, 0
        pos = math.log(gi)
        pos -= log_gap0
        pos /= step
        if not (pos >= 0.0 and pos < K - 1):
            flags[0, i] = False
            return 1, 0, 0.0, 0
        c = int(pos)
        cell = b + c
        if not ints[3, cell]:  # not certified
            flags[0, i] = False
            return 1, 0, 0.0, 0
        fr = pos - c
        s0, t, md = ints[0, cell], fr + floats[0, cell], ints[1, cell]
        if gi >= floats[1, cell]:  # above the switch
            s0, t, md = s0 + 4, fr - 1.0, ints[2, cell]
        codes[0, i] = md
        flags[0, i] = True
        return 0, s0, t, md

    @numba.njit(cache=True, nogil=True, inline="always")
    def _row(columns, f, s0, t):
        """Field f at stencil position t from row s0 (4-point Lagrange)."""
        bb, cc, d = t - 1.0, t - 2.0, t - 3.0
        bc, ad = bb * cc, t * d
        v = columns[f, s0] * (bc * d * (-1.0 / 6.0))
        v += columns[f, s0 + 1] * (ad * cc * 0.5)
        v += columns[f, s0 + 2] * (ad * bb * -0.5)
        v += columns[f, s0 + 3] * (bc * t * (1.0 / 6.0))
        return v

    @numba.njit(cache=True, nogil=True, inline="always")
    def lookup_one(i, gi, b, log_gap0, step, K, columns, ints, floats, out, codes,
                   flags):  # fmt: skip
        """Wheel i of gap gi, into column i of the outputs (compiled).

        Returns 0 where the table answered, 1 where the gap is left to the
        direct solve, 2 where it is not finite.
        """
        r, s0, t, _ = _locate(i, gi, b, log_gap0, step, K, ints, floats, codes,
                              flags)  # fmt: skip
        if r == 3:
            for f in range(columns.shape[0]):
                out[f, i] = 0.0
            return 0
        if r == 0:
            for f in range(columns.shape[0]):
                out[f, i] = _row(columns, f, s0, t)
        return r

    @numba.njit(cache=True, nogil=True, inline="always")
    def lookup_rows(i, gi, b, log_gap0, step, K, columns, ints, floats, out, codes,
                    flags, rows):  # fmt: skip
        """:func:`lookup_one` for the fields ``rows`` only (the others untouched).

        The same arithmetic field by field: a step that needs only some
        fields (the load, and the warm start's sinkage and deflection) gets
        them bit for bit as :func:`lookup_one` would.
        """
        r, s0, t, _ = _locate(i, gi, b, log_gap0, step, K, ints, floats, codes,
                              flags)  # fmt: skip
        if r == 3:
            for f in rows:
                out[f, i] = 0.0
            return 0
        if r == 0:
            for f in rows:
                out[f, i] = _row(columns, f, s0, t)
        return r

    @numba.njit(cache=True, nogil=True)
    def _kernel(g, base, log_gap0, step, K, columns, ints, floats, out, codes,
                flags):  # fmt: skip
        n_left = n_nonfinite = 0
        for i in range(g.size):
            r = lookup_one(i, g[i], base[i], log_gap0, step, K, columns, ints,
                           floats, out, codes, flags)  # fmt: skip
            n_left += r != 0
            n_nonfinite += r == 2
        return n_left, n_nonfinite

    def lookup_numba(g, base, log_gap0, step, columns, cells):
        """:func:`lookup_numpy`, compiled."""
        m = g.size
        out = np.empty((columns.shape[0], m))
        codes = np.empty((2, m), dtype=np.int8)
        flags = np.empty((2, m), dtype=bool)
        n_left, n_nonfinite = _kernel(
            g, base, log_gap0, step, cells.n_points, columns, cells.ints,
            cells.floats, out, codes, flags,
        )  # fmt: skip
        return out, codes, flags, n_left, n_nonfinite

    if os.environ.get("TERRAMECH_NUMBA", "1") != "0":  # the default with numba
        IMPLEMENTATION = "numba"
        lookup = lookup_numba
