"""The package's layers (docs/architecture.md), read from the sources' import statements (AST; nothing is imported):
imports point one way only, from cli down to core; no module imports itself through others; no import is made
inside a function (an optional dependency is imported through deltarod.core.optional, which says how to install
it). The checker is run on small packages made to break each rule, so that it is seen to fail."""

from __future__ import annotations

import ast
import re
import textwrap
from pathlib import Path

import pytest

import import_graph
from deltarod.core import optional

ROOT = Path(__file__).resolve().parents[1]

#: The layers, lowest first, and the rank of each: a module may import its own layer and the layers of a lower
#: rank. analysis, viz and export (the models as C for a controller) share a rank and may not import each other;
#: reporting may import viz (a report embeds the animation of its run).
LAYERS = {"core": 0, "robots": 1, "models": 2, "analysis": 3, "viz": 3, "export": 3, "reporting": 4, "cli": 5}
#: Top-level modules that are the public face of a layer: ``deltarod.robot`` (``load(path)``: a loaded robot's exact
#: reference) belongs to the models layer.
FACADES = {"robot": "models"}
#: The robot package every robot may build on (the description of any closed-loop robot and its loaders).
SHARED_ROBOT = "generic"


def layer(module: str) -> str:
    """The layer of a dotted module name: its package under deltarod; the package itself (its public names) is core,
    ``deltarod.__main__`` is the command line."""
    parts = module.split(".")
    if len(parts) == 1:
        return "core"
    if parts[1] == "__main__":
        return "cli"
    return FACADES.get(parts[1], parts[1])


def robot(module: str) -> str | None:
    """The robot package of a module of the robots layer (``delta_rod``), else None."""
    parts = module.split(".")
    return parts[2] if len(parts) > 2 and parts[1] == "robots" else None


def violations(graph: import_graph.Graph) -> list[str]:
    """Every import against the layers: upwards, between the layers of rank 3, or from one robot to another (but
    to the shared :data:`SHARED_ROBOT`)."""
    bad = []
    for imp in graph.imports:
        a, b = layer(imp.source), layer(imp.target)
        if a not in LAYERS or b not in LAYERS:
            bad.append(f"{imp.path.name}:{imp.line}: {imp.source} or {imp.target} is in no layer")
        elif a != b and LAYERS[b] >= LAYERS[a]:
            bad.append(f"{imp.path}:{imp.line}: {imp.source} ({a}) imports {imp.target} ({b})")
        elif a == b == "robots" and robot(imp.source) and robot(imp.target) not in (None, SHARED_ROBOT, robot(imp.source)):
            bad.append(f"{imp.path}:{imp.line}: robot {robot(imp.source)} imports robot {robot(imp.target)}")
    return bad


@pytest.fixture(scope="module")
def graph() -> import_graph.Graph:
    return import_graph.build()


def test_the_graph_sees_every_module_and_its_imports(graph):
    """The reader finds the package: every layer, the imports of a module as written (a relative import of a
    module from its package, one from a module, an absolute one)."""
    assert {layer(m) for m in graph.modules} == set(LAYERS)
    assert len(graph.modules) > 45 and len(graph.imports) > 200
    edges = graph.edges()
    assert {"deltarod.analysis.compare", "deltarod.models.paper_model", "deltarod.core.files", "deltarod.viz"} <= edges[
        "deltarod.reporting.report"
    ]
    assert "deltarod.core.trajectories" in edges["deltarod.core.files"]
    assert "deltarod.cli" in edges["deltarod.__main__"]


def test_imports_point_one_way_only(graph):
    bad = violations(graph)
    assert not bad, "imports against the layers (docs/architecture.md):\n" + "\n".join(bad)


def test_no_module_imports_itself_through_others(graph):
    found = import_graph.cycles(graph)
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


def test_no_import_inside_a_function(graph):
    """A function-level import hides a dependency (often one against the layers). The optional dependencies are
    imported by :func:`deltarod.core.optional.require` and :func:`~deltarod.core.optional.available`."""
    assert not graph.function_imports, "imports inside functions:\n" + "\n".join(
        f"{m}:{line}: {text}" for m, line, text in graph.function_imports
    )


def _calls(tree: ast.AST) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)]


#: The calls that import code by name (a module's name, a file, an entry point).
BY_NAME = ("import_module", "__import__", "spec_from_file_location", "exec_module", "entry_points")


