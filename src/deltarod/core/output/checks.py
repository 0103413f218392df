"""Whether an output may be written where it is asked, checked before any work: the output :class:`Policy` (writing
beside foreign files, the command recorded), what an existing folder holds (deltarod's files, others' files), and
the refusals (:class:`~deltarod.core.output.manifest.OutputConflict`)."""

from __future__ import annotations

import contextlib
import contextvars
import os
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import DeltarodError
from .manifest import (
    MANIFEST,
    OWN,
    OutputConflict,
    _entry,
    _recorded,
    _same,
    own_files,
    read_manifest,
    remove_stale_temporaries,
    temporary_of,
)


# ----------------------------------------------------------------------------------------------- policy
@dataclass(frozen=True)
class Policy:
    """How outputs are written in a block: ``into_existing`` allows an output directory that holds foreign
    files (they are left untouched); ``command`` is recorded in the manifest."""

    into_existing: bool = False
    command: str = ""


_policy: contextvars.ContextVar[Policy] = contextvars.ContextVar("deltarod_output_policy", default=Policy())


@contextlib.contextmanager
def policy(into_existing: bool | None = None, command: str | None = None) -> Iterator[Policy]:
    """Set the output :class:`Policy` for the block (unset arguments keep the current value)."""
    old = _policy.get()
    new = Policy(old.into_existing if into_existing is None else bool(into_existing), old.command if command is None else command)
    token = _policy.set(new)
    try:
        yield new
    finally:
        _policy.reset(token)


# ----------------------------------------------------------------------------------------------- checks
def _path(path: str | Path, what: str) -> Path:
    if isinstance(path, str) and not path.strip():
        raise DeltarodError(f"the output {what} path is empty: give a {what} name (. for the current folder)")
    return Path(path)


def _creatable(path: Path) -> None:
    """Refuse up front a path whose nearest existing ancestor is not a writable directory."""
    anc = Path(os.path.abspath(path))
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir():
        raise DeltarodError(f"cannot write {path}: {anc} is a file, not a folder")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise DeltarodError(f"cannot write {path}: the folder {anc} is not writable")


def _mkdirs(directory: Path, created: list[Path]) -> None:
    """``mkdir -p``, recording (outermost first) the directories it made."""
    missing = []
    d = Path(os.path.abspath(directory))
    while not d.exists():
        missing.append(d)
        d = d.parent
    for d in reversed(missing):
        try:
            d.mkdir()
        except FileExistsError:
            continue
        except OSError as exc:
            raise DeltarodError(f"cannot create the folder {d}: {exc.strerror}") from None
        created.append(d)


def _unmake(created: list[Path]) -> None:
    for d in reversed(created):
        with contextlib.suppress(OSError):
            d.rmdir()


def _foreign_message(shown: Path, foreign: list[str], changed: set[str], listed: bool) -> str:
    first = foreign[0]
    more = f" and {len(foreign) - 1} more" if len(foreign) > 1 else ""
    why = (
        "changed since deltarod wrote it"
        if first in changed
        else "not written by deltarod" + ("" if listed else f", as the folder has no {MANIFEST}")
    )
    return (
        f"refusing to write into {shown}: it holds files deltarod did not write ({shown / first}: {why}{more}); "
        "choose another folder"
    )


@dataclass
class _DirScan:
    """What an existing directory holds, seen by an output that replaces its set ``"."``."""

    manifest: dict | None
    own: dict[str, dict] = field(default_factory=dict)  # files of set "." as recorded, still unchanged
    kept: list[str] = field(default_factory=list)  # deltarod's files of other outputs, caches
    foreign: list[str] = field(default_factory=list)  # files (and empty folders, links) deltarod did not write
    changed: set[str] = field(default_factory=set)  # foreign files that are listed but were changed


def _temp_names(d: Path) -> tuple[str, str]:
    """The names an output folder's temporaries are made with (:mod:`~deltarod.core.output.commit`): the folder being
    built, and its earlier output while it is swapped out."""
    name = Path(os.path.abspath(d)).name or "out"
    return name, name + "-old"


def _scan_dir(d: Path) -> _DirScan:
    """Classify every entry under the existing directory ``d`` (removing stale temporaries on the way)."""
    doc = read_manifest(d)
    scan = _DirScan(doc)
    caches = set(doc.get("caches", [])) if doc else set()
    own_records = doc["sets"].get(OWN, {"files": {}})["files"] if doc else {}
    pending = doc.get("pending", {}) if doc else {}
    sub_manifests: dict[str, dict | None] = {"": doc}

    def walk(rel_dir: str) -> bool:
        """Classify the entries of ``d/rel_dir``; return whether it holds anything of deltarod's."""
        here = d / rel_dir if rel_dir else d
        # deltarod's temporaries there: the folder's own (built inside it, :func:`_temp_names`) and its lists'
        ours = (MANIFEST,) if rel_dir else (*_temp_names(d), MANIFEST)
        remove_stale_temporaries(here, ours)
        if rel_dir and rel_dir not in sub_manifests:
            sub_manifests[rel_dir] = read_manifest(here)
        sub = sub_manifests[rel_dir] if rel_dir else None
        anything = False
        for e in sorted(os.scandir(here), key=lambda e: e.name):
            rel = f"{rel_dir}/{e.name}" if rel_dir else e.name
            if temporary_of(e.name, ours):  # (a file named like another's temporary is classified as any other)
                anything = True
                continue
            if e.name == MANIFEST:
                anything = True
                continue
            if not rel_dir and e.name in caches and e.is_dir(follow_symlinks=False):
                scan.kept.append(rel)
                anything = True
                continue
            if e.is_dir(follow_symlinks=False):
                if walk(rel):
                    anything = True
                else:
                    scan.foreign.append(rel + "/")
                continue
            p = Path(e.path)
            records = ([own_records[rel]] if rel in own_records else []) + ([pending[rel]] if rel in pending else [])
            if records and _same(p, records):
                scan.own[rel] = _entry(p) if rel not in own_records else own_records[rel]
                anything = True
                continue
            others = [s["files"][rel] for k, s in doc["sets"].items() if k != OWN and rel in s["files"]] if doc else []
            if sub is not None:
                others += _recorded(sub, e.name)
            if others and _same(p, others):
                scan.kept.append(rel)
                anything = True
                continue
            scan.foreign.append(rel)
            if records or others:
                scan.changed.add(rel)
        return anything

    walk("")
    return scan


