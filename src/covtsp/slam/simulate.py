"""The simulated world and robot: drive waypoints with EKF-SLAM running, record every step.

:class:`Simulator` owns the true pose, the landmark world, the noise generator and an
:class:`~covtsp.slam.ekf.EKFSLAM`. The true robot executes the commanded control;
the odometry reports it with Gaussian noise and the filter predicts with that
reading. The controller steers on the *estimated* pose, as a real robot would.
Every ``observe_every`` steps the sensor returns noisy range-bearing measurements of
the true landmarks in range and field of view, and the filter runs one stacked update.

The per-step record (:class:`History`) holds the true and estimated pose, the robot
covariance trace (full pose and position only), the landmark count, the largest
landmark trace, the trace sum of a tracked landmark set (the landmarks registered
when revisiting is planned, Fig. 10b) and the robot NEES.
"""

from __future__ import annotations

import contextlib
import csv
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from covtsp.slam import sensor as sens
from covtsp.slam.motion import move, wrap_angle
from covtsp.slam.scenario import Scenario
from covtsp.slam.state import SlamState

if TYPE_CHECKING:
    from covtsp.slam.logs import Log

#: the tracked slots of a simulator that tracks none (:func:`~covtsp.slam._ekf_kernels.history_stats`)
_NO_SLOTS = np.zeros(0, dtype=np.int64)

HISTORY_COLUMNS = (
    "step",
    "phase",
    "true_x",
    "true_y",
    "true_theta",
    "est_x",
    "est_y",
    "est_theta",
    "robot_trace",
    "robot_pos_trace",
    "n_landmarks",
    "max_landmark_trace",
    "tracked_trace_sum",
    "robot_nees",
)


class History:
    """Per-step records (one row per control step, row 0 the initial state).

    Rows live in one float64 buffer that doubles when full (112 bytes per step, so a
    two-million-step route takes 224 MB, not the ~1 GB of Python tuples).
    """

    def __init__(self) -> None:
        self._buf = np.empty((1024, len(HISTORY_COLUMNS)))
        self._n = 0

    def append(self, row: tuple[float, ...]) -> None:
        if self._n == self._buf.shape[0]:
            grown = np.empty((2 * self._buf.shape[0], self._buf.shape[1]))
            grown[: self._n] = self._buf[: self._n]
            self._buf = grown
        self._buf[self._n] = row
        self._n += 1

    def replace_last(self, row: tuple[float, ...]) -> None:
        """Overwrite the newest row."""
        self._buf[self._n - 1] = row

    def last(self) -> np.ndarray:
        """The newest row (a copy)."""
        return self._buf[self._n - 1].copy()

    def row(self, i: int) -> np.ndarray:
        """Row ``i`` (a copy)."""
        return self._buf[: self._n][i].copy()

    def __len__(self) -> int:
        return self._n

    def arrays(self) -> dict[str, np.ndarray]:
        """Column name -> array (views of one copy of the records)."""
        a = self._buf[: self._n].copy()
        return {name: a[:, i] for i, name in enumerate(HISTORY_COLUMNS)}

    def to_csv_text(self) -> str:
        """The series as CSV with a header row."""
        import io

        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(HISTORY_COLUMNS)
        for r in self._buf[: self._n]:
            w.writerow([int(v) if i in (0, 1, 10) else f"{v:.9g}" for i, v in enumerate(r)])
        return buf.getvalue()

    def to_csv(self, path: str | Path) -> None:
        """Write the series as CSV with a header row."""
        Path(path).write_text(self.to_csv_text(), encoding="utf-8")


