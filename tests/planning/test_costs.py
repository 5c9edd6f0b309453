"""Cost models: kernel vs numpy batch, information form vs stacked update, joint vs robot-only."""

import numpy as np

from covtsp.planning.backtracking import backtracking_waypoints
from covtsp.planning.costs import (
    MotionParams,
    covariance_costs,
    euclidean_costs,
    joint_covariance_cost,
    robot_covariance_costs,
    robot_covariance_costs_numpy,
)

MP = MotionParams()


def small_world(seed=0, m=25):
    rng = np.random.default_rng(seed)
    means = rng.uniform(-10, 10, size=(m, 2))
    A = rng.normal(size=(m, 2, 2)) * 0.1
    blocks = A @ np.transpose(A, (0, 2, 1)) + np.eye(2) * 1e-3
    nodes = rng.uniform(-9, 9, size=(6, 2))
    return nodes, means, blocks


def test_kernel_matches_numpy_batch():
    nodes, means, blocks = small_world()
    a = robot_covariance_costs(nodes, means, blocks, MP)
    b = robot_covariance_costs_numpy(nodes, means, blocks, MP)
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-15)
    assert np.all(np.diag(a) == 0) and np.all(a[~np.eye(6, dtype=bool)] > 0)
    assert not np.allclose(a, a.T)  # measurement order differs: asymmetric


def test_no_landmarks_gives_pure_odometry_growth():
    nodes = np.array([[0.0, 0.0], [2.0, 0.0], [6.0, 0.0]])
    far = np.array([[100.0, 100.0]])
    C = robot_covariance_costs(nodes, far, np.eye(2)[None] * 0.01, MP)
    # open loop: longer legs, more covariance; the 0->2 leg (6 m) above 0->1 (2 m)
    assert C[0, 2] > C[0, 1] > 0
    # closed form for heading theta = 0: var_x = k (v dt)^2... use the joint filter with no landmark
    ref, _ = joint_covariance_cost(nodes[0], nodes[2], far, np.eye(2) * 0.01, MP)
    np.testing.assert_allclose(C[0, 2], ref, rtol=1e-10)


def test_robot_model_equals_joint_when_each_landmark_is_seen_once():
    # one landmark in view at exactly one epoch: folding P_m into R is exact then
    mp = MotionParams(r_max=1.0)
    nodes = np.array([[0.0, 0.0], [0.4, 0.0]])  # 16 steps: epochs at steps 8 and 16
    means = np.array([[1.3, 0.2]])  # within 1 m only at the second epoch (x = 0.4)
    blocks = np.array([[[0.02, 0.005], [0.005, 0.03]]])
    C = robot_covariance_costs(nodes, means, blocks, mp)
    ref, _ = joint_covariance_cost(nodes[0], nodes[1], means, blocks[0], mp)
    np.testing.assert_allclose(C[0, 1], ref, rtol=1e-9)


def test_joint_model_is_more_pessimistic_with_repeated_observations():
    nodes, means, blocks = small_world(3)
    R = robot_covariance_costs(nodes[:4], means, blocks, MP)
    J = covariance_costs(nodes[:4], means, blocks, MP, model="joint")
    off = ~np.eye(4, dtype=bool)
    # the robot-only model treats the landmark error as fresh noise each epoch
    assert np.all(J[off] >= R[off] * (1 - 1e-9))


def test_euclidean_and_backtracking():
    E = euclidean_costs(np.array([[0.0, 0.0], [3.0, 4.0]]))
    np.testing.assert_allclose(E, [[0, 5], [5, 0]])
    traj = np.column_stack([np.linspace(0, 10, 101), np.zeros(101)])
    wp = backtracking_waypoints(traj, 2.0)
    np.testing.assert_allclose(wp[:, 0], [8, 6, 4, 2, 0], atol=1e-12)
    np.testing.assert_allclose(wp[-1], [0, 0])
