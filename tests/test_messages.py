"""Messages that say the fix, warnings for suspect scenes, honest progress, counts in words.

- A shape without its tag, or a tag without its "!", is refused naming the tag to write.
- ``mdmp show`` on a result of a scene that is not bundled says to pass ``--scene FILE``.
- Each scene warning fires on its scene and on none of the bundled scenes.
- The progress line measures planning by the distance to the goal (not the step limit) and
  times every phase; Drake's repeated warnings are said once with their count.
- ``mdmp verify`` says its verdict once; ``--no-polish`` runs no displacement polish at all.
"""

import json
import logging
import math
import re
import warnings

import pytest

from mdmp_drake import cli, scenes
from mdmp_drake.loader import load_scene_string
from mdmp_drake.pipeline import solve
from mdmp_drake.progress import RepeatedLogs, SolveProgress
from mdmp_drake.result import Result
from mdmp_drake.scene import SceneError
from mdmp_drake.scene_warnings import OVERLAP_TOL, SceneWarning, scene_warnings
from mdmp_drake.wording import counted, how_many, plural

# ------------------------------------------------------------------------------------------------
# Errors that say the fix
# ------------------------------------------------------------------------------------------------

SCENE = """
name: t
robot: {{model: dct, geometry: [!Disc {{radius: 0.2}}]}}
start: [-1.5, 0, 0]
goal: [1.5, 0, 0]
workspace: [-2, 2, -1, 1]
obstacles:
  - name: crate
    mode: translate
    pose: [0, 0.5, 0]
    geometry:
      - {shape}
"""
SHAPE0 = "obstacles[0].geometry[0]"


@pytest.mark.parametrize(("shape", "field", "fix"), [
    ("{size: [0.6, 0.4]}", SHAPE0, "write !Box {size: [0.6, 0.4]}"),
    ("{vertices: [[0, 0], [0.3, 0], [0, 0.3]]}", SHAPE0,
     "write !Polygon {vertices: [[0, 0], [0.3, 0], [0, 0.3]]}"),
    ("Disc {radius: 0.25}", SHAPE0, "write !Disc {radius: 0.25}"),
    ("{Disc: {radius: 0.25}}", SHAPE0, "write !Disc {radius: 0.25}"),
    ("!Disc {size: [0.6, 0.4]}", SHAPE0 + ".size", "a Box is written !Box {size: [0.6, 0.4]}"),
    ("!Box {radius: 0.3}", SHAPE0 + ".radius", "a Disc is written !Disc {radius: 0.3}"),
    ("Box {size: [0.3, 0.2]}", None, "write !Box {...}"),
])
def test_shape_error_names_the_tag(shape, field, fix):
    with pytest.raises(SceneError) as info:
        load_scene_string(SCENE.format(shape=shape), check_geometry=False)
    assert info.value.field == field
    assert fix in info.value.reason


def test_untagged_disc_still_loads():
    """Control: the untagged form that is a Disc stays accepted, and an unknown key that names
    no other shape keeps the plain message."""
    scene = load_scene_string(SCENE.format(shape="{radius: 0.25}"), check_geometry=False)
    assert scene.obstacles[0].geometry[0].radius == 0.25
    with pytest.raises(SceneError) as info:
        load_scene_string(SCENE.format(shape="{radius: 0.25, colour: red}"),
                          check_geometry=False)
    assert info.value.reason == "unknown key 'colour' (allowed: offset, radius)"


def test_corpus_has_the_tag_cases(bad_scenes):
    names = {p.stem for p in bad_scenes.files()}
    assert {"untagged_box", "untagged_polygon", "tag_without_bang", "tag_without_bang_flow",
            "wrong_tag_keys"} <= names


def _run_main(argv, capsys) -> tuple[int, str, str]:
    try:
        rc = cli.main(argv)
    except SystemExit as e:  # argparse
        rc = e.code
    out, err = capsys.readouterr()
    return rc, out, err


