"""Built-in solvers of covtsp (import package ``covtsp.solvers``).

This module is only the table of built-ins: solver modules are imported lazily by
:mod:`covtsp.registry` when a solver is first asked for, so ``import covtsp`` stays
light. Each value is ``"module:Class"``.
"""

BUILTINS: dict[str, str] = {
    "greedy": "covtsp.solvers.greedy:NearestNeighbour",
    "held-karp": "covtsp.solvers.held_karp:HeldKarp",
}
