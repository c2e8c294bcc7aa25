"""Sweeps and weight tuning on a 2-worker Dask LocalCluster (``mdmp sweep``, ``mdmp tune``).

The sweep of 8 small tasks runs end to end through the command line (table, plot, resume); the
failure paths (a task that raises, the time and memory limits, bad grid files) and the tuning
study use the library with one shared cluster.
"""

import dataclasses as dc
import json

import numpy as np
import pandas as pd
import pytest
import yaml

import mdmp_drake.sweep as mut
from mdmp_drake import cli, scenes, tune
from mdmp_drake.pipeline import solve
from mdmp_drake.scene import SceneError, Weights, load_scene_string
from mdmp_drake.sweep_task import apply_overrides

#: 2 scenes x 2 values of M_i x 2 seeds = 8 tasks of about a second each.
GRID = """
scenes: [one_obstacle, two_side_by_side]
grid:
  weights.M_i: [50.0, 100.0]
cases:
  - {refinement.joint: false}
seeds: [0, 1]
limits: {time_s: 120, memory_mb: 3000}
"""
N_TASKS = 8
#: A re-solve with the same scene, weights and seed repeats the solve exactly up to the
#: floating-point noise of a different process (none observed; this allows for it).
REPRODUCE_ATOL = 1e-6


@pytest.fixture(scope="module")
def client():
    c = mut.open_client(workers=2)
    yield c
    mut.close_client(c)


def write_grid(tmp_path, text=GRID):
    path = tmp_path / "grid.yaml"
    path.write_text(text)
    return path


