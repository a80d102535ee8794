"""The import layering of the Python package (docs/ARCHITECTURE.md, "Python layers").

Every module of ``python/humomo`` has a layer; a module never imports a module of a higher
layer, at module level or lazily inside a function. The imports are read with ``ast`` (nothing
is imported, so this test needs neither the extension nor torch). A new module must be placed in
:data:`LAYERS` (or fall under one of its package prefixes) or the test fails.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "python" / "humomo"

#: Dotted prefix -> layer. A module's layer is that of the longest entry equal to it or to one
#: of its parent packages ("humomo.data" places humomo.data and every humomo.data.* module);
#: the root package "humomo" matches only itself.
LAYERS: dict[str, int] = {
    # 0: the Rust extension and tiny pure helpers (standard library only)
    "humomo._core": 0,
    "humomo._atomic": 0,
    "humomo._machine": 0,
    # 1: kinematics and data, losses, the ONNX runtime wrapper
    "humomo.kinematics": 1,
    "humomo.data": 1,
    "humomo.losses": 1,
    "humomo._predictor": 1,
    "humomo.measures": 1,
    # 2: models (torch modules, no I/O)
    "humomo.models": 2,
    # 3: train / eval / export (and reading checkpoints, shared by train and eval)
    "humomo.train": 3,
    "humomo.eval": 3,
    "humomo.export": 3,
    "humomo._checkpoint": 3,
    # 4: the user-facing front; the root package re-exports the kernels for users (inside the
    # package, import them from humomo._core)
    "humomo": 4,
    "humomo.__main__": 4,
    "humomo.cli": 4,
    "humomo.predict": 4,
    "humomo.activemocap": 4,
    "humomo.demo": 4,
    "humomo.viz": 4,
    "humomo.feedback": 4,
    "humomo.longterm": 4,
}
LAYER_NAMES = {0: "core", 1: "kinematics/data", 2: "models", 3: "train/eval/export", 4: "front"}
#: Entries of LAYERS for modules that do not exist yet.
PLANNED = {"humomo.cli", "humomo.longterm"}
#: Layers whose components (humomo.train, humomo.eval, ...) must not import each other in a
#: cycle. The front (4) is exempt: its modules are leaves nobody below imports.
ACYCLIC_LAYERS = (0, 1, 2, 3)


def _modules() -> dict[str, tuple[Path, bool]]:
    """Module name -> (file, is a package) for every .py file, plus the extension."""
    out: dict[str, tuple[Path, bool]] = {}
    for p in sorted(PKG.rglob("*.py")):
        parts = ["humomo", *p.relative_to(PKG).with_suffix("").parts]
        is_pkg = parts[-1] == "__init__"
        if is_pkg:
            parts.pop()
        out[".".join(parts)] = (p, is_pkg)
    out["humomo._core"] = (PKG / "_core.pyi", False)
    return out


MODULES = _modules()


def layer_of(module: str) -> int | None:
    if module == "humomo":
        return LAYERS["humomo"]
    parts = module.split(".")
    for n in range(len(parts), 1, -1):
        layer = LAYERS.get(".".join(parts[:n]))
        if layer is not None:
            return layer
    return None


def _describe(module: str) -> str:
    layer = layer_of(module)
    return f"{module} (layer {layer}, {LAYER_NAMES[layer]})" if layer is not None else f"{module} (no layer)"


def _resolve(module: str, is_pkg: bool, level: int, name: str | None) -> str:
    """The absolute module of ``from <level dots><name> import ...`` written in ``module``."""
    if level == 0:
        return name or ""
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    if level - 1 > len(base) - 1:
        raise ValueError(f"{module}: relative import beyond the top-level package")
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def _in_package(target: str) -> bool:
    return target == "humomo" or target.startswith("humomo.")


def imports(module: str, source: str, is_pkg: bool, known: set[str] | None = None,
            module_level_only: bool = False) -> Iterator[tuple[int, str]]:
    """(line, imported humomo module) for every import in ``source``, lazy ones included.

    ``from X import a`` imports the submodule ``X.a`` when there is one, else (an attribute
    of) ``X``. ``importlib.import_module`` with a literal name counts too."""
    known = set(MODULES) if known is None else known
    tree = ast.parse(source)
    skip: set[int] = set()
    if module_level_only:
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                skip.update(id(n) for n in ast.walk(node))
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            for alias in node.names:
                if _in_package(alias.name):
                    yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, is_pkg, node.level, node.module)
            if not _in_package(base):
                continue
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                yield node.lineno, sub if sub in known else base
        elif (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)
              and isinstance(node.args[0].value, str)
              and ((isinstance(node.func, ast.Attribute) and node.func.attr == "import_module")
                   or (isinstance(node.func, ast.Name) and node.func.id == "import_module"))):
            name = node.args[0].value
            level = len(name) - len(name.lstrip("."))
            target = _resolve(module, is_pkg, level, name.lstrip(".") or None)
            if _in_package(target):
                yield node.lineno, target


def _edges() -> Iterator[tuple[str, Path, int, str]]:
    """(importing module, its file, line, imported module) over the whole package."""
    for module, (path, is_pkg) in MODULES.items():
        if path.suffix != ".py":
            continue
        for line, target in imports(module, path.read_text(encoding="utf-8"), is_pkg):
            yield module, path, line, target


def _where(path: Path, line: int) -> str:
    return f"{path.relative_to(PKG.parents[1])}:{line}"


def test_every_module_has_a_layer():
    missing = [f"{_where(path, 1)}: {m}" for m, (path, _) in MODULES.items() if layer_of(m) is None]
    assert not missing, (
        "modules without a layer; add them (or their package) to LAYERS in tests/test_layers.py "
        "and to the layer table of docs/ARCHITECTURE.md:\n  " + "\n  ".join(missing))


def test_layer_map_names_existing_modules():
    stale = sorted(k for k in LAYERS if k not in MODULES and k not in PLANNED)
    assert not stale, f"LAYERS entries that name no module (renamed? add to PLANNED if still to come): {stale}"


def test_no_module_imports_a_higher_layer():
    bad = []
    for module, path, line, target in _edges():
        src, dst = layer_of(module), layer_of(target)
        if dst is None or (src is not None and dst > src):
            bad.append(f"{_where(path, line)}: {_describe(module)} imports {_describe(target)}")
    assert not bad, ("imports against the layering (a layer imports only its own and lower layers; "
                     "move the code down instead of importing up):\n  " + "\n  ".join(bad))


def test_root_package_imports_only_layer_0():
    # humomo/__init__.py runs before any submodule does, so what it imports at module level
    # is imported by every `import humomo.<anything>`.
    path, _ = MODULES["humomo"]
    bad = [f"{_where(path, line)}: humomo imports {_describe(target)} at module level"
           for line, target in imports("humomo", path.read_text(encoding="utf-8"), True, module_level_only=True)
           if layer_of(target) != 0]
    assert not bad, "the root package may import only layer 0 at module level:\n  " + "\n  ".join(bad)


def _component(module: str) -> str:
    return ".".join(module.split(".")[:2])


def test_no_import_cycles_between_components_of_a_layer():
    # Within a layer, packages/modules (humomo.train, humomo.eval, humomo.export, ...) import
    # each other in one direction only: eval and export never import train, kinematics never
    # imports data, ...
    graph: dict[str, dict[str, str]] = {}
    for module, path, line, target in _edges():
        a, b = _component(module), _component(target)
        layer = layer_of(module)
        if a != b and layer in ACYCLIC_LAYERS and layer_of(target) == layer:
            graph.setdefault(a, {}).setdefault(b, f"{_where(path, line)}: {module} imports {target}")
    # Strongly connected components (Tarjan).
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, {}):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            scc = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                scc.append(w)
                if w == v:
                    break
            if len(scc) > 1:
                cycles.append(sorted(scc))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    report = []
    for scc in cycles:
        report.append(" <-> ".join(scc) + ":")
        report += [f"    {graph[a][b]}" for a in scc for b in scc if b in graph.get(a, {})]
    assert not cycles, "import cycles between components of one layer:\n  " + "\n  ".join(report)


def test_import_reader_resolves_relative_and_lazy_imports():
    known = {"humomo", "humomo._core", "humomo.models", "humomo.models.gcn", "humomo.train", "humomo.train.loop",
             "humomo.predict"}
    src = (
        "import numpy\n"
        "from .. import dct_matrix\n"
        "from .._core import dct_matrix\n"
        "from . import gcn\n"
        "def f():\n"
        "    from ..train.loop import save_atomic\n"
        "    import humomo.predict\n"
        "    importlib.import_module('..train', __name__)\n"
    )
    got = sorted(imports("humomo.models.simlpe", src, False, known))
    assert got == [(2, "humomo"), (3, "humomo._core"), (4, "humomo.models.gcn"), (6, "humomo.train.loop"),
                   (7, "humomo.predict"), (8, "humomo.train")]
    assert sorted(imports("humomo.models", "from . import gcn, build\n", True, known)) == [
        (1, "humomo.models"), (1, "humomo.models.gcn")]
    assert list(imports("humomo.models", "def f():\n    from .. import predict\n", True, known,
                        module_level_only=True)) == []
    assert (layer_of("humomo"), layer_of("humomo.data.uiprmd"), layer_of("humomo.viz._common"),
            layer_of("humomo.train.__main__"), layer_of("humomo.newthing")) == (4, 1, 4, 3, None)
