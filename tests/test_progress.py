"""Progress of the long stages (rcdpr.progress) and the map's time estimate and admission.

Every stage's reports are checked to be monotone and to end at ``done = total``; the time
estimate is checked against a run of the same map under a fake clock (no timed assertion).
"""

from __future__ import annotations

import io
import math

import numpy as np
import pytest

from rcdpr import admission
from rcdpr.mapping import engine
from rcdpr.mapping.engine import compute_map
from rcdpr.progress import TerminalProgress, Tracker, Update, format_update, log_reporter, throttle

from maputil import sub_path
from test_feasibility import small_problem


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def stages_of(updates):
    """``{stage: [Update, ...]}`` in arrival order."""
    out = {}
    for u in updates:
        out.setdefault(u.stage, []).append(u)
    return out


def assert_monotone_to_completion(updates):
    for stage, us in stages_of(updates).items():
        assert sum(u.finished for u in us) == 1, (stage, "reported its end more than once")
        done = [u.done for u in us]
        assert done[0] == 0, (stage, done[:3])
        assert all(b >= a for a, b in zip(done, done[1:])), (stage, done)
        assert all(0 <= u.done <= u.total for u in us), stage
        assert us[-1].finished and us[-1].fraction == 1.0 and us[-1].eta == 0.0, (stage, us[-1])


# ------------------------------------------------------------------------------ the module
def test_tracker_is_monotone_with_eta_from_the_rate():
    clock, got = FakeClock(), []
    with Tracker(got.append, "s", 10, "things", clock=clock) as t:
        assert math.isnan(got[0].eta) and got[0].done == 0
        clock.t += 2.0
        t.advance(2)                            # 1 thing/s: 8 left
        assert got[-1].eta == pytest.approx(8.0) and got[-1].elapsed == pytest.approx(2.0)
        t.update(1)                             # never backwards
        assert got[-1].done == 2
        t.update(5, total=20)                   # a total may grow
        assert (got[-1].done, got[-1].total) == (5, 20)
        t.update(3, total=4)                    # ... never shrink below what is known
        assert got[-1].total == 20
    assert_monotone_to_completion(got)
    assert "s: 20 / 20 things (100 %)" in format_update(got[-1])
    # a resumed stage: the ETA counts only this run's rate
    got.clear()
    t = Tracker(got.append, "r", 100, done=50, clock=clock)
    clock.t += 5.0
    t.advance(10)
    assert got[-1].eta == pytest.approx(20.0)
    Tracker(None, "silent", 3).finish()         # no callback: nothing to call


def test_an_exception_does_not_report_completion():
    got = []
    with pytest.raises(RuntimeError):
        with Tracker(got.append, "s", 4):
            raise RuntimeError
    assert [u.done for u in got] == [0]


def test_throttle_and_log_reporter_bound_the_rate_but_keep_the_end():
    clock, seen = FakeClock(), []
    cb = throttle(seen.append, 5.0, clock)
    for k in range(100):
        clock.t = 100.0 + k / 8                 # 12.4 s in 100 updates
        cb(Update("s", k, 100))
    cb(Update("s", 100, 100))
    assert [u.done for u in seen] == [0, 40, 80, 100]
    lines = []
    log = log_reporter(lines.append, period=5.0, min_seconds=1.0, clock=clock)
    log(Update("quick", 0, 1, elapsed=0.0))
    log(Update("quick", 1, 1, elapsed=0.2))     # a short stage logs nothing
    log(Update("long", 3, 10, elapsed=1.5, eta=3.5))
    log(Update("long", 10, 10, elapsed=5.0, eta=0.0))
    assert lines == ["long: 3 / 10 (30 %), 1.5 s elapsed, about 3.5 s left",
                     "long: 10 / 10 (100 %), 5.0 s elapsed, done"]


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_terminal_progress_draws_a_bar_on_a_tty_and_lines_elsewhere():
    tty = _Tty()
    with TerminalProgress(tty, min_seconds=0.0) as out:
        for k in range(0, 11):
            out(Update("feasibility map", k, 10, "configurations", elapsed=float(k)))
    assert "feasibility map" in tty.getvalue() and "10/10" in tty.getvalue()
    pipe = io.StringIO()
    out = TerminalProgress(pipe, period=0.0)
    out(Update("feasibility map", 0, 10, elapsed=0.0))
    out(Update("feasibility map", 10, 10, elapsed=2.0))
    assert pipe.getvalue().splitlines() == ["feasibility map: 10 / 10 (100 %), 2.0 s elapsed, "
                                            "done"]
    quiet = io.StringIO()
    TerminalProgress(quiet, enabled=False)(Update("x", 1, 1, elapsed=9.0))
    assert quiet.getvalue() == ""


