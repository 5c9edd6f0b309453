"""Reading TSPLIB instances and tours (:func:`read`, :func:`loads`, :func:`read_tour`, :func:`loads_tour`)."""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TypeVar

import numpy as np

from covtsp.errors import InstanceError, TSPLIBError, shorten
from covtsp.instance import Instance, cost_limit
from covtsp.tsplib.files import path_argument, read_text
from covtsp.tsplib.header import START_RE, Parsed, choice, dimension, line_at, scan
from covtsp.tsplib.metrics import KERNEL_METRICS, METRIC_TEMPORARIES, METRICS, metric_matrix
from covtsp.tsplib.sections import FORMATS, coords, explicit, node_ids, numbers, require_memory

_INSTANCE_TYPES = ("TSP", "ATSP")
_OTHER_TYPES = ("TOUR", "CVRP", "SOP", "HCP")  # valid TSPLIB, but no instance we solve


_OTHER_WEIGHT_TYPES = ("EUC_3D", "MAN_3D", "MAX_3D", "GEOM", "XRAY1", "XRAY2", "SPECIAL")
_DISPLAY_TYPES = ("COORD_DISPLAY", "TWOD_DISPLAY", "NO_DISPLAY")


_INSTANCE_SECTIONS = ("NODE_COORD_SECTION", "EDGE_WEIGHT_SECTION", "DISPLAY_DATA_SECTION")


_DIGITS_RE = re.compile(r"[0-9]+")

_T = TypeVar("_T")


def read(path: str | os.PathLike[str]) -> Instance:
    """Read a TSPLIB TSP or ATSP file.

    Parameters
    ----------
    path
        The ``.tsp`` / ``.atsp`` file.

    Returns
    -------
    Instance
        Costs as float64 (diagonal 0), ``coords`` from DISPLAY_DATA_SECTION or else
        NODE_COORD_SECTION, ``comment`` from the COMMENT lines, ``start`` from a
        ``COMMENT : start_node=K`` line (K 1-based), and ``meta`` holding the header
        fields as strings plus ``"source"`` (the path).

    Raises
    ------
    TSPLIBError
        For any problem with the file, with the file name and, where one applies,
        the line.
    """
    name = path_argument(path, "read")
    text, raw = read_text(name, tour=False)
    return _guarded(name, lambda: _build_instance(scan(text, name, raw)))


@dataclass(frozen=True, eq=False)
class CoordinateFile:
    """A TSPLIB file whose costs a coordinate metric defines, read without its n x n matrix
    (:func:`read_lazy`).

    ``name``, ``n``, ``start``, ``comment`` and ``meta`` are what :func:`read`'s Instance
    would hold; ``points`` are the NODE_COORD_SECTION coordinates the metric is computed
    from (``n x 2``); ``has_display`` whether the file has DISPLAY_DATA_SECTION (the
    Instance's ``coords`` then come from there). Every metric here is symmetric and
    integer-valued, and the reader has checked that its costs are finite and within
    :func:`covtsp.instance.cost_limit`. :meth:`instance` builds the Instance.
    """

    name: str
    n: int
    weight_type: str
    points: np.ndarray = field(repr=False)
    start: int
    comment: str
    meta: Mapping[str, str] = field(repr=False)
    has_display: bool
    _parsed: Parsed = field(repr=False)

    @property
    def is_symmetric(self) -> bool:
        return True

    @property
    def is_integral(self) -> bool:
        return True

    def instance(self) -> Instance:
        """The file's :class:`~covtsp.instance.Instance` (its matrix computed now)."""
        return _guarded(self._parsed.path, lambda: _build_instance(self._parsed))


def read_lazy(path: str | os.PathLike[str]) -> Instance | CoordinateFile:
    """Read a TSPLIB TSP or ATSP file, without its matrix when coordinates define it.

    A file whose EDGE_WEIGHT_TYPE is one of :data:`covtsp.tsplib.metrics.KERNEL_METRICS`
    (EUC_2D, CEIL_2D, MAN_2D, MAX_2D, ATT) gives a :class:`CoordinateFile`: header and
    coordinates checked as :func:`read` checks them (the same errors, the same refusal
    of a matrix that would not fit), but no ``8 n^2`` bytes (usa13509: 1.46 GB, whose
    first touch alone takes seconds). Costs so large that :func:`read` might refuse them
    (a bounding box beyond :func:`covtsp.instance.cost_limit`), and every other file,
    give :func:`read`'s Instance.
    """
    name = path_argument(path, "read_lazy")
    text, raw = read_text(name, tour=False)
    return _guarded(name, lambda: _build_lazy(scan(text, name, raw)))


