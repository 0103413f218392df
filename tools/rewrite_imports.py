#!/usr/bin/env python3
"""Rewrite deltarod's imports and dotted names by tools/module_map.txt (the flat modules -> the layers, issue 16).

    python tools/rewrite_imports.py [--map FILE] [--old-layout] [--check] [PATH ...]

PATH: files or folders (their .py and .md files, recursively); default: src, tests, benchmarks, docs, tools,
README.md. What is rewritten:

* ``from deltarod import x, y`` -> one statement per new parent (``from deltarod.models import paper_model``);
* ``from deltarod.x import a, b`` -> ``from deltarod.new.x import a``, split when a name moved to another module
  (``from deltarod.trajectories import Trajectory, resolve`` -> two statements; a renamed name keeps its local
  name: ``from deltarod.report import _slug`` -> ``from deltarod.analysis.compare import rung_slug as _slug``);
* every dotted name ``deltarod.x...`` in code, strings and Markdown (``import deltarod.x as y``, monkeypatch
  targets ``"deltarod.report.run"``, ``::: deltarod.x`` blocks, ``:func:`deltarod.x.f``` roles), and paths
  ``deltarod/x.py``;
* relative imports in the package's own files (``src/deltarod/**``): with ``--old-layout`` every relative import
  of a file is read as written for the flat layout (the file's old place is found through the map) and written
  again from its new place; without it only a relative import that does not resolve in today's tree is.

A name that moved but is used as ``module.name`` after ``from deltarod import module`` (``trajectories.resolve``)
is not rewritten (that needs another import): the tool prints where, to fix by hand. Running it twice changes
nothing the second time. ``--check`` writes nothing and exits 1 when a file would change. A file that holds the
text ``rewrite-imports: skip`` is left alone.
"""

from __future__ import annotations

import argparse
import ast
import io
import re
import sys
import tokenize
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_PATHS = ("src", "tests", "benchmarks", "docs", "tools", "README.md")
DOTTED = re.compile(r"(?<![\w.])deltarod(?:\.[A-Za-z_]\w*)+")
PATH = re.compile(r"(?<![\w.])deltarod/((?:[A-Za-z_]\w*/)*[A-Za-z_]\w*)\.py\b")
MD_FROM = re.compile(r"^(?P<indent>[ \t>]*)from (?P<mod>deltarod(?:\.[\w.]+)?) import (?P<names>[\w ,]+?)(?P<rest>[ \t]*(?:#.*)?)$",
                     re.M)
MAX_LINE = 120
#: A file that holds this text is left as it is (one that shows flat-layout names on purpose, as the tool's test).
SKIP_MARK = "rewrite-imports: " + "skip"


@dataclass
class Map:
    modules: dict[str, str] = field(default_factory=dict)  # old module -> new module
    names: dict[tuple[str, str], tuple[str, str]] = field(default_factory=dict)  # (old module, name) -> (new, name)

    @property
    def new_modules(self) -> set[str]:
        """Every module and package of the new layout the map knows (with their parent packages)."""
        out: set[str] = set()
        for mod in list(self.modules.values()) + [m for m, _ in self.names.values()]:
            parts = mod.split(".")
            out |= {".".join(parts[:k]) for k in range(2, len(parts) + 1)}
        return out

    @property
    def reverse(self) -> dict[str, str]:
        return {new: old for old, new in self.modules.items()}


