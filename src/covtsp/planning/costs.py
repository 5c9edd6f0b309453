"""Leg cost models between revisit positions (Section 3.2 and the trade-off around it).

Nodes are the robot's current pose (node 0) and the revisit positions. Every cost
model but ``euclidean`` simulates each ordered leg ``i -> j`` the way the robot will
drive it: the waypoint controller of the scenario turns the robot from its heading at
``i`` to face ``j`` (at the controller's turn rate; turning takes time and collects
odometry noise, it is not instantaneous) and drives there, the robot covariance
starting from zero, with the observations it is *expected* to make (no real
measurements exist before driving): every ``observe_every`` steps, every landmark
estimate within range (and field of view) gives a predicted range-bearing measurement
with no innovation, the landmark state frozen at its planning-time estimate. The
order of measurements differs between ``i -> j`` and ``j -> i``, so the matrices are
asymmetric. ``tr_k`` below is the trace of the robot's *position* covariance after
control step ``k`` of the leg (``tr_0 = 0``).

Leg cost models (:data:`LEG_COSTS`):

``arrival`` (default; the literal Section 3.2)
    ``tr_K``, the trace on arrival at ``j``.
``integrated``
    ``sum_k tr_k dt``, the trace integrated over the leg's duration (m^2 s).
``growth``
    ``sum_k max(0, tr_k - tr_{k-1})``, the sum of the trace's increases along the
    leg (m^2): the odometry error collected, whatever the observations then removed.
``weighted``
    ``tr_K + lambda |p_j - p_i|``: arrival plus ``lambda`` (trace per metre) times
    the straight-line leg length; ``lambda = 0`` is ``arrival``, a large ``lambda``
    the Euclidean tour.
``euclidean``
    ``|p_j - p_i|`` (the paper's Fig. 7a baseline; a turn costs no distance).

The heading at ``i``: node 0 has the robot's heading at planning time. At any other
node the robot arrives from its predecessor in the tour, which a pairwise cost cannot
know; the leg ``i -> j`` starts turned away from ``j`` by the mean absolute turn
``mean_k |wrap(theta_ij - theta_ki)|`` over the possible predecessors ``k`` (towards the
side most of them lie on), i.e. the expected turn when every predecessor is equally
likely. The simulation drives the real turns.

Filters (:data:`FILTERS`):

``robot`` (default)
    a 3x3 robot-only filter: landmark ``k``'s uncertainty enters as extra
    measurement noise ``R + H_m P_k H_m^T``; per epoch the stacked update of the
    visible landmarks in information form ``P <- (I + P J)^{-1} P`` with
    ``J = sum_k H_x^T (R + H_m P_k H_m^T)^{-1} H_x`` (exact for a block-diagonal
    stacked R, valid for the singular starting covariance). A numba kernel over
    all pairs.
``joint``
    the full-state filter over the robot and every landmark the leg can see, with
    the planning-time landmark covariance (cross-covariances included) and zero
    robot covariance -- the reference the default is checked against. Pair by pair
    in numpy, so it is slow; for checks.

Every parameter of the robot and its sensor comes from the
:class:`~covtsp.slam.scenario.Scenario` (the one home of the motion parameters).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from covtsp.errors import CovtspInputError
from covtsp.slam.scenario import Scenario

LEG_COSTS: tuple[str, ...] = ("arrival", "integrated", "growth", "weighted", "euclidean")
#: old names accepted on input: ``covariance`` was the arrival trace before the models existed
COST_ALIASES: dict[str, str] = {"covariance": "arrival"}
FILTERS: tuple[str, ...] = ("robot", "joint")
#: lambda of the weighted model (trace per metre); 1e6 is far beyond any trace
MAX_LAMBDA = 1.0e6
#: control steps over all legs of one cost matrix (about a minute in the kernel)
MAX_LEG_STEPS = 1.0e9
#: the same for the joint filter, a numpy loop (~5 minutes; state 1 of the paper needs 1.5e6)
MAX_JOINT_LEG_STEPS = 5.0e6


@dataclass(frozen=True)
class CostModel:
    """A leg cost model: which functional of the leg simulation becomes ``c_ij``.

    Parameters
    ----------
    leg
        One of :data:`LEG_COSTS` (``covariance`` is read as ``arrival``).
    lam
        ``lambda`` of ``weighted`` (trace per metre, >= 0); must be 0 otherwise.
    filter
        ``robot`` or ``joint`` (ignored by ``euclidean``).
    """

    leg: str = "arrival"
    lam: float = 0.0
    filter: str = "robot"

    def __post_init__(self) -> None:
        leg = COST_ALIASES.get(self.leg, self.leg)
        if leg not in LEG_COSTS:
            raise CovtspInputError(f"unknown leg cost model {self.leg!r}: use one of {', '.join(LEG_COSTS)}")
        object.__setattr__(self, "leg", leg)
        if isinstance(self.lam, bool) or not isinstance(self.lam, (int, float, np.floating, np.integer)):
            raise CovtspInputError(f"lambda = {self.lam!r}: expected a number (trace per metre)")
        lam = float(self.lam)
        if not (math.isfinite(lam) and 0.0 <= lam <= MAX_LAMBDA):
            raise CovtspInputError(
                f"lambda = {self.lam!r}: expected 0 <= lambda <= {MAX_LAMBDA:g} (trace per metre)"
            )
        if lam != 0.0 and leg != "weighted":
            raise CovtspInputError(f"lambda = {lam:g} applies to the weighted cost only (cost is {leg!r})")
        object.__setattr__(self, "lam", lam)
        if self.filter not in FILTERS:
            raise CovtspInputError(f"unknown filter {self.filter!r}: use one of {', '.join(FILTERS)}")

    @property
    def simulates(self) -> bool:
        """True when the model needs the leg simulation (all but ``euclidean``)."""
        return self.leg != "euclidean"

    def describe(self) -> str:
        """``cost=weighted lambda=0.004 filter=robot`` (written into the instance COMMENT)."""
        parts = [f"cost={self.leg}"]
        if self.leg == "weighted":
            parts.append(f"lambda={self.lam:.9g}")
        if self.simulates:
            parts.append(f"filter={self.filter} turning=controller")
        return " ".join(parts)

    def as_dict(self) -> dict[str, Any]:
        return {"leg": self.leg, "lambda": self.lam, "filter": self.filter}

    @classmethod
    def from_options(
        cls,
        cost: str | None = None,
        lam: float | None = None,
        filter: str | None = None,
        scenario: Scenario | None = None,
    ) -> CostModel:
        """The model the user chose: explicit options first, then the scenario's ``[planning]``
        table, then the defaults (``arrival``, lambda 0, ``robot``)."""
        opts: Mapping[str, Any] = scenario.planning_options() if scenario is not None else {}
        source = scenario.meta.get("source") if scenario is not None and opts else None
        where = f" (scenario {scenario.name!r} [planning])" if scenario is not None and opts else ""
        leg = cost if cost is not None else opts.get("cost", "arrival")
        if lam is None:
            lam = opts.get("lambda", 0.0) if (cost is None or cost == opts.get("cost")) else 0.0
        try:
            return cls(str(leg), lam, filter or "robot")
        except CovtspInputError as exc:
            raise CovtspInputError(exc.message + where, path=source) from None


def euclidean_costs(nodes: np.ndarray) -> np.ndarray:
    """Euclidean distance matrix of ``nodes`` (``n x 2``)."""
    nodes = np.asarray(nodes, dtype=np.float64).reshape(-1, 2)
    d = nodes[:, None, :] - nodes[None, :, :]
    return np.hypot(d[..., 0], d[..., 1])


def _wrap(a: np.ndarray | float) -> np.ndarray | float:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def start_headings(nodes: np.ndarray, heading0: float) -> np.ndarray:
    """``h[i, j]``: the robot's heading when leg ``i -> j`` starts (see module docstring).

    Row 0 is the robot's planning-time heading; at ``i >= 1`` the leg starts turned
    away from ``theta_ij`` by the mean absolute turn over the predecessors
    ``k not in {i, j}`` (``k = j`` when there is no other node).
    """
    nodes = np.asarray(nodes, dtype=np.float64).reshape(-1, 2)
    n = nodes.shape[0]
    d = nodes[None, :, :] - nodes[:, None, :]
    theta = np.arctan2(d[..., 1], d[..., 0])  # theta[i, j]: direction i -> j
    h = np.zeros((n, n))
    h[0, :] = float(heading0)
    for i in range(1, n):
        # turn[k, j] = wrap(theta_ij - theta_ki) for predecessor k of i
        turn = _wrap(theta[i][None, :] - theta[:, i][:, None])
        ok = np.ones((n, n), dtype=bool)
        ok[i, :] = False
        ok[np.arange(n), np.arange(n)] = False  # k == j
        cnt = ok.sum(axis=0)
        alone = cnt == 0
        if alone.any():  # two nodes only: the predecessor is the other node itself
            ok[:, alone] = False
            ok[alone.nonzero()[0], alone.nonzero()[0]] = True
            cnt = ok.sum(axis=0)
        t = np.where(ok, turn, 0.0)
        mean_abs = np.abs(t).sum(axis=0) / np.maximum(cnt, 1)
        side = np.where(t.sum(axis=0) >= 0.0, 1.0, -1.0)
        h[i, :] = _wrap(theta[i] - side * mean_abs)
    np.fill_diagonal(h, 0.0)
    return h


def _motion_tuple(sc: Scenario) -> tuple[float, float, float, float, float, float, float]:
    """The leg kernel's controller and motion noise, as floats (one compiled type whether a
    scenario gave ``1`` or ``1.0``)."""
    return (
        float(sc.speed),
        float(sc.dt),
        float(sc.gain),
        float(sc.max_turn_rate),
        float(sc.tolerance),
        float(sc.sigma_v),
        float(sc.sigma_omega),
    )


def _sensor_tuple(sc: Scenario) -> tuple[float, int, float, float, float, float]:
    """The leg kernel's landmark search radius and sensor (see :func:`_motion_tuple`)."""
    return (
        float(candidate_radius(sc)),
        int(sc.observe_every),
        float(sc.r_max),
        float(sc.fov),
        float(sc.sigma_r**2),
        float(sc.sigma_b**2),
    )


