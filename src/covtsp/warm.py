"""Compile every numba kernel covtsp ships, or load it from numba's on-disk cache.

Every kernel is compiled with ``cache=True``: the first process that compiles one writes
it next to its source (``__pycache__``), and every later process loads it in
milliseconds. :func:`warm_all` compiles them all at once, so that a test run (or an
image build) pays for compilation once, in one process, instead of in whichever worker or
CLI subprocess first needs a kernel (several of them at a time on a fresh checkout).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Collection

#: built-in solvers whose ``warmup`` only imports a back-end (CP-SAT, HiGHS/cvxpy, OR-Tools
#: routing): nothing of theirs is compiled, so :func:`warm_all` with ``kernels_only`` skips them
BACKEND_ONLY = frozenset({"cpsat", "milp", "ortools"})


def _targets(kernels_only: bool) -> list[tuple[str, Callable[[], None]]]:
    from covtsp import assignment, bounds, registry
    from covtsp.planning import costs
    from covtsp.solvers import BUILTINS

    found: list[tuple[str, Callable[[], None]]] = [
        ("tsplib", _warm_tsplib),
        ("assignment", assignment.warmup),
        ("bounds", bounds.warmup),
        ("planning.costs", costs.warmup),
        ("slam", _warm_slam),
    ]
    names = [n for n in sorted(BUILTINS) if not (kernels_only and n in BACKEND_ONLY)]
    found += [(f"solver {name}", registry.get(name).warmup) for name in names]
    return found


def _warm_tsplib() -> None:
    import numpy as np

    from covtsp import _tsplib_kernels as k

    x = np.zeros(2)
    k.metric_rows(k.EUC_2D, x, x.copy(), np.empty((2, 2)))
    text = np.frombuffer(b"1 2\n3 4\n", dtype=np.uint8)
    k.parse_plain_integers(text, np.empty(k.count_plain_integers(text), dtype=np.float64))
    rows = np.zeros((2, 2))
    if k.integral_for_text(rows):
        k.format_integer_rows(rows)
    # an Instance's checks above a few hundred nodes, on its read-only matrix
    from covtsp import _matrix_kernels as mk
    from covtsp.instance import read_only

    ro = read_only(rows)
    mk.is_symmetric(ro, 32)
    mk.is_integral(ro)


def _warm_slam() -> None:
    """The filter's kernels (a log's prediction steps and gated update) and the simulator's
    per-step record, on the array types the filter hands them."""
    import numpy as np

    from covtsp.slam import _ekf_kernels as k

    n = 5
    P = np.eye(n)
    x = np.array([[0.0], [0.0], [0.0], [3.0], [4.0]])[:, 0]  # the robot and one landmark, 5 m apart
    steps = np.ones(2)
    k.predict_steps(np.zeros(3), np.eye(3), 0.1, 0.1, np.zeros((2, 2)), steps, steps.copy(), np.empty((2, 6)))
    slots = np.zeros(1, dtype=np.int64)
    z = np.array([[5.0, 0.9]])
    k.gated_update(x, P, slots, z, np.eye(2), 9.0, np.empty(1, dtype=np.bool_), np.empty(1))
    k.history_stats(P, x, np.zeros(3), slots, True)
    k.pairwise_sum(np.ones(200))


def warm_all(
    *, kernels_only: bool = False, only: Collection[str] | None = None, skip: Collection[str] = ()
) -> dict[str, float]:
    """Compile (or load) every kernel; return seconds per part (the built-in solvers'
    ``warmup``, the bounds, the assignment solver and the SLAM leg-cost kernel).

    ``kernels_only`` skips the solvers in :data:`BACKEND_ONLY`, whose warm-up imports a
    back-end in this process and leaves nothing on disk for other processes. ``only`` / ``skip``:
    just these parts / all but these (the names of the returned dict), e.g. to compile in two
    processes at once.
    """
    seconds: dict[str, float] = {}
    for name, warm in _targets(kernels_only):
        if (only is not None and name not in only) or name in skip:
            continue
        t0 = time.perf_counter()
        warm()
        seconds[name] = time.perf_counter() - t0
    return seconds
