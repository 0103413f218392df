"""deltarod's module import graph, read from the sources (AST; nothing is imported): which module imports which,
at module level or inside a function. Used by tests/test_architecture.py (the layers) and tests/test_report.py
(the modules a report's input hash covers)."""

from __future__ import annotations

import ast
from dataclasses import dataclass, field
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "deltarod"


@dataclass(frozen=True)
class Import:
    """One import of a package module by another: where (file, line) and whether inside a function."""

    source: str
    target: str
    path: Path
    line: int
    in_function: bool


@dataclass
class Graph:
    """Every module of a package (dotted name -> file) and every import between them."""

    modules: dict[str, Path]
    imports: list[Import] = field(default_factory=list)
    #: Every import statement inside a function, of any module (the package's or not): (module, line, text).
    function_imports: list[tuple[str, int, str]] = field(default_factory=list)

    def edges(self) -> dict[str, set[str]]:
        out: dict[str, set[str]] = {m: set() for m in self.modules}
        for imp in self.imports:
            out[imp.source].add(imp.target)
        return out

    def closure(self, roots: list[str]) -> set[str]:
        """The modules ``roots`` import, directly or through others (the roots included)."""
        edges, seen, todo = self.edges(), set(), list(roots)
        while todo:
            m = todo.pop()
            if m not in seen:
                seen.add(m)
                todo += edges[m]
        return seen


def module_names(package: Path = PACKAGE) -> dict[str, Path]:
    """Dotted name -> file of every module under ``package`` (a package's ``__init__.py`` is the package)."""
    out = {}
    for path in sorted(package.rglob("*.py")):
        parts = (package.name,) + path.relative_to(package).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _in_functions(tree: ast.AST) -> set[int]:
    """ids of the import statements inside a function (or a lambda) anywhere in ``tree``."""
    inside: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            inside |= {id(n) for n in ast.walk(node) if isinstance(n, (ast.Import, ast.ImportFrom))}
    return inside


def build(package: Path = PACKAGE) -> Graph:
    """The import graph of ``package`` (default: src/deltarod)."""
    modules = module_names(package)
    graph = Graph(modules)
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        inside = _in_functions(tree)
        own_package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            in_function = id(node) in inside
            if in_function:
                graph.function_imports.append((name, node.lineno, ast.unparse(node)))
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names if a.name in modules]
            else:
                if node.level:
                    parts = own_package.split(".")
                    base = ".".join(parts[: len(parts) - (node.level - 1)])
                    origin = f"{base}.{node.module}" if node.module else base
                else:
                    origin = node.module or ""
                for a in node.names:
                    sub = f"{origin}.{a.name}"
                    if sub in modules:
                        targets.append(sub)  # a module imported from its package
                    elif origin in modules:
                        targets.append(origin)
            for target in dict.fromkeys(targets):
                graph.imports.append(Import(name, target, path, node.lineno, in_function))
    return graph


def cycles(graph: Graph) -> list[list[str]]:
    """The strongly connected components of more than one module, and modules that import themselves
    (Tarjan's algorithm, iterative)."""
    edges = {m: sorted(t) for m, t in graph.edges().items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    found: list[list[str]] = []
    counter = 0
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(edges[root]))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            for child in children:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(edges[child])))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    comp = []
                    while True:
                        m = stack.pop()
                        on_stack.discard(m)
                        comp.append(m)
                        if m == node:
                            break
                    if len(comp) > 1 or node in edges[node]:
                        found.append(sorted(comp))
    return found
