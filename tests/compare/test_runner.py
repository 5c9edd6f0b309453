"""compare(): results of a small sweep, resume, retry of errors, early input errors."""

from __future__ import annotations

import sqlite3

import pytest

import covtsp
from covtsp.bounds import instance_bound
from covtsp.compare import compare
from covtsp.compare.store import Store
from covtsp.errors import CovtspInputError, RegistryError
from tests.compare.random_atsp import write_random_atsp as _write_random_atsp


def test_tiny_sweep_results_are_certified_and_gapped(tiny_dir, tiny_optima, tmp_path):
    db = tmp_path / "r.sqlite"
    res = compare([tiny_dir], ["greedy", "held-karp"], seeds=2, jobs=2, db=db, time_limit=5.0)
    assert res.complete and not res.interrupted
    assert (res.total, res.ran, res.skipped, len(res)) == (12, 12, 0, 12)
    by = {(r.instance, r.solver, r.seed): r for r in res}
    for name, opt in tiny_optima.items():
        inst = covtsp.read(tiny_dir / f"{name}.{'tsp' if name == 'c5' else 'atsp'}")
        nn = covtsp.solve(inst, "greedy", bound=False)
        for seed in (1, 2):
            hk, gr = by[(name, "held-karp", seed)], by[(name, "greedy", seed)]
            assert hk.status == "optimal" and hk.cost == pytest.approx(opt)
            assert gr.cost == pytest.approx(nn.cost) and gr.tour == nn.tour
            assert sorted(hk.tour) == list(range(inst.n)) and hk.tour[0] == 0
            # a known optimum (a6, b7) or the best cost seen (c5: held-karp's, which is optimal)
            assert gr.gap == pytest.approx((gr.cost - opt) / opt)
            assert hk.gap == pytest.approx(0.0)
            assert gr.optimum_source == (None if name == "c5" else "OPTIMA.csv")
            assert hk.time_limit == 5.0 and hk.runtime is not None and hk.version == covtsp.__version__
            assert gr.host and gr.finished_at


def test_resume_skips_finished_and_runs_missing(tiny_dir, tmp_path):
    db = tmp_path / "r.sqlite"
    first = compare(tiny_dir, "greedy,held-karp", seeds=[1, 2], jobs=1, db=db)
    con = sqlite3.connect(db)
    con.execute("DELETE FROM runs WHERE solver = 'greedy' AND seed = 2")
    con.commit()
    con.close()
    again = compare(tiny_dir, "greedy,held-karp", seeds=[1, 2], jobs=1, db=db)
    assert (again.ran, again.skipped, len(again)) == (3, 9, 12)
    kept = {r.key: r.id for r in first if not (r.solver == "greedy" and r.seed == 2)}
    assert all(r.id == kept[r.key] for r in again if r.key in kept)  # untouched rows
    third = compare(tiny_dir, "greedy,held-karp", seeds=[1, 2], jobs=1, db=db)
    assert (third.ran, third.skipped) == (0, 12)
    # a different budget or run name is a different sweep
    other = compare(tiny_dir, "greedy", seeds=1, jobs=1, db=db, name="other", max_iterations=3)
    assert other.ran == 3
    with Store(db) as s:
        assert len(s.runs()) == 15 and s.integrity_check() == "ok"


def test_retry_errors_reruns_only_error_rows(tiny_dir, tmp_path, fake_plugin):
    db = tmp_path / "r.sqlite"
    first = compare(
        tiny_dir / "a6.atsp", ["greedy", "fake-raise"], seeds=2, jobs=1, db=db, plugins=[fake_plugin]
    )
    errors = [r for r in first if r.status == "error"]
    assert len(errors) == 2 and all("deliberate failure" in r.message for r in errors)
    assert (
        compare(
            tiny_dir / "a6.atsp", ["greedy", "fake-raise"], seeds=2, jobs=1, db=db, plugins=[fake_plugin]
        ).ran
        == 0
    )
    retried = compare(
        tiny_dir / "a6.atsp",
        ["greedy", "fake-raise"],
        seeds=2,
        jobs=1,
        db=db,
        plugins=[fake_plugin],
        retry_errors=True,
    )
    assert retried.ran == 2 and len(retried) == 4
    old = {r.key: r.id for r in first}
    assert {r.solver for r in retried if r.id == old[r.key]} == {"greedy", "fake-raise"}  # replaced in place


