"""The tabulated wheel response against the direct solve it replaces."""

import numpy as np
import pytest

from terramech.wheel import (
    Mode,
    Soil,
    SoilGround,
    Status,
    Tire,
    WheelTable,
    lookup,
    solve_gap,
)

K1 = 250e3


def assert_close_to_direct(table_state, direct_state):
    np.testing.assert_array_equal(table_state.mode, direct_state.mode)
    W = np.maximum(direct_state.load, 1.0)
    # The direct solve meets N = W to 1e-6 W and the table is certified to
    # 1e-6 W against a 1e-9 solve: together within 2e-6 W.
    for name in ("load", "normal_load", "tractive_force", "drawbar_pull", "resistance"):
        err = np.abs(getattr(table_state, name) - getattr(direct_state, name)) / W
        assert np.max(err) <= 2.5e-6, (name, np.max(err))
    err = np.abs(table_state.torque - direct_state.torque) / (W * 0.5)
    assert np.max(err) <= 2.5e-6
    # Lengths: within 5 um (the certification budget) plus the direct error.
    np.testing.assert_allclose(
        table_state.sinkage, direct_state.sinkage, atol=6e-6, rtol=0
    )


@pytest.mark.parametrize("moisture", [0.0, 10.0, 15.0, 25.0, 30.0])
@pytest.mark.parametrize(("slip", "rebound"), [(0.2, 0.0), (0.6, 0.4)])
def test_table_matches_the_direct_solve(moisture, slip, rebound):
    soil, tire = (
        Soil.michigan_sandy_loam(moisture),
        Tire(slip=slip, rebound_ratio=rebound),
    )
    table = WheelTable.build(tire, soil, K1)
    gaps = np.random.default_rng(int(moisture)).uniform(-0.01, 0.14, 3000)
    direct = solve_gap(gaps, tire, soil, K1)
    tabled = table.solve(gaps)
    # Keep to states the direct solve finds sound (past bottoming out N is
    # not monotone and the direct answer depends on its start).
    ok = direct.status == Status.OK
    assert ok.mean() > 0.75  # the wettest soil bottoms out past 0.11 m
    # Near bottoming out (deflections of 0.1 m and more) N(delta) flattens:
    # a 1e-6 W tolerance on N then leaves the torque free by far more, and
    # two correct solves differ there. Compare where the forces are well
    # conditioned.
    ok &= direct.deflection < 0.1
    assert_close_to_direct(tabled[ok], direct[ok])
    np.testing.assert_array_equal(tabled.status[ok], Status.OK)
    if 15.0 <= moisture <= 25.0:  # both models are met over these gaps
        assert {Mode.AIRBORNE, Mode.RIGID, Mode.FLEXIBLE} <= set(np.unique(tabled.mode))


def test_the_switch_is_located_and_both_sides_interpolated():
    soil, tire = Soil.michigan_sandy_loam(15.0), Tire()
    table = WheelTable.build(tire, soil, K1)
    ((p, c),) = np.argwhere(~np.isnan(table.switch))
    g_s = table.switch[p, c]
    assert table.good[p, c]  # the switch cell is certified, not left to direct
    # The switch is where p_cr(W) = p_agp for a root found to 1e-9; the
    # direct solve's 1e-6 moves it by about that: probe 1e-5 either side.
    gaps = g_s * (1 + np.array([-1e-3, -1e-5, 1e-5, 1e-3]))
    tabled, direct = table.solve(gaps), solve_gap(gaps, tire, soil, K1)
    np.testing.assert_array_equal(
        tabled.mode, [Mode.RIGID, Mode.RIGID, Mode.FLEXIBLE, Mode.FLEXIBLE]
    )
    assert_close_to_direct(tabled, direct)


