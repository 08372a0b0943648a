"""MJCF models of the car, shipped as package data (``terramech.mjcf``)."""

from importlib import resources
from pathlib import Path

__all__ = ["path"]


def path(name: str) -> Path:
    """Path of a shipped MJCF file.

    Args:
        name: file name inside the package, for example ``"car.xml"``.

    Returns:
        The file's path on disk.

    Raises:
        FileNotFoundError: if no such file ships with the package.
    """
    candidate = Path(str(resources.files(__name__).joinpath(name)))
    if not candidate.is_file():
        files = resources.files(__name__).iterdir()
        shipped = sorted(p.name for p in files if p.name.endswith(".xml"))
        raise FileNotFoundError(
            f"no MJCF file {name!r} ships with terramech; available: {shipped}"
        )
    return candidate
