"""Rows of a result as CSV text in C (``fdsc_format.c``): every value as Python's ``repr()`` writes it, so
the file is byte for byte the one :meth:`cosim.results.SimulationResult.write_csv` writes in Python, about
ten times faster (repr() of 17-digit doubles is most of the time of writing a long run's CSV)."""

from __future__ import annotations

import ctypes
import logging
from typing import IO, Any

import numpy as np

from .library import LoopBuildError, load_library

log = logging.getLogger(__name__)

MAX_TEXT = 25
"""Longest value text and its separator (``-2.2250738585072014e-308,``) [bytes]."""
CHUNK_ROWS = 8192
"""Rows formatted per call (the buffer is CHUNK_ROWS * (columns * MAX_TEXT + 2) bytes)."""

_FUNCTION: list[Any] = []


def _formatter(build: bool = False) -> Any:
    """``fdsc_format_rows`` of the library, when it is built (by ``fdsc build`` or a compiled run: writing a
    CSV never compiles anything unless ``build``); None otherwise."""
    if not _FUNCTION:
        try:
            function = load_library(build=build).fdsc_format_rows
        except (LoopBuildError, OSError) as exc:  # not built, no FMI headers, an unreadable build folder
            log.debug("writing CSV rows in Python: %s", exc)
            return None
        function.argtypes = [
            ctypes.c_void_p,
            ctypes.c_longlong,
            ctypes.c_longlong,
            ctypes.c_void_p,
            ctypes.c_longlong,
        ]
        function.restype = ctypes.c_longlong
        _FUNCTION.append(function)
    return _FUNCTION[0]


def _format(function: Any, rows: np.ndarray, buffer: np.ndarray) -> memoryview:
    n_rows, n_columns = rows.shape
    length = function(rows.ctypes.data, n_rows, n_columns, buffer.ctypes.data, len(buffer))
    if length < 0:
        raise RuntimeError("fdsc_format_rows refused its buffer")
    return memoryview(buffer.data)[:length]


def _prepare(rows: np.ndarray, build: bool = False) -> tuple[Any, np.ndarray, int]:
    function = _formatter(build)
    if function is None:
        raise LoopBuildError("the CSV formatter is not available (no native library)")
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    if rows.ndim != 2:
        raise ValueError(f"rows must be 2-D, got shape {rows.shape}")
    return function, rows, rows.shape[1] * MAX_TEXT + 2


def format_rows(rows: np.ndarray) -> bytes:
    """CSV lines of ``rows`` (2-D float64): values as repr(), ',' between, '\\r\\n' after each row (the
    library is built first if need be)."""
    function, rows, line = _prepare(rows, build=True)
    buffer = np.empty(max(1, len(rows) * line), dtype=np.uint8)
    return bytes(_format(function, rows, buffer))


def write_rows(handle: IO[str], rows: np.ndarray) -> bool:
    """Write ``rows`` as CSV lines to the text file ``handle``; False (nothing written) without the library."""
    if _formatter() is None:
        return False
    function, rows, line = _prepare(rows)
    buffer = np.empty(max(1, min(len(rows), CHUNK_ROWS) * line), dtype=np.uint8)
    raw = getattr(handle, "buffer", None)  # a text file's binary layer: the ASCII bytes go there directly
    handle.flush()
    for start in range(0, len(rows), CHUNK_ROWS):
        chunk = _format(function, rows[start : start + CHUNK_ROWS], buffer)
        if raw is not None:
            raw.write(chunk)
        else:
            handle.write(bytes(chunk).decode("ascii"))
    return True


def write_rows_binary(raw: IO[bytes], rows: np.ndarray) -> bool:
    """Write ``rows`` as CSV lines to the binary file ``raw``; False (nothing written) without the library."""
    if _formatter() is None:
        return False
    function, rows, line = _prepare(rows)
    buffer = np.empty(max(1, min(len(rows), CHUNK_ROWS) * line), dtype=np.uint8)
    for start in range(0, len(rows), CHUNK_ROWS):
        raw.write(_format(function, rows[start : start + CHUNK_ROWS], buffer))
    return True
