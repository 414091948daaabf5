"""The layers of the code, lowest first, and the rules that keep them visible.

A module imports only from its own layer and the layers below it, no modules import each other
in a circle, and the app's screens open one another by name (`tui.app.SCREENS`). Every import
counts: at the top of a module, inside a function, and under `TYPE_CHECKING`.
docs/architecture.md says what each layer holds.
"""

import ast
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

LAYERS = (
    "core.common",
    "core.envs",
    "core.store",
    "core.learn",
    "core.feedback",
    "core.jobs",
    "core.study",
    "core.cli",
    "tui",
)
"""Lowest first. `core` itself (its `__init__`) sits with `core.common`, `core.__main__` with
`core.cli`."""

PLACED = {"core": "core.common", "core.__main__": "core.cli"}


def modules() -> dict[str, Path]:
    found = {}
    for top in ("core", "tui"):
        for path in sorted((ROOT / top).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


def layer_of(module: str) -> int:
    name = PLACED.get(module, module)
    for i, layer in enumerate(LAYERS):
        if name == layer or name.startswith(layer + "."):
            return i
    raise AssertionError(f"{module} is in no layer: add it to one of {LAYERS}")


def imports(known: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the project's modules it imports anywhere in its text."""

    def resolve(name: str) -> str | None:
        while name and name not in known:
            name = name.rpartition(".")[0]
        return name or None

    out: dict[str, set[str]] = defaultdict(set)
    for module, path in known.items():
        package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    base = ".".join(up + ([node.module] if node.module else []))
                # `from a import b` names module a.b when there is one, else a's attribute b
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
            for target in targets:
                found = resolve(target)
                if found is not None and found != module:
                    out[module].add(found)
    return out


def circles(graph: dict[str, set[str]], nodes: list[str]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in nodes:
        if v not in index:
            visit(v)
    return found


def test_every_module_is_in_a_layer_and_imports_none_above_it() -> None:
    known = modules()
    graph = imports(known)
    upward = [
        f"{m} ({LAYERS[layer_of(m)]}) imports {t} ({LAYERS[layer_of(t)]})"
        for m in sorted(known)
        for t in sorted(graph[m])
        if layer_of(t) > layer_of(m)
    ]
    assert upward == [], "\n".join(upward)


def test_no_modules_import_each_other_in_a_circle() -> None:
    known = modules()
    assert circles(imports(known), sorted(known)) == []


def test_screens_open_each_other_by_name_and_never_import_one_another() -> None:
    from tui.app import SCREENS, screen_class

    known = modules()
    graph = imports(known)
    screens = {screen_class(name).__module__ for name in SCREENS}
    borrowed = [
        f"{m} imports {t}"
        for m in sorted(known)
        if m.startswith("tui.screens.")
        for t in sorted(graph[m] & screens)
    ]
    assert borrowed == [], "\n".join(borrowed)


def test_the_rules_see_imports_inside_functions_and_under_type_checking(tmp_path: Path) -> None:
    """The checks above would pass on a graph that missed hidden imports; they must not."""
    pkg = tmp_path / "core"
    (pkg / "store").mkdir(parents=True)
    (pkg / "learn").mkdir()
    for init in (pkg / "__init__.py", pkg / "store" / "__init__.py", pkg / "learn" / "__init__.py"):
        init.write_text("")
    (pkg / "store" / "a.py").write_text("def f():\n    from core.learn import b\n")
    (pkg / "learn" / "b.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from ..store.a import f\n"
    )
    known = {
        "core.store.a": pkg / "store" / "a.py",
        "core.learn.b": pkg / "learn" / "b.py",
    }
    graph = imports(known)
    assert graph["core.store.a"] == {"core.learn.b"}
    assert graph["core.learn.b"] == {"core.store.a"}
    assert circles(graph, sorted(known)) == [["core.learn.b", "core.store.a"]]
    assert layer_of("core.store.a") < layer_of("core.learn.b")


def test_every_screen_opened_by_name_is_one_of_the_apps() -> None:
    from tui.app import SCREENS

    opened = {
        (path.name, node.args[0].value)
        for path in sorted((ROOT / "tui").rglob("*.py"))
        for node in ast.walk(ast.parse(path.read_text()))
        if isinstance(node, ast.Call)
        and isinstance(node.func, ast.Attribute)
        and node.func.attr in ("open", "open_screen")
        and node.args
        and isinstance(node.args[0], ast.Constant)
    }
    assert len(opened) >= 8  # the scan finds the calls it checks
    assert [(f, n) for f, n in sorted(opened) if n not in SCREENS] == []


def test_the_app_starts_without_torch() -> None:
    """The first screen paints before the heavy screens (and torch, SB3) are imported."""
    import subprocess
    import sys

    probe = "import sys, tui.app; print(sorted({'torch', 'stable_baselines3'} & set(sys.modules)))"
    done = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
