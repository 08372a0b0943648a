"""The built-in scenarios: the paper's Set C cases and a few others.

``terramech scenarios`` lists them; ``builtin:NAME`` runs one.
"""

from __future__ import annotations

__all__ = ["BUILTIN_SCENARIOS"]


def _set_c(cargo: float, speed: float) -> tuple[str, str]:
    weight = "heavy" if cargo else "light"
    text = (
        "# Li & Sandu Set C: deterministic car, sinusoidal terrain "
        "(docs/model.md §9).\n"
        f"[vehicle]\ncargo_mass = {cargo:g}\n\n"
        '[terrain]\nkind = "sinusoidal"\n\n'
        f"[run]\nspeed = {speed:g}\nduration = 5.0\n"
    )
    return (
        f"Set C, {weight} cargo ({cargo:g} kg), {speed:g} m/s, sinusoidal terrain",
        text,
    )


_BUMP_MR = """# Two cos^2 bumps, magneto-rheological damper (docs/model.md §2, §7).
[vehicle]
damper = "mr"

[terrain]
kind = "bump"

[run]
speed = 10.0
duration = 3.0
"""

_FLAT_REST = """# Flat ground: nothing excites the car, which stays at rest.
[terrain]
kind = "flat"

[run]
speed = 10.0
duration = 2.0
"""

_STOCHASTIC = """# A stochastic terrain realisation (docs/model.md §7).
[vehicle]
cargo_mass = 2000

[terrain]
kind = "stochastic"
mean = "sinusoidal"
std = 0.03
kl_terms = 4
seed = 1

[run]
speed = 10.0
duration = 5.0
"""


def _set_c_study(cargo: float, speed: float, what: str) -> tuple[str, str]:
    """Set C with one uncertain soil or tire input (docs/model.md §3, §4, §9)."""
    weight = "heavy" if cargo else "light"
    entry = {
        "moisture": ('"soil.moisture"', 0.0, 30.0, "moisture uniform on [0, 30] %"),
        "pagp": (
            '"tire.ground_pressure"',
            150e3,
            250e3,
            "p_agp uniform on [150, 250] kPa",
        ),
    }[what]
    name, low, high, label = entry
    text = (
        f"# Li & Sandu Set C, {label}: collocation (docs/model.md §9).\n"
        f"[vehicle]\ncargo_mass = {cargo:g}\n\n"
        '[terrain]\nkind = "sinusoidal"\n\n'
        f"[run]\nspeed = {speed:g}\nduration = 5.0\n\n"
        '[uncertainty]\nmethod = "collocation"\norder = 4\nrule = "tensor"\n\n'
        f"[[uncertainty.parameter]]\nname = {name}\n"
        f'distribution = "uniform"\nlow = {low:g}\nhigh = {high:g}\n'
    )
    return (
        f"Set C study, {weight} cargo, {speed:g} m/s: {label}, collocation order 4",
        text,
    )


#: Built-in scenarios: name -> (one-line description, TOML text).
BUILTIN_SCENARIOS: dict[str, tuple[str, str]] = {
    "set-c-light-10": _set_c(0, 10),
    "set-c-light-20": _set_c(0, 20),
    "set-c-heavy-10": _set_c(2000, 10),
    "set-c-heavy-20": _set_c(2000, 20),
    "bump-mr": ("two 0.1 m bumps (left at 10 m, right at 20 m), MR damper", _BUMP_MR),
    "flat-rest": ("flat ground: the car stays at rest", _FLAT_REST),
    "stochastic-terrain": (
        "sinusoidal mean plus a random field (4 KL terms, seed 1), heavy cargo",
        _STOCHASTIC,
    ),
    "set-c-heavy-20-moisture": _set_c_study(2000, 20, "moisture"),
    "set-c-light-10-pagp": _set_c_study(0, 10, "pagp"),
}
