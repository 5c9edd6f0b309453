"""Cheap lower bounds on the (A)TSP, used to report gaps."""

from __future__ import annotations

import numpy as np


def assignment_bound(costs: np.ndarray) -> float:
    """Assignment-problem lower bound: cheapest successor assignment without self-loops.

    Every tour is an assignment (each node one successor, each one predecessor), so the
    optimal assignment's cost is a lower bound on the tour; it is the classical ATSP
    relaxation and is tight on many TSPLIB ATSP families.
    """
    from scipy.optimize import linear_sum_assignment

    c = np.array(costs, dtype=np.float64, copy=True)
    np.fill_diagonal(c, np.inf)
    rows, cols = linear_sum_assignment(c)
    return float(c[rows, cols].sum())
