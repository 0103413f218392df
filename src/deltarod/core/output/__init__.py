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

Temporaries are named ``.<name>.deltarod-tmp-<pid>-<random>``; a failure or an interrupt (see
:func:`deltarod.core.signals.raising`) removes them, and a later write into the same directory removes those of
dead processes (a killed run's): in a folder of the user's, a write removes its own output's only. An output that
would replace the command's own input (the same file, or a folder whose earlier set holds it) is refused
(:func:`check_inputs`). Commits run with SIGINT, SIGTERM and SIGHUP held back
(:func:`deltarod.core.signals.deferred`): they are a few renames, and an interrupt is honoured right after.

The package, by what each module does: :mod:`~deltarod.core.output.manifest` (the list of the files deltarod
wrote in a folder, and its temporaries), :mod:`~deltarod.core.output.checks` (the output :func:`policy`, and
whether a path may be written), :mod:`~deltarod.core.output.commit` (outputs written whole or not at all).
Its public names are imported from here.
"""

from .checks import Policy, check_dir, check_file, check_inputs, policy
from .commit import atomic_dir, atomic_path, claim_dir, output_set, write_cached
from .manifest import (
    FORMAT,
    MANIFEST,
    OWN,
    TMP_MARK,
    OutputConflict,
    is_temporary,
    own_files,
    read_manifest,
    remove_stale_temporaries,
)

__all__ = [
    "FORMAT",
    "MANIFEST",
    "OWN",
    "TMP_MARK",
    "OutputConflict",
    "Policy",
    "atomic_dir",
    "atomic_path",
    "check_dir",
    "check_file",
    "check_inputs",
    "claim_dir",
    "is_temporary",
    "output_set",
    "own_files",
    "policy",
    "read_manifest",
    "remove_stale_temporaries",
    "write_cached",
]
