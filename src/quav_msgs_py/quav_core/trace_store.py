"""Traces of any length in bounded memory: rows buffered in chunks, streamed to their sinks.

A run fills one row per control step in a :class:`ChunkBuffer`; each full chunk goes to its
sinks (the online summary, a :class:`RawTraceWriter` on disk, a :class:`MemorySink` for API
callers and tests) and the buffer is reused, so memory does not grow with the run's length.
On disk a trace is a directory with one raw little-endian file per array (``<name>.bin``,
appended chunk by chunk and flushed, so a killed writer leaves every complete row it wrote),
``layout.json`` (shape and dtype of a row of each array) and, once closed, ``meta.json``.
:func:`raw_to_npz` turns such a directory into the documented ``.npz`` one array at a time.
"""

import json
import os
import shutil
import zipfile
from typing import Callable, Iterator

import numpy as np

# (chunk arrays, step of the first row, number of rows) -> None; the arrays are reused after
# the call returns, so a sink copies what it keeps.
Sink = Callable[[dict[str, np.ndarray], int, int], None]
RowShapes = dict[str, tuple[tuple[int, ...], np.dtype]]
DEFAULT_CHUNK_ROWS = 1000
_COPY_BYTES = 16 * 2**20


class ChunkBuffer:
    """One chunk of rows of every array in ``shapes``, handed to ``sinks`` when full."""

    def __init__(self, shapes: RowShapes, sinks: list[Sink],
                 chunk_rows: int = DEFAULT_CHUNK_ROWS):
        if chunk_rows < 1:
            raise ValueError(f'chunk_rows must be positive, got {chunk_rows}')
        self.chunk_rows = chunk_rows
        self.arrays = {name: np.zeros((chunk_rows,) + shape, dtype=dtype)
                       for name, (shape, dtype) in shapes.items()}
        self.sinks = list(sinks)
        self.rows = 0
        self.first_step = 0

    def next_row(self) -> int:
        """Index in :attr:`arrays` of the next row to fill (flushes a full chunk first)."""
        if self.rows == self.chunk_rows:
            self.flush()
        row = self.rows
        self.rows += 1
        return row

    def flush(self) -> None:
        """Hand the rows filled so far to every sink."""
        if self.rows:
            view = {name: array[:self.rows] for name, array in self.arrays.items()}
            for sink in self.sinks:
                sink(view, self.first_step, self.rows)
        self.first_step += self.rows
        self.rows = 0

    @property
    def steps(self) -> int:
        """Rows filled in all."""
        return self.first_step + self.rows


def every_nth(sink: Sink, every: int) -> Sink:
    """``sink`` given only the rows of steps that are multiples of ``every``."""
    if every == 1:
        return sink

    def decimated(chunk, first_step, rows):
        start = (-first_step) % every
        if start < rows:
            sink({k: v[start:rows:every] for k, v in chunk.items()}, first_step + start,
                 len(range(start, rows, every)))
    return decimated


class MemorySink:
    """Keeps copies of every chunk; :meth:`arrays` joins them."""

    def __init__(self, shapes: RowShapes):
        self.shapes = shapes
        self.parts: list[dict[str, np.ndarray]] = []

    def __call__(self, chunk, first_step, rows) -> None:
        self.parts.append({k: v[:rows].copy() for k, v in chunk.items()})

    def arrays(self) -> dict[str, np.ndarray]:
        if not self.parts:
            return {k: np.zeros((0,) + s, dtype=d) for k, (s, d) in self.shapes.items()}
        return {k: np.concatenate([p[k] for p in self.parts]) for k in self.shapes}


class RawTraceWriter:
    """Appends chunks to one raw file per array in ``directory`` (created; must not hold
    another trace)."""

    def __init__(self, directory: str, shapes: RowShapes):
        self.directory = directory
        os.makedirs(directory, exist_ok=True)
        for stale in os.listdir(directory):
            os.remove(os.path.join(directory, stale))
        self.shapes = shapes
        layout = {k: {'shape': list(s), 'dtype': np.dtype(d).str} for k, (s, d) in shapes.items()}
        _write_json(os.path.join(directory, 'layout.json'), layout)
        self.files = {k: open(os.path.join(directory, k + '.bin'), 'wb') for k in shapes}
        self.rows = 0

    def __call__(self, chunk, first_step, rows) -> None:
        for name, stream in self.files.items():
            stream.write(np.ascontiguousarray(chunk[name][:rows]).tobytes())
            stream.flush()
        self.rows += rows

    def close(self, meta: dict | None = None) -> None:
        """Close the files and write ``meta.json`` (rows written and ``meta``)."""
        for stream in self.files.values():
            stream.close()
        self.files = {}
        _write_json(os.path.join(self.directory, 'meta.json'),
                    dict(meta or {}, rows=self.rows))


