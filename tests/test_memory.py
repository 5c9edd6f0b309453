"""Memory in proportion (covtsp.memory): runs that would not fit are refused before they
start, with the estimate in the message; the reader refuses a matrix that cannot fit
before allocating it; the neighbour lists read the matrix in place."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import covtsp
from covtsp import memory, registry, safeio
from covtsp.bounds import ATSP_HELD_KARP_MAX_N
from covtsp.cli import main
from covtsp.instance import Instance, read_only
from covtsp.solver import Capabilities, SolveContext, SolverOutput, Status


def _instance(n: int, *, symmetric: bool, seed: int = 0) -> Instance:
    rng = np.random.default_rng(seed)
    c = rng.integers(1, 100, (n, n)).astype(float)
    if symmetric:
        c = np.triu(c, 1) + np.triu(c, 1).T
    return Instance(f"m{n}", c)


class _Hungry:
    """A solver declaring that it copies the matrix three times."""

    name: ClassVar[str] = "hungry"
    capabilities: ClassVar[Capabilities] = Capabilities(
        matrix_copies=3.0, matrix_copies_reason="three copies"
    )

    @dataclass(frozen=True)
    class Params:
        pass

    def warmup(self) -> None:
        pass

    def solve(self, ctx: SolveContext) -> SolverOutput:
        return SolverOutput(tour=np.arange(ctx.instance.n))


def _available(monkeypatch: pytest.MonkeyPatch, nbytes: int) -> None:
    monkeypatch.setattr(safeio, "available_memory", lambda: nbytes)


def test_a_run_beyond_the_available_memory_is_refused_with_the_estimate(monkeypatch):
    inst = _instance(30, symmetric=True)
    need = int(3.0 * 8 * 30 * 30) + memory.BASE_BYTES
    _available(monkeypatch, need - 1)
    with registry.registered("hungry", _Hungry):
        with pytest.raises(safeio.ResourceLimitError) as err:
            covtsp.solve(inst, "hungry", bound="none")
        text = str(err.value)
        assert (
            f"({need:,} bytes)" in text
            and "hungry on n = 30: 3 x the 7.0 KiB matrix (three copies)," in text
            and "three copies" in text
        )
        # forced, it runs, and the result says so
        res = covtsp.solve(inst, "hungry", bound="none", force=True)
        assert res.status is Status.FEASIBLE and "forced beyond the memory estimate" in res.message
        _available(monkeypatch, need)  # exactly enough: runs
        assert covtsp.solve(inst, "hungry", bound="none").status is Status.FEASIBLE


def test_the_estimate_is_the_larger_phase():
    lean = Capabilities()
    n = 100
    one = memory.matrix_bytes(n)
    sym = memory.bound_copies("auto", n, symmetric=True, atsp_max_n=ATSP_HELD_KARP_MAX_N)
    asym = memory.bound_copies("auto", n, symmetric=False, atsp_max_n=ATSP_HELD_KARP_MAX_N)
    big = memory.bound_copies(
        "auto", ATSP_HELD_KARP_MAX_N + 1, symmetric=False, atsp_max_n=ATSP_HELD_KARP_MAX_N
    )
    assert sym[0] == memory.HELD_KARP_COPIES and asym[0] == memory.ATSP_HELD_KARP_COPIES
    assert big[0] == memory.ASSIGNMENT_COPIES  # beyond the ascent's size: the assignment bound only
    assert memory.bound_copies("none", n, symmetric=False, atsp_max_n=ATSP_HELD_KARP_MAX_N)[0] == 0.0
    est = memory.run_estimate("x", lean, n, bound=asym, assignment=False)
    assert est.bytes == int(memory.ATSP_HELD_KARP_COPIES * one) + memory.BASE_BYTES
    assert "asymmetric Held-Karp" in est.what
    est = memory.run_estimate("x", lean, n, bound=sym, assignment=True)
    assert est.bytes == one + memory.BASE_BYTES and "assignment problem" in est.what
    hungry = Capabilities(matrix_copies=5.0)
    assert (
        memory.run_estimate("x", hungry, n, bound=asym, assignment=True).bytes == 5 * one + memory.BASE_BYTES
    )


def test_capabilities_refuse_a_negative_copy_count():
    with pytest.raises(ValueError, match="matrix_copies"):
        Capabilities(matrix_copies=-1.0)
    with pytest.raises(ValueError, match="matrix_copies"):
        Capabilities(matrix_copies=True)  # type: ignore[arg-type]


def _explicit_file(tmp_path: Any, n: int) -> str:
    rng = np.random.default_rng(1)
    c = rng.integers(1, 50, (n, n))
    body = "\n".join(" ".join(map(str, row)) for row in c)
    path = tmp_path / "small.atsp"
    path.write_text(
        f"NAME: small\nTYPE: ATSP\nDIMENSION: {n}\nEDGE_WEIGHT_TYPE: EXPLICIT\n"
        f"EDGE_WEIGHT_FORMAT: FULL_MATRIX\nEDGE_WEIGHT_SECTION\n{body}\nEOF\n"
    )
    return str(path)


def test_the_cli_refuses_a_run_that_does_not_fit_with_exit_2(tmp_path, monkeypatch, capsys):
    path = _explicit_file(tmp_path, 12)
    _available(monkeypatch, memory.BASE_BYTES // 2)  # the file reads, the run does not fit
    code = main(["solve", path, "--solver", "greedy"])
    err = capsys.readouterr().err
    assert code == 2
    assert "Traceback" not in err and "needs about" in err
    assert "preparing greedy's run on n = 12, the asymmetric Held-Karp bound" in err


def test_a_huge_dimension_in_a_small_file_is_refused_before_allocating(tmp_path, capsys):
    # 3 coordinates, DIMENSION 3,000,000: the 72 TB matrix is refused from the header
    path = tmp_path / "huge.tsp"
    path.write_text(
        "NAME: huge\nTYPE: TSP\nDIMENSION: 3000000\nEDGE_WEIGHT_TYPE: EUC_2D\n"
        "NODE_COORD_SECTION\n1 0 0\n2 3 4\n3 6 8\nEOF\n"
    )
    code = main(["solve", str(path), "--solver", "greedy"])
    err = capsys.readouterr().err
    need = 8 * 3_000_000**2
    assert code == 2 and "Traceback" not in err
    assert "3000000 x 3000000 EUC_2D matrix" in err and "needs about" in err
    assert f"{need + (64 << 20):,} bytes" in err
    assert "huge.tsp:3:" in err  # the DIMENSION line


# ------------------------------------------------- neighbour lists without copies


def _by_cost_then_id(c: np.ndarray, k: int) -> np.ndarray:
    n = c.shape[0]
    return np.array(
        [sorted((j for j in range(n) if j != i), key=lambda j: (c[i, j], j))[:k] for i in range(n)]
    )


@settings(max_examples=80, deadline=None)
@given(
    n=st.integers(2, 14),
    k=st.integers(1, 16),
    seed=st.integers(0, 2**32 - 1),
    ties=st.booleans(),
    symmetric=st.booleans(),
)
def test_neighbour_lists_are_sorted_by_cost_then_node_id(n, k, seed, ties, symmetric):
    from covtsp.solvers import _local_search as ls

    rng = np.random.default_rng(seed)
    c = rng.integers(0, 3, (n, n)).astype(float) if ties else rng.random((n, n))
    if symmetric:
        c = np.triu(c, 1) + np.triu(c, 1).T
    c = read_only(c)  # as an Instance's: the kernels' one compiled signature
    kk = max(1, min(k, n - 1))
    small = ls.neighbour_lists(c, k)  # numpy's argpartition up to IN_PLACE_LISTS_N nodes
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ls, "IN_PLACE_LISTS_N", 0)  # the in-place kernels, as on large instances
        out, inn = ls.neighbour_lists(c, k)
        assert np.array_equal(out, _by_cost_then_id(c, kk))
        assert np.array_equal(inn, _by_cost_then_id(np.ascontiguousarray(c.T), kk))
        if symmetric:
            out_s, inn_s = ls.neighbour_lists(c, k, symmetric=True)
            assert np.array_equal(out_s, out) and np.array_equal(inn_s, inn)
    if not ties:  # without ties both ways give the same lists
        assert np.array_equal(small[0], out) and np.array_equal(small[1], inn)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(2, 12), k=st.integers(1, 12), seed=st.integers(0, 2**32 - 1))
def test_reduced_cost_candidates_match_the_dense_reduced_costs(n, k, seed):
    from covtsp.solvers import _neighbour_kernels as nk

    rng = np.random.default_rng(seed)
    c = read_only(rng.integers(0, 4, (n, n)).astype(float))
    u = rng.integers(0, 3, n).astype(float)
    v = rng.integers(0, 3, n).astype(float)
    rc = c - u[:, None]
    rc -= v[None, :]
    kk = max(1, min(k, n - 1))
    out = np.empty((n, kk), dtype=np.int64)
    nk.cheapest_reduced(c, u, v, out)
    assert np.array_equal(out, _by_cost_then_id(rc, kk))


def test_an_open_path_is_refused_before_its_transformed_copy_is_made(monkeypatch):
    inst = _instance(30, symmetric=False)
    one = memory.matrix_bytes(30) + memory.BASE_BYTES
    _available(monkeypatch, one - 1)
    calls = []
    real = covtsp.tour.PathTransform.build
    monkeypatch.setattr(covtsp.tour.PathTransform, "build", lambda *a, **k: calls.append(1) or real(*a, **k))
    with pytest.raises(
        safeio.ResourceLimitError, match="the open path's transformed copy of the n = 30 matrix"
    ):
        covtsp.solve(inst, "greedy", open_path=True)
    assert calls == []  # refused before the copy
    _available(monkeypatch, 10**12)
    res = covtsp.solve(inst, "greedy", end_node=7, bound="none")
    assert res.status is Status.FEASIBLE and res.tour[-1] == 7
