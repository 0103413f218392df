"""The system's C compiler, for deltarod's C: the exported models (:mod:`deltarod.export`) and the closed-loop
walk (:mod:`deltarod.models.compiled_loop`). :func:`compiler` finds it, :func:`compile_library` builds a shared
library with strict C99, warnings as errors, and never ``-ffast-math``."""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
from pathlib import Path

from .errors import DeltarodError, cut

#: The flags every build of deltarod's C uses (and the README shows): strict C99, warnings as errors.
STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")
#: Optimisation of deltarod's own builds (the README shows the same); never -ffast-math.
OPTIMISE = ("-O2",)


def compiler() -> list[str]:
    """The C compiler's command: ``$CC`` (split as a shell would), else ``cc``; a one-line error when there is none."""
    cmd = shlex.split(os.environ.get("CC", "") or "cc")
    if not cmd or shutil.which(cmd[0]) is None:
        raise DeltarodError(
            f"no C compiler: {cmd[0] if cmd else 'cc'} is not on the PATH (install one, e.g. gcc, or set CC to its command)"
        )
    return cmd


def compile_library(c_file: str | Path, out: str | Path, flags: tuple[str, ...] = STRICT_FLAGS + OPTIMISE) -> Path:
    """Compile ``c_file`` (with its header beside it) into the shared library ``out`` (``-fPIC -shared``, ``-lm``);
    a failure is one :class:`~deltarod.core.errors.DeltarodError` quoting the compiler's first lines."""
    c_file, out = Path(c_file), Path(out)
    cmd = compiler() + list(flags) + ["-fPIC", "-shared", str(c_file), "-o", str(out), "-lm"]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise DeltarodError(f"the C compiler could not be run ({' '.join(cmd)}): {exc}") from None
    if res.returncode != 0 or res.stderr.strip():
        raise DeltarodError(f"{c_file} did not compile cleanly ({' '.join(cmd)}): {cut(res.stderr.strip(), 600)}")
    return out
