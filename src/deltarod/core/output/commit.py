"""Outputs written whole or not at all: an output file through a temporary beside it, an output folder built
in a temporary folder and put in place (renamed in, swapped in, or moved in file by file with the manifest updated
before and after), several outputs as one set, and a study's cache written as it goes."""

from __future__ import annotations

import contextlib
import contextvars
import ctypes
import errno
import os
import shutil
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

from ..errors import DeltarodError
from ..signals import deferred
from .checks import _check_dir, _check_file, _mkdirs, _path, _policy, _refuse_names, _temp_names, _unmake
from .manifest import (
    MANIFEST,
    OWN,
    OutputConflict,
    _empty_manifest,
    _entry,
    _locked,
    _save_manifest,
    _temp_dir,
    _temp_file,
    read_manifest,
)

_building: contextvars.ContextVar[tuple[str, ...]] = contextvars.ContextVar("deltarod_output_building", default=())
_current_set: contextvars.ContextVar[_Set | None] = contextvars.ContextVar("deltarod_output_set", default=None)


# ----------------------------------------------------------------------------------------------- commits
def _inside_building(path: Path) -> bool:
    """Whether ``path`` is inside a temporary directory an output is being built in (writes there are final)."""
    p = os.path.abspath(path)
    return any(p == b or p.startswith(b + os.sep) for b in _building.get())


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one atomic step (Linux renameat2 RENAME_EXCHANGE); False where not supported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    at_fdcwd, rename_exchange = -100, 2
    if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _files_under(root: Path) -> list[str]:
    out = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames.sort()
        rel = os.path.relpath(dirpath, root)
        out += sorted(n if rel == "." else f"{rel}/{n}".replace(os.sep, "/") for n in filenames)
    return out


def _dirs_under(root: Path) -> list[str]:
    out = []
    for dirpath, dirnames, _ in os.walk(root):
        rel = os.path.relpath(dirpath, root)
        out += [n if rel == "." else f"{rel}/{n}".replace(os.sep, "/") for n in dirnames]
    return sorted(out)


class _Target:
    """One output being written: prepared (a temporary), then checked, then committed."""

    final: Path
    created: list[Path]

    def check(self) -> None: ...
    def commit(self) -> None: ...
    def abort(self) -> None: ...


class _FileTarget(_Target):
    def __init__(self, final: Path):
        self.final = final
        _check_file(final)  # refused before the block runs
        self.created = []
        _mkdirs(final.parent, self.created)
        try:
            self.tmp = _temp_file(final.parent, final.name)
        except OSError as exc:
            _unmake(self.created)
            raise DeltarodError(f"cannot write {final}: {exc.strerror}") from None

    def check(self) -> None:
        _check_file(self.final)
        self.entry = _entry(self.tmp)

    def commit(self) -> None:
        with _locked(self.final.parent):
            self._commit()

    def _commit(self) -> None:
        f, name = self.final, self.final.name
        doc = read_manifest(f.parent) or _empty_manifest()  # as it is now: another output may have changed it
        doc.setdefault("pending", {})
        old = _entry(f) if f.exists() else None
        for key, s in list(doc["sets"].items()):
            if name in s["files"]:
                del s["files"][name]
                if not s["files"]:
                    del doc["sets"][key]
        doc["sets"][name] = {"command": _policy.get().command, "files": {name: self.entry}}
        if old is not None:
            doc["pending"][name] = old
        _save_manifest(f.parent, doc)
        os.replace(self.tmp, f)
        doc["pending"].pop(name, None)
        _save_manifest(f.parent, doc)

    def abort(self) -> None:
        self.tmp.unlink(missing_ok=True)
        _unmake(self.created)


