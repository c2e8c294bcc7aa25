"""Fuzz the file readers with damaged inputs: sweep grids, task records, namosim SVG maps and
result files; tabulate the outcomes.

    python benchmarks/fuzz_readers.py --count 200 --seed 0 --out benchmarks/out/fuzz_readers.json

Each generator starts from a valid file and damages it at random (bytes flipped, cut short,
re-encoded as UTF-16, NUL bytes; values swapped for NaN, 1e308, wrong types, deep nesting or
alias chains; keys dropped or repeated), writes it, and reads it through the project's reader:
``sweep.load_grid``, ``sweep.read_records``, ``importers.namosim.convert_file`` and
``Result.load``. A reader may accept the file or refuse it with its own error (SweepError,
NamosimError, ValueError): anything else is an exception, counted, with the case kept in the
JSON for replay. For task records, a damaged record that is trusted on resume is counted too
("damaged trusted"). Both counts must be 0.

Exit code: 0 when there was no exception and no damaged record trusted, 1 otherwise.
"""

import argparse
import json
import random
import shutil
import sys
import tempfile
import time
import traceback
from pathlib import Path

from mdmp_drake import sweep
from mdmp_drake.importers import namosim
from mdmp_drake.result import Result
from mdmp_drake.sweep_task import base_row

DEFAULT_OUT = Path(__file__).parent / "out" / "fuzz_readers.json"

GRID = """scenes: [one_obstacle, doorway]
grid:
  weights.M_i: [50.0, 100.0]
  planner.solver: [snopt, rti]
cases:
  - {refinement.joint: false}
  - {robot.geometry: [!Disc {radius: 0.15}]}
seeds: [0, 1]
limits: {time_s: 60, memory_mb: 2000}
"""

SVG = """<?xml version="1.0" encoding="UTF-8"?>
<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 300 200">
  <namo_config><agent agent_id="robot_0"><goal goal_id="goal_0"/></agent></namo_config>
  <path id="wall_top" type="wall" d="M 0,0 H 300 V 10 H 0 Z"/>
  <path id="wall_ell" type="wall" d="M 160,190 H 280 V 140 H 260 V 170 H 160 Z"/>
  <g transform="translate(0 0)">
    <path id="crate" type="movable" d="m 140,50 h 20 v 20 h -20 z"/>
  </g>
  <path id="ell" type="movable" d="M 200,110 H 240 V 120 H 210 V 135 H 200 Z"/>
  <path id="robot_0" angle="90"
        d="M 50,60 C 50,65 45,70 40,70 C 35,70 30,65 30,60 C 30,55 35,50 40,50 C 45,50 50,55 50,60"
  />
  <path id="goal_0" d="M 270,60 L 260,70 L 250,60 L 260,50 Z"/>
</svg>
"""

#: Values put in place of a number or a string.
ODD_VALUES = ["nan", ".nan", "1e308", "-1e308", "inf", ".inf", "-1", "0", "[]", "{}", "[[[[1]]]]",
              "true", "null", "'x'", "*a", "&a 1", "!Box {size: [1]}", "1e-320", "0x1F", "010",
              "4294967296", "-0.0", '"\\u0000"']


def byte_damage(data: bytes, rng: random.Random) -> tuple[str, bytes]:
    """One random damage of a file's bytes."""
    kind = rng.choice(["truncate", "flip", "utf16", "nul", "garbage", "repeat", "empty",
                       "deep", "crlf"])
    if kind == "truncate":
        return kind, data[:rng.randrange(len(data))]
    if kind == "flip":
        out = bytearray(data)
        for _ in range(rng.randint(1, 8)):
            out[rng.randrange(len(out))] = rng.randrange(256)
        return kind, bytes(out)
    if kind == "utf16":
        return kind, data.decode("utf-8", "replace").encode("utf-16")
    if kind == "nul":
        i = rng.randrange(len(data))
        return kind, data[:i] + b"\x00" + data[i:]
    if kind == "garbage":
        return kind, bytes(rng.randrange(256) for _ in range(rng.randint(1, 2000)))
    if kind == "repeat":
        i, j = sorted(rng.randrange(len(data)) for _ in range(2))
        return kind, data[:j] + data[i:j] * rng.randint(2, 50) + data[j:]
    if kind == "empty":
        return kind, b""
    if kind == "deep":
        i = rng.randrange(len(data))
        n = rng.choice([40, 1000, 100_000])
        return kind, data[:i] + b"[" * n + b"]" * n + data[i:]
    return kind, data.replace(b"\n", b"\r\n")


def text_damage(text: str, rng: random.Random) -> tuple[str, str]:
    """One random change of a value, a key or the layout of a YAML or XML text."""
    kind = rng.choice(["value", "value", "drop_line", "dup_line", "alias_chain", "indent"])
    lines = text.splitlines(keepends=True)
    i = rng.randrange(len(lines))
    if kind == "value":
        import re

        tokens = list(re.finditer(r"-?\d+(?:\.\d+)?(?:e-?\d+)?|\b[a-z_]+\b", lines[i]))
        if tokens:
            m = rng.choice(tokens)
            lines[i] = lines[i][:m.start()] + rng.choice(ODD_VALUES) + lines[i][m.end():]
    elif kind == "drop_line":
        del lines[i]
    elif kind == "dup_line":
        lines.insert(i, lines[i])
    elif kind == "alias_chain":
        chain = "x0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + "".join(
            f"x{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 10)}]\n" for k in range(1, 9))
        lines.insert(0, chain)
    else:
        lines[i] = " " * rng.randint(1, 7) + lines[i]
    return kind, "".join(lines)


