"""TSPLIB reading and writing: ``.tsp`` / ``.atsp`` instances and ``.tour`` files.

Reading follows the TSPLIB95 format description (Reinelt, 1995): a header of
``KEY : VALUE`` lines, then data sections. Supported are TYPE TSP and ATSP (and
TOUR for :func:`read_tour`), EDGE_WEIGHT_TYPE EXPLICIT in all nine matrix formats,
and the 2D coordinate metrics EUC_2D, CEIL_2D, ATT, GEO, MAN_2D and MAX_2D computed
exactly as the format description prescribes.

Every problem with a file raises :class:`~covtsp.errors.TSPLIBError` naming the
file, the line (where one applies), what was expected and what was found (long
tokens shortened); no other exception escapes the readers.

Files are opened through :mod:`covtsp.safeio`: only regular files are read (a FIFO,
device, socket or directory is refused before anything opens it), and no read is
unbounded. A file above :data:`SMALL_FILE_BYTES` is read only as far as its header
can need: DIMENSION and the format give the count of numbers, each allowed
:data:`BYTES_PER_NUMBER` bytes. A matrix computed from coordinates is refused when its
``n x n x 8`` bytes exceed the memory available, rather than at a fixed size.

Writing always produces EXPLICIT FULL_MATRIX files whose numbers read back as the
identical float64 matrix, through :func:`covtsp.safeio.atomic_open`: only a missing
path or a regular file is replaced (never a link, device or FIFO), and the target
shows the old file or the complete new one.

The modules, each one responsibility: :mod:`~covtsp.tsplib.files` (the bytes of a file,
read no further than its header can need), :mod:`~covtsp.tsplib.header` (the scan into
header fields and sections), :mod:`~covtsp.tsplib.sections` (numbers, edge weights,
coordinates), :mod:`~covtsp.tsplib.metrics` (the coordinate metrics),
:mod:`~covtsp.tsplib.reader` (instances and tours), :mod:`~covtsp.tsplib.writer`, and
:mod:`~covtsp.tsplib.compiled` (when the compiled kernels are worth loading).
"""

from __future__ import annotations

from covtsp.tsplib.files import BYTES_PER_NUMBER, HEADER_BYTES, SMALL_FILE_BYTES, TOUR_WITHOUT_DIMENSION_BYTES
from covtsp.tsplib.reader import CoordinateFile, loads, loads_tour, read, read_lazy, read_tour
from covtsp.tsplib.writer import dumps, write, write_tour

__all__ = [
    "BYTES_PER_NUMBER",
    "CoordinateFile",
    "HEADER_BYTES",
    "SMALL_FILE_BYTES",
    "TOUR_WITHOUT_DIMENSION_BYTES",
    "dumps",
    "loads",
    "loads_tour",
    "read",
    "read_lazy",
    "read_tour",
    "write",
    "write_tour",
]