def load_map(path: Path) -> Map:
    m = Map()
    for n, line in enumerate(path.read_text().splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        try:
            old, new = (s.strip() for s in line.split("->"))
        except ValueError:
            raise SystemExit(f"{path} line {n}: expected 'old -> new', got {line!r}") from None
        if ":" in old:
            (om, on), (nm, nn) = old.split(":"), new.split(":")
            m.names[(om, on)] = (nm, nn)
        else:
            m.modules[old] = new
    return m


class Rewriter:
    def __init__(self, mp: Map, old_layout: bool = False):
        self.map = mp
        self.new = mp.new_modules
        self.reverse = mp.reverse
        self.old_layout = old_layout
        self.warnings: list[str] = []

    # ------------------------------------------------------------------ dotted names
    def dotted(self, token: str) -> str:
        """``token`` (deltarod.a.b...) in the new layout; unchanged when it already names the new layout."""
        parts = token.split(".")
        old_len, new_prefix = 0, None
        for k in range(len(parts), 1, -1):
            mod = ".".join(parts[:k])
            if mod in self.map.modules:
                old_len, new_prefix = k, self.map.modules[mod]
                break
            owner, name = ".".join(parts[:k - 1]), parts[k - 1]
            if (owner, name) in self.map.names:
                nm, nn = self.map.names[(owner, name)]
                old_len, new_prefix = k, f"{nm}.{nn}"
                break
        if not old_len:
            return token
        new_len = max((k for k in range(2, len(parts) + 1) if ".".join(parts[:k]) in self.new), default=0)
        if new_len >= old_len:
            return token  # already the new layout (deltarod.cli.viz is a module now, not the old cli's viz)
        return ".".join([new_prefix] + parts[old_len:])

    def text(self, s: str) -> str:
        s = DOTTED.sub(lambda m: self.dotted(m.group(0)), s)

        def path(m: re.Match) -> str:
            mod = "deltarod." + m.group(1).replace("/", ".")
            new = self.dotted(mod)
            if new == mod or new not in self.new:
                return m.group(0)
            return new.replace(".", "/") + ".py"

        return PATH.sub(path, s)

    # ------------------------------------------------------------------ from-imports
    def target(self, module: str, name: str) -> tuple[str, str]:
        """Where ``from module import name`` (absolute, old or new layout) finds ``name`` now."""
        full = f"{module}.{name}"
        if full in self.map.modules and self.dotted(full) != full:  # a module imported from its package
            new = self.map.modules[full]
            parent, _, last = new.rpartition(".")
            return parent, last
        if (module, name) in self.map.names and self.dotted(full) != full:
            return self.map.names[(module, name)]
        return self.dotted(module), name

    def regroup(self, module: str, aliases: list[tuple[str, str | None]]) -> list[tuple[str, list[str]]]:
        groups: dict[str, list[str]] = {}
        for name, asname in aliases:
            mod, new_name = self.target(module, name)
            local = asname or (name if new_name != name else None)
            groups.setdefault(mod, []).append(new_name + (f" as {local}" if local and local != new_name else ""))
        return sorted(groups.items(), key=lambda g: _rank(g[0]))

    @staticmethod
    def statement(indent: str, module: str, names: list[str], comment: str = "") -> str:
        line = f"{indent}from {module} import {', '.join(names)}"
        if len(line) + len(comment) <= MAX_LINE or len(names) == 1:
            return line + comment
        out = [f"{indent}from {module} import (" + ("  " + comment.strip() if comment.strip() else "")]
        cur = indent + "    "
        for n in names:
            piece = n + ", "
            if len(cur) + len(piece) > MAX_LINE and cur.strip():
                out.append(cur.rstrip())
                cur = indent + "    "
            cur += piece
        out.append(cur.rstrip().rstrip(",") + ")")
        return "\n".join(out)

    # ------------------------------------------------------------------ relative imports
    def _module_of(self, path: Path) -> tuple[str, bool] | None:
        """(dotted module, is a package) of a file inside a ``deltarod`` folder, else None."""
        parts = path.resolve().with_suffix("").parts
        if "deltarod" not in parts:
            return None
        i = len(parts) - 1 - parts[::-1].index("deltarod")
        mod = list(parts[i:])
        if mod[-1] == "__init__":
            return ".".join(mod[:-1]), True
        return ".".join(mod), False

    @staticmethod
    def _exists(root: Path, module: str) -> bool:
        p = root.joinpath(*module.split("."))
        return p.with_suffix(".py").is_file() or (p / "__init__.py").is_file()

    def relative(self, path: Path, level: int, module: str | None,
                 aliases: list[tuple[str, str | None]]) -> list[tuple[str, list[str]]] | None:
        """The statements (relative module spec, names) that replace a relative import, or None to keep it."""
        me = self._module_of(path)
        if me is None:
            return None
        name, is_pkg = me
        root = path.resolve()
        for _ in range(name.count(".") + (1 if is_pkg else 0) + 1):
            root = root.parent  # the folder that holds deltarod/
        new_pkg = name if is_pkg else name.rpartition(".")[0]
        # a module of the map was a module of the flat package deltarod (none was a package); a file the map
        # does not know is new: its package is where it is
        old_pkg = self.reverse[name].rpartition(".")[0] if name in self.reverse else new_pkg
        new_base, old_base = _up(new_pkg, level), _up(old_pkg, level)
        targets = []
        for a, asname in aliases:
            here = None
            if new_base is not None and not self.old_layout:
                absolute = f"{new_base}.{module}" if module else new_base
                if module:
                    resolves = self._exists(root, absolute)
                else:
                    resolves = self._exists(root, f"{absolute}.{a}") or f"deltarod.{a}" not in self.map.modules
                if resolves:
                    here = (absolute, a)
            if here is None and old_base is not None and (self.old_layout or level == 1):
                absolute = f"{old_base}.{module}" if module else old_base
                here = self.target(absolute, a)
            if here is None:
                return None
            local = asname or (a if here[1] != a else None)
            targets.append((here[0], here[1] + (f" as {local}" if local and local != here[1] else "")))
        groups: dict[str, list[str]] = {}
        for mod, text in sorted(targets, key=lambda t: _rank(t[0])):  # stable: the names keep their order
            groups.setdefault(_relative_to(new_pkg, mod), []).append(text)
        return list(groups.items())

    # ------------------------------------------------------------------ files
    def python(self, path: Path, src: str) -> str:
        try:
            tree = ast.parse(src)
        except SyntaxError as exc:
            self.warnings.append(f"{path}: not parsed ({exc}); dotted names only")
            return self.text(src)
        self._warn_attributes(path, tree)
        lines = src.splitlines(keepends=True)
        edits = []
        for node in ast.walk(tree):
            if not isinstance(node, ast.ImportFrom):
                continue
            aliases = [(a.name, a.asname) for a in node.names]
            if node.level == 0:
                if not (node.module == "deltarod" or (node.module or "").startswith("deltarod.")):
                    continue
                groups = self.regroup(node.module, aliases)
            else:
                groups = self.relative(path, node.level, node.module, aliases)
                if groups is None:
                    continue
            spec = "." * node.level + (node.module or "")
            same = [(spec, [a + (f" as {b}" if b else "") for a, b in aliases])]
            if groups == same:
                continue
            original = "".join(lines[node.lineno - 1:node.end_lineno])
            indent = re.match(r"[ \t]*", lines[node.lineno - 1]).group(0)
            comment = _comment(original)
            new = "\n".join(self.statement(indent, mod, names, comment if i == 0 else "") for i, (mod, names) in enumerate(groups))
            edits.append((node.lineno, node.end_lineno, new + "\n"))
        for start, end, new in sorted(edits, reverse=True):
            lines[start - 1:end] = [new]
        # what is left looking like an import is in a string (code run by a test in a child process): as text
        return self.text(MD_FROM.sub(self._from_line, "".join(lines)))

    def _from_line(self, m: re.Match) -> str:
        """A one-line ``from deltarod... import ...`` found as text (Markdown, or a string in Python code)."""
        aliases = []
        for piece in m.group("names").split(","):
            bits = piece.split()
            if not bits:
                continue
            aliases.append((bits[0], bits[2] if len(bits) == 3 and bits[1] == "as" else None))
        groups = self.regroup(m.group("mod"), aliases)
        return "\n".join(f"{m.group('indent')}from {mod} import {', '.join(names)}" + (m.group("rest") if i == 0 else "")
                         for i, (mod, names) in enumerate(groups))

    def markdown(self, src: str) -> str:
        return self.text(MD_FROM.sub(self._from_line, src))

    def _warn_attributes(self, path: Path, tree: ast.AST) -> None:
        """Note each ``module.name`` whose name moved to another module (not rewritten)."""
        local: dict[str, str] = {}  # local name -> the module it is bound to
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    me = self._module_of(path)
                    if me is None or node.module:
                        continue
                    name, is_pkg = me
                    pkg = name if is_pkg else name.rpartition(".")[0]
                    if self.old_layout and name in self.reverse:
                        pkg = self.reverse[name].rpartition(".")[0]
                    base = _up(pkg, node.level)
                else:
                    base = node.module
                for a in node.names:
                    if base is not None:
                        local[a.asname or a.name] = f"{base}.{a.name}"
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.asname:
                        local[a.asname] = a.name
        moved: dict[str, list[tuple[str, str, str]]] = {}
        for (om, on), (nm, nn) in self.map.names.items():
            moved.setdefault(om, []).append((on, nm, nn))
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
                old = local.get(node.value.id, "")
                for on, nm, nn in moved.get(old, []):
                    if node.attr == on:
                        self.warnings.append(f"{path}:{node.lineno}: {node.value.id}.{on}: {old}.{on} is now {nm}.{nn} "
                                             "(not rewritten: import it from there)")

    def file(self, path: Path, check: bool) -> bool:
        src = path.read_text(encoding="utf-8")
        if SKIP_MARK in src:
            return False
        new = self.python(path, src) if path.suffix == ".py" else self.markdown(src)
        if new != src and not check:
            path.write_text(new, encoding="utf-8")
        return new != src


#: The layers in the order they may import each other (docs/architecture.md): generated statements follow it.
LAYERS = ("deltarod.core", "deltarod.robots", "deltarod.models", "deltarod.analysis", "deltarod.viz", "deltarod.reporting",
          "deltarod.cli")


def _rank(module: str) -> int:
    return next((i for i, layer in enumerate(LAYERS) if module == layer or module.startswith(layer + ".")), -1)


def _up(package: str, level: int) -> str | None:
    parts = package.split(".")
    if level - 1 >= len(parts):
        return None
    return ".".join(parts[:len(parts) - (level - 1)])


def _relative_to(package: str, target: str) -> str:
    """``target`` (absolute) as a relative module spec seen from inside ``package``."""
    p, t = package.split("."), target.split(".")
    common = 0
    while common < min(len(p), len(t)) and p[common] == t[common]:
        common += 1
    return "." * (len(p) - common + 1) + ".".join(t[common:])


def _comment(text: str) -> str:
    try:
        comments = [tok.string for tok in tokenize.generate_tokens(io.StringIO(text).readline) if tok.type == tokenize.COMMENT]
    except (tokenize.TokenError, IndentationError):
        return ""
    return ("  " + comments[0]) if comments else ""



def files_under(paths: list[Path]):
    for p in paths:
        if p.is_dir():
            for f in sorted(p.rglob("*")):
                if f.suffix in (".py", ".md") and f.is_file() and not any(part.startswith(".") for part in f.parts):
                    yield f
        elif p.is_file():
            yield p


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("paths", nargs="*", type=Path)
    ap.add_argument("--map", type=Path, default=ROOT / "tools" / "module_map.txt")
    ap.add_argument("--old-layout", action="store_true",
                    help="read every relative import of the package's files as written for the flat layout")
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 when a file would change")
    args = ap.parse_args(argv)
    paths = args.paths or [ROOT / p for p in DEFAULT_PATHS]
    rw = Rewriter(load_map(args.map), old_layout=args.old_layout)
    skip = {args.map.resolve(), Path(__file__).resolve()}  # the map and this tool name the old modules on purpose
    changed = [f for f in files_under(paths) if f.resolve() not in skip and rw.file(f, args.check)]
    for f in changed:
        print(("would rewrite " if args.check else "rewrote ") + str(f))
    for w in rw.warnings:
        print("warning: " + w, file=sys.stderr)
    return 1 if (args.check and changed) else 0


if __name__ == "__main__":
    sys.exit(main())
