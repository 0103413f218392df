"""Tables of numbers read and written in chunks of rows, so that a file longer than memory can be processed: CSV
(the exchange format, 17 significant digits) or Parquet (``.parquet``, with ``deltarod[parquet]``).

A table is opened with its header checked (:func:`open_table`: the required columns, found by name; one-line
errors naming the file and line), then read chunk by chunk (:meth:`Reader.chunks`): every value a finite number,
each row as long as the header, the time column strictly increasing across chunks too; a bad row is one line
naming the file, its line (1-based, the header is line 1; ``row`` for Parquet: :func:`place`) and column, met when its chunk is
read. :func:`deltarod.core.files.read_csv` reads a whole CSV with the same checks and messages (its rows are
parsed by :func:`parse_rows`). A table is written by :func:`writer`, into a temporary committed at the end (a
file is written whole or not at all, :mod:`deltarod.core.output`).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from . import optional
from .errors import DeltarodError, InputFileError, cut, shown
from .output import atomic_path

#: Rows per chunk of a streamed table: about 5 MB of a ten-column table, and a few tens of MB of what a model
#: computes from it (its states, its terms).
CHUNK_ROWS = 65_536
#: The fewest rows parsed by pyarrow's reader, where it is installed (below, numpy's: pyarrow's import, 0.05-0.1 s,
#: is then more than it saves, about 2 µs a row).
ARROW_ROWS = 50_000
#: The most bytes a CSV reader reads at once (about a chunk's bytes are read at a time, never more than this).
READ_BYTES = 1 << 24


def is_parquet(path: str | Path) -> bool:
    """Whether ``path`` names a Parquet file (by its suffix)."""
    return Path(path).suffix.lower() == ".parquet"


def place(path: str | Path, line: int) -> str:
    """Where a row of a table is, as its messages name it: ``"{path} line {line}"`` of a CSV file (``line`` its file
    line, :attr:`Chunk.lines`), ``"{path} row {line - 1}"`` of a Parquet file (its 1-based row: it has no header
    line)."""
    return f"{path} row {int(line) - 1}" if is_parquet(path) else f"{path} line {int(line)}"


# ------------------------------------------------------------------------------------------ header and rows
def header_columns(
    path: Path, names: list[str] | None, required: Sequence[str], choose: Callable[[list[str]], Sequence[str]] | None = None
) -> tuple[list[str], list[str]]:
    """The header's column names (``names``, stripped; None or one blank name: an empty file) and the required ones
    (``choose(header)`` when given); one-line errors for an empty header, a missing or a duplicate column."""
    if not names or (len(names) == 1 and not names[0].strip()):
        raise InputFileError(f"{path}: empty file; expected a header line {','.join(required)}", str(path))
    header = [h.strip() for h in names]
    if choose is not None:
        required = choose(header)
    missing = [c for c in required if c not in header]
    if missing:
        raise InputFileError(
            f"{path} line 1: missing column(s) {', '.join(missing)}; expected a header with {','.join(required)}", str(path), 1
        )
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise InputFileError(f"{path} line 1: duplicate column(s) {cut(', '.join(dup))}", str(path), 1)
    return header, list(required)


def _arrow_rows(header: list[str], lines: Sequence[str]) -> np.ndarray | None:
    """The numbers (n, len(header)) of ``lines`` by pyarrow's CSV reader (multithreaded, six times numpy's speed),
    where pyarrow is installed and every line is a row of numbers; else None. It is strict where numpy's reader is
    lenient (no quotes, no comment, no blank line, no missing value: any of them is None, and numpy's reader decides),
    and every number it reads, numpy reads to the same double (both round correctly; tests/test_stream_parse.py)."""
    pa = optional.available("pyarrow")
    if pa is None:
        return None
    csv = optional.require("pyarrow.csv", "reading CSV with pyarrow")
    try:
        table = csv.read_csv(
            pa.BufferReader("\n".join(lines).encode()),
            read_options=csv.ReadOptions(column_names=[f"c{i}" for i in range(len(header))]),
            parse_options=csv.ParseOptions(quote_char=False, ignore_empty_lines=False),
            convert_options=csv.ConvertOptions(
                column_types={f"c{i}": pa.float64() for i in range(len(header))},
                null_values=[],
                strings_can_be_null=False,
                quoted_strings_can_be_null=False,
            ),
        )
    except pa.ArrowException:
        return None
    if table.num_rows != len(lines) or any(col.null_count for col in table.columns):
        return None
    return np.column_stack([col.to_numpy() for col in table.columns])


def parse_rows(path: Path, header: list[str], lines: Sequence[str], first_line: int) -> tuple[np.ndarray, np.ndarray]:
    """The numbers (n, len(header)) of the text ``lines`` (the file's lines from line ``first_line`` on; blank ones
    skipped, as a ``#`` comment's text) and each row's file line (n,). A row of the wrong length, a value that is
    not a number or not finite: one line naming the file, the line and the column."""
    if lines:  # the common case first: no blank line, every row good (a C reader; no Python loop over the lines)
        try:
            every = _arrow_rows(header, lines) if len(lines) >= ARROW_ROWS else None
            if every is None:
                every = np.loadtxt(lines, delimiter=",", ndmin=2, dtype=float)
            if every.shape == (len(lines), len(header)) and bool(np.all(np.isfinite(every))):
                return every, first_line + np.arange(len(lines), dtype=np.int64)
        except ValueError:
            pass
    kept = [i for i, ln in enumerate(lines) if _values(ln).strip()]
    rows = [lines[i] for i in kept] if len(kept) < len(lines) else lines
    if not rows:
        return np.empty((0, len(header))), np.empty(0, dtype=np.int64)
    try:
        data = np.loadtxt(rows, delimiter=",", ndmin=2, dtype=float)
        ok = data.shape == (len(rows), len(header)) and bool(np.all(np.isfinite(data)))
    except ValueError:
        ok = False
    if not ok:
        raise_first_bad(path, header, [(first_line + i, lines[i]) for i in kept])
    return data, first_line + np.asarray(kept, dtype=np.int64)


def _values(line: str) -> str:
    """A line's text before its ``#`` comment (numpy's reader skips comments)."""
    return line.split("#", 1)[0] if "#" in line else line


def raise_first_bad(path: Path, header: list[str], body: list[tuple[int, str]]) -> None:
    """Raise the one-line error of the first bad row of ``body`` ((file line, text) pairs; a line that is blank or
    a comment is not a row)."""
    for lineno, line in body:
        cells = _values(line).split(",")
        if len(cells) != len(header):
            raise InputFileError(
                f"{path} line {lineno}: {len(cells)} values, expected {len(header)} (header: {cut(','.join(header))})",
                str(path),
                lineno,
            )
        for name, cell in zip(header, cells):
            try:
                if "_" in cell:  # Python's float() reads 1_000, numpy's reader does not
                    raise ValueError
                value = float(cell)
            except ValueError:
                raise InputFileError(
                    f"{path} line {lineno}, column {cut(name)}: {shown(cell.strip())} is not a number", str(path), lineno, name
                ) from None
            if not np.isfinite(value):
                raise InputFileError(
                    f"{path} line {lineno}, column {cut(name)}: {shown(cell.strip())} is not a finite number",
                    str(path),
                    lineno,
                    name,
                )
    raise InputFileError(f"{path}: could not be read as CSV numbers", str(path))


def check_time(path: Path, t: np.ndarray, lines: np.ndarray, column: str, before: float | None = None) -> None:
    """Time strictly increasing along ``t`` (after ``before``, the previous chunk's last time), or one line naming
    the file line where it does not."""
    tt = t if before is None else np.concatenate([[before], t])
    bad = np.flatnonzero(np.diff(tt) <= 0)
    if bad.size:
        j = int(bad[0]) + (1 if before is None else 0)
        prev = float(tt[bad[0]])
        raise InputFileError(
            f"{path} line {int(lines[j])}, column {column}: time {float(t[j])!r} s is not after the previous {prev!r} s "
            "(time must strictly increase)",
            str(path),
            int(lines[j]),
            column,
        )


def decode(path: Path, data: bytes, offset: int, lines_before: int, what: str) -> str:
    """UTF-8 text of a block of a file's bytes that starts at byte ``offset`` after ``lines_before`` lines; a
    byte that is not UTF-8 is one line naming the file, its line and offset."""
    try:
        return data.decode("utf-8-sig" if offset == 0 else "utf-8")
    except UnicodeDecodeError as exc:
        line = lines_before + data.count(b"\n", 0, exc.start) + 1
        raise InputFileError(
            f"{path} line {line}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {offset + exc.start}); "
            f"expected a text {what}",
            str(path),
            line,
        ) from None


# ------------------------------------------------------------------------------------------ reading
@dataclass(frozen=True)
class Chunk:
    """Rows of a table: ``start`` the index of the first (0-based, among the data rows), ``columns`` the required
    columns (n,) as floats, ``lines`` the file line of each row (n,) (a Parquet file: its row number + 1, as if it
    had a header line)."""

    start: int
    columns: dict[str, np.ndarray]
    lines: np.ndarray

    def __len__(self) -> int:
        return len(self.lines)


class Reader:
    """An open table (:func:`open_table`): ``header`` and ``required`` columns known, rows read by :meth:`chunks`.
    ``rows`` is the number of data rows when the format says it (Parquet), else (CSV) an estimate from the size of
    the file and the mean length of the lines read, once the first chunk is read (for progress bars), or None."""

    def __init__(self, path: Path, required: list[str], header: list[str], time_column: str | None, what: str) -> None:
        self.path, self.required, self.header, self.time_column, self.what = path, required, header, time_column, what
        self.rows: int | None = None

    def chunks(self, rows: int = CHUNK_ROWS) -> Iterator[Chunk]:  # pragma: no cover - the formats define it
        raise NotImplementedError

    def close(self) -> None:
        """Close the file without reading its rows."""

    def read_all(self) -> dict[str, np.ndarray]:
        """Every row at once (the required columns, (N,) each)."""
        parts = list(self.chunks())
        return {k: np.concatenate([c.columns[k] for c in parts]) for k in self.required}


class CsvReader(Reader):
    def __init__(self, path: Path, fh: BinaryIO, first: bytes, rest: list[str], required, header, time_column, what) -> None:
        super().__init__(path, required, header, time_column, what)
        self._fh, self._offset, self._rest = fh, len(first), rest
        self._size = path.stat().st_size

    def close(self) -> None:
        """Close the file without reading its rows (:meth:`chunks` closes it when they have been read)."""
        self._fh.close()

    def chunks(self, rows: int = CHUNK_ROWS) -> Iterator[Chunk]:
        path, fh = self.path, self._fh
        idx = [self.header.index(c) for c in self.required]
        newlines, offset, start, last_t = 1, self._offset, 0, None  # newlines: the file's b"\n" read so far
        pending, pending_line = list(self._rest), 2  # lines not parsed yet, from file line pending_line
        carry, done = b"", False  # carry: the bytes after the last b"\n" read (a line not read to its end)
        try:
            while not done:
                # about a chunk's bytes at a time (the mean line length so far), cut after the last whole line:
                # one read and one split per chunk, not a Python object per line read (half the time of reading lines)
                block = fh.read(min(max(1 << 16, rows * max(16, offset // newlines)), READ_BYTES))
                done = not block
                data = carry + block
                cut = len(data) if done else data.rfind(b"\n") + 1
                data, carry = data[:cut], data[cut:]
                if data:
                    pending += decode(path, data, offset, newlines, self.what).splitlines()
                    offset += len(data)
                    newlines += data.count(b"\n")
                while len(pending) >= rows or (done and pending):
                    block_lines, pending = pending[:rows], pending[rows:]
                    values, lines = parse_rows(path, self.header, block_lines, pending_line)
                    pending_line += len(block_lines)
                    if not len(lines):
                        continue
                    cols = {c: values[:, i].copy() for c, i in zip(self.required, idx)}
                    if self.time_column in cols:
                        check_time(path, cols[self.time_column], lines, self.time_column, last_t)
                        last_t = float(cols[self.time_column][-1])
                    if start == 0:  # the file's size over the mean length of the lines read so far, less the header
                        self.rows = max(len(lines), round(self._size * newlines / max(offset, 1)) - 1)
                    yield Chunk(start, cols, lines)
                    start += len(lines)
        finally:
            fh.close()
        if start == 0:
            raise InputFileError(f"{path}: no data rows under the header", str(path))


class ParquetReader(Reader):
    def __init__(self, path: Path, pf: Any, required, header, time_column, what) -> None:
        super().__init__(path, required, header, time_column, what)
        self._pf = pf
        self.rows = int(pf.metadata.num_rows)

    def chunks(self, rows: int = CHUNK_ROWS) -> Iterator[Chunk]:
        path, start, last_t = self.path, 0, None
        pa = optional.require("pyarrow", f"reading the Parquet file {path}")
        for batch in self._pf.iter_batches(batch_size=rows, columns=self.required):
            n = batch.num_rows
            lines = np.arange(start + 2, start + 2 + n, dtype=np.int64)
            cols = {}
            for name in self.required:
                col = batch.column(name)
                if not (pa.types.is_floating(col.type) or pa.types.is_integer(col.type)):
                    raise InputFileError(f"{path}, column {cut(name)}: values of type {col.type}, expected numbers", str(path))
                if col.null_count:
                    r = int(np.flatnonzero(np.asarray(col.is_null()))[0])
                    raise InputFileError(f"{place(path, lines[r])}, column {cut(name)}: no value", str(path), None, name)
                x = np.asarray(col.to_numpy(zero_copy_only=False), dtype=float)
                bad = ~np.isfinite(x)
                if bad.any():
                    r = int(np.argmax(bad))
                    raise InputFileError(
                        f"{place(path, lines[r])}, column {cut(name)}: {shown(float(x[r]))} is not a finite number",
                        str(path),
                        None,
                        name,
                    )
                cols[name] = x
            if self.time_column in cols:
                t = cols[self.time_column]
                tt = t if last_t is None else np.concatenate([[last_t], t])
                bad_t = np.flatnonzero(np.diff(tt) <= 0)
                if bad_t.size:
                    j = int(bad_t[0]) + (1 if last_t is None else 0)
                    raise InputFileError(
                        f"{place(path, lines[j])}, column {self.time_column}: time {float(t[j])!r} s is not after the "
                        f"previous {float(tt[bad_t[0]])!r} s (time must strictly increase)",
                        str(path),
                        None,
                        self.time_column,
                    )
                last_t = float(t[-1])
            yield Chunk(start, cols, lines)
            start += n
        if start == 0:
            raise InputFileError(f"{path}: no data rows", str(path))


def open_table(
    path: str | Path,
    required: Sequence[str],
    *,
    time_column: str | None = "t",
    choose: Callable[[list[str]], Sequence[str]] | None = None,
    what: str = "CSV file",
) -> Reader:
    """Open a table (CSV, or Parquet by its suffix) and check its header: the ``required`` columns (or those
    ``choose(header)`` returns) are there, found by name, none twice. Its rows are read by :meth:`Reader.chunks`."""
    path = Path(path)
    if is_parquet(path):
        pq = optional.require("pyarrow.parquet", f"reading the Parquet file {path}")
        try:
            pf = pq.ParquetFile(path)
        except OSError as exc:
            raise InputFileError(f"cannot read Parquet file {path}: {exc}", str(path)) from None
        except Exception as exc:  # noqa: BLE001 - pyarrow's own errors for a file that is not Parquet
            raise InputFileError(f"{path}: not a Parquet file ({cut(str(exc), 120)})", str(path)) from None
        header, req = header_columns(path, list(pf.schema_arrow.names), required, choose)
        return ParquetReader(path, pf, req, header, time_column, what)
    try:
        fh = open(path, "rb")  # noqa: SIM115 - the reader closes it when its rows have been read
        first = fh.readline()
    except OSError as exc:
        raise InputFileError(f"cannot read {what} {path}: {exc.strerror or exc}", str(path)) from None
    try:
        lines = decode(path, first, 0, 0, what).splitlines()
        header, req = header_columns(path, lines[0].split(",") if lines else None, required, choose)
    except BaseException:
        fh.close()
        raise
    return CsvReader(path, fh, first, lines[1:], req, header, time_column, what)


# ------------------------------------------------------------------------------------------ writing
def format_rows(data: np.ndarray) -> str:
    """CSV lines of ``data`` (n, K), numbers at 17 significant digits (as ``numpy.savetxt(fmt="%.17g")``)."""
    n, k = data.shape
    if n == 0:
        return ""
    row = ",".join(["%.17g"] * k) + "\n"
    return (row * n) % tuple(data.ravel().tolist())


class Writer:
    """A table being written (:func:`writer`): :meth:`write` appends rows (n, len(header))."""

    def __init__(self, header: Sequence[str]) -> None:
        self.header = list(header)
        self.rows = 0

    def write(self, data: np.ndarray) -> None:
        data = np.asarray(data, dtype=float)
        if data.ndim != 2 or data.shape[1] != len(self.header):
            raise DeltarodError(f"internal: {len(self.header)} columns expected, data has shape {data.shape}")
        self._write(data)
        self.rows += data.shape[0]

    def _write(self, data: np.ndarray) -> None:  # pragma: no cover - the formats define it
        raise NotImplementedError


class _CsvWriter(Writer):
    def __init__(self, fh, header) -> None:
        super().__init__(header)
        self._fh = fh
        fh.write(",".join(self.header) + "\n")

    def _write(self, data: np.ndarray) -> None:
        self._fh.write(format_rows(data))


class _ParquetWriter(Writer):
    def __init__(self, pa, pq, tmp: Path, header) -> None:
        super().__init__(header)
        self._pa = pa
        self._schema = pa.schema([(h, pa.float64()) for h in self.header])
        self._w = pq.ParquetWriter(tmp, self._schema)

    def _write(self, data: np.ndarray) -> None:
        arrays = [self._pa.array(np.ascontiguousarray(data[:, k])) for k in range(data.shape[1])]
        self._w.write_table(self._pa.Table.from_arrays(arrays, schema=self._schema))

    def close(self) -> None:
        self._w.close()


@contextlib.contextmanager
def writer(path: str | Path, header: Sequence[str]) -> Iterator[Writer]:
    """A table written chunk by chunk into a temporary beside ``path``, which becomes ``path`` when the block ends
    without error (within an :func:`~deltarod.core.output.output_set`, at its end); CSV, or Parquet by the
    suffix ``.parquet``."""
    if is_parquet(path):
        pa = optional.require("pyarrow", f"writing the Parquet file {path}")
        pq = optional.require("pyarrow.parquet", f"writing the Parquet file {path}")
        with atomic_path(path) as tmp:
            w = _ParquetWriter(pa, pq, tmp, header)
            try:
                yield w
            finally:
                w.close()
        return
    with atomic_path(path) as tmp, open(tmp, "w", newline="\n") as fh:
        yield _CsvWriter(fh, header)