def _build_lazy(parsed: Parsed) -> Instance | CoordinateFile:
    _, n, weight_type = _checked_header(parsed)
    if weight_type not in KERNEL_METRICS:
        return _build_instance(parsed)
    xy = _metric_coords(parsed, n, weight_type)
    # every metric here is at most |dx| + |dy| + 1 (the rounding): the bounding box's
    # sides bound every cost (with room for the float rounding of dx, dy); beyond the
    # limit, read() decides (it may refuse the file)
    with np.errstate(over="ignore", invalid="ignore"):
        reach = float(np.ptp(xy[:, 0]) + np.ptp(xy[:, 1])) * (1.0 + 1e-9) + 1.0
    if not reach <= cost_limit(n):
        return _build_instance(parsed)
    display = parsed.sections.get("DISPLAY_DATA_SECTION")
    if display is not None:
        coords(parsed, display, n)  # checked as read() checks it
    comment, start = _comment_and_start(parsed, n)
    xy.flags.writeable = False
    return CoordinateFile(
        name=parsed.header.get("NAME", Path(parsed.path).stem),
        n=n,
        weight_type=weight_type,
        points=xy,
        start=start,
        comment=comment,
        meta=MappingProxyType(_meta(parsed)),
        has_display=display is not None,
        _parsed=parsed,
    )


def loads(text: str, path: str = "<string>") -> Instance:
    """Parse TSPLIB TSP/ATSP text.

    Parameters
    ----------
    text
        The file's contents.
    path
        Where the text came from: named in error messages and ``meta["source"]``, and
        the instance's name when the text has no NAME.

    See :func:`read` for what the instance holds and what is raised.
    """
    if not isinstance(text, str):
        raise TypeError(f"loads() expects str, got {type(text).__name__}")
    return _guarded(path, lambda: _build_instance(scan(text, path)))


def read_tour(path: str | os.PathLike[str]) -> np.ndarray:
    """Read a TSPLIB ``.tour`` file.

    Parameters
    ----------
    path
        The ``.tour`` file (one tour, TOUR_SECTION ended by -1; DIMENSION, -1 and EOF
        may be missing).

    Returns
    -------
    numpy.ndarray
        The tour as 0-based int64 node ids (TSPLIB files number nodes from 1).

    Raises
    ------
    TSPLIBError
        If the file is not one tour visiting nodes ``1..DIMENSION`` once each
        (without DIMENSION, ``1..`` the number of ids).
    """
    name = path_argument(path, "read_tour")
    text, raw = read_text(name, tour=True)
    return _guarded(name, lambda: _build_tour(scan(text, name, raw)))


def loads_tour(text: str, path: str = "<string>") -> np.ndarray:
    """Parse TSPLIB tour text (``path`` names it in messages); see :func:`read_tour`."""
    if not isinstance(text, str):
        raise TypeError(f"loads_tour() expects str, got {type(text).__name__}")
    return _guarded(path, lambda: _build_tour(scan(text, path)))


def _guarded(path: str, parse: Callable[[], _T]) -> _T:
    """Run ``parse`` so that only TSPLIBError leaves it.

    The parser checks all it knows to check; this backstop keeps the promise that no
    raw Python exception escapes for whatever it missed.
    """
    try:
        return parse()
    except TSPLIBError:
        raise
    except InstanceError as exc:
        raise TSPLIBError(exc.message, path) from exc
    except MemoryError:
        raise TSPLIBError("not enough memory to hold this instance", path) from None
    except (ValueError, LookupError, ArithmeticError) as exc:
        raise TSPLIBError(f"could not parse the file ({type(exc).__name__}: {exc})", path) from exc


def _checked_header(parsed: Parsed) -> tuple[str, int, str]:
    """TYPE, DIMENSION and EDGE_WEIGHT_TYPE of an instance file, and its sections, checked."""
    kind = parsed.header.get("TYPE")
    if kind in _OTHER_TYPES:
        hint = " (tour files are read with read_tour)" if kind == "TOUR" else ""
        message = f"unsupported TYPE {shorten(kind)}{hint}: covtsp reads instances of TYPE TSP and ATSP"
        raise parsed.fail(message, parsed.line_of("TYPE"))
    kind = choice(parsed, "TYPE", _INSTANCE_TYPES)
    n = dimension(parsed, minimum=2)
    weight_type = choice(parsed, "EDGE_WEIGHT_TYPE", ("EXPLICIT", *METRICS), _OTHER_WEIGHT_TYPES)
    parsed.check_sections(_INSTANCE_SECTIONS, "TSP/ATSP files (TOUR_SECTION in tour files)")
    if "NODE_COORD_TYPE" in parsed.header:
        choice(parsed, "NODE_COORD_TYPE", ("TWOD_COORDS",), ("THREED_COORDS", "NO_COORDS"))
    if "DISPLAY_DATA_TYPE" in parsed.header:
        choice(parsed, "DISPLAY_DATA_TYPE", _DISPLAY_TYPES)
    if weight_type == "EXPLICIT" and "EDGE_WEIGHT_FORMAT" not in parsed.header:
        formats = ", ".join(FORMATS)
        message = f"EDGE_WEIGHT_TYPE EXPLICIT needs 'EDGE_WEIGHT_FORMAT : <format>', one of {formats}"
        raise parsed.fail(message, parsed.line_of("EDGE_WEIGHT_TYPE"))
    if weight_type != "EXPLICIT" and "EDGE_WEIGHT_SECTION" in parsed.sections:
        message = (
            f"EDGE_WEIGHT_SECTION given, but EDGE_WEIGHT_TYPE {weight_type} "
            "computes the weights from coordinates"
        )
        raise parsed.fail(message, parsed.sections["EDGE_WEIGHT_SECTION"].line)
    return kind, n, weight_type


