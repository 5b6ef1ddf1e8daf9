"""The package's imports flow one way and have no cycles (read from the source, lazy imports included).

core (``bspline``, ``normalization``, ``tokenizer``, ``baselines`` and the private helpers)
<- ``data``, ``models`` <- ``policies`` <- ``training`` <- ``envs`` <- ``experiments`` <- ``cli``.
A module may import its own layer's package and any lower layer, never a higher one; ``data``
and ``models`` do not import each other.
"""

from __future__ import annotations

import ast
from pathlib import Path

import beast

ROOT = Path(beast.__file__).parent
CORE = (
    "action_space",
    "processing",
    "hub",
    "bspline",
    "normalization",
    "tokenizer",
    "tokenizer_config",
    "gripper",
    "suggest",
    "baselines",
    "interface",
    "tokenizer_registry",
    "errors",
    "__init__",
)
LAYERS = {name: 0 for name in CORE} | {"data": 1, "models": 1, "policies": 2, "training": 3, "envs": 4}
LAYERS |= {"experiments": 5, "cli": 6, "__main__": 6}


def _layer(top: str) -> int:
    return 0 if top.startswith("_") else LAYERS[top]


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(("beast", *parts)).removesuffix(".__init__")


def _imports(path: Path) -> set[str]:
    """The ``beast.*`` modules that a file imports anywhere (module level or inside functions)."""
    package = _module_name(path) if path.name == "__init__.py" else _module_name(path).rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "beast"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module or ""
            if module.split(".")[0] == "beast":
                found.add(module)
                folder = ROOT / Path(*module.split(".")[1:])  # `from beast.pkg import sub` may name a submodule
                found |= {f"{module}.{a.name}" for a in node.names
                          if (folder / a.name).is_dir() or (folder / f"{a.name}.py").is_file()}  # fmt: skip
    return found


def _graph() -> dict[str, set[str]]:
    return {_module_name(p): _imports(p) for p in sorted(ROOT.rglob("*.py"))}


def test_imports_flow_downward():
    wrong = []
    for module, imported in _graph().items():
        top = module.split(".")[1] if "." in module else "__init__"
        for target in imported:
            other = target.split(".")[1] if "." in target else "__init__"
            if other == top:
                continue
            if _layer(other) > _layer(top) or (_layer(other) == _layer(top) == 1):
                wrong.append(f"{module} imports {target}")
    assert wrong == [], "\n".join(wrong)


def test_no_import_cycles():
    graph = _graph()
    known = set(graph)

    def resolve(name: str) -> str | None:
        while name and name not in known:
            name = name.rpartition(".")[0]
        return name or None

    edges = {m: {r for t in ts if (r := resolve(t)) and r != m} for m, ts in graph.items()}
    # A package's __init__ re-exporting its submodules is no cycle: drop edges into a parent package.
    edges = {m: {t for t in ts if not m.startswith(t + ".")} for m, ts in edges.items()}
    state: dict[str, int] = {}
    cycles = []

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(edges[node]):
            if state.get(nxt) == 1:
                cycles.append(" -> ".join([*path[path.index(nxt) :], nxt]))
            elif nxt not in state:
                visit(nxt, [*path, nxt])
        state[node] = 2

    for module in sorted(edges):
        if module not in state:
            visit(module, [module])
    assert cycles == [], "\n".join(cycles)


def test_reading_data_sets_no_environment_variables(monkeypatch):
    import importlib
    import os
    import sys

    monkeypatch.delenv("MUJOCO_GL", raising=False)
    for name in [m for m in sys.modules if m.startswith("beast.data")]:
        monkeypatch.delitem(sys.modules, name)
    importlib.import_module("beast.data.lerobot")
    assert "MUJOCO_GL" not in os.environ
