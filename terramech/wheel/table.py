"""The section 4b wheel response tabulated against the gap.

Within one run of one model copy the soil, the tire and the tire stiffness do
not change, so the whole state of a wheel (mode, load, sinkage, deflection,
forces, torque) is a function of one number: the gap ``h - (Z - R)``
(docs/model.md §10). :class:`WheelTable` solves
:func:`terramech.wheel.solve.solve_gap` once on a grid of gaps, then answers each
step by 4-point Lagrange interpolation in ``log(gap)``: a few array
operations for all the wheels of all the copies, instead of iterated
quadratures.

Where the table cannot be trusted the direct solve answers instead, so the
result never depends on the table's reach: gaps below the grid or beyond it,
and cells whose stencil straddles a change of mode (rigid to flexible) or a
point where the root find did not converge (a bottomed-out tire, a wheel sunk
to its axle). The interpolation error is about 1e-7 of the load on the
default grid (tested against the direct solve, which stays the reference).

The per-step lookup lives in :mod:`terramech.wheel.lookup`: numpy, or a
compiled loop when the optional numba extra is installed (the same
arithmetic per wheel, a few times faster on the few wheels of a step).
:meth:`WheelTable.kernel` hands its arrays to the step loops' compiled
coupling.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field, fields
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from terramech.errors import InputError, check_range
from terramech.fields import outputs, params
from terramech.wheel import lookup as _lookup
from terramech.wheel.disk_cache import stored
from terramech.wheel.lookup import Cells, in_cells
from terramech.wheel.soil import Soil
from terramech.wheel.solve import DEFAULT_RTOL, check_gap, solve_gap
from terramech.wheel.state import (
    VALUE_FIELDS,
    Status,
    WheelState,
    pack_state,
    unpack_state,
)
from terramech.wheel.tire import Tire

__all__ = [
    "CELL_RTOL",
    "LAZY_BLOCK",
    "TABLE_POINTS",
    "LookupArrays",
    "WheelTable",
    "remembered",
]

#: Default number of grid points in log(gap): 1e-6 m to R/2 in steps of
#: about 1 % (the README's Performance section says how it was chosen).
TABLE_POINTS = 1200

#: Smallest tabulated gap [m]; below it the direct solve answers.
MIN_GAP = 1e-6

# The fields interpolated, in the order of the table's last axis.
_FIELDS = VALUE_FIELDS


#: Largest interpolation error accepted at a cell's midpoint: this share of
#: the load (forces), the load times R (torque), 10 R (lengths: 5 um for the
#: default tire) or 10 p_agp (the critical pressure: 2 Pa). The table is
#: built with root finds 1000 times tighter, so that their own error does not
#: count against the cells.
CELL_RTOL = 1e-6
_BUILD_RTOL = 1e-9


class LookupArrays(NamedTuple):
    """What a lookup needs besides the gaps (see :func:`terramech.wheel.lookup.lookup`).

    Attributes:
        base: (m,) each gap's first flat cell, ``set (K - 1)``.
        log_gap0: log of the first grid gap.
        step: the grid step in log(gap).
        columns: (F, P K) the tabulated fields.
        cells: the table's :class:`~terramech.wheel.lookup.Cells`.
    """

    base: np.ndarray
    log_gap0: float
    step: float
    columns: np.ndarray
    cells: Cells


#: Tables built by :meth:`WheelTable.cached`, by parameter values.
_CACHE: dict[tuple, WheelTable] = {}
_CACHE_SIZE = 8


def remembered(cache: dict, key, build, size: int = _CACHE_SIZE):
    """``cache[key]``, built by ``build()`` if missing; the oldest of ``size`` goes."""
    table = cache.get(key)
    if table is None:
        table = build()
        if len(cache) >= size:
            cache.pop(next(iter(cache)))
        cache[key] = table
    return table


_TIRE = tuple(params(Tire))
_SOIL = tuple(params(Soil))

#: Each tabulated field's error budget, as its output declares it
#: (:class:`terramech.fields.Output`).
_TOLERANCES = tuple(o.tolerance for o in outputs(WheelState))


def _scales(values: np.ndarray, tire: Tire) -> np.ndarray:
    """Per field, the magnitude that :data:`CELL_RTOL` is relative to."""
    load = np.maximum(values[..., 0], 1.0)
    R = np.broadcast_to(np.asarray(tire.radius, float), load.shape)
    p = np.broadcast_to(np.asarray(tire.ground_pressure, float), load.shape)
    by_kind = {"force": load, "torque": load * R, "length": 10 * R, "pressure": 10 * p}
    return np.stack([by_kind[kind] for kind in _TOLERANCES], axis=-1)


def _stencils(mode: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per cell, a 4-point stencil of one mode and sound points, if any.

    Returns:
        offset (P, K - 1), the first point relative to the cell (-1 centred,
        else 0 or -2), and good (P, K - 1), whether such a stencil exists.
    """
    P, K = mode.shape
    offset = np.full((P, K - 1), -1, dtype=np.int8)
    good = np.zeros((P, K - 1), dtype=bool)
    same = (mode[:, :-1] == mode[:, 1:]) & ok[:, :-1] & ok[:, 1:]  # (P, K - 1)
    for first in (-1, 0, -2):  # preference order: centred first
        start = np.arange(K - 1) + first
        valid = (start >= 0) & (start + 3 <= K - 1)
        s0 = np.clip(start, 0, K - 4)
        fits = valid[None, :] & same[:, s0] & same[:, s0 + 1] & same[:, s0 + 2]
        new = fits & ~good
        offset[new] = first
        good |= fits
    return offset, good


