"""The ``mdmp`` command line: bad input, a small solve end to end, and ``mdmp verify``.

Every file of the malformed-scene corpus (``tests/data/bad_scenes``, plus the generated huge
file) goes through ``mdmp solve FILE --out DIR``: exit code 2, exactly one line on stderr naming
the file and the field, no traceback, and no output folder left behind. The corpus runs through
``mdmp_drake.cli.main`` in this process (a fresh interpreter costs about a second of Drake import
per file); a handful of files also run as real subprocesses, which proves the same end to end.
"""

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import traceback
from pathlib import Path

import pytest

from mdmp_drake import cli, scenes

#: Wall-clock limit of one subprocess run, in seconds.
SUBPROCESS_TIMEOUT = 120
#: Corpus files that also run as real subprocesses: a syntax error, a schema error, a check that
#: builds the Drake world, a binary file.
SUBPROCESS_FILES = ("syntax_error", "nan_radius", "goal_inside_fixed", "binary")


def _run_main(argv: list[str], capsys) -> tuple[int, str, str]:
    """``cli.main(argv)`` in this process: (exit code, stdout, stderr); fails on an exception."""
    try:
        rc = cli.main(argv)
    except SystemExit as e:  # argparse
        rc = e.code
    except Exception:
        pytest.fail(f"an exception escaped cli.main({argv}):\n{traceback.format_exc()}")
    out, err = capsys.readouterr()
    return rc, out, err


def _mdmp(*args: str, cwd: Path | None = None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "mdmp_drake.cli", *args], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait(proc: subprocess.Popen) -> tuple[int, str, str]:
    out, err = proc.communicate(timeout=SUBPROCESS_TIMEOUT)
    return proc.returncode, out, err


def _check_bad_input(rc, err: str, path: Path, out_dir: Path, corpus) -> None:
    assert rc == cli.EXIT_BAD_INPUT, err
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and err.endswith("\n"), f"expected one line on stderr, got {err!r}"
    assert path.name in lines[0]
    field = corpus.expected_field(path)
    if field is not None:
        assert field in lines[0]
    assert not out_dir.exists() or not any(out_dir.iterdir()), "output written for bad input"


# ------------------------------------------------------------------------------------------------
# Bad input
# ------------------------------------------------------------------------------------------------


def test_corpus_is_covered(bad_scenes):
    assert len(bad_scenes.files()) >= bad_scenes.MIN_FILES
    assert set(SUBPROCESS_FILES) <= {p.stem for p in bad_scenes.files()}


def test_solve_bad_scene(bad_scene_stem, bad_scenes, tmp_path, capsys):
    path = bad_scenes.path(bad_scene_stem, tmp_path)
    out_dir = tmp_path / "out"
    rc, out, err = _run_main(["solve", str(path), "--out", str(out_dir)], capsys)
    _check_bad_input(rc, err, path, out_dir, bad_scenes)
    assert out == ""


def test_solve_bad_scene_subprocess(tmp_path, bad_scenes):
    """A few corpus files, and the huge file, through a real interpreter: no traceback."""
    paths = [bad_scenes.DIR / f"{stem}.yaml" for stem in SUBPROCESS_FILES]
    paths.append(bad_scenes.write_huge(tmp_path))
    runs = []
    for j, path in enumerate(paths):
        out_dir = tmp_path / f"out{j}"
        runs.append((path, out_dir, _mdmp("solve", str(path), "--out", str(out_dir))))
    for path, out_dir, proc in runs:
        rc, _, err = _wait(proc)
        _check_bad_input(rc, err, path, out_dir, bad_scenes)


def test_solve_unknown_bundled_scene(tmp_path, capsys):
    out_dir = tmp_path / "out"
    rc, _, err = _run_main(["solve", "no_such_scene_xyz", "--out", str(out_dir)], capsys)
    assert rc == cli.EXIT_BAD_INPUT
    assert len(err.splitlines()) == 1
    assert "no_such_scene_xyz" in err
    for name in scenes.names():
        assert name in err
    assert not out_dir.exists()


def test_solve_unknown_bundled_scene_subprocess(tmp_path):
    rc, _, err = _wait(_mdmp("solve", "no_such_scene_xyz", "--out", "out", cwd=tmp_path))
    assert rc == cli.EXIT_BAD_INPUT
    assert "Traceback" not in err and len(err.splitlines()) == 1
    assert all(name in err for name in scenes.names())
    assert not (tmp_path / "out").exists()


