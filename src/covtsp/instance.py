"""The Instance: one (A)TSP problem as an n x n float64 cost matrix."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from covtsp.errors import InstanceError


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
        If the matrix is not square, ``n < 2``, an off-diagonal entry is not finite,
        ``start`` is out of range, or ``coords`` has the wrong shape.
    """

    name: str
    costs: np.ndarray
    start: int = 0
    coords: np.ndarray | None = None
    comment: str = ""
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        try:
            c = np.array(self.costs, dtype=np.float64, copy=True)
        except (TypeError, ValueError) as exc:
            raise InstanceError(f"instance {self.name!r}: cost matrix is not numeric ({exc})") from None
        if c.ndim != 2 or c.shape[0] != c.shape[1]:
            raise InstanceError(f"instance {self.name!r}: cost matrix must be square, got shape {c.shape}")
        n = c.shape[0]
        if n < 2:
            raise InstanceError(f"instance {self.name!r}: need at least 2 nodes, got {n}")
        np.fill_diagonal(c, 0.0)
        if not np.isfinite(c).all():
            i, j = np.argwhere(~np.isfinite(c))[0]
            raise InstanceError(
                f"instance {self.name!r}: cost[{i}, {j}] = {c[i, j]} is not finite "
                "(off-diagonal costs must be finite numbers)"
            )
        c.flags.writeable = False
        object.__setattr__(self, "costs", c)
        start = self.start
        if isinstance(start, (bool, np.bool_)) or not isinstance(start, (int, np.integer)):
            raise InstanceError(f"instance {self.name!r}: start node must be an integer, got {start!r}")
        if not 0 <= int(start) < n:
            raise InstanceError(f"instance {self.name!r}: start node {start} is out of range 0..{n - 1}")
        object.__setattr__(self, "start", int(start))
        if self.coords is not None:
            xy = np.array(self.coords, dtype=np.float64, copy=True)
            if xy.shape != (n, 2):
                raise InstanceError(
                    f"instance {self.name!r}: coords must have shape ({n}, 2), got {xy.shape}"
                )
            xy.flags.writeable = False
            object.__setattr__(self, "coords", xy)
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
            cached = bool(np.array_equal(self.costs, self.costs.T))
            object.__setattr__(self, "_is_symmetric", cached)
        return cached

    @property
    def is_integral(self) -> bool:
        """True when every cost is an integer value (TSPLIB files usually are)."""
        cached = self.__dict__.get("_is_integral")
        if cached is None:
            cached = bool(np.array_equal(self.costs, np.round(self.costs)))
            object.__setattr__(self, "_is_integral", cached)
        return cached

    def replace(self, **changes: Any) -> Instance:
        """Return a copy with some fields replaced (validated again)."""
        fields = {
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