def _switches(mode, ok, grid, tire, soil, k1, rtol, mask=None) -> tuple:
    """Locate the gap of each change of mode inside a cell, by bisection.

    Only in the cells ``mask`` ((P, K - 1), or None: every cell).

    Returns:
        switch (P, K - 1): the gap [m] of the change (NaN where none);
        whether each switch cell has three sound points of its own mode on
        either side (its two cubics run through them and the switch); and
        (J, 2, F) the fields at each of the J switches (flat order), from
        below and from above.
    """
    P, K = mode.shape
    switch = np.full((P, K - 1), np.nan)
    fits = np.zeros((P, K - 1), dtype=bool)
    sound = ok[:, :-1] & ok[:, 1:]
    change = sound & (mode[:, :-1] != mode[:, 1:])
    p, c = np.nonzero(change if mask is None else change & mask)
    if p.size == 0:
        return switch, fits, np.zeros((0, 2, len(_FIELDS)))
    same = (mode[:, :-1] == mode[:, 1:]) & sound
    below = (
        (c >= 2) & same[p, np.clip(c - 2, 0, K - 2)] & same[p, np.clip(c - 1, 0, K - 2)]
    )
    above = (c + 3 <= K - 1) & same[p, np.clip(c + 1, 0, K - 2)]
    above &= same[p, np.clip(c + 2, 0, K - 2)]
    lo, hi = np.log(grid[c]), np.log(grid[c + 1])
    sub_tire = Tire(**{n: np.asarray(getattr(tire, n))[p, 0] for n in _TIRE})
    sub_soil = Soil(
        name=soil.name, **{n: np.asarray(getattr(soil, n))[p, 0] for n in _SOIL}
    )
    low_mode = mode[p, c]
    for _ in range(30):  # 2^-30 of a 2 % cell: the switch to 2e-11 of the gap
        mid = 0.5 * (lo + hi)
        state = solve_gap(
            np.exp(mid), sub_tire, sub_soil, k1[p, 0], rtol=rtol, modes_only=True
        )
        stays = state.mode == low_mode
        lo, hi = np.where(stays, mid, lo), np.where(stays, hi, mid)
    switch[p, c] = np.exp(hi)
    fits[p, c] = below & above
    sides = [
        solve_gap(np.exp(x), sub_tire, sub_soil, k1[p, 0], rtol=rtol) for x in (lo, hi)
    ]
    at = np.stack([np.stack([getattr(st, f) for f in _FIELDS], -1) for st in sides], 1)
    return switch, fits, at


#: A table built as wheels reach it (:meth:`WheelTable.build` with ``lazy``)
#: builds cells in blocks of this many, with the blocks on either side:
#: about 190 cells (a gap range of 1:7) the first time a wheel arrives.
LAZY_BLOCK = 64

#: Rows for switch nodes a lazy table holds per parameter set (a set has one
#: change of mode, rigid to flexible, in every case measured); switch cells
#: beyond them are solved directly.
SWITCH_ROWS_PER_SET = 4


