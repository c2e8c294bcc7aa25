"""The README's commands run as written.

Every ```bash block of README.md is split into commands (a here-document stays with its
command) and run with bash in a temporary folder that links the repository's ``.venv``,
``scripts`` and ``notebooks``, so that the README's relative paths work and every output lands
in the temporary folder. Each command must exit with 0 and leave the outputs it names (a solve's
``--out`` folder holds the result and the figures, a sweep's its table and summary). The usage
lines (``SCENE``, ``DIR``, optional ``[--flag]`` parts) are checked against the parser instead:
they show every option ``--help`` lists, and nothing else; the two lines no example covers
(``tune``, ``import namosim``) run with their placeholders filled in. The ```python blocks run
as one script, and the ```yaml blocks load as a grid file and a scene.

Not run, with the reason given by the skip: ``bash test.sh`` (the whole suite, this file
included) and the cluster block (``dask scheduler``/``dask worker`` need other machines).
``bash run.sh`` runs on ``one_obstacle`` instead of the default scene, and only when the
virtual environment is installed from this ``pyproject.toml`` (otherwise it would reinstall it).
"""

import hashlib
import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from mdmp_drake import cli, sweep
from mdmp_drake.loader import load_scene, load_scene_string

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
#: Repository folders the README's commands name by relative path.
LINKED = (".venv", "scripts", "notebooks")
#: Seconds one README command may take before the test fails (the sweep of 8 tasks is the
#: longest: 52 to 67 s on the 2-core machine with several others' jobs running).
COMMAND_TIMEOUT_S = 300
#: Placeholders of the usage lines.
PLACEHOLDER = re.compile(r"\b(SCENE|DIR|GRID\.yaml|MAP\.svg|SCENE\.yaml)\b|\[")
#: Commands that are not run, and why.
SKIPPED = {
    "bash test.sh": "runs the whole test suite, this file included",
    "dask scheduler": "a cluster command: needs a head node and compute nodes",
    "dask worker": "a cluster command: needs a head node and compute nodes",
    "--scheduler tcp://head:8786": "needs the cluster's scheduler at tcp://head:8786",
}
#: The usage lines' subcommands that no example runs, with their placeholders filled in.
FILLED = {
    "tune": "tune one_obstacle --trials 2 --workers 1 --out out/tune",
    "import namosim": "import namosim map.svg --out imported.yaml --name imported",
}
#: A namosim map for ``import namosim``: a wall, a box and the robot's and goal's discs (cm, y
#: downwards).
NAMOSIM_SVG = """<?xml version="1.0" encoding="UTF-8"?>
<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 300 200" width="300cm" height="200cm">
  <namo_config cell_size_cm="5">
    <agent agent_id="robot_0"><goal goal_id="goal_0"/></agent>
  </namo_config>
  <path id="wall_top" type="wall" d="M 0,0 H 300 V 10 H 0 Z"/>
  <path id="crate" type="movable" d="m 140,50 h 20 v 20 h -20 z"/>
  <path id="robot_0" type="shape" angle="0" d="M 50,60 A 10,10 0 1 1 30,60 A 10,10 0 1 1 50,60 Z"/>
  <path id="goal_0" d="M 268,60 A 8,8 0 1 1 252,60 A 8,8 0 1 1 268,60 Z"/>
</svg>
"""


def code_blocks(language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", README, re.M | re.S)


def commands(block: str) -> list[str]:
    """The commands of a bash block: one a line, comments dropped, a here-document whole."""
    out, lines, i = [], block.splitlines(), 0
    while i < len(lines):
        heredoc = re.search(r"<<'?(\w+)'?", lines[i])
        if heredoc:
            end = lines.index(heredoc.group(1), i + 1)
            out.append("\n".join(lines[i:end + 1]))
            i = end + 1
            continue
        code = re.split(r"\s+#\s", lines[i], maxsplit=1)[0].strip()
        if code:
            out.append(code)
        i += 1
    return out


def all_commands() -> list[str]:
    return [c for block in code_blocks("bash") for c in commands(block)]


def usage_lines() -> list[str]:
    return [c for c in all_commands() if PLACEHOLDER.search(c) and c.startswith(".venv/bin/mdmp")]


def examples() -> list[str]:
    """The commands run as they are written (here-documents included)."""
    return [c for c in all_commands() if not PLACEHOLDER.search(c.splitlines()[0])]


def skip_reason(command: str) -> str | None:
    return next((why for key, why in SKIPPED.items() if key in command), None)


def subcommand(line: str) -> str:
    words = line.split()[1:]
    return " ".join(words[:2]) if words[0] == "import" else words[0]


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    """A folder where the README's relative paths (.venv, scripts, notebooks) work."""
    root = tmp_path_factory.mktemp("readme")
    for name in LINKED:
        (root / name).symlink_to(ROOT / name)
    (root / "map.svg").write_text(NAMOSIM_SVG)
    return root


def run(command: str, cwd: Path, **env) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-c", command], cwd=cwd, capture_output=True, text=True,
                          timeout=COMMAND_TIMEOUT_S, env={**os.environ, **env})