def test_missing_scene_file(tmp_path, capsys):
    path = tmp_path / "absent.yaml"
    rc, _, err = _run_main(["solve", str(path), "--out", str(tmp_path / "out")], capsys)
    assert rc == cli.EXIT_BAD_INPUT
    assert len(err.splitlines()) == 1 and path.name in err


def test_solve_out_is_a_file(tmp_path, capsys):
    out = tmp_path / "taken"
    out.write_text("not a folder\n")
    rc, _, err = _run_main(["solve", "one_obstacle", "--out", str(out), "--no-png", "--no-html",
                            "--quiet"], capsys)
    assert rc == cli.EXIT_BAD_INPUT
    assert len(err.splitlines()) == 1 and out.name in err
    assert out.read_text() == "not a folder\n"


# ------------------------------------------------------------------------------------------------
# A small solve end to end, and verify
# ------------------------------------------------------------------------------------------------


def _strict_json(text: str):
    def refuse(name):
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture(scope="module")
def solved(tmp_path_factory) -> Path:
    """``mdmp solve one_obstacle --out DIR --no-html`` in a subprocess; returns DIR."""
    out_dir = tmp_path_factory.mktemp("cli") / "one_obstacle"
    rc, out, err = _wait(_mdmp("solve", "one_obstacle", "--out", str(out_dir), "--no-html"))
    assert "Traceback" not in err, err
    assert rc == cli.EXIT_FEASIBLE, f"stdout:\n{out}\nstderr:\n{err}"
    return out_dir


def test_solve_writes_result_and_figure(solved):
    data = _strict_json((solved / "result.json").read_text())
    assert data["status"] == "feasible"
    assert data["feasible"] is True
    assert data["scene"]["name"] == "one_obstacle"
    assert data["scene"]["hash"] == scenes.load("one_obstacle").content_hash()
    png = (solved / "plan.png").read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n")
    assert not (solved / "plan.html").exists()
    assert not [p.name for p in solved.iterdir() if p.name.endswith(".tmp")]


def _tampered(solved: Path) -> Path:
    """The result with every displacement zeroed (the path then runs through the crate)."""
    data = _strict_json((solved / "result.json").read_text())
    moved = [o for o in data["obstacles"] if o["displacement"]]
    assert moved and any(any(v != 0 for v in o["displacement"]) for o in moved)
    for o in moved:
        o["displacement"] = [0.0] * len(o["displacement"])
    path = solved.parent / "tampered.json"
    path.write_text(json.dumps(data))
    return path


def test_verify(solved, tmp_path):
    """verify: the saved result passes; zeroed displacements fail; another scene is refused."""
    result = solved / "result.json"
    tampered = _tampered(solved)
    garbage = tmp_path / "garbage.json"
    garbage.write_text("{not json")
    good = _mdmp("verify", "one_obstacle", str(result))
    bad = _mdmp("verify", "one_obstacle", str(tampered))
    other = _mdmp("verify", "two_side_by_side", str(result))
    unreadable = _mdmp("verify", "one_obstacle", str(garbage))

    rc, out, err = _wait(good)
    assert rc == cli.EXIT_FEASIBLE, out + err
    assert out.startswith("feasible")

    rc, out, err = _wait(bad)
    assert rc == cli.EXIT_NOT_FEASIBLE, out + err
    assert "Traceback" not in err
    assert out.startswith("not feasible")
    assert "crate" in out, "the violations must name the obstacle"
    assert len(out.splitlines()) >= 2, "the violations must be listed"

    rc, out, err = _wait(other)
    assert rc == cli.EXIT_BAD_INPUT
    assert "Traceback" not in err and len(err.splitlines()) == 1
    assert "one_obstacle" in err and "two_side_by_side" in err and "hash" in err

    rc, out, err = _wait(unreadable)
    assert rc == cli.EXIT_BAD_INPUT
    assert "Traceback" not in err and len(err.splitlines()) == 1
    assert garbage.name in err


def _edit(data: dict, **changes) -> dict:
    return dict(data, **changes)


