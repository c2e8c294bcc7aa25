"""Hostile inputs for every reader's command: each attack a new file (or argument) given to an
``mdmp`` command in its own process under a time limit, its outcome judged against the bad-input
contract.

    python benchmarks/redteam_readers.py --out benchmarks/out/redteam_readers.json
    python benchmarks/redteam_readers.py --only svg --timeout 60

The contract: a bad input ends with exit code 2 and one line on stderr, ``mdmp: error: ...``,
naming the file (or the argument) at fault; never a traceback, never past the time limit. An
input that should be accepted must end with exit code 0 (or 1, "ran but not feasible"). Each
attack names what it expects ("refuse" or "accept"); an outcome that breaks the contract is a
finding. Classes: paths (what a file name can point to), yaml (scene text), grid, records
(the folder a sweep resumes from), svg (namosim import), tune (arguments), result (result JSON).

Exit code: 0 when there is no finding, 1 otherwise.
"""

import argparse
import json
import os
import re
import shutil
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
MDMP = [sys.executable, "-m", "mdmp_drake.cli"]
DEFAULT_OUT = Path(__file__).parent / "out" / "redteam_readers.json"
#: Wall-clock limit of one command, in seconds (past it, the attack is a hang).
DEFAULT_TIMEOUT_S = 60.0

SCENE = (REPO / "mdmp_drake" / "scenes" / "one_obstacle.yaml").read_text()

SVG_HEAD = """<?xml version="1.0" encoding="UTF-8"?>
<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink"
     viewBox="0 0 300 200">
  <namo_config><agent agent_id="robot_0"><goal goal_id="goal_0"/></agent></namo_config>
"""
ROBOT = ('<path id="robot_0" d="M 50,60 C 50,65 45,70 40,70 C 35,70 30,65 30,60 C 30,55 35,50 '
         '40,50 C 45,50 50,55 50,60"/>')
GOAL = '<path id="goal_0" d="M 270,60 L 260,70 L 250,60 L 260,50 Z"/>'


def svg(body: str, *, head: str = SVG_HEAD, robot: str = ROBOT, goal: str = GOAL) -> str:
    return f"{head}  {body}\n  {robot}\n  {goal}\n</svg>\n"


def scene_with(old: str, new: str) -> str:
    assert old in SCENE, old
    return SCENE.replace(old, new)


