"""Wheel tables on disk: a table loaded from its file is the table built."""

import numpy as np
import pytest

from terramech.wheel import Soil, Tire, disk_cache, slip_table, table
from terramech.wheel.slip_table import SlipTable
from terramech.wheel.table import WheelTable


@pytest.fixture
def folder(tmp_path, monkeypatch):
    """An empty cache folder, and no table remembered in memory."""
    monkeypatch.setenv("TERRAMECH_CACHE", str(tmp_path))
    monkeypatch.setattr(table, "_CACHE", {})
    monkeypatch.setattr(slip_table, "_CACHE", {})
    return tmp_path


def _counting_builds(monkeypatch, cls):
    calls = []
    build = cls.build.__func__

    def counted(c, *args, **kwargs):
        calls.append(1)
        return build(c, *args, **kwargs)

    monkeypatch.setattr(cls, "build", classmethod(counted))
    return calls


@pytest.mark.parametrize("cls", [WheelTable, SlipTable])
def test_a_table_from_its_file_is_the_table_built(folder, monkeypatch, cls):
    soil = Soil.michigan_sandy_loam(22.0)
    built = cls.cached(Tire(), soil, 250e3)
    assert len(list(folder.glob("*.pkl"))) == 1
    monkeypatch.setattr(table if cls is WheelTable else slip_table, "_CACHE", {})
    calls = _counting_builds(monkeypatch, cls)
    loaded = cls.cached(Tire(), soil, 250e3)  # a new process, in effect
    assert calls == [] and loaded is not built
    a, b = disk_cache._arrays(vars(built)), disk_cache._arrays(vars(loaded))
    assert len(a) == len(b) > 10
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
        assert x.dtype == y.dtype and x.flags.writeable == y.flags.writeable
    gap = np.linspace(1e-3, 0.2, 200)
    args = (gap, np.full(gap.shape, 0.1)) if cls is SlipTable else (gap,)
    for name, value in built.solve(*args).as_dict().items():
        np.testing.assert_array_equal(value, getattr(loaded.solve(*args), name))


def test_a_damaged_file_is_built_again_and_replaced(folder, monkeypatch):
    soil = Soil.michigan_sandy_loam(18.0)
    WheelTable.cached(Tire(), soil, 250e3)
    (path,) = folder.glob("wheel-*.pkl")
    path.write_bytes(b"not a pickle")
    monkeypatch.setattr(table, "_CACHE", {})
    calls = _counting_builds(monkeypatch, WheelTable)
    WheelTable.cached(Tire(), soil, 250e3)
    assert calls == [1]
    assert path.read_bytes()[:1] == b"\x80"  # a pickle again


def test_off_writes_nothing_and_a_new_code_version_new_files(folder, monkeypatch):
    soil = Soil.michigan_sandy_loam(12.0)
    monkeypatch.setenv("TERRAMECH_CACHE", "off")
    assert disk_cache.cache_folder() is None
    WheelTable.cached(Tire(), soil, 250e3)
    assert not list(folder.glob("*"))
    monkeypatch.setenv("TERRAMECH_CACHE", str(folder))
    for version in ("a", "b"):
        monkeypatch.setattr(table, "_CACHE", {})
        monkeypatch.setattr(disk_cache, "code_version", lambda v=version: v)
        WheelTable.cached(Tire(), soil, 250e3)
    assert len(list(folder.glob("wheel-*.pkl"))) == 2


def test_the_folder_keeps_the_tables_used_last(folder, monkeypatch):
    monkeypatch.setattr(disk_cache, "MAX_FILES", 2)
    for moisture in (10.0, 20.0, 30.0):
        WheelTable.cached(Tire(), Soil.michigan_sandy_loam(moisture), 250e3)
    assert len(list(folder.glob("wheel-*.pkl"))) == 2


def test_tables_of_several_parameter_sets_stay_in_memory(folder):
    """A batch's table of many soils is the batch's: no file."""
    soils = Soil.michigan_sandy_loam(np.array([10.0, 20.0]))
    WheelTable.cached(Tire(), soils, 250e3)
    assert not list(folder.glob("*.pkl"))


def test_the_folder_by_default_and_without_a_home(monkeypatch, tmp_path):
    from pathlib import Path

    monkeypatch.delenv("TERRAMECH_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert disk_cache.cache_folder() == tmp_path / "terramech" / "tables"
    monkeypatch.delenv("XDG_CACHE_HOME")

    def no_home():
        raise RuntimeError("Could not determine home directory.")

    monkeypatch.setattr(Path, "home", staticmethod(no_home))
    assert disk_cache.cache_folder() is None


def test_a_runs_table_is_kept_on_disk(folder, monkeypatch):
    """A single run's coupling asks for its table with k1 of shape (1, 1)
    (one copy, four wheels): one parameter set, kept on disk like a scalar
    one, so the next ``terramech run`` loads it instead of building it."""
    soil = Soil.michigan_sandy_loam(20.0)
    built = WheelTable.cached(Tire(), soil, np.full((1, 1), 250e3))
    assert built.set_shape == (1, 1)
    assert len(list(folder.glob("wheel-*.pkl"))) == 1
    monkeypatch.setattr(table, "_CACHE", {})
    calls = _counting_builds(monkeypatch, WheelTable)
    loaded = WheelTable.cached(Tire(), soil, np.full((1, 1), 250e3))
    assert calls == [] and loaded.set_shape == (1, 1)
    gap = np.linspace(1e-3, 0.2, 50)[None, :]
    np.testing.assert_array_equal(built.solve(gap).load, loaded.solve(gap).load)
    WheelTable.cached(Tire(), soil, np.full((2, 1), 250e3))  # two sets: memory only
    assert len(list(folder.glob("wheel-*.pkl"))) == 1
