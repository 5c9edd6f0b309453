"""Reference tours of the heuristics that run on the compiled search kernels.

``reference_tours.json`` (next to this file) holds, per case, the instance generator
and its arguments, the solver, seed, ``max_iterations`` and params, and the tour,
cost, iteration count and message the solver produced. The tours were recorded from
the code *before* the kernels took typed workspaces (issue 16, item 4; commit
3ef9710 of branch ``kernels``), so a test that re-solves every case and compares
pins that the refactoring changed no behaviour. The eight ga cases on symmetric
instances (euclid12, euclid60, euclid250) were re-recorded for issue 17 item 4 (ga's
symmetric path: alpha-nearness neighbour lists, the lk memetic step from n = 200); the
other cases are unchanged. The three ga cases on euclid250 were re-recorded once more
when the Held-Karp ascent changed (issue 17 item 2: the dense Prim's node order, the
step schedule): the same bound with other penalties gives other alpha-nearness lists
(costs 12317/12302/12330 -> 12312/12301/12324). Re-recorded again for issue 17's
n = 1,000 table (ga on symmetric costs: the 2-opt Lin-Kernighan step, a population of 30
with the lk step, EAX subtours merged walked backwards too): five symmetric ga cases
changed (euclid12 / euclid60 / euclid250 lk: same costs, population 30 in the message;
euclid250 or-opt 12312 -> 12316, population 20 12324 -> 12311), every other case is
identical. Re-recorded once more for the 3-opt steps of the symmetric Lin-Kernighan
chains (population 20, breadth 3 / 1 with them): four symmetric ga lk cases changed
(euclid12 / euclid60 lk: same tours, population 20 in the message; euclid250 lk
12301 -> 12298, population 20 the same cost, another tour); every asymmetric case is
identical. Re-recorded for the asymmetric lk step's polish (or-opt / or-3opt and
re-costed 2-opt moves after every lk step, up to 2,000 nodes): four asymmetric ga cases
changed (uniform12 / clustered60 lk: same tours, other mutation counts in the message;
clustered60 lk from the patched population 5380 -> 5272; amat250 from nearest-neighbour
tours 1833664 -> 1831924); every symmetric case is identical. After a deliberate change of the
algorithms, re-record with ``python -m tests.solvers.data.reference_tours`` and say
so in the commit.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import covtsp
from covtsp import generators
from covtsp.instance import Instance

PATH = Path(__file__).with_name("reference_tours.json")

#: (generator, n, instance seed, extra generator kwargs)
_INSTANCES = {
    "uniform12": ("random_uniform_atsp", 12, 3, {}),
    "euclid12": ("random_euclidean", 12, 3, {}),
    "clustered60": ("clustered_atsp", 60, 5, {}),
    "euclid60": ("random_euclidean", 60, 5, {"rounding": "none"}),
    "amat250": ("amat", 250, 7, {}),
    "euclid250": ("random_euclidean", 250, 7, {}),
}


def _cases() -> list[dict[str, Any]]:
    cases: list[dict[str, Any]] = []
    iters = {12: 20, 60: 12, 250: 6}
    for key, (_, n, _, _) in _INSTANCES.items():
        for memetic in ("or-opt", "lk"):
            cases.append(
                {
                    "instance": key,
                    "solver": "ga",
                    "seed": 11,
                    "max_iterations": iters[n],
                    "params": {"memetic": memetic},
                }
            )
    # the other branches of the driver: no local search, restarts (keeping the best or not),
    # lk from nearest-neighbour tours, a given start tour, a small population
    cases += [
        {
            "instance": "clustered60",
            "solver": "ga",
            "seed": 2,
            "max_iterations": 10,
            "params": {"local_search": False},
        },
        {
            "instance": "euclid60",
            "solver": "ga",
            "seed": 3,
            "max_iterations": 12,
            "params": {"population": 12, "restart_generations": 2, "restart_keeps_best": True},
        },
        {
            "instance": "clustered60",
            "solver": "ga",
            "seed": 4,
            "max_iterations": 12,
            "params": {"population": 10, "restart_generations": 3, "memetic": "lk", "init": "patch"},
        },
        {"instance": "amat250", "solver": "ga", "seed": 5, "max_iterations": 5, "params": {"init": "nn"}},
        {
            "instance": "amat250",
            "solver": "ga",
            "seed": 6,
            "max_iterations": 5,
            "params": {},
            "initial": "reverse",
        },
        {
            "instance": "euclid250",
            "solver": "ga",
            "seed": 7,
            "max_iterations": 4,
            "params": {"population": 20, "mutation": False},
        },
    ]
    for key in ("clustered60", "euclid60", "amat250", "euclid250"):
        cases += [
            {"instance": key, "solver": "two-opt", "seed": 0, "max_iterations": None, "params": {}},
            {
                "instance": key,
                "solver": "two-opt",
                "seed": 0,
                "max_iterations": None,
                "params": {"strategy": "first"},
            },
            {
                "instance": key,
                "solver": "or-opt",
                "seed": 0,
                "max_iterations": None,
                "params": {"variant": "or-3opt"},
            },
            {
                "instance": key,
                "solver": "or-opt",
                "seed": 0,
                "max_iterations": None,
                "params": {"start": "two-opt"},
            },
            {"instance": key, "solver": "lk", "seed": 1, "max_iterations": None, "params": {"kicks": 40}},
            {
                "instance": key,
                "solver": "lk",
                "seed": 2,
                "max_iterations": None,
                "params": {"kicks": 40, "start": "patch"},
            },
        ]
    return cases


def instance(key: str) -> Instance:
    """The case's instance, rebuilt from its generator."""
    name, n, seed, kwargs = _INSTANCES[key]
    return getattr(generators, name)(n, seed, **kwargs)


def solve_case(case: dict[str, Any]) -> covtsp.SolveResult:
    """Solve one case exactly as it was recorded (no bound, no time limit)."""
    inst = instance(case["instance"])
    start = list(range(inst.n))[::-1] if case.get("initial") == "reverse" else None
    return covtsp.solve(
        inst,
        case["solver"],
        seed=case["seed"],
        max_iterations=case["max_iterations"],
        params=case["params"],
        initial_tour=start,
        bound=False,
    )


def load() -> list[dict[str, Any]]:
    """The recorded cases."""
    return json.loads(PATH.read_text())["cases"]


def record() -> None:
    """Solve every case and write ``reference_tours.json``."""
    out = []
    for case in _cases():
        r = solve_case(case)
        gen = _INSTANCES[case["instance"]]
        out.append(
            {
                **case,
                "generator": {"name": gen[0], "n": gen[1], "seed": gen[2], **gen[3]},
                "tour": list(r.tour),
                "cost": r.cost,
                "iterations": r.iterations,
                "message": r.message,
            }
        )
        print(case["instance"], case["solver"], case["params"], r.cost, r.iterations, r.runtime, r.message)
    doc = {"about": __doc__.strip().splitlines()[0], "cases": out}
    PATH.write_text(json.dumps(doc, separators=(",", ":")).replace('},{"instance"', '},\n{"instance"') + "\n")


if __name__ == "__main__":
    record()
