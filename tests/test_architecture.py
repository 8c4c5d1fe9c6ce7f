"""The design's import rules and the public API, checked on the source tree."""

from __future__ import annotations

import ast
import importlib
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import micropush

PACKAGE = Path(micropush.__file__).parent

#: The layers, lowest first: a module may import its own layer and the layers before it,
#: never one after it (DESIGN.md, "Data flow"). Each name is a module or a package of
#: micropush; ``micropush`` itself (its ``__init__``) re-exports from the lowest ones.
LAYERS: tuple[str, ...] = (
    "version",
    "errors",
    "events",
    "facts",
    "units",
    "resources",
    "slots",
    "mechanics",
    "spec",
    "signals",
    "record",
    "fsm",
    "hardware",
    "loader",
    "runtime",
    "emulate",
    "report",
    "bench",
    "testing",
    "cli",
    "__main__",
)
RANK = {name: k for k, name in enumerate(LAYERS)}


def _modules() -> dict[str, Path]:
    """Every module of the package by its dotted name (a package by its own name)."""
    found = {}
    for path in PACKAGE.rglob("*.py"):
        parts = ["micropush", *path.relative_to(PACKAGE).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        found[".".join(parts)] = path
    return found


MODULES = _modules()


def _imports(name: str) -> set[str]:
    """The micropush modules ``name`` imports, at its top or inside a function, relative
    imports resolved; ``from package import name`` counts as importing ``package.name``
    where that is a module."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            targets = [module, *(f"{module}.{alias.name}" for alias in node.names)]
        else:
            continue
        found.update(t for t in targets if t in MODULES and t != name)
    return found


GRAPH = {name: _imports(name) for name in MODULES}


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "micropush"


def test_every_module_is_in_a_layer() -> None:
    unplaced = sorted({_layer(m) for m in MODULES} - set(LAYERS) - {"micropush"})
    assert not unplaced, f"modules in no layer of LAYERS: {unplaced}"


@pytest.mark.parametrize("layer", LAYERS)
def test_layers_import_only_downwards(layer: str) -> None:
    bad = [
        f"{module} imports {target} (layer {_layer(target)!r} is above {layer!r})"
        for module, targets in sorted(GRAPH.items())
        if _layer(module) == layer
        for target in sorted(targets)
        if _layer(target) != "micropush" and RANK[_layer(target)] > RANK[layer]
    ]
    assert not bad, "\n".join(bad)


def test_the_package_root_imports_only_the_lowest_layers() -> None:
    assert {_layer(t) for t in GRAPH["micropush"]} <= {"version", "errors"}


def test_there_are_no_import_cycles() -> None:
    # depth-first search over the module graph, function-level imports included
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(GRAPH[node]):
            if state.get(nxt) == 1:
                cycles.append([*path[path.index(nxt) :], nxt])
            elif nxt not in state:
                visit(nxt, [*path, nxt])
        state[node] = 2

    for name in sorted(GRAPH):
        if name not in state:
            visit(name, [name])
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)


def _packages() -> list[str]:
    names = ["micropush"]
    for info in pkgutil.walk_packages([str(PACKAGE)], prefix="micropush."):
        if info.ispkg:
            names.append(info.name)
    return names


@pytest.mark.parametrize("name", _packages())
def test_public_all_is_complete_and_resolves(name: str) -> None:
    module = importlib.import_module(name)
    exported = getattr(module, "__all__", None)
    if exported is None:
        pytest.fail(f"{name} has no __all__")
    for attr in exported:
        assert getattr(module, attr, None) is not None, f"{name}.{attr} does not resolve"
    public = {
        k
        for k, v in vars(module).items()
        if not k.startswith("_") and getattr(v, "__module__", "").startswith(name + ".")
    }
    missing = public - set(exported)
    assert not missing, f"{name} imports but does not export: {sorted(missing)}"


def _names_used(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute):
            found.add(node.attr)
        elif isinstance(node, ast.Name):
            found.add(node.id)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            found.add(node.value)
    return found


@pytest.mark.parametrize("layer", ["runtime", "hardware", "mechanics"])
def test_nothing_is_rewound(layer: str) -> None:
    # the rig only runs forward: no snapshot or restore in the runtime, a rig or its world
    bad = [
        f"{path.relative_to(PACKAGE)} uses {name}"
        for path in sorted((PACKAGE / layer).rglob("*.py"))
        for name in sorted(_names_used(path) & {"snapshot", "restore"})
    ]
    assert not bad, "\n".join(bad)


TRUTH = {"force_true", "stage_actual", "pose_workpiece", "read_truth", "last", "slipping"}


@pytest.mark.parametrize("module", ["runtime/executor.py", "fsm/machine.py", "signals/bank.py"])
def test_decisions_never_see_the_truth(module: str) -> None:
    # what ends a move or a machine sees only what a rig measures
    used = _names_used(PACKAGE / module) & TRUTH
    assert not used, f"{module} uses {sorted(used)}"


@pytest.mark.parametrize("driver", ["micropush.hardware.pi", "micropush.hardware.rt"])
def test_drivers_of_real_rigs_do_not_import_the_simulator(driver: str) -> None:
    # a PI stage's force comes from the source its profile names (the registry builds it)
    bad = [
        f"{module} imports {target}"
        for module, targets in sorted(GRAPH.items())
        if module == driver or module.startswith(driver + ".")
        for target in sorted(targets)
        if target.startswith("micropush.hardware.sim")
    ]
    assert not bad, "\n".join(bad)


def test_the_heartbeat_process_imports_no_heavy_library() -> None:
    # the realtime target's host beats from a process of its own, which must be up within
    # the link's connect timeout on a busy machine: its imports stay light
    code = (
        "import sys, micropush.hardware.rt.heartbeat; "
        "print(sorted(m for m in ('numba', 'pydantic', 'h5py', 'scipy') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
