"""Writing outputs without ever losing a user's data: the one implementation behind every ``--out``.

The rule: **deltarod never deletes or overwrites a file it did not write.** How it knows which files it wrote:
every directory it writes into holds a small list, ``.deltarod-output.json`` (:data:`MANIFEST`), of the files it
wrote there with their sizes and SHA-256 hashes, grouped in *output sets* (the set ``"."`` is the directory's own
output, e.g. a report; a single output file is a set of its own, named after it). A file is deltarod's only while
it is listed *and* its bytes are still those deltarod wrote: a file a user edited is theirs.

- An **output directory** (:func:`atomic_dir`) is built whole in a temporary directory, then put in place:
  renamed in (a new directory), swapped in by one atomic exchange (a directory holding only its earlier output),
  or moved in file by file with the list updated before and after (a directory that also holds other files:
  the current directory, another output's files, a study's case cache, or, when allowed, foreign files). The
  earlier output set is replaced completely (none of its files remains) and a failure before the swap leaves it
  whole. A directory holding foreign files (not listed, or changed) is refused, unless writing beside them was
  allowed (:func:`policy`), and then they are left untouched; a new file never replaces a foreign one.
- An **output file** (:func:`atomic_path`) is written to a temporary beside it, then renamed over it. An
  existing file is replaced only if it is deltarod's.
- :func:`output_set` makes several outputs (e.g. two files in different directories) one set: each is written
  to a temporary first, then all are put in place, or none.

Temporaries are named ``.<name>.deltarod-tmp-<pid>-<random>``; a failure or an interrupt (see :func:`raising`)
removes them, and a later write into the same directory removes those of dead processes (a killed run's).
Commits run with SIGINT, SIGTERM and SIGHUP held back (:func:`deferred`): they are a few renames, and an
interrupt is honoured right after.
"""

from __future__ import annotations

import contextlib
import contextvars
import ctypes
import errno
import hashlib
import json
import os
import re
import shutil
import signal
import sys
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

from .errors import DeltarodError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no lock on the manifest
    fcntl = None  # type: ignore[assignment]

MANIFEST = ".deltarod-output.json"
FORMAT = "deltarod-output/1"
OWN = "."  # the set of a directory's own output
TMP_MARK = ".deltarod-tmp-"
_TMP_RE = re.compile(r"^\..*\.deltarod-tmp-(\d+)-[A-Za-z0-9_]+$")
_STOP_SIGNALS = tuple(s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None)


class OutputConflict(DeltarodError):
    """An output would delete or overwrite a file deltarod did not write. ``beside`` is true when writing
    beside the foreign files (allowed with :func:`policy`) would resolve it; ``path`` names a foreign file."""

    def __init__(self, message: str, path: str | Path | None = None, beside: bool = False):
        super().__init__(message)
        self.path = None if path is None else str(path)
        self.beside = beside


# ----------------------------------------------------------------------------------------------- policy
@dataclass(frozen=True)
class Policy:
    """How outputs are written in a block: ``into_existing`` allows an output directory that holds foreign
    files (they are left untouched); ``command`` is recorded in the manifest."""

    into_existing: bool = False
    command: str = ""


_policy: contextvars.ContextVar[Policy] = contextvars.ContextVar("deltarod_output_policy", default=Policy())
_building: contextvars.ContextVar[tuple[str, ...]] = contextvars.ContextVar("deltarod_output_building", default=())
_current_set: contextvars.ContextVar["_Set | None"] = contextvars.ContextVar("deltarod_output_set", default=None)


@contextlib.contextmanager
def policy(into_existing: bool | None = None, command: str | None = None) -> Iterator[Policy]:
    """Set the output :class:`Policy` for the block (unset arguments keep the current value)."""
    old = _policy.get()
    new = Policy(old.into_existing if into_existing is None else bool(into_existing),
                 old.command if command is None else command)
    token = _policy.set(new)
    try:
        yield new
    finally:
        _policy.reset(token)


