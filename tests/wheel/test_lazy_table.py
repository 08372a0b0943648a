"""A wheel table built as wheels reach its cells: the table built at once, bit for bit."""

import threading

import numpy as np
import pytest

from terramech.wheel import Mode, Soil, Tire, WheelTable, lookup, solve_gap
from terramech.wheel import table as table_module
from terramech.wheel.table import LAZY_BLOCK

K1 = 250e3
FIELDS = ("values", "mode", "good", "offset", "switch", "sound")

#: Dry to wet: rigid and flexible wheels, a switch in every set, cells
#: failing their certification near bottoming out at the wet end.
MOISTURE = np.array([[0.0], [8.0], [15.0], [22.0], [30.0]])


def _tables():
    soil = Soil.michigan_sandy_loam(MOISTURE)
    eager = WheelTable.build(Tire(), soil, K1)
    lazy = WheelTable.build(Tire(), soil, K1, lazy=True)
    return eager, lazy


def _all_cells(table) -> np.ndarray:
    """A gap in the middle of every cell of every set, (P, K - 1)."""
    K = table.mode.shape[1]
    mid = np.exp(table.log_gap0 + table.step * (np.arange(K - 1) + 0.5))
    return np.broadcast_to(mid, (table.good.shape[0], K - 1))


def _gaps(n=3000, seed=3):
    rng = np.random.default_rng(seed)
    gaps = np.exp(rng.uniform(np.log(1e-5), np.log(0.3), (MOISTURE.shape[0], n)))
    gaps[:, :2] = [-0.01, 0.0]  # off the ground
    return gaps


def test_a_lazy_table_builds_nothing_until_a_wheel_arrives():
    _, lazy = _tables()
    assert lazy.lazy and not lazy.built().any()
    assert not lazy.good.any() and np.isnan(lazy.switch).all()
    gap = np.full((MOISTURE.shape[0], 1), 0.05)
    lazy.solve(gap)
    built = lazy.built()
    # The reached cell's block and one block on either side, in each set.
    cell = int((np.log(0.05) - lazy.log_gap0) / lazy.step)
    block = cell // LAZY_BLOCK
    expected = np.zeros(built.shape[1], dtype=bool)
    expected[(block - 1) * LAZY_BLOCK : (block + 2) * LAZY_BLOCK] = True
    for row in built:
        np.testing.assert_array_equal(row, expected)


@pytest.mark.parametrize("implementation", ["numba", "numpy"])
def test_a_lazy_table_answers_as_the_table_built_at_once(monkeypatch, implementation):
    """Every answer bit for bit, the direct solves' too, through either lookup."""
    if implementation == "numpy":
        monkeypatch.setattr(lookup, "lookup", lookup.lookup_numpy)
    eager, lazy = _tables()
    gaps = _gaps()
    a, b = eager.solve(gaps), lazy.solve(gaps)
    for name, value in a.as_dict().items():
        np.testing.assert_array_equal(getattr(b, name), value, err_msg=name)
    assert 0.3 < lazy.built().mean() < 1.0  # random gaps reach most blocks
    # The warm-started direct solves and the packed lookups as well.
    more = _gaps(800, seed=4) * 1.01
    for x, y in zip(eager.solve_packed(more, a[:, :800]),
                    lazy.solve_packed(more, b[:, :800]), strict=True):  # fmt: skip
        np.testing.assert_array_equal(y, x)


def test_a_lazy_table_fully_reached_is_the_table_built_at_once():
    eager, lazy = _tables()
    lazy.solve(_all_cells(lazy))
    assert lazy.built().all()
    for name in FIELDS:
        np.testing.assert_array_equal(
            np.asarray(getattr(lazy, name)), np.asarray(getattr(eager, name)), name
        )
    for name in ("floats", "fast", "good", "mode", "upper_mode"):
        np.testing.assert_array_equal(getattr(lazy.cells, name),
                                      getattr(eager.cells, name), name)  # fmt: skip
    e, z = eager.cells, lazy.cells
    np.testing.assert_array_equal(z.ints[:4], e.ints[:4])
    across = e.index >= 0
    np.testing.assert_array_equal(z.index >= 0, across)
    assert across.sum() >= MOISTURE.shape[0]  # a switch in every set
    # A switch's row is where it came in: the same rows, in another order.
    np.testing.assert_array_equal(z.nodes[z.index[across]], e.nodes[e.index[across]])
    n = int(across.sum())
    np.testing.assert_array_equal(
        lazy.switch_values[z.index[across]], eager.switch_values[e.index[across]]
    )
    assert not lazy.switch_values[n:].any()