def test_show_of_an_unbundled_scene_says_pass_scene(tmp_path, capsys):
    path = tmp_path / "result.json"
    Result(scene={"name": "my_room", "hash": "0" * 64}).save(path)
    rc, _, err = _run_main(["show", str(path), "--once"], capsys)
    assert rc == cli.EXIT_BAD_INPUT
    assert len(err.splitlines()) == 1
    assert "'my_room' is not a bundled scene: pass its file with --scene FILE" in err


def test_an_unknown_scene_name_says_how_a_file_is_named(tmp_path, capsys, monkeypatch):
    """A bare name that is no bundled scene: the error says a file is named by its path, and
    names the file when NAME.yaml is there."""
    monkeypatch.chdir(tmp_path)
    rc, _, err = _run_main(["verify", "my_room", "result.json"], capsys)
    assert rc == cli.EXIT_BAD_INPUT and len(err.splitlines()) == 1
    assert "no bundled scene 'my_room'" in err and "named by its path" in err
    (tmp_path / "my_room.yaml").write_text(SCENE.format(shape="!Disc {radius: 0.25}"))
    rc, _, err = _run_main(["verify", "my_room", "result.json"], capsys)
    assert rc == cli.EXIT_BAD_INPUT and err.rstrip().endswith("did you mean the file my_room.yaml?")


# ------------------------------------------------------------------------------------------------
# Warnings for suspect scenes
# ------------------------------------------------------------------------------------------------

BASE = """
name: t
robot: {{model: dct, geometry: [!Disc {{radius: 0.2}}]}}
start: [-1.5, 0, {start_theta}]
goal: [1.5, 0, 0]
workspace: [-2, 2, -1, 1]
obstacles:
  - {{name: crate, mode: translate, pose: [0, 0.5, 0], geometry: [!Disc {{radius: 0.25}}]}}
  - {{name: box, mode: planar, pose: [{box_x}, 0.5, 0], geometry: [!Box {{size: [0.4, 0.4]}}]}}
  - {{name: wall, mode: fixed, pose: [0, -0.8, 0], geometry: [!Box {{size: [1.0, 0.2]}}]}}
  - {{name: chair, mode: rotate, pose: [0.3, {chair_y}, 0], geometry: [!Disc {{radius: 0.1}}]}}
"""
#: The base scene's defects undone: nothing overlaps, every angle is small.
CLEAN = {"start_theta": "0", "box_x": "0.9", "chair_y": "-0.3"}


def _warnings(**defect) -> list[str]:
    text = BASE.format(**{**CLEAN, **defect})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_scene_string(text, source="room.yaml")
    return [str(w.message) for w in caught if issubclass(w.category, SceneWarning)]


def test_clean_scene_has_no_warning():
    assert _warnings() == []


@pytest.mark.parametrize(("defect", "expected"), [
    # The box's left side at x = 0.3 - 0.2 = 0.1 reaches 0.15 into the crate (radius 0.25).
    ({"box_x": "0.3"}, "room.yaml: obstacles[0].pose: movable obstacle 'crate' overlaps movable "
                       "obstacle 'box' (obstacles[1]) by 0.15 m at rest"),
    # The chair (radius 0.1) at y = -0.75 sits inside the wall's top edge at y = -0.7.
    ({"chair_y": "-0.75"}, "room.yaml: obstacles[3].pose: movable obstacle 'chair' overlaps "
                           "fixed obstacle 'wall' (obstacles[2]) by 0.15 m at rest"),
    ({"start_theta": "17"}, "room.yaml: start[2]: angle 17 is outside [-2 pi, 2 pi]: angles are "
                            "radians (17 degrees is 0.2967 rad)"),
])
def test_warning_fires_on_its_scene(defect, expected):
    assert _warnings(**defect) == [expected]


def test_touching_is_not_an_overlap():
    """The box's side exactly against the crate (x = 0.25 + 0.2): within OVERLAP_TOL."""
    assert _warnings(box_x="0.45") == []
    assert OVERLAP_TOL < 1e-3