def _guard(dist: np.ndarray | float, sc: Scenario) -> np.ndarray:
    """The simulator's step guard of a leg (Simulator._drive): 20 x the straight-line steps + 2000."""
    return (20.0 * np.asarray(dist) / sc.step_length).astype(np.int64) + 2000


def candidate_radius(sc: Scenario) -> float:
    """Landmarks within this distance of a leg's straight segment can be seen from it: r_max plus
    the controller path's largest offset from the segment (well inside two turning radii)."""
    return sc.r_max + 2.0 * sc.speed / sc.max_turn_rate + sc.tolerance + sc.step_length


def check_leg_work(nodes: np.ndarray, sc: Scenario, filter: str = "robot") -> float:
    """Refuse a cost matrix whose legs would take more than :data:`MAX_LEG_STEPS` control steps
    (:data:`MAX_JOINT_LEG_STEPS` with the joint filter)."""
    D = euclidean_costs(nodes)
    n = D.shape[0]
    steps = float(D.sum()) / sc.step_length + n * (n - 1) * math.pi / sc.max_turn_rate / sc.dt
    if filter == "joint" and steps > MAX_JOINT_LEG_STEPS:
        raise CovtspInputError(
            f"the joint filter would simulate {steps:.3g} control steps over the {n * (n - 1):,} legs "
            f"(limit {MAX_JOINT_LEG_STEPS:.0e}, a few minutes): it is the slow reference for checks, "
            "use the robot filter (the default) for a state this size"
        )
    if steps > MAX_LEG_STEPS:
        span = float(np.ptp(np.asarray(nodes, dtype=np.float64).reshape(-1, 2), axis=0).max())
        raise CovtspInputError(
            f"the {n * (n - 1):,} legs between {n} nodes spread over {span:.6g} m would take "
            f"{steps:.3g} control steps to simulate (limit {MAX_LEG_STEPS:.0e}): "
            "check the state's coordinates, use fewer positions or a larger dt"
        )
    return steps


