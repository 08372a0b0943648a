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
    "switch_nodes",
]

_STENCIL = np.arange(4)


#: A switch cell's packed row per branch: its four node positions (in cell
#: units from the cell's lower end), their inverse Lagrange denominators,
#: then the F fields at the switch node.
SWITCH_NODES = 4
_BRANCH_NODES = (  # below the switch: three grid points then the switch;
    (-2.0, -1.0, 0.0, None),  # above: the switch then three grid points
    (None, 1.0, 2.0, 3.0),
)


@dataclass(frozen=True, eq=False)
class Cells:
    """Per cell, flat over (P, K - 1): what a lookup needs, gathered once.

    Cell ``p (K - 1) + k`` is cell k (between grid points k and k + 1) of
    parameter set p. A gap in a cell is answered by the cubic through four
    grid points: ``start`` is the flat row (``p K + first point``) of the
    first and the position in stencil units is ``f + shift`` for the
    fraction f of the cell. A switch cell (the mode changes inside it, at
    ``switch``) holds a cubic for each side through the switch itself: below
    it the grid points k - 2, k - 1, k (rows ``start`` to ``start + 2``) and
    the switch node, above it the switch node and the points k + 1 to k + 3
    (rows ``start + 3`` on). The fields at the switch node, the nodes'
    positions and their Lagrange denominators are packed in ``nodes``. With
    the switch as a node neither side extrapolates across the kink the
    switch puts in the response (docs/model.md §10).

    Attributes:
        start: int64, the first stencil row (below the switch in a switch
            cell).
        shift: float, minus the stencil offset (unused in a switch cell).
        mode: int8, the cell's mode (below the switch in a switch cell).
        upper_mode: int8, the mode above a switch.
        switch: float, the switch gap [m], NaN where there is none.
        good: bool, certified: the table answers there.
        fast: bool, certified and without a switch.
        index: int64, a switch cell's row of ``nodes``, -1 elsewhere.
        nodes: (J, 2, 8 + F) per switch cell and side (below, above): node
            positions (4), inverse denominators (4), the fields at the switch
            node (F).
        n_points: K, grid points per parameter set.
    """

    start: np.ndarray
    shift: np.ndarray
    mode: np.ndarray
    upper_mode: np.ndarray
    switch: np.ndarray
    good: np.ndarray
    fast: np.ndarray
    index: np.ndarray
    nodes: np.ndarray
    n_points: int
    ints: np.ndarray = field(repr=False)
    floats: np.ndarray = field(repr=False)
    _writable: dict | None = field(default=None, repr=False)

    @classmethod
    def of(
        cls, mode, offset, switch, good, switch_values, log_gap0, step, capacity=None
    ) -> Cells:
        """From a table's (P, K) modes and (P, K - 1) offsets, switches and flags.

        Args:
            mode: (P, K) the modes at the grid points.
            offset: (P, K - 1) each cell's first stencil point, relative.
            switch: (P, K - 1) the switch gaps [m], NaN where none.
            good: (P, K - 1) certified.
            switch_values: (J, 2, F) the fields at each switch, from below
                and from above, for the J switch cells in flat order (more
                rows are ignored).
            log_gap0: log of the first grid gap.
            step: the grid step in log(gap).
            capacity: for a table that adds cells later (:meth:`fill`): the
                rows of ``nodes`` to hold (at least J); None: the cells are
                final.

        The compiled lookup takes the cells packed in three arrays, ``ints``
        (5, n): start, mode, upper mode, good, switch index; ``floats``
        (2, n): shift, switch; and ``nodes``. The named attributes are views
        of them. Every array is read-only; cells that :meth:`fill` adds later
        are written through private writable views.
        """
        P, K = mode.shape
        cells = np.arange(K - 1)
        has_switch = ~np.isnan(switch)
        first = np.clip(cells + np.where(has_switch, -2, offset), 0, K - 4)
        flat_switch = np.flatnonzero(has_switch)
        index = np.full(has_switch.size, -1, dtype=np.int64)
        index[flat_switch] = np.arange(flat_switch.size)
        ints = np.concatenate(
            [
                np.stack(
                    [np.arange(P)[:, None] * K + first, mode[:, :-1], mode[:, 1:], good]
                )
                .astype(np.int64)
                .reshape(4, -1),
                index[None],
            ]
        )
        floats = np.stack(
            [np.where(has_switch, 0.0, -offset.astype(float)), switch]
        ).reshape(2, -1)
        cell_of = flat_switch % (K - 1)
        at = (np.log(switch.reshape(-1)[flat_switch]) - log_gap0) / step - cell_of
        values = np.asarray(switch_values, dtype=float)
        J, F = flat_switch.size, values.shape[-1]
        rows = J if capacity is None else max(J, int(capacity))
        nodes = np.zeros((rows, 2, 2 * SWITCH_NODES + F))
        nodes[:J] = switch_nodes(at, values[:J].reshape(J, 2, F))
        fast = (good & ~has_switch).reshape(-1)
        numpy_side = {
            "mode": ints[1].astype(np.int8),
            "upper_mode": ints[2].astype(np.int8),
            "good": ints[3].astype(bool),
        }
        arrays = {"ints": ints, "floats": floats, "fast": fast, "nodes": nodes}
        arrays.update(numpy_side)
        growing = capacity is not None
        writable = {k: v[...] for k, v in arrays.items()} if growing else None
        for array in arrays.values():
            array.setflags(write=False)
        return cls(
            start=ints[0], shift=floats[0], switch=floats[1], index=ints[4],
            nodes=nodes, n_points=K, ints=ints, floats=floats, fast=fast,
            _writable=writable, **numpy_side,
        )  # fmt: skip

    def fill(self, flat, ints, floats, rows, nodes) -> None:
        """Write cells that were not built yet (a table built as wheels reach it).

        Everything but the certification first, the certification last: a
        lookup that reads a cell while it is written (on another of
        MuJoCo's threads) finds it not certified and leaves its wheel to the
        table's :meth:`~terramech.wheel.table.WheelTable.complete`.

        Args:
            flat: (m,) the flat cells.
            ints: (5, m) their start, mode, upper mode, certification and
                switch row (``rows``' entries, or -1).
            floats: (2, m) their shift and switch gap.
            rows: (J,) the rows of ``nodes`` of their switch cells.
            nodes: (J, 2, 8 + F) those rows (:func:`switch_nodes`).

        Raises:
            ValueError: the cells are final (built without ``capacity``).
        """
        w = self._writable
        if w is None:
            raise ValueError("these cells are final: build them with a capacity")
        w["nodes"][rows] = nodes
        w["floats"][:, flat] = floats
        for r in (0, 1, 2, 4):
            w["ints"][r, flat] = ints[r]
        w["mode"][flat], w["upper_mode"][flat] = ints[1], ints[2]
        good = ints[3].astype(bool)
        w["fast"][flat] = good & (ints[4] < 0)
        w["good"][flat] = good
        w["ints"][3, flat] = ints[3]  # last: the cells answer from here on


