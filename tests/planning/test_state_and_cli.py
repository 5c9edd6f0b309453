"""SLAM state files and the build-instance / plan / simulate commands (short scenario)."""

import json

import numpy as np
import pytest

from covtsp import registry, tsplib
from covtsp.cli import main
from covtsp.errors import CovtspInputError
from covtsp.slam.scenario import SHORT
from covtsp.slam.simulate import explore
from covtsp.slam.state import SlamState


@pytest.fixture(scope="module")
def short_state():
    return explore(SHORT, 1).snapshot()


@pytest.mark.parametrize("suffix, full", [(".npz", True), (".json", True), (".npz", False), (".json", False)])
def test_state_round_trip(tmp_path, short_state, suffix, full):
    p = tmp_path / f"s{suffix}"
    short_state.save(p, full=full)
    back = SlamState.load(p)
    np.testing.assert_allclose(back.pose, short_state.pose)
    np.testing.assert_array_equal(back.ids, short_state.ids)
    np.testing.assert_allclose(back.blocks, short_state.blocks)
    assert (back.P is not None) == full
    assert back.meta["scenario"] == "short"


@pytest.mark.parametrize(
    "doc, match",
    [
        ({"pose": [0, 0]}, "missing"),
        ({"pose": [0, 0, 0], "landmark_ids": [1], "landmark_means": [[1, 2]]}, "need 'covariance'"),
        (
            {
                "pose": [0, 0, 0],
                "landmark_ids": [1],
                "landmark_means": [[1, 2]],
                "covariance": np.eye(4).tolist(),
            },
            "must be 5 x 5",
        ),
        (
            {
                "pose": [0, 0, 0],
                "landmark_ids": [1],
                "landmark_means": [[1, 2]],
                "landmark_covariances": [[[1, 0.5], [0, 1]]],
            },
            "not symmetric",
        ),
    ],
)
def test_bad_state_files(tmp_path, doc, match):
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(CovtspInputError, match=match):
        SlamState.load(p)


def test_build_instance_is_asymmetric_and_every_solver_takes_it(tmp_path, capsys):
    out = tmp_path / "s1.atsp"
    assert (
        main(
            ["build-instance", "--scenario", "short", "--state", "1", "--cost", "covariance", "-o", str(out)]
        )
        == 0
    )
    inst = tsplib.read(out)
    assert not inst.is_symmetric and inst.coords is not None and inst.n >= 4
    assert (
        "scenario=short" in inst.comment and "state=1" in inst.comment and "cost=arrival" in inst.comment
    )  # the old name covariance is read as arrival
    tried = 0
    for name in registry.names():
        try:
            solver = registry.get(name)
        except Exception:  # noqa: BLE001 - a solver still being written elsewhere
            continue
        if not type(solver).__module__.startswith("covtsp.solvers."):
            continue  # a test double another test file registered in this process (fake-crash...)
        if solver.capabilities.max_size is not None and inst.n > solver.capabilities.max_size:
            continue
        import covtsp

        r = covtsp.solve(inst, name, time_limit=0.5, seed=1)
        assert r.ok, (name, r.message)
        tried += 1
    assert tried >= 2


def test_plan_from_a_simulated_state(tmp_path):
    sim_dir, plan_dir = tmp_path / "sim", tmp_path / "plan"
    state = tmp_path / "state.json"
    rc = main(
        [
            "simulate",
            "--scenario",
            "short",
            "--planner",
            "backtracking",
            "--save-state",
            str(state),
            "--no-plots",
            "--out",
            str(sim_dir),
        ]
    )
    assert rc == 0 and state.is_file()
    rc = main(
        ["plan", "--slam-state", str(state), "--scenario", "short", "--solver", "greedy", "-o", str(plan_dir)]
    )
    assert rc == 0
    for f in ("positions.csv", "revisit.atsp", "revisit.tour", "waypoints.csv", "plan.json"):
        assert (plan_dir / f).is_file(), f
    info = json.loads((plan_dir / "plan.json").read_text())
    wp = np.loadtxt(plan_dir / "waypoints.csv", delimiter=",", skiprows=1)
    assert wp.shape[0] == info["n_positions"] + 1  # closed tour: back to the robot's position
    assert sorted(info["tour"]) == list(range(info["n_positions"] + 1))


# covtsp-fixed runs the covtsp planner's code with a fixed landmark set (tests/slam/test_twin.py checks
# that it adds nothing in the quick run): its whole simulate run is one of the long tests
@pytest.mark.parametrize(
    "planner", ["covtsp", pytest.param("covtsp-fixed", marks=pytest.mark.long), "backtracking"]
)
def test_simulate_writes_series_summary_and_plots(tmp_path, planner):
    out = tmp_path / planner
    plots = [] if planner == "covtsp" else ["--no-plots"]
    rc = main(
        [
            "simulate",
            "--scenario",
            "short",
            "--planner",
            planner,
            "--solver",
            "greedy",
            "--seed",
            "3",
            "--out",
            str(out),
            *plots,
        ]
    )
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["planner"] == planner and s["revisit_steps"] > 0
    assert s["ratio_eq11"] == pytest.approx(s["trace_sum_end"] / s["trace_sum_start"])
    assert s["reduction_eq10"] == pytest.approx(s["trace_sum_start"] - s["trace_sum_end"])
    assert 0 < s["ratio_eq11"] < 1
    if planner == "covtsp-fixed":
        assert s["n_landmarks_end"] == s["n_landmarks_planning"]
    header = (out / "series.csv").read_text().splitlines()[0]
    assert "tracked_trace_sum" in header and "robot_nees" in header
    if planner == "covtsp":
        for f in (
            "state_end.png",
            "vlu.png",
            "plan.png",
            "costs.png",
            "traces.png",
            "landmarks.png",
            "kernel.png",
        ):
            assert (out / f).stat().st_size > 1000, f