def test_bad_input_stops_before_anything_runs(tiny_dir, tmp_path):
    db = tmp_path / "r.sqlite"
    with pytest.raises(RegistryError, match="unknown solver 'no-such'"):
        compare(tiny_dir, ["greedy", "no-such"], db=db)
    with pytest.raises(CovtspInputError, match="has no parameter"):
        compare(tiny_dir, ["greedy"], params={"greedy": {"x": 1}}, db=db)
    bad = tiny_dir / "bad.tsp"
    bad.write_text("NAME : bad\nTYPE : TSP\nDIMENSION : three\nEOF\n")
    with pytest.raises(CovtspInputError, match=r"bad.tsp:3:"):
        compare(tiny_dir, ["greedy"], db=db)
    assert not db.exists()


def test_force_runs_beyond_max_size_and_is_stored_apart(tmp_path):
    folder = tmp_path / "big"
    _write_random_atsp(folder, "r14", 14, 5)  # held-karp declares max_size 13
    db = tmp_path / "r.sqlite"
    refused = compare(folder, ["held-karp"], db=db, jobs=1)
    (run,) = refused.runs
    assert run.status == "error" and "13" in run.message and "force" in run.message
    forced = compare(folder, ["held-karp"], db=db, jobs=1, force=True)
    (frun,) = forced.runs
    assert frun.status == "optimal" and frun.cost is not None
    assert forced.skipped == 0  # a forced run has a key of its own: not resumed from the refused one
    con = sqlite3.connect(db)
    budgets = sorted(r[0] for r in con.execute("SELECT budget FROM runs"))
    con.close()
    assert len(budgets) == 2 and sum('"force":true' in b for b in budgets) == 1


def test_runs_use_the_cached_bound_not_their_own(tmp_path):
    from covtsp.compare.isolation import IsolatedWorker
    from covtsp.compare.sweep import instance_payload

    inst = _write_random_atsp(tmp_path / "inst", "r8", 8, 3)
    # the worker's own bound: the harness's default budget (no time limit: 5 s), under which the
    # asymmetric Held-Karp ascent may beat the assignment bound (it converges at n = 8)
    true_bound = instance_bound(inst, time_budget=5.0).value
    payload = {"solver": "greedy", "params": {}, "seed": 1, "time_limit": None, "max_iterations": None}
    w = IsolatedWorker()
    try:
        own = w.run(payload, (*instance_payload(inst), None))
        given = w.run(payload, (*instance_payload(inst), ("assignment", true_bound - 7.0)))
    finally:
        w.close()
    assert own.bound == pytest.approx(true_bound)
    assert given.bound == pytest.approx(true_bound - 7.0)  # the worker took the bound it was handed
    assert given.cost == own.cost


def test_compare_hands_every_run_the_stored_bound(tmp_path):
    folder = tmp_path / "inst"
    inst = _write_random_atsp(folder, "r9", 9, 4)
    db = tmp_path / "r.sqlite"
    first = compare(folder, ["greedy"], db=db, jobs=1)
    assert first.bounds_computed == 1
    # an older store row of the same kind is reused as it is (here made visibly lower)
    con = sqlite3.connect(db)
    con.execute("UPDATE bounds SET value = value - 3")
    con.commit()
    con.close()
    second = compare(folder, ["greedy"], db=db, jobs=1, seeds=[2])
    assert second.bounds_computed == 0
    (run,) = [r for r in second.runs if r.seed == 2]
    # the bound compare computed: the default budget (no time limit: 5 s), under which the
    # asymmetric ascent may beat the assignment bound (it converges at n = 9)
    assert run.bound == pytest.approx(instance_bound(inst, time_budget=5.0).value - 3)


def test_gaps_to_the_best_seen_are_not_negative_on_negative_cost_instances(tmp_path):
    from covtsp import generators, tsplib

    inst = generators.shop(11, seed=3)
    assert (inst.costs < 0).any()  # the family as defined: start delay minus the job's own time
    folder = tmp_path / "shop"
    folder.mkdir()
    tsplib.write(inst, folder / "shop11.atsp")
    res = compare(folder, ["greedy", "held-karp"], db=tmp_path / "r.sqlite", jobs=1)
    by = {r.solver: r for r in res}
    assert by["held-karp"].cost < 0 and by["held-karp"].gap == pytest.approx(0.0)
    assert by["greedy"].cost >= by["held-karp"].cost
    assert by["greedy"].gap == pytest.approx(
        (by["greedy"].cost - by["held-karp"].cost) / -by["held-karp"].cost
    )
    assert by["greedy"].gap >= 0


