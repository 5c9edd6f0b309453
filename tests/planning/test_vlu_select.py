"""VLU map (Eqs. 1-4 and the convolution form) and Algorithm 1."""

import numpy as np

from covtsp.planning.select import less_uncertain, select_positions
from covtsp.planning.vlu import Grid, sensor_kernel, vlu_convolution, vlu_exact


def blocks_of(traces):
    return np.array([np.eye(2) * t / 2 for t in traces])


def test_exact_vlu_known_values():
    grid = Grid(0.0, 0.0, 1.0, 10, 1)  # cell centres x = 0.5 .. 9.5, y = 0.5
    means = np.array([[0.5, 0.5], [4.5, 0.5]])
    v = vlu_exact(means, blocks_of([0.2, 0.6]), r_max=3.0, grid=grid)
    # cell x = 2.5 sees both (2 and 2 m away), x = 6.5 sees only the second
    assert v.visible[0, 2] == 2 and v.visible[0, 6] == 1 and v.visible[0, 9] == 0
    assert v.tr_max == 0.6  # Eq. (4)
    np.testing.assert_allclose(v.vlu[0, 2], 0.2 + 0.6)  # Eq. (3): nothing invisible
    np.testing.assert_allclose(v.vlu[0, 6], 1 * 0.6 + 0.6)
    np.testing.assert_allclose(v.vlu[0, 9], 2 * 0.6)


def test_convolution_equals_exact_for_landmarks_at_cell_centres():
    rng = np.random.default_rng(1)
    grid = Grid(-10.0, -10.0, 0.5, 40, 44)
    cells = rng.integers(0, 40, size=(15, 2))
    means = np.column_stack([grid.xs[cells[:, 0]], grid.ys[cells[:, 1]]])
    blocks = blocks_of(rng.uniform(1e-8, 1e-7, 15))
    # r_max off the lattice distances and a tiny range error: the kernel is the Eq. (2) indicator
    e = vlu_exact(means, blocks, 7.1, grid)
    c = vlu_convolution(means, blocks, 7.1, 1e-3, grid)
    np.testing.assert_allclose(c.visible, e.visible, atol=1e-6)
    np.testing.assert_allclose(c.vlu, e.vlu, atol=1e-6)


def test_convolution_agrees_with_exact_away_from_the_rim_for_small_covariances():
    rng = np.random.default_rng(2)
    means = rng.uniform(-8, 8, size=(8, 2))
    blocks = blocks_of(rng.uniform(1e-4, 4e-4, 8))  # sigma ~ 1 cm, far below a 0.5 m cell
    e = vlu_exact(means, blocks, 7.0)
    c = vlu_convolution(means, blocks, 7.0, 0.1, e.grid)
    cent = e.grid.centres()
    d = np.hypot(cent[..., None, 0] - means[:, 0], cent[..., None, 1] - means[:, 1])
    far = (np.abs(d - 7.0) > 0.8).all(axis=-1)  # no landmark within a cell diagonal (+rim) of r_max
    assert far.mean() > 0.3
    np.testing.assert_allclose(c.vlu[far], e.vlu[far], atol=1e-6)
    assert np.abs(c.visible - e.visible).mean() < 0.2


def test_gaussian_maps_conserve_mass_and_kernel_shape():
    means = np.array([[0.0, 0.0], [2.0, 1.0]])
    blocks = np.array([np.eye(2) * 0.3, [[0.2, 0.05], [0.05, 0.1]]])
    c = vlu_convolution(means, blocks, 3.0, 0.3)
    np.testing.assert_allclose(c.density.sum(), 2.0)
    np.testing.assert_allclose(c.trace_density.sum(), 0.6 + 0.3)
    k = sensor_kernel(3.0, 0.3, 0.5)
    assert k.shape[0] % 2 == 1 and k[k.shape[0] // 2, k.shape[0] // 2] == 1.0
    assert 0 < k[k.shape[0] // 2, -1] < 1 or k[k.shape[0] // 2, -1] == 0
    assert (c.visible >= 0).all()


def test_fan_kernel_sees_ahead_only():
    grid = Grid(-10.0, -10.0, 0.5, 40, 40)
    means = np.array([[0.25, 0.25]])
    c = vlu_convolution(means, blocks_of([1e-8]), 5.1, 0.01, grid, fov=np.deg2rad(90), heading=0.0)
    e = vlu_exact(means, blocks_of([1e-8]), 5.1, grid, fov=np.deg2rad(90), heading=0.0)
    # a robot facing +x sees the landmark from cells to its left (west), not east of it
    iy = 20
    assert c.visible[iy, 15] > 0.99 and c.visible[iy, 25] < 1e-6
    np.testing.assert_allclose(c.visible[iy], e.visible[iy], atol=1e-6)


def test_eq5_selects_below_mean():
    np.testing.assert_array_equal(less_uncertain(np.array([1.0, 2.0, 3.0, 10.0])), [0, 1, 2])


def test_algorithm1_picks_highest_visible_vlu_and_distinct_cells():
    grid = Grid(0.0, 0.0, 1.0, 20, 1)
    means = np.array([[5.5, 0.5], [5.5, 0.5], [15.5, 0.5]])  # two landmarks at the same place
    traces = np.array([0.01, 0.01, 1.0])
    v = vlu_exact(means, blocks_of(traces), 3.0, grid)
    sel = select_positions(v, means, traces, 3.0)
    np.testing.assert_array_equal(sel.selected, [0, 1])
    assert sel.positions.shape == (2, 2)
    assert len({tuple(c) for c in sel.cells}) == 2
    visible = np.abs(grid.xs - 5.5) < 3.0
    best = np.sort(v.vlu[0][visible])[::-1]
    np.testing.assert_allclose(sorted(sel.values, reverse=True), best[:2])