# ---------------------------------------------------------------------------------------------- signals
class Interrupted(KeyboardInterrupt):
    """SIGINT, SIGTERM or SIGHUP arrived (raised in the main thread by :func:`raising`, so clean-up runs);
    ``exit_code`` is the shell's 128 + signal number."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)
        self.exit_code = 128 + int(signum)


last_signal: int | None = None  # the last stop signal :func:`raising` turned into :class:`Interrupted`


@contextlib.contextmanager
def raising() -> Iterator[None]:
    """In the block, SIGINT and SIGTERM (and SIGHUP unless ignored, e.g. under nohup) raise
    :class:`Interrupted`, so every ``finally`` runs and temporaries are removed. Main thread only (elsewhere a
    no-op); SIGINT explicitly too, since a process started in the background by a shell inherits it ignored."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        global last_signal
        last_signal = signum
        raise Interrupted(signum)

    old = {}
    for sig in _STOP_SIGNALS:
        current = signal.getsignal(sig)
        if sig == getattr(signal, "SIGHUP", None) and current == signal.SIG_IGN:
            continue
        old[sig] = signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold back SIGINT, SIGTERM and SIGHUP in the block, then act on the first that came as it would have
    (raise, or end the process): for the few renames of a commit, which must not be cut in two. Python runs
    signal handlers in the main thread whichever thread the signal reached, so the handlers are swapped here
    rather than the signals masked. Main thread only (elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []

    def hold(signum, frame):
        got.append(signum)

    old = {}
    for sig in _STOP_SIGNALS:
        current = signal.getsignal(sig)
        if current is not None and current != signal.SIG_IGN:
            old[sig] = signal.signal(sig, hold)
    try:
        yield
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
        if got:
            h = old[got[0]]
            if callable(h):
                h(got[0], None)
            else:  # the default action: end the process now, as the signal would have
                os.kill(os.getpid(), got[0])


# ------------------------------------------------------------------------------------------- temporaries
def is_temporary(name: str) -> bool:
    """Whether a file name is one of deltarod's temporaries."""
    return _TMP_RE.match(name) is not None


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


def remove_stale_temporaries(directory: str | Path) -> list[Path]:
    """Remove the temporaries (files or directories) that deltarod processes no longer running left in
    ``directory`` (a killed run's); return what was removed."""
    removed = []
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return removed
    for e in entries:
        m = _TMP_RE.match(e.name)
        if m is None or _pid_alive(int(m.group(1))):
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
    return {"format": FORMAT, "about": "Files deltarod wrote in this folder, with their sizes and SHA-256: deltarod "
            "replaces or deletes only these, and only while unchanged.", "sets": {}}


def read_manifest(directory: str | Path) -> dict | None:
    """The manifest of ``directory`` (None if it has none); a manifest deltarod cannot read is an
    :class:`OutputConflict` (it cannot then tell its files from others)."""
    path = Path(directory) / MANIFEST
    if not path.exists() and not path.is_symlink():
        return None
    try:
        doc = json.loads(path.read_text())
        ok = (isinstance(doc, dict) and doc.get("format") == FORMAT and isinstance(doc.get("sets"), dict)
              and all(isinstance(s, dict) and isinstance(s.get("files"), dict) for s in doc["sets"].values()))
    except (OSError, ValueError):
        ok = False
    if not ok or path.is_symlink():
        raise OutputConflict(f"{path} is not deltarod's list of the files it wrote: deltarod cannot tell its own files "
                             "there from others, so it writes nothing there (move that file away)", path)
    doc.setdefault("pending", {})
    doc.setdefault("caches", [])
    return doc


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
    why = ("changed since deltarod wrote it" if first in changed else "not written by deltarod"
           + ("" if listed else f", as the folder has no {MANIFEST}"))
    return (f"refusing to write into {shown}: it holds files deltarod did not write ({shown / first}: {why}{more}); "
            "choose another folder")


@dataclass
class _DirScan:
    """What an existing directory holds, seen by an output that replaces its set ``"."``."""

    manifest: dict | None
    own: dict[str, dict] = field(default_factory=dict)   # files of set "." as recorded, still unchanged
    kept: list[str] = field(default_factory=list)        # deltarod's files of other outputs, caches
    foreign: list[str] = field(default_factory=list)     # files (and empty folders, links) deltarod did not write
    changed: set[str] = field(default_factory=set)       # foreign files that are listed but were changed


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
        remove_stale_temporaries(here)
        if rel_dir and rel_dir not in sub_manifests:
            sub_manifests[rel_dir] = read_manifest(here)
        sub = sub_manifests[rel_dir] if rel_dir else None
        anything = False
        for e in sorted(os.scandir(here), key=lambda e: e.name):
            rel = f"{rel_dir}/{e.name}" if rel_dir else e.name
            if is_temporary(e.name):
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


def check_dir(path: str | Path) -> None:
    """Refuse now (before any work) an output directory deltarod could not write: see :func:`atomic_dir`."""
    d = _path(path, "folder")
    _check_dir(d)


def _check_dir(d: Path) -> _DirScan | None:
    if d.is_symlink() and not d.exists():
        raise OutputConflict(f"refusing to write into {d}: it is a broken link", d)
    if d.exists() and not d.is_dir():
        raise OutputConflict(f"refusing to write the folder {d}: a file of that name exists", d)
    if not d.exists():
        _creatable(d)
        remove_stale_temporaries(Path(os.path.abspath(d)).parent)
        return None
    if not os.access(d, os.W_OK | os.X_OK):
        raise DeltarodError(f"cannot write into {d}: the folder is not writable")
    remove_stale_temporaries(Path(os.path.abspath(d)).parent)
    scan = _scan_dir(d)
    if scan.foreign and not _policy.get().into_existing:
        raise OutputConflict(_foreign_message(d, scan.foreign, scan.changed, scan.manifest is not None),
                             d / scan.foreign[0], beside=True)
    return scan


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
    remove_stale_temporaries(parent)
    doc = read_manifest(parent)
    if f.exists() or f.is_symlink():
        records = _recorded(doc, f.name)
        if not _same(f, records):
            why = "was changed since deltarod wrote it" if records else "was not written by deltarod"
            raise OutputConflict(f"refusing to overwrite {f}: it {why}; move it away or choose another file name", f)
    return doc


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
        name = Path(os.path.abspath(final)).name or "out"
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
        if self.scan is None:
            return
        own, kept_other = self.scan.own, set(self.scan.kept)
        for rel in self.new:
            parts = rel.split("/")
            for k in range(1, len(parts)):
                p = self.final.joinpath(*parts[:k])
                if (p.exists() or p.is_symlink()) and not (p.is_dir() and not p.is_symlink()):
                    raise OutputConflict(f"refusing to write {self.final / rel}: {p} is in the way and deltarod did not "
                                         "write it", p)
            target = self.final / rel
            if (target.exists() or target.is_symlink()) and rel not in own:
                if rel in kept_other and _in_own_manifest(self.scan.manifest, rel):
                    continue  # a file deltarod wrote as an output of its own, in this folder: now part of this set
                why = ("it is part of another deltarod output (listed in its own folder)" if rel in kept_other
                       else "deltarod did not write it (or it was changed since)")
                raise OutputConflict(f"refusing to overwrite {target}: {why}; move it away or choose another folder", target)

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
            old = _temp_dir(self.tmp.parent, d.name + "-old")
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


def _in_own_manifest(doc: dict | None, rel: str) -> bool:
    return doc is not None and any(k != OWN and rel in s["files"] for k, s in doc["sets"].items())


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
    s = _current_set.get()
    own = s is None
    if own:
        s = _Set()
    target = make()
    try:
        yield target
    except BaseException:
        target.abort()
        raise
    s.targets.append(target)
    if own:
        try:
            s.commit()
        except BaseException:
            s.abort()
            raise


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
        raise OutputConflict(f"refusing to use {c} as deltarod's cache: it exists and deltarod did not make it; "
                             "move it away or choose another folder", c)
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


def write_cached(path: str | Path, text: str) -> None:
    """Write a file of a cache made by :func:`claim_dir` atomically (its own temporary, then a rename)."""
    path = Path(path)
    tmp = _temp_file(path.parent, path.name)
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