def test_runs_use_the_cached_assignment_not_their_own(tmp_path):
    from covtsp.assignment import solve_assignment
    from covtsp.compare.isolation import IsolatedWorker
    from covtsp.compare.sweep import instance_payload
    from covtsp.context import assignment_payload

    inst = _write_random_atsp(tmp_path / "inst", "r9", 9, 5)
    other = _write_random_atsp(tmp_path / "other", "r9", 9, 6)
    ap = solve_assignment(inst.costs)
    payload = {"solver": "lk", "params": {"kicks": 2}, "seed": 1, "time_limit": None, "max_iterations": None}
    cached = ("assignment", ap.value, 0.01, False)
    w = IsolatedWorker()
    try:
        good = w.run(payload, (*instance_payload(inst), cached, assignment_payload(ap)))
        # another matrix's solution: the worker checks what it was handed, and refuses it
        bad = w.run(payload, (*instance_payload(other), None, assignment_payload(ap)))
    finally:
        w.close()
    assert good.status in ("optimal", "feasible"), good.message
    assert good.bound >= ap.value - 1e-9 and good.bound_kind in ("assignment", "solver")
    assert bad.status == "error" and "not one of this instance" in bad.message


def test_compare_solves_each_assignment_once_and_hands_it_to_every_run(tmp_path, monkeypatch):
    import covtsp.assignment

    folder = tmp_path / "inst"
    _write_random_atsp(folder, "r10", 10, 7)
    _write_random_atsp(folder, "r11", 11, 8)
    real = covtsp.assignment.solve_assignment
    calls = []
    monkeypatch.setattr(covtsp.assignment, "solve_assignment", lambda c: calls.append(c.shape[0]) or real(c))
    res = compare(folder, ["lk", "ga", "greedy"], seeds=2, db=tmp_path / "r.sqlite", jobs=1, max_iterations=5)
    assert res.complete and all(r.ok for r in res), [r.message for r in res if not r.ok]
    # in this process: one solution per instance, which is also its (assignment) bound
    assert sorted(calls) == [10, 11] and res.bounds_computed == 2
    for r in res:
        assert r.bound is not None and r.bound <= r.cost + 1e-9


def test_compare_bound_none_and_a_bound_cut_short(tmp_path, monkeypatch):
    from covtsp import bounds
    from covtsp.compare.store import Store

    folder = tmp_path / "inst"
    inst = _write_random_atsp(folder, "r8", 8, 9)
    db = tmp_path / "r.sqlite"
    res = compare(folder, ["greedy"], db=db, jobs=1, bound="none")
    assert res.bounds_computed == 0 and [r.bound for r in res] == [None]
    true = instance_bound(inst).value

    def short(instance, *, kind="auto", time_budget=None):
        return bounds.LowerBound(true - 5.0, "held-karp", 0.25, True)

    monkeypatch.setattr(bounds, "instance_bound", short)
    res = compare(folder, ["greedy"], db=db, jobs=1, seeds=[2], bound="held-karp", bound_time=0.25)
    (run,) = res.runs
    # handed to the run (its message says it was cut short) but not cached: a later sweep may do better
    assert run.bound == pytest.approx(true - 5.0) and "cut short" in run.message
    assert res.bounds_computed == 0
    with Store(db, readonly=True) as s:
        assert all(b.kind != "held-karp" for rows in s.bounds().values() for b in rows)
    with pytest.raises(CovtspInputError, match="bound time"):
        compare(folder, ["greedy"], db=db, jobs=1, bound_time=-1.0)
    with pytest.raises(CovtspInputError, match="bound must be one of"):
        compare(folder, ["greedy"], db=db, jobs=1, bound="exact")


def test_compare_cli_bound_flags_are_checked_before_anything_runs(tmp_path, capsys):
    from covtsp.cli import main

    folder = tmp_path / "inst"
    _write_random_atsp(folder, "r6", 6, 2)
    db = tmp_path / "r.sqlite"
    for bad in (["--bound", "exact"], ["--bound-time", "0"], ["--bound-time", "x"]):
        try:
            code = main(["compare", str(folder), "--solvers", "greedy", "--db", str(db), "--quiet", *bad])
        except SystemExit as exc:
            code = exc.code
        err = capsys.readouterr().err
        assert code == 2 and "covtsp: error:" in err and "Traceback" not in err
    assert not db.exists()
    code = main(
        ["compare", str(folder), "--solvers", "greedy", "--db", str(db), "--quiet", "--bound", "none"]
    )
    assert code == 0