@dataclass(frozen=True)
class LegTable:
    """What the leg simulation measured for every ordered pair (all ``n x n``, diagonal 0).

    Attributes
    ----------
    arrival
        Trace of the position covariance on arrival.
    integrated
        Position trace integrated over the leg (m^2 s).
    growth
        Sum of the trace's increases along the leg (m^2).
    distance
        Straight-line leg length (m).
    driven
        Nominal path length the controller drives (m), turns included.
    steps
        Control steps of the leg.
    reached
        The controller reached ``j`` within the simulator's step guard.
    covariance
        Arrival robot covariances ``(n, n, 3, 3)``.
    """

    arrival: np.ndarray
    integrated: np.ndarray
    growth: np.ndarray
    distance: np.ndarray
    driven: np.ndarray
    steps: np.ndarray
    reached: np.ndarray
    covariance: np.ndarray

    @property
    def n(self) -> int:
        return int(self.arrival.shape[0])

    def matrix(self, model: CostModel) -> np.ndarray:
        """The cost matrix of ``model`` (``n x n``, diagonal 0)."""
        if model.leg == "arrival":
            C = self.arrival.copy()
        elif model.leg == "integrated":
            C = self.integrated.copy()
        elif model.leg == "growth":
            C = self.growth.copy()
        elif model.leg == "weighted":
            C = self.arrival + model.lam * self.distance
        else:
            C = self.distance.copy()
        np.fill_diagonal(C, 0.0)
        return C


