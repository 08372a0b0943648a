"""The package's layers: one-way imports, nothing private shared, quiet imports.

Layers, lowest first: the shared base (errors, field declarations, files,
the progress bar, the MJCF data, the lazy exports); the wheel-soil physics; the vehicle on
its terrain; scenarios; studies; visualisation; the paper; the command
line; the facade (``terramech/__init__.py``) on top. A module may import its
own layer and those below. ``pc`` is a separate package that imports nothing
of terramech (``test_packaging.py``).
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "terramech"

LAYERS = {
    "terramech.errors": 0, "terramech.fields": 0, "terramech.files": 0,
    "terramech.folders": 0, "terramech.progress": 0, "terramech.mjcf": 0,
    "terramech.lazy": 0, "terramech.callbacks": 0,
    "terramech.validation": 0,
    "terramech.wheel": 1,
    "terramech.vehicle": 2, "terramech.plugin": 2,
    "terramech.scenario": 3,
    "terramech.study": 4,
    "terramech.viz": 5,
    "terramech.paper": 6,
    "terramech.cli": 7,
    "terramech": 8, "terramech.__main__": 8,
}  # fmt: skip

#: The public names ``import terramech`` exported before the package was
#: layered: every one must still be there.
PUBLIC_NAMES = (
    "BUILTIN_SCENARIOS", "Bump", "Bumps", "CarResult", "ContactForces",
    "CopiesResult", "Copy", "Coupling", "DAMPERS", "DEFAULT_RESOLUTION",
    "DEFAULT_RTOL", "DaskExecutor", "Executor", "Flat", "FlexibleTire", "GRAVITY",
    "Ground", "Heightfield", "InProcessExecutor", "KarhunenLoeve", "MAX_NODES",
    "MOISTURE_RANGE", "Mode", "Nodes", "ODE_METHODS", "ProcessExecutor",
    "Recording", "Renderer", "Replay", "RigidGround", "RigidWheel", "Run",
    "SOIL_NAMES", "Scenario", "ScenarioError", "SimulationError", "Sinusoidal",
    "Soil", "SoilGround", "SoilSpec", "Status", "Stochastic", "StudyResult",
    "Sweep", "Tire", "UncertainParameter", "Uncertainty", "UncertaintyError",
    "Vehicle", "WHEELS", "WHEEL_LABELS", "WHEEL_MODELS", "WheelState",
    "WheelTable", "apply_heightfield", "apply_vehicle",
    "compaction_resistance_flexible", "compaction_resistance_rigid", "compare_ode",
    "coupled_control", "coupling_forces", "critical_pressure", "dof_errors",
    "flexible_sinkage", "ground_of", "heightfield", "karhunen_loeve", "load_model",
    "load_recording", "load_scenario", "make_executor", "mass_stiffness",
    "node_copies", "nominal", "parse_scenario", "parse_uncertainty", "place_car",
    "plot_bands", "plot_modes", "plot_pdfs", "plot_study", "pressure",
    "render_file", "render_frames", "rest_pose", "rest_state",
    "rigid_sinkage_closed_form", "run_heightfield", "run_inputs", "run_nodes",
    "run_paper", "run_scenario", "run_study", "sample", "scenario_at",
    "scenario_heightfield", "scenarios_at", "set_a", "set_b", "set_c", "set_d",
    "shear_stress", "simulate", "simulate_copies", "simulate_ode", "solve_gap",
    "solve_load", "study_summary", "summary", "sweep", "to_dataset",
    "to_study_dataset", "wheel_terrain_heights", "write_comparison",
    "write_heightfield", "write_results", "write_study",
)  # fmt: skip

#: The ``namedtuple`` API, the one sanctioned use of underscored attributes.
NAMEDTUPLE_API = {"_replace", "_asdict", "_fields", "_make"}


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _layer(module: str) -> int:
    while module not in LAYERS:
        module = module.rpartition(".")[0]
    return LAYERS[module]


def _package(module: str, path: Path) -> str:
    """The package a module's relative names live in."""
    return module if path.name == "__init__.py" else module.rpartition(".")[0]


