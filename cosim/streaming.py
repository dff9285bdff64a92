"""Results streamed to their file while a run goes: CSV or HDF5, a temporary name, a sidecar that says how
the run ended.

A run writes ``<stem>.running<suffix>`` beside its output (``results.csv`` -> ``results.running.csv``) and
its sidecar ``<that>.json``, which says ``"status": "running"`` from the start. The recorder hands every
chunk of rows to :meth:`ResultsWriter.write`; the master flushes the file to the disk (``fsync``) at least
once a second of wall time and at every checkpoint. When the run ends, finished, interrupted or failed, the
sidecar gets its status (``finished``, ``interrupted at t = ... s``, ``failed at t = ... s: ...``) and
statistics and both files are renamed over the output and its sidecar: an older output is replaced only by
the new run's file, whole or partial, and never mistaken for it. A process that dies on the way (a crashing
FMU, SIGKILL, a power cut) leaves the ``.running`` file with every row up to its last flush and the sidecar
that still says ``running``; :func:`cosim.results.read_results` reads it and its ``status`` tells that the
run never finished.

A CSV line is written whole or is the torn last line of a killed process, which the reader drops. HDF5
(:class:`Hdf5Writer`, h5py): one compressed, chunked dataset per column under ``/results`` (MATLAB's and
Octave's ``h5read(file, '/results/plant.l1')``), the column order in ``/results``' attribute ``columns``,
the sidecar's JSON in the root's attributes ``metadata``, ``statistics`` and ``status``. The file is
written in HDF5's single-writer/multiple-reader mode (SWMR, HDF5 1.10 or later), whose writes keep the file
consistent on disk at every moment: a killed run's file is readable (``h5py.File(..., swmr=True)``, or after
``h5clear -s`` in tools that refuse a file still marked open) up to its last flush.
"""

from __future__ import annotations

import csv
import io
import json
import os
import queue
import threading
import zlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ResultsFileError
from .native_loop.text import write_rows_binary
from .results import HDF5_SUFFIXES, SimulationResult, sidecar_path, write_sidecar

RUNNING = "running"
"""The status of a run that has not ended (or whose process died)."""
HDF5_CHUNK = 131072
"""Rows per HDF5 chunk (of each column's dataset) at most."""
HDF5_BUFFER_BYTES = 64 << 20
"""The most the HDF5 writer buffers in one of its two buffers: one chunk of every column [bytes]."""
QUEUE_CHUNKS = 8
"""Chunks handed over to the background writer that may wait to be written."""
HDF5_LEVEL = 3
"""Deflate level of the HDF5 columns, after the byte shuffle (filters every HDF5 library has)."""


def running_path(path: Path) -> Path:
    """The name a run writes to before it ends: ``results.csv`` -> ``results.running.csv``."""
    return path.with_name(f"{path.stem}.running{path.suffix}")


class ResultsWriter:
    """Streams rows into ``running_path(path)`` and renames it over ``path`` when the run ends."""

    def __init__(self, path: Path, columns: list[str], metadata: dict[str, Any]) -> None:
        self.path = Path(path)
        self.temporary = running_path(self.path)
        self.columns = columns
        self.metadata = {**metadata, "status": RUNNING}
        self.rows = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._open()
        write_sidecar(self.temporary, self.metadata, {})

    def _open(self) -> None:
        raise NotImplementedError

    def write(self, rows: np.ndarray) -> None:
        """Append ``rows`` (a chunk handed on by the recorder)."""
        raise NotImplementedError

    def sync(self) -> None:
        """Push what was written to the disk (the rows survive a killed process and a power cut)."""
        raise NotImplementedError

    def _close(self, metadata: dict[str, Any], statistics: dict[str, Any]) -> None:
        raise NotImplementedError

    def discard(self) -> None:
        """Close and remove the temporary file and its sidecar (a run that never started)."""
        try:
            self._close(self.metadata, {})
        finally:
            self.temporary.unlink(missing_ok=True)
            sidecar_path(self.temporary).unlink(missing_ok=True)

    def finish(self, status: str, metadata: dict[str, Any], statistics: dict[str, Any]) -> Path:
        """Close the file with the run's ``status``, write its sidecar, rename both over the output."""
        metadata = {**metadata, "status": status}
        if status != "finished":
            metadata["partial"] = True
        self._close(metadata, statistics)
        write_sidecar(self.temporary, metadata, statistics)
        self.temporary.replace(self.path)
        sidecar_path(self.temporary).replace(sidecar_path(self.path))
        return self.path


