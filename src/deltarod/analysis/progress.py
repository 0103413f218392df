"""Progress bars of the commands that read a long input in chunks (``torques``, ``joints``, ``rod``, ``validate
--measured``, ``identify``): a tqdm bar on stderr counting samples, shown only where stderr is a terminal (tqdm's
``disable=None``), only for an input of at least :data:`PROGRESS_CHUNKS` chunks, and not with ``--quiet``; it is
cleared when its pass ends (``leave=False``). A pass that reads its input again shows a bar of its own.

The decision is made once the input's length is known: a Parquet file's when it is opened, a CSV file's (an
estimate from the file's size and its first chunk, :attr:`deltarod.core.stream.Reader.rows`) once its first chunk
has been read. A bar only writes to stderr: no result and no output file depends on it
(tests/test_progress_bars.py).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from types import TracebackType

from tqdm import tqdm

from ..core import stream

#: An input of at least this many chunks (:data:`deltarod.core.stream.CHUNK_ROWS` samples each: a few seconds of
#: work) shows a progress bar, on a terminal.
PROGRESS_CHUNKS = 4


def worth(rows: int | None) -> bool:
    """Whether an input of ``rows`` samples (None: not known) is long enough for a progress bar."""
    return rows is not None and rows >= PROGRESS_CHUNKS * stream.CHUNK_ROWS


def unknown() -> int | None:
    """The length of an input that shows no bar (held whole, in one piece)."""
    return None


class Bar:
    """A pass over an input of ``rows()`` samples (None while not known), labelled ``desc``, counted by
    :meth:`update`; with ``show`` false (``--quiet``) never a bar. Decided when made if the length is known, else at
    the first :meth:`update` (a CSV file's, once its first chunk has been read). Used as a ``with`` block, which
    clears the bar when it ends (before an error is shown). An estimate below the count grows to it."""

    def __init__(self, desc: str, rows: Callable[[], int | None], show: bool = True) -> None:
        self.desc, self._rows, self._show = desc, rows, show
        self._bar: tqdm | None = None
        self._decided = not show
        if show and rows() is not None:
            self._decide()

    def _decide(self) -> None:
        self._decided = True
        rows = self._rows()
        if worth(rows):
            self._bar = tqdm(
                total=rows, desc=self.desc, unit="sample", unit_scale=True, leave=False, file=sys.stderr, disable=None
            )

    @property
    def shown(self) -> bool:
        """Whether a bar is drawn (on a terminal, for a long input, without ``--quiet``)."""
        return self._bar is not None and not self._bar.disable

    def update(self, n: int) -> None:
        """``n`` more samples done."""
        if not self._decided:
            self._decide()
        bar = self._bar
        if bar is not None and not bar.disable:
            if bar.total is not None and bar.n + n > bar.total:
                bar.total = bar.n + n
            bar.update(n)

    def close(self) -> None:
        """Clear the bar."""
        self._decided = True
        if self._bar is not None:
            self._bar.close()

    def __enter__(self) -> Bar:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None, tb: TracebackType | None) -> None:
        self.close()