def attacks(tmp: Path) -> list[dict]:
    """Every attack: class, name, argv (after ``mdmp``), expect; files written under ``tmp``."""
    out: list[dict] = []

    def add(cls: str, name: str, argv: list[str], expect: str = "refuse") -> None:
        out.append({"class": cls, "name": name, "argv": argv, "expect": expect})

    def file(name: str, content: str | bytes) -> str:
        p = tmp / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(content if isinstance(content, bytes) else content.encode())
        return str(p)

    result = str(tmp / "solved" / "result.json")
    good_scene = file("good.yaml", SCENE)

    # -- paths: what a file name can point to, for each command that reads one ------------
    loop = tmp / "loop.yaml"
    os.symlink(loop, loop)
    (tmp / "adir.yaml").mkdir()
    os.mkfifo(tmp / "fifo.yaml")
    for label, target in (("symlink loop", str(loop)), ("folder/", str(tmp / "adir.yaml") + "/"),
                          ("/proc size 0", "/proc/self/status"), ("/dev/stdin", "/dev/stdin"),
                          ("fifo", str(tmp / "fifo.yaml")), ("empty", file("empty.yaml", ""))):
        add("paths", f"solve {label}", ["solve", target, "--out", str(tmp / "o_paths")])
        add("paths", f"verify result {label}", ["verify", good_scene, target])
        add("paths", f"sweep grid {label}", ["sweep", target, "--out", str(tmp / "o_sw")])
        add("paths", f"import {label}", ["import", "namosim", target, "--out",
                                         str(tmp / "o.yaml")])
    add("paths", "tune scene symlink loop", ["tune", str(loop), "--trials", "1"])
    add("paths", "show result /proc", ["show", "/proc/self/status", "--once"])

    # -- yaml: scene text -------------------------------------------------------------------
    yaml_cases = {
        "1e400 radius": scene_with("radius: 0.3}", "radius: 1e400}"),
        ".nan pose": scene_with("pose: [0.0, 0.0, 0.0]", "pose: [.nan, 0.0, 0.0]"),
        "-.inf start": scene_with("start: [-1.5, 0.0, 0.0]", "start: [-.inf, 0.0, 0.0]"),
        "huge int time_step": scene_with("time_step: 0.1", "time_step: " + "9" * 5000),
        "int key": scene_with("name: one_obstacle", "name: one_obstacle\n1: 2"),
        "list key": scene_with("name: one_obstacle", "name: one_obstacle\n? [a, b]\n: 2"),
        "merge key": scene_with("workspace: [-2.0, 2.0, -0.6, 0.6]",
                                "workspace: [-2.0, 2.0, -0.6, 0.6]\nextra: &m {a: 1}\n"
                                "planner: {<<: *m}"),
        "merge into robot": scene_with("  time_step: 0.1", "  time_step: 0.1\n  <<: {model: "
                                                            "xyz}"),
        "python object tag": scene_with("name: one_obstacle",
                                        "name: !!python/object/apply:os.system ['true']"),
        "python name tag": scene_with("name: one_obstacle", "name: !!python/name:os.system"),
        "unknown shape tag": scene_with("!Disc {radius: 0.3}", "!Sphere {radius: 0.3}"),
        "binary tag": scene_with("name: one_obstacle", "name: !!binary aGVsbG8="),
        "timestamp": scene_with("name: one_obstacle", "name: 2001-12-14"),
        "two documents": SCENE + "\n---\n" + SCENE,
        "anchor across documents": "a: &x 1\n---\n" + SCENE + "b: *x\n",
        "BOM": "\ufeff" + SCENE,
        "CRLF": SCENE.replace("\n", "\r\n"),
        "tab indent": SCENE.replace("  model: dct", "\tmodel: dct"),
        "long line": scene_with("name: one_obstacle", "name: " + "a" * 2_000_000),
        "deep mapping": "a: " + "{b: " * 40 + "1" + "}" * 40 + "\n" + SCENE,
        "deep list": "a: " + "[" * 40 + "]" * 40 + "\n" + SCENE,
        "deep block mapping": "".join(" " * i + f"k{i}:\n" for i in range(40)) + SCENE,
        "alias of alias": "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
            f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n"
            for p, c in zip("abcdefg", "bcdefgh", strict=True)) + SCENE,
        "bool name": scene_with("name: one_obstacle", "name: true"),
        "null robot": scene_with("robot:\n", "robot: ~\nxrobot:\n"),
        "control chars": scene_with("name: one_obstacle", "name: one\x07obstacle"),
        "lone surrogate": scene_with("name: one_obstacle", 'name: "\\ud800"'),
        "vertical tab": scene_with("name: one_obstacle", "name: one\x0bobstacle"),
        "seed bool": SCENE + "refinement: {seed: true}\n",
        "seed float": SCENE + "refinement: {seed: 1.0}\n",
        "seed huge": SCENE + "refinement: {seed: 99999999999999999999999}\n",
        "radius 1e-300": scene_with("radius: 0.3}", "radius: 1e-300}"),
        "robot model unknown": scene_with("model: dct", "model: ufo"),
        "robot model list": scene_with("model: dct", "model: [dct]"),
    }
    for name, text in yaml_cases.items():
        path = file(f"yaml/{name.replace(' ', '_').replace('/', '_')}.yaml", text)
        # A merge key is YAML's (and Drake's) own: the explicit key wins, as the spec says.
        expect = "accept" if name in ("BOM", "CRLF", "merge into robot") else "refuse"
        add("yaml", f"solve {name}", ["solve", path, "--out", str(tmp / "o_yaml")], expect)

    # -- grid -------------------------------------------------------------------------------
    gdir = tmp / "grids"
    grid_cases = {
        "scenes names itself": "scenes: [self.yaml]\nseeds: [0]\n",
        "scenes names a folder": f"scenes: [{tmp / 'adir.yaml'}]\n",
        "scenes names a fifo": f"scenes: [{tmp / 'fifo.yaml'}]\n",
        "scenes names /proc": "scenes: [/proc/self/status]\n",
        "scene name not str": "scenes: [1]\n",
        "scene unknown name": "scenes: [no_such_scene]\n",
        "scene path traversal": "scenes: [../../../../etc/passwd]\n",
        "case robot.model unknown": "scenes: [one_obstacle]\ncases: [{robot.model: ufo}]\n",
        "grid robot.model unknown": "scenes: [one_obstacle]\ngrid: {robot.model: [dct, ufo]}\n",
        "grid unknown field": "scenes: [one_obstacle]\ngrid: {weights.nope: [1]}\n",
        "grid field name": "scenes: [one_obstacle]\ngrid: {name: [a, '']}\n",
        "grid field obstacles": "scenes: [one_obstacle]\ngrid: {obstacles: [[]]}\n",
        "grid field dunder": "scenes: [one_obstacle]\ngrid: {__class__: [1]}\n",
        "grid index field": "scenes: [one_obstacle]\ngrid: {obstacles.0.pose: [[0, 0, 0]]}\n",
        "grid empty key": "scenes: [one_obstacle]\ngrid: {'': [1]}\n",
        "grid key dots": "scenes: [one_obstacle]\ngrid: {weights..M_i: [1.0]}\n",
        "seeds bool": "scenes: [one_obstacle]\nseeds: [true]\n",
        "seeds float": "scenes: [one_obstacle]\nseeds: [1.5]\n",
        "seeds huge": "scenes: [one_obstacle]\nseeds: [" + "9" * 4400 + "]\n",
        "seeds 2^32": "scenes: [one_obstacle]\nseeds: [4294967296]\n",
        "seeds not list": "scenes: [one_obstacle]\nseeds: 3\n",
        "limits 0": "scenes: [one_obstacle]\nlimits: {time_s: 0}\n",
        "limits negative": "scenes: [one_obstacle]\nlimits: {memory_mb: -5}\n",
        "limits inf": "scenes: [one_obstacle]\nlimits: {time_s: .inf}\n",
        "limits nan": "scenes: [one_obstacle]\nlimits: {time_s: .nan}\n",
        "limits huge": "scenes: [one_obstacle]\nlimits: {time_s: 1e300}\n",
        "limits bool": "scenes: [one_obstacle]\nlimits: {time_s: true}\n",
        "limits string": "scenes: [one_obstacle]\nlimits: {time_s: '5'}\n",
        "limits unknown key": "scenes: [one_obstacle]\nlimits: {cpu: 5}\n",
        "merge key": "base: &b {weights.M_i: [1.0]}\nscenes: [one_obstacle]\ngrid: {<<: *b}\n",
        "python tag": "scenes: !!python/object/apply:os.system ['true']\n",
        "two documents": "scenes: [one_obstacle]\n---\nscenes: [doorway]\n",
        "bool key": "scenes: [one_obstacle]\ngrid: {true: [1]}\n",
        "list of grids": "- scenes: [one_obstacle]\n",
        "grid value nan": "scenes: [one_obstacle]\ngrid: {weights.M_i: [.nan]}\n",
        "grid value huge int": "scenes: [one_obstacle]\ngrid: {weights.M_i: [" + "9" * 400
                               + "]}\n",
        "grid value tag": "scenes: [one_obstacle]\ngrid: {weights.M_i: [!Disc {radius: 1}]}\n",
        "many duplicate scenes": "scenes: [" + ", ".join(["one_obstacle"] * 3000) + "]\n",
        "many repeated values": "scenes: [one_obstacle]\ngrid: {weights.M_i: ["
                                + ", ".join(f"{50 + i % 7:.1f}" for i in range(3000)) + "]}\n",
        "many repeated cases": "scenes: [one_obstacle]\ncases: [" + ", ".join(
            f"{{weights.M_i: {50 + i % 7:.1f}}}" for i in range(3000)) + "]\n",
        "case repeats a grid value": "scenes: [one_obstacle]\ngrid: {weights.M_i: [1.0, 2.0]}\n"
                                     "cases: [{weights.M_i: 2.0}, {weights.M_i: 3.0}]\n",
        "one scene by two names": "scenes: [one_obstacle, one_obstacle.yaml]\n",
    }
    file("grids/one_obstacle.yaml", SCENE)
    # Valid grids (a scene without obstacles; a time limit of 1e300 s, finite): they run.
    valid_grids = {"grid field obstacles", "limits huge"}
    for name, text in grid_cases.items():
        fname = "self.yaml" if name == "scenes names itself" else name.replace(" ", "_") + ".yaml"
        path = file(f"grids/{fname}", text)
        add("grid", name, ["sweep", path, "--out", str(tmp / "o_grid"), "--workers", "1"],
            "accept" if name in valid_grids else "refuse")
    ok_grid = file("grids/ok.yaml", "scenes: [one_obstacle]\nseeds: [0]\n"
                                    "limits: {time_s: 60}\n")
    add("grid", "--out is a file", ["sweep", ok_grid, "--out", good_scene])
    add("grid", "--out under /proc", ["sweep", ok_grid, "--out", "/proc/self/x"])
    ro = tmp / "readonly"
    ro.mkdir()
    os.chmod(ro, 0o555)  # read-only for a user other than root
    add("grid", "--out under a file", ["sweep", ok_grid, "--out", good_scene + "/sw"])
    add("grid", "--workers 0", ["sweep", ok_grid, "--out", str(tmp / "o_w0"), "--workers", "0"])
    add("grid", "--workers -1", ["sweep", ok_grid, "--out", str(tmp / "o_w0"), "--workers",
                                 "-1"])
    add("grid", "--scheduler nonsense", ["sweep", ok_grid, "--out", str(tmp / "o_s"),
                                         "--scheduler", "::::"])
    add("grid", "--scheduler port 99999", ["sweep", ok_grid, "--out", str(tmp / "o_s"),
                                           "--scheduler", "tcp://127.0.0.1:99999"])
    del gdir

    # -- records: the folder a sweep resumes from -------------------------------------------
    for label, make in (("tasks is a file", lambda d: (d / "tasks").write_text("x")),
                        ("tasks links into /proc", lambda d: (d / "tasks").symlink_to(
                            "/proc/self/fdinfo")),
                        ("tasks links to a file", lambda d: (d / "tasks").symlink_to(ok_grid))):
        folder = tmp / "rec" / label.replace(" ", "_")
        folder.mkdir(parents=True)
        make(folder)
        add("records", label, ["sweep", ok_grid, "--out", str(folder), "--workers", "1"])
    (tmp / "rec" / "out_link").symlink_to("/proc/self/fdinfo")  # a folder that takes no file
    add("records", "--out links into /proc", ["sweep", ok_grid, "--out",
                                              str(tmp / "rec" / "out_link")])
    add("tune", "--out links into /proc", ["tune", "one_obstacle", "--trials", "1", "--out",
                                           str(tmp / "rec" / "out_link")])
    junk = tmp / "rec" / "junk" / "tasks"
    junk.mkdir(parents=True)
    for i in range(200):  # no task of the grid: not read, the sweep runs
        (junk / f"{i:016x}.json").write_text("[" * 10_000 if i % 2 else "{}")
    os.mkfifo(junk / "fifo.json")
    (junk / "loop.json").symlink_to(junk / "loop.json")
    add("records", "tasks full of unrelated files", ["sweep", ok_grid, "--out", str(junk.parent),
                                                     "--workers", "1"], "accept")

    # -- svg: namosim import ----------------------------------------------------------------
    wall = '<path id="w" type="wall" d="M 0,0 H 300 V 10 H 0 Z"/>'
    svg_cases = {
        "external entity": svg(wall, head='<?xml version="1.0"?>\n<!DOCTYPE svg [<!ENTITY x '
                                          'SYSTEM "file:///etc/passwd">]>\n'
                                          + SVG_HEAD.split("\n", 1)[1]),
        "DOCTYPE public": svg(wall, head='<?xml version="1.0"?>\n<!DOCTYPE svg PUBLIC '
                                         '"-//W3C//DTD SVG 1.1//EN" "http://www.w3.org/'
                                         'Graphics/SVG/1.1/DTD/svg11.dtd">\n'
                                         + SVG_HEAD.split("\n", 1)[1]),
        "parameter entity": svg(wall, head='<?xml version="1.0"?>\n<!DOCTYPE svg [<!ENTITY % p '
                                           'SYSTEM "http://x/">%p;]>\n'
                                           + SVG_HEAD.split("\n", 1)[1]),
        "entity in utf-8 with BOM": b"\xef\xbb\xbf" + svg(wall, head='<!DOCTYPE svg [<!ENTITY '
                                                                    'a "b">]>\n'
                                                          + SVG_HEAD.split("\n", 1)[1]).encode(),
        "xinclude": svg('<xi:include xmlns:xi="http://www.w3.org/2001/XInclude" '
                        'href="/etc/passwd" parse="text"/>' + wall),
        "use reference": svg('<defs><path id="w0" type="wall" d="M 0,0 H 300 V 10 H 0 Z"/>'
                             '</defs><use xlink:href="#w0" transform="translate(0 100)"/>'),
        "nested transforms": svg('<g transform="translate(10 10)"><g transform="scale(2)">'
                                 '<g transform="rotate(30)"><path id="m" type="movable" '
                                 'd="M 40,20 h 10 v 10 h -10 z"/></g></g></g>', ),
        "arc path": svg('<path id="m" type="movable" d="M 140,50 a 10,10 0 1,0 20,0 '
                        'a 10,10 0 1,0 -20,0 z"/>', ),
        "arc zero radius": svg('<path id="m" type="movable" d="M 140,50 a 0,0 0 1,0 20,0 z"/>'),
        "zero-area rect": svg('<path id="m" type="movable" d="M 140,50 h 20 v 0 h -20 z"/>'),
        "rect element": svg('<rect id="m" type="movable" x="140" y="50" width="20" '
                            'height="20"/>', ),
        "robot polygon": svg(wall, robot='<path id="robot_0" d="M 30,50 L 50,50 L 50,70 L 30,70 '
                                         'Z"/>'),
        "robot concave": svg(wall, robot='<path id="robot_0" d="M 30,50 L 50,50 L 40,60 L 50,70 '
                                         'L 30,70 Z"/>'),
        "robot zero area": svg(wall, robot='<path id="robot_0" d="M 30,50 L 50,50 Z"/>'),
        "robot missing": svg(wall, robot=""),
        "two robots same id": svg(wall + ROBOT),
        "enormous viewBox": svg(wall, head=SVG_HEAD.replace("0 0 300 200", "0 0 1e7 1e7")),
        "viewBox 1e-30": svg(wall, head=SVG_HEAD.replace("0 0 300 200", "0 0 1e-30 1e-30")),
        "negative width": svg(wall, head=SVG_HEAD.replace('viewBox="0 0 300 200"',
                                                          'viewBox="0 0 300 200" width="-5"')),
        "viewBox negative": svg(wall, head=SVG_HEAD.replace("0 0 300 200", "0 0 -300 200")),
        "viewBox nan": svg(wall, head=SVG_HEAD.replace("0 0 300 200", "0 0 nan 200")),
        "viewBox three numbers": svg(wall, head=SVG_HEAD.replace("0 0 300 200", "0 0 300")),
        "transform skew": svg('<path id="m" type="movable" transform="skewX(89.9999)" '
                              'd="M 140,50 h 20 v 20 h -20 z"/>'),
        "transform scale 0": svg('<path id="m" type="movable" transform="scale(0)" '
                                 'd="M 140,50 h 20 v 20 h -20 z"/>'),
        "transform 1e308": svg('<path id="m" type="movable" transform="scale(1e308)" '
                               'd="M 140,50 h 20 v 20 h -20 z"/>'),
        "transform mirror": svg('<path id="m" type="movable" transform="scale(-1 1) '
                                'translate(-300 0)" d="M 140,50 h 20 v 20 h -20 z"/>'),
        "path d empty": svg('<path id="m" type="movable" d=""/>'),
        "path d garbage": svg('<path id="m" type="movable" d="M x y z"/>'),
        "path open": svg('<path id="m" type="movable" d="M 140,50 h 20 v 20"/>'),
        "self-intersecting bowtie": svg('<path id="m" type="movable" d="M 140,50 L 160,70 '
                                        'L 160,50 L 140,70 Z"/>'),
        "near-duplicate vertices": svg('<path id="m" type="movable" d="M 140,50 L 160,50 '
                                       'L 160,50.0000000001 L 160,70 L 140,70 Z"/>'),
        "tiny movable 1e-9": svg('<path id="m" type="movable" d="M 140,50 h 1e-9 v 1e-9 '
                                 'h -1e-9 z"/>'),
        "unknown type": svg('<path id="m" type="lava" d="M 140,50 h 20 v 20 h -20 z"/>'),
        "duplicate ids": svg(wall + wall),
        "angle inf": svg(wall, robot=ROBOT.replace('id="robot_0"', 'id="robot_0" angle="inf"')),
        "deep groups": svg("<g>" * 5000 + wall + "</g>" * 5000),
        # 1,000 walls: linear work, about 6 ms of CPU each (mostly the scene loader's YAML).
        "many elements": svg("".join(f'<path id="w{i}" type="wall" d="M {i % 290},'
                                     f'{180 - 3 * (i // 290)} h 1 v 1 h -1 z"/>'
                                     for i in range(1000))),
        "billion laughs no DOCTYPE": svg(wall).replace("<svg ", "<svg a='&amp;&amp;' "),
        "latin-1 declared": svg(wall).replace('encoding="UTF-8"', 'encoding="ISO-8859-1"')
                            .encode("latin-1"),
        "utf-32": svg(wall).replace('encoding="UTF-8"', 'encoding="UTF-32"').encode("utf-32"),
        "goal on robot": svg(wall, goal=ROBOT.replace("robot_0", "goal_0")),
        "goal outside map": svg(wall, goal='<path id="goal_0" d="M 900,60 L 890,70 L 880,60 '
                                           'L 890,50 Z"/>'),
    }
    # Valid maps: transforms and arcs converted, an open path filled as SVG fills it (closed),
    # a bowtie as its two triangles, an unknown type or an XInclude left out as namosim does,
    # no DTD fetched.
    accept_svg = {"nested transforms", "arc path", "robot polygon", "transform mirror",
                  "near-duplicate vertices", "unknown type", "viewBox 1e-30", "negative width",
                  "billion laughs no DOCTYPE", "latin-1 declared", "goal on robot",
                  "many elements", "DOCTYPE public", "robot concave", "xinclude", "path open",
                  "self-intersecting bowtie", "deep groups"}
    for name, text in svg_cases.items():
        path = file(f"svg/{name.replace(' ', '_')}.svg", text)
        add("svg", name, ["import", "namosim", path, "--out", str(tmp / "svgout" / "o.yaml")],
            "any" if name in accept_svg else "refuse")
    (tmp / "svgout").mkdir()
    ok_svg = file("svg/ok.svg", svg(wall))
    add("svg", "--out /proc", ["import", "namosim", ok_svg, "--out", "/proc/self/o.yaml"])
    if os.geteuid() != 0:  # root writes into a read-only folder
        add("svg", "--out read-only", ["import", "namosim", ok_svg, "--out",
                                       str(ro / "o.yaml")])
    add("svg", "--out trailing slash", ["import", "namosim", ok_svg, "--out",
                                        str(tmp / "svgout") + "/new/"])
    os.mkfifo(tmp / "out_fifo.yaml")
    add("svg", "--out a fifo", ["import", "namosim", ok_svg, "--out", str(tmp / "out_fifo.yaml")])
    # A device node of our own (never one under /dev: a rename over it would replace it).
    try:
        os.mknod(tmp / "null", 0o666 | stat.S_IFCHR, os.makedev(1, 3))
        add("svg", "--out a device", ["import", "namosim", ok_svg, "--out", str(tmp / "null")])
    except PermissionError:
        pass
    # An empty --name falls back to the file's stem; a newline is quoted in the YAML written.
    add("svg", "--name empty", ["import", "namosim", ok_svg, "--out", str(tmp / "svgout" /
                                                                         "n.yaml"), "--name", ""],
        "accept")
    add("svg", "--name newline", ["import", "namosim", ok_svg, "--out",
                                  str(tmp / "svgout" / "n.yaml"), "--name", "a\nb: 1"], "accept")
    add("svg", "--name 5000 characters", ["import", "namosim", ok_svg, "--out",
                                          str(tmp / "svgout" / "n.yaml"), "--name", "n" * 5000])

    # -- tune arguments ---------------------------------------------------------------------
    for label, extra in (("--trials 0", ["--trials", "0"]), ("--trials huge", ["--trials",
                                                                               "9" * 30]),
                         ("--trials -3", ["--trials", "-3"]), ("--workers 0", ["--workers", "0"]),
                         ("--workers -2", ["--workers", "-2"]),
                         ("--seed 2^32", ["--seed", "4294967296"]),
                         ("--time-limit 1e-300", ["--time-limit", "1e-300", "--trials", "1"]),
                         ("--time-limit 1e308", ["--time-limit", "1e308", "--trials", "1",
                                                 "--workers", "0"]),
                         ("--out is a file", ["--out", good_scene, "--trials", "1"]),
                         ("--out /proc", ["--out", "/proc/self/t", "--trials", "1",
                                          "--workers", "0"]),
                         ("unknown scene", []), ("scene fifo", [])):
        scene = {"unknown scene": "no_such_scene", "scene fifo": str(tmp / "fifo.yaml")}.get(
            label, "one_obstacle")
        # A positive, finite limit shorter than a trial runs: every trial stopped, exit 1.
        add("tune", label, ["tune", scene, "--out", str(tmp / "o_tune"), *extra]
            if "--out" not in extra else ["tune", scene, *extra],
            "accept" if label == "--time-limit 1e-300" else "refuse")

    # -- result JSON ------------------------------------------------------------------------
    base = json.loads(Path(result).read_text()) if Path(result).exists() else None
    if base is not None:
        text = json.dumps(base)
        result_cases = {
            "duplicate status key": text.replace('{"status": "feasible"',
                                                 '{"status": "failed", "status": "feasible"', 1),
            "duplicate sum_d": text.replace('"sum_d": ', '"sum_d": -1.0, "sum_d": ', 1),
            "1e309 sum_d": text.replace(f'"sum_d": {json.dumps(base["sum_d"])}', '"sum_d": 1e309',
                                        1),
            "NaN sum_d": text.replace(f'"sum_d": {json.dumps(base["sum_d"])}', '"sum_d": NaN', 1),
            "NaN in trajectory": text.replace("[-1.5, 0.0, 0.0]", "[NaN, 0.0, 0.0]", 1),
            "Infinity in displacement": text.replace('"displacements": {',
                                                     '"displacements": {"x": Infinity, ', 1),
            "long message": text.replace('"message": "', '"message": "' + "x" * 5_000_000, 1),
            "huge int": text.replace('"moved": 1', '"moved": ' + "9" * 5000, 1),
            "moved bool": text.replace('"moved": 1', '"moved": true', 1),
            "trajectory empty": text.replace(text[text.index('"trajectory"'):
                                                  text.index("]]", text.index('"trajectory"')) + 2],
                                             '"trajectory": []', 1),
            "top level list": "[" + text + "]",
            "deep": '{"a": ' + "[" * 100_000 + "]" * 100_000 + "}",
            "utf-16": text.encode("utf-16"),
            "trailing garbage": text + " x",
            "lone surrogate": text.replace('"message": "', '"message": "\\ud800', 1),
            "scene name changed": text.replace('"scene": "one_obstacle"', '"scene": "doorway"',
                                               1),
        }
        for name, body in result_cases.items():
            path = file(f"results/{name.replace(' ', '_')}.json", body)
            # verify judges the plan (trajectory, displacements) against the scene given, not
            # the result's own summary: a collision-free plan whose stated sum d, message or
            # scene name was edited is still feasible; a NaN or missing pose is "not feasible"
            # (exit 1), naming it.
            expect = {"1e309 sum_d": "accept", "NaN sum_d": "accept", "long message": "accept",
                      "NaN in trajectory": "accept", "trajectory empty": "accept",
                      "scene name changed": "accept", "Infinity in displacement": "accept",
                      "moved bool": "any", "huge int": "any"}.get(name, "refuse")
            add("result", f"verify {name}", ["verify", good_scene, path], expect)
        add("result", "show scene fifo", ["show", result, "--scene", str(tmp / "fifo.yaml"),
                                          "--once"])
        add("result", "show --port 70000", ["show", result, "--port", "70000", "--once"])
    return out


