"""Scenarios: every parameter of a simulated SLAM run in one object, and the landmark world.

:data:`PAPER` is the paper's setting (Section 4): start (0, 0), waypoints (20, 10),
(-20, 15), (-20, -20) m, V = 1 m/s, dt = 0.025 s, observations every 8 steps, a 360
degree range-bearing sensor with r_max = 7 m. The paper's "SLAM states" 1..6 (its
Fig. 12) are six runs in the *same* world with different noise: state ``K`` draws its
noise from ``SeedSequence([world_seed, K, 0])`` and the revisiting phase that follows
from ``SeedSequence([world_seed, K, 1])``, so every planner meets the same noise.

A scenario can be read from a TOML file (:func:`load_scenario`); see docs/slam.md.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from covtsp.errors import CovtspInputError
from covtsp.slam.motion import WaypointController
from covtsp.slam.sensor import RangeBearingSensor


@dataclass(frozen=True)
class Scenario:
    """All parameters of a SLAM run (see module docstring for the seeding rules).

    Parameters
    ----------
    name
        Scenario name (recorded in instance comments and summaries).
    start
        Start pose ``(x, y, theta)``; the initial robot covariance is zero.
    waypoints
        The exploration route driven before revisiting is planned.
    speed, dt, observe_every
        Forward speed V (m/s), control step (s), observation period (steps).
    sigma_v, sigma_omega
        Odometry noise on the speed (m/s) and the turn rate (rad/s), per step.
    r_max, sigma_r, sigma_b, fov
        Sensor: maximum range (m), range / bearing noise (m, rad), field of view (rad).
    world_seed, n_landmarks, bounds, min_spacing
        The landmark field: ``n_landmarks`` uniform points in ``bounds = (xmin, xmax,
        ymin, ymax)`` no closer than ``min_spacing`` to each other, drawn from
        ``world_seed``. ``landmarks`` (explicit ``k x 2`` positions) overrides them.
    association
        ``"known"`` (landmark ids) or ``"nn"`` (gated nearest neighbour).
    gate, new_gate
        Squared Mahalanobis gates of the nearest-neighbour association: accept below
        ``gate``, start a new landmark above ``new_gate``, discard in between.
    gain, max_turn_rate, tolerance
        Waypoint controller (see :class:`~covtsp.slam.motion.WaypointController`).
    """

    name: str = "paper"
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    waypoints: tuple[tuple[float, float], ...] = ((20.0, 10.0), (-20.0, 15.0), (-20.0, -20.0))
    speed: float = 1.0
    dt: float = 0.025
    observe_every: int = 8
    sigma_v: float = 0.3
    sigma_omega: float = math.radians(3.0)
    r_max: float = 7.0
    sigma_r: float = 0.1
    sigma_b: float = math.radians(1.0)
    fov: float = 2.0 * math.pi
    world_seed: int = 2019
    n_landmarks: int = 150
    bounds: tuple[float, float, float, float] = (-30.0, 30.0, -30.0, 25.0)
    min_spacing: float = 1.0
    landmarks: tuple[tuple[float, float], ...] | None = None
    association: Literal["known", "nn"] = "known"
    gate: float = 9.21
    new_gate: float = 30.0
    gain: float = 5.0
    max_turn_rate: float = 1.5
    tolerance: float = 0.2
    meta: dict[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        if self.dt <= 0 or self.speed <= 0:
            raise CovtspInputError(f"scenario {self.name!r}: speed and dt must be positive")
        if self.observe_every < 1:
            raise CovtspInputError(f"scenario {self.name!r}: observe_every must be >= 1")
        if self.association not in ("known", "nn"):
            raise CovtspInputError(
                f"scenario {self.name!r}: association must be 'known' or 'nn', got {self.association!r}"
            )
        if not self.waypoints:
            raise CovtspInputError(f"scenario {self.name!r}: needs at least one waypoint")
        if not 0 < self.fov <= 2 * math.pi + 1e-9:
            raise CovtspInputError(f"scenario {self.name!r}: fov must be in (0, 2 pi]")
        if min(self.sigma_v, self.sigma_omega, self.sigma_r, self.sigma_b) <= 0:
            raise CovtspInputError(f"scenario {self.name!r}: noise standard deviations must be positive")

    @property
    def sensor(self) -> RangeBearingSensor:
        """The range-bearing sensor of this scenario."""
        return RangeBearingSensor(self.r_max, self.sigma_r, self.sigma_b, self.fov)

    @property
    def controller(self) -> WaypointController:
        """The waypoint follower of this scenario."""
        return WaypointController(self.speed, self.gain, self.max_turn_rate, self.tolerance)

    def world(self) -> np.ndarray:
        """The true landmark positions (``k x 2``); landmark id = row index."""
        if self.landmarks is not None:
            return np.asarray(self.landmarks, dtype=np.float64).reshape(-1, 2)
        return generate_world(self.world_seed, self.n_landmarks, self.bounds, self.min_spacing)

    def noise_rng(self, state: int, phase: int = 0) -> np.random.Generator:
        """Noise generator of SLAM state ``state``: phase 0 explores, phase 1 revisits."""
        return np.random.default_rng(np.random.SeedSequence([self.world_seed, int(state), int(phase)]))

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some parameters changed."""
        return dataclasses.replace(self, **changes)