def _imports(module: str, path: Path):
    """``(imported module, name or None, line)`` of every terramech import."""
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("terramech"):
                    yield alias.name, None, node.lineno
        elif (
            isinstance(node, ast.ImportFrom)
            and node.module
            and node.module.startswith("terramech")
        ):
            for alias in node.names:
                yield node.module, alias.name, node.lineno


def _resolve(target: str, name: str | None) -> str:
    """The module an import loads: ``from pkg import mod`` loads ``pkg.mod``."""
    if name is not None and (
        f"{target}.{name}" in MODULES or f"{target}.{name}" in LAYERS
    ):
        return f"{target}.{name}"  # (terramech.mjcf lives in mjcf/: package data)
    return target


def test_no_module_imports_from_a_layer_above_it():
    wrong = []
    for module, path in MODULES.items():
        for target, name, line in _imports(module, path):
            loaded = _resolve(target, name)
            if _layer(loaded) > _layer(module):
                wrong.append(f"{path.relative_to(ROOT)}:{line} imports {loaded}")
    assert not wrong, "\n".join(wrong)


def _private(part: str) -> bool:
    return part.startswith("_") and not part.startswith("__")


def test_nothing_private_is_imported_from_another_module():
    """A private name stays in its module; a private module in its package."""
    wrong = []
    for module, path in MODULES.items():
        package = _package(module, path)
        for target, name, line in _imports(module, path):
            where = f"{path.relative_to(ROOT)}:{line}"
            hidden = [p for p in target.split(".") if _private(p)]
            if hidden and target.rpartition(".")[0] != package:
                wrong.append(f"{where} imports the private module {target}")
            if name is not None and _private(name):
                if f"{target}.{name}" in MODULES and target == package:
                    continue  # a private module of its own package
                wrong.append(f"{where} imports the private name {target}.{name}")
    assert not wrong, "\n".join(wrong)


def test_no_private_attribute_of_another_object_is_read():
    """``obj._x`` only on ``self`` or ``cls`` (or a namedtuple's API)."""
    wrong = []
    for path in MODULES.values():
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and _private(node.attr)
                and node.attr not in NAMEDTUPLE_API
                and not (
                    isinstance(node.value, ast.Name)
                    and node.value.id in ("self", "cls")
                )
            ):
                wrong.append(
                    f"{path.relative_to(ROOT)}:{node.lineno} reads .{node.attr}"
                )
    # Two deliberate exceptions: the web replay binds MuJoCo's web viewer to
    # the loopback only, by wrapping two internals of mujoco.studio; and the
    # compiled callback finds MuJoCo's struct fields from the structs'
    # addresses, which the bindings give only as ``_address``.
    allowed = {"bind_public_socket", "_print_url_banner", "_address"}
    wrong = [w for w in wrong if w.rpartition(".")[2] not in allowed]
    assert not wrong, "\n".join(wrong)


def test_there_is_no_import_cycle():
    graph = {module: set() for module in MODULES}
    for module, path in MODULES.items():
        for target, name, _ in _imports(module, path):
            loaded = _resolve(target, name)
            if loaded in MODULES and loaded != module:
                graph[module].add(loaded)
    # A package importing its own modules is how a facade works; leave out
    # the edges from a module back up to the package that contains it.
    for module in graph:
        graph[module] = {t for t in graph[module] if not module.startswith(t + ".")}
    state: dict[str, int] = {}
    cycles = []

    def visit(node, stack):
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append(" -> ".join([*stack[stack.index(nxt) :], nxt]))
            elif nxt not in state:
                visit(nxt, [*stack, nxt])
        state[node] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    assert not cycles, "\n".join(cycles)


def test_no_backend_is_chosen_at_import():
    """No module calls ``matplotlib.use``: a figure is rendered when written."""
    for path in MODULES.values():
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
                assert not (node.func.attr == "use" and getattr(node.func.value, "id", "")
                            == "matplotlib"), path  # fmt: skip