class Simulator:
    """One robot in one landmark world with EKF-SLAM running.

    Parameters
    ----------
    scenario
        All parameters (world, route, noise, sensor).
    state
        SLAM state number: selects the noise stream (``scenario.noise_rng(state, 0)``).
    """

    def __init__(self, scenario: Scenario, state: int = 1) -> None:
        from covtsp.slam.ekf import EKFSLAM  # filterpy loads only when a simulation runs

        self.scenario = scenario
        self.state = int(state)
        self.world = scenario.world()
        self.sensor = scenario.sensor
        self.controller = scenario.controller
        self.true_pose = np.array(scenario.start, dtype=np.float64)
        self.ekf = EKFSLAM(
            self.true_pose,
            self.sensor.R,
            scenario.sigma_v,
            scenario.sigma_omega,
            association=scenario.association,
            gate=scenario.gate,
            new_gate=scenario.new_gate,
        )
        self.rng = scenario.noise_rng(self.state, 0)
        self.phase = 0
        self.step = 0
        self.tracked: np.ndarray | None = None
        self.history = History()
        #: waypoints given up on (not reached within the step guard)
        self.unreached: list[tuple[float, float]] = []
        #: landmark id of each world row (None: the row index, a scenario's world)
        self.world_ids: np.ndarray | None = None
        #: odometry readings and observations as a log records them (after :meth:`record_log`)
        self._log: tuple[list[tuple[float, ...]], list[tuple[float, ...]]] | None = None
        self._record()

    @classmethod
    def from_state(
        cls,
        scenario: Scenario,
        state: SlamState,
        world: np.ndarray,
        world_ids: np.ndarray,
        noise_state: int = 1,
    ) -> Simulator:
        """A simulator that starts from a saved SLAM state (the digital twin).

        The filter is ``state`` exactly (means and the full covariance; with only the 2x2
        blocks, a block-diagonal covariance); the true robot starts at the state's pose
        estimate; the true landmarks are ``world`` (``k x 2``, the filter's frame) with
        ids ``world_ids``, so a landmark of the world the state never saw is unknown to
        the filter until it is seen (then augmented). ``noise_state`` selects the noise
        streams (:meth:`Scenario.noise_rng`), as a SLAM state number does.
        """
        sc = scenario.replace(
            start=tuple(float(v) for v in state.pose),
            # the exploration route is not driven: a one-point route keeps the scenario's resource
            # checks about this world (the revisit route is checked before it is driven)
            waypoints=((float(state.pose[0]), float(state.pose[1])),),
            landmarks=tuple((float(x), float(y)) for x, y in np.asarray(world).reshape(-1, 2)),
        )
        sim = cls(sc, noise_state)
        sim.world_ids = np.asarray(world_ids, dtype=np.int64).reshape(-1)
        P = state.P
        if P is None:
            P = np.zeros((3 + 2 * state.n_landmarks,) * 2)
            P[:3, :3] = state.robot_cov
            for k in range(state.n_landmarks):
                P[3 + 2 * k : 5 + 2 * k, 3 + 2 * k : 5 + 2 * k] = state.blocks[k]
        x = np.concatenate([state.pose, state.means.reshape(-1)])
        sim.ekf.load_state(x, P, [int(i) for i in state.ids])
        sim.history = History()
        sim._record()
        return sim

    # ------------------------------------------------------------------ control
    def start_phase(self, phase: int, run: int | None = None) -> None:
        """Switch to the noise stream of ``phase`` (1 = revisiting): the same for every planner
        of the state, or with ``run`` a stream of that run's own (fresh noise per GA run)."""
        self.phase = int(phase)
        self.rng = self.scenario.noise_rng(self.state, self.phase, run)

    def track(self, slots: Sequence[int] | np.ndarray | None = None) -> None:
        """Record the trace sum of these landmark slots from now on (default: all registered now)."""
        if slots is None:
            slots = np.arange(self.ekf.n_landmarks)
        self.tracked = np.asarray(slots, dtype=np.int64)
        if len(self.history):  # the current row gets the value too
            self.history.replace_last(self._row())

    def drive(
        self,
        waypoints: Sequence[Sequence[float]] | np.ndarray,
        *,
        allow_new: bool = True,
        progress: Callable[[int], None] | None = None,
    ) -> int:
        """Follow ``waypoints`` in order; return the number of steps driven.

        Parameters
        ----------
        waypoints
            ``k x 2`` targets, reached (on the estimated pose) within the controller's
            tolerance.
        allow_new
            Register landmarks seen for the first time (False: covTSP_fixed).
        progress
            Called with the step count after every step.
        """
        with _single_threaded_blas():
            return self._drive(waypoints, allow_new, progress)

    def _drive(
        self,
        waypoints: Sequence[Sequence[float]] | np.ndarray,
        allow_new: bool,
        progress: Callable[[int], None] | None,
    ) -> int:
        sc = self.scenario
        ctrl = self.controller
        first = self.step
        for wp in np.asarray(waypoints, dtype=np.float64).reshape(-1, 2):
            guard = int(20 * np.hypot(*(wp - self.ekf.pose[:2])) / (sc.speed * sc.dt)) + 2000
            for _ in range(guard):
                est = self.ekf.x[:3]
                if ctrl.reached(est, wp):
                    break
                self.advance(ctrl.control(est, wp), allow_new=allow_new)
                if progress is not None:
                    progress(self.step)
            else:
                self.unreached.append((float(wp[0]), float(wp[1])))
        return self.step - first

    def advance(self, u_cmd: np.ndarray, *, allow_new: bool = True) -> None:
        """One control step: true motion, noisy odometry, EKF prediction, maybe an update."""
        sc = self.scenario
        self.true_pose = move(self.true_pose, u_cmd, sc.dt)
        noise = self.rng.standard_normal(2) * (sc.sigma_v, sc.sigma_omega)
        reading = u_cmd + noise
        self.ekf.predict(reading, sc.dt)
        if self._log is not None:
            self._log[0].append((self.step * sc.dt, float(reading[0]), float(reading[1])))
        self.step += 1
        if self.step % sc.observe_every == 0:
            rows = np.flatnonzero(self.sensor.visible(self.true_pose, self.world))
            if rows.size:
                ids = rows if self.world_ids is None else self.world_ids[rows]
                z = sens.observe(self.true_pose, self.world[rows])
                z += self.rng.standard_normal(z.shape) * (sc.sigma_r, sc.sigma_b)
                z[:, 1] = wrap_angle(z[:, 1])
                self.ekf.observe(ids, z, allow_new=allow_new)
                if self._log is not None:
                    t = self.step * sc.dt
                    self._log[1].extend((t, float(i), *map(float, zi)) for i, zi in zip(ids, z, strict=True))
        self._record()

    # ----------------------------------------------------------------- records
    def _row(self) -> tuple[float, ...]:
        from covtsp.slam._ekf_kernels import history_stats

        ekf = self.ekf
        x = ekf.x
        tracked = self.tracked if self.tracked is not None else _NO_SLOTS
        robot, pos, largest, total, nees = history_stats(
            ekf.P, x, self.true_pose, tracked, self.tracked is not None
        )
        return (
            self.step,
            self.phase,
            *self.true_pose,
            *x[:3],
            robot,
            pos,
            ekf.n_landmarks,
            largest,
            total,
            nees,
        )

    def _record(self) -> None:
        self.history.append(self._row())

    def record_log(self) -> None:
        """Record, from now on, the odometry readings and observations the filter is given."""
        self._log = ([], [])

    def to_log(self) -> Log:
        """What was recorded since :meth:`record_log` as a :class:`~covtsp.slam.logs.Log` (times
        ``step * dt``; a last odometry row at the current step closes the last interval)."""
        if self._log is None:
            raise RuntimeError("record_log() was not called")
        from covtsp.slam.logs import Log

        odo = np.array([*self._log[0], (self.step * self.scenario.dt, 0.0, 0.0)], dtype=np.float64)
        obs = np.array(self._log[1], dtype=np.float64).reshape(-1, 4)
        world = self.world
        return Log(
            format="simulated",
            source=f"simulate {self.scenario.name} state {self.state}",
            files=(),
            start_time=0.0,
            odometry=odo,
            observations=obs,
            truth_ids=np.arange(world.shape[0], dtype=np.int64),
            truth_xy=world.copy(),
        )

    def snapshot(self, **meta: Any) -> SlamState:
        """The current SLAM state (estimate only: no ground truth inside), with the estimated
        poses of every step as its ``trajectory`` (``[t = step dt, x, y, theta]``; thinned to
        every k-th step, the last kept, above the state file's pose limit)."""
        from covtsp.slam.state import MAX_TRAJECTORY_POSES

        info = {"scenario": self.scenario.name, "state": self.state, "step": self.step}
        info.update(meta)
        h = self.history.arrays()
        traj = np.column_stack([h["step"] * self.scenario.dt, h["est_x"], h["est_y"], h["est_theta"]])
        if traj.shape[0] > MAX_TRAJECTORY_POSES:
            stride = -(-traj.shape[0] // (MAX_TRAJECTORY_POSES - 1))
            traj = traj[np.unique(np.r_[np.arange(0, traj.shape[0], stride), traj.shape[0] - 1])]
        return SlamState.from_filter(self.ekf, meta=info, trajectory=traj)


def _single_threaded_blas() -> contextlib.AbstractContextManager[Any]:
    """Limit BLAS to one thread while the filter runs.

    The per-epoch products are at most ~400 x 400: threading them gains little on an
    idle machine and loses up to 10x on a busy one (measured: one 300 x 300 matmul
    9 ms single-threaded vs 84 ms with two contended threads). threadpoolctl is
    optional; without it BLAS keeps its default.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - optional
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def explore(
    scenario: Scenario, state: int = 1, *, progress: Callable[[int], None] | None = None
) -> Simulator:
    """Run the exploration route of ``scenario`` with noise of SLAM state ``state``.

    Returns the simulator positioned where revisiting is planned (the paper's step 3972).
    """
    sim = Simulator(scenario, state)
    sim.drive(scenario.waypoints, progress=progress)
    return sim
