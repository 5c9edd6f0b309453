"""Timings of the construction and local-search heuristics on 1000 random Euclidean cities.

Run with ``python -m pytest benchmarks/test_bench_heuristics.py -q -s`` (prints the
numbers) or ``--benchmark-only`` for pytest-benchmark's table.

Targets (on the 2-core machine): ``greedy`` <= 50 ms, ``two-opt`` from greedy <= 0.7 s
and within 8 % of LKH-3's tour, ``or-opt`` <= 0.7 s. The time is the harness's
``SolveResult.runtime`` (numba kernels are compiled in ``warmup()``, outside the
clock), median over the benchmark rounds. LKH-3 (elkai, one run) gives the
reference length when installed; the quality check is skipped without it.
"""

from __future__ import annotations

import itertools
import statistics

import pytest

import covtsp
from covtsp.generators import random_euclidean

N = 1000
TARGET_S = {"greedy": 0.050, "greedy-edge": None, "two-opt": 0.7, "or-opt": 0.7}
TWO_OPT_GAP = 0.08


@pytest.fixture(scope="module")
def cities() -> covtsp.Instance:
    return random_euclidean(N, seed=1)


@pytest.fixture(scope="module")
def lkh_length(cities: covtsp.Instance) -> float | None:
    try:
        import elkai
    except ImportError:
        return None
    route = elkai.DistanceMatrix(cities.costs.astype(int).tolist()).solve_tsp(runs=1)
    return float(sum(cities.costs[a, b] for a, b in itertools.pairwise(route)))


@pytest.mark.parametrize("solver", list(TARGET_S))
def test_heuristic_runtime(benchmark, cities, solver):  # type: ignore[no-untyped-def]
    covtsp.registry.get(solver).warmup()
    covtsp.solve(cities, solver, bound=False)  # first call also fills numba's dispatch caches
    runtimes: list[float] = []

    def once():  # type: ignore[no-untyped-def]
        r = covtsp.solve(cities, solver, bound=False)
        runtimes.append(r.runtime)
        return r

    result = benchmark.pedantic(once, rounds=5, iterations=1)
    median = statistics.median(runtimes)
    benchmark.extra_info["harness_runtime_median_s"] = median
    benchmark.extra_info["cost"] = result.cost
    print(f"\n{solver}: cost {result.cost:.0f}, harness runtime median {median * 1000:.1f} ms")
    target = TARGET_S[solver]
    if target is not None:
        assert median <= target, f"{solver} took {median:.3f} s (target {target} s)"


def test_two_opt_quality_against_lkh(cities, lkh_length):  # type: ignore[no-untyped-def]
    if lkh_length is None:
        pytest.skip("elkai (LKH-3) not installed")
    r = covtsp.solve(cities, "two-opt", bound=False)
    gap = r.cost / lkh_length - 1.0
    print(f"\ntwo-opt from greedy: {r.cost:.0f} vs LKH-3 {lkh_length:.0f}: {100 * gap:.2f} % above")
    assert gap <= TWO_OPT_GAP