_IMPORTS = """
import json, sys
import {modules}
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in
                        ("mujoco", "matplotlib", "xarray", "dask"))))
"""


@pytest.mark.subprocess
@pytest.mark.parametrize(
    "modules",
    ["terramech", "terramech.wheel", "terramech.scenario", "terramech.vehicle",
     "terramech.vehicle.ode"],
)  # fmt: skip
def test_the_physics_and_the_scenarios_load_neither_mujoco_nor_matplotlib(modules):
    env = {k: v for k, v in os.environ.items() if k != "TERRAMECH_NUMBA"}
    env["TERRAMECH_NUMBA"] = "0"  # numba is the optional compiled lookup
    done = subprocess.run(
        [sys.executable, "-c", _IMPORTS.format(modules=modules)],
        capture_output=True, text=True, timeout=120, env=env, check=True,
    )  # fmt: skip
    assert json.loads(done.stdout) == [], modules


@pytest.mark.subprocess
def test_drawing_a_figure_keeps_the_users_backend(tmp_path):
    code = (
        "import matplotlib; matplotlib.use('svg')\n"
        "import terramech.viz, terramech.paper, terramech.cli\n"
        "from terramech.viz.plots import plot_sweep\n"
        "from terramech.wheel import sweep\n"
        f"plot_sweep(sweep('slip', [0.1, 0.5]), {str(tmp_path / 'x.png')!r})\n"
        "print(matplotlib.get_backend())\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True,
                          text=True, timeout=120, check=True)  # fmt: skip
    assert done.stdout.split() == ["svg"]
    assert (tmp_path / "x.png").read_bytes()[:4] == b"\x89PNG"


def test_the_facade_keeps_every_public_name():
    import terramech

    missing = [n for n in PUBLIC_NAMES if n not in terramech.__all__]
    assert not missing, missing
    for name in PUBLIC_NAMES:
        assert getattr(terramech, name) is not None, name


@pytest.mark.subprocess
def test_a_single_runs_plots_load_no_study_code():
    """``terramech run`` of one scenario: its plots do not load scipy.stats
    (the study plots' densities, about 1 s), the renderer or the viewers."""
    code = "import terramech.viz\nfrom terramech.viz import plot_run\n"
    unwanted = ("scipy.stats", "terramech.viz.study_plots", "terramech.viz.render",
                "terramech.viz.replay")  # fmt: skip
    assert _loaded_after(code, unwanted) == []


def _loaded_after(code: str, modules) -> list[str]:
    """Which of ``modules`` a fresh interpreter holds after running ``code``."""
    probe = f"{code}\nimport json, sys\nprint(json.dumps(sorted(m for m in sys.modules if m in {tuple(modules)!r})))\n"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True,
                          text=True, timeout=120, check=True)  # fmt: skip
    return json.loads(done.stdout.splitlines()[-1])


@pytest.mark.subprocess
def test_a_single_run_writes_its_results_without_xarray_or_scipy_special(tmp_path):
    """``terramech run`` of one scenario, figures included, loads neither
    xarray (0.7 s, and dask.distributed with it where dask is installed: it
    writes ``results.nc`` with netCDF4 itself) nor scipy.special (0.1 s,
    through ``pc``, which a run without uncertainty never reads)."""
    scenario = tmp_path / "short.toml"
    scenario.write_text("[run]\nduration = 0.01\n")
    code = (
        "from terramech.cli import main\n"
        f"assert main(['run', {str(scenario)!r}, '--out', {str(tmp_path / 'out')!r},"
        " '--quiet']) == 0\n"
    )
    unwanted = ("xarray", "pandas", "dask", "distributed", "scipy.special",
                "scipy.stats")  # fmt: skip
    assert _loaded_after(code, unwanted) == []
    assert (tmp_path / "out" / "results.nc").is_file()
    assert (tmp_path / "out" / "chassis.png").is_file()