def check_outputs(command: str, cwd: Path, stdout: str) -> None:
    """The outputs a README command names are there."""
    words = command.split()
    out = Path(cwd, words[words.index("--out") + 1]) if "--out" in words else None
    if words[:2] == [".venv/bin/mdmp", "solve"]:
        result = json.loads((out / "result.json").read_text())
        assert result["status"] == "feasible", (command, result["message"])
        names = {"result.json"} | (set() if "--no-png" in words else
                                   {"plan.png", "overlaps.png"})
        names |= set() if "--no-html" in words else {"plan.html"}
        assert names <= {p.name for p in out.iterdir()}, command
    elif words[:2] == [".venv/bin/mdmp", "verify"]:
        assert stdout.startswith("feasible:"), stdout
    elif words[:2] == [".venv/bin/mdmp", "show"]:
        assert re.search(r"^meshcat: http://\S+", stdout, re.M), stdout
    elif words[:2] == [".venv/bin/mdmp", "sweep"]:
        assert {"results.parquet", "results.csv", "summary.png"} <= {
            p.name for p in out.iterdir()}
        assert re.search(r"^8 tasks \(0 already finished", stdout, re.M), stdout
    elif "scripts/plan_screenshots.py" in command:
        for link in re.findall(r"!\[[^]]*\]\((docs/[^)]+)\)", README):
            assert (cwd / link).stat().st_size > 0, link


# ------------------------------------------------------------------------------------------------
# The examples, as written
# ------------------------------------------------------------------------------------------------

#: Examples that solve more than small scenes (ias twice): marked slow.
SLOW = ("scripts/plan_screenshots.py",)


@pytest.mark.parametrize("command", [
    pytest.param(c, marks=[pytest.mark.slow] if any(s in c for s in SLOW) else [],
                 id=c.splitlines()[0][:60]) for c in examples()])
def test_readme_command_runs(command, workdir):
    why = skip_reason(command)
    if why:
        pytest.skip(why)
    if command.startswith("bash run.sh"):
        stamp = (ROOT / ".venv" / ".mdmp-installed").read_text().split()[0] if (
            ROOT / ".venv" / ".mdmp-installed").exists() else ""
        if stamp != hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest():
            pytest.skip("the virtual environment is not installed from this pyproject.toml: "
                        "run.sh would reinstall it")
        # run.sh solves from the repository's root; its output folder is set to this one.
        out = workdir / "out" / "run"
        done = run(f"bash {ROOT / 'run.sh'} one_obstacle", workdir, MDMP_OUT=str(out))
        assert done.returncode == 0, done.stderr
        assert (out / "result.json").exists() and (out / "plan.png").exists()
        return
    done = run(command, workdir)
    assert done.returncode == 0, (command, done.stdout[-2000:], done.stderr[-2000:])
    check_outputs(command, workdir, done.stdout)


def test_readme_links_exist():
    """The pictures and files the README links to are in the repository."""
    links = re.findall(r"\]\(((?!https?:)[^)#\s]+)\)", README)
    assert "docs/plan_ias.png" in links and "docs/plan_rotate_bar.png" in links
    for link in links:
        assert (ROOT / link).exists(), link


# ------------------------------------------------------------------------------------------------
# The usage lines
# ------------------------------------------------------------------------------------------------


def parsers() -> dict:
    """Each subcommand's argparse parser ("import namosim" for the importer)."""
    out = {}
    for action in cli.build_parser()._subparsers._group_actions:
        for name, sub in action.choices.items():
            if name == "import":
                for inner in sub._subparsers._group_actions:
                    for kind, p in inner.choices.items():
                        out[f"import {kind}"] = p
            else:
                out[name] = sub
    return out


def test_usage_lines_show_every_option():
    lines = {subcommand(line): line for line in usage_lines()}
    found = parsers()
    assert set(lines) == set(found)
    for name, line in lines.items():
        shown = set(re.findall(r"(?<![\w-])--[a-z][a-z-]*", line))
        options = {s for a in found[name]._actions for s in a.option_strings
                   if s.startswith("--")} - {"--help"}
        assert shown == options, (name, "missing:", options - shown, "extra:", shown - options)


def test_every_option_has_help_text():
    for name, parser in parsers().items():
        for action in parser._actions:
            assert action.help, (name, action.dest)


@pytest.mark.parametrize("name", [pytest.param("tune", marks=pytest.mark.slow),  # a cluster
                                  "import namosim"])
def test_usage_line_runs_filled_in(name, workdir):
    assert name in FILLED
    line = next(line for line in usage_lines() if subcommand(line) == name)
    assert line.startswith(f".venv/bin/mdmp {name} ")
    done = run(f".venv/bin/mdmp {FILLED[name]}", workdir)
    assert done.returncode == 0, (done.stdout[-2000:], done.stderr[-2000:])
    if name == "tune":
        assert {"best_weights.yaml", "trials.csv", "trials.png"} <= {
            p.name for p in (workdir / "out" / "tune").iterdir()}
    else:
        assert load_scene(workdir / "imported.yaml").name == "imported"


# ------------------------------------------------------------------------------------------------
# Python and YAML
# ------------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_python_blocks_run(tmp_path):
    """The ```python blocks, one after the other in one interpreter (the later ones use the
    earlier ones' names); they solve the default scene."""
    script = "\n".join(textwrap.dedent(b) for b in code_blocks("python"))
    done = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True,
                          text=True, timeout=COMMAND_TIMEOUT_S)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.startswith("feasible "), done.stdout
    assert (tmp_path / "out" / "result.json").exists()


def test_yaml_blocks_load(tmp_path):
    grid_text, scene_text = code_blocks("yaml")
    grid = tmp_path / "grid.yaml"
    grid.write_text(grid_text)
    assert len(sweep.load_grid(grid)) == 8  # "the one case below turns ... off in all 8"
    scene = load_scene_string(scene_text)
    assert [ob.name for ob in scene.obstacles] == ["chair1"]