def judge(attack: dict, rc: int | None, stderr: str, elapsed: float, timeout: float) -> str | None:
    """Why the outcome breaks the contract, or None."""
    if rc is None:
        return f"no answer after {timeout:g} s"
    if "Traceback" in stderr:
        return "traceback: " + stderr.strip().splitlines()[-1][:200]
    # Ours ("mdmp: error: ...") and argparse's ("mdmp show: error: argument --port: ...",
    # after its usage lines).
    errors = [ln for ln in stderr.splitlines() if re.match(r"mdmp( \w+)*: error: ", ln)]
    if attack["expect"] in ("accept", "any") and rc not in (0, 1, 2):
        return f"exit {rc}: {stderr.strip()[-200:]}"
    if attack["expect"] == "accept" and rc not in (0, 1):
        return f"refused (exit {rc}): {stderr.strip()[:200]}"
    if attack["expect"] == "refuse" and rc != 2:
        return f"accepted (exit {rc}): {stderr.strip()[-200:]}"
    if rc == 2 and len(errors) != 1:
        return f"exit 2 with {len(errors)} error lines: {stderr.strip()[:200]}"
    if rc not in (0, 1, 2):
        return f"exit {rc}: {stderr.strip()[-200:]}"
    return None


def run(attack: dict, cwd: Path, timeout: float) -> dict:
    t0 = time.perf_counter()
    try:
        p = subprocess.run([*MDMP, *attack["argv"]], cwd=cwd, capture_output=True, text=True,
                           timeout=timeout, stdin=subprocess.DEVNULL, errors="replace")
        rc, stderr = p.returncode, p.stderr
    except subprocess.TimeoutExpired as e:
        rc, stderr = None, (e.stderr or b"").decode(errors="replace") if isinstance(
            e.stderr, bytes) else (e.stderr or "")
    elapsed = time.perf_counter() - t0
    finding = judge(attack, rc, stderr, elapsed, timeout)
    return {**attack, "rc": rc, "s": round(elapsed, 2), "stderr": stderr.strip()[-600:],
            "finding": finding}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--only", nargs="*", default=None, help="classes or attack names to run")
    ap.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT_S)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="mdmp_redteam_"))
    try:
        subprocess.run([*MDMP, "solve", "one_obstacle", "--out", str(tmp / "solved"), "--quiet"],
                       cwd=tmp, capture_output=True, timeout=300)
        todo = [a for a in attacks(tmp) if args.only is None
                or a["class"] in args.only or a["name"] in args.only]
        rows = []
        for a in todo:
            row = run(a, tmp, args.timeout)
            rows.append(row)
            mark = "FINDING " + row["finding"] if row["finding"] else "ok"
            print(f"{row['class']:7} {row['name'][:38]:38} rc={row['rc']} {row['s']:6.2f}s "
                  f"{mark}", flush=True)
    finally:
        os.chmod(tmp / "readonly", 0o755) if (tmp / "readonly").exists() else None
        shutil.rmtree(tmp, ignore_errors=True)
    classes = sorted({r["class"] for r in rows})
    print("\n| class | attacks | findings |\n|---|---:|---:|")
    for c in classes:
        sub = [r for r in rows if r["class"] == c]
        print(f"| {c} | {len(sub)} | {sum(bool(r['finding']) for r in sub)} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    from mdmp_drake.result import write_atomic

    write_atomic(args.out, json.dumps(rows, indent=1))
    sys.exit(1 if any(r["finding"] for r in rows) else 0)


if __name__ == "__main__":
    main()
