"""The repro experiments' call task (``covtsp.repro.runs.revisit_task``) run in this process: the
smoke run of tests/repro/conftest.py runs it in compare's worker processes only, which coverage
does not trace there."""

from __future__ import annotations

import json

import numpy as np
import pytest

from covtsp.repro.runs import change_points, revisit_task, value_at


def test_change_points_keep_the_first_point_and_every_change():
    steps = np.array([3, 4, 5, 6, 7])
    values = np.array([1.0, 1.0, 0.5, 0.5, 0.25])
    assert change_points(steps, values) == ([3, 5, 7], [1.0, 0.5, 0.25])
    assert change_points(steps[:0], values[:0]) == ([], [])
    s, v = change_points(steps, values)
    assert [value_at(s, v, k) for k in (3, 4, 5, 6, 7, 99)] == [1.0, 1.0, 0.5, 0.5, 0.25, 0.25]
    with pytest.raises(ValueError, match="before the series starts"):
        value_at(s, v, 2)


@pytest.fixture(scope="module")
def fixed_run():
    return revisit_task(
        scenario="short", state=1, planner="covtsp-fixed", seed=1, solver="greedy", detail=True, every=50
    )


def test_a_tsp_run_with_detail_is_json_and_consistent(fixed_run):
    out = fixed_run
    assert json.loads(json.dumps(out)) == out  # what the store keeps: plain JSON
    s = out["summary"]
    assert s["planner"] == "covtsp-fixed" and s["solver"] == "greedy" and s["unreached_waypoints"] == 0
    assert out["cost"] == s["ratio_eq11"] == pytest.approx(s["trace_sum_end"] / s["trace_sum_start"])
    # the Eq. 10/11 trace sum as change points, from the start of revisiting to its end
    steps, values = out["trace_sum"]["step"], out["trace_sum"]["value"]
    assert steps[0] == s["revisit_start_step"] and steps == sorted(set(steps))
    assert all(a != b for a, b in zip(values, values[1:], strict=False))
    assert values[0] == pytest.approx(s["trace_sum_start"])
    assert value_at(steps, values, s["revisit_end_step"]) == pytest.approx(s["trace_sum_end"])
    # the tour visits every node of the plan once; the figures' detail matches the run
    plan = out["plan"]
    assert sorted(out["tour"]) == list(range(len(plan["nodes"])))
    assert len(plan["positions"]) == s["n_positions"] and plan["path_length"] > 0
    series = out["series"]
    assert len({len(v) for v in series.values()}) == 1
    assert series["step"][-1] == s["revisit_end_step"] and series["step"] == sorted(series["step"])
    final = out["final"]
    assert len(final["ids"]) == len(final["means"]) == len(final["blocks"]) == s["n_landmarks_end"]
    assert len(final["path"]["true_x"]) == len(final["path"]["est_y"]) > 1


def test_backtracking_has_no_plan_and_no_tour():
    out = revisit_task(scenario="short", state=1, planner="backtracking")
    assert out["tour"] == [] and "plan" not in out and "series" not in out
    assert out["summary"]["planner"] == "backtracking" and out["summary"]["tour_cost"] is None
    assert out["cost"] == out["summary"]["ratio_eq11"] < 1.0
