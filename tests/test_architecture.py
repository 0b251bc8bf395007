"""The package's layers point one way, and no modules import each other in a circle.

Layers, bottom up (:data:`LAYERS` is the one list of them)::

    errors, _files, _roots, _version,       plain helpers
    _csv, _face, _interrupts
    params                                  the parameter tree, units, checks
    _native                                 numba applied lazily, compiled objects, MuJoCo's C batch
    mjcf                                    the shipped models
    actuators                               the pneumatic drives and the layer
    sim                                     the layer stepped with MuJoCo; periods in C; linearisation
    controllers.*                           what reads sensors and writes valve commands
    registry                                what is registered (entry points)
    controllers (its face), scenes          the controllers' and scenes' lookups; model + drives + task
    episode                                 the loop that runs a scene, its metrics, trace, live viewer
    recording                               a run to rerun
    sweep, gym                              many runs and their files; one axis as a Gymnasium environment
    identification, analysis, plots         fits, searches, sensitivity, state space, figures
    cli, __main__, pneumanip (its face)     the command line; the package's front door
    testing                                 assertions and the pytest plugin for users' own suites

Every import counts: at module level or inside a function, ``importlib.import_module`` of a literal, and
the names a package's face hands on lazily (its ``_FACE``).
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1] / "pneumanip"
LAYERS = [
    {"errors", "_files", "_roots", "_version", "_csv", "_face", "_interrupts"},
    {"params", "params.*"},
    {"_native", "_native.*"},
    {"mjcf"},
    {"actuators", "actuators.*"},
    {"sim", "sim.*"},
    {"controllers.*"},
    {"registry"},
    {"controllers", "scenes", "scenes.*"},
    {"episode", "episode.*"},
    {"recording", "recording.*"},
    {"sweep", "sweep.*", "gym"},
    {"identification", "identification.*", "analysis", "analysis.*", "plots", "plots.*"},
    {"cli", "cli.*", "__main__", ""},
    {"testing", "testing.*"},
]


def _name(path: Path) -> str:
    """``pneumanip/sim/periods.py`` -> ``sim.periods``; a package's face by its package (``sim``; the root: "")."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def _resolve(dotted: str) -> str | None:
    """The module of ours that ``pneumanip.<dotted>`` names (the longest prefix that is one), or None."""
    parts = dotted.split(".")
    while parts:
        if ".".join(parts) in MODULES:
            return ".".join(parts)
        parts.pop()
    return "" if dotted == "" else None


def imports(name: str) -> set[str]:
    """Every module of ours that module ``name`` imports, anywhere in it."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.ImportFrom):
            if node.level:  # relative: from the package this module is in
                base = package.split(".") if package else []
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            elif node.module and (node.module == "pneumanip" or node.module.startswith("pneumanip.")):
                mod = node.module.removeprefix("pneumanip").removeprefix(".")
            else:
                continue
            for a in node.names:  # a submodule named in the list is imported itself
                sub = f"{mod}.{a.name}" if mod else a.name
                targets.append(sub if sub in MODULES else mod)
        elif isinstance(node, ast.Import):
            targets += [a.name.removeprefix("pneumanip").removeprefix(".") for a in node.names
                        if a.name == "pneumanip" or a.name.startswith("pneumanip.")]
        elif (isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", "")) == "import_module"
              and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
              and node.args[0].value.startswith("pneumanip")):
            targets.append(node.args[0].value.removeprefix("pneumanip").removeprefix("."))
        elif isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "_FACE" for t in node.targets):
            targets += [f"{package}.{v.value}" for v in node.value.values]
        for t in targets:
            if (r := _resolve(t)) is not None and r != name:
                found.add(r)
    return found


GRAPH = {name: imports(name) for name in MODULES}


def layer(name: str) -> int:
    for k, names in enumerate(LAYERS):
        if name in names or any(n.endswith(".*") and name.startswith(n[:-1]) for n in names):
            return k
    raise AssertionError(f"module pneumanip.{name} has no layer in tests/test_architecture.py")


@pytest.mark.parametrize("name", sorted(MODULES), ids=lambda n: n or "pneumanip")
def test_imports_point_down(name):
    own = layer(name)
    up = sorted(t for t in GRAPH[name] if layer(t) > own)
    assert up == [], f"pneumanip.{name} (layer {own}) imports " + ", ".join(f"{t} (layer {layer(t)})" for t in up)


def _circle(graph: dict[str, set[str]]) -> list[str] | None:
    """One circle of ``graph`` as a path (its first module again at the end), or None."""
    state: dict[str, int] = {}  # 1: on the path, 2: done
    path: list[str] = []

    def visit(n):
        state[n] = 1
        path.append(n)
        for m in sorted(graph[n]):
            if state.get(m) == 1:
                return path[path.index(m):] + [m]
            if m not in state and (c := visit(m)):
                return c
        state[n] = 2
        path.pop()
        return None

    for n in sorted(graph):
        if n not in state and (c := visit(n)):
            return c
    return None


def test_no_modules_import_each_other_in_a_circle():
    c = _circle(GRAPH)
    assert c is None, "circle: " + " -> ".join(f"pneumanip.{n}" if n else "pneumanip" for n in c)


def test_the_circle_finder_finds_a_circle_and_accepts_a_tree():
    assert _circle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert _circle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_every_kind_of_import_is_an_edge():
    """A lazy import, an ``import_module`` literal and a face's lazy names are edges like a module-level import."""
    assert "registry" in GRAPH["scenes"] and "scenes.file" in GRAPH["scenes"]  # module level; inside get_scene
    assert "episode.loop" in GRAPH["episode"]  # the face's _FACE
    assert "analysis.statespace" in GRAPH[""]  # pneumanip.linearise imports it when called


def test_at_most_twelve_modules_stand_directly_under_the_package():
    top = sorted(p.name for p in ROOT.glob("*.py"))
    assert len(top) <= 12, top


def test_the_kernel_is_private_to_actuators():
    users = [n for n, p in MODULES.items() if "_kernel" in p.read_text() and not n.startswith("actuators.")]
    assert users == []


@pytest.mark.parametrize("name", sorted(MODULES), ids=lambda n: n or "pneumanip")
def test_no_module_is_over_400_lines_without_saying_why(name):
    text = MODULES[name].read_text()
    n = text.count("\n")
    assert n <= 400 or "over 400 lines because" in text, f"pneumanip.{name}: {n} lines"
