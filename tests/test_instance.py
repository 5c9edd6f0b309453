import numpy as np
import pytest

from covtsp import Instance
from covtsp.errors import CovtspInputError, InstanceError


def test_costs_are_float64_readonly_copy_with_zero_diagonal():
    raw = np.array([[9999, 1, 2], [3, 9999, 4], [5, 6, 100000000]])
    inst = Instance("t", raw)
    assert inst.costs.dtype == np.float64
    assert inst.n == 3
    assert np.all(np.diag(inst.costs) == 0)
    assert inst.costs[0, 1] == 1 and inst.costs[2, 1] == 6
    with pytest.raises(ValueError):
        inst.costs[0, 1] = 7
    raw[0, 1] = 42
    assert inst.costs[0, 1] == 1  # a copy, not a view of the caller's array


def test_symmetry_and_integrality():
    sym = Instance("s", [[0, 2.5], [2.5, 0]])
    asym = Instance("a", [[0, 2], [3, 0]])
    assert sym.is_symmetric and not sym.is_integral
    assert not asym.is_symmetric and asym.is_integral


def test_diagonal_ignored_for_symmetry():
    assert Instance("s", [[7, 1], [1, 9]]).is_symmetric


@pytest.mark.parametrize(
    "costs, match",
    [
        ([[0, 1, 2], [1, 0, 2]], "square"),
        ([[0]], "at least 2"),
        ([[0, np.nan], [1, 0]], "not finite"),
        ([[0, 1], [np.inf, 0]], "not finite"),
        ([["a", "b"], ["c", "d"]], "not numeric"),
        (np.zeros((2, 2, 2)), "square"),
    ],
)
def test_invalid_matrices_are_rejected(costs, match):
    with pytest.raises(InstanceError, match=match):
        Instance("bad", costs)


def test_nonfinite_diagonal_is_ignored():
    inst = Instance("d", [[np.inf, 1], [1, np.nan]])
    assert np.all(np.diag(inst.costs) == 0)


@pytest.mark.parametrize("start", [-1, 3, 1.5, True])
def test_bad_start(start):
    with pytest.raises(InstanceError, match="start"):
        Instance("s", np.ones((3, 3)), start=start)


def test_coords_shape_checked_and_kept():
    inst = Instance("c", np.ones((3, 3)), coords=[[0, 0], [1, 0], [0, 1]])
    assert inst.coords.shape == (3, 2)
    with pytest.raises(InstanceError, match="coords"):
        Instance("c", np.ones((3, 3)), coords=[[0, 0], [1, 0]])


def test_replace_revalidates_and_errors_are_input_errors():
    inst = Instance("r", np.ones((3, 3)), start=2)
    assert inst.replace(start=1).start == 1
    with pytest.raises(CovtspInputError):
        inst.replace(costs=np.ones((2, 3)))
