"""The repository's own documents: CITATION.cff is valid enough to cite (and agrees with pyproject.toml), every
link to an anchor of docs/specification.md lands on a heading, and the specification's parameter table holds
the presets' values."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
import yaml

from deltarod.core import params

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "docs" / "specification.md"


def _pyproject(key: str) -> str:
    m = re.search(rf'^{key}\s*=\s*"([^"]+)"', (ROOT / "pyproject.toml").read_text(encoding="utf-8"), re.M)
    assert m, f"pyproject.toml has no {key}"
    return m.group(1)


# --------------------------------------------------------------------------------------------- CITATION.cff
@pytest.fixture(scope="module")
def cff() -> dict:
    return yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))


def test_citation_has_the_required_cff_keys(cff):
    for key in ("cff-version", "message", "title", "authors"):
        assert key in cff, f"CITATION.cff lacks the required key {key!r}"
    assert cff["cff-version"] == "1.2.0"
    assert isinstance(cff["message"], str) and cff["message"].strip()
    assert cff["title"] == "deltarod"
    assert isinstance(cff["authors"], list) and cff["authors"]
    for person in cff["authors"]:  # a CFF author is a person (family-names) or an entity (name)
        assert isinstance(person, dict) and (person.get("name") or person.get("family-names")), person


def test_citation_agrees_with_pyproject(cff):
    assert str(cff["version"]) == _pyproject("version")
    assert cff["license"] == _pyproject("license")


def test_citation_references_the_paper(cff):
    refs = [r for r in cff.get("references", []) if "robotics11020036" in str(r.get("doi", ""))]
    assert len(refs) == 1, "the paper deltarod checks should be listed once under references"
    paper = refs[0]
    for key in ("type", "title", "authors"):  # required in a CFF reference
        assert paper.get(key), key
    assert [a["family-names"] for a in paper["authors"]] == ["Zhang", "Liu", "Yan", "Han", "Bi"]
    assert (paper["journal"], paper["volume"], str(paper["issue"]), paper["start"], paper["year"]) == (
        "Robotics",
        11,
        "2",
        36,
        2022,
    )


def test_license_file_matches_pyproject():
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert _pyproject("license") == "BSD-3-Clause"
    assert text.startswith("BSD 3-Clause License")
    assert "Copyright (c) 2026 the deltarod developers" in text
    assert "Neither the name of the copyright holder" in text  # the third clause


# --------------------------------------------------------------------------------------------- anchors
def slug(heading: str) -> str:
    """The anchor GitHub (and the usual Markdown slugifiers) give a heading: lower case, punctuation dropped,
    spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _anchors(path: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", path.read_text(encoding="utf-8"), flags=re.S)  # no headings in code blocks
    return [slug(m.group(1)) for m in re.finditer(r"^#{1,6}\s+(.+?)\s*$", text, re.M)]


def test_specification_anchors_are_unique():
    anchors = _anchors(SPEC)
    assert len(anchors) > 20
    dup = sorted({a for a in anchors if anchors.count(a) > 1})
    assert not dup, f"duplicate headings (their anchors would get -1 suffixes): {dup}"


def test_every_link_to_a_specification_anchor_lands():
    anchors = set(_anchors(SPEC))
    pattern = re.compile(r"specification\.md#([\w-]+)")
    local = re.compile(r"\]\(#([\w-]+)\)")
    sources = [
        ROOT / "README.md",
        *sorted((ROOT / "docs").glob("*.md")),
        *sorted((ROOT / "src").rglob("*.py")),
        *sorted((ROOT / "src").rglob("*.md")),
    ]
    bad = []
    for path in sources:
        text = path.read_text(encoding="utf-8")
        found = pattern.findall(text) + (local.findall(text) + re.findall(r"`#([\w-]+)`", text) if path == SPEC else [])
        bad += [f"{path.relative_to(ROOT)}: #{a}" for a in found if a not in anchors]
    assert not bad, "links to missing anchors of docs/specification.md:\n" + "\n".join(bad)


def test_slug():
    assert slug("Frames and sign conventions") == "frames-and-sign-conventions"
    assert slug("URDF and closures files") == "urdf-and-closures-files"


# --------------------------------------------------------------------------------------------- parameter table
def _parameter_rows() -> dict[str, list[str]]:
    text = SPEC.read_text(encoding="utf-8")
    section = text.split("\n## Parameters\n", 1)[1].split("\n### ", 1)[0]
    rows = {}
    for line in section.splitlines():
        m = re.match(r"^\|\s*`(\w+)`\s*\|", line)
        if m:
            assert m.group(1) not in rows, f"parameter {m.group(1)} listed twice"
            rows[m.group(1)] = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]
    return rows


