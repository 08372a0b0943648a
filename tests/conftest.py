"""Shared fixtures: a fresh ``terramech`` process, and short scenarios.

Markers (``pyproject.toml``): ``slow`` (long physics runs), ``gl`` (OpenGL
rendering and viewers) and ``subprocess`` (tests that start Python
processes). ``make test-fast`` leaves all three out; ``make test`` runs
everything.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys

import pytest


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
