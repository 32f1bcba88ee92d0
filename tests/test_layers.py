"""The packages form layers that import only downward, and no module imports itself through
others (docs/architecture.md, "Layers")."""

import ast
import graphlib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MODULES = {".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__"): path
           for path in sorted([*ROOT.glob("mocha_torch/**/*.py"), *ROOT.glob("envs/**/*.py")])}
LAYERS = [("envs",), ("sim",), ("checks", "columns", "extras", "files", "metrics", "plots", "run_dir", "streams",
                                  "system"),
          ("networks",), ("policy",), ("algorithm",), ("env",), ("evaluation",), ("search",), ("runner",),
          ("render",), ("explorer", "export", "gym"), ("cli", "__main__", "mocha_torch")]
"""Lowest first, by package (`mocha_torch.runner.*`: runner; `envs.*`: envs; the package itself:
mocha_torch): a module imports from its own layer and those before it."""
LAYER = {name: i for i, names in enumerate(LAYERS) for name in names}


def layer(module: str) -> int:
    parts = module.split(".")
    return LAYER[parts[1] if parts[0] == "mocha_torch" and len(parts) > 1 else parts[0]]


def imported(module: str):
    """The project's modules that `module` imports, at its top or inside a function (lazily)."""
    path = MODULES[module]
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):  # `from ..system import x`, `from mocha_torch.networks import mlp`
            base = ".".join([*package[:len(package) + 1 - node.level], *filter(None, [node.module])]) \
                if node.level else node.module
            names = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in MODULES else base for alias in node.names]
        else:
            continue
        yield from (name for name in names if name in MODULES)


def test_every_module_imports_only_from_its_layer_or_below():
    upward = sorted({f"{module} imports {target}" for module in MODULES for target in imported(module)
                     if layer(target) > layer(module)})
    assert not upward, "\n".join(upward)


def test_no_import_cycle():
    graphlib.TopologicalSorter({module: set(imported(module)) for module in MODULES}).prepare()  # CycleError: which


def test_the_searches_need_nothing_of_training():
    """`search` works on a trained policy and its run directory: no module it imports, directly or
    through others, is one of `runner`'s."""
    seen, todo = set(), [m for m in MODULES if m.startswith("mocha_torch.search")]
    while todo:
        module = todo.pop()
        if module not in seen:
            seen.add(module)
            todo.extend(imported(module))
    reached = sorted(m for m in seen if m.startswith("mocha_torch.runner"))
    assert not reached, f"search reaches {reached}"