#: Result files that are not results at all: exit 2 with one line.
NOT_A_RESULT = {
    "list_document": lambda d: [],
    "scene_not_a_mapping": lambda d: _edit(d, scene="one_obstacle"),
    "obstacles_not_a_list": lambda d: _edit(d, obstacles=5),
    "obstacle_not_a_mapping": lambda d: _edit(d, obstacles=[5]),
    "timings_not_a_mapping": lambda d: _edit(d, timings="fast"),
    "unknown_field": lambda d: _edit(d, colour="red"),
    "displacement_too_short": lambda d: _edit(
        d, obstacles=[_edit(o, displacement=[0.1]) for o in d["obstacles"]]),
    "displacement_not_numbers": lambda d: _edit(
        d, obstacles=[_edit(o, displacement="ab") for o in d["obstacles"]]),
}
#: Results of the right scene whose solution is malformed: exit 1, the verifier lists why.
MALFORMED_SOLUTION = {
    "empty_trajectory": lambda d: _edit(d, trajectory=[]),
    "trajectory_of_pairs": lambda d: _edit(d, trajectory=[r[:2] for r in d["trajectory"]]),
    "null_state": lambda d: _edit(d, trajectory=[[None, 0.0, 0.0], *d["trajectory"][1:]]),
    "absurd_heading": lambda d: _edit(d, trajectory=[[0.0, 0.0, 1e300], *d["trajectory"]]),
    "unknown_obstacle": lambda d: _edit(
        d, obstacles=[_edit(o, name="nope") for o in d["obstacles"]]),
}


@pytest.mark.parametrize("case", list(NOT_A_RESULT))
def test_verify_not_a_result(solved, tmp_path, capsys, case):
    data = _strict_json((solved / "result.json").read_text())
    path = tmp_path / f"{case}.json"
    path.write_text(json.dumps(NOT_A_RESULT[case](data)))
    rc, out, err = _run_main(["verify", "one_obstacle", str(path)], capsys)
    assert rc == cli.EXIT_BAD_INPUT, out + err
    assert len(err.splitlines()) == 1 and path.name in err


@pytest.mark.parametrize("case", list(MALFORMED_SOLUTION))
def test_verify_malformed_solution(solved, tmp_path, capsys, case):
    data = _strict_json((solved / "result.json").read_text())
    path = tmp_path / f"{case}.json"
    path.write_text(json.dumps(MALFORMED_SOLUTION[case](data)))
    rc, out, err = _run_main(["verify", "one_obstacle", str(path)], capsys)
    assert rc == cli.EXIT_NOT_FEASIBLE, out + err
    assert out.startswith("not feasible")
    assert "bad_input" in out


# ------------------------------------------------------------------------------------------------
# The tampered-result corpus: result files are untrusted input
# ------------------------------------------------------------------------------------------------

TAMPERED = Path(__file__).parent / "data" / "tampered_results"
#: At least this many files: every field kind of a Result and every way a plan can break.
MIN_TAMPERED_FILES = 30
#: Depth of the "DEEP80" marker value: past result.MAX_JSON_DEPTH, under Python's recursion limit.
DEEP_MARK_DEPTH = 80


def _tampered_cases() -> list[Path]:
    return sorted(TAMPERED.glob("*.json"))


def _apply_tamper(spec: dict, original: str) -> bytes:
    """The bytes of the tampered file: ``raw`` text, ``raw_hex`` bytes, ``raw_prefix`` characters
    of the original, or the original with the ``set`` and ``delete`` edits (paths a/0/b)."""
    if "raw" in spec:
        return spec["raw"].encode()
    if "raw_hex" in spec:
        return bytes.fromhex(spec["raw_hex"])
    if "raw_prefix" in spec:
        return original[: spec["raw_prefix"]].encode()
    data = json.loads(original)

    def parent(path: str):
        *head, last = path.split("/")
        node = data
        for k in head:
            node = node[int(k)] if isinstance(node, list) else node[k]
        return node, int(last) if isinstance(node, list) else last

    for path, value in spec.get("set", []):
        node, key = parent(path)
        node[key] = "DEEP_MARK" if value == "DEEP80" else value
    for path in spec.get("delete", []):
        node, key = parent(path)
        del node[key]
    deep = "[" * DEEP_MARK_DEPTH + "1" + "]" * DEEP_MARK_DEPTH
    return json.dumps(data).replace('"DEEP_MARK"', deep).encode()