def test_bad_input_exits_2(tmp_path, capsys):
    assert main(["simulate", "--scenario", "nope", "--planner", "covtsp", "--out", str(tmp_path)]) == 2
    assert "covtsp: error:" in capsys.readouterr().err
    assert main(["plan", "--slam-state", str(tmp_path / "missing.npz"), "-o", str(tmp_path)]) == 2
    assert main(["build-instance", "--state", "0", "-o", str(tmp_path / "x.atsp")]) == 2


def test_open_path_plan_does_not_return(short_state):
    from covtsp.planning.plan import PlanConfig, plan_revisit

    closed = plan_revisit(short_state, SHORT, PlanConfig(solver="greedy", seed=0))
    open_ = plan_revisit(short_state, SHORT, PlanConfig(solver="greedy", seed=0, closed=False))
    k = closed.selection.positions.shape[0]
    assert closed.waypoints().shape == (k + 1, 2)
    np.testing.assert_allclose(closed.waypoints()[-1], short_state.pose[:2])
    assert open_.waypoints().shape == (k, 2) and open_.result.open_path


def test_light_imports():
    import subprocess
    import sys

    code = (
        "import sys, covtsp, covtsp.cli, covtsp.planning.commands, covtsp.slam.scenario, covtsp.slam.state; "
        "bad = [m for m in ('filterpy', 'numba', 'matplotlib') if m in sys.modules]; assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize(
    "flags, comment",
    [
        (["--cost", "growth"], "cost=growth filter=robot turning=controller"),
        (["--cost", "weighted", "--lambda", "0.01"], "cost=weighted lambda=0.01 filter=robot"),
        (["--cost", "integrated"], "cost=integrated filter=robot"),
        (["--cost", "euclidean"], "cost=euclidean"),
    ],
)
def test_every_cost_model_is_selectable_and_recorded(tmp_path, flags, comment):
    out = tmp_path / "s.atsp"
    assert main(["build-instance", "--scenario", "short", *flags, "-o", str(out)]) == 0
    inst = tsplib.read(out)
    assert comment in inst.comment
    assert inst.is_symmetric == (flags[1] == "euclidean")


def test_scenario_planning_table_sets_the_default_cost(tmp_path, capsys):
    sc = tmp_path / "mine.toml"
    sc.write_text(
        "[world]\nn_landmarks = 60\nbounds = [-10, 15, -10, 15]\n[route]\nwaypoints = [[8, 3], [2, 8]]\n"
        '[planning]\ncost = "weighted"\nlambda = 0.002\n'
    )
    out = tmp_path / "s.atsp"
    assert main(["build-instance", "--scenario", str(sc), "-o", str(out)]) == 0
    assert "cost=weighted lambda=0.002" in tsplib.read(out).comment
    # a flag overrides the file; a lambda for a model without one is refused
    assert main(["build-instance", "--scenario", str(sc), "--cost", "growth", "-o", str(out)]) == 0
    assert "cost=growth" in tsplib.read(out).comment
    assert main(["build-instance", "--scenario", "short", "--lambda", "0.5", "-o", str(out)]) == 2
    assert "weighted cost only" in capsys.readouterr().err


def test_the_simulator_drives_a_leg_in_the_steps_the_cost_model_predicts():
    """Turning is not free in either: with (almost) no noise the simulated robot, steering on its
    estimate, needs the same control steps for a leg as the cost model's leg simulation."""
    from covtsp.planning.costs import simulate_leg
    from covtsp.slam.simulate import Simulator

    quiet = SHORT.replace(sigma_v=1e-6, sigma_omega=1e-6, sigma_r=1e-4, sigma_b=1e-5)
    for target, heading in [((-3.0, 2.0), 0.0), ((4.0, -4.0), 2.5), ((0.5, 6.0), -1.0)]:
        sim = Simulator(quiet.replace(start=(0.0, 0.0, heading)), 1)
        steps = sim.drive([target])
        leg = simulate_leg(
            np.zeros(2), heading, np.array(target), quiet, np.zeros((1, 2)), np.zeros((1, 2, 2))
        )
        assert steps == leg.steps, (target, heading, steps, leg.steps)
        assert leg.steps > np.hypot(*target) / quiet.step_length  # the turn costs steps


def test_plan_and_simulate_outputs_are_all_or_nothing(tmp_path, short_state, capsys):
    state = tmp_path / "s.json"
    short_state.save(state)
    taken = tmp_path / "taken"
    taken.write_text("a file where the folder should go")
    assert (
        main(
            [
                "plan",
                "--slam-state",
                str(state),
                "--scenario",
                "short",
                "--solver",
                "greedy",
                "-o",
                str(taken),
            ]
        )
        == 2
    )
    assert "expected a directory" in capsys.readouterr().err and taken.read_text().startswith("a file")
    out = tmp_path / "out"
    out.mkdir()
    (out / "revisit.atsp").symlink_to(tmp_path / "elsewhere")
    assert (
        main(
            ["plan", "--slam-state", str(state), "--scenario", "short", "--solver", "greedy", "-o", str(out)]
        )
        == 2
    )
    assert "symbolic link" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["revisit.atsp"]  # nothing else written
    assert not (tmp_path / "elsewhere").exists()