def test_a_switch_near_a_cells_end_is_interpolated_through_the_switch():
    """Dry soil: the switch sits 3 % into its cell (gap 0.2075 m).

    Extrapolating the flexible branch from the four points above across most
    of the cell missed by more than the certification allows (the deflection
    grows from zero at the switch), so every wheel there went to the direct
    solve: a heavy car rests right there. Each side's cubic now runs through
    the switch itself.
    """
    soil, tire = Soil.michigan_sandy_loam(0.827), Tire()
    table = WheelTable.build(tire, soil, K1)
    ((p, c),) = np.argwhere(~np.isnan(table.switch))
    g_s = table.switch[p, c]
    lo = np.exp(table.log_gap0 + table.step * c)
    assert 0.01 < np.log(g_s / lo) / table.step < 0.1  # near the lower end
    assert table.good[p, c]
    gaps = np.exp(np.log(lo) + table.step * np.linspace(0.001, 0.999, 200))
    assert_close_to_direct(table.solve(gaps), solve_gap(gaps, tire, soil, K1))
    # The two cubics meet at the switch (the response is continuous there).
    below, above = table.solve(g_s * (1 - 1e-12)), table.solve(g_s * (1 + 1e-12))
    assert (below.mode, above.mode) == (Mode.RIGID, Mode.FLEXIBLE)
    assert abs(above.load - below.load) <= 1e-8 * below.load
    assert abs(above.sinkage - below.sinkage) <= 1e-9


def test_outside_the_grid_the_direct_solve_answers_exactly():
    soil, tire = Soil.michigan_sandy_loam(15.0), Tire()
    table = WheelTable.build(tire, soil, K1, max_gap=0.05)
    gaps = np.array([1e-8, 0.06, 0.2])  # below the grid, beyond it
    tabled, direct = table.solve(gaps), solve_gap(gaps, tire, soil, K1)
    for name, value in direct.as_dict().items():
        np.testing.assert_array_equal(getattr(tabled, name), value, err_msg=name)


def test_sets_of_parameters_broadcast_like_the_direct_solve():
    soil = Soil.michigan_sandy_loam(np.array([[5.0], [15.0], [25.0]]))  # (3, 1)
    tire = Tire(ground_pressure=np.array([[150e3], [200e3], [250e3]]))
    k1 = np.array([[200e3], [250e3], [300e3]])
    table = WheelTable.build(tire, soil, k1)
    assert table.set_shape == (3, 1)
    gaps = np.random.default_rng(2).uniform(0.01, 0.12, (3, 4))
    assert_close_to_direct(table.solve(gaps), solve_gap(gaps, tire, soil, k1))
    # A set alone gives the same numbers as within the batch of sets.
    one = WheelTable.build(
        Tire(ground_pressure=250e3), Soil.michigan_sandy_loam(25.0), 300e3
    ).solve(gaps[2])
    np.testing.assert_array_equal(one.load, table.solve(gaps)[2].load)
    with pytest.raises(ValueError, match="does not broadcast"):
        table.solve(np.zeros((2, 4)))


def test_bad_method_is_refused():
    with pytest.raises(ValueError, match="method must be one of table, direct"):
        SoilGround(method="fast")


def test_identical_parameter_sets_share_one_table():
    soil = Soil.michigan_sandy_loam(np.full((64, 1), 15.0))
    table = WheelTable.build(Tire(), soil, np.full((64, 1), K1))
    assert table.values.shape[0] == 1 and table.set_shape == (64, 1)
    gaps = np.random.default_rng(5).uniform(0.01, 0.12, (64, 4))
    single = WheelTable.build(Tire(), Soil.michigan_sandy_loam(15.0), K1)
    np.testing.assert_array_equal(table.solve(gaps).load, single.solve(gaps).load)


def _lookup_inputs(table, gaps):
    """The flat arguments of the lookups for gaps of the table's set shape."""
    return gaps.ravel(), *table.kernel(gaps.shape)


