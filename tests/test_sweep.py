"""Sweeps and weight tuning on a 2-worker Dask LocalCluster (``mdmp sweep``, ``mdmp tune``).

The sweep of 8 small tasks runs end to end through the command line (table, plot, resume); the
failure paths (a task that raises, the time and memory limits, bad grid files) and the tuning
study use the library with one shared cluster.
"""

import dataclasses as dc
import json
import os

import numpy as np
import pandas as pd
import pytest
import yaml

import mdmp_drake.sweep as mut
from mdmp_drake import cli, scenes, tune
from mdmp_drake.loader import load_scene_string
from mdmp_drake.pipeline import solve
from mdmp_drake.scene import SceneError, Weights
from mdmp_drake.sweep_task import apply_overrides, base_row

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
    # A robot disc of 0.7 m is a valid value, but one_obstacle's 1.2 m wide workspace cannot
    # hold it at the start: a check of the Drake world, made by the task, not the grid check.
    tasks = mut.load_grid(write_grid(tmp_path, """
scenes: [one_obstacle]
grid: {robot.geometry: [[!Disc {radius: 0.2}], [{Disc: {radius: 0.7}}]]}
cases: [{refinement.joint: false}]
"""))
    rows, skipped = mut.run_sweep(tasks, tmp_path / "out", client=client)
    assert skipped == 0
    by_r = {json.loads(r["param.robot.geometry"])[0]["Disc"]["radius"]: r for r in rows}
    assert by_r[0.2]["status"] == "feasible"
    bad = by_r[0.7]
    assert bad["status"] == mut.ERROR and not bad["feasible"]
    assert "SceneError" in bad["error"] and "start" in bad["error"]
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
    # Values and seeds are checked on every scene before anything runs (exit 2, not 1).
    ("scenes: [one_obstacle]\ngrid: {weights.M_i: [100.0, -1.0]}\n",
     "grid.weights.M_i[1]: on scene one_obstacle: weights.M_i: must be in"),
    ("scenes: [one_obstacle]\ngrid: {weights.M_i: [crate]}\n", "expected a number"),
    ("scenes: [one_obstacle]\ngrid: {planner.horizon: [21.0]}\n", "expected an integer"),
    ("scenes: [one_obstacle]\ngrid: {robot.geometry: [[{Disc: {radius: 0.0}}]]}\n",
     "robot.geometry[0].radius: must be in"),
    ("scenes: [one_obstacle]\ngrid: {robot.geometry: [[{Box: {size: [1.0]}}]]}\n",
     "robot.geometry[0].size: expected 2 entries"),
    ("scenes: [one_obstacle]\ncases: [{weights.M_u: [1.0]}]\n", "cases[0]"),
    ("scenes: [one_obstacle]\nseeds: [-1]\n", "seeds[0]: a seed is in [0, 4294967295]"),
    ("scenes: [one_obstacle]\nlimits: {time_s: .inf}\n", "limits.time_s"),
    ("scenes: [one_obstacle]\nlimits: [1]\n", "limits: expected a mapping"),
    ("scenes: [one_obstacle]\ngrid: {weights.M_i: [1.0, 2.0]}\ngrid: {}\n",
     "duplicate key 'grid'"),
    # A task named twice (each would be run once but counted and tabulated twice).
    ("scenes: [one_obstacle, doorway, one_obstacle]\n", "scenes[2]: \"one_obstacle\" is given "
     "twice (also scenes[0])"),
    ("scenes: [one_obstacle]\nseeds: [0, 1, 0]\n", "seeds[2]: 0 is given twice"),
    ("scenes: [one_obstacle]\ngrid: {weights.M_i: [1.0, 2.0, 1.0]}\n",
     "grid.weights.M_i[2]: 1.0 is given twice"),
    ("scenes: [one_obstacle]\ncases: [{weights.M_i: 1.0}, {weights.M_i: 1.0}]\n",
     "cases[1]: {\"weights.M_i\": 1.0} is given twice"),
    ("scenes: [one_obstacle]\ngrid: {weights.M_i: [1.0, 2.0]}\n"
     "cases: [{weights.M_i: 2.0}, {weights.M_i: 3.0}]\n", "the same task as scenes[0]"),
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
    assert "cannot connect to 127.0.0.1:9" in err[0]
    assert not out.exists()