def test_angle_warning_everywhere():
    scene = load_scene_string(BASE.format(**CLEAN), warn=False)
    scene.obstacles[1].pose[2] = -7.0
    scene.obstacles[1].geometry[0].offset[2] = 90.0
    scene.planner.goal_angle_tolerance = 10.0
    fields = [f for f, _ in scene_warnings(scene)]
    assert fields == ["planner.goal_angle_tolerance", "obstacles[1].pose[2]",
                      "obstacles[1].geometry[0].offset[2]"]


@pytest.mark.parametrize("name", scenes.names() + scenes.names("namosim"))
def test_no_warning_on_bundled_scenes(name):
    with warnings.catch_warnings():
        warnings.simplefilter("error", SceneWarning)
        scenes.load(name)


def test_no_warning_on_clutter35():
    from mdmp_drake.generate import clutter_scene

    assert scene_warnings(clutter_scene(35)) == []


def test_cli_prints_a_warning_as_one_line(tmp_path, capsys):
    path = tmp_path / "room.yaml"
    path.write_text(BASE.format(**{**CLEAN, "start_theta": "90"}))
    cli._load_scene(str(path))
    out, err = capsys.readouterr()
    assert out == ""
    assert err.splitlines() == [f"mdmp: warning: {path}: start[2]: angle 90 is outside "
                                "[-2 pi, 2 pi]: angles are radians (90 degrees is 1.571 rad)"]


# ------------------------------------------------------------------------------------------------
# Progress, repeated logs, counts
# ------------------------------------------------------------------------------------------------


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_planning_is_measured_by_the_distance_to_the_goal():
    clock = Clock()
    p = SolveProgress([-3.0, 0.0, 0.0], [3.0, 0.0, 0.0], clock=clock)
    assert p.total_m == 6.0  # the start-goal distance, whatever planner.max_steps says
    p.phase("planning")
    clock.t = 2.0
    p(9, [0.0, 0.0, 0.0])  # half way in 2 s: about 2 s left
    assert p.text() == "planning: 10 steps, 3.00 of 6.00 m to the goal covered, about 2.00 s left"
    clock.t = 2.5
    p(10, [-0.5, 0.0, 0.0])  # a step back keeps the distance covered so far
    assert "3.00 of 6.00 m" in p.text()


def test_no_estimate_before_the_robot_moves():
    clock = Clock()
    p = SolveProgress([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], clock=clock)
    clock.t = 1.0
    p(0, [0.0, 0.0, 0.5])  # turned in place
    assert p.text() == "planning: 1 step, 0.00 of 1.00 m to the goal covered"


def test_every_phase_is_timed():
    clock = Clock()
    p = SolveProgress([0, 0, 0], [1, 0, 0], clock=clock)
    for name, t in [("planning", 0.0), ("refinement", 0.5), ("polish", 0.75),
                    ("verify", 2.0)]:
        clock.t = t
        p.phase(name)
    clock.t = 2.25
    assert p.text() == ("planning 0.50 s · refinement 0.25 s · polish 1.25 s · verify "
                        "0.25 s...")
    p.close()
    assert p.phases() == [("planning", 0.5), ("refinement", 0.25), ("polish", 1.25),
                          ("verify", 0.25)]


def test_rounds_restart_the_planning_part():
    clock = Clock()
    p = SolveProgress([0, 0, 0], [1, 0, 0], clock=clock)
    p(0, [0.5, 0, 0])
    p.phase("verify")
    clock.t = 1.5
    p(0, [0.25, 0, 0])  # the closed loop's next round plans again
    assert p.text() == ("round 1 1.50 s · planning (round 2): 1 step, 0.25 of 1.00 m to the "
                        "goal covered")
    assert [name for name, _ in p.phases()] == ["planning", "verify"]


def test_repeated_drake_warnings_are_one_line():
    logger = logging.getLogger("drake")
    seen = []
    handler = logging.Handler()
    handler.emit = seen.append
    logger.addHandler(handler)
    try:
        with RepeatedLogs() as logs:
            for _ in range(33):
                logger.warning("IPOPT terminated after exceeding the maximum iteration limit.")
            logger.warning("something else")
    finally:
        logger.removeHandler(handler)
    assert seen == []
    assert logs.lines() == [
        "drake warning (33 times): IPOPT terminated after exceeding the maximum iteration limit.",
        "drake warning (once): something else"]


