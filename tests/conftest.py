"""Shared fixtures: a fresh ``terramech`` process, and short scenarios.

Markers (``pyproject.toml``): ``slow`` (long physics runs), ``gl`` (OpenGL
rendering and viewers), ``subprocess`` (tests that start Python processes)
and ``browser`` (the web viewer in headless Chromium; also ``gl``).
``make test-fast`` leaves out the first three (so the browser test too);
``make test`` runs everything.
"""

from __future__ import annotations

import atexit
import dataclasses
import os
import shutil
import subprocess
import sys
import tempfile

import pytest

# The wheel tables' disk cache (terramech.wheel.disk_cache): a fresh folder
# for each test session, so that the tests neither read a developer's
# tables nor leave files among them; subprocesses inherit it.
os.environ["TERRAMECH_CACHE"] = tempfile.mkdtemp(prefix="terramech-tables-")
atexit.register(shutil.rmtree, os.environ["TERRAMECH_CACHE"], ignore_errors=True)


@pytest.fixture(scope="session")
def terramech_process():
    """Run ``python -m terramech ARGS`` in a fresh process; returns the result.

    Call it as ``terramech_process(*args, env=None, timeout=120)``; ``env``
    replaces the environment (default: this one).
    """

    def run(*args: str, env: dict | None = None, timeout: float = 120.0):
        return subprocess.run(
            [sys.executable, "-m", "terramech", *args],
            capture_output=True,
            text=True,
            timeout=timeout,
            env=dict(os.environ) if env is None else env,
            check=False,
        )

    return run


@pytest.fixture(scope="session")
def shortened():
    """A scenario with its run cut to ``duration`` seconds: ``shortened(s, d)``."""

    def shorten(scenario, duration: float):
        return dataclasses.replace(
            scenario, run=dataclasses.replace(scenario.run, duration=duration)
        )

    return shorten


#: A small study: light cargo at 20 m/s, moisture uniform on [low, high] %,
#: collocation of the given order, recorded every 5 ms. At 0.3 s it has
#: rigid and flexible wheels; tests of executors, checkpoints and the command
#: line compare its arrays exactly.
MOISTURE_STUDY = """
[run]
speed = 20
duration = {duration}
[uncertainty]
order = {order}
output_interval = 0.005
[[uncertainty.parameter]]
name = "soil.moisture"
distribution = "uniform"
low = {low}
high = {high}
"""


@pytest.fixture(scope="session")
def moisture_study():
    """The TOML text of :data:`MOISTURE_STUDY`: ``moisture_study(duration, order)``."""

    def text(duration: float = 0.3, order: int = 2, low=0, high=30) -> str:
        return MOISTURE_STUDY.format(duration=duration, order=order, low=low, high=high)

    return text


#: Cargo mass uniform up to 4e6 kg on rigid ground, Monte Carlo: about half
#: the nodes blow up in the first few steps (MuJoCo resets them), the rest
#: run (scans in tests/vehicle/test_blowup.py).
MIXED_CARGO = """
[soil]
name = "rigid"
[run]
duration = 0.03
[uncertainty]
method = "montecarlo"
samples = 8
seed = 3
output_interval = 0.001
[[uncertainty.parameter]]
name = "vehicle.cargo_mass"
distribution = "uniform"
low = 0.0
high = 4.0e6
"""


@pytest.fixture(scope="session")
def mixed_cargo_study() -> str:
    """The TOML text of :data:`MIXED_CARGO`: a study with failed and healthy nodes."""
    return MIXED_CARGO


@pytest.fixture(scope="session")
def await_checkpoint():
    """Wait until a study process has saved a chunk: ``await_checkpoint(proc, out)``.

    Fails if the process ends first or nothing is saved within ``timeout`` s.
    """
    import time

    def wait(proc: subprocess.Popen, out, timeout: float = 120.0) -> None:
        deadline = time.monotonic() + timeout
        while not list((out / "checkpoints").glob("chunk-*.npz")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, f"no checkpoint within {timeout:g} s"
            time.sleep(0.01)

    return wait
