"""The shape of the package, read from its source with `ast` so that it stays true.

* No module of ``teachbot/`` longer than `MAX_MODULE_LINES`.
* No function longer than `MAX_FUNCTION_LINES`, except those in `LONG_FUNCTIONS` (with why).
* No function with more than `MAX_PARAMETERS` parameters besides ``self``/``cls`` and the
  ``progress`` and ``cancel`` callbacks.  Excepted by convention: estimator constructors
  (scikit-learn's: one keyword per hyperparameter), click commands (click's: one parameter
  per option) and the numba kernel (compiled code takes plain arrays).
* No import cycle among teachbot's modules, counting imports inside functions (they run
  too, only later) but not those under ``if TYPE_CHECKING:`` (they never run).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "teachbot"
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80
MAX_PARAMETERS = 8
CALLBACKS = {"self", "cls", "progress", "cancel"}

# "module:qualified.name" -> why it may be longer than MAX_FUNCTION_LINES.
LONG_FUNCTIONS: dict[str, str] = {
    "teachbot._descriptor_kernel:pose_counts": (
        "the numba kernel: one prange loop over poses whose inner loops share registers;"
        " split into calls it would lose the SIMD layout the speed goal needs (DESIGN.md §4)"
    ),
}
# Left to their owners, exactly as they stand (so that fixing them shortens these lists and
# anything new still fails): module -> why it may be longer than MAX_MODULE_LINES, and the
# modules of an import cycle -> why it is still there.
LONG_MODULES: dict[str, str] = {}
KNOWN_CYCLES: dict[frozenset[str], str] = {}
# Modules whose functions are compiled kernels (plain arrays in, plain arrays out).
KERNEL_MODULES = {"teachbot._descriptor_kernel"}
# Packages whose classes are scikit-learn style estimators.
ESTIMATOR_PACKAGES = ("teachbot.metrics",)


def _modules() -> dict[str, Path]:
    modules = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    return modules


MODULES = _modules()
TREES = {name: ast.parse(path.read_text(encoding="utf-8")) for name, path in MODULES.items()}


def _functions(tree: ast.Module):
    """(qualified name, node, enclosing class or None) of every function, nested ones too."""

    def walk(node, prefix, cls):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                name = f"{prefix}{child.name}"
                yield name, child, cls
                yield from walk(child, f"{name}.", None)
            elif isinstance(child, ast.ClassDef):
                yield from walk(child, f"{prefix}{child.name}.", child)
            else:
                yield from walk(child, prefix, cls)

    yield from walk(tree, "", None)


def _is_click_command(function: ast.FunctionDef) -> bool:
    for decorator in function.decorator_list:
        target = decorator.func if isinstance(decorator, ast.Call) else decorator
        if isinstance(target, ast.Attribute) and target.attr in ("command", "group"):
            return True
    return False


def _parameters(function: ast.FunctionDef) -> list[str]:
    args = function.args
    names = [a.arg for a in (*args.posonlyargs, *args.args, *args.kwonlyargs)]
    names += [a.arg for a in (args.vararg, args.kwarg) if a is not None]
    return [n for n in names if n not in CALLBACKS]


def _excepted_from_parameter_count(module: str, name: str, function, cls) -> bool:
    if module in KERNEL_MODULES or _is_click_command(function):
        return True
    return cls is not None and function.name == "__init__" and module.startswith(ESTIMATOR_PACKAGES)


def test_no_module_is_too_long():
    long = {
        name: len(path.read_text(encoding="utf-8").splitlines()) for name, path in MODULES.items()
    }
    too_long = {
        name: lines
        for name, lines in long.items()
        if lines > MAX_MODULE_LINES and name not in LONG_MODULES
    }
    assert not too_long, f"modules over {MAX_MODULE_LINES} lines: {too_long}"
    fixed = [name for name in LONG_MODULES if long.get(name, 0) <= MAX_MODULE_LINES]
    assert not fixed, f"no longer too long, drop them from LONG_MODULES: {fixed}"


def test_no_function_is_too_long():
    too_long = {}
    for module, tree in TREES.items():
        for name, function, _ in _functions(tree):
            lines = function.end_lineno - function.lineno + 1
            if lines > MAX_FUNCTION_LINES and f"{module}:{name}" not in LONG_FUNCTIONS:
                too_long[f"{module}:{name}"] = lines
    assert not too_long, f"functions over {MAX_FUNCTION_LINES} lines: {too_long}"


def test_the_allowed_long_functions_still_exist_and_say_why():
    names = {f"{m}:{n}" for m, tree in TREES.items() for n, _, _ in _functions(tree)}
    for key, why in LONG_FUNCTIONS.items():
        assert key in names, f"{key} is allowed to be long but no longer exists"
        assert len(why) > 20, f"{key}: say why it may be long"


def test_no_function_takes_too_many_parameters():
    crowded = {}
    for module, tree in TREES.items():
        for name, function, cls in _functions(tree):
            parameters = _parameters(function)
            if len(parameters) > MAX_PARAMETERS and not _excepted_from_parameter_count(
                module, name, function, cls
            ):
                crowded[f"{module}:{name}"] = len(parameters)
    assert not crowded, f"functions with over {MAX_PARAMETERS} parameters: {crowded}"


# --------------------------------------------------------------------------- import cycles


def _type_checking_blocks(tree: ast.Module) -> set[int]:
    """ids of the import nodes under ``if TYPE_CHECKING:`` (never run)."""
    skipped = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If):
            test = node.test
            name = test.id if isinstance(test, ast.Name) else getattr(test, "attr", None)
            if name == "TYPE_CHECKING":
                skipped |= {id(n) for branch in node.body for n in ast.walk(branch)}
    return skipped


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    package = module if MODULES[module].name == "__init__.py" else module.rsplit(".", 1)[0]
    base = package.split(".")
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: str, tree: ast.Module) -> set[str]:
    """The teachbot modules ``module`` imports, anywhere in it."""
    skipped = _type_checking_blocks(tree)
    found = set()
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            source = _resolve(module, node)
            # `from package import submodule` imports the submodule; a name, the package.
            targets = [
                f"{source}.{alias.name}" if f"{source}.{alias.name}" in MODULES else source
                for alias in node.names
            ]
        else:
            continue
        for target in targets:
            while target and target not in MODULES:  # `import a.b.c` of a name in a.b
                target = target.rpartition(".")[0]
            if target and target != module:
                found.add(target)
    return found


def import_graph() -> dict[str, set[str]]:
    return {module: _imports(module, tree) for module, tree in TREES.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components = []

    def connect(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for other in sorted(graph.get(node, ())):
            if other not in index:
                connect(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == node:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            connect(node)
    return components


def test_no_import_cycles():
    cycles = _cycles(import_graph())
    new = [c for c in cycles if frozenset(c) not in KNOWN_CYCLES]
    assert not new, f"import cycles: {new}"
    gone = [sorted(c) for c in KNOWN_CYCLES if list(sorted(c)) not in cycles]
    assert not gone, f"these known cycles changed or are gone, update KNOWN_CYCLES: {gone}"
    for why in KNOWN_CYCLES.values():
        assert len(why) > 20


@pytest.mark.parametrize(
    "graph, expected",
    [
        ({"a": {"b"}, "b": {"a"}, "c": {"a"}}, [["a", "b"]]),
        ({"a": {"b"}, "b": {"c"}, "c": set()}, []),
        ({"a": {"b"}, "b": {"c"}, "c": {"a"}}, [["a", "b", "c"]]),
    ],
)
def test_cycle_finder(graph, expected):
    assert _cycles(graph) == expected


def test_the_graph_sees_function_level_imports():
    graph = import_graph()
    # teaching imports the pose search inside `TeachingSession.imitate` only.
    assert "teachbot.imitation" in graph["teachbot.teaching"]