def test_a_solve_says_its_repeated_warnings_once():
    """``solve`` from Python holds Drake's messages back and says each once with its count;
    under ``mdmp``'s RepeatedLogs (installed first) it leaves them to it."""
    from mdmp_drake.progress import logs_said_once

    logger = logging.getLogger("drake")

    @logs_said_once
    def solve_like():
        for _ in range(3):
            logger.warning("IPOPT terminated after exceeding the maximum iteration limit.")
        return 7

    seen = []
    handler = logging.Handler()
    handler.emit = seen.append
    logger.addHandler(handler)
    try:
        assert solve_like() == 7
        said = [r.getMessage() for r in seen]
        seen.clear()
        with RepeatedLogs() as outer:
            solve_like()
    finally:
        logger.removeHandler(handler)
    assert said == ["IPOPT terminated after exceeding the maximum iteration limit. (3 times "
                    "during solve_like())"]
    assert seen == []
    assert outer.lines() == ["drake warning (3 times): IPOPT terminated after exceeding the "
                             "maximum iteration limit."]


def test_counts_in_words():
    assert counted(1, "seed") == "1 seed"
    assert counted(0, "seed") == "0 seeds"
    assert counted(2, "vertex", "vertices") == "2 vertices"
    assert plural(1, "step") == "step"
    assert how_many(0, "verified") == "none verified"
    assert how_many(0, "verified", of=3) == "none of 3 verified"
    assert how_many(1, "verified", of=1) == "1 of 1 verified"
    assert how_many(3, "verified", of=3) == "all 3 verified"


# ------------------------------------------------------------------------------------------------
# A solve: its phases, its summary, verify's verdict, --no-polish
# ------------------------------------------------------------------------------------------------

#: Wall-clock limit (s) of a solve of one_obstacle in a subprocess: about 5 s on a loaded
#: 2-core machine, Drake's import included.
SUBPROCESS_TIMEOUT = 120
#: sum d of one_obstacle on main (BENCHMARKS.md): the default solve must keep it to the bit.
ONE_OBSTACLE_SUM_D = 0.10221000000000002


class Recorder:
    """A progress argument that records the steps and phases it is told of."""

    def __init__(self):
        self.steps, self.seen = 0, []

    def __call__(self, k, x):
        self.steps += 1

    def phase(self, name):
        self.seen.append(name)


@pytest.fixture(scope="module")
def one_obstacle():
    scene = scenes.load("one_obstacle")
    rec = Recorder()
    return scene, solve(scene, progress=rec), rec


def test_solve_reports_each_phase(one_obstacle):
    _, result, rec = one_obstacle
    assert result.sum_d == ONE_OBSTACLE_SUM_D
    assert rec.steps >= result.timings.steps > 0
    assert rec.seen[0] == "planning"
    assert rec.seen[-1] == "verify"
    assert {"refinement", "polish", "joint polish"} <= set(rec.seen)


def test_summary_tables_the_moved_obstacles(one_obstacle):
    scene, result, _ = one_obstacle
    text = cli._summary(result, None, scene=scene)
    assert "moved obstacles:" in text
    row = next(line for line in text.splitlines() if "] " in line and "translate" in line)
    assert row.split()[0] == "[0]" and row.split()[-1] == f"{result.sum_d:.4f}"
    assert (f"sum d = sum of c_i |d_i| = {result.sum_d:.4f}, |d_i| = |shift| m (translate)"
            in text)