class _DirTarget(_Target):
    def __init__(self, final: Path, keep: tuple[str, ...] = ()):
        self.final = final
        self.keep = keep
        self.created = []
        _check_dir(final)  # refused before the block runs
        parent = Path(os.path.abspath(final)).parent
        name = _temp_names(final)[0]
        # inside the folder itself where it cannot be swapped (the current folder, a mount point, a link)
        inside = final.exists() and (final.is_symlink() or os.path.ismount(final) or _contains_cwd(final))
        if not final.exists():
            _mkdirs(parent, self.created)
        try:
            try:
                self.tmp = _temp_dir(final if inside else parent, name)
            except PermissionError:
                if not final.exists():
                    raise
                self.tmp = _temp_dir(final, name)
        except OSError as exc:
            _unmake(self.created)
            raise DeltarodError(f"cannot write into {final}: {exc.strerror}") from None
        self.inside = self.tmp.parent != parent

    def check(self) -> None:
        for rel in reversed(_dirs_under(self.tmp)):  # an empty folder is nobody's file: none is put in place
            with contextlib.suppress(OSError):
                (self.tmp / rel).rmdir()
        self.scan = _check_dir(self.final)
        self.new = {rel: _entry(self.tmp / rel) for rel in _files_under(self.tmp) if rel != MANIFEST}
        _refuse_names(self.final, self.scan, self.new)

    def commit(self) -> None:
        d, cmd = self.final, _policy.get().command
        scan = self.scan
        caches = list(scan.manifest.get("caches", [])) if scan is not None and scan.manifest else []
        caches = sorted(set(caches) | set(self.keep))
        if scan is None:  # a new folder: rename it in
            doc = _empty_manifest()
            doc["sets"][OWN] = {"command": cmd, "files": self.new}
            doc["caches"] = caches
            _save_manifest(self.tmp, doc)
            os.rename(self.tmp, d)
            return
        swappable = not self.inside and not scan.kept and not scan.foreign and not (scan.manifest or {}).get("caches")
        if swappable:
            doc = _empty_manifest()
            doc["sets"][OWN] = {"command": cmd, "files": self.new}
            _save_manifest(self.tmp, doc)
            if _exchange(self.tmp, d):
                shutil.rmtree(self.tmp)  # now the earlier output
                return
            old = _temp_dir(self.tmp.parent, _temp_names(d)[1])
            os.replace(d, old / "x")
            try:
                os.replace(self.tmp, d)
            except BaseException:
                os.replace(old / "x", d)
                raise
            shutil.rmtree(old)
            return
        with _locked(d):
            self._commit_in_place(cmd, caches)

    def _commit_in_place(self, cmd: str, caches: list[str]) -> None:
        """List old and new, move the new files in, delete the old ones, then list the new only."""
        d, scan = self.final, self.scan
        assert scan is not None, "the folder is scanned before it is committed"
        doc = read_manifest(d) or _empty_manifest()
        doc.setdefault("pending", {})
        (self.tmp / MANIFEST).unlink(missing_ok=True)
        for rel in self.new:
            for key, s in list(doc["sets"].items()):
                if key != OWN and rel in s["files"]:
                    doc["pending"][rel] = s["files"].pop(rel)
                    if not s["files"]:
                        del doc["sets"][key]
        doc["pending"].update({rel: e for rel, e in scan.own.items()})
        doc["sets"][OWN] = {"command": cmd, "files": self.new}
        doc["caches"] = caches
        _save_manifest(d, doc)
        for rel in self.new:
            (d / rel).parent.mkdir(parents=True, exist_ok=True)
            os.replace(self.tmp / rel, d / rel)
        for rel in sorted(set(scan.own) - set(self.new)):
            (d / rel).unlink(missing_ok=True)
            parent = (d / rel).parent
            while parent != d and parent.is_dir() and not any(parent.iterdir()):
                parent.rmdir()
                parent = parent.parent
        doc["pending"] = {}
        _save_manifest(d, doc)
        shutil.rmtree(self.tmp)

    def abort(self) -> None:
        shutil.rmtree(self.tmp, ignore_errors=True)
        _unmake(self.created)


def _contains_cwd(d: Path) -> bool:
    try:
        cwd, real = os.path.realpath(os.getcwd()), os.path.realpath(d)
    except OSError:
        return True
    return cwd == real or cwd.startswith(real.rstrip(os.sep) + os.sep)


class _Set:
    def __init__(self):
        self.targets: list[_Target] = []

    def commit(self) -> None:
        finals = [os.path.abspath(t.final) for t in self.targets]
        twice = sorted({f for f in finals if finals.count(f) > 1})
        if twice:
            raise DeltarodError(f"{twice[0]} is named for two outputs of one command: give each its own path")
        with deferred():
            for t in self.targets:
                t.check()
            done = 0
            try:
                for t in self.targets:
                    t.commit()
                    done += 1
            finally:
                for t in self.targets[done:]:
                    t.abort()

    def abort(self) -> None:
        for t in reversed(self.targets):
            t.abort()


@contextlib.contextmanager
def output_set() -> Iterator[None]:
    """Every output written in the block (:func:`atomic_path`, :func:`atomic_dir`) is put in place at its end,
    all together, or none (nothing new is left when the block fails). Nested sets join the outer one."""
    if _current_set.get() is not None:
        yield
        return
    s = _Set()
    token = _current_set.set(s)
    try:
        yield
    except BaseException:
        _current_set.reset(token)
        s.abort()
        raise
    _current_set.reset(token)
    try:
        s.commit()
    except BaseException:
        s.abort()
        raise