def test_tampered_corpus_size():
    cases = _tampered_cases()
    assert len(cases) >= MIN_TAMPERED_FILES
    expects = {json.loads(p.read_text())["expect"] for p in cases}
    assert expects == {"refused", "infeasible"}


@pytest.mark.parametrize("case", _tampered_cases(), ids=lambda p: p.stem)
def test_tampered_result(solved, tmp_path, capsys, case):
    """verify refuses a malformed result with one line (exit 2) and lists the violations of a
    well-formed but broken one (exit 1); show refuses the malformed ones likewise."""
    spec = json.loads(case.read_text())
    path = tmp_path / f"{case.stem}.json"
    path.write_bytes(_apply_tamper(spec, (solved / "result.json").read_text()))
    rc, out, err = _run_main(["verify", "one_obstacle", str(path)], capsys)
    assert "Traceback" not in err
    if spec["expect"] == "refused":
        assert rc == cli.EXIT_BAD_INPUT, out + err
        assert len(err.splitlines()) == 1 and path.name in err
        rc, out, err = _run_main(["show", str(path), "--scene", "one_obstacle", "--once"], capsys)
        assert rc == cli.EXIT_BAD_INPUT, out + err
        assert len(err.splitlines()) == 1 and path.name in err
    else:
        assert rc == cli.EXIT_NOT_FEASIBLE, out + err
        assert out.startswith("not feasible") and len(out.splitlines()) >= 2


@pytest.mark.parametrize("special", ["fifo", "dev_zero", "folder"])
def test_result_not_a_regular_file(tmp_path, capsys, special):
    """A FIFO would block forever and /dev/zero read without bound: refused at once."""
    path = {"fifo": tmp_path / "result.json", "dev_zero": Path("/dev/zero"),
            "folder": tmp_path}[special]
    if special == "fifo":
        os.mkfifo(path)
    rc, _, err = _run_main(["verify", "one_obstacle", str(path)], capsys)
    assert rc == cli.EXIT_BAD_INPUT
    assert len(err.splitlines()) == 1 and str(path) in err


def test_show_refuses_another_scenes_result(solved, capsys):
    rc, _, err = _run_main(["show", str(solved / "result.json"), "--scene", "two_side_by_side",
                            "--once"], capsys)
    assert rc == cli.EXIT_BAD_INPUT
    assert len(err.splitlines()) == 1 and "hash" in err and "two_side_by_side" in err


# ------------------------------------------------------------------------------------------------
# Arguments: one line, exit 2, checked before any solve
# ------------------------------------------------------------------------------------------------

BAD_ARGUMENTS = {
    "no_command": [],
    "unknown_command": ["bogus"],
    "unknown_option": ["solve", "one_obstacle", "--colour", "red"],
    "negative_seed": ["solve", "one_obstacle", "--seed", "-1"],
    "seed_too_large": ["solve", "one_obstacle", "--seed", str(2**32)],
    "seed_not_integer": ["solve", "one_obstacle", "--seed", "1.5"],
    "unknown_solver": ["solve", "one_obstacle", "--solver", "gurobi"],
    "negative_port": ["show", "result.json", "--port", "-5"],
    "port_too_large": ["show", "result.json", "--port", "70000"],
    "privileged_port": ["show", "result.json", "--port", "80"],
    "verify_missing_result": ["verify", "one_obstacle"],
}


@pytest.mark.parametrize("case", list(BAD_ARGUMENTS))
def test_bad_arguments_one_line(case, capsys):
    rc, out, err = _run_main(BAD_ARGUMENTS[case], capsys)
    assert rc == cli.EXIT_BAD_INPUT
    assert len(err.splitlines()) == 1, err
    assert err.startswith("mdmp") and "error:" in err and not out


@pytest.mark.parametrize("port", ["0", "1024", "65535"])
def test_port_range_accepts(port):
    args = cli.build_parser().parse_args(["show", "r.json", "--port", port])
    assert args.port == int(port)


def test_bad_host_refused_before_solving(tmp_path, capsys):
    out = tmp_path / "out"
    rc, _, err = _run_main(["solve", "one_obstacle", "--out", str(out), "--host",
                            "256.256.256.256"], capsys)
    assert rc == cli.EXIT_BAD_INPUT and len(err.splitlines()) == 1 and "--host" in err
    assert not out.exists()