class CsvWriter(ResultsWriter):
    """CSV text as :meth:`SimulationResult.write_csv` writes it, byte for byte, chunk by chunk."""

    def _open(self) -> None:
        self.handle = self.temporary.open("wb")
        header = io.StringIO(newline="")
        csv.writer(header).writerow(self.columns)
        self.handle.write(header.getvalue().encode())
        self.handle.flush()

    def write(self, rows: np.ndarray) -> None:
        offset = self.handle.tell()
        try:
            if not write_rows_binary(self.handle, rows):  # the text in C, or the same in Python
                text = io.StringIO(newline="")
                writer = csv.writer(text)
                for row in rows:
                    writer.writerow([repr(float(v)) for v in row])
                self.handle.write(text.getvalue().encode())
        except BaseException:  # an interrupt in the middle of a chunk: the chunk is written again later
            self.handle.seek(offset)
            self.handle.truncate()
            raise
        self.rows += len(rows)

    def sync(self) -> None:
        self.handle.flush()
        os.fsync(self.handle.fileno())

    def _close(self, metadata: dict[str, Any], statistics: dict[str, Any]) -> None:
        self.handle.close()


class Hdf5Writer(ResultsWriter):
    """One resizable, chunked, shuffled and deflate-compressed float64 dataset per column.

        The rows are gathered into chunks of :func:`hdf5_chunk_rows` rows (long chunks: the periodic parts of a
        signal repeat within one, which deflate finds), and each column's chunk is shuffled and compressed here,
        the columns on two threads (zlib releases the GIL) while the run goes on, then written as it is
    (``write_direct_chunk``): the
        file holds the standard shuffle + deflate chunks every HDF5 library reads. A flush before a chunk is
        full writes the part so far, padded, which the full chunk replaces later.
    """

    def _open(self) -> None:
        try:
            import h5py
        except ImportError:  # pragma: no cover - a dependency of fdsc
            raise ResultsFileError(f"writing {self.path} needs h5py, which is not installed") from None
        self.chunk_rows = hdf5_chunk_rows(len(self.columns))
        self.buffer = np.empty((self.chunk_rows, len(self.columns)))
        self.spare = np.empty_like(self.buffer)  # filled while the other is compressed
        self.pending: tuple[int, int, list[Any]] | None = None
        self.buffered = 0  # rows in the buffer: rows[chunk_start:] of the file
        self.chunk_start = 0
        self.h5py = h5py
        self.file = h5py.File(self.temporary, "w", libver="latest")  # HDF5 1.10 or later reads it
        group = self.file.create_group("results")
        group.attrs["columns"] = json.dumps(self.columns)
        self.datasets = [
            group.create_dataset(
                name,
                shape=(0,),
                maxshape=(None,),
                dtype="f8",
                chunks=(self.chunk_rows,),
                compression="gzip",
                compression_opts=HDF5_LEVEL,
                shuffle=True,
            )
            for name in self.columns
        ]
        self._attributes(self.metadata, {})
        self.file.swmr_mode = True  # from here the file on disk is consistent whenever the process dies
        self.file.flush()

    def _attributes(self, metadata: dict[str, Any], statistics: dict[str, Any]) -> None:
        kept = {key: value for key, value in metadata.items() if not getattr(value, "transient", False)}
        self.file.attrs["metadata"] = json.dumps(kept, default=str)
        self.file.attrs["statistics"] = json.dumps(statistics, default=str)
        self.file.attrs["status"] = str(metadata.get("status", RUNNING))

    def write(self, rows: np.ndarray) -> None:
        done = 0
        while done < len(rows):
            take = min(len(rows) - done, self.chunk_rows - self.buffered)
            self.buffer[self.buffered : self.buffered + take] = rows[done : done + take]
            self.buffered += take
            done += take
            if self.buffered == self.chunk_rows:  # compressed while the run goes on, written at the next
                self._drain()
                buffer = self.buffer
                self.pending = (
                    self.chunk_start,
                    self.chunk_rows,
                    [_pool().submit(_compress, buffer, i) for i in range(len(self.columns))],
                )
                self.buffer, self.spare = self.spare, buffer
                self.chunk_start += self.chunk_rows
                self.buffered = 0
        self.rows += len(rows)

    def _drain(self) -> None:
        """Write the chunk being compressed, once it is."""
        if self.pending is None:
            return
        start, n, futures = self.pending
        self.pending = None
        self._put(start, n, [future.result() for future in futures])

    def _put(self, start: int, n: int, compressed: list[bytes]) -> None:
        for dataset, data in zip(self.datasets, compressed):
            if dataset.shape[0] < start + n:
                dataset.resize((start + n,))
            dataset.id.write_direct_chunk((start,), data)

    def _write_chunk(self) -> None:
        """The chunk being compressed, then the part of the buffer so far, padded with zeros (a full
        chunk replaces it later)."""
        self._drain()
        if not self.buffered:
            return
        self.buffer[self.buffered :] = 0.0
        buffer = self.buffer
        compressed = list(_pool().map(lambda i: _compress(buffer, i), range(len(self.columns))))
        self._put(self.chunk_start, self.buffered, compressed)

    def sync(self) -> None:
        self._write_chunk()
        self.file.flush()
        os.fsync(self.file.id.get_vfd_handle())

    def _close(self, metadata: dict[str, Any], statistics: dict[str, Any]) -> None:
        self._write_chunk()
        self.file.close()
        self.file = self.h5py.File(self.temporary, "r+")  # attributes cannot change in SWMR mode
        self._attributes(metadata, statistics)
        self.file.close()