def test_optional_dependencies_only_through_the_helper(graph):
    """Only deltarod.core.optional imports by name (importlib), the CLI group its own command modules on first
    use (deltarod.cli.load_command: they are tested by tests/test_cli_lazy.py), and the models' registry the
    plug-in models a user names (``--model module:function``, deltarod.models.registry.from_reference: tested by
    tests/test_plugins.py); each optional module asked for is one it knows, and each extra its install hint names is
    an extra of pyproject.toml."""
    asked = set()
    for name, path in graph.modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for call in _calls(tree):
            f = call.func
            fname = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
            lazy_cli = name == "deltarod.cli" and fname == "import_module"  # the group's lazy loader of its commands
            plugin = name == "deltarod.models.registry"  # entry points, module:function and file.py:function models
            if (
                fname in BY_NAME
                and not (fname == "import_module" and name == "deltarod.core.optional")
                and not (lazy_cli or plugin)
            ):
                pytest.fail(f"{path}:{call.lineno}: {ast.unparse(call)}: import optional modules with deltarod.core.optional")
            if (
                isinstance(f, ast.Attribute)
                and isinstance(f.value, ast.Name)
                and f.value.id == "optional"
                and fname in ("require", "available", "install_hint")
            ):
                arg = call.args[0] if call.args else None
                assert isinstance(arg, ast.Constant) and isinstance(arg.value, str), f"{path}:{call.lineno}: a literal name"
                asked.add(arg.value)
    assert asked == {"mujoco", "dask.distributed", "pyarrow", "pyarrow.parquet", "pyarrow.csv", "pandas", "psutil", "casadi"}
    assert asked <= set(optional.INSTALL)
    extras = _extras()
    for module, pip in optional.INSTALL.items():
        m = re.fullmatch(r"'deltarod\[(\w+)\]'", pip)
        assert m is None or m.group(1) in extras, f"{module}: no extra {pip} in pyproject.toml"


def _extras() -> set[str]:
    text = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    section = text.split("[project.optional-dependencies]", 1)[1].split("\n[", 1)[0]
    return set(re.findall(r"^(\w+)\s*=", section, re.M))


def test_a_missing_optional_dependency_says_how_to_install_it(monkeypatch):
    import sys

    from deltarod.core.errors import DeltarodError

    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)  # import pyarrow.parquet now raises ImportError
    assert optional.available("pyarrow.parquet") is None
    with pytest.raises(
        DeltarodError,
        match=r"^reading a table needs the pyarrow package, which is not installed .*; "
        r"install it with: pip install 'deltarod\[parquet\]'$",
    ):
        optional.require("pyarrow.parquet", "reading a table")
    with pytest.raises(KeyError):
        optional.available("numpy")  # not an optional dependency: imported at the top of a module


# ------------------------------------------------------------------------------------- the checker can fail
def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    root = tmp_path / "deltarod"
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(textwrap.dedent(text))
    for d in [root, *[p for p in root.rglob("*") if p.is_dir()]]:
        (d / "__init__.py").touch()
    return root


def test_the_checker_finds_an_upward_import_a_cycle_and_a_function_level_import(tmp_path):
    root = _package(
        tmp_path,
        {
            "core/a.py": "from ..models import m\n",  # core imports models: upwards
            "models/m.py": "from ..core import b\n",
            "core/b.py": "from . import c\n",  # b -> c -> b: a cycle
            "core/c.py": "def f():\n    from . import b\n    return b\n",  # and inside a function
            "analysis/x.py": "import deltarod.viz.v\n",  # analysis and viz share a rank
            "viz/v.py": "",
            "robots/one/k.py": "from ..two import k\n",  # one robot imports another
            "robots/two/k.py": "",
        },
    )
    g = import_graph.build(root)
    bad = violations(g)
    assert any("deltarod.core.a (core) imports deltarod.models.m (models)" in b for b in bad), bad
    assert any("deltarod.analysis.x (analysis) imports deltarod.viz.v (viz)" in b for b in bad), bad
    assert any("robot one imports robot two" in b for b in bad), bad
    assert len(bad) == 3, bad
    assert import_graph.cycles(g) == [["deltarod.core.b", "deltarod.core.c"]]
    assert g.function_imports == [("deltarod.core.c", 2, "from . import b")]


def test_the_checker_passes_a_package_that_keeps_the_rules(tmp_path):
    root = _package(
        tmp_path,
        {
            "core/a.py": "import math\n",
            "robots/one/k.py": "from ...core import a\nfrom . import j\n",
            "robots/one/j.py": "from ...core.a import math\n",
            "reporting/r.py": "from .. import viz\nfrom ..analysis import x\nfrom ..robots.one import k\n",
            "analysis/x.py": "from ..models import m\n",
            "models/m.py": "",
            "cli/c.py": "from ..reporting import r\n",
        },
    )
    g = import_graph.build(root)
    assert violations(g) == [] and import_graph.cycles(g) == [] and g.function_imports == []
    assert {(i.source, i.target) for i in g.imports} == {
        ("deltarod.robots.one.k", "deltarod.core.a"),
        ("deltarod.robots.one.k", "deltarod.robots.one.j"),
        ("deltarod.robots.one.j", "deltarod.core.a"),
        ("deltarod.reporting.r", "deltarod"),  # a name of the package
        ("deltarod.reporting.r", "deltarod.analysis.x"),
        ("deltarod.reporting.r", "deltarod.robots.one.k"),
        ("deltarod.analysis.x", "deltarod.models.m"),
        ("deltarod.cli.c", "deltarod.reporting.r"),
    }