def check_dir(path: str | Path, names: Sequence[str] = ()) -> None:
    """Refuse now (before any work) an output directory deltarod could not write: see :func:`atomic_dir`; and,
    given the output's file ``names`` (relative POSIX paths), one of them that is a file deltarod may not replace
    there (a user's, kept by ``--into-existing``), as the commit would after the work."""
    d = _path(path, "folder")
    scan = _check_dir(d)
    _refuse_names(d, scan, names)


def _refuse_names(final: Path, scan: _DirScan | None, names: Iterable[str]) -> None:
    """Refuse an output file of ``names`` in the folder ``final`` (scanned: ``scan``) that would replace a file
    deltarod did not write, or another output's, or whose folder is a file in the way."""
    if scan is None:
        return
    own, kept_other = scan.own, set(scan.kept)
    for rel in names:
        parts = rel.split("/")
        for k in range(1, len(parts)):
            p = final.joinpath(*parts[:k])
            if (p.exists() or p.is_symlink()) and not (p.is_dir() and not p.is_symlink()):
                raise OutputConflict(f"refusing to write {final / rel}: {p} is in the way and deltarod did not write it", p)
        target = final / rel
        if (target.exists() or target.is_symlink()) and rel not in own:
            if rel in kept_other and _in_own_manifest(scan.manifest, rel):
                continue  # a file deltarod wrote as an output of its own, in this folder: now part of this set
            why = (
                "it is part of another deltarod output (listed in its own folder)"
                if rel in kept_other
                else "deltarod did not write it (or it was changed since)"
            )
            raise OutputConflict(f"refusing to overwrite {target}: {why}; move it away or choose another folder", target)


def _in_own_manifest(doc: dict | None, rel: str) -> bool:
    return doc is not None and any(k != OWN and rel in s["files"] for k, s in doc["sets"].items())


def _check_dir(d: Path) -> _DirScan | None:
    if d.is_symlink() and not d.exists():
        raise OutputConflict(f"refusing to write into {d}: it is a broken link", d)
    if d.exists() and not d.is_dir():
        raise OutputConflict(f"refusing to write the folder {d}: a file of that name exists", d)
    if not d.exists():
        _creatable(d)
        remove_stale_temporaries(Path(os.path.abspath(d)).parent, _temp_names(d))
        return None
    if not os.access(d, os.W_OK | os.X_OK):
        raise DeltarodError(f"cannot write into {d}: the folder is not writable")
    remove_stale_temporaries(Path(os.path.abspath(d)).parent, _temp_names(d))
    scan = _scan_dir(d)
    if scan.foreign and not _policy.get().into_existing:
        raise OutputConflict(
            _foreign_message(d, scan.foreign, scan.changed, scan.manifest is not None), d / scan.foreign[0], beside=True
        )
    return scan


def check_inputs(output_path: str | Path, folder: bool, inputs: Sequence[tuple[str, str | Path]]) -> None:
    """Refuse an output that would replace one of the command's own inputs (``(option, path)`` each), though
    deltarod wrote it: an output file that is an input, or an output folder whose earlier output set, which this one
    replaces, holds an input."""
    out = Path(os.path.realpath(output_path))
    for option, given in inputs:
        f = Path(os.path.realpath(given))
        if not folder and f == out:
            raise OutputConflict(
                f"refusing to write {output_path}: it is the input {option} {given}; choose another file name", output_path
            )
        if folder and out.is_dir() and f.is_relative_to(out):
            if f.relative_to(out).as_posix() in own_files(out):
                raise OutputConflict(
                    f"refusing to write into {output_path}: its earlier output, which this run replaces, holds the input "
                    f"{option} {given}; choose another folder or move the input out",
                    output_path,
                )


def check_file(path: str | Path) -> None:
    """Refuse now (before any work) an output file deltarod could not write: see :func:`atomic_path`."""
    _check_file(_path(path, "file"))


def _check_file(f: Path) -> dict | None:
    """The manifest of ``f``'s directory (None if none) after checking that ``f`` may be written."""
    parent = f.parent
    if f.is_dir():
        raise OutputConflict(f"refusing to write the file {f}: a folder of that name exists", f)
    if not parent.exists():
        _creatable(f)
        return None
    if not parent.is_dir():
        raise DeltarodError(f"cannot write {f}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise DeltarodError(f"cannot write {f}: the folder {parent} is not writable")
    remove_stale_temporaries(parent, (f.name,))  # (only this file's: the folder is the user's)
    doc = read_manifest(parent)
    if f.exists() or f.is_symlink():
        records = _recorded(doc, f.name)
        if not _same(f, records):
            why = "was changed since deltarod wrote it" if records else "was not written by deltarod"
            raise OutputConflict(f"refusing to overwrite {f}: it {why}; move it away or choose another file name", f)
    return doc
