"""The Instance: one (A)TSP problem as an n x n float64 cost matrix."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from covtsp.errors import InstanceError, shorten


def read_only(a: np.ndarray) -> np.ndarray:
    """``a`` as a read-only array: itself when it is one, else a read-only view (no copy). The
    kernels read every matrix read-only, as an Instance's is: numba compiles a kernel once per
    array type, and a writable twin of a read-only array is a type of its own (a second compile
    of the same code)."""
    if not a.flags.writeable:
        return a
    view = a.view()
    view.flags.writeable = False
    return view


#: Each sum of up to ``2 n`` costs must stay finite: a tour sums n arcs, and the
#: solvers and bounds form sums and differences of such sums (a 2-opt delta, the
#: cost of two tours compared, the assignment duals).
SUM_TERMS_PER_NODE = 2
#: the largest |cost| every consumer accepts, whatever n: the assignment bound (which
#: every solver and ``covtsp info`` uses) sums costs only up to this magnitude, and
#: OR-Tools' integer scaling divides by it. The one validated range: the TSPLIB reader,
#: the Python API and every solver share it.
MAX_ABS_COST = 1e300
#: the lower edge of that range: a matrix whose largest |cost| is below it (all zero aside)
#: cannot be scaled to ordinary size (``1000 / 1e-306`` overflows)
MIN_LARGEST_COST = 1e-300
#: integers beyond this magnitude have no exact float64 (some are, most are rounded)
EXACT_INT_LIMIT = 2**53
_FLOAT_MAX = float(np.finfo(np.float64).max)
_BLOCK = 1 << 20  # entries per block of the checks below: bounds their temporaries


def _row_blocks(n: int) -> list[tuple[int, int]]:
    step = max(1, _BLOCK // max(n, 1))
    return [(lo, min(n, lo + step)) for lo in range(0, n, step)]


def _is_symmetric(c: np.ndarray, tile: int = 512) -> bool:
    """``c == c.T`` exactly, compared in square tiles.

    Tiles keep both operands in cache (a transposed row block strides across the whole
    matrix: 5x slower at n = 8,000) and bound the temporaries to a tile.
    """
    n = c.shape[0]
    for i in range(0, n, tile):
        for j in range(i, n, tile):
            if not np.array_equal(c[i : i + tile, j : j + tile], c[j : j + tile, i : i + tile].T):
                return False
    return True


def _real_matrix(value: Any, label: str, what: str) -> np.ndarray:
    """``value`` as an array of real numbers, refusing None, complex, text and objects."""
    if value is None:
        raise TypeError(f"{label}: {what} must be an array of real numbers, got None")
    try:
        a = value if isinstance(value, np.ndarray) else np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InstanceError(f"{label}: {what} is not a numeric array ({shorten(str(exc), 120)})") from None
    if a.dtype.kind == "c":
        raise InstanceError(
            f"{label}: {what} is complex: costs must be real numbers (the imaginary part would be dropped)"
        )
    if a.dtype.kind not in "biuf":
        raise InstanceError(
            f"{label}: {what} must hold real numbers (bool, int or float), got dtype {a.dtype} "
            "(convert it with numpy.asarray(..., dtype=float) first)"
        )
    return a


#: above this n the range and symmetry checks run compiled (covtsp._matrix_kernels): at
#: n = 13,509 numpy's blocks take 1 s of CPU for each, the compiled passes 0.2-0.4 s
_COMPILED_CHECKS_N = 2000


def _compiled() -> Any:
    try:
        from covtsp import _matrix_kernels
    except ImportError:  # pragma: no cover - numba is a dependency; numpy's blocks then
        return None
    return _matrix_kernels


def _largest_abs(c: np.ndarray, label: str) -> float:
    """``max |c|``, refusing a non-finite cost with its place."""
    n = c.shape[0]
    kernels = _compiled() if n > _COMPILED_CHECKS_N and c.dtype == np.float64 else None
    if kernels is not None:
        largest = float(kernels.largest_abs(c))
        if math.isfinite(largest):
            return largest
    largest = 0.0
    for lo, hi in _row_blocks(n):
        block = c[lo:hi]
        finite = np.isfinite(block)
        if not finite.all():
            i, j = np.argwhere(~finite)[0]
            raise InstanceError(
                f"{label}: cost[{lo + i}, {j}] = {block[i, j]} is not finite "
                "(off-diagonal costs must be finite numbers)"
            )
        largest = max(largest, float(np.abs(block).max()))
    return largest


def _check_costs(c: np.ndarray, label: str) -> float:
    """Every cost finite, and small enough that no sum of up to 2 n of them overflows;
    returns the largest ``|cost|``."""
    n = c.shape[0]
    largest = _largest_abs(c, label)
    terms = SUM_TERMS_PER_NODE * n
    if 0.0 < largest < MIN_LARGEST_COST:
        raise InstanceError(
            f"{label}: the largest |cost| is {largest:g}, below {MIN_LARGEST_COST:g}: solvers that scale "
            "the costs to an ordinary size (MILP, OR-Tools, LKH) cannot; rescale the costs"
        )
    limit = cost_limit(n)
    if largest > limit:
        i, j = np.unravel_index(int(np.argmax(np.abs(c))), c.shape)
        why = (
            f"a sum of {terms} costs of that size overflows to infinity (covtsp needs every sum of up "
            "to 2 n costs to be finite"
            if limit < MAX_ABS_COST
            else f"beyond {MAX_ABS_COST:g}, the largest cost every solver and bound accepts (the "
            "assignment bound and OR-Tools' scaling"
        )
        raise InstanceError(
            f"{label}: cost[{i}, {j}] = {c[i, j]:g} is too large: {why}, so |cost| <= {limit:.4g} "
            f"for n = {n}); rescale the costs"
        )
    return largest


def cost_limit(n: int) -> float:
    """The largest |cost| of an ``n``-node instance: ``min(1e300, float max / (2 n))``."""
    return min(MAX_ABS_COST, _FLOAT_MAX / (SUM_TERMS_PER_NODE * max(n, 1)))


def _check_exact_integers(a: np.ndarray, label: str) -> None:
    """Refuse 64-bit integers that float64 would round (beyond 2**53, not representable)."""
    if a.dtype.kind not in "iu" or a.dtype.itemsize < 8 or a.ndim != 2:
        return
    for lo, hi in _row_blocks(a.shape[0]):
        block = a[lo:hi]
        big = block > EXACT_INT_LIMIT
        if a.dtype.kind == "i":
            big |= block < -EXACT_INT_LIMIT
        if not big.any():
            continue
        values = block[big]
        f = values.astype(np.float64)
        top = 2.0**64 if a.dtype.kind == "u" else 2.0**63
        fits = (f < top) & (f >= -top)
        exact = fits & (np.where(fits, f, 0.0).astype(a.dtype) == values)
        if not exact.all():
            k = int(np.flatnonzero(~exact)[0])
            i, j = np.argwhere(big)[k]
            raise InstanceError(
                f"{label}: cost[{lo + i}, {j}] = {int(values[k])} has no exact float64 (integers beyond "
                f"2**53 = {EXACT_INT_LIMIT} are rounded, here to {int(f[k]) if fits[k] else f[k]}); covtsp "
                "refuses rounded costs: rescale them"
            )


@dataclass(frozen=True, eq=False)
class Instance:
    """An (A)TSP instance.

    Parameters
    ----------
    name
        Instance name (TSPLIB ``NAME``).
    costs
        ``n x n`` matrix, ``costs[i, j]`` the cost of the arc ``i -> j``. Stored as a
        read-only float64 copy whose diagonal is 0: the diagonal is ignored whatever it
        held (TSPLIB files put 0, 9999 or 1e8 there).
    start
        The start node (0-based); tours returned by :func:`covtsp.solve` begin here.
    coords
        Optional ``n x 2`` node coordinates (from NODE_COORD_SECTION or
        DISPLAY_DATA_SECTION), used for plots and written back as display data.
    comment
        Free-text comment (TSPLIB ``COMMENT``), e.g. provenance and known optimum.
    meta
        Further key/value metadata (other header fields, provenance).

    Raises
    ------
    InstanceError
        If the matrix is not square, ``n < 2``, is complex or not numeric, an
        off-diagonal entry is not finite or so large that a sum of ``2 n`` costs
        overflows (a tour's cost must be a finite number), ``start`` is out of range,
        or ``coords`` has the wrong shape.
    TypeError
        If ``costs`` is None or ``name`` / ``comment`` is not a str.

    Notes
    -----
    The overflow check is here, at construction, rather than in the harness: the
    Instance is what every bound, solver, writer and store trusts, and a matrix whose
    tour sums overflow breaks all of them (``inf - inf`` in a move's delta is NaN).
    """

    name: str
    costs: np.ndarray
    start: int = 0
    coords: np.ndarray | None = None
    comment: str = ""
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise TypeError(f"Instance name must be a str, got {type(self.name).__name__}")
        label = f"instance {shorten(self.name)}"
        c = _real_matrix(self.costs, label, "cost matrix")
        if c.ndim != 2 or c.shape[0] != c.shape[1]:
            raise InstanceError(f"{label}: cost matrix must be square, got shape {c.shape}")
        n = c.shape[0]
        if n < 2:
            raise InstanceError(f"{label}: need at least 2 nodes, got {n}")
        # A read-only float64 matrix that owns its memory (another Instance's, or one a
        # reader built for this instance) is already immutable as numpy allows: it is
        # shared, not copied, which halves the peak memory of a 10,000-node read.
        shared = (
            c is self.costs
            and c.dtype == np.float64
            and c.flags.c_contiguous
            and c.flags.owndata
            and not c.flags.writeable
            and not np.diagonal(c).any()
        )
        if not shared:
            _check_exact_integers(c, label)
            c = np.array(c, dtype=np.float64, order="C", copy=True)
            np.fill_diagonal(c, 0.0)
        largest = _check_costs(c, label)
        c.flags.writeable = False
        object.__setattr__(self, "costs", c)
        object.__setattr__(self, "_largest", (c, largest))
        start = self.start
        if isinstance(start, (bool, np.bool_)) or not isinstance(start, (int, np.integer)):
            raise InstanceError(f"{label}: start node must be an integer, got {shorten(start)}")
        if not 0 <= int(start) < n:
            raise InstanceError(f"{label}: start node {start} is out of range 0..{n - 1}")
        object.__setattr__(self, "start", int(start))
        if self.coords is not None:
            xy = np.array(_real_matrix(self.coords, label, "coords"), dtype=np.float64, copy=True)
            if xy.shape != (n, 2):
                raise InstanceError(f"{label}: coords must have shape ({n}, 2), got {xy.shape}")
            xy.flags.writeable = False
            object.__setattr__(self, "coords", xy)
        if not isinstance(self.comment, str):
            raise TypeError(f"Instance comment must be a str, got {type(self.comment).__name__}")
        object.__setattr__(self, "meta", MappingProxyType(dict(self.meta)))

    @property
    def n(self) -> int:
        """Number of nodes."""
        return int(self.costs.shape[0])

    @property
    def is_symmetric(self) -> bool:
        """True when ``costs[i, j] == costs[j, i]`` for every pair (exactly)."""
        cached = self.__dict__.get("_is_symmetric")
        if cached is None:
            kernels = _compiled() if self.n > _COMPILED_CHECKS_N else None
            if kernels is not None:
                cached = bool(kernels.is_symmetric(self.costs, 32))
            else:
                cached = _is_symmetric(self.costs)
            object.__setattr__(self, "_is_symmetric", cached)
        return cached

    @property
    def max_abs_cost(self) -> float:
        """The largest ``|cost|`` (off the diagonal, which is 0), found when the instance
        was made; recomputed should its matrix have been swapped behind its back."""
        cached = self.__dict__.get("_largest")
        if cached is not None and cached[0] is self.costs:
            return float(cached[1])
        return _largest_abs(self.costs, f"instance {shorten(self.name)}")

    @property
    def is_integral(self) -> bool:
        """True when every cost is an integer value (TSPLIB files usually are)."""
        cached = self.__dict__.get("_is_integral")
        if cached is None:
            c = self.costs
            kernels = _compiled() if self.n > _COMPILED_CHECKS_N else None
            if kernels is not None:
                cached = bool(kernels.is_integral(c))
            else:
                cached = all(np.array_equal(c[lo:hi], np.round(c[lo:hi])) for lo, hi in _row_blocks(self.n))
            object.__setattr__(self, "_is_integral", cached)
        return cached

    def replace(self, **changes: Any) -> Instance:
        """Return a copy with some fields replaced (validated again; an unchanged matrix is shared)."""
        fields: dict[str, Any] = {
            "name": self.name,
            "costs": self.costs,
            "start": self.start,
            "coords": self.coords,
            "comment": self.comment,
            "meta": dict(self.meta),
        }
        fields.update(changes)
        return Instance(**fields)

    def __repr__(self) -> str:
        kind = "symmetric" if self.is_symmetric else "asymmetric"
        return f"Instance(name={self.name!r}, n={self.n}, {kind}, start={self.start})"
