"""The documentation site's configuration (the build itself runs in .ci/run: `mkdocs build --strict`): every
page of docs/ is in mkdocs.yml's nav, every public module has an API page, and every cross-reference role in
the docstrings names an object that exists."""

from __future__ import annotations

import ast
import importlib.util
import re
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PACKAGE = ROOT / "src" / "deltarod"


class _Loader(yaml.SafeLoader):
    """mkdocs.yml as data: its ``!!python/...`` tags (the toc slugify function) load as None."""


_Loader.add_multi_constructor("tag:yaml.org,2002:python/", lambda loader, suffix, node: None)


@pytest.fixture(scope="module")
def config() -> dict:
    return yaml.load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"), Loader=_Loader)


def _nav_files(entry) -> list[str]:
    if isinstance(entry, str):
        return [entry]
    if isinstance(entry, list):
        return [f for item in entry for f in _nav_files(item)]
    if isinstance(entry, dict):
        return [f for value in entry.values() for f in _nav_files(value)]
    raise AssertionError(f"unexpected nav entry {entry!r}")


def _pages() -> set[str]:
    """Every Markdown page the site builds: docs/**/*.md but the folders mkdocs.yml excludes (docs/_ext)."""
    return {
        p.relative_to(DOCS).as_posix()
        for p in DOCS.rglob("*.md")
        if not any(part.startswith(("_", ".")) for part in p.relative_to(DOCS).parts)
    }


def test_the_nav_lists_every_page_once_and_only_pages_that_exist(config):
    listed = _nav_files(config["nav"])
    assert len(listed) > 10
    dup = sorted({f for f in listed if listed.count(f) > 1})
    assert not dup, f"mkdocs.yml's nav lists {dup} more than once"
    missing = sorted(set(listed) - _pages())
    assert not missing, f"mkdocs.yml's nav lists pages that docs/ does not have: {missing}"
    unlisted = sorted(_pages() - set(listed))
    assert not unlisted, f"docs/ pages missing from mkdocs.yml's nav (add them where they belong): {unlisted}"
    assert listed[0] == "index.md", "the landing page comes first"


def test_the_site_is_strict_about_links_and_anchors(config):
    assert config["docs_dir"] == "docs"
    validation = config["validation"]
    for key in ("absolute_links", "unrecognized_links", "anchors"):
        assert validation[key] == "warn", f"validation.{key}: a warning is what --strict turns into an error"
    assert config["theme"]["name"] == "material"


def _public_modules() -> set[str]:
    """Every module a user may import (dotted): no part of its name starts with ``_``; a package counts when its
    ``__init__.py`` holds more than a docstring (deltarod, deltarod.viz, deltarod.cli)."""
    out = set()
    for p in PACKAGE.rglob("*.py"):
        parts = ("deltarod",) + p.relative_to(PACKAGE).with_suffix("").parts
        if parts[-1] == "__init__":
            body = ast.parse(p.read_text(encoding="utf-8")).body
            if not [n for n in body if not (isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant))]:
                continue
            parts = parts[:-1]
        if not any(part.startswith("_") for part in parts):
            out.add(".".join(parts))
    return out


def test_every_public_module_has_an_api_page():
    shown = set()
    for page in (DOCS / "api").glob("*.md"):
        shown |= set(re.findall(r"^::: (deltarod(?:\.\w+)*)\s*$", page.read_text(encoding="utf-8"), re.M))
    assert len(_public_modules()) > 40
    assert {"deltarod", "deltarod.core.errors", "deltarod.cli", "deltarod.viz"} <= _public_modules()
    missing = sorted(_public_modules() - shown)
    assert not missing, f"modules without a `::: deltarod.X` block in docs/api/*.md: {missing}"
    unknown = sorted(shown - _public_modules())
    assert not unknown, f"docs/api/*.md documents modules that do not exist: {unknown}"


# --------------------------------------------------------------------------------------------- docstrings' markup
@pytest.fixture(scope="module")
def sphinx_markup():
    """docs/_ext/sphinx_markup.py, the griffe extension the API reference loads."""
    pytest.importorskip("griffe", reason="the docs extra (pip install -e '.[docs]') is not installed")
    spec = importlib.util.spec_from_file_location("sphinx_markup", DOCS / "_ext" / "sphinx_markup.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


#: Roles may name objects of other packages; those stay code (no inventory of them is loaded offline).
EXTERNAL = ("click.", "concurrent.", "numpy.", "np.", "pinocchio.", "pin.", "mujoco.", "matplotlib.", "meshcat.")


def _roles(obj, ext, found: list) -> list:
    """Every role in the docstrings under ``obj`` (``#:`` comments included), with the docstring's owner."""
    doc = obj.docstring or (ext._comment_docstring(obj) if obj.is_attribute else None)
    if doc is not None:
        found += [(obj, m) for m in ext.ROLE.finditer(doc.value)]
    for member in obj.members.values():
        if not member.is_alias:
            _roles(member, ext, found)
    return found


def test_every_docstring_role_names_an_object_that_exists(sphinx_markup):
    import griffe

    package = griffe.load("deltarod", search_paths=[str(ROOT / "src")])
    roles = _roles(package, sphinx_markup, [])
    assert len(roles) > 100  # the regex finds them
    bad = [
        f"{obj.path}: {m.group(0)}"
        for obj, m in roles
        if not m.group(2).startswith(EXTERNAL) and sphinx_markup._target(obj, m.group(2)) is None
    ]
    assert not bad, "docstring roles that name nothing in deltarod:\n" + "\n".join(bad)


def test_the_extension_turns_sphinx_markup_into_markdown(sphinx_markup, tmp_path):
    import griffe

    pkg = tmp_path / "demo"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(
        '"""See :func:`thing`, :func:`~demo.sub.other`, :class:`click.Command` and :data:`missing`. Block::\n'
        '\n    x = 1\n\nEnd.\n"""\n\nfrom .sub import other\n\n#: The rate, in Hz.\nRATE = 1000\nUNDOCUMENTED = 2\n\n\n'
        'def thing():\n    """Doc."""\n',
        encoding="utf-8",
    )
    (pkg / "sub.py").write_text('def other():\n    """Beside :data:`demo.RATE` and :func:`other`."""\n', encoding="utf-8")
    demo = griffe.load("demo", search_paths=[str(tmp_path)], extensions=griffe.load_extensions(sphinx_markup.SphinxMarkup))

    def link(path: str, shown: str) -> str:
        return f'<autoref identifier="{path}" optional><code>{shown}</code></autoref>'

    assert demo.docstring.value == (
        f"See {link('demo.thing', 'thing')}, {link('demo.sub.other', 'other')}, "
        "`click.Command` and `missing`. Block:\n\n    x = 1\n\nEnd."
    )
    assert demo["sub.other"].docstring.value == f"Beside {link('demo.RATE', 'demo.RATE')} and {link('demo.sub.other', 'other')}."
    assert demo["RATE"].docstring.value == "The rate, in Hz."
    assert demo["UNDOCUMENTED"].docstring is None