def _value(cell: str):
    cell = cell.strip()
    if cell.startswith("["):
        return tuple(float(x) for x in cell.strip("[]").split(","))
    return float(cell)


def test_specification_parameter_table_is_the_presets():
    rows = _parameter_rows()
    assert list(rows) == list(params.UNITS), "the table lists every key once, in the library's order"
    paper, ident = params.preset("paper"), params.preset("paper-identified")
    for key, cells in rows.items():
        _, unit, meaning, v_paper, v_ident, source = cells
        assert unit == params.UNITS[key], f"{key}: unit {unit!r}, the library says {params.UNITS[key]!r}"
        assert meaning
        if key in params.OPTIONAL:  # not given in the presets: the table says so
            assert v_paper == v_ident == "—" and getattr(paper, key) is None and getattr(ident, key) is None, key
            continue
        for preset, cell in ((paper, v_paper), (ident, v_ident)):
            want, got = getattr(preset, key), _value(cell)
            if isinstance(want, tuple):
                assert got == want, f"{key}: {cell} in the table, {want} in the preset"
            else:
                assert math.isclose(got, want, rel_tol=1e-12, abs_tol=0.0), f"{key}: {cell} in the table, {want} in the preset"
    marked = tuple(k for k, cells in rows.items() if "**assumed**" in cells[-1])
    assert marked == paper.assumed == ident.assumed


def test_specification_states_the_presets_I_u():
    m = re.search(
        r"It is ([\d.]+) kg·m² for `paper` and\s+([\d.]+) kg·m² for `paper-identified`", SPEC.read_text(encoding="utf-8")
    )
    assert m, "the sentence giving both presets' I_u is gone"
    for text, name in zip(m.groups(), ("paper", "paper-identified")):
        assert abs(float(text) - params.preset(name).I_u) < 5e-7  # six decimals as printed


# --------------------------------------------------------------------------------------------- docs/index.md
def test_index_links_every_page_and_every_link_resolves():
    index = ROOT / "docs" / "index.md"
    links = re.findall(r"\]\(([^)#]+)(?:#[\w-]+)?\)", index.read_text(encoding="utf-8"))
    missing = [link for link in links if not (index.parent / link).resolve().exists()]
    assert not missing, f"docs/index.md links to files that do not exist: {missing}"
    pages = {p.name for p in (ROOT / "docs").glob("*.md")} - {"index.md"}
    unlisted = sorted(pages - {Path(link).name for link in links})
    assert not unlisted, f"docs/index.md does not list {unlisted}"


# --------------------------------------------------------------------------------------------- names in the prose
#: Backticked ``deltarod.*`` words that are file names, not Python names.
FILE_NAMES = {"deltarod.urdf"}


@pytest.mark.parametrize("page", ["specification.md", "index.md"])
def test_every_python_name_a_page_mentions_exists(page):
    from test_equations_doc import NAME, resolve  # one resolver for both pages' checks

    names = sorted(set(NAME.findall((ROOT / "docs" / page).read_text(encoding="utf-8"))) - FILE_NAMES)
    bad = []
    for name in names:
        try:
            resolve(name)
        except (ImportError, AttributeError) as exc:
            bad.append(f"{name}: {exc}")
    assert not bad, f"docs/{page} names what cannot be imported:\n" + "\n".join(bad)
    if page == "specification.md":
        assert len(names) > 30  # the regex finds them