def test_summary_states_each_modes_units():
    """A shift in m, a turn in rad, a planar turn costed by rho_i: the table and the sum d line
    say each in its unit (the base scene: crate translate, box planar, chair rotate)."""
    from mdmp_drake.geometry import displacement_size
    from mdmp_drake.result import ObstacleResult

    scene = load_scene_string(BASE.format(**CLEAN), warn=False)
    moves = {"crate": [0.3, 0.4], "box": [0.0, 0.0, 0.1], "chair": [-0.2]}
    by_name = {o.name: o for o in scene.obstacles}
    obstacles = [ObstacleResult(n, by_name[n].mode, d=displacement_size(by_name[n], d),
                                displacement=d) for n, d in moves.items()]
    result = Result(obstacles=obstacles, sum_d=sum(o.d for o in obstacles))
    rows = {line.split()[1]: line.split() for line in cli._obstacle_rows(scene, result)
            if line.startswith("  [")}
    assert rows["crate"][2:] == ["translate", "0.5000", "-", "1", "0.5000"]
    assert rows["chair"][2:] == ["rotate", "-", "0.2000", "1", "0.2000"]
    rho = math.hypot(0.2, 0.2)  # the box's circumradius about its pivot
    assert rows["box"][2:] == ["planar", "(rho_i", f"{rho:.3g}", "m)", "0.0000", "0.1000", "1",
                               f"{rho * 0.1:.4f}"]
    last = cli._obstacle_rows(scene, result)[-1]
    assert last == (f"  sum d = sum of c_i |d_i| = {result.sum_d:.4f}, |d_i| = |shift| m "
                    "(translate); |turn| rad, counted as m (1 m per rad) (rotate); |shift| + "
                    "rho_i |turn| m (rho_i m per rad) (planar)")


def test_summary_counts_sub_snap_moves_apart():
    """The summary's moved count says how many moved by at least the snap tolerance (the count
    plan.png shows), and stays the bare ``Result.moved`` when every move reaches it."""
    from mdmp_drake.pipeline import SNAP_TOL
    from mdmp_drake.result import ObstacleResult

    sizes = {"crate": 0.5, "box": SNAP_TOL, "chair": SNAP_TOL / 10}  # at and below the cut
    obstacles = [ObstacleResult(n, "translate", d=d) for n, d in sizes.items()]
    result = Result(obstacles=obstacles, moved=3, touched=2)
    line = next(ln for ln in cli._summary(result, None).splitlines()
                if ln.startswith("obstacles touched / moved"))
    assert line.split(maxsplit=4)[-1] == f"2 / 3 (2 by |d| >= {SNAP_TOL:g})"
    result = Result(obstacles=obstacles[:2], moved=2, touched=2)
    line = next(ln for ln in cli._summary(result, None).splitlines()
                if ln.startswith("obstacles touched / moved"))
    assert line.split(maxsplit=4)[-1] == "2 / 2"


def test_show_says_its_url_once(one_obstacle, tmp_path, capsys, caplog):
    """show prints the meshcat URL once, on stdout; Drake's own "Meshcat listening" log line
    (its logger ``drake`` at INFO) is kept out."""
    _, result, _ = one_obstacle
    path = tmp_path / "result.json"
    result.save(path)
    capsys.readouterr()
    caplog.set_level(logging.INFO, logger="drake")
    assert cli.main(["show", str(path), "--once", "--port", "0"]) == cli.EXIT_FEASIBLE
    out, _ = capsys.readouterr()
    assert len(re.findall(r"http://\S+", out)) == 1 and out.startswith("meshcat: http://")
    assert not [r for r in caplog.records if "Meshcat listening" in r.getMessage()]


def test_verify_says_its_verdict_once(one_obstacle, tmp_path, capsys):
    _, result, _ = one_obstacle
    path = tmp_path / "result.json"
    result.save(path)
    data = json.loads(path.read_text())
    for o in data["obstacles"]:
        o["displacement"] = [0.0] * len(o["displacement"])
    path.write_text(json.dumps(data))
    rc, out, _ = _run_main(["verify", "one_obstacle", str(path)], capsys)
    assert rc == cli.EXIT_NOT_FEASIBLE
    verdicts = [ln for ln in out.splitlines() if "feasible" in ln.split(":")[0]]
    assert len(verdicts) == 1 and verdicts[0].startswith("not feasible: 1 violation (")


