"""A griffe extension for the API reference (mkdocs.yml loads it): the sources follow Sphinx's conventions,
which Markdown would print as they are or drop.

- An attribute documented by ``#:`` comment lines just above it gets them as its docstring.
- ``text::`` before a literal block reads ``text:``.
- Each cross-reference role (``:func:`measure```, ``:class:`~deltarod.core.params.Params```) becomes a link to the
  object it names when that object is in the package (resolved from the docstring owner's scope, as Sphinx
  does: members, then the enclosing class and module, then imports), and plain code otherwise
  (``:class:`click.Command``` and names that resolve nowhere). The links are autorefs' optional references:
  one to an object the site does not render (private, no docstring) is code, not an error.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

#: reST's literal-block marker as Sphinx prints it: ``text::`` shows as ``text:``, ``text ::`` as ``text`` and a
#: ``::`` line vanishes (the indented block after it is code in Markdown as well).
LITERAL = ((re.compile(r"(?m)^[ \t]*::[ \t]*$"), ""), (re.compile(r"(?m)[ \t]+::[ \t]*$"), ""),
           (re.compile(r"(?m)::[ \t]*$"), ":"))


def _literal_markers(text: str) -> str:
    for pattern, replacement in LITERAL:
        text = pattern.sub(replacement, text)
    return text


ROLE = re.compile(r":(?:py:)?(?:mod|func|class|meth|attr|data|exc|obj|const):`(~?)([\w.]+)`")


def _lookup(obj: griffe.Object, path: str) -> griffe.Object | None:
    """The object at ``path`` in ``obj``'s package (through aliases), or None."""
    root = obj.package
    try:
        found = root if path == root.path else root.get_member(path.removeprefix(root.path + "."))
        return found.final_target if found.is_alias else found
    except (KeyError, ValueError, griffe.AliasResolutionError, griffe.CyclicAliasError):
        return None


def _target(obj: griffe.Object, name: str) -> str | None:
    """The full path of ``name`` as seen from ``obj``'s docstring, or None when it is not in the package."""
    head, _, rest = name.partition(".")
    candidates = []
    if head == obj.package.name:
        candidates.append(name)
    else:
        try:
            base = obj.resolve(head)
            candidates.append(base + ("." + rest if rest else ""))
        except griffe.NameResolutionError:
            pass
        candidates.append(f"{obj.module.path}.{name}")
    for path in candidates:
        if path.startswith(obj.package.path + ".") and (found := _lookup(obj, path)) is not None:
            return found.path
    return None


def _comment_docstring(obj: griffe.Object) -> griffe.Docstring | None:
    """The ``#:`` lines right above an attribute's first line, as its docstring."""
    try:
        lines = obj.lines_collection[obj.filepath]
    except KeyError:
        return None
    found: list[str] = []
    i = (obj.lineno or 0) - 2  # the line above, 0-based
    while i >= 0 and lines[i].strip().startswith("#:"):
        found.insert(0, lines[i].strip()[2:].strip())
        i -= 1
    if not found:
        return None
    module_doc = obj.module.docstring
    return griffe.Docstring("\n".join(found), lineno=i + 2, parent=obj,
                            parser=module_doc.parser if module_doc else None,
                            parser_options=module_doc.parser_options if module_doc else None)


class SphinxMarkup(griffe.Extension):
    """Gives ``#:``-documented attributes their docstrings, then rewrites every docstring's reST markup."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        self._walk(pkg, set())

    def _walk(self, obj: griffe.Object, seen: set[str]) -> None:
        if obj.path in seen:
            return
        seen.add(obj.path)
        if obj.is_attribute and obj.docstring is None:
            obj.docstring = _comment_docstring(obj)
        if obj.docstring is not None:
            text = _literal_markers(obj.docstring.value)
            obj.docstring.value = ROLE.sub(lambda m: self._replace(obj, m), text)
        for member in obj.members.values():
            if not member.is_alias:
                self._walk(member, seen)

    @staticmethod
    def _replace(obj: griffe.Object, m: re.Match) -> str:
        tilde, name = m.groups()
        shown = name.rsplit(".", 1)[-1] if tilde else name
        path = _target(obj, name)
        if path is None:
            return f"`{shown}`"
        return f'<autoref identifier="{path}" optional><code>{shown}</code></autoref>'