def _unwritable_outs(tmp_path: Path) -> dict[str, Path]:
    file = tmp_path / "file"
    file.write_text("x")
    taken = tmp_path / "taken"
    (taken / "result.json").mkdir(parents=True)
    html = tmp_path / "html_taken"
    (html / "plan.html").mkdir(parents=True)
    return {"under_a_file": file / "sub", "in_proc": Path("/proc/mdmp_out"),
            "result_json_is_a_folder": taken, "plan_html_is_a_folder": html}


@pytest.mark.parametrize("case", ["under_a_file", "in_proc", "result_json_is_a_folder",
                                  "plan_html_is_a_folder"])
def test_unwritable_out_refused_before_solving(tmp_path, capsys, monkeypatch, case):
    import mdmp_drake.pipeline

    def no_solve(*a, **k):
        raise AssertionError("solve ran although --out is unusable")

    monkeypatch.setattr(mdmp_drake.pipeline, "solve", no_solve)
    out = _unwritable_outs(tmp_path)[case]
    rc, _, err = _run_main(["solve", "one_obstacle", "--out", str(out)], capsys)
    assert rc == cli.EXIT_BAD_INPUT
    assert len(err.splitlines()) == 1 and "--out" in err


# ------------------------------------------------------------------------------------------------
# One solve's outputs are one set; no meshcat server left open; Ctrl-C
# ------------------------------------------------------------------------------------------------


def _listening_ports(pid: int) -> set[int]:
    import psutil

    return {c.laddr.port for c in psutil.Process(pid).net_connections() if c.status == "LISTEN"}


def test_solve_replaces_the_previous_set(tmp_path, capsys):
    """A solve without figures into a folder of a full solve removes the stale plan.png,
    overlaps.png and plan.html, and says so; nothing of the staging folder stays. The full solve
    prints no "Meshcat listening" line."""
    out = tmp_path / "out"
    rc, stdout, err = _wait(_mdmp("solve", "one_obstacle", "--out", str(out)))
    assert rc == cli.EXIT_FEASIBLE, stdout + err
    assert sorted(p.name for p in out.iterdir()) == sorted(cli.OUTPUTS)
    assert "Meshcat" not in stdout + err
    rc, stdout, err = _run_main(["solve", "one_obstacle", "--out", str(out), "--no-png",
                                 "--no-html"], capsys)
    assert rc == cli.EXIT_FEASIBLE, stdout + err
    assert [p.name for p in out.iterdir()] == ["result.json"]
    assert "plan.png" in stdout and "removed" in stdout


def test_plan_html_leaves_no_server(solved, tmp_path):
    from mdmp_drake.result import Result
    from mdmp_drake.visualization.meshcat_view import write_plan_html

    before = _listening_ports(os.getpid())
    path = write_plan_html(scenes.load("one_obstacle"), Result.load(solved / "result.json"),
                           tmp_path / "plan.html")
    assert b"<html" in path.read_bytes()[:4096].lower()
    assert _listening_ports(os.getpid()) <= before, "plan.html left a meshcat server open"


#: SIGINT goes this long after the solve has staged its folder (the scene is loaded, the
#: planning starts): inside SNOPT's planning of ias (about 1.5 s of planning, then refinement).
INTERRUPT_AFTER_S = 0.5
#: The process exits well within this after SIGINT (measured: 0.1-0.3 s).
INTERRUPT_EXIT_S = 10.0


def test_ctrl_c_during_planning_exits_130_and_keeps_outputs(solved, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(solved, out)
    before = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in out.iterdir()}
    proc = subprocess.Popen([sys.executable, "-m", "mdmp_drake.cli", "solve", "ias", "--out",
                             str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + SUBPROCESS_TIMEOUT
    while not list(out.glob(".mdmp-solve-*")) and time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    time.sleep(INTERRUPT_AFTER_S)
    assert proc.poll() is None, "the solve ended before the interrupt"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=INTERRUPT_EXIT_S)
    assert proc.returncode == cli.EXIT_INTERRUPTED, err
    assert "Traceback" not in err and "interrupted" in err
    after = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in out.iterdir()}
    assert after == before
