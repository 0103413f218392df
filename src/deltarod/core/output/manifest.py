"""The list of the files deltarod wrote in a folder (``.deltarod-output.json``, :data:`MANIFEST`: their sizes
and SHA-256 hashes, by output set), read, checked and saved under a lock; and deltarod's temporaries, named
``.<name>.deltarod-tmp-<pid>-<random>``, made and (those of dead processes) removed."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import shutil
import tempfile
from collections.abc import Collection, Iterator
from pathlib import Path

from ..errors import DeltarodError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no lock on the manifest
    fcntl = None  # type: ignore[assignment]

MANIFEST = ".deltarod-output.json"
FORMAT = "deltarod-output/1"
OWN = "."  # the set of a directory's own output
TMP_MARK = ".deltarod-tmp-"
_TMP_RE = re.compile(r"^\.(.*)\.deltarod-tmp-(\d+)-[a-z0-9_]{8}$")  # (tempfile's 8 random characters)


class OutputConflict(DeltarodError):
    """An output would delete or overwrite a file deltarod did not write. ``beside`` is true when writing
    beside the foreign files (allowed with :func:`policy`) would resolve it; ``path`` names a foreign file."""

    def __init__(self, message: str, path: str | Path | None = None, beside: bool = False):
        super().__init__(message)
        self.path = None if path is None else str(path)
        self.beside = beside


# ------------------------------------------------------------------------------------------- temporaries
def is_temporary(name: str) -> bool:
    """Whether a file name is one of deltarod's temporaries."""
    return _TMP_RE.match(name) is not None


def temporary_of(name: str, names: Collection[str]) -> bool:
    """Whether a file name is one of deltarod's temporaries for one of the outputs ``names``."""
    m = _TMP_RE.match(name)
    return m is not None and m.group(1) in {n[:80] for n in names}


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OverflowError:
        return False
    return True


def remove_stale_temporaries(directory: str | Path, names: Collection[str] | None = None) -> list[Path]:
    """Remove the temporaries (files or directories) that deltarod processes no longer running left in
    ``directory`` (a killed run's): all of them (a cache of deltarod's own), or (a folder that may be the user's) only
    those of the outputs ``names``; return what was removed."""
    if isinstance(names, str):
        raise TypeError("names: a collection of output names, not one name")
    mine = None if names is None else {n[:80] for n in names}
    removed: list[Path] = []
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return removed
    for e in entries:
        m = _TMP_RE.match(e.name)
        if m is None or (mine is not None and m.group(1) not in mine) or _pid_alive(int(m.group(2))):
            continue
        p = Path(e.path)
        try:
            if e.is_dir(follow_symlinks=False):
                shutil.rmtree(p)
            else:
                p.unlink()
            removed.append(p)
        except FileNotFoundError:
            pass
    return removed


def _prefix(name: str) -> str:
    return f".{name[:80]}{TMP_MARK}{os.getpid()}-"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _temp_file(directory: Path, name: str) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=_prefix(name), dir=directory)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; an output file gets the usual permissions
    return Path(tmp)


def _temp_dir(directory: Path, name: str) -> Path:
    tmp = Path(tempfile.mkdtemp(prefix=_prefix(name), dir=directory))
    os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes 0700
    return tmp


def _remove(path: Path) -> None:
    with contextlib.suppress(FileNotFoundError):
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()


# --------------------------------------------------------------------------------------------- manifest
def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _entry(path: Path) -> dict:
    return {"size": path.stat().st_size, "sha256": _sha256(path)}


def _same(path: Path, entries: list[dict]) -> bool:
    """Whether the regular file ``path`` holds what one of ``entries`` records."""
    if path.is_symlink() or not path.is_file():
        return False
    size = path.stat().st_size
    wanted = [e for e in entries if isinstance(e, dict) and e.get("size") == size]
    if not wanted:
        return False
    digest = _sha256(path)
    return any(e.get("sha256") == digest for e in wanted)


def _empty_manifest() -> dict:
    return {
        "format": FORMAT,
        "about": "Files deltarod wrote in this folder, with their sizes and SHA-256: deltarod "
        "replaces or deletes only these, and only while unchanged.",
        "sets": {},
    }


def read_manifest(directory: str | Path) -> dict | None:
    """The manifest of ``directory`` (None if it has none); a manifest deltarod cannot read is an
    :class:`OutputConflict` (it cannot then tell its files from others)."""
    path = Path(directory) / MANIFEST
    if not path.exists() and not path.is_symlink():
        return None
    try:
        doc = json.loads(path.read_text())
        ok = (
            isinstance(doc, dict)
            and doc.get("format") == FORMAT
            and isinstance(doc.get("sets"), dict)
            and all(isinstance(s, dict) and isinstance(s.get("files"), dict) for s in doc["sets"].values())
        )
    except (OSError, ValueError):
        ok = False
    if not ok or path.is_symlink():
        raise OutputConflict(
            f"{path} is not deltarod's list of the files it wrote: deltarod cannot tell its own files "
            "there from others, so it writes nothing there (move that file away)",
            path,
        )
    doc.setdefault("pending", {})
    doc.setdefault("caches", [])
    return doc


def own_files(directory: str | Path) -> list[str]:
    """The files of ``directory``'s own output set (``"."``, an output directory's) that are still as deltarod wrote
    them, sorted (paths relative to it); [] for a folder that is not there or holds no output of deltarod's."""
    d = Path(directory)
    if not d.is_dir():
        return []
    doc = read_manifest(d)
    files = doc["sets"].get(OWN, {"files": {}})["files"] if doc else {}
    return sorted(rel for rel, e in files.items() if _same(d / rel, [e]))


def _save_manifest(directory: Path, doc: dict) -> None:
    doc = {k: v for k, v in doc.items() if not (k in ("pending", "caches") and not v)}
    tmp = _temp_file(directory, MANIFEST)
    try:
        tmp.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
        os.replace(tmp, directory / MANIFEST)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def _locked(directory: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``directory`` (flock on the folder itself: no lock file) while its manifest is
    read, changed and written, so that two deltarod processes writing into one folder keep both entries."""
    if fcntl is None:  # pragma: no cover - not POSIX
        yield
        return
    fd = os.open(directory, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def _recorded(doc: dict | None, rel: str) -> list[dict]:
    """Every record of ``rel`` in a manifest (any set, and the pending ones of an unfinished commit)."""
    if doc is None:
        return []
    out = [s["files"][rel] for s in doc["sets"].values() if rel in s["files"]]
    if rel in doc.get("pending", {}):
        out.append(doc["pending"][rel])
    return out