@dataclass(frozen=True)
class LegRecord:
    """One leg simulated step by step (the numpy reference): poses and traces after each step."""

    poses: np.ndarray
    traces: np.ndarray
    P: np.ndarray
    driven: float
    reached: bool
    dt: float

    @property
    def steps(self) -> int:
        return int(self.traces.size - 1)

    @property
    def arrival(self) -> float:
        return float(self.traces[-1])

    @property
    def integrated(self) -> float:
        return float(self.traces[1:].sum() * self.dt)

    @property
    def growth(self) -> float:
        return float(np.clip(np.diff(self.traces), 0.0, None).sum())


def simulate_leg(
    p_from: np.ndarray,
    heading: float,
    p_to: np.ndarray,
    sc: Scenario,
    means: np.ndarray,
    blocks: np.ndarray,
    *,
    filter: str = "robot",
    landmark_cov: np.ndarray | None = None,
) -> LegRecord:
    """One leg with the simulator's own controller and motion model, step by step (numpy).

    The reference for the kernel (``filter="robot"``, standard-form stacked update
    with ``R + H_m P_k H_m^T``) and the joint filter (``filter="joint"``: robot plus
    every landmark in view at some epoch, with ``landmark_cov`` (``2M x 2M``, default
    block-diagonal from ``blocks``); landmarks never in view cannot change the robot
    covariance, so leaving them out is exact).
    """
    from covtsp.slam import sensor as sens
    from covtsp.slam.motion import motion_jacobians, move, process_noise

    means = np.asarray(means, dtype=np.float64).reshape(-1, 2)
    blocks = np.asarray(blocks, dtype=np.float64).reshape(-1, 2, 2)
    target = np.asarray(p_to, dtype=np.float64)
    pose = np.array([float(p_from[0]), float(p_from[1]), float(heading)])
    ctrl, sensor = sc.controller, sc.sensor
    guard = int(_guard(float(np.hypot(*(target - pose[:2]))), sc))
    # the nominal path first: it does not depend on the covariance
    poses: list[np.ndarray] = [pose]
    controls: list[np.ndarray] = []
    while not ctrl.reached(pose, target) and len(controls) < guard:
        u = ctrl.control(pose, target)
        controls.append(u)
        pose = move(pose, u, sc.dt)
        poses.append(pose)
    reached = bool(ctrl.reached(pose, target))
    epochs = range(sc.observe_every, len(controls) + 1, sc.observe_every)

    def visible(k: int) -> np.ndarray:
        ps = poses[k]
        d = means - ps[:2]
        return np.flatnonzero(sensor.visible(ps, means) & (np.hypot(d[:, 0], d[:, 1]) > 0))

    if filter == "joint":
        keep = np.unique(np.concatenate([visible(k) for k in epochs] + [np.zeros(0, np.int64)]))
        if landmark_cov is None:
            landmark_cov = np.zeros((2 * means.shape[0],) * 2)
            for m in range(means.shape[0]):
                landmark_cov[2 * m : 2 * m + 2, 2 * m : 2 * m + 2] = blocks[m]
        li = np.stack([2 * keep, 2 * keep + 1], axis=1).reshape(-1)
        slot = {int(m): a for a, m in enumerate(keep)}
    else:
        keep = np.zeros(0, np.int64)
        li = keep
        slot = {}
    nx = 3 + 2 * keep.size
    P = np.zeros((nx, nx))
    if keep.size:
        P[3:, 3:] = np.asarray(landmark_cov)[np.ix_(li, li)]
    traces = [0.0]
    driven = 0.0
    for k, u in enumerate(controls, start=1):
        prev = poses[k - 1]
        F, _ = motion_jacobians(prev, u, sc.dt)
        P[:3, :3] = F @ P[:3, :3] @ F.T + process_noise(prev, u, sc.dt, sc.sigma_v, sc.sigma_omega)
        P[:3, 3:] = F @ P[:3, 3:]
        P[3:, :3] = P[:3, 3:].T
        driven += float(u[0]) * sc.dt
        if k % sc.observe_every == 0:
            vis = visible(k)
            if vis.size:
                Hx, Hm = sens.observation_jacobians(poses[k], means[vis])
                H = np.zeros((2 * vis.size, nx))
                H[:, :3] = Hx.reshape(-1, 3)
                if filter == "joint":
                    Rs = np.kron(np.eye(vis.size), sc.R)
                    for a, m in enumerate(vis):
                        c = 3 + 2 * slot[int(m)]
                        H[2 * a : 2 * a + 2, c : c + 2] = Hm[a]
                else:  # landmark uncertainty folded into the measurement noise
                    Rs = np.zeros((2 * vis.size, 2 * vis.size))
                    for a, m in enumerate(vis):
                        Rs[2 * a : 2 * a + 2, 2 * a : 2 * a + 2] = sc.R + Hm[a] @ blocks[m] @ Hm[a].T
                S = H @ P @ H.T + Rs
                K = np.linalg.solve(S, H @ P).T
                P = P - K @ S @ K.T
                P = 0.5 * (P + P.T)
        traces.append(float(P[0, 0] + P[1, 1]))
    return LegRecord(np.array(poses), np.array(traces), P[:3, :3].copy(), driven, reached, sc.dt)