def test_no_polish_runs_no_polish():
    """--no-polish: neither the polish on the planned path nor the one on the joint polish's
    path runs (its record stays empty), and the joint polish still does."""
    scene = scenes.load("doorway")
    result = solve(scene, polish_result=False)
    assert result.refinement.polish is None
    assert result.refinement.path_polish is None
    assert result.refinement.joint is not None
    assert "polish on the joint path" not in result.message
    assert math.isfinite(result.sum_d)


def test_starts_say_where_the_wall_clock_went():
    """Three routes in two processes: route 1 here, routes 2 and 3 in one worker after its
    start-up, one after another; the message says so with the times."""
    from mdmp_drake import starts
    from mdmp_drake.result import FEASIBLE

    done = [(Result(status=FEASIBLE, feasible=True, sum_d=d, message="m"), w)
            for d, w in [(1.0, 11.0), (1.5, 20.0), (2.0, 19.5)]]
    kept = starts._keep(done, 3, 45.0, began=[0.2, 5.1, 25.1], workers=2)
    assert kept.message == (
        "starts: route 1 of 3 kept (the lowest verified sum d, 1.0000), 3 routes solved in "
        "50.5 s together in 2 processes, 45.0 s of wall clock: route 1 here from 0.2 s, routes 2 "
        "and 3 in 1 worker process from 5.1 s, 25.1 s (worker start-up, then one after "
        "another); m")
    rows = dict(cli._start_rows(kept))
    assert rows["route 1 (kept)"] == "feasible, sum d 1.0000, 0 moved, 11.00 s"
    assert rows["starts' time"].startswith("3 routes solved in 50.50 s together, 45.00 s of wall")


def test_a_workers_repeated_warnings_are_counted_where_reported():
    """A worker's counts, replayed in the reporting process: once per message with its count
    for a plain handler, and added to the counts of a RepeatedLogs there."""
    logger = logging.getLogger("drake")
    seen = []
    handler = logging.Handler()
    handler.emit = seen.append
    logger.addHandler(handler)
    message = "IPOPT terminated after exceeding the maximum iteration limit."
    worker = {("warning", message): 12}
    try:
        RepeatedLogs.replay(worker, "in route 2")
        with RepeatedLogs() as here:
            logger.warning(message)
            RepeatedLogs.replay(worker, "in route 2")
    finally:
        logger.removeHandler(handler)
    assert [(r.levelno, r.getMessage()) for r in seen] == [
        (logging.WARNING, f"{message} (12 times in route 2)")]
    assert here.lines() == [f"drake warning (13 times): {message}"]


def test_no_polish_reaches_the_joint_starts(monkeypatch):
    """With more joint starts, --no-polish runs no displacement polish anywhere: not on the
    planned path, not on the joint polish's path, not on any joint start's path."""
    from mdmp_drake import joint_starts, pipeline

    calls = []

    def counted_polish(program, displacements, *args, **kwargs):
        calls.append(len(displacements))
        raise AssertionError("a displacement polish ran under polish_result=False")

    monkeypatch.setattr(pipeline, "polish", counted_polish)
    monkeypatch.setattr(joint_starts, "polish", counted_polish)
    result = solve(scenes.load("doorway"), polish_result=False, joint_starts=2)
    assert result.refinement.joint_starts, "the joint starts ran"
    assert calls == []


def test_mdmp_says_each_drake_message_once(tmp_path):
    """``mdmp solve --solver ipopt`` in a process of its own (pytest's log capture would hide
    Drake's handler): IPOPT's iteration-limit message, once per planning step that hits the
    limit, comes out as one line with its count, never raw."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "mdmp_drake.cli", "solve", "one_obstacle",
                           "--solver", "ipopt", "--out", str(tmp_path / "o"), "--no-html",
                           "--no-png", "--quiet"], capture_output=True, text=True,
                          timeout=SUBPROCESS_TIMEOUT)
    assert proc.returncode == cli.EXIT_FEASIBLE, proc.stderr
    assert "WARNING:drake" not in proc.stderr
    said = [line for line in proc.stderr.splitlines() if line.startswith("mdmp: drake ")]
    messages = [line.partition("): ")[2] for line in said]
    assert len(messages) == len(set(messages)), said
    assert all(" times): " in line or " (once): " in line for line in said)
