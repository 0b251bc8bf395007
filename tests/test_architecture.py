"""The package's floors point one way: a module imports only modules on its own floor or below.

Floors, bottom up (``tests/test_architecture.py`` is the one list of them)::

    errors, _validate, units, config, metrics,         plain helpers
    plausibility, mjcf, _mjbatch                        _mjbatch: MuJoCo's C batch with mjb_apply
    actuators                                           the pneumatic drives and the layer
    sim                                                 the layer stepped with MuJoCo
    controllers, linearisation                          what reads sensors and writes valve commands
    registry                                            names -> scenes and controllers (entry points)
    scenes                                              model + drives + controllers + task
    episode                                             the loop that runs a scene
    sweep, results, sweepdata, summary, recording,      many runs, their file, frame and statistics; a run to rerun,
    trace, viewer, gym                                  live; one axis as a Gymnasium environment
    tuning, cluster, limit, sensitivity, identification, statespace, plots   searches, sweeps on Ray, the floor,
                                                        fits, an axis as a control.StateSpace, figures
    cli                                                 the command line
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1] / "pneumanip"
FLOORS = [
    {"errors", "_validate", "_jit", "_files", "_native", "_native_build", "_roots", "_mjbatch", "units", "config", "metrics", "plausibility", "mjcf", "__init__"},
    {"actuators"},
    {"sim", "_periods"},
    {"controllers", "linearisation"},
    {"registry"},
    {"scenes"},
    {"episode"},
    {"sweep", "results", "sweepdata", "summary", "recording", "trace", "viewer", "gym"},
    {"tuning", "cluster", "sensitivity", "excitation", "identification", "identification_plot", "limit", "statespace",
     "plots"},
    {"cli", "__main__"},
]


def _floor(top: str) -> int:
    for k, names in enumerate(FLOORS):
        if top in names:
            return k
    raise AssertionError(f"module pneumanip.{top} has no floor in tests/test_architecture.py")


def _imports(path: Path, *, module_level: bool = False):
    """Every ``pneumanip.X`` a module imports, at module level or inside functions (``module_level``: only
    the module's own statements)."""
    tree = ast.parse(path.read_text())
    for node in (tree.body if module_level else ast.walk(tree)):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("pneumanip"):
            parts = node.module.split(".")
            if len(parts) == 1:  # from pneumanip import x
                for a in node.names:
                    yield a.name
            else:
                yield parts[1]
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("pneumanip."):
                    yield a.name.split(".")[1]


MODULES = sorted(p for p in ROOT.rglob("*.py"))


@pytest.mark.parametrize("path", MODULES, ids=[str(p.relative_to(ROOT)) for p in MODULES])
def test_imports_point_down(path):
    rel = path.relative_to(ROOT)
    top = rel.parts[0].removesuffix(".py")
    own = _floor(top)
    # the package's own __init__ runs before any of its modules, so at module level it imports floor 0 only;
    # its functions (pneumanip.linearise) are the front door and import what they serve when called
    for target in _imports(path, module_level=rel == Path("__init__.py")):
        if target == "__version__":
            continue
        assert _floor(target) <= own, f"pneumanip/{rel} (floor {own}) imports pneumanip.{target} (floor {_floor(target)})"


def test_the_kernel_is_private_to_actuators():
    users = [p.relative_to(ROOT) for p in MODULES if "_kernel" in p.read_text() and p.parent.name != "actuators"]
    assert users == []


@pytest.mark.parametrize("path", MODULES, ids=[str(p.relative_to(ROOT)) for p in MODULES])
def test_no_module_is_over_400_lines_without_saying_why(path):
    text = path.read_text()
    n = text.count("\n")
    assert n <= 400 or "over 400 lines because" in text, f"pneumanip/{path.relative_to(ROOT)}: {n} lines"