def switch_nodes(at: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Switch cells' packed rows (J, 2, 8 + F), below and above the switch.

    Args:
        at: (J,) each switch's position in its cell, in cell units.
        values: (J, 2, F) the fields at each switch, from below and above.
    """
    J, _, F = values.shape
    nodes = np.empty((J, 2, 2 * SWITCH_NODES + F))
    for b, fixed in enumerate(_BRANCH_NODES):
        x = np.stack([at if v is None else np.full(at.shape, v) for v in fixed], -1)
        diff = x[:, :, None] - x[:, None, :]  # (J, 4, 4)
        diff[:, np.arange(4), np.arange(4)] = 1.0
        nodes[:, b, :4] = x
        nodes[:, b, 4:8] = 1.0 / np.prod(diff, axis=2)
        nodes[:, b, 8:] = values[:, b]
    return nodes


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


def _across(columns, cells, cell, f, upper) -> np.ndarray:
    """Values (F, m) in switch cells: each side's cubic through the switch node."""
    K = cells.n_points
    packed = cells.nodes[cells.index[cell], upper.astype(np.intp)]  # (m, 8 + F)
    a = f[:, None] - packed[:, :4]  # (m, 4): x - x_j
    inv = packed[:, 4:8]
    w = (
        inv[:, 0] * (a[:, 1] * a[:, 2] * a[:, 3]),
        inv[:, 1] * (a[:, 0] * a[:, 2] * a[:, 3]),
        inv[:, 2] * (a[:, 0] * a[:, 1] * a[:, 3]),
        inv[:, 3] * (a[:, 0] * a[:, 1] * a[:, 2]),
    )
    start = cells.start[cell]
    # A switch in the last cells has no three points above it: never
    # certified, so its value here (the table's build probes every cell)
    # only starts a root find; keep its stencil inside the row.
    last = (start // K) * K + K - 3
    first = np.where(upper, np.minimum(start + 3, last), start)
    grid = columns[:, first + np.arange(3)[:, None]]  # (F, 3, m)
    at = packed[:, 8:].T  # (F, m)
    lower = ~upper
    out = np.where(lower, grid[:, 0], at) * w[0]
    out += np.where(lower, grid[:, 1], grid[:, 0]) * w[1]
    out += np.where(lower, grid[:, 2], grid[:, 1]) * w[2]
    out += np.where(lower, at, grid[:, 2]) * w[3]
    return out


def in_cells(columns, cells, cell, f, gap) -> tuple[np.ndarray, np.ndarray]:
    """Values (F, m) and modes (m,) at fraction ``f`` of the flat cells ``cell``.

    A regular cell interpolates with its stencil; a switch cell with the
    cubic of the gap's side through the switch node.
    """
    start, t, mode = cells.start[cell], f + cells.shift[cell], cells.mode[cell]
    out = interpolate(columns, start, t)
    across = cells.index[cell] >= 0
    if across.any():
        upper = gap[across] >= cells.switch[cell[across]]
        out[:, across] = _across(columns, cells, cell[across], f[across], upper)
        mode = mode.copy()
        mode[np.flatnonzero(across)[upper]] = cells.upper_mode[cell[across][upper]]
    return out, mode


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
    def _locate(i, gi, b, log_gap0, step, K, ints, floats, nodes, codes, flags):
        """Wheel i's stencil: ``(r, s0, w0, w1, w2, w3, j, side)``.

        r as :func:`lookup_one`'s, 3 where the wheel is off the ground (its
        fields are zeros); s0 the first grid row; w the weights of the four
        nodes; j the switch cell's row of ``nodes`` (-1: none) and ``side``
        0 below the switch, 1 above.
        """
        codes[1, i] = 0
        flags[1, i] = True
        if not math.isfinite(gi):
            flags[0, i] = False
            return 2, 0, 0.0, 0.0, 0.0, 0.0, -1, 0
        if not gi > 0.0:  # off the ground
            codes[0, i] = 0
            flags[0, i] = True
            return 3, 0, 0.0, 0.0, 0.0, 0.0, -1, 0
        pos = math.log(gi)
        pos -= log_gap0
        pos /= step
        if not (pos >= 0.0 and pos < K - 1):
            flags[0, i] = False
            return 1, 0, 0.0, 0.0, 0.0, 0.0, -1, 0
        c = int(pos)
        cell = b + c
        if not ints[3, cell]:  # not certified
            flags[0, i] = False
            return 1, 0, 0.0, 0.0, 0.0, 0.0, -1, 0
        fr = pos - c
        s0, md, j = ints[0, cell], ints[1, cell], ints[4, cell]
        flags[0, i] = True
        if j < 0:
            t = fr + floats[0, cell]
            bb, cc, d = t - 1.0, t - 2.0, t - 3.0
            bc, ad = bb * cc, t * d
            codes[0, i] = md
            return (0, s0, bc * d * (-1.0 / 6.0), ad * cc * 0.5, ad * bb * -0.5,
                    bc * t * (1.0 / 6.0), -1, 0)  # fmt: skip
        side = 0
        if gi >= floats[1, cell]:  # above the switch
            side, md, s0 = 1, ints[2, cell], s0 + 3
        a0 = fr - nodes[j, side, 0]
        a1 = fr - nodes[j, side, 1]
        a2 = fr - nodes[j, side, 2]
        a3 = fr - nodes[j, side, 3]
        codes[0, i] = md
        return (0, s0, nodes[j, side, 4] * (a1 * a2 * a3),
                nodes[j, side, 5] * (a0 * a2 * a3), nodes[j, side, 6] * (a0 * a1 * a3),
                nodes[j, side, 7] * (a0 * a1 * a2), j, side)  # fmt: skip

    @numba.njit(cache=True, nogil=True, inline="always")
    def _value(columns, nodes, f, s0, w0, w1, w2, w3, j, side):
        """Field f from the stencil :func:`_locate` found."""
        if j < 0:
            v = columns[f, s0] * w0
            v += columns[f, s0 + 1] * w1
            v += columns[f, s0 + 2] * w2
            v += columns[f, s0 + 3] * w3
        elif side == 0:
            v = columns[f, s0] * w0
            v += columns[f, s0 + 1] * w1
            v += columns[f, s0 + 2] * w2
            v += nodes[j, 0, 8 + f] * w3
        else:
            v = nodes[j, 1, 8 + f] * w0
            v += columns[f, s0] * w1
            v += columns[f, s0 + 1] * w2
            v += columns[f, s0 + 2] * w3
        return v

    @numba.njit(cache=True, nogil=True, inline="always")
    def lookup_one(i, gi, b, log_gap0, step, K, columns, ints, floats, nodes, out,
                   codes, flags):  # fmt: skip
        """Wheel i of gap gi, into column i of the outputs (compiled).

        Returns 0 where the table answered, 1 where the gap is left to the
        direct solve, 2 where it is not finite.
        """
        r, s0, w0, w1, w2, w3, j, side = _locate(
            i, gi, b, log_gap0, step, K, ints, floats, nodes, codes, flags
        )
        if r == 3:
            for f in range(columns.shape[0]):
                out[f, i] = 0.0
            return 0
        if r == 0:
            for f in range(columns.shape[0]):
                out[f, i] = _value(columns, nodes, f, s0, w0, w1, w2, w3, j, side)
        return r

    @numba.njit(cache=True, nogil=True, inline="always")
    def lookup_rows(i, gi, b, log_gap0, step, K, columns, ints, floats, nodes, out,
                    codes, flags, rows):  # fmt: skip
        """:func:`lookup_one` for the fields ``rows`` only (the others untouched).

        The same arithmetic field by field: a step that needs only some
        fields (the load, and the warm start's sinkage and deflection) gets
        them bit for bit as :func:`lookup_one` would.
        """
        r, s0, w0, w1, w2, w3, j, side = _locate(
            i, gi, b, log_gap0, step, K, ints, floats, nodes, codes, flags
        )
        if r == 3:
            for f in rows:
                out[f, i] = 0.0
            return 0
        if r == 0:
            for f in rows:
                out[f, i] = _value(columns, nodes, f, s0, w0, w1, w2, w3, j, side)
        return r

    @numba.njit(cache=True, nogil=True)
    def _kernel(g, base, log_gap0, step, K, columns, ints, floats, nodes, out,
                codes, flags):  # fmt: skip
        n_left = n_nonfinite = 0
        for i in range(g.size):
            r = lookup_one(i, g[i], base[i], log_gap0, step, K, columns, ints,
                           floats, nodes, out, codes, flags)  # fmt: skip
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
            cells.floats, cells.nodes, out, codes, flags,
        )  # fmt: skip
        return out, codes, flags, n_left, n_nonfinite

    if os.environ.get("TERRAMECH_NUMBA", "1") != "0":  # the default with numba
        IMPLEMENTATION = "numba"
        lookup = lookup_numba