def _damaged(base: str, rng: random.Random) -> tuple[str, bytes]:
    if rng.random() < 0.5:
        kind, text = text_damage(base, rng)
        return kind, text.encode()
    return byte_damage(base.encode(), rng)


def _outcome(call, refusals: tuple[type, ...]) -> tuple[str, str]:
    try:
        call()
    except refusals as e:
        return "refused", str(e).splitlines()[0][:200] if str(e) else type(e).__name__
    except Exception as e:
        return "exception", f"{type(e).__name__}: {e}\n{traceback.format_exc()}"
    return "accepted", ""


def fuzz_grid(i: int, rng: random.Random, folder: Path) -> dict:
    kind, data = _damaged(GRID, rng)
    path = folder / f"grid{i}.yaml"
    path.write_bytes(data)
    status, why = _outcome(lambda: sweep.load_grid(path), (sweep.SweepError,))
    return {"kind": kind, "status": status, "why": why, "case": data.decode("latin-1")}


def fuzz_record(i: int, rng: random.Random, folder: Path) -> dict:
    out = folder / f"sweep{i}"
    shutil.rmtree(out, ignore_errors=True)
    row = base_row({"id": f"{i:016x}", "scene": "one_obstacle", "seed": 0, "overrides": {}})
    row.update(status="feasible", feasible=True, sum_y=0.1, sum_d=0.102, moved=1, touched=1)
    sweep._record(out, row)
    path = out / sweep.TASKS_DIR / f"{i:016x}.json"
    original = path.read_bytes()
    kind, data = _damaged(original.decode(), rng)
    path.write_bytes(data)
    status, why = _outcome(lambda: sweep.read_records(out), (sweep.SweepError,))
    trusted = status == "accepted" and bool(sweep.read_records(out)[0])
    if status == "accepted" and not trusted:  # read, not trusted: its task runs again
        status, why = "refused", sweep.read_records(out)[1][0].split(": ", 1)[-1][:200]
    damaged = trusted and data != original and json_differs(original, data)
    return {"kind": kind, "status": status, "why": why, "damaged_trusted": damaged,
            "case": data.decode("latin-1")}


def json_differs(a: bytes, b: bytes) -> bool:
    """Whether two records differ as JSON data (a change of layout alone is no damage)."""
    try:
        return json.loads(a) != json.loads(b)
    except (ValueError, RecursionError):
        return True


def fuzz_svg(i: int, rng: random.Random, folder: Path) -> dict:
    kind, data = _damaged(SVG, rng)
    path = folder / f"map{i}.svg"
    path.write_bytes(data)
    status, why = _outcome(lambda: namosim.convert_file(path), (namosim.NamosimError,))
    return {"kind": kind, "status": status, "why": why, "case": data.decode("latin-1")}


def fuzz_result(i: int, rng: random.Random, folder: Path, base: str) -> dict:
    kind, data = byte_damage(base.encode(), rng) if rng.random() < 0.6 else (
        lambda k, t: (k, t.encode()))(*text_damage(base, rng))
    path = folder / f"result{i}.json"
    path.write_bytes(data)
    status, why = _outcome(lambda: Result.load(path), (ValueError, OSError))
    return {"kind": kind, "status": status, "why": why}


def _result_text() -> str:
    from mdmp_drake import scenes
    from mdmp_drake.pipeline import solve

    return solve(scenes.load("one_obstacle"), joint=False).to_json()


def summarize(rows: dict[str, list[dict]]) -> dict:
    out = {}
    for name, items in rows.items():
        out[name] = {
            "cases": len(items),
            "accepted": sum(r["status"] == "accepted" for r in items),
            "refused": sum(r["status"] == "refused" for r in items),
            "exceptions": sum(r["status"] == "exception" for r in items),
            "damaged_trusted": sum(bool(r.get("damaged_trusted")) for r in items),
            "max_s": max((r["s"] for r in items), default=0.0),
        }
    return out


def table(summary: dict) -> str:
    lines = ["| reader | cases | accepted | refused | exceptions | damaged trusted | max s |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for name, s in summary.items():
        lines.append(f"| {name} | {s['cases']} | {s['accepted']} | {s['refused']} | "
                     f"{s['exceptions']} | {s['damaged_trusted']} | {s['max_s']:.2f} |")
    return "\n".join(lines)


def run(count: int, seed: int) -> tuple[dict, dict]:
    """``count`` damaged files per reader from ``seed``: the summary per reader and the problem
    rows (an exception, or a damaged record trusted), as ``main`` prints and writes them."""
    rng = random.Random(seed)
    base = _result_text()
    rows: dict[str, list[dict]] = {"grid": [], "task record": [], "svg": [], "result": []}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for i in range(count):
            for name, gen in (("grid", fuzz_grid), ("task record", fuzz_record),
                              ("svg", fuzz_svg),
                              ("result", lambda i, r, f: fuzz_result(i, r, f, base))):
                t0 = time.perf_counter()
                row = gen(i, rng, folder)
                row["s"] = time.perf_counter() - t0
                if row["status"] != "exception" and not row.get("damaged_trusted"):
                    row.pop("case", None)
                rows[name].append(row)
    problems = {k: [r for r in v if r["status"] == "exception" or r.get("damaged_trusted")]
                for k, v in rows.items()}
    return summarize(rows), problems


def clean(summary: dict) -> bool:
    """No exception and no damaged record trusted, over every reader."""
    return sum(s["exceptions"] + s["damaged_trusted"] for s in summary.values()) == 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--count", type=int, default=200, help="cases per reader")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = p.parse_args(argv)
    summary, problems = run(args.count, args.seed)
    print(table(summary))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"summary": summary, "problems": problems}, indent=1) + "\n")
    return 0 if clean(summary) else 1


if __name__ == "__main__":
    sys.exit(main())
