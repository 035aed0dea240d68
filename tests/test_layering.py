"""The import layering of every module of ``auv_current_env``, ``baselines`` and ``agents``, read from the source
with :mod:`ast` (module-level imports and imports inside functions, classes and ``try`` / ``if`` blocks alike;
only imports under ``if TYPE_CHECKING:`` are left out, as they never run).

The rules:

1. **Every import points down.** The packages are layered ``auv_current_env`` < ``baselines`` < ``agents``: a
   module imports nothing from a package above its own (the env knows nothing of the baselines, the baselines
   nothing of the training pipeline).
2. **No private names across modules.** ``from m import _x`` (a name with one leading underscore; dunders such
   as ``__version__`` are public) is a violation wherever ``m`` is another module of these packages: a name that
   is genuinely shared is made public and documented, or the code moves to where it belongs.
3. **Private modules stay in their package.** A module whose name starts with an underscore (``_support``) may be
   imported only by modules of the package that contains it (its parent package and that package's subpackages):
   a module ``auv_current_env._support`` by ``auv_current_env.env``, never by ``baselines.optimal``;
   ``auv_current_env.compiled._support`` only inside ``auv_current_env.compiled``.
4. **No import cycles inside a package**, checked twice: among module-level imports (what runs at import time),
   and among all imports, function-level ones included (a function-local import that only defers a cycle does
   not remove it). An edge goes to the most specific module an import names (``from a.b import c`` with a
   module ``a/b/c.py`` is an edge to ``a.b.c``, else to ``a.b``); the parent packages that Python initialises on
   the way are not edges, so a package ``__init__`` that re-exports its submodules is no cycle, while a
   submodule that imports from its own package's ``__init__`` is one. The function-level imports that close a
   cycle on purpose are named, each with its reason, in :data:`DEFERRED_COUPLINGS`; each must still close one.

The checker itself is tested on small synthetic packages with planted violations (below), so a pass here means
"no violation", not "nothing checked".
"""

from __future__ import annotations

import ast
import dataclasses
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: The project's packages, lowest layer first.
LAYERS = ("auv_current_env", "baselines", "agents")


@dataclasses.dataclass(frozen=True)
class Import:
    """One imported name or module: ``importer`` imports ``target`` (a dotted module name), and from it ``name``
    (None for ``import target``), at ``path:line``; ``module_level`` unless inside a function."""

    importer: str
    target: str
    name: str | None
    path: Path
    line: int
    module_level: bool

    def where(self, root: Path) -> str:
        return f"{self.path.relative_to(root)}:{self.line}"