def leg_table(
    nodes: np.ndarray,
    sc: Scenario,
    means: np.ndarray,
    blocks: np.ndarray,
    *,
    heading: float = 0.0,
    filter: str = "robot",
    landmark_cov: np.ndarray | None = None,
) -> LegTable:
    """Simulate every ordered leg between ``nodes`` (node 0: the robot, facing ``heading``).

    ``filter="robot"`` runs the numba kernel; ``"joint"`` the numpy reference pair by
    pair (slow). The work is checked first (:func:`check_leg_work`).
    """
    nodes = np.asarray(nodes, dtype=np.float64).reshape(-1, 2)
    means = np.ascontiguousarray(means, dtype=np.float64).reshape(-1, 2)
    blocks = np.ascontiguousarray(blocks, dtype=np.float64).reshape(-1, 2, 2)
    n = nodes.shape[0]
    check_leg_work(nodes, sc, filter)
    H = start_headings(nodes, heading)
    D = euclidean_costs(nodes)
    src, dst = np.nonzero(~np.eye(n, dtype=bool))
    if filter == "robot":
        from covtsp.planning._cost_kernel import leg_kernel

        P, integ, grow, steps, driven, reached = leg_kernel(
            np.ascontiguousarray(nodes[src]),
            np.ascontiguousarray(nodes[dst]),
            np.ascontiguousarray(H[src, dst]),
            _guard(D[src, dst], sc),
            means,
            blocks,
            _motion_tuple(sc),
            _sensor_tuple(sc),
        )
    elif filter == "joint":
        recs = [
            simulate_leg(
                nodes[i], H[i, j], nodes[j], sc, means, blocks, filter="joint", landmark_cov=landmark_cov
            )
            for i, j in zip(src, dst, strict=True)
        ]
        P = np.array([r.P for r in recs]).reshape(-1, 3, 3)
        integ = np.array([r.integrated for r in recs])
        grow = np.array([r.growth for r in recs])
        steps = np.array([r.steps for r in recs], dtype=np.int64)
        driven = np.array([r.driven for r in recs])
        reached = np.array([r.reached for r in recs], dtype=bool)
    else:
        raise CovtspInputError(f"unknown filter {filter!r}: use one of {', '.join(FILTERS)}")

    def mat(v: np.ndarray, dtype: Any = np.float64) -> np.ndarray:
        out = np.zeros((n, n), dtype=dtype)
        out[src, dst] = v
        return out

    cov = np.zeros((n, n, 3, 3))
    cov[src, dst] = P
    reach = mat(reached, bool)
    np.fill_diagonal(reach, True)
    table = LegTable(
        arrival=mat(P[:, 0, 0] + P[:, 1, 1]),
        integrated=mat(integ),
        growth=mat(grow),
        distance=D,
        driven=mat(driven),
        steps=mat(steps, np.int64),
        reached=reach,
        covariance=cov,
    )
    for name in ("arrival", "integrated", "growth"):
        if not np.isfinite(getattr(table, name)).all():
            raise CovtspInputError(
                f"the {name} leg costs are not finite: the state's covariances are too large or degenerate"
            )
    return table


def leg_costs(
    nodes: np.ndarray,
    sc: Scenario,
    means: np.ndarray,
    blocks: np.ndarray,
    model: CostModel = CostModel(),
    *,
    heading: float = 0.0,
    landmark_cov: np.ndarray | None = None,
) -> np.ndarray:
    """The cost matrix of ``model`` between ``nodes`` (node 0: the robot, facing ``heading``)."""
    if not model.simulates:
        return euclidean_costs(nodes)
    table = leg_table(
        nodes, sc, means, blocks, heading=heading, filter=model.filter, landmark_cov=landmark_cov
    )
    return table.matrix(model)


def warmup() -> None:
    """Compile the cost kernel on a tiny case (outside any timed run)."""
    from covtsp.slam.scenario import PAPER

    nodes = np.array([[0.0, 0.0], [1.0, 0.0]])
    leg_table(nodes, PAPER, np.array([[0.5, 1.0]]), np.eye(2)[None] * 0.01)
