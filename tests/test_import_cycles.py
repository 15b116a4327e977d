"""No import cycles, and imports only downwards: core <- hand_model <- devices <- calibration <- app.

Every package is read, the front ends (`app`: the wizard and the CLI) too. handcal is installed as the
`handcal` namespace, so an import of `handcal.devices.x` is an edge to the module at `devices/x.py`; an
import of a bare `devices.x` (some other package of that name, or none) is a finding of its own.

Every `import` statement counts as an edge, at module level or inside a function (a lazy import only
postpones the dependency; a cycle through one still ties the two modules together and breaks as soon
as the import order changes). `from P import name` is an edge to the submodule `P.name` when that is a
module, else to `P` (its `__init__`); the parent packages Python initialises first are not edges.
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("core", "hand_model", "devices", "calibration", "app")
LAYERS = ("core", "hand_model", "devices", "calibration", "app")       # bottom to top
ALLOWED = {pkg: set(LAYERS[:i + 1]) for i, pkg in enumerate(LAYERS)}
NAMESPACE = "handcal"


def _modules(root: Path, packages) -> dict[str, Path]:
    mods = {}
    for pkg in packages:
        for p in sorted((root / pkg).rglob("*.py")):
            parts = list(p.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = p
    return mods


def _unprefixed(name: str) -> str:
    """`handcal.devices.x` -> `devices.x`; anything else as it is."""
    return name[len(NAMESPACE) + 1:] if name.startswith(NAMESPACE + ".") else name


def bare_imports(root: Path, folders) -> list[str]:
    """`file:line name` of every import of one of handcal's packages without the `handcal.` namespace."""
    out = []
    for folder in folders:
        for path in sorted((root / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                         [node.module] if isinstance(node, ast.ImportFrom) and node.module and not node.level else [])
                out += [f"{path.relative_to(root)}:{node.lineno} {n}" for n in names if n.split(".")[0] in PACKAGES]
    return out


def import_graph(root: Path, packages=PACKAGES) -> dict[str, dict[str, int]]:
    """{module: {imported module of `packages`: line of the first such import}} over every import statement."""
    mods = _modules(root, packages)
    tops = {m.split(".")[0] for m in mods}

    def owner(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, dict[str, int]] = {m: {} for m in mods}
    for mod, path in mods.items():
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import):
                targets = [_unprefixed(a.name) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _unprefixed(node.module or "")
                if node.level:
                    here = mod.split(".") if is_pkg else mod.split(".")[:-1]
                    here = here[:len(here) - (node.level - 1)]
                    base = ".".join(here + ([base] if base else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
            else:
                continue
            for t in targets:
                if t.split(".")[0] not in tops:
                    continue
                dep = owner(t)
                if dep and dep != mod:
                    graph[mod].setdefault(dep, node.lineno)
    return graph


def cycles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, on_stack, stack, out, counter = {}, {}, set(), [], [], 0
    for start in graph:
        if start in index:
            continue
        work = [(start, iter(graph[start]))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(graph[w])))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def _describe(graph, comp) -> str:
    return "; ".join(f"{a} -> {b} (line {ln})" for a in comp for b, ln in graph[a].items() if b in comp)


def test_backend_has_no_import_cycle():
    graph = import_graph(ROOT)
    found = cycles(graph)
    assert not found, "import cycles: " + " | ".join(_describe(graph, c) for c in found)


def test_backend_imports_only_downwards():
    graph = import_graph(ROOT)
    bad = [f"{a} -> {b} (line {ln})" for a, deps in graph.items() for b, ln in deps.items()
           if b.split(".")[0] not in ALLOWED[a.split(".")[0]]]
    assert not bad, "imports against the layering core <- hand_model <- devices <- calibration <- app: " + "; ".join(bad)


def test_the_cli_needs_no_wizard():
    """The CLI imports nothing of the wizard but `app.main` (lazily, for `handcal wizard`)."""
    graph = import_graph(ROOT)
    bad = [f"{a} -> {b} (line {ln})" for a, deps in graph.items() if a.startswith("app.cli")
           for b, ln in deps.items() if b.startswith("app.") and not b.startswith("app.cli") and b != "app.main"]
    assert not bad, "; ".join(bad)


def test_every_import_of_handcal_goes_through_its_namespace():
    found = bare_imports(ROOT, PACKAGES + ("tests", "benchmarks"))
    assert not found, "imports without the handcal namespace: " + "; ".join(found)


def test_a_bare_import_is_found(tmp_path):
    (tmp_path / "devices").mkdir()
    (tmp_path / "devices" / "a.py").write_text("import numpy\nfrom handcal.core import errors\n\ndef f():\n    from app.x import y\n")
    assert bare_imports(tmp_path, ("devices",)) == [f"{Path('devices/a.py')}:5 app.x"]


def test_an_upward_import_is_found(tmp_path):
    for pkg in ("core", "devices"):
        (tmp_path / pkg).mkdir()
        (tmp_path / pkg / "__init__.py").write_text("")
    (tmp_path / "devices" / "d.py").write_text("X = 1\n")
    (tmp_path / "core" / "c.py").write_text("def f():\n    from handcal.devices.d import X\n")
    graph = import_graph(tmp_path, ("core", "devices"))
    assert graph["core.c"] == {"devices.d": 2}


def test_a_lazy_import_cycle_is_found(tmp_path):
    pkg = tmp_path / "hand_model"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from .a import f\n")
    (pkg / "a.py").write_text("from . import b\n\ndef f():\n    return b.g()\n")
    (pkg / "b.py").write_text("def g():\n    from hand_model.sub.c import h\n    return h()\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "c.py").write_text("def h():\n    from ..a import f\n    return f\n")
    (pkg / "d.py").write_text("import handcal.hand_model.b\n")
    graph = import_graph(tmp_path, ("hand_model",))
    assert graph["hand_model.a"] == {"hand_model.b": 1}
    assert cycles(graph) == [["hand_model.a", "hand_model.b", "hand_model.sub.c"]]


def private_imports(root: Path, folders) -> list[str]:
    """`file:line module._name` of every import of another module's private (underscore) name."""
    out = []
    for folder in folders:
        for path in sorted((root / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
                if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == NAMESPACE:
                    out += [f"{path.relative_to(root)}:{node.lineno} {node.module}.{a.name}" for a in node.names
                            if a.name.startswith("_") and not a.name.startswith("__")]
    return out


def test_no_private_name_is_imported_across_modules():
    """A helper another module needs is public in its home (tests may reach into the module they test)."""
    found = private_imports(ROOT, PACKAGES + ("benchmarks",))
    assert not found, "private names imported across modules: " + "; ".join(found)


def test_a_private_import_is_found(tmp_path):
    (tmp_path / "devices").mkdir()
    (tmp_path / "devices" / "a.py").write_text("from handcal.core.errors import InputError, _hidden\n")
    assert private_imports(tmp_path, ("devices",)) == [f"{Path('devices/a.py')}:1 handcal.core.errors._hidden"]
