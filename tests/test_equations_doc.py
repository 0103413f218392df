"""docs/equations.md: every equation of the paper, (1) to (45), has exactly one row, and every function the page
names can be imported (so the map cannot silently rot when code moves)."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[1] / "docs" / "equations.md"
N_EQUATIONS = 45  # the paper numbers its equations (1) to (45)
ROW = re.compile(r"^\|\s*\((\d+)\)\s*\|")
NAME = re.compile(r"`(deltarod(?:\.\w+)+)`")


def _cells(line: str) -> list[str]:
    """The cells of a Markdown table row; an escaped pipe (``\\|``, as in `\\|P\\|`) does not split."""
    return [c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]


def _rows() -> list[tuple[int, list[str]]]:
    rows = []
    for line in DOC.read_text(encoding="utf-8").splitlines():
        m = ROW.match(line)
        if m:
            rows.append((int(m.group(1)), _cells(line)))
    return rows


def resolve(dotted: str):
    """The object a fully qualified name points to: the longest importable module prefix, then attributes."""
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        modname = ".".join(parts[:i])
        try:
            obj = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name is not None and not modname.startswith(exc.name) and not exc.name.startswith(modname):
                raise  # a real missing dependency inside the module, not "this prefix is no module"
            continue
        for attr in parts[i:]:
            obj = getattr(obj, attr)  # AttributeError names what is missing
        return obj
    raise ModuleNotFoundError(dotted)


def test_every_equation_is_listed_exactly_once():
    numbers = [n for n, _ in _rows()]
    dup = sorted({n for n in numbers if numbers.count(n) > 1})
    assert not dup, f"equations listed more than once: {dup}"
    missing = sorted(set(range(1, N_EQUATIONS + 1)) - set(numbers))
    assert not missing, f"equations missing from {DOC.name}: {missing}"
    extra = sorted(set(numbers) - set(range(1, N_EQUATIONS + 1)))
    assert not extra, f"the paper has no equations {extra}"
    assert numbers == sorted(numbers), "rows are not in the paper's order"


def test_each_row_names_functions_or_says_why_none():
    for n, cells in _rows():
        assert len(cells) == 4, f"eq. ({n}): expected 4 cells (eq., paper, implemented by, notes), got {len(cells)}"
        _, paper, impl, notes = cells
        assert paper, f"eq. ({n}): the paper's content is empty"
        if impl == "none":
            assert len(notes) >= 20, f"eq. ({n}): 'none' needs a reason in the notes"
            continue
        names = [x.strip() for x in impl.split(",")]
        for name in names:
            assert NAME.fullmatch(name), f"eq. ({n}): {name!r} is not a backticked, fully qualified deltarod name"


def _named() -> list[str]:
    return sorted(set(NAME.findall(DOC.read_text(encoding="utf-8"))))


def test_the_page_names_functions():
    # guard against a regex that silently finds nothing (the parametrized test below would then pass vacuously)
    assert len(_named()) >= 30


@pytest.mark.parametrize("name", _named())
def test_named_function_exists(name):
    try:
        obj = resolve(name)
    except (ImportError, AttributeError) as exc:
        pytest.fail(f"docs/equations.md names {name}, which cannot be imported: {exc}")
    assert callable(obj) or isinstance(obj, property), f"{name} is neither a function, a class nor a property"


def test_resolve_rejects_what_does_not_exist():
    with pytest.raises(AttributeError):
        resolve("deltarod.robots.delta_rod.rod.no_such_function")
    with pytest.raises(ModuleNotFoundError):
        resolve("deltarod_nowhere.f")
    assert resolve("deltarod.core.params.Params.I_u") is importlib.import_module("deltarod.core.params").Params.I_u