@contextlib.contextmanager
def _joined(make: Callable[[], _Target]) -> Iterator[_Target]:
    """Prepare a target, yield it, and commit it at the end of the current output set (or now)."""
    current = _current_set.get()
    own = current is None
    s = _Set() if current is None else current
    target = make()
    try:
        yield target
    except OSError as exc:
        target.abort()
        _full(exc, target.final)
        raise
    except BaseException:
        target.abort()
        raise
    s.targets.append(target)
    if own:
        try:
            s.commit()
        except OSError as exc:
            s.abort()
            _full(exc, target.final)
            raise
        except BaseException:
            s.abort()
            raise


#: The errors of a write that the disk or the file system refuses (the output is named: the error itself names no file).
_WRITE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO})


def _full(exc: OSError, final: Path) -> None:
    """Raise a write error the disk refused as one line naming the output ``final`` (other errors go on as they are)."""
    if exc.errno in _WRITE_ERRNOS and not exc.filename:
        raise DeltarodError(
            f"cannot write {final}: {exc.strerror or exc}; nothing was put in place (the earlier output is as it was)"
        ) from None


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path to write the output file ``path`` into; it replaces ``path`` if the block
    succeeds (at the end of the :func:`output_set`, if in one). An existing ``path`` is replaced only if
    deltarod wrote it (the folder's manifest lists it, unchanged): else :class:`OutputConflict`, raised before
    the block runs. The folder's manifest then lists the new file."""
    path = _path(path, "file")
    if _inside_building(path):  # part of an output directory being built: no manifest of its own
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = _temp_file(path.parent, path.name)
        try:
            yield tmp
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        return
    with _joined(lambda: _FileTarget(path)) as target:
        yield target.tmp  # type: ignore[attr-defined]


@contextlib.contextmanager
def atomic_dir(path: str | Path, keep: tuple[str, ...] = ()) -> Iterator[Path]:
    """Yield a temporary directory to build the output directory ``path`` in; if the block succeeds it
    becomes ``path``'s output: the earlier output set there (if any) is replaced completely, and nothing else
    is touched. ``path`` holding foreign files is refused (:class:`OutputConflict`, before the block runs)
    unless :func:`policy` allows writing beside them; a new file never replaces a foreign one. ``keep`` names
    sub-folders that are deltarod's caches, written as they go (:func:`claim_dir`) and kept as they are."""
    path = _path(path, "folder")
    if _inside_building(path):
        path.mkdir(parents=True, exist_ok=True)
        yield path
        return
    with _joined(lambda: _DirTarget(path, keep)) as target:
        tmp = target.tmp  # type: ignore[attr-defined]
        token = _building.set(_building.get() + (os.path.abspath(tmp),))
        try:
            yield tmp
        finally:
            _building.reset(token)


def claim_dir(path: str | Path, cache: str) -> Path:
    """Make ``path`` an output directory now (checked as :func:`atomic_dir` would) with ``path/cache`` as
    deltarod's cache: a sub-folder whose files are written one at a time (:func:`write_cached`) and kept
    between runs. Used by studies, whose finished cases survive an interrupted run."""
    d = _path(path, "folder")
    scan = _check_dir(d)
    if scan is not None and scan.manifest is not None and cache in scan.manifest.get("caches", []):
        (d / cache).mkdir(exist_ok=True)
        return d
    c = d / cache
    if c.exists() or c.is_symlink():
        raise OutputConflict(
            f"refusing to use {c} as deltarod's cache: it exists and deltarod did not make it; "
            "move it away or choose another folder",
            c,
        )
    created: list[Path] = []
    _mkdirs(d, created)
    try:
        doc = (scan.manifest if scan is not None else None) or _empty_manifest()
        doc["caches"] = sorted(set(doc.get("caches", [])) | {cache})
        c.mkdir()
        _save_manifest(d, doc)
    except BaseException:
        with contextlib.suppress(OSError):
            c.rmdir()
        _unmake(created)
        raise
    return d


def write_cached(path: str | Path, text: str | bytes) -> None:
    """Write a file of a cache made by :func:`claim_dir` atomically (its own temporary, then a rename): ``text``,
    or the ``bytes`` given."""
    path = Path(path)
    tmp = _temp_file(path.parent, path.name)
    try:
        if isinstance(text, bytes):
            tmp.write_bytes(text)
        else:
            tmp.write_text(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