@pytest.mark.parametrize("block", [2, 5])
def test_cells_built_a_few_at_a_time_in_any_order_are_the_same(monkeypatch, block):
    """Small blocks reached in a random order put the edges of what is built
    everywhere, next to switches too: each cell still sees the grid points
    two below to three above it, so it comes out as the table built at once."""
    monkeypatch.setattr(table_module, "LAZY_BLOCK", block)
    eager, lazy = _tables()
    cells = _all_cells(lazy)
    rng = np.random.default_rng(block)
    P, n = cells.shape
    order = rng.permutation(P * n)
    for part in np.array_split(order, 60):
        gaps = np.full(P * n, -1.0)  # off the ground: nothing to build
        gaps[part] = cells.ravel()[part]
        lazy.solve(gaps.reshape(P, n))
    assert lazy.built().all()
    for name in FIELDS:
        np.testing.assert_array_equal(
            np.asarray(getattr(lazy, name)), np.asarray(getattr(eager, name)), name
        )
    e, z = eager.cells, lazy.cells
    np.testing.assert_array_equal(z.ints[:4], e.ints[:4])
    np.testing.assert_array_equal(z.floats, e.floats)
    across = e.index >= 0
    np.testing.assert_array_equal(z.nodes[z.index[across]], e.nodes[e.index[across]])


def test_threads_that_reach_the_same_cells_at_once_build_them_once(monkeypatch):
    """MuJoCo's threads hand wheels to Python together: one build, one answer."""
    eager, lazy = _tables()
    gaps = _gaps(2000, seed=5)
    builds, finish = [], table_module._finish

    def counted(*args, **kwargs):
        builds.append(1)
        return finish(*args, **kwargs)

    monkeypatch.setattr(table_module, "_finish", counted)
    results, barrier = [None] * 4, threading.Barrier(4)

    def work(i):
        barrier.wait()
        results[i] = lazy.solve(gaps)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert builds == [1]  # the first built the blocks; the others found them
    expected = eager.solve(gaps)
    for state in results:
        for name, value in expected.as_dict().items():
            np.testing.assert_array_equal(getattr(state, name), value, err_msg=name)


def test_switches_beyond_the_rows_held_are_solved_directly(monkeypatch):
    """A lazy table with no room for switch nodes: its switch cells are left
    to the direct solve (within the table's tolerance of it, not bitwise)."""
    monkeypatch.setattr(table_module, "SWITCH_ROWS_PER_SET", 0)
    eager, lazy = _tables()
    switch = eager.switch[~np.isnan(eager.switch)]
    gaps = np.repeat(switch[None, :] * (1 + 1e-7), MOISTURE.shape[0], 0)
    state = lazy.solve(gaps)
    assert not (lazy.cells.index >= 0).any()  # no switch cell certified
    direct = solve_gap(gaps, Tire(), Soil.michigan_sandy_loam(MOISTURE), K1)
    np.testing.assert_array_equal(state.mode, direct.mode)
    np.testing.assert_allclose(state.load, direct.load, rtol=2e-6)


def test_cached_tables_of_several_sets_are_lazy_and_one_set_at_once(monkeypatch):
    monkeypatch.setattr(table_module, "_CACHE", {})
    soil = Soil.michigan_sandy_loam(MOISTURE)
    assert WheelTable.cached(Tire(), soil, K1).lazy
    one = WheelTable.cached(Tire(), Soil.michigan_sandy_loam(12.0), np.full((1, 1), K1))
    assert not one.lazy and one.built().all()


def test_modes_only_gives_the_modes_of_the_full_solve():
    """The switch search's shortcut: the same mode everywhere, rigid and
    flexible, without solving the flexible tires' deflection."""
    gaps = np.exp(np.linspace(np.log(1e-4), np.log(0.25), 400))[None, :]
    soil = Soil.michigan_sandy_loam(MOISTURE)
    full = solve_gap(gaps, Tire(), soil, K1)
    quick = solve_gap(gaps, Tire(), soil, K1, modes_only=True)
    np.testing.assert_array_equal(quick.mode, full.mode)
    assert {Mode.RIGID, Mode.FLEXIBLE} <= set(np.unique(full.mode))
    rigid = full.mode == Mode.RIGID
    np.testing.assert_array_equal(quick.load[rigid], full.load[rigid])
