"""The built wheel ships the MJCF files and works outside the source tree."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
         "-q", "-w", str(out), str(ROOT)],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    (found,) = out.glob("terramech-*.whl")
    return found


@pytest.mark.subprocess
def test_wheel_contains_packages_data_and_markers(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"terramech/py.typed", "pc/py.typed", "terramech/mjcf/__init__.py"} <= names
    shipped = {f"terramech/mjcf/{p.name}" for p in (ROOT / "mjcf").glob("*.xml")}
    assert shipped <= names
    assert not any(n.startswith(("tests/", "mjcf/")) for n in names)


@pytest.mark.subprocess
def test_non_editable_install_finds_its_files(wheel, tmp_path):
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target",
         str(target), str(wheel)],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    code = (
        "import terramech, terramech.mjcf, pathlib, sys;"
        "p = pathlib.Path(terramech.__file__);"
        "assert str(p).startswith(sys.argv[1]), p;"
        "m = pathlib.Path(terramech.mjcf.__file__).parent;"
        "print(sorted(x.name for x in m.glob('*.xml')))"
    )
    env = {**os.environ, "PYTHONPATH": str(target)}
    done = subprocess.run(
        [sys.executable, "-c", code, str(target)],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    expected = sorted(p.name for p in (ROOT / "mjcf").glob("*.xml"))
    assert done.stdout.strip() == str(expected)


@pytest.mark.subprocess
def test_pc_never_imports_terramech():
    for path in (ROOT / "pc").rglob("*.py"):
        text = path.read_text()
        assert "import terramech" not in text and "from terramech" not in text, path
    code = "import sys, pc; assert 'terramech' not in sys.modules"
    assert subprocess.run([sys.executable, "-c", code], timeout=60).returncode == 0