@pytest.fixture(scope="module")
def mixed_table_and_gaps():
    # Two parameter sets; gaps off the ground, below and beyond the grid, in
    # switch cells and across the rigid/flexible range: every branch.
    soil = Soil.michigan_sandy_loam(np.array([[15.0], [25.0]]))
    table = WheelTable.build(Tire(), soil, K1, max_gap=0.12)
    rng = np.random.default_rng(7)
    gaps = rng.uniform(-0.01, 0.14, (2, 500))
    gaps[:, :3] = [0.0, 1e-8, 0.2]
    switch = table.switch[~np.isnan(table.switch)]
    gaps[0, 3 : 3 + switch.size] = switch[0] * (
        1 + np.array([-1e-9, 1e-9])[: switch.size]
    )
    return table, gaps


def test_compiled_lookup_agrees_with_numpy(mixed_table_and_gaps):
    """The numba loop and the numpy path are the same arithmetic per wheel.

    They may differ by an ulp or two (the logarithm comes from different
    libraries): values to 1e-14 of their scale, identical modes and flags.
    """
    # The test set-up installs numba; its kernels exist even when
    # TERRAMECH_NUMBA=0 makes the package use numpy.
    assert lookup.numba is not None
    table, gaps = mixed_table_and_gaps
    args = _lookup_inputs(table, gaps)
    out_np, codes_np, flags_np, left_np, bad_np = lookup.lookup_numpy(*args)
    out_nb, codes_nb, flags_nb, left_nb, bad_nb = lookup.lookup_numba(*args)
    np.testing.assert_array_equal(flags_nb, flags_np)
    answered = flags_np[0]
    assert 0 < left_np == left_nb < gaps.size and bad_np == bad_nb == 0
    np.testing.assert_array_equal(codes_nb[:, answered], codes_np[:, answered])
    scale = np.max(np.abs(out_np[:, answered]), axis=1, keepdims=True) + 1e-300
    err = np.abs(out_nb[:, answered] - out_np[:, answered]) / scale
    assert np.max(err) <= 1e-14


@pytest.mark.parametrize("implementation", ["lookup_numpy", "lookup_numba"])
def test_a_wheel_looked_up_alone_gets_the_numbers_it_gets_in_a_crowd(
    mixed_table_and_gaps, implementation
):
    """Bit for bit: what makes a batch of copies equal its copies run alone."""
    find = getattr(lookup, implementation)
    table, gaps = mixed_table_and_gaps
    flat = gaps.ravel()
    everything = find(*_lookup_inputs(table, gaps))
    answered = np.flatnonzero(everything[2][0])
    pick = answered[::37]
    base, *rest = table.kernel(gaps.shape)
    alone = find(flat[pick], base[pick], *rest)
    np.testing.assert_array_equal(alone[0], everything[0][:, pick])
    np.testing.assert_array_equal(alone[1], everything[1][:, pick])


def test_a_non_finite_gap_is_refused_by_both_lookups():
    table = WheelTable.build(Tire(), Soil.michigan_sandy_loam(15.0), K1)
    gaps = np.array([0.03, np.nan, 0.04])
    for find in (lookup.lookup_numpy, lookup.lookup_numba):
        assert find(*_lookup_inputs(table, gaps))[4] == 1
    with pytest.raises(ValueError, match="gap must be finite; got nan"):
        table.solve(gaps)


def test_a_switch_in_the_last_cells_builds_and_is_left_to_the_direct_solve():
    """Dry soil, a hard tire and a stiff spring: the switch lies near R / 2.

    The table's grid ends at R / 2 (0.25 m); here the rigid/flexible switch
    falls in its last four cells, which have no four points above it. Their
    build probes once indexed past the grid's end; such a cell is never
    certified, so the direct solve answers there, as it must.
    """
    soil, tire, k1 = Soil.michigan_sandy_loam(0.0), Tire(ground_pressure=250e3), 330e3
    table = WheelTable.build(tire, soil, k1)
    gaps = np.linspace(0.2, 0.3, 401)
    direct = solve_gap(gaps, tire, soil, k1)
    ok = direct.status == Status.OK
    assert {Mode.RIGID, Mode.FLEXIBLE} <= set(np.unique(direct.mode[ok]))
    assert_close_to_direct(table.solve(gaps)[ok], direct[ok])