def _metric_coords(parsed: Parsed, n: int, weight_type: str) -> np.ndarray:
    """The NODE_COORD_SECTION of a coordinate metric, after checking that its matrix fits."""
    # checked before the coordinates are read: the matrix is what takes the memory
    what = f"the {n} x {n} {weight_type} matrix computed from the coordinates"
    require_memory(parsed, 8 * n * n + METRIC_TEMPORARIES, what, parsed.line_of("DIMENSION"))
    return coords(parsed, parsed.section("NODE_COORD_SECTION", f"EDGE_WEIGHT_TYPE {weight_type}"), n)


def _meta(parsed: Parsed) -> dict[str, str]:
    meta = dict(parsed.header)
    if parsed.comments:
        meta["COMMENT"] = "\n".join(v for _, v in parsed.comments)
    meta["source"] = parsed.path
    return meta


def _build_instance(parsed: Parsed) -> Instance:
    kind, n, weight_type = _checked_header(parsed)
    node_xy = None
    if weight_type == "EXPLICIT":
        fmt = choice(parsed, "EDGE_WEIGHT_FORMAT", FORMATS, ("FUNCTION",))
        costs = explicit(parsed, parsed.section("EDGE_WEIGHT_SECTION", "EDGE_WEIGHT_TYPE EXPLICIT"), n, fmt)
    else:
        node_xy = _metric_coords(parsed, n, weight_type)
        costs = metric_matrix(weight_type, node_xy)
    if node_xy is None and "NODE_COORD_SECTION" in parsed.sections:
        node_xy = coords(parsed, parsed.sections["NODE_COORD_SECTION"], n)
    display = parsed.sections.get("DISPLAY_DATA_SECTION")

    # the matrix is this reader's own: zero its diagonal and freeze it, so that the
    # Instance shares it instead of copying (half the peak memory of a large file)
    np.fill_diagonal(costs, 0.0)
    costs.flags.writeable = False
    comment, start = _comment_and_start(parsed, n)
    inst = Instance(
        name=parsed.header.get("NAME", Path(parsed.path).stem),
        costs=costs,
        start=start,
        # display data is what the file asks plots to show; node coordinates otherwise
        coords=node_xy if display is None else coords(parsed, display, n),
        comment=comment,
        meta=_meta(parsed),
    )
    if kind == "TSP" and not inst.is_symmetric:
        i, j = np.argwhere(inst.costs != inst.costs.T)[0]
        message = (
            f"TYPE TSP needs a symmetric matrix, found weight({i + 1},{j + 1}) = {inst.costs[i, j]:g} "
            f"but weight({j + 1},{i + 1}) = {inst.costs[j, i]:g} (use TYPE ATSP)"
        )
        raise parsed.fail(message, parsed.line_of("TYPE"))
    return inst


def _comment_and_start(parsed: Parsed, n: int) -> tuple[str, int]:
    """Split the COMMENT lines into free text and the ``start_node=K`` convention."""
    lines: list[str] = []
    start, start_line = None, 0
    for pos, text in parsed.comments:
        m = START_RE.fullmatch(text)
        if m is None:
            lines.append(text)
            continue
        line = line_at(parsed.text, pos)
        if not _DIGITS_RE.fullmatch(m[1]) or len(m[1]) > 30 or not 1 <= int(m[1]) <= n:
            message = f"COMMENT start_node: expected a node number 1..{n}, found {shorten(m[1])}"
            raise parsed.fail(message, line)
        if start is not None and start != int(m[1]) - 1:
            message = f"start_node given twice with different values (first at line {start_line})"
            raise parsed.fail(message, line)
        start, start_line = int(m[1]) - 1, line
    return "\n".join(lines), start or 0


def _build_tour(parsed: Parsed) -> np.ndarray:
    kind = parsed.header.get("TYPE")
    if kind is not None and kind != "TOUR":
        raise parsed.fail(f"expected TYPE TOUR in a tour file, found {shorten(kind)}", parsed.line_of("TYPE"))
    parsed.check_sections(("TOUR_SECTION",), "tour files")
    sec = parsed.section("TOUR_SECTION", "a tour file")
    values = numbers(parsed, sec)
    stop = np.flatnonzero(values == -1)
    if stop.size:
        k = int(stop[0])
        if k + 1 < values.size:
            message = (
                "TOUR_SECTION: expected EOF after the tour's closing -1 (one tour per file), "
                f"found {values[k + 1]:g}"
            )
            raise parsed.fail(message, int(sec.token_lines()[k + 1]))
        values = values[:k]
    if values.size == 0:
        raise parsed.fail("TOUR_SECTION: expected node numbers, found none", sec.line)
    # DIMENSION is optional here: a tour without it is a permutation of 1..its length
    n = dimension(parsed, minimum=1) if "DIMENSION" in parsed.header else values.size
    return node_ids(parsed, sec, values, n, stride=1) - 1