class _Growth:
    """What a lazily built table knows of its cells, and how it writes them.

    Attributes:
        grid: (K,) the grid gaps [m].
        arrays: writable views of the table's read-only arrays, by field
            (``columns`` for ``values``).
        computed: (P, K) which grid points are solved; ok: (P, K) which of
            them converged with status OK.
        block: cells a block holds (:data:`LAZY_BLOCK` when the table was made).
        built: (P, ceil((K - 1) / block)) which blocks of cells are built.
        n_switches: the rows of ``switch_values`` in use.
        lock: held while cells are built (MuJoCo's threads may ask at once).
    """

    def __init__(self, grid: np.ndarray, arrays: dict):
        P, K = arrays["mode"].shape
        self.grid, self.arrays = grid, arrays
        self.computed = np.zeros((P, K), dtype=bool)
        self.ok = np.zeros((P, K), dtype=bool)
        self.block = LAZY_BLOCK
        self.built = np.zeros((P, -(-(K - 1) // self.block)), dtype=bool)
        self.n_switches = 0
        self.lock = threading.Lock()


@dataclass(frozen=True)
class _Start:
    """The two fields of a state that start the root finds (a warm start)."""

    rigid_sinkage: np.ndarray
    deflection: np.ndarray


def _certify(probe, flat, log_lo, step, columns, cells, tire, soil, k1, rtol):
    """Whether the flat cells ``flat`` interpolate the direct solve at ``probe``.

    Args:
        probe: (m,) log(gap) of each probe.
        flat: (m,) the flat cells (``set (K - 1) + cell``).
        log_lo: (m,) log(gap) of each cell's lower end.
        step: the grid step in log(gap).
        columns: (F, P K) the tabulated fields.
        cells: the table's :class:`~terramech.wheel.lookup.Cells`.
        tire: the parameter sets' tires, fields (P, 1).
        soil: their soils, fields (P, 1).
        k1: (P, 1) their tire stiffnesses [N/m].
        rtol: the build's load tolerance.

    A cell fits where its interpolant matches a solve at the build
    tolerance, warm-started from the interpolated sinkage and deflection (a
    start changes where the root finds stop within their tolerance only),
    within :data:`CELL_RTOL` of each field's scale, in the same mode. The
    check runs the lookup that :meth:`WheelTable.solve` runs.
    """
    guess, guess_mode = in_cells(
        columns, cells, flat, (probe - log_lo) / step, np.exp(probe)
    )
    warm = {
        f: np.where(np.isfinite(guess[_FIELDS.index(f)]), guess[_FIELDS.index(f)], 0.0)
        for f in ("rigid_sinkage", "deflection")
    }
    sets = flat // (cells.n_points - 1)
    sub_tire = Tire(**{n: np.asarray(getattr(tire, n))[sets, 0] for n in _TIRE})
    sub_soil = Soil(
        name=soil.name, **{n: np.asarray(getattr(soil, n))[sets, 0] for n in _SOIL}
    )
    check = solve_gap(np.exp(probe), sub_tire, sub_soil, k1[sets, 0], rtol=rtol,
                      warm_start=_Start(**warm))  # fmt: skip
    exact = np.stack([getattr(check, f) for f in _FIELDS])  # (F, m)
    scale = _scales(exact.T, sub_tire).T
    error = np.abs(guess - exact) <= CELL_RTOL * scale
    return np.all(error, axis=0) & (np.asarray(check.mode) == guess_mode)


def _finish(grid, columns, mode, ok, tire, soil, k1, rtol, log0, step, mask=None):
    """Each cell's stencil, switch and certification, from the grid points.

    For P parameter sets of K grid points; only the cells ``mask``
    ((P, K - 1), or None: every cell) are certified and searched for a
    switch, and each needs the grid points from two below it to three above
    it (its stencils' and its switch test's): a table built as wheels reach
    its cells (:meth:`WheelTable.build` with ``lazy``) finishes a few
    blocks of cells at a time, the same numbers as all at once.

    Args:
        grid: (K,) the grid gaps [m].
        columns: (F, P, K) the fields at the grid points.
        mode: (P, K) their modes.
        ok: (P, K) whether they converged with status OK.
        tire: the P sets' tires, fields (P, 1).
        soil: their soils, fields (P, 1).
        k1: (P, 1) their tire stiffnesses [N/m].
        rtol: the build's load tolerance.
        log0: the grid's first log(gap).
        step: its step in log(gap).
        mask: the cells to finish, or None.

    Returns:
        ``(offset, good, switch, switch_values, sound)`` as
        :class:`WheelTable`'s fields; outside ``mask`` ``good`` is False
        and ``switch`` NaN.
    """
    offset, good = _stencils(mode, ok)
    switch, sw_good, switch_values = _switches(
        mode, ok, grid, tire, soil, k1, rtol, mask
    )
    good = np.where(np.isnan(switch), good, sw_good)
    if mask is not None:
        good &= mask
    # Certify every cell where interpolation errs most: at its midpoint,
    # and in a switch cell at the middle of each side of the switch. A
    # cell whose interpolant misses the direct solve there by more than
    # CELL_RTOL (or gets the mode wrong) is solved directly. The check
    # runs the lookup that solve runs.
    cells = Cells.of(mode, offset, switch, good, switch_values, log0, step)
    flat_columns = columns.reshape(len(_FIELDS), -1)
    n_cells = mode.shape[1] - 1
    log_lo = log0 + step * np.broadcast_to(np.arange(n_cells), good.shape)
    across = ~np.isnan(switch)
    log_sw = np.log(np.where(across, switch, 1.0))
    # One probe per cell: the midpoint (the lower side's middle in a
    # switch cell); then the upper side's middle of the switch cells.
    first = np.where(across, 0.5 * (log_lo + log_sw), log_lo + 0.5 * step)
    todo = np.arange(good.size) if mask is None else np.flatnonzero(mask)
    good.ravel()[todo] &= _certify(
        first.ravel()[todo], todo, log_lo.ravel()[todo], step, flat_columns,
        cells, tire, soil, k1, rtol,
    )  # fmt: skip
    flat = np.flatnonzero(across)
    if flat.size:
        upper = 0.5 * (log_sw + log_lo + step).ravel()[flat]
        fits = _certify(upper, flat, log_lo.ravel()[flat], step, flat_columns,
                        cells, tire, soil, k1, rtol)  # fmt: skip
        good.ravel()[flat] &= fits
    sound = ok[:, :-1] & ok[:, 1:]
    return offset, good, switch, switch_values, sound


def _columns(obj, names: tuple[str, ...], shape: tuple[int, ...]) -> dict:
    """The named fields broadcast to ``shape`` and laid out as (P, 1) columns."""
    size = int(np.prod(shape, dtype=int))
    return {
        n: np.broadcast_to(np.asarray(getattr(obj, n), float), shape).reshape(size, 1)
        for n in names
    }


@dataclass(frozen=True, eq=False)
class WheelTable:
    """Wheel states against the gap for P parameter sets.

    Build it with :meth:`build`; call :meth:`solve` like
    :func:`~terramech.wheel.solve.solve_gap`.

    Attributes:
        tire: the tires, fields of the set shape.
        soil: the soils, fields of the set shape.
        tire_stiffness: k1 [N/m], of the set shape.
        set_shape: the broadcast shape S of the parameters.
        set_index: (S) which of the P distinct parameter sets each is.
        log_gap0: log of the first grid gap [log m].
        step: grid spacing in log(gap).
        values: (P, K, F) the interpolated fields at the grid points, in the
            order of :data:`~terramech.wheel.state.VALUE_FIELDS` (a view of
            field-major storage).
        mode: (P, K) the mode at the grid points.
        good: (P, K - 1) whether cell k (between points k and k + 1) may be
            interpolated (certified at its midpoint).
        offset: (P, K - 1) first stencil point of cell k relative to k: -1
            (centred), or 0 or -2 next to a change of mode.
        switch: (P, K - 1) the gap [m] where the mode changes inside cell k
            (NaN where it does not); such a cell interpolates each side's
            branch through three of its own grid points and the switch.
        switch_values: (J, 2, F) the fields at each switch (flat order of
            the switch cells), from below and from above.
        sound: (P, K - 1) whether both ends of cell k converged with status
            OK (only those cells start the direct solves).
        rtol: the load tolerance of the solves.
        cells: the per-cell lookup arrays (:class:`~terramech.wheel.lookup.Cells`).
        columns: (F, P K) the fields at every grid point, row-flat (a view
            of ``values``): what the lookups interpolate.
    """

    tire: Tire
    soil: Soil
    tire_stiffness: np.ndarray
    set_shape: tuple[int, ...]
    set_index: np.ndarray
    log_gap0: float
    step: float
    values: np.ndarray
    mode: np.ndarray
    good: np.ndarray
    offset: np.ndarray
    switch: np.ndarray
    switch_values: np.ndarray
    sound: np.ndarray
    rtol: float
    cells: Cells = field(init=False, repr=False)
    columns: np.ndarray = field(init=False, repr=False)
    _bases: dict = field(default_factory=dict, init=False, repr=False)
    _growth: _Growth | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        cells = Cells.of(
            self.mode, self.offset, self.switch, self.good, self.switch_values,
            self.log_gap0, self.step,
        )  # fmt: skip
        object.__setattr__(self, "cells", cells)
        F = self.values.shape[-1]
        columns = np.moveaxis(self.values, -1, 0).reshape(F, -1)  # a view if built
        object.__setattr__(self, "columns", columns)

    @classmethod
    def build(
        cls,
        tire: Tire,
        soil: Soil,
        tire_stiffness: ArrayLike,
        *,
        max_gap: float | None = None,
        points: int = TABLE_POINTS,
        rtol: float = DEFAULT_RTOL,
        lazy: bool = False,
    ) -> WheelTable:
        """Tabulate the wheel response for every parameter set.

        Args:
            tire: the tire; fields of any shape (the parameter sets).
            soil: the soil; fields broadcast with the tire's.
            tire_stiffness: k1 [N/m], broadcasts likewise.
            max_gap: largest tabulated gap [m]; default half the largest
                tire radius. Larger gaps are solved directly.
            points: grid points K (>= 8).
            rtol: load tolerance of the underlying solves.
            lazy: build no cell now, but each block of cells (and its
                neighbours) when a lookup first reaches it, in
                :meth:`complete`: the numbers of the table built at once,
                bit for bit, for the cost of the cells the wheels reach (a
                wheel of a 5 s run reaches 30 to 200 of the 1199 cells).

        Returns:
            The table.

        >>> t = WheelTable.build(Tire(), Soil.michigan_sandy_loam(15.0), 250e3)
        >>> s = t.solve([0.03, 0.12])
        >>> from terramech import Mode
        >>> [Mode(int(m)).name for m in s.mode]
        ['RIGID', 'FLEXIBLE']
        """
        if int(points) < 8:
            raise InputError(
                "points", f"must be >= 8; got {points}. The default is {TABLE_POINTS}."
            )
        k1 = check_range(
            "tire_stiffness", tire_stiffness, 0.0, low_open=True, unit="N/m",
            fix="Give the radial tire stiffness k1 in N/m.",
        )  # fmt: skip
        shapes = [np.shape(getattr(tire, n)) for n in _TIRE]
        shapes += [np.shape(getattr(soil, n)) for n in _SOIL]
        shape = np.broadcast_shapes(k1.shape, *shapes)
        # Identical parameter sets (many copies of one car on one soil) share
        # one table: tabulate the distinct ones and map every set to its own.
        columns = {**_columns(tire, _TIRE, shape), **_columns(soil, _SOIL, shape)}
        columns["k1"] = np.broadcast_to(k1, shape).reshape(-1, 1)
        matrix = np.hstack(list(columns.values()))
        distinct, inverse = np.unique(matrix, axis=0, return_inverse=True)
        set_index = inverse.reshape(shape).astype(np.int64)
        P = distinct.shape[0]
        rows = {name: distinct[:, [k]] for k, name in enumerate(columns)}
        sets_tire = Tire(**{n: rows[n] for n in _TIRE})
        sets_soil = Soil(name=soil.name, **{n: rows[n] for n in _SOIL})
        k1_sets = rows["k1"]
        top = 0.5 * float(np.max(tire.radius)) if max_gap is None else float(max_gap)
        check_range(
            "max_gap", top, MIN_GAP * 10, low_open=True, unit="m",
            fix="Give the largest gap to tabulate in metres.",
        )  # fmt: skip
        log0 = float(np.log(MIN_GAP))
        step = (float(np.log(top)) - log0) / (int(points) - 1)
        gaps = np.exp(log0 + step * np.arange(int(points)))[None, :]
        grid = np.broadcast_to(gaps, (P, int(points)))
        tight = min(rtol, _BUILD_RTOL)
        fields_ = {
            "tire": sets_tire, "soil": sets_soil, "tire_stiffness": k1_sets,
            "set_shape": tuple(shape), "set_index": set_index, "log_gap0": log0,
            "step": step, "rtol": rtol,
        }  # fmt: skip
        if lazy:
            return cls._empty(gaps[0], fields_)
        state = solve_gap(grid, sets_tire, sets_soil, k1_sets, rtol=tight)
        # Field-major storage: each lookup gathers (F, 4, m) and every field
        # of the result is a contiguous row. ``values`` is its (P, K, F) view.
        columns = np.stack([getattr(state, f) for f in _FIELDS])  # (F, P, K)
        values = np.moveaxis(columns, 0, -1)
        mode = np.asarray(state.mode)
        ok = np.asarray(state.converged) & (np.asarray(state.status) == Status.OK)
        offset, good, switch, switch_values, sound = _finish(
            gaps[0], columns, mode, ok, sets_tire, sets_soil, k1_sets, tight, log0,
            step,
        )  # fmt: skip
        for array in (columns, mode, good, offset, switch, sound, set_index,
                      switch_values):  # fmt: skip
            array.setflags(write=False)
        return cls(
            values=values, mode=mode, good=good, offset=offset, switch=switch,
            switch_values=switch_values, sound=sound, **fields_,
        )  # fmt: skip

    @classmethod
    def _empty(cls, grid: np.ndarray, fields_: dict) -> WheelTable:
        """A table with no cell built yet: :meth:`build` with ``lazy``."""
        P, K, F = fields_["tire_stiffness"].shape[0], grid.size, len(_FIELDS)
        columns = np.full((F, P, K), np.nan)
        arrays = {
            "columns": columns,
            "mode": np.zeros((P, K), dtype=np.int8),
            "good": np.zeros((P, K - 1), dtype=bool),
            "offset": np.full((P, K - 1), -1, dtype=np.int8),
            "switch": np.full((P, K - 1), np.nan),
            "switch_values": np.zeros((SWITCH_ROWS_PER_SET * P, 2, F)),
            "sound": np.zeros((P, K - 1), dtype=bool),
        }
        writable = {name: a[...] for name, a in arrays.items()}
        for array in (*arrays.values(), fields_["set_index"]):
            array.setflags(write=False)
        arrays["values"] = np.moveaxis(arrays.pop("columns"), 0, -1)
        table = cls(**arrays, **fields_)
        a = table
        cells = Cells.of(
            a.mode, a.offset, a.switch, a.good, a.switch_values, a.log_gap0, a.step,
            capacity=a.switch_values.shape[0],
        )  # fmt: skip
        object.__setattr__(table, "cells", cells)
        object.__setattr__(table, "_growth", _Growth(grid, writable))
        return table

    @property
    def lazy(self) -> bool:
        """Whether cells are built as lookups reach them (:meth:`build`'s ``lazy``)."""
        return self._growth is not None

    def built(self) -> np.ndarray:
        """(P, K - 1) which cells are built (all of them unless :attr:`lazy`)."""
        g = self._growth
        if g is None:
            return np.ones(self.good.shape, dtype=bool)
        B = g.block
        return np.repeat(g.built, B, axis=1)[:, : self.good.shape[1]]

    def _grow(self, flat: np.ndarray) -> None:
        """Build the blocks of cells around the flat cells ``flat`` not built yet.

        Each cell's block of :data:`LAZY_BLOCK` cells and the blocks on either
        side: the grid points they need, solved in one call, then their
        stencils, switches and certification (:func:`_finish`, the numbers
        of :meth:`build` without ``lazy``), written so that lookups on other
        threads see a cell only once it is whole (:meth:`Cells.fill`).
        """
        g = self._growth
        P, K = self.mode.shape
        n, B = K - 1, g.block
        with g.lock:
            sets, cell = np.divmod(np.asarray(flat, dtype=np.int64), n)
            want = np.zeros(g.built.shape, dtype=bool)
            for d in (-1, 0, 1):
                want[sets, np.clip(cell // B + d, 0, want.shape[1] - 1)] = True
            want &= ~g.built
            if not want.any():
                return
            rows = np.flatnonzero(want.any(axis=1))
            mask = np.repeat(want[rows], B, axis=1)[:, :n]  # (R, K - 1)
            need = np.zeros((rows.size, K), dtype=bool)
            for d in range(-2, 4):  # cell c needs the points c - 2 to c + 3
                lo, hi = max(0, -d), min(n, K - d)
                need[:, lo + d : hi + d] |= mask[:, lo:hi]
            r, k = np.nonzero(need & ~g.computed[rows])
            tight = min(self.rtol, _BUILD_RTOL)
            if r.size:
                p = rows[r]
                state = solve_gap(g.grid[k], *self._sets(p), rtol=tight)
                for f, name in enumerate(_FIELDS):
                    g.arrays["columns"][f, p, k] = getattr(state, name)
                g.arrays["mode"][p, k] = state.mode
                g.ok[p, k] = np.asarray(state.converged) & (state.status == Status.OK)
                g.computed[p, k] = True
            tire, soil, k1 = self._sets(rows, column=True)
            mode, ok = self.mode[rows], g.ok[rows]
            offset, good, switch, values, sound = _finish(
                g.grid, np.asarray(self.columns).reshape(-1, P, K)[:, rows], mode, ok,
                tire, soil, k1, tight, self.log_gap0, self.step, mask,
            )  # fmt: skip
            sub = Cells.of(mode, offset, switch, good, values, self.log_gap0, self.step)
            r, c = np.nonzero(mask)
            p, sub_flat = rows[r], r * n + c
            ints = np.array(sub.ints[:, sub_flat])
            ints[0] += (p - r) * K  # a sub-table's row r is set p
            index = ints[4]
            across = np.flatnonzero(index >= 0)
            free = g.arrays["switch_values"].shape[0] - g.n_switches
            if across.size > free:  # more switches than room: solved directly
                ints[3, across[free:]] = 0
                ints[4, across[free:]] = -1
                across = across[:free]
            new = g.n_switches + np.arange(across.size)
            g.arrays["switch_values"][new] = values[index[across]]
            nodes = sub.nodes[index[across]]
            ints[4, across] = new
            g.n_switches += across.size
            for name, array in (("offset", offset), ("switch", switch),
                                ("sound", sound)):  # fmt: skip
                g.arrays[name][p, c] = array[r, c]
            self.cells.fill(p * n + c, ints, sub.floats[:, sub_flat], new, nodes)
            g.arrays["good"][p, c] = ints[3].astype(bool)
            g.built |= want

    def _sets(self, sets: np.ndarray, column: bool = False) -> tuple:
        """The tire, soil and k1 of parameter sets ``sets``: fields (m,), or (m, 1)."""
        pick = (lambda a: a[sets]) if column else (lambda a: a[sets, 0])
        tire = Tire(**{n: pick(np.asarray(getattr(self.tire, n))) for n in _TIRE})
        soil = Soil(
            name=self.soil.name,
            **{n: pick(np.asarray(getattr(self.soil, n))) for n in _SOIL},
        )
        return tire, soil, pick(self.tire_stiffness)

    @classmethod
    def cached(
        cls,
        tire: Tire,
        soil: Soil,
        tire_stiffness: ArrayLike,
        *,
        max_gap: float | None = None,
        points: int = TABLE_POINTS,
        rtol: float = DEFAULT_RTOL,
    ) -> WheelTable:
        """:meth:`build`, remembered for the same parameter values.

        Many objects describing one soil and tire (one per model copy, say)
        then share one table. The cache holds the last few tables; a table
        of one parameter set is also kept on disk for the next process
        (:mod:`terramech.wheel.disk_cache`). A table of several (a batch's,
        a study chunk's) is built ``lazy``: only the cells its wheels reach.
        """
        k1 = np.asarray(tire_stiffness, dtype=float)
        shapes = [np.shape(getattr(tire, n)) for n in _TIRE]
        shapes += [np.shape(getattr(soil, n)) for n in _SOIL]
        shape = np.broadcast_shapes(k1.shape, *shapes)
        parts = [
            np.broadcast_to(np.asarray(getattr(tire, n), float), shape) for n in _TIRE
        ]
        parts += [
            np.broadcast_to(np.asarray(getattr(soil, n), float), shape) for n in _SOIL
        ]
        parts.append(np.broadcast_to(k1, shape))
        key = (shape, b"".join(np.ascontiguousarray(p).tobytes() for p in parts))
        key += (max_gap, int(points), float(rtol), soil.name)

        one = math.prod(shape) == 1

        def build():
            return cls.build(tire, soil, k1, max_gap=max_gap, points=points,
                             rtol=rtol, lazy=not one)  # fmt: skip

        if one:  # one parameter set (a run's): built at once and kept on disk
            return remembered(_CACHE, key, lambda: stored("wheel", key, build, cls))
        return remembered(_CACHE, key, build)

    @property
    def max_gap(self) -> float:
        """The largest tabulated gap [m]."""
        return float(np.exp(self.log_gap0 + self.step * (self.mode.shape[1] - 1)))

    def solve(self, gap: ArrayLike, warm_start: WheelState | None = None) -> WheelState:
        """The wheel states for gaps [m]: :func:`~terramech.wheel.solve.solve_gap` by table.

        Args:
            gap: gaps [m]; the set shape must broadcast to its shape.
            warm_start: the previous state, used by the direct solves.

        Returns:
            The wheel states, fields of the shape of ``gap``.

        Raises:
            terramech.errors.InputError: for a non-finite gap or shapes that
                do not broadcast.
        """  # noqa: E501
        return unpack_state(
            *self.solve_packed(np.asarray(gap, dtype=float), warm_start)
        )

    def solve_packed(self, gap: np.ndarray, warm_start: WheelState | None = None):
        """:meth:`solve`, packed: ``(values, codes, converged)`` (see :meth:`lookup`).

        Raises:
            terramech.errors.InputError: for a non-finite gap.
        """
        values, codes, flags, n_left, n_nonfinite = self.lookup(gap)
        if n_nonfinite:
            check_gap(gap)
        if n_left:
            self.complete(gap, values, codes, flags, warm_start)
        return values, codes, flags[1]

    def kernel(self, shape: tuple[int, ...]) -> LookupArrays:
        """What a lookup of gaps of ``shape`` needs, for the compiled kernels.

        Raises:
            terramech.errors.InputError: if the table's parameter sets do not
                broadcast to ``shape``.
        """
        return LookupArrays(
            self.base(shape), self.log_gap0, self.step, self.columns, self.cells
        )

    def lookup(self, gap: np.ndarray) -> tuple:
        """What the table answers, packed: the step loops' fast path.

        :meth:`solve` is this, :meth:`complete` where the table did not
        answer, and :func:`~terramech.wheel.state.unpack_state`.

        Args:
            gap: (*shape) gaps [m], float.

        Returns:
            ``(values, codes, flags, n_left, n_nonfinite)``: (F, *shape)
            values in the order of :data:`~terramech.wheel.state.VALUE_FIELDS`,
            (2, *shape) int8 mode and status, (2, *shape) bool whether the
            table answered and whether converged, the number of gaps left to
            :meth:`complete`, and the number that are not finite (then
            nothing else is meaningful).
        """
        shape = gap.shape
        out, codes, flags, n_left, n_nonfinite = _lookup.lookup(
            gap.reshape(-1), *self.kernel(shape)
        )
        F = len(_FIELDS)
        return (
            out.reshape(F, *shape),
            codes.reshape(2, *shape),
            flags.reshape(2, *shape),
            n_left,
            n_nonfinite,
        )

    def complete(self, gap, values, codes, flags, warm_start=None, base=None) -> None:
        """Solve directly, in place, the gaps :meth:`lookup` left (finite gaps).

        A lazy table first builds the cells the gaps reached and answers
        those from them. Then the direct solve: gaps beyond the grid or in a
        cell that failed its certification;
        ``warm_start`` (a :class:`~terramech.wheel.state.WheelState` of the
        gaps' shape, or None) starts the root finds where the table cannot.
        ``base`` (the gaps' entries of :meth:`base`, flat) names the
        parameter sets of gaps that are a part of a call's (one copy's
        wheels); None: ``base(gap.shape)``.
        """
        g = gap.reshape(-1)
        shape = gap.shape
        F, m = len(_FIELDS), g.size
        out, codes, flags = (
            values.reshape(F, m),
            codes.reshape(2, m),
            flags.reshape(2, m),
        )
        base = self.base(shape) if base is None else base
        direct = np.flatnonzero(~flags[0])
        if self._growth is not None and direct.size:
            direct = self._reach(g, base, direct, out, codes, flags)
        if not direct.size:
            return
        K = self.mode.shape[1]
        pos = (np.log(g[direct]) - self.log_gap0) / self.step
        cell = np.floor(pos).astype(np.int64)
        inside = (cell >= 0) & (cell <= K - 2)
        sets = base[direct] // (K - 1)
        warm = self._warm(direct, g[direct], sets, cell, inside, shape, warm_start)
        self._direct(direct, g[direct], sets, warm, out, codes, flags)

    def _reach(self, g, base, direct, out, codes, flags) -> np.ndarray:
        """A lazy table: build the cells the gaps ``direct`` reached, look them up.

        Returns:
            The gaps still left to the direct solve (outside the grid, or in
            a cell that failed its certification).
        """
        K = self.mode.shape[1]
        with np.errstate(divide="ignore", invalid="ignore"):
            pos = (np.log(g[direct]) - self.log_gap0) / self.step
        inside = (pos >= 0.0) & (pos < K - 1)
        cell = np.where(inside, pos, 0.0).astype(np.int64)
        sets = base[direct] // (K - 1)
        growth = self._growth
        unbuilt = inside & ~growth.built[sets, cell // growth.block]
        if not unbuilt.any():
            return direct
        self._grow(base[direct[unbuilt]] + cell[unbuilt])
        idx = direct[unbuilt]
        again = _lookup.lookup(
            g[idx], base[idx], self.log_gap0, self.step, self.columns, self.cells
        )
        out[:, idx], codes[:, idx], flags[:, idx] = again[:3]
        return direct[~flags[0, direct]]

    def base(self, shape: tuple[int, ...]) -> np.ndarray:
        """(m,) the first flat cell of each gap's parameter set: ``set (K - 1)``.

        For gaps of ``shape`` (flattened); remembered for the last few shapes.
        """
        base = self._bases.get(shape)
        if base is None:
            try:
                sets = np.broadcast_to(self.set_index, shape)
            except ValueError:
                raise InputError(
                    "gap",
                    f"shape {shape} does not broadcast with the table's parameter "
                    f"sets of shape {self.set_shape}. Build the table with "
                    "parameters shaped like the gaps (for example (n_copies, 1)).",
                ) from None
            base = sets.ravel() * (self.mode.shape[1] - 1)
            base.setflags(write=False)
            if len(self._bases) >= 8:
                self._bases.pop(next(iter(self._bases)))
            self._bases[shape] = base
        return base

    def _warm(self, idx, g, sets, cell, inside, shape, warm_start) -> WheelState:
        """Starting points for the direct solves: the table's, else the caller's.

        ``idx`` are the flat positions of the direct solves; ``g``, ``sets``,
        ``cell`` and ``inside`` are theirs. Inside the grid the sinkage and
        deflection are interpolated linearly between the cell's ends (close
        enough to start a root find near its end even where the mode changes
        in the cell).
        """
        warm = None
        if warm_start is not None:
            try:
                warm = {
                    k: np.broadcast_to(np.asarray(v), shape).ravel()[idx]
                    for k, v in warm_start.as_dict().items()
                }
            except ValueError:
                warm = None  # a state of another shape: start from the table
        if warm is None:
            warm = {f.name: np.zeros(idx.size) for f in fields(WheelState)}
        here = inside.copy()
        # Only sound cells start the root finds: next to a bottomed-out tire
        # N(delta) is not monotone and a start there misleads the bracket.
        here[here] = self.sound[sets[here], cell[here]]
        if np.any(here):
            s, c = sets[here], cell[here]
            f = (np.log(g[here]) - self.log_gap0) / self.step - c
            for name in ("rigid_sinkage", "deflection"):
                k = _FIELDS.index(name)
                lo, hi = self.values[s, c, k], self.values[s, c + 1, k]
                value = np.array(warm[name], dtype=float)
                value[here] = lo + f * (hi - lo)
                warm[name] = value
        return WheelState(**warm)

    def _direct(self, idx, g, s, warm, out, codes, flags):
        state = solve_gap(g, *self._sets(s), warm_start=warm, rtol=self.rtol)
        values, state_codes, converged = pack_state(state)
        out[:, idx] = values
        codes[:, idx] = state_codes
        flags[1, idx] = converged