def _write_json(path: str, value) -> None:
    with open(path + '.partial', 'w', encoding='utf-8') as stream:
        json.dump(value, stream)
    os.replace(path + '.partial', path)


class RawTrace:
    """A trace directory written by :class:`RawTraceWriter`, read in chunks."""

    def __init__(self, directory: str):
        self.directory = directory
        with open(os.path.join(directory, 'layout.json'), encoding='utf-8') as stream:
            layout = json.load(stream)
        self.shapes: RowShapes = {k: (tuple(v['shape']), np.dtype(v['dtype']))
                                  for k, v in layout.items()}
        try:
            with open(os.path.join(directory, 'meta.json'), encoding='utf-8') as stream:
                self.meta: dict | None = json.load(stream)
        except (OSError, ValueError):
            self.meta = None     # the writer did not close: its complete rows still count
        self.rows = min((os.path.getsize(self._path(k)) // self._row_bytes(k)
                         for k in self.shapes), default=0)

    def _path(self, name: str) -> str:
        return os.path.join(self.directory, name + '.bin')

    def _row_bytes(self, name: str) -> int:
        shape, dtype = self.shapes[name]
        return max(1, int(np.prod(shape, dtype=np.int64)) * dtype.itemsize)

    def read(self, name: str, start: int, stop: int) -> np.ndarray:
        """Rows ``start:stop`` of array ``name``."""
        shape, dtype = self.shapes[name]
        stop = min(stop, self.rows)
        count = max(0, stop - start) * (self._row_bytes(name) // dtype.itemsize)
        data = np.fromfile(self._path(name), dtype=dtype, count=count,
                           offset=start * self._row_bytes(name))
        return data.reshape((-1,) + shape)

    def chunks(self, rows: int | None = None, chunk_rows: int = DEFAULT_CHUNK_ROWS
               ) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
        """(first row, arrays) of consecutive chunks of the first ``rows`` rows."""
        total = self.rows if rows is None else min(rows, self.rows)
        for start in range(0, total, chunk_rows):
            stop = min(total, start + chunk_rows)
            yield start, {k: self.read(k, start, stop) for k in self.shapes}


def raw_to_npz(directory: str, path: str, rows: int | None = None, extra=None) -> None:
    """Write the first ``rows`` rows of the raw trace in ``directory`` as an uncompressed
    ``.npz`` at ``path`` (through ``path.partial``), one array at a time; ``extra(names)``
    (given the arrays' names) returns more small arrays to store beside them."""
    raw = RawTrace(directory)
    total = raw.rows if rows is None else min(rows, raw.rows)
    tmp = path + '.partial'
    with zipfile.ZipFile(tmp, 'w', compression=zipfile.ZIP_STORED, allowZip64=True) as archive:
        for name, (shape, dtype) in raw.shapes.items():
            header = {'descr': np.lib.format.dtype_to_descr(dtype), 'fortran_order': False,
                      'shape': (total,) + shape}
            nbytes = total * raw._row_bytes(name)
            with archive.open(name + '.npy', 'w', force_zip64=True) as out, \
                    open(raw._path(name), 'rb') as src:
                np.lib.format.write_array_header_1_0(out, header)
                left = nbytes
                while left > 0:
                    block = src.read(min(_COPY_BYTES, left))
                    if not block:
                        raise OSError(f'{raw._path(name)} ended early')
                    out.write(block)
                    left -= len(block)
        for name, value in (extra(list(raw.shapes)) if extra is not None else {}).items():
            with archive.open(name + '.npy', 'w', force_zip64=True) as out:
                np.lib.format.write_array(out, np.asarray(value), allow_pickle=False)
    os.replace(tmp, path)


def remove_raw(directory: str) -> None:
    """Delete a raw trace directory."""
    shutil.rmtree(directory, ignore_errors=True)