def test_sweep_cli_table_plot_and_resume(tmp_path, capsys):
    grid = write_grid(tmp_path)
    out = tmp_path / "sweep"
    assert cli.main(["sweep", str(grid), "--out", str(out)]) == 0
    first = capsys.readouterr().out
    assert f"{N_TASKS} tasks (0 already finished" in first
    table = pd.read_parquet(out / mut.TABLE_PARQUET)
    assert len(table) == N_TASKS
    assert len(pd.read_csv(out / mut.TABLE_CSV)) == N_TASKS
    assert set(table["scene"]) == {"one_obstacle", "two_side_by_side"}
    assert sorted(table["param.weights.M_i"].unique()) == [50.0, 100.0]
    assert set(table["seed"]) == {0, 1}
    assert (table["status"] == "feasible").all() and table["feasible"].all()
    # Each row holds the solve's own figures: one_obstacle's verified sum d is its 0.102 m
    # overlap (BENCHMARKS.md), and sum d never undercuts zero.
    one = table[table["scene"] == "one_obstacle"]
    np.testing.assert_allclose(one["sum_d"], 0.102, atol=5e-3)
    assert (table["wall_s"] > 0).all() and (table["peak_rss_mb"] > 0).all()
    assert {"mdmp_version", "drake_version", "python_version"} <= set(table.columns)
    assert (out / "summary.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    records = sorted((out / mut.TASKS_DIR).glob("*.json"))
    assert len(records) == N_TASKS
    stamps = [p.stat().st_mtime_ns for p in records]
    # A re-run skips every finished task and writes the same table.
    assert cli.main(["sweep", str(grid), "--out", str(out)]) == 0
    assert f"{N_TASKS} tasks ({N_TASKS} already finished" in capsys.readouterr().out
    assert [p.stat().st_mtime_ns for p in records] == stamps
    again = pd.read_parquet(out / mut.TABLE_PARQUET)
    pd.testing.assert_frame_equal(again, table)


def test_failed_task_is_recorded(tmp_path, client):
    tasks = mut.load_grid(write_grid(tmp_path, """
scenes: [one_obstacle]
grid: {weights.M_i: [100.0, -1.0]}
cases: [{refinement.joint: false}]
"""))
    rows, skipped = mut.run_sweep(tasks, tmp_path / "out", client=client)
    assert skipped == 0
    by_mi = {r["param.weights.M_i"]: r for r in rows}
    assert by_mi[100.0]["status"] == "feasible"
    bad = by_mi[-1.0]
    assert bad["status"] == mut.ERROR and not bad["feasible"]
    assert "SceneError" in bad["error"] and "weights.M_i" in bad["error"]
    # The error is on record: a re-run skips it unless asked to retry.
    _, skipped = mut.run_sweep(tasks, tmp_path / "out", client=client)
    assert skipped == 2
    _, skipped = mut.run_sweep(tasks, tmp_path / "out", client=client, retry_errors=True)
    assert skipped == 1


@pytest.mark.parametrize(("limits", "why"), [
    (mut.Limits(time_s=0.5), "time limit exceeded"),
    (mut.Limits(memory_mb=20.0), "memory limit exceeded"),
])
def test_task_limits(limits, why):
    label, text = mut.scene_text("ias")
    task = mut.Task(label, text, {}, 0, limits)
    row = mut.run_limited(task.payload(), task.limits)
    assert row["status"] == mut.ERROR
    assert row["error"].startswith(why)
    assert row["task_id"] == task.id


@pytest.mark.parametrize(("text", "message"), [
    ("scenes: [one_obstacle]\ngrid: {weights.M_j: [1.0]}\n", "no 'M_j' in Weights"),
    ("scenes: [one_obstacle]\ngrid: {weights.M_i: []}\n", "grid: expected"),
    ("scenes: [one_obstacle]\nseeds: [0.5]\n", "seeds: expected"),
    ("scenes: [one_obstacle]\ncolour: red\n", "unknown keys ['colour']"),
    ("scenes: [no_such_scene]\n", "no bundled scene 'no_such_scene'"),
    ("scenes: []\n", "scenes: expected"),
    ("scenes: [one_obstacle]\nlimits: {time_s: 0}\n", "limits.time_s"),
    ("[1, 2", "not valid YAML"),
])
def test_bad_grid(tmp_path, text, message, capsys):
    path = write_grid(tmp_path, text)
    with pytest.raises(mut.SweepError, match=None) as info:
        mut.load_grid(path)
    assert message in str(info.value) and str(path) in str(info.value)
    assert cli.main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and message in err


def test_settings_product_and_cases():
    combos = mut.settings({"a.x": [1, 2], "b.y": ["p", "q"]}, [{}, {"c.z": True}])
    assert len(combos) == 8
    assert {"a.x": 2, "b.y": "q", "c.z": True} in combos


def test_apply_overrides():
    scene = scenes.load("one_obstacle")
    changed = apply_overrides(scene, {"weights.M_i": 7.0, "planner.solver": "ipopt"},
                              source="one_obstacle")
    assert changed.weights.M_i == 7.0 and changed.planner.solver == "ipopt"
    assert scene.weights.M_i != 7.0  # the original is untouched
    with pytest.raises(SceneError, match=r"planner\.horizon"):
        apply_overrides(scene, {"planner.horizon": 0}, source="one_obstacle")
    with pytest.raises(SceneError, match="no 'colour'"):
        apply_overrides(scene, {"robot.colour": 1}, source="one_obstacle")


def test_tune_matches_or_beats_the_scene_weights(client, tmp_path):
    label, text = mut.scene_text("two_side_by_side")
    setup = tune.TuneSetup.from_text(label, text, seed=0, time_s=120.0)
    outcome = tune.tune(setup, trials=5, client=client)
    assert [t["trial"] for t in outcome.trials] == list(range(5))
    default = outcome.trials[0]
    assert all(default[f"factor.{k}"] == 1.0 for k in tune.TUNED)
    assert default["feasible"]
    assert outcome.best["objective"] <= outcome.default_value
    tune.write_outputs(outcome, tmp_path)
    assert len(pd.read_csv(tmp_path / "trials.csv")) == 5
    # The snippet's weights, pasted into the scene, solve to the best trial's verified sum d.
    snippet = yaml.safe_load((tmp_path / "best_weights.yaml").read_text())
    scene = load_scene_string(text)
    scene = load_scene_string(dc.replace(scene, weights=Weights(**snippet["weights"])).to_yaml())
    result = solve(scene, seed=setup.seed)
    assert result.feasible
    np.testing.assert_allclose(result.sum_d, outcome.best["objective"], atol=REPRODUCE_ATOL)


def test_tune_penalises_infeasible():
    assert tune.objective({"status": "feasible", "feasible": True, "sum_d": 0.3}) == 0.3
    for row in ({"status": "infeasible", "feasible": False, "sum_d": 0.1},
                {"status": "error", "feasible": False, "sum_d": float("nan")}):
        assert tune.objective(row) == tune.PENALTY


def test_task_row_is_json(tmp_path):
    label, text = mut.scene_text("one_obstacle")
    task = mut.Task(label, text, {"refinement.joint": False}, 3)
    row = mut.run_limited(task.payload(), task.limits)
    assert row["status"] == "feasible" and row["seed"] == 3
    assert row["param.refinement.joint"] is False
    assert 0 < row["cpu_s"]
    json.dumps(row)


def test_unreachable_scheduler_is_bad_input(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(mut, "SCHEDULER_TIMEOUT_S", 1)
    out = tmp_path / "out"
    rc = cli.main(["sweep", str(write_grid(tmp_path)), "--out", str(out),
                   "--scheduler", "tcp://127.0.0.1:9"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot start or reach the Dask cluster" in err[0]
    assert not out.exists()


@pytest.mark.parametrize(("argv", "message"), [
    (["tune", "one_obstacle", "--trials", "0"], "--trials must be >= 1"),
    (["tune", "no_such_scene"], "no bundled scene 'no_such_scene'"),
])
def test_tune_bad_input(tmp_path, capsys, argv, message):
    assert cli.main([*argv, "--out", str(tmp_path / "t")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
