"""The CSV logs of the command line: one reader for ``fuse`` and
``calibrate`` (and the device logs ``record`` writes), one writer.

A log is a header row naming the columns, then one row of numbers per
sample. The reader

* skips a UTF-8 byte-order mark, blank lines and lines starting with ``#``
  (those before the header are kept: a device log describes the board
  there);
* detects the delimiter from the header (``,`` ``;`` tab or ``|``);
* finds columns by name, ignoring case and surrounding blanks or quotes,
  or through a mapping (``--columns gx=GyroX,gy=GyroY``); a name that two
  columns share is an error when it is used;
* reads the columns it is asked for, in chunks of rows, at C speed
  (pyfusion._csv: exact conversion, the same doubles as Python's float());
  an empty cell is NaN;
* names the line (and the data row) in every error.

The writer formats float64 columns exactly as Python's %-formatting would,
in chunks, also at C speed.
"""
from __future__ import annotations

import csv
import io
import os
import sys
import threading
from typing import (IO, Any, BinaryIO, Callable, Dict, Iterator, List, Mapping, Optional,
                    Sequence, Tuple, Union)

import numpy as np

from . import _csv

__all__ = ["CsvError", "CsvLog", "Chunk", "parse_columns", "format_rows", "DELIMITERS"]

DELIMITERS = (",", ";", "\t", "|")
CHUNK_ROWS = 1 << 16
BLOCK_BYTES = 8 << 20
SPLIT_BYTES = 256 << 10  # the smallest half of a block parsed in a thread of its own
_BOM = b"\xef\xbb\xbf"

Progress = Callable[[int, Optional[int], int], None]


def _call(fn: Callable[..., Any], *args: Any) -> Any:
    """fn(*args), or the exception it raised (for a thread to hand over)."""
    try:
        return fn(*args)
    except BaseException as exc:  # re-raised by _result in the caller's thread
        return exc


def _result(value: Any) -> Any:
    if isinstance(value, BaseException):
        raise value
    return value


class CsvError(ValueError):
    """A log that cannot be read as asked; ``line`` is the line of the file
    (1-based, as an editor shows it) where known, ``row`` the data row."""

    def __init__(self, message: str, line: Optional[int] = None,
                 row: Optional[int] = None) -> None:
        super().__init__(message)
        self.line = line
        self.row = row


def _norm(name: str) -> str:
    return name.strip().strip('"').strip("'").strip().lower()


def parse_columns(spec: Optional[str]) -> Dict[str, str]:
    """``"gx=GyroX,gy=GyroY"`` -> {"gx": "GyroX", "gy": "GyroY"} (keys lower
    case); an error names the bad item."""
    out: Dict[str, str] = {}
    if not spec:
        return out
    for item in spec.split(","):
        if not item.strip():
            continue
        key, sep, name = item.partition("=")
        if not sep or not key.strip() or not name.strip():
            raise CsvError(f"--columns: expected KEY=COLUMN, got {item.strip()!r}")
        k = _norm(key)
        if k in out:
            raise CsvError(f"--columns: {k} is given twice")
        out[k] = name.strip()
    return out


class Chunk:
    """Rows of a log: ``data`` (n, len(keys)) float64 (or, read by groups,
    ``groups``: one C-contiguous (n, len(group)) array per group of keys),
    ``lines`` (n,) the line of each row in the file, ``first_row`` the
    0-based index of the first data row. ``chunk["gx"]`` is a column."""

    def __init__(self, keys: Sequence[str], data: np.ndarray, lines: np.ndarray,
                 first_row: int, groups: Optional[List[np.ndarray]] = None,
                 layout: Optional[Sequence[Sequence[str]]] = None) -> None:
        self.keys = list(keys)
        self.data = data
        self.lines = lines
        self.first_row = first_row
        self.groups = groups
        self._where = {}  # key -> (group, column)
        if layout is not None:
            for g, names in enumerate(layout):
                for c, k in enumerate(names):
                    self._where[k] = (g, c)

    def __len__(self) -> int:
        return int(self.lines.shape[0])

    def __getitem__(self, key: str) -> np.ndarray:
        if self.groups is not None:
            g, c = self._where[key]
            return self.groups[g][:, c]
        return self.data[:, self.keys.index(key)]

    def where(self, i: int) -> str:
        """'line L (data row R)' of the chunk's row i."""
        return f"line {int(self.lines[i])} (data row {self.first_row + i + 1})"


