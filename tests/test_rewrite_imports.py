"""tools/rewrite_imports.py, which moves code written for the flat layout to the layers (tools/module_map.txt):
what it rewrites, that a second run changes nothing, and that the repository holds no flat-layout name.

rewrite-imports: skip (this file shows flat-layout names on purpose)."""

from __future__ import annotations

import importlib.util
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def tool():
    spec = importlib.util.spec_from_file_location("rewrite_imports", ROOT / "tools" / "rewrite_imports.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["rewrite_imports"] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def rewriter(tool):
    return tool.Rewriter(tool.load_map(ROOT / "tools" / "module_map.txt"))


def test_the_map_names_every_module_of_the_package_once(tool):
    mp = tool.load_map(ROOT / "tools" / "module_map.txt")
    package = ROOT / "src" / "deltarod"
    for old, new in mp.modules.items():
        path = package.joinpath(*new.split(".")[1:])
        assert path.with_suffix(".py").is_file() or (path / "__init__.py").is_file(), f"{old} -> {new}: no such module"
    assert len(set(mp.modules.values())) == len(mp.modules) == 34  # the 36 flat files but __init__ and __main__
    for (old, name), (new, _new_name) in mp.names.items():
        assert old in mp.modules and new in mp.new_modules, (old, name)


def test_python_imports_and_dotted_names(rewriter, tmp_path):
    old = textwrap.dedent('''\
        """See :func:`deltarod.paper_model.terms` and deltarod.report._slug."""
        import deltarod.kinematics as K
        from deltarod import Params, identification as I, paper_model, params  # noqa: E402
        from deltarod.trajectories import Trajectory, resolve
        from deltarod.report import _slug
        from deltarod.cli_studies import study

        def f(monkeypatch):
            monkeypatch.setattr("deltarod.report.run", None)
            code = """
            from deltarod import output
            """  # code a test runs in a child process
    ''')
    new = textwrap.dedent('''\
        """See :func:`deltarod.models.paper_model.terms` and deltarod.analysis.compare.rung_slug."""
        import deltarod.robots.delta_rod.kinematics as K
        from deltarod import Params  # noqa: E402
        from deltarod.core import params
        from deltarod.models import paper_model
        from deltarod.analysis import identification as I
        from deltarod.core.trajectories import Trajectory
        from deltarod.robots.delta_rod.workspace import resolve
        from deltarod.analysis.compare import rung_slug as _slug
        from deltarod.cli.studies import study

        def f(monkeypatch):
            monkeypatch.setattr("deltarod.reporting.report.run", None)
            code = """
            from deltarod.core import output
            """  # code a test runs in a child process
    ''')
    f = tmp_path / "t.py"
    assert rewriter.python(f, old) == new
    assert rewriter.python(f, new) == new  # a second run changes nothing


def test_relative_imports_of_a_module_written_for_the_flat_layout(tool, tmp_path):
    src = tmp_path / "src" / "deltarod" / "reporting"
    src.mkdir(parents=True)
    (src / "__init__.py").touch()
    (src.parent / "__init__.py").touch()
    f = src / "report.py"  # deltarod.report, now deltarod.reporting.report
    old = "from . import compare, files, plots\nfrom .params import Params\n\n\ndef g():\n    from . import __version__\n"
    rw = tool.Rewriter(tool.load_map(ROOT / "tools" / "module_map.txt"), old_layout=True)
    assert rw.python(f, old) == (
        "from ..core import files\nfrom ..analysis import compare\nfrom . import plots\n"
        "from ..core.params import Params\n\n\ndef g():\n    from .. import __version__\n"
    )


def test_markdown_and_the_names_that_stay(rewriter):
    old = "::: deltarod.cli_options\n\n```python\nfrom deltarod import kinematics, reference\n```\nsee `src/deltarod/rod.py`\n"
    new = (
        "::: deltarod.cli.options\n\n```python\nfrom deltarod.robots.delta_rod import kinematics\n"
        "from deltarod.models import reference\n```\nsee `src/deltarod/robots/delta_rod/rod.py`\n"
    )
    assert rewriter.markdown(old) == new
    for kept in ("deltarod.cli.viz", "deltarod.cli.main", "deltarod.viz.frame_indices", "deltarod.core.params"):
        assert rewriter.dotted(kept) == kept  # already the layers' names (deltarod.cli.viz is a module now)


def test_the_repository_holds_no_flat_layout_name(tool, capsys):
    assert tool.main(["--check"]) == 0, capsys.readouterr().out