def generate_world(
    seed: int, n: int, bounds: tuple[float, float, float, float], min_spacing: float = 0.0
) -> np.ndarray:
    """``n`` landmark positions uniform in ``bounds``, at least ``min_spacing`` apart.

    Rejection sampling keeps landmarks apart so that nearest-neighbour association
    is meaningful; the draw depends only on ``seed``.
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7]))
    xmin, xmax, ymin, ymax = bounds
    pts: list[np.ndarray] = []
    tries = 0
    while len(pts) < n:
        tries += 1
        if tries > 200 * n + 1000:
            raise CovtspInputError(
                f"cannot place {n} landmarks {min_spacing} m apart in {bounds}: lower min_spacing"
            )
        p = np.array([rng.uniform(xmin, xmax), rng.uniform(ymin, ymax)])
        if min_spacing > 0 and pts and np.min(np.hypot(*(np.array(pts) - p).T)) < min_spacing:
            continue
        pts.append(p)
    return np.array(pts).reshape(-1, 2)


PAPER = Scenario()
"""The paper's scenario (Section 4); states 1..6 are its Fig. 12."""

SHORT = Scenario(
    name="short",
    waypoints=((8.0, 3.0), (2.0, 8.0)),
    n_landmarks=60,
    bounds=(-10.0, 15.0, -10.0, 15.0),
)
"""A small scenario (about 700 steps) for tests and quick tries."""

SCENARIOS: dict[str, Scenario] = {"paper": PAPER, "short": SHORT}


# TOML keys: table -> {toml key: (Scenario field, converter)}
_DEG = math.radians
_TOML: dict[str, dict[str, tuple[str, Any]]] = {
    "": {"name": ("name", str)},
    "world": {
        "seed": ("world_seed", int),
        "n_landmarks": ("n_landmarks", int),
        "bounds": ("bounds", lambda v: tuple(float(a) for a in v)),
        "min_spacing": ("min_spacing", float),
        "landmarks": ("landmarks", lambda v: tuple((float(a), float(b)) for a, b in v)),
    },
    "route": {
        "start": ("start", lambda v: tuple(float(a) for a in v)),
        "waypoints": ("waypoints", lambda v: tuple((float(a), float(b)) for a, b in v)),
        "speed": ("speed", float),
        "dt": ("dt", float),
        "observe_every": ("observe_every", int),
        "gain": ("gain", float),
        "max_turn_rate": ("max_turn_rate", float),
        "tolerance": ("tolerance", float),
    },
    "noise": {
        "sigma_v": ("sigma_v", float),
        "sigma_omega_deg": ("sigma_omega", lambda v: _DEG(float(v))),
        "sigma_r": ("sigma_r", float),
        "sigma_b_deg": ("sigma_b", lambda v: _DEG(float(v))),
    },
    "sensor": {
        "r_max": ("r_max", float),
        "fov_deg": ("fov", lambda v: _DEG(float(v))),
    },
    "filter": {
        "association": ("association", str),
        "gate": ("gate", float),
        "new_gate": ("new_gate", float),
    },
}


def load_scenario(path: str | Path, base: Scenario = PAPER) -> Scenario:
    """Read a scenario from a TOML file; keys not given keep ``base``'s values.

    Raises
    ------
    CovtspInputError
        For a missing/unreadable file, a TOML syntax error, an unknown table or key,
        or a value of the wrong type.
    """
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise CovtspInputError(f"cannot read scenario file: {exc.strerror}", path=str(p)) from None
    except tomllib.TOMLDecodeError as exc:
        raise CovtspInputError(f"TOML syntax error: {exc}", path=str(p)) from None
    changes: dict[str, Any] = {"name": p.stem}
    for key, value in data.items():
        table = key if isinstance(value, dict) else ""
        items = value.items() if isinstance(value, dict) else [(key, value)]
        if table not in _TOML:
            raise CovtspInputError(
                f"unknown table [{table}]; expected one of {', '.join(t for t in _TOML if t)}", path=str(p)
            )
        for k, v in items:
            if k not in _TOML[table]:
                where = f"[{table}] " if table else ""
                raise CovtspInputError(
                    f"unknown key {where}{k!r}; expected one of {', '.join(_TOML[table])}", path=str(p)
                )
            fname, conv = _TOML[table][k]
            try:
                changes[fname] = conv(v)
            except (TypeError, ValueError) as exc:
                raise CovtspInputError(f"bad value for {k!r}: {v!r} ({exc})", path=str(p)) from None
    try:
        return dataclasses.replace(base, **changes)
    except CovtspInputError as exc:
        raise CovtspInputError(exc.message, path=str(p)) from None


def get_scenario(name_or_path: str) -> Scenario:
    """A named scenario (``paper``, ``short``) or one loaded from a ``.toml`` path."""
    if name_or_path in SCENARIOS:
        return SCENARIOS[name_or_path]
    if name_or_path.endswith(".toml") or Path(name_or_path).is_file():
        return load_scenario(name_or_path)
    raise CovtspInputError(
        f"unknown scenario {name_or_path!r}: use one of {', '.join(SCENARIOS)} or a .toml file"
    )