def module_files(root: Path, packages) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` file under each of ``packages`` (folders of ``root``)."""
    modules = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join(parts)] = path
    return modules


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _walk(node: ast.AST, in_function: bool):
    """(import node, inside a function) for every import under ``node``, skipping ``if TYPE_CHECKING:`` bodies."""
    for child in ast.iter_child_nodes(node):
        if isinstance(child, (ast.Import, ast.ImportFrom)):
            yield child, in_function
        elif isinstance(child, ast.If) and _is_type_checking(child.test):
            for other in child.orelse:
                yield from _walk(ast.Module(body=[other], type_ignores=[]), in_function)
        else:
            yield from _walk(child, in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                                      ast.Lambda)))


def imports_of(module: str, path: Path, modules: dict[str, Path]) -> list[Import]:
    """Every import in ``path`` (the module ``module``) of a module in ``modules``; third-party imports are left
    out. Relative imports are resolved against the module's package."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node, in_function in _walk(tree, False):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.partition(".")[0] in {m.partition(".")[0] for m in modules}:
                    found.append(Import(module, alias.name, None, path, node.lineno, not in_function))
            continue
        if node.level:
            base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
            target = ".".join([*base, *([node.module] if node.module else [])])
        else:
            target = node.module or ""
        if target.partition(".")[0] not in {m.partition(".")[0] for m in modules}:
            continue
        for alias in node.names:
            sub = f"{target}.{alias.name}"
            if sub in modules:  # ``from package import submodule``
                found.append(Import(module, sub, None, path, node.lineno, not in_function))
            else:
                found.append(Import(module, target, alias.name, path, node.lineno, not in_function))
    return found


def all_imports(root: Path, packages) -> list[Import]:
    modules = module_files(root, packages)
    return [imp for module, path in modules.items() for imp in imports_of(module, path, modules)]


def _private(part: str) -> bool:
    return part.startswith("_") and not (part.startswith("__") and part.endswith("__"))


def layering_violations(imports: list[Import], layers, root: Path) -> list[str]:
    """Imports of a package above the importer's (rule 1)."""
    rank = {name: i for i, name in enumerate(layers)}
    out = []
    for imp in imports:
        low, high = imp.importer.partition(".")[0], imp.target.partition(".")[0]
        if rank[high] > rank[low]:
            out.append(f"{imp.where(root)}: {imp.importer} imports {imp.target} (a layer above {low})")
    return out


def private_violations(imports: list[Import], root: Path) -> list[str]:
    """Private names imported from another module (rule 2) and private modules imported from outside their
    package (rule 3)."""
    out = []
    for imp in imports:
        if imp.name is not None and _private(imp.name) and imp.target != imp.importer:
            out.append(f"{imp.where(root)}: {imp.importer} imports the private name {imp.name} of {imp.target}")
        parts = imp.target.split(".")
        for i, part in enumerate(parts):
            if _private(part):
                home = ".".join(parts[:i])  # the package that contains the private module
                if not (imp.importer == home or imp.importer.startswith(home + ".")):
                    out.append(f"{imp.where(root)}: {imp.importer} imports the private module "
                               f"{'.'.join(parts[:i + 1])} from outside {home}")
                break
    return list(dict.fromkeys(out))  # one line per import statement and module, in file order


def import_cycles(imports: list[Import], module_level_only: bool) -> list[list[str]]:
    """The import cycles inside each package (rule 4): each a list of modules, the first repeated at the end.
    One cycle per strongly connected component (Tarjan), the shortest through its smallest module."""
    graph: dict[str, set[str]] = {}
    for imp in imports:
        if module_level_only and not imp.module_level:
            continue
        if imp.target == imp.importer or imp.importer.partition(".")[0] != imp.target.partition(".")[0]:
            continue
        graph.setdefault(imp.importer, set()).add(imp.target)
        graph.setdefault(imp.target, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def connect(v: str) -> None:  # recursive: the depth is at most the number of modules (a few hundred)
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                connect(w)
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
                components.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            connect(v)
    cycles = []
    for component in components:
        members, start = set(component), component[0]
        # breadth-first: the shortest path from start back to start inside the component
        previous: dict[str, str] = {}
        frontier, end = [start], None
        while frontier and end is None:
            nxt = []
            for v in frontier:
                for w in sorted(graph[v] & members):
                    if w == start:
                        end = v
                        break
                    if w not in previous:
                        previous[w] = v
                        nxt.append(w)
                if end is not None:
                    break
            frontier = nxt
        path = [start]
        v = end
        while v != start:
            path.append(v)
            v = previous[v]
        cycles.append([start, *reversed(path[1:]), start])
    return sorted(cycles)


def _cycle_text(cycle: list[str], imports: list[Import], root: Path) -> str:
    steps = []
    for a, b in zip(cycle[:-1], cycle[1:], strict=True):
        imp = next(i for i in imports if i.importer == a and i.target == b)
        steps.append(f"{a} -> {b} ({imp.where(root)}{'' if imp.module_level else ', in a function'})")
    return "; ".join(steps)


# -- the project ------------------------------------------------------------------------------------------------
#: Function-level imports (importer, target) that close an import cycle on purpose, with the reason. They are left
#: out of the function-level cycle check only; at module level they would still be cycles.
DEFERRED_COUPLINGS = {
    ("auv_current_env.currents.gridded", "auv_current_env.currents.ocean.loader"):
        "GriddedField.from_netcdf / from_xarray are the ocean loader's entry points as the class's own methods; "
        "the loader builds GriddedFields, and gridded needs xarray and the loader only when a file is loaded",
}


@pytest.fixture(scope="module")
def project_imports() -> list[Import]:
    imports = all_imports(ROOT, LAYERS)
    assert len(module_files(ROOT, LAYERS)) > 40 and len(imports) > 100  # the walk found the code
    return imports


def test_every_import_points_down(project_imports):
    bad = layering_violations(project_imports, LAYERS, ROOT)
    assert not bad, "imports that point up:\n" + "\n".join(bad)


def test_no_private_name_or_module_is_imported_across_modules(project_imports):
    bad = private_violations(project_imports, ROOT)
    assert not bad, "private imports:\n" + "\n".join(bad)


def test_no_import_cycle_at_module_level(project_imports):
    cycles = import_cycles(project_imports, module_level_only=True)
    assert not cycles, "module-level import cycles:\n" + "\n".join(_cycle_text(c, project_imports, ROOT)
                                                                   for c in cycles)


def _without_deferred_couplings(imports: list[Import]) -> list[Import]:
    return [i for i in imports if i.module_level or (i.importer, i.target) not in DEFERRED_COUPLINGS]


def test_no_import_cycle_through_function_level_imports(project_imports):
    imports = _without_deferred_couplings(project_imports)
    cycles = import_cycles(imports, module_level_only=False)
    assert not cycles, "import cycles (function-level imports included):\n" + "\n".join(
        _cycle_text(c, imports, ROOT) for c in cycles)


def test_each_deferred_coupling_is_a_function_level_import_that_closes_a_cycle(project_imports):
    kept = _without_deferred_couplings(project_imports)
    for importer, target in DEFERRED_COUPLINGS:
        found = [i for i in project_imports if (i.importer, i.target) == (importer, target)]
        assert found and not any(i.module_level for i in found), (importer, target)
        cycles = import_cycles(kept + found, module_level_only=False)
        assert any(importer in c and target in c for c in cycles), (importer, target)


# -- the checker, on planted violations -------------------------------------------------------------------------
def _package(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text), encoding="utf-8")
    return root


CLEAN = {
    "low/__init__.py": "from low.core import api\n",
    "low/core.py": "import os\nfrom low import _impl\nfrom low._impl import helper\n\n"
                   "def api():\n    return helper()\n",
    "low/_impl.py": "def helper():\n    return 1\n",
    "low/sub/__init__.py": "",
    "low/sub/_deep.py": "X = 1\n",
    "low/sub/user.py": "from ._deep import X\nfrom ..core import api\n",
    "high/__init__.py": "",
    "high/tool.py": "from typing import TYPE_CHECKING\nfrom low import api\nfrom low.core import api as again\n"
                    "if TYPE_CHECKING:\n    from high.cli import run\n",
    "high/cli.py": "from high.tool import again\n",
}


def test_checker_finds_nothing_in_a_clean_package(tmp_path):
    imports = all_imports(_package(tmp_path, CLEAN), ("low", "high"))
    assert {(i.importer, i.target, i.name) for i in imports} >= {("low.sub.user", "low.sub._deep", "X"),
                                                                ("low.sub.user", "low.core", "api"),
                                                                ("low.core", "low._impl", None)}
    assert not any(i.importer == "high.tool" and i.target == "high.cli" for i in imports)  # TYPE_CHECKING only
    # low.core imports the private *module* low._impl (allowed inside low) and a public name of it
    assert layering_violations(imports, ("low", "high"), tmp_path) == []
    assert private_violations(imports, tmp_path) == []
    assert import_cycles(imports, module_level_only=False) == []


def test_checker_finds_a_layer_violation(tmp_path):
    files = {**CLEAN, "low/core.py": CLEAN["low/core.py"] + "\ndef late():\n    from high.tool import again\n"}
    imports = all_imports(_package(tmp_path, files), ("low", "high"))
    assert layering_violations(imports, ("low", "high"), tmp_path) == [
        "low/core.py:9: low.core imports high.tool (a layer above low)"]


@pytest.mark.parametrize("text, message", [
    ("from low._impl import helper\n", "high/bad.py:1: high.bad imports the private module low._impl from outside low"),
    ("import low._impl as K\n", "high/bad.py:1: high.bad imports the private module low._impl from outside low"),
    ("from low import _impl\n", "high/bad.py:1: high.bad imports the private module low._impl from outside low"),
    ("from low.core import _secret\n", "high/bad.py:1: high.bad imports the private name _secret of low.core"),
])
def test_checker_finds_a_private_import_across_packages(tmp_path, text, message):
    files = {**CLEAN, "low/core.py": CLEAN["low/core.py"] + "_secret = 2\n", "high/bad.py": text}
    imports = all_imports(_package(tmp_path, files), ("low", "high"))
    assert private_violations(imports, tmp_path) == [message]


def test_checker_finds_a_private_name_or_module_inside_a_package(tmp_path):
    files = {**CLEAN, "low/other.py": "from low.core import _hidden\nfrom low.sub._deep import X\n"}
    imports = all_imports(_package(tmp_path, files), ("low", "high"))
    assert private_violations(imports, tmp_path) == [
        "low/other.py:1: low.other imports the private name _hidden of low.core",
        "low/other.py:2: low.other imports the private module low.sub._deep from outside low.sub"]


def test_checker_finds_module_level_and_function_level_cycles(tmp_path):
    files = {**CLEAN,
             "low/a.py": "from low.b import f\n",
             "low/b.py": "from low.c import g\n\ndef f():\n    return g\n",
             "low/c.py": "def g():\n    from low.a import f\n    return f\n",
             "low/d.py": "import low.e\n",
             "low/e.py": "from low import d\n"}
    imports = all_imports(_package(tmp_path, files), ("low", "high"))
    assert import_cycles(imports, module_level_only=True) == [["low.d", "low.e", "low.d"]]
    cycles = import_cycles(imports, module_level_only=False)
    assert cycles == [["low.a", "low.b", "low.c", "low.a"], ["low.d", "low.e", "low.d"]]
    assert _cycle_text(cycles[0], imports, tmp_path) == (
        "low.a -> low.b (low/a.py:1); low.b -> low.c (low/b.py:1); low.c -> low.a (low/c.py:2, in a function)")


def test_a_submodule_importing_its_own_package_init_is_a_cycle(tmp_path):
    files = {**CLEAN, "low/core.py": "from low import api\n\ndef api():\n    return 1\n"}
    imports = all_imports(_package(tmp_path, files), ("low", "high"))
    assert import_cycles(imports, module_level_only=True) == [["low", "low.core", "low"]]