class CsvLog:
    r"""A log opened for reading: the prologue (comments, header) is read
    here, the rows by :meth:`chunks` or :meth:`read`.

    Parameters
    ----------
    source : path, ``"-"`` (standard input), or a binary file object
    mapping : {key: column name}, optional
        Columns found by another name (``--columns``); other keys are
        looked up by their own name.
    name : str, optional
        What messages call the file (default: the path).

    Examples
    --------
    A byte-order mark, a comment, ``;`` as the delimiter, names in another
    case or mapped, an empty cell:

    >>> log = CsvLog.from_text("\ufeff# board A\nTime;GyroX;gy;GZ\n0.000;0.5;;1\n"
    ...                        "0.005;0.25;2;1e-3\n", {"t": "Time", "gx": "GyroX"})
    >>> log.comments, log.has("t", "gx", "gy", "gz")
    (['# board A'], True)
    >>> rows = log.read(["t", "gx", "gy", "gz"])
    >>> rows["gx"], rows["gy"]
    (array([0.5 , 0.25]), array([nan,  2.]))

    Errors name the line of the file and the data row:

    >>> CsvLog.from_text("t,gx\n0,1\n0.005,x\n").read(["t", "gx"])
    Traceback (most recent call last):
    ...
    pyfusion.csvlog.CsvError: input: line 3 (data row 2), column 'gx': not a number: 'x'
    """

    def __init__(self, source: Union[str, "os.PathLike[str]", BinaryIO],
                 mapping: Optional[Mapping[str, str]] = None,
                 name: Optional[str] = None) -> None:
        self._own = False
        self.size: Optional[int] = None
        if isinstance(source, (str, os.PathLike)):
            path = os.fspath(source)
            if path == "-":
                self._fh: BinaryIO = sys.stdin.buffer
                self.name = name or "<stdin>"
            else:
                try:
                    self._fh = open(path, "rb")
                except OSError as exc:
                    raise CsvError(f"{path}: {exc.strerror}") from None
                self._own = True
                self.name = name or path
                try:
                    self.size = os.fstat(self._fh.fileno()).st_size
                except OSError:
                    self.size = None
        else:
            self._fh = source
            self.name = name or str(getattr(source, "name", "<input>"))
        self.mapping = {_norm(k): v for k, v in (mapping or {}).items()}
        self.comments: List[str] = []
        self._read_prologue()
        self._check_mapping()

    @classmethod
    def from_text(cls, text: str, mapping: Optional[Mapping[str, str]] = None,
                  name: str = "input") -> "CsvLog":
        return cls(io.BytesIO(text.encode("utf-8")), mapping, name)

    def close(self) -> None:
        if self._own:
            self._fh.close()

    def __enter__(self) -> "CsvLog":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ---- the prologue ------------------------------------------------------------

    def _more(self) -> bytes:
        return self._fh.read(BLOCK_BYTES)

    def _fill(self, into: memoryview) -> int:
        """Reads into `into` (at least one byte unless at the end); the
        number of bytes read."""
        readinto = getattr(self._fh, "readinto", None)
        if readinto is not None:
            n = readinto(into)
            if n is not None:
                return int(n)
        more = self._fh.read(len(into))
        into[:len(more)] = more
        return len(more)

    def _read_prologue(self) -> None:
        buf = self._more()
        if buf.startswith((b"\xff\xfe", b"\xfe\xff")):
            raise CsvError(f"{self.name}: UTF-16 text; save the file as UTF-8")
        pos = len(_BOM) if buf.startswith(_BOM) else 0
        line = 1
        while True:
            nl = buf.find(b"\n", pos)
            while nl < 0:
                more = self._more()
                if not more:
                    break
                buf += more
                nl = buf.find(b"\n", pos)
            end = len(buf) if nl < 0 else nl + 1
            raw = buf[pos:end]
            text = raw.decode("utf-8", "replace").rstrip("\r\n")
            if nl < 0 and not raw:
                raise CsvError(f"{self.name}: no header row (the file is empty or only "
                               "comments)", line)
            pos = end
            if text.strip() and not text.lstrip().startswith("#"):
                break
            if text.lstrip().startswith("#"):
                self.comments.append(text)
            line += 1
        self.header_line = line
        self.delimiter = self._detect(text)
        self.header = [h.strip() for h in next(csv.reader([text], delimiter=self.delimiter))]
        if all(_csv.to_double(h.encode()) is not None for h in self.header if h):
            raise CsvError(f"{self.name}: line {line} holds numbers, not column names: the "
                           "log needs a header row (e.g. t,gx,gy,gz,ax,ay,az,mx,my,mz)", line)
        self._keys = [_norm(h) for h in self.header]
        self._buf = buf
        self._pos = pos
        self._line = line + 1

    @staticmethod
    def _detect(header: str) -> str:
        """The delimiter the header uses most (outside quotes); ',' for one column."""
        counts = {d: 0 for d in DELIMITERS}
        quoted = False
        for ch in header:
            if ch == '"':
                quoted = not quoted
            elif not quoted and ch in counts:
                counts[ch] += 1
        best = max(DELIMITERS, key=lambda d: counts[d])
        return best if counts[best] else ","

    def _check_mapping(self) -> None:
        for key, name in self.mapping.items():
            hits = [i for i, k in enumerate(self._keys) if k == _norm(name)]
            if not hits:
                raise CsvError(f"--columns {key}={name}: no column {name!r} in the header "
                               f"(line {self.header_line}: {', '.join(self.header)})",
                               self.header_line)
        targets: Dict[str, str] = {}
        for key, name in self.mapping.items():
            if _norm(name) in targets:
                raise CsvError(f"--columns: {targets[_norm(name)]} and {key} both map to "
                               f"column {name!r}")
            targets[_norm(name)] = key

    # ---- columns -------------------------------------------------------------------

    def index(self, key: str) -> Optional[int]:
        """The column (0-based) that holds key, None when there is none.
        Raises CsvError when two columns answer to it."""
        k = _norm(key)
        name = _norm(self.mapping[k]) if k in self.mapping else k
        hits = [i for i, h in enumerate(self._keys) if h == name]
        if len(hits) > 1:
            cols = " and ".join(f"{i + 1} ({self.header[i]!r})" for i in hits)
            raise CsvError(f"{self.name}: line {self.header_line}: columns {cols} are both "
                           f"{key!r}; rename one, or choose with --columns {key}=NAME",
                           self.header_line)
        return hits[0] if hits else None

    def has(self, *keys: str) -> bool:
        return all(self.index(k) is not None for k in keys)

    def require(self, *keys: str) -> None:
        missing = [k for k in keys if self.index(k) is None]
        if missing:
            raise CsvError(f"{self.name}: missing column(s) {', '.join(missing)} (line "
                           f"{self.header_line} has: {', '.join(self.header)}; --columns "
                           "maps other names)", self.header_line)

    # ---- rows ----------------------------------------------------------------------

    def chunks(self, keys: Sequence[Union[str, Sequence[str]]], rows: int = CHUNK_ROWS,
               progress: Optional[Progress] = None, reuse: int = 0,
               threads: int = 1) -> Iterator[Chunk]:
        """The columns keys (each must exist) in chunks of up to rows rows;
        progress(bytes read, size or None, rows so far) after each chunk.
        An item of keys that is itself a list of keys is a group: its
        columns come as one C-contiguous (n, len(group)) array in
        ``chunk.groups`` (plain keys form one group after them). reuse > 0
        cycles through that many buffers (a chunk's arrays are then
        overwritten reuse chunks later, reuse - 1 with threads=2: for a
        consumer done with each chunk by then), else every chunk has arrays
        of its own. threads=2 parses the two halves of each large block of
        text at the same time (the parser runs without the GIL), into two
        chunks; the chunks and their rows are the same in either case, up
        to where the chunks are cut."""
        layout: List[List[str]] = [list(k) for k in keys if not isinstance(k, str)]
        plain = [k for k in keys if isinstance(k, str)]
        grouped = bool(layout)
        if plain or not layout:
            layout.append(plain)
        flat = [k for g in layout for k in g]
        colmap = np.full(len(self.header), -1, np.int32)
        for gi, names in enumerate(layout):
            for ci, k in enumerate(names):
                i = self.index(k)
                if i is None:
                    self.require(k)
                colmap[i] = (gi << 16) | ci  # type: ignore[index]
        widths = [max(1, len(g)) for g in layout]
        # The text goes through one buffer, refilled in place (readinto): the
        # unparsed end of a block (part of a line) moves to its front.
        head = self._buf[self._pos:]
        data = bytearray(max(BLOCK_BYTES, 2 * len(head)))
        view = memoryview(data)
        view[:len(head)] = head
        fill, pos, line = len(head), 0, self._line
        base = self._pos  # bytes of the file before data[0]
        self._buf = b""
        eof = False
        done = 0
        delim = ord(self.delimiter)
        pool: List[Tuple[List[np.ndarray], np.ndarray]] = []
        k_pool = 0

        def fresh() -> Tuple[List[np.ndarray], np.ndarray]:
            return [np.empty((rows, w)) for w in widths], np.empty(rows, np.int64)

        def buffers() -> Tuple[List[np.ndarray], np.ndarray]:
            nonlocal k_pool
            if reuse <= 0:
                return fresh()
            if len(pool) < reuse:
                pool.append(fresh())
                return pool[-1]
            b = pool[k_pool]
            k_pool = (k_pool + 1) % reuse
            return b

        def chunk(outs: List[np.ndarray], lines: np.ndarray, n: int, first: int) -> Chunk:
            parts = [o[:n] for o in outs]
            if grouped:
                return Chunk(flat, parts[-1] if plain else np.empty((n, 0)), lines[:n], first,
                             parts, layout)
            return Chunk(flat, parts[0], lines[:n], first)

        def parse(outs: List[np.ndarray], lines: np.ndarray, row: int, p0: int, p1: int,
                  line: int) -> Tuple[int, int, int, int, int, int]:
            return _csv.parse(data, p0, p1, delim, colmap, outs, lines, row, line)

        outs, lines = buffers()
        row = 0
        per_row = 0.0  # bytes per row so far (where a block is split)
        while True:
            end = fill if eof else data.rfind(b"\n", pos, fill) + 1
            if threads > 1 and row == 0 and per_row > 0 and end - pos >= 2 * SPLIT_BYTES:
                # two chunks at once: [pos, mid) here, [mid, stop) in a thread, with
                # line numbers counted from 0 there and shifted once this half's
                # end is known; stop keeps both halves within a chunk's rows
                stop = end
                if end - pos > 1.8 * rows * per_row:
                    stop = data.find(b"\n", pos + int(1.8 * rows * per_row), end) + 1 or end
                mid = data.find(b"\n", pos + (stop - pos) // 2, stop) + 1
                if pos < mid < stop:
                    outs2, lines2 = buffers()
                    got2: List[Any] = []
                    th = threading.Thread(target=lambda: got2.append(
                        _call(parse, outs2, lines2, 0, mid, stop, 0)), daemon=True)
                    th.start()
                    try:
                        row, p, line, err, field, nf = parse(outs, lines, 0, pos, mid, line)
                    finally:
                        th.join()
                    if err:
                        raise self._error(err, bytes(view[:fill]), p, line, field, done + row + 1)
                    if row:
                        per_row = (p - pos) / row
                    pos = p
                    # this half, then what of it did not fit in a chunk (rare: in
                    # arrays of their own, which leave the pool's order alone)
                    used = row > 0
                    gap = outs, lines
                    while True:
                        if row:
                            c = chunk(gap[0], gap[1], row, done)
                            done += row
                            if progress is not None:
                                progress(base + pos, self.size, done)
                            yield c
                            row = 0
                        if pos == mid:
                            break
                        gap = fresh()
                        row, pos, line, err, field, nf = parse(gap[0], gap[1], 0, pos, mid, line)
                        if err:
                            raise self._error(err, bytes(view[:fill]), pos, line, field,
                                              done + row + 1)
                    n2, p2, l2, err, field, nf = _result(got2[0])
                    lines2[:n2] += line
                    if err:
                        raise self._error(err, bytes(view[:fill]), p2, line + l2, field,
                                          done + n2 + 1)
                    line += l2
                    pos = p2
                    if n2:
                        c = chunk(outs2, lines2, n2, done)
                        done += n2
                        if progress is not None:
                            progress(base + pos, self.size, done)
                        yield c
                    if used:
                        outs, lines = buffers()
                    continue
            if end > pos:
                p0, r0 = pos, row
                row, pos, line, err, field, nf = parse(outs, lines, row, pos, end, line)
                if err:
                    raise self._error(err, bytes(view[:fill]), pos, line, field, done + row + 1)
                if row > r0:
                    per_row = (pos - p0) / (row - r0)
                if row == rows:
                    c = chunk(outs, lines, row, done)
                    done += row
                    if progress is not None:
                        progress(base + pos, self.size, done)
                    yield c
                    outs, lines = buffers()
                    row = 0
                    continue
            if eof:
                break
            view[:fill - pos] = view[pos:fill]
            base += pos
            fill -= pos
            pos = 0
            if fill == len(data):  # a line longer than the buffer
                view.release()
                data.extend(bytes(len(data)))
                view = memoryview(data)
            got = self._fill(view[fill:])
            fill += got
            eof = got == 0
        if row:
            done += row
            if progress is not None:
                progress(base + pos, self.size, done)
            yield chunk(outs, lines, row, done - row)

    def read(self, keys: Sequence[str], progress: Optional[Progress] = None) -> Chunk:
        """Every row of the columns keys, as one chunk."""
        parts = list(self.chunks(keys, progress=progress))
        if not parts:
            return Chunk(keys, np.empty((0, len(keys))), np.empty(0, np.int64), 0)
        return Chunk(keys, np.concatenate([p.data for p in parts]),
                     np.concatenate([p.lines for p in parts]), 0)

    def _error(self, err: int, buf: bytes, pos: int, line: int, field: int,
               row: int) -> CsvError:
        eol = buf.find(b"\n", pos)
        text = buf[pos:eol if eol >= 0 else len(buf)].decode("utf-8", "replace").rstrip("\r")
        where = f"{self.name}: line {line} (data row {row})"
        if err == _csv.E_FIELDS:
            n = len(next(csv.reader([text], delimiter=self.delimiter)))
            return CsvError(f"{where} has {n} fields, the header (line {self.header_line}) "
                            f"has {len(self.header)}", line, row)
        if err == _csv.E_QUOTE:
            return CsvError(f"{where}: a quoted field is not closed on its line", line, row)
        fields = next(csv.reader([text], delimiter=self.delimiter))
        cell = fields[field] if field < len(fields) else ""
        hint = ""
        if "," in cell and self.delimiter != ",":
            hint = " (a decimal comma? write decimal points)"
        return CsvError(f"{where}, column {self.header[field]!r}: not a number: {cell!r}"
                        + hint, line, row)


# ---- writing -------------------------------------------------------------------------


def _formats(formats: Sequence[str]) -> Tuple[bytes, np.ndarray]:
    kinds, precs = [], []
    for f in formats:
        if f == "%d":
            kinds.append("d")
            precs.append(0)
            continue
        if not (f.startswith("%.") and f[-1] in "fg" and f[2:-1].isdigit()):
            raise ValueError(f"format_rows: unsupported format {f!r}")
        kinds.append(f[-1])
        precs.append(int(f[2:-1]))
    return "".join(kinds).encode(), np.array(precs, np.int32)


# the column types pyfusion._csv reads as they are (any other is converted to float64)
_DIRECT = {np.dtype(t) for t in (np.float64, np.float32, np.int8, np.int16, np.int32, np.int64,
                                 np.uint8)}


def _column(c: Any) -> np.ndarray:
    a = np.asarray(c)
    if a.dtype not in _DIRECT or a.ndim != 1:
        a = np.asarray(a, dtype=np.float64)
    return a


def format_rows(columns: Sequence[np.ndarray], formats: Sequence[str],
                scales: Optional[Sequence[Optional[float]]] = None) -> bytes:
    """Rows of CSV text (each ending in a newline) from equally long columns
    and a %-format per column ('%.6f', '%.9g', '%d'), exactly as
    ``fmt % value`` would print each value (as a float64; '%d' prints the
    integer part). scales: a factor per column (or None), by which the
    float64 value is multiplied first (180 / pi prints what np.degrees
    gives)."""
    kinds, precs = _formats(formats)
    n = len(columns[0]) if columns else 0
    return _csv.format_rows([_column(c) for c in columns], kinds, precs, n, 44, scales)


class RowWriter:
    """format_rows into a buffer kept from one chunk to the next; the text
    of a call is valid until the next (one thread at a time)."""

    def __init__(self, formats: Sequence[str],
                 scales: Optional[Sequence[Optional[float]]] = None) -> None:
        self.kinds, self.precs = _formats(formats)
        self.scales = None if scales is None else list(scales)
        self._f = _csv.Formatter()

    def format(self, columns: Sequence[np.ndarray]) -> memoryview:
        n = len(columns[0]) if len(columns) else 0
        return self._f.format([_column(c) for c in columns], self.kinds, self.precs, n, 44,
                              self.scales)


def write_header(out: IO[bytes], names: Sequence[str]) -> None:
    out.write((",".join(names) + "\n").encode())