def _compress(buffer: np.ndarray, column: int) -> bytes:
    """One column of ``buffer`` as an HDF5 chunk: the byte shuffle, then deflate (zlib)."""
    values = np.ascontiguousarray(buffer[:, column])
    return zlib.compress(values.view(np.uint8).reshape(-1, 8).T.tobytes(), HDF5_LEVEL)


def hdf5_chunk_rows(n_columns: int) -> int:
    """Rows per HDF5 chunk: :data:`HDF5_CHUNK` or fewer, so that a chunk of every column fits in
    :data:`HDF5_BUFFER_BYTES`; at least 4096."""
    rows = HDF5_CHUNK
    while rows > 4096 and rows * n_columns * 8 > HDF5_BUFFER_BYTES:
        rows //= 2
    return rows


_POOL: list[ThreadPoolExecutor] = []


def _pool() -> ThreadPoolExecutor:
    if not _POOL:
        _POOL.append(ThreadPoolExecutor(2, thread_name_prefix="fdsc-hdf5"))
    return _POOL[0]


def open_writer(path: Path, columns: list[str], metadata: dict[str, Any]) -> ResultsWriter:
    """The streamed writer of ``path``'s format (by its suffix)."""
    cls = Hdf5Writer if Path(path).suffix.lower() in HDF5_SUFFIXES else CsvWriter
    return cls(Path(path), columns, metadata)


def stream_result(result: SimulationResult, path: Path) -> Path:
    """Write a whole result through the streamed writer of ``path``'s format."""
    writer = open_writer(path, result.columns, result.metadata)
    for start in range(0, len(result.rows), HDF5_CHUNK):
        writer.write(result.rows[start : start + HDF5_CHUNK])

    return writer.finish(result.status, result.metadata, result.statistics)


class BackgroundWriter:
    """A :class:`ResultsWriter` fed from a thread of its own, so that formatting, compressing, writing and
    ``fsync`` never hold up the run (a paced run's steps go on while a chunk is written).

    The run hands over copies of its chunks through a queue of :data:`QUEUE_CHUNKS` (bounded memory: a run
    faster than its disk waits); :meth:`finish` and :meth:`discard` wait for the thread to write everything
    handed over. An error in the thread is raised at the next call.
    """

    def __init__(self, writer: ResultsWriter) -> None:
        self.writer = writer
        self.queue: queue.Queue[tuple[str, np.ndarray | None]] = queue.Queue(QUEUE_CHUNKS)
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, name="fdsc-results", daemon=True)
        self.thread.start()

    @property
    def path(self) -> Path:
        return self.writer.path

    def _run(self) -> None:
        while True:
            operation, rows = self.queue.get()
            if operation == "stop":
                return
            if self.error is not None:
                continue
            try:
                if operation == "write":
                    assert rows is not None
                    self.writer.write(rows)
                else:
                    self.writer.sync()
            except BaseException as exc:  # noqa: BLE001 - raised in the run's thread at its next call
                self.error = exc

    def _check(self) -> None:
        if self.error is not None:
            error, self.error = self.error, None
            raise error

    def write(self, rows: np.ndarray) -> None:
        self._check()
        self.queue.put(("write", rows.copy()))

    def sync(self) -> None:
        self._check()
        self.queue.put(("sync", None))

    def _stop(self) -> None:
        if self.thread.is_alive():
            self.queue.put(("stop", None))
            self.thread.join()

    def finish(self, status: str, metadata: dict[str, Any], statistics: dict[str, Any]) -> Path:
        self._stop()
        self._check()
        return self.writer.finish(status, metadata, statistics)

    def discard(self) -> None:
        self._stop()
        self.writer.discard()