# ------------------------------------------------------------------------------ every stage
@pytest.fixture(scope="module")
def small():
    p = small_problem()
    return p, sub_path(p, 30)


def test_map_reports_tables_and_chunks_to_completion(small):
    p, path = small
    got = []
    compute_map(p, path, workers=2, chunk_size=3, progress=got.append, estimate=False)
    assert_monotone_to_completion(got)
    st = stages_of(got)
    assert set(st) == {"feasibility map", "feasibility map: exit-point tables"}
    assert st["feasibility map"][-1].total == p.configurations().n_configs
    assert len(st["feasibility map"]) == 1 + -(-p.configurations().n_configs // 3)


@pytest.fixture(scope="module")
def planned():
    """A plannable outer-case map on a short path, and its problem."""
    from maputil import PLAN_VALUES, outer_case_data
    from rcdpr.model import parse_problem

    data, src = outer_case_data(PLAN_VALUES)
    p = parse_problem(data, base_dir=src.parent, source=src)
    return p, compute_map(p, estimate=False)


# budget 8: one more than the fewest reconfigurations on this map (the mu1 plan's 7)
@pytest.mark.parametrize("planner,objective,budget", [("exact", "mu4", 8), ("exact", "mu5", None),
                                                      ("paper", "mu1", None)])
def test_selection_planners_verification_and_sequencing_report_to_completion(
        planned, planner, objective, budget):
    from rcdpr import planning
    from rcdpr.execution.check import check_plan
    from rcdpr.planning.settings import PlanSettings

    p, fmap = planned
    got = []
    settings = PlanSettings(objective=objective, planner=planner, h1=10, h2=0.05, budget=budget,
                            budget_kind="reconfigurations")
    plan = planning.plan(fmap, p.configurations(), settings, progress=got.append)
    check_plan(p, plan, refine=4, progress=got.append)
    assert_monotone_to_completion(got)
    names = set(stages_of(got))
    assert {"Step VII selection: clusters", "Step VII selection: dominance",
            "Step VII selection: covers", "verification between path points",
            "reconfiguration sequencing"} <= names
    want = {"paper": "paper planner", "mu5": "exact planner: mu5 search"}.get(
        planner if planner == "paper" else objective, "exact planner: budget DP")
    assert any(n.startswith(want) for n in names), names
    n_hand = len(plan.steps) - 1
    assert stages_of(got)["reconfiguration sequencing"][-1].total == n_hand


def test_budget_dp_counts_every_row_also_with_checkpoints(planned):
    """Checkpointed DP (rows recomputed while backtracking): the count still ends at its
    total, and the plan is the one without checkpoints."""
    from rcdpr.planning import exact
    from rcdpr.planning.result import _groups_of
    from rcdpr.planning.selection import select_configurations
    from rcdpr.planning.switch import SwitchStructure

    p, fmap = planned
    sel = select_configurations(fmap, 10, 0.05)
    f = sel.feasible[sel.filtered]
    st = SwitchStructure(_groups_of(p.configurations(), fmap.n_configs)[sel.filtered])
    cost = np.ones(f.shape)
    got = []
    a = exact._dp_solve(cost, f, st, 1.0, 4, "changes", [3], max_bytes=8 * 4 * f.shape[0] * 40,
                        progress=got.append)
    b = exact._dp_solve(cost, f, st, 1.0, 4, "changes", [3])
    assert_monotone_to_completion(got)
    assert got[-1].total > f.shape[1] - 1          # the recomputation is counted
    np.testing.assert_array_equal(a[0], b[0])


# ------------------------------------------------------------------------------ the estimate
def test_estimate_matches_a_run_of_the_same_map_under_a_fake_clock(small, monkeypatch):
    """Each chunk 'takes' 1 ms per pose on a fake clock: the sample's per-pose cost is that,
    and the estimate of the map equals what the run then takes on the same clock (within 2x,
    the order of magnitude; chunk overheads are all that could differ on a real clock)."""
    p, path = small
    clock = FakeClock()
    real = engine.compute_chunk

    def costly(ctx, s, e):
        clock.t += 1e-3 * (e - s) * ctx.n_points
        return real(ctx, s, e)

    monkeypatch.setattr(engine, "compute_chunk", costly)
    ctx = engine.prepare(p, path)
    sample = engine.measure_pose_cost(ctx, 1, clock=clock, target_seconds=0.05)
    spp, n = sample.seconds_per_pose, sample.poses
    assert spp == pytest.approx(1e-3) and 0 < n <= ctx.n_configs * ctx.n_points
    est = ctx.estimate.with_time(spp, n, 1)
    t0 = clock.t
    engine._run_local(ctx, engine.plan_chunks(ctx.n_configs, 5), 1, lambda *a: None, None)
    assert 0.5 < est.seconds / (clock.t - t0) < 2.0
    assert f"{est.poses:,} poses" in str(est) and "measured on" in str(est)


@pytest.mark.parametrize("cost", [2e-3, 0.1])
def test_the_time_sample_rows_are_map_rows_evaluated_once(small, monkeypatch, tmp_path, cost):
    """Each pose 'takes' ``cost`` on a fake clock. At 2 ms the 0.15 s sample is a few of the 24
    rows: every map row is evaluated once in the map's own context (the sample's rows are
    chunks of the map, not computed again), besides them only the warm-up and the pilot are
    evaluated (at most the warm-up's batch and one configuration more), and the map equals the
    one without a sample bit for bit, with a store too. At 0.1 s a row is too long for the
    sample, which then runs at a few points apart from the map (its rows: none)."""
    from test_feasibility import assert_maps_equal

    from rcdpr.mapping.store import MapStore

    p, path = small
    n_p = path.positions.shape[0]
    clock = FakeClock()
    real_prepare, real_chunk, real_measure = engine.prepare, engine.compute_chunk, \
        engine.measure_pose_cost
    maps, samples, other = [], [], []

    def preparing(*a, **kw):
        maps.append((real_prepare(*a, **kw), np.zeros(24, dtype=int)))
        return maps[-1][0]

    def counting(ctx, s, e):
        clock.t += cost * (e - s) * ctx.n_points
        if ctx is maps[-1][0]:
            maps[-1][1][s:e] += 1
        else:
            other.append((e - s) * ctx.n_points)
        return real_chunk(ctx, s, e)

    def measuring(ctx, workers, todo):
        samples.append(real_measure(ctx, workers, todo, clock=clock))
        return samples[-1]

    monkeypatch.setattr(engine, "prepare", preparing)
    monkeypatch.setattr(engine, "compute_chunk", counting)
    monkeypatch.setattr(engine, "measure_pose_cost", measuring)
    for store in (None, MapStore(tmp_path)):
        other.clear()
        seen = []
        fm = compute_map(p, path, workers=1, store=store, progress=seen.append)
        assert np.all(maps[-1][1] == 1)
        sampled = sum(e - s for s, e in samples[-1].ranges)
        if cost < 0.05:
            assert 0 < sampled < 24 and 0 < samples[-1].poses <= sampled * n_p
            assert sum(other) <= 2 + 2 + 24 * n_p + n_p         # warm-up and pilot
        else:
            assert sampled == 0 and samples[-1].poses > 0
        done = [u.done for u in seen if u.stage == engine.STAGE]
        assert done[0] == sampled and done[-1] == 24 and len(done) > 1  # the sample counts done
        assert_maps_equal(fm, compute_map(p, path, workers=1, estimate=False))
    assert compute_map(p, path, store=store).meta["cache_hit"]


def test_a_refused_map_leaves_none_of_its_sample_in_the_store(small, monkeypatch, tmp_path):
    from rcdpr.mapping.key import map_key
    from rcdpr.mapping.store import MapStore

    p, path = small
    store = MapStore(tmp_path)
    monkeypatch.setenv(admission.TIME_ENV, "1e-9")
    with pytest.raises(admission.AdmissionError):
        compute_map(p, path, workers=1, store=store)
    assert store.finished_chunks(map_key(p, path)) == []


def test_sample_blocks_start_in_the_gaps_spread_and_never_overlap():
    rng = np.random.default_rng(3)
    for _ in range(200):
        n = int(rng.integers(1, 60))
        cuts = np.sort(rng.choice(np.arange(1, 400), size=2 * n, replace=False))
        gaps = [(int(a), int(b)) for a, b in cuts.reshape(-1, 2)]
        k = int(rng.integers(1, 12))
        blocks = engine._sample_blocks(engine._gaps(gaps), k, rng)
        total = sum(b - a for a, b in gaps)
        assert 1 <= len(blocks) <= min(k, total)
        for (s, limit), nxt in zip(blocks, blocks[1:] + [None]):
            assert s < limit and any(a <= s and limit <= b for a, b in gaps)
            assert nxt is None or limit <= nxt[0]


def test_estimate_of_a_real_map_is_its_order_of_magnitude(small):
    """On the real clock, only a factor-of-30 bound (the machine is shared): what is checked
    is the arithmetic and that the sample uses the map's own kernels, not the speed."""
    import time

    p, path = small
    seen = []
    t0 = time.perf_counter()
    fm = compute_map(p, path, workers=1, on_estimate=seen.append)
    wall = time.perf_counter() - t0
    (est,) = seen
    assert est.poses == fm.feasible.size and fm.meta["estimated_seconds"] == est.seconds
    assert est.seconds < 30 * wall + 0.5


def test_a_map_over_the_time_limit_is_refused_naming_estimate_and_limit(small, monkeypatch):
    p, path = small
    monkeypatch.setenv(admission.TIME_ENV, "1e-9")
    with pytest.raises(admission.AdmissionError) as info:
        compute_map(p, path, workers=1)
    text = str(info.value)
    assert "estimated at about" in text and "time limit of" in text and "time_limit" in text
    assert "us/pose measured" in text and "\n" not in text
    assert "--time-limit" in info.value.render("cli")
    monkeypatch.setenv(admission.TIME_ENV, "0")           # 0: no limit
    assert admission.time_limit() == math.inf
    compute_map(p, path, workers=1)
    monkeypatch.setenv(admission.TIME_ENV, "soon")
    with pytest.raises(admission.AdmissionError, match=admission.TIME_ENV):
        admission.time_limit()


def test_time_limit_parameter_overrides_the_environment(monkeypatch):
    monkeypatch.setenv(admission.TIME_ENV, "5")
    try:
        admission.set_time_limit(7200.0)
        assert admission.time_limit() == 7200.0
        for bad in (-1.0, float("nan"), True, "1"):
            with pytest.raises(admission.AdmissionError, match="time_limit"):
                admission.set_time_limit(bad)
    finally:
        admission.set_time_limit(None)
    assert admission.time_limit() == 5.0


# ------------------------------------------------------------------------------ the CLI
@pytest.fixture
def inner40(tmp_path):
    """tubular-inner with a 40-point path (810 x 40 poses), in ``tmp_path``."""
    import pathlib

    cases = pathlib.Path(admission.__file__).parent / "cases"
    (tmp_path / "tubular-inner.path.yaml").write_text(
        (cases / "tubular-inner.path.yaml").read_text().replace("n_points: 500", "n_points: 40"))
    f = tmp_path / "p.yaml"
    f.write_text((cases / "tubular-inner.yaml").read_text())
    return f


def test_cli_map_prints_the_estimate_first_and_progress_only_on_stderr(inner40, tmp_path,
                                                                        capsys):
    from rcdpr.cli import main

    assert main(["map", str(inner40), "--no-cache", "--no-plot", "--out", str(tmp_path)]) == 0
    out, err = capsys.readouterr()
    lines = out.splitlines()
    assert lines[0].startswith("estimate: 810 configurations x 40 path points = 32,400 poses x ")
    assert "limits: time 60 min (--time-limit), memory" in lines[0]
    assert lines[1].startswith("map: computed in") and "\r" not in out
    assert "feasibility map:" not in out                      # progress is stderr's
    for line in err.splitlines():                             # not a TTY: whole lines
        assert line.startswith("feasibility map") and "\r" not in line, err


def test_cli_time_limit_refuses_in_one_line_and_writes_nothing(inner40, tmp_path, capsys,
                                                               monkeypatch):
    from rcdpr.cli import main

    monkeypatch.delenv(admission.TIME_ENV, raising=False)
    out_dir = tmp_path / "o"
    argv = ["map", str(inner40), "--no-cache", "--quiet", "--no-plot", "--out", str(out_dir)]
    assert main(["--time-limit", "1e-6"] + argv) == 2
    out, err = capsys.readouterr()
    assert out.startswith("estimate: 810 configurations") and len(err.splitlines()) == 1, err
    assert err.startswith("rcdpr map: error: layout.parameters: the feasibility map (810 "
                          "configurations x 40 path points, m = 8; 32,400 poses x ")
    assert "more than the time limit of 0.00 s; raise --time-limit" in err
    assert not list(out_dir.iterdir())
    assert admission.TIME_ENV not in __import__("os").environ      # restored
    assert main(["--time-limit", "soon"] + argv) == 2
    assert "--time-limit: must be a time >= 0" in capsys.readouterr().err
    assert main(argv + ["--time-limit", "1e-6"]) == 2            # after the command too
    assert "more than the time limit of 0.00 s" in capsys.readouterr().err
    assert main(["--time-limit", "1e-6"] + argv + ["--memory-budget", "8G"]) == 2
    assert "more than the time limit of 0.00 s" in capsys.readouterr().err   # kept


def test_a_dask_map_is_estimated_with_its_workers(small, monkeypatch):
    """The estimate of a map on a dask scheduler is measured with the map's ``workers``
    threads, as a local map's (a one-thread sample overstated a local cluster several-fold)."""
    from rcdpr.mapping import engine

    p, path = small
    seen = []
    real = engine.measure_pose_cost
    monkeypatch.setattr(engine, "measure_pose_cost",
                        lambda ctx, workers=1, todo=None, **kw: seen.append(workers)
                        or real(ctx, workers, todo, **kw))
    monkeypatch.setattr(engine, "_run_dask",                 # no cluster: the chunks run here
                        lambda ctx, chunks, scheduler, workers, on_done, should_cancel:
                        engine._run_local(ctx, chunks, workers, on_done, should_cancel))
    got = []
    engine.compute_map(p, path, scheduler="local", workers=2, on_estimate=got.append)
    assert seen == [2] and got and got[0].workers == 2


def test_a_slow_map_gets_chunks_of_a_few_seconds(small, monkeypatch):
    """An injected per-pose cost of 20 ms: chunks of 2 s / (20 ms x 3 points) = 33
    configurations instead of the memory-sized ones (progress and cancellation every ~2 s)."""
    p, path = small
    monkeypatch.setenv(admission.TIME_ENV, "0")
    monkeypatch.setattr(engine, "measure_pose_cost",
                        lambda ctx, workers, todo: engine.TimeSample(0.02, 100))
    n_p = len(path.positions)
    fm = compute_map(p, path, workers=1)
    assert fm.meta["chunk_size"] == max(1, int(engine.CHUNK_SECONDS / (0.02 * n_p)))
    assert fm.meta["estimated_seconds"] == pytest.approx(0.02 * fm.feasible.size)
    assert compute_map(p, path, workers=1, chunk_size=500).meta["chunk_size"] == 500


def test_one_request_estimate_counts_cables_triangles_path_and_configurations(monkeypatch):
    """The 12-cable cell: every count of the request in one estimate, each refused above its
    limit naming the limit (a count limit lowered for the test)."""
    import pathlib

    from rcdpr.model import load_problem

    cell = pathlib.Path(__file__).resolve().parents[1] / "examples" / "cells" / "cell12"
    p = load_problem(str(cell / "cell12.yaml"))
    est = engine.estimate_request(p)
    c = est.counts
    assert set(c) == set(admission.COUNTED)
    assert (c["cables"], c["facets"], c["configurations"]) == (12, math.comb(12, 5), 540)
    assert c["triangles"] > 0 and c["path_points"] == 245 and c["via_points"] >= 2
    assert est.peak_stage == "the feasibility map" and est.peak_bytes > 540 * 245 * 26
    assert "540 configurations x 245 path points = 132,300 poses" in str(est)
    est.check()
    monkeypatch.setitem(admission.LIMITS, "mesh_triangles", c["triangles"] - 1)
    with pytest.raises(admission.AdmissionError) as info:
        est.check()
    assert str(info.value) == (f"triangles: {c['triangles']:,} triangles in the largest mesh is "
                               f"more than the limit of {c['triangles'] - 1:,}")