@pytest.mark.parametrize(("argv", "message"), [
    (["tune", "one_obstacle", "--trials", "0"], "--trials must be an integer in [1, "),
    (["tune", "no_such_scene"], "no bundled scene 'no_such_scene'"),
    (["tune", "one_obstacle", "--seed", "-1"], "--seed must be an integer in [0, 4294967295]"),
    (["tune", "one_obstacle", "--time-limit", "-1"], "--time-limit must be a finite number"),
    (["tune", "one_obstacle", "--time-limit", "nan"], "--time-limit must be a finite number"),
    (["tune", "one_obstacle", "--time-limit", "inf"], "--time-limit must be a finite number"),
])
def test_tune_bad_input(tmp_path, capsys, argv, message):
    assert cli.main([*argv, "--out", str(tmp_path / "t")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


# ------------------------------------------------------------------------------------------------
# Guarded reading of grids and task records
# ------------------------------------------------------------------------------------------------

#: 2 scenes x 6 fields of 20 values x 2 seeds: 2.56e8 tasks in a few hundred bytes.
HUGE_GRID = "scenes: [one_obstacle, doorway]\nseeds: [0, 1]\ngrid:\n" + "".join(
    f"  {k}: [{', '.join(str(float(v + 1)) for v in range(20))}]\n"
    for k in ("weights.M_i", "refinement.delta", "planner.goal_tolerance",
              "weights.huber_delta", "robot.time_step", "refinement.samples"))
#: Nine levels of ten aliases: 10**9 values once expanded.
ALIAS_GRID = "scenes: [one_obstacle]\nx0: &a0 [" + ", ".join(["1.0"] * 10) + "]\n" + "".join(
    f"x{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]\n" for i in range(1, 9))


@pytest.mark.parametrize("what", ["fifo_grid", "dev_zero_grid", "fifo_scene", "nested",
                                  "aliases", "huge_product"])
def test_grid_guards(tmp_path, capsys, what):
    path = tmp_path / "grid.yaml"
    if what == "fifo_grid":
        os.mkfifo(path)
    elif what == "dev_zero_grid":
        path.symlink_to("/dev/zero")
    elif what == "fifo_scene":
        os.mkfifo(tmp_path / "pipe.yaml")
        path.write_text("scenes: [pipe.yaml]\n")
    else:
        path.write_text({"nested": "scenes: [one_obstacle]\ngrid: " + "[" * 5000 + "]" * 5000,
                         "aliases": ALIAS_GRID, "huge_product": HUGE_GRID}[what])
    expected = {"fifo_grid": "a FIFO", "dev_zero_grid": "a character device",
                "fifo_scene": "a FIFO", "nested": "nested more than",
                "aliases": "YAML nodes once aliases are expanded",
                "huge_product": f"expands to 2.56e+08 tasks, more than {mut.MAX_TASKS}"}[what]
    assert cli.main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0], err


def _row(task_id: str, **changes) -> dict:
    row = base_row({"id": task_id, "scene": "one_obstacle", "seed": 0, "overrides": {}})
    row.update(status="feasible", feasible=True, sum_y=0.1, sum_d=0.102, moved=1, touched=1)
    row.update(changes)
    return row


def test_records_round_trip_and_refuse_damage(tmp_path):
    out = tmp_path / "out"
    mut._record(out, _row("a" * 16))
    rows, notes = mut.read_records(out)
    assert list(rows) == ["a" * 16] and notes == []
    assert rows["a" * 16]["sum_d"] == 0.102
    folder = out / mut.TASKS_DIR
    # Forged: sum d -5 with the digest recomputed, then a plain edit that keeps the old digest.
    mut._record(out, _row("b" * 16, sum_d=-5.0))
    good = json.loads((folder / ("a" * 16 + ".json")).read_text())
    edited = {**good, "sum_d": 0.001}
    (folder / ("c" * 16 + ".json")).write_text(json.dumps({**edited, "task_id": "c" * 16}))
    (folder / ("d" * 16 + ".json")).write_text("[]")
    no_status = {k: v for k, v in good.items() if k != "status"}
    (folder / ("e" * 16 + ".json")).write_text(json.dumps(no_status))
    list_status = {**good, "status": ["feasible"]}
    (folder / ("f" * 16 + ".json")).write_text(json.dumps(list_status))
    (folder / ("0" * 16 + ".json")).symlink_to("/dev/zero")
    (folder / ("1" * 16 + ".json")).write_text(json.dumps(good)[:40])  # truncated
    (folder / ("2" * 16 + ".json")).write_text(json.dumps(good))  # another task's record
    rows, notes = mut.read_records(out)
    assert list(rows) == ["a" * 16]
    assert len(notes) == 8 and all("the task runs again" in n for n in notes)
    joined = "\n".join(notes)
    for why in ("a feasible plan with sum d -5.0", "digest does not match", "not a JSON object",
                "no 'status'", "status: expected str", "a character device", "not valid JSON",
                "it records task 'aaaa"):
        assert why in joined, why


def test_records_are_those_of_the_grids_tasks(tmp_path):
    label, text = mut.scene_text("one_obstacle")
    task = mut.Task(label, text, {"weights.M_i": 50.0}, 3)
    out = tmp_path / "out"
    folder = out / mut.TASKS_DIR
    honest = {**base_row(task.payload()), "status": "feasible", "feasible": True, "sum_y": 0.1,
              "sum_d": 0.102, "moved": 1, "touched": 1}
    mut._record(out, honest)
    assert list(mut.read_records(out, [task])[0]) == [task.id]
    # The digest recomputed over another scene, seed or parameter, under the task's own id.
    for key, value in (("scene", "doorway"), ("seed", 4), ("param.weights.M_i", 1e6),
                       ("param.weights.M_u", 1.0)):
        mut._record(out, {**honest, key: value})
        rows, notes = mut.read_records(out, [task])
        assert rows == {} and len(notes) == 1 and key in notes[0], notes
    # Files that are no task of the grid are not read at all: junk, a FIFO, another record.
    mut._record(out, honest)
    for i in range(50):
        (folder / f"junk{i}.json").write_text("[" * 10_000)
    os.mkfifo(folder / "pipe.json")
    mut._record(out, {**honest, "task_id": "f" * 16})
    assert mut.read_records(out, [task]) == (mut.read_records(out, [task])[0], [])
    assert list(mut.read_records(out, [task])[0]) == [task.id]


def test_records_folder_that_cannot_be_written(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / mut.TASKS_DIR).symlink_to("/proc/self/fdinfo")  # a folder where no file can be made
    with pytest.raises(mut.SweepError, match="cannot write task records there"):
        mut.check_records_folder(out)
    grid = write_grid(tmp_path, "scenes: [one_obstacle]\n")
    assert cli.main(["sweep", str(grid), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"mdmp: error: {out / mut.TASKS_DIR}: cannot write task records there: "
                   "No such file or directory"]
    mut.check_records_folder(tmp_path / "fresh")  # made, written and left empty
    assert list((tmp_path / "fresh" / mut.TASKS_DIR).iterdir()) == []


def test_tasks_folder_that_is_a_file(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / mut.TASKS_DIR).write_text("not a folder")
    grid = write_grid(tmp_path, "scenes: [one_obstacle]\n")
    assert cli.main(["sweep", str(grid), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exists and is not a folder" in err[0]


def test_same_scene_by_two_names_is_one_task(tmp_path):
    text = scenes.path("one_obstacle").read_text()
    (tmp_path / "one_obstacle.yaml").write_text(text)  # the bundled scene under its own label
    (tmp_path / "copy.yaml").write_text(text)  # another label: another task
    same = tmp_path / "same.yaml"
    same.write_text("scenes: [one_obstacle, one_obstacle.yaml]\n")
    with pytest.raises(mut.SweepError, match=r"\(one_obstacle\.yaml\).*same task as scenes"):
        mut.load_grid(same)
    other = tmp_path / "other.yaml"
    other.write_text("scenes: [one_obstacle, copy.yaml]\n")
    assert len(mut.load_grid(other)) == 2


@pytest.mark.parametrize("out", ["/proc/self/sweep", "file/sweep", "proc_link"])
def test_out_folder_that_cannot_be_made(tmp_path, out, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "file").write_text("a file where the folder's parent would be")
    (tmp_path / "proc_link").symlink_to("/proc/self/fdinfo")  # a folder that takes no file
    grid = write_grid(tmp_path, "scenes: [one_obstacle]\n")
    assert cli.main(["sweep", str(grid), "--out", out]) == 2
    assert cli.main(["tune", "one_obstacle", "--trials", "1", "--out", out]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith(f"mdmp: error: --out {out}: cannot make")
                                 for line in err)


def test_damaged_record_runs_again(tmp_path, capsys):
    grid = write_grid(tmp_path, "scenes: [one_obstacle]\ncases: [{refinement.joint: false}]\n")
    out = tmp_path / "sweep"
    assert cli.main(["sweep", str(grid), "--out", str(out), "--workers", "1"]) == 0
    (record,) = (out / mut.TASKS_DIR).glob("*.json")
    honest = json.loads(record.read_text())
    record.write_text(json.dumps({**honest, "sum_d": -5.0}))
    capsys.readouterr()
    assert cli.main(["sweep", str(grid), "--out", str(out), "--workers", "1"]) == 0
    captured = capsys.readouterr()
    assert "1 task (0 already finished" in captured.out
    assert "task record not trusted" in captured.err
    assert json.loads(record.read_text())["sum_d"] == honest["sum_d"]


# ------------------------------------------------------------------------------------------------
# Tuning: proposals inside the loader's ranges, the scene's weights kept within the margin
# ------------------------------------------------------------------------------------------------


def test_tune_factors_stay_in_the_loader_ranges():
    from mdmp_drake.scene import MAX_WEIGHT

    label, text = mut.scene_text("one_obstacle")
    setup = tune.TuneSetup.from_text(label, text)
    setup.weights = dc.replace(setup.weights, M_i=5e8, M_g=[1e8, 1e8, 1.0])
    assert setup.factor_range("M_i") == (1 / tune.FACTOR_RANGE, 2.0)
    assert setup.factor_range("M_g") == (1 / tune.FACTOR_RANGE, tune.FACTOR_RANGE)
    assert setup.factor_range("M_u") == (1 / tune.FACTOR_RANGE, tune.FACTOR_RANGE)
    top = setup.weights_for({k: setup.factor_range(k)[1] for k in tune.TUNED})
    assert top["weights.M_i"] <= MAX_WEIGHT and max(top["weights.M_g"]) <= MAX_WEIGHT
    # The loader accepts every weight at the ends of the ranges.
    apply_overrides(scenes.load("one_obstacle"), top, source=label)
    with pytest.raises(ValueError, match="--seed"):
        tune.TuneSetup.from_text(label, text, seed=-1)


def _outcome(objectives: list[float]) -> tune.TuneOutcome:
    label, text = mut.scene_text("one_obstacle")
    setup = tune.TuneSetup.from_text(label, text)
    trials = [{"trial": i, "objective": v, "feasible": v < tune.PENALTY,
               **{f"weights.{k}": getattr(setup.weights, k) for k in tune.TUNED}}
              for i, v in enumerate(objectives)]
    return tune.TuneOutcome(setup, trials)


def test_tune_keeps_the_scene_weights_within_the_margin():
    own = 0.5
    noise = _outcome([own, own - 1.2e-10, own * 1.1])
    assert noise.lowest["trial"] == 1 and noise.best["trial"] == 0
    assert "its weights are kept" in tune.summary(noise)
    real = _outcome([own, own * (1 - 2 * tune.KEEP_MARGIN)])
    assert real.best["trial"] == 1
    rescued = _outcome([tune.PENALTY, 3.0])
    assert rescued.best["trial"] == 1


def test_tune_counts_in_words():
    one = _outcome([0.5])
    assert tune.summary(one).startswith("1 trial (1 feasible); ")
    assert " over 1 trial (Optuna TPE" in tune.weights_snippet(one)
    assert tune.summary(_outcome([0.5, 0.6])).startswith("2 trials (2 feasible); ")


def test_tune_scene_linked_to_dev_zero(tmp_path, capsys):
    scene = tmp_path / "zero.yaml"
    scene.symlink_to("/dev/zero")
    assert cli.main(["tune", str(scene), "--out", str(tmp_path / "t")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a character device" in err[0] and str(scene) in err[0]
