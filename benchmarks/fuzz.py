"""Fuzz the solver with random valid scenes, and the result reader and verifier with tampered
result files of those scenes; tabulate the outcomes.

    python benchmarks/fuzz.py --count 1000 --seed 0 --out benchmarks/out/fuzz.json

Every scene comes from ``mdmp_drake.fuzz_scenes.random_scenes`` (the generator the robustness
tests use through Hypothesis). For each one: load it, ``solve`` it, and check the outcome
independently: ``solve`` must not raise, the status must be feasible, infeasible or failed, a
plan that is not feasible must say why, and a feasible plan must pass ``verify`` on its own. The
table counts the statuses, the exceptions and the feasible plans the verifier rejects (both must
be 0), and gives the median and largest solve time. It also counts the scenes that no plan can
solve, whatever their status (``mdmp_drake.pinned``: a rotate-only obstacle that covers the robot
at the start or the goal, or fixed geometry, at every angle). The JSON holds the summary and one
row per scene (with the scene text of every problem case, so that it can be replayed).

Then each scene's result file is tampered with (``--tampers`` per scene): structural damage
(a scalar where a list goes and back, wrong types, names that are no strings, unknown or missing
fields, deep nesting, truncation, non-JSON bytes) and, once per scene, a change that certainly
breaks Definition 1 (a state moved 1 m out of the workspace, the start moved off x^0, a movable
obstacle displaced 1 km). Every tampered file goes through ``Result.load`` and, when it loads,
``verify``: neither may raise anything but the refusal (ValueError), and a certainly-broken plan
must never verify (counted as "tampered accepted", which must be 0).

Then ``--degenerate`` cases of degenerate geometry (``benchmarks/fuzz_geometry.py``: vertices next
to a corner, extreme scales, grazing contacts), each plan checked independently with shapely; a
"false feasible" there (the verifier accepting a plan shapely finds overlapping beyond the stated
bound) must be 0. Then ``--readers`` damaged files for each reader (``benchmarks/fuzz_readers.py``:
sweep grids, task records, namosim SVGs, result files), each of which must be refused by name or
read, never raise anything else, and no damaged task record may be trusted.

Exit code: 0 when there was no exception, no rejected "feasible", no accepted tamper and no false
feasible, 1 otherwise.
"""

import argparse
import collections
import copy
import json
import random
import shutil
import statistics
import sys
import tempfile
import time
import traceback
from pathlib import Path

import fuzz_geometry
import fuzz_readers

from mdmp_drake.fuzz_scenes import random_scenes
from mdmp_drake.geometry import TRANSLATING, zero_displacement
from mdmp_drake.loader import load_scene_string
from mdmp_drake.pinned import pinned_obstacles
from mdmp_drake.pipeline import solve
from mdmp_drake.result import STATUSES, Result, write_atomic
from mdmp_drake.scene import SceneError
from mdmp_drake.verify import verify

DEFAULT_OUT = Path(__file__).parent / "out" / "fuzz.json"


def run_one(index: int, fz, seed: int) -> dict:
    row = {"index": index, "layout": fz.layout, "obstacles": fz.obstacles, "modes": fz.modes,
           "features": fz.features, "status": None, "problem": None, "message": "",
           "solve_s": None}
    try:
        # warn=False: random clutter overlaps at rest by design; the warnings say nothing here.
        scene = load_scene_string(fz.text, source=f"fuzz[{index}]", warn=False)
    except SceneError as e:
        row["status"] = "refused"
        row["message"] = str(e)
        row["problem"] = "valid scene refused"
        row["scene"] = fz.text
        return row
    t0 = time.perf_counter()
    try:
        result = solve(scene, seed=seed)
    except Exception as e:
        row["solve_s"] = time.perf_counter() - t0
        row["status"] = "exception"
        row["problem"] = "exception"
        row["message"] = f"{type(e).__name__}: {e}"
        row["traceback"] = traceback.format_exc()
        row["scene"] = fz.text
        return row
    row["solve_s"] = time.perf_counter() - t0
    row["status"] = result.status
    row["pinned"] = [list(p) for p in pinned_obstacles(scene)]
    row["message"] = result.message
    row["planning"] = result.steps[-1].status if result.steps else None
    row["sum_d"] = result.sum_d
    row["moved"] = result.moved
    if result.status not in STATUSES:
        row["problem"] = f"unknown status {result.status!r}"
    elif result.status != "feasible" and not result.message:
        row["problem"] = "no message"
    elif result.status == "feasible":
        try:
            check = verify(scene, result.trajectory, result.displacements())
        except Exception as e:
            row["problem"] = "exception in verify"
            row["message"] = f"{type(e).__name__}: {e}"
            row["traceback"] = traceback.format_exc()
        else:
            if not check.feasible:
                row["problem"] = "feasible but rejected"
                row["violations"] = [v.to_dict() for v in check.violations]
    if row["problem"]:
        row["scene"] = fz.text
    row["_result"] = result.to_dict()
    row["_scene"] = scene
    return row


# ------------------------------------------------------------------------------------------------
# Tampered result files
# ------------------------------------------------------------------------------------------------

DEEP_MARK = "\x00deep"
#: Replacement values of the wrong kind for any field.
WRONG_VALUES = [None, 0.25, -1, "crate", ["crate"], [], {}, True, [[1.0, 2.0]], {"a": 1}, 1e308]


def _paths(data, prefix=()):
    """Every (path, value) in a JSON tree, containers and leaves."""
    yield prefix, data
    items = data.items() if isinstance(data, dict) else enumerate(data) \
        if isinstance(data, list) else ()
    for k, v in items:
        yield from _paths(v, (*prefix, k))


def _set(data, path, value):
    node = data
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value


def structural_tamper(data: dict, rng: random.Random) -> tuple[str, bytes]:
    """One random structural damage to a result's JSON: (what, file bytes)."""
    kind = rng.choice(["wrong_value", "wrong_value", "wrong_value", "drop_field", "unknown_field",
                       "scalar_list_swap", "deep", "truncate", "bytes", "duplicate_name"])
    d = copy.deepcopy(data)
    paths = [p for p, _ in _paths(d) if p]
    path = rng.choice(paths)
    if kind == "wrong_value":
        _set(d, path, copy.deepcopy(rng.choice(WRONG_VALUES)))
    elif kind == "drop_field":
        parent = path[:-1]
        node = d
        for k in parent:
            node = node[k]
        del node[path[-1]]
    elif kind == "unknown_field":
        d[rng.choice(["colour", "Status", ""])] = 1
    elif kind == "scalar_list_swap":
        node = d
        for k in path[:-1]:
            node = node[k]
        value = node[path[-1]]
        node[path[-1]] = value[0] if isinstance(value, list) and value else [value]
    elif kind == "deep":
        _set(d, path, DEEP_MARK)
    elif kind == "duplicate_name" and len(d.get("obstacles", [])) > 1:
        d["obstacles"][1]["name"] = d["obstacles"][0]["name"]
    text = json.dumps(d)
    if kind == "deep":  # spliced in as text: json.dumps itself would recurse too deeply
        n = rng.choice([40, 70, 5000, 200_000])
        text = text.replace(json.dumps(DEEP_MARK), "[" * n + "1" + "]" * n)
    if kind == "truncate":
        text = text[: rng.randrange(len(text))]
    if kind == "bytes":
        return kind, bytes(rng.randrange(256) for _ in range(rng.randrange(1, 200)))
    return f"{kind} {'/'.join(map(str, path))}", text.encode()


def breaking_tamper(scene, data: dict, rng: random.Random) -> tuple[str, dict] | None:
    """A change that certainly breaks Definition 1, or None when the result offers none."""
    d = copy.deepcopy(data)
    traj = d.get("trajectory") or []
    options = ["start"] if traj else []
    if len(traj) > 2:
        options.append("state_out")
    movable = [i for i, o in enumerate(d.get("obstacles", [])) if o["mode"] in TRANSLATING]
    if movable:
        options.append("far_displacement")
    if not options:
        return None
    kind = rng.choice(options)
    xmin, xmax, _, ymax = scene.workspace
    if kind == "start":
        traj[0][0] += 1.0 + scene.planner.goal_tolerance
    elif kind == "state_out":
        k = rng.randrange(1, len(traj) - 1)
        traj[k][1] = ymax + 1.0  # the robot's origin 1 m beyond the workspace
    else:  # 1 km to the right: outside the workspace (at most MAX_COORD = 10 km wide)
        ob = d["obstacles"][rng.choice(movable)]
        ob["displacement"] = [xmax - xmin + 1000.0, *zero_displacement(ob["mode"])[1:]]
    return kind, d


def _load_and_verify(scene, raw: bytes, folder: Path) -> tuple[str, object]:
    """('refused' | 'feasible' | 'infeasible' | 'exception', detail)."""
    path = folder / "tampered.json"
    path.write_bytes(raw)
    try:
        result = Result.load(path)
    except ValueError as e:
        return "refused", str(e)
    except Exception as e:
        return "exception", f"Result.load: {type(e).__name__}: {e}"
    try:
        check = verify(scene, result.trajectory, result.displacements())
    except Exception as e:
        return "exception", f"verify: {type(e).__name__}: {e}"
    return ("feasible" if check.feasible else "infeasible"), None


def tamper_one(row: dict, tampers: int, rng: random.Random, folder: Path) -> dict:
    """Tamper with one scene's result; counts by outcome and the problem cases."""
    scene, data = row["_scene"], row["_result"]
    out = {"refused": 0, "loaded": 0, "exceptions": [], "accepted": []}
    for _ in range(tampers):
        what, raw = structural_tamper(data, rng)
        outcome, detail = _load_and_verify(scene, raw, folder)
        if outcome == "exception":
            out["exceptions"].append({"tamper": what, "error": detail})
        else:
            out["refused" if outcome == "refused" else "loaded"] += 1
    broken = breaking_tamper(scene, data, rng)
    if broken is not None:
        what, d = broken
        outcome, detail = _load_and_verify(scene, json.dumps(d).encode(), folder)
        if outcome == "exception":
            out["exceptions"].append({"tamper": what, "error": detail})
        elif outcome == "feasible":
            out["accepted"].append(what)
        out["broken"] = 1
    return out


def summarize(rows: list[dict]) -> dict:
    counts = collections.Counter(r["status"] for r in rows)
    problems = collections.Counter(r["problem"] for r in rows if r["problem"])
    times = [r["solve_s"] for r in rows if r["solve_s"] is not None]
    return {
        "scenes": len(rows),
        "status": dict(sorted(counts.items())),
        "proven_infeasible": sum(1 for r in rows if r.get("pinned")),
        "exceptions": problems.get("exception", 0) + problems.get("exception in verify", 0),
        "feasible_but_rejected": problems.get("feasible but rejected", 0),
        "problems": dict(sorted(problems.items())),
        "tampered_files": sum(r.get("tamper", {}).get("files", 0) for r in rows),
        "tampered_refused": sum(r.get("tamper", {}).get("refused", 0) for r in rows),
        "tampered_loaded": sum(r.get("tamper", {}).get("loaded", 0) for r in rows),
        "tamper_exceptions": sum(len(r.get("tamper", {}).get("exceptions", [])) for r in rows),
        "broken_plans": sum(r.get("tamper", {}).get("broken", 0) for r in rows),
        "tampered_accepted": sum(len(r.get("tamper", {}).get("accepted", [])) for r in rows),
        "median_solve_s": statistics.median(times) if times else 0.0,
        "max_solve_s": max(times) if times else 0.0,
        "total_solve_s": sum(times),
    }


def table(summary: dict) -> str:
    rows = [(f"status {k}", str(v)) for k, v in summary["status"].items()]
    rows += [("  no plan can be feasible (a rotate-only obstacle pinned)",
              str(summary["proven_infeasible"]))]
    rows += [
        ("exceptions (must be 0)", str(summary["exceptions"])),
        ("feasible but rejected (must be 0)", str(summary["feasible_but_rejected"])),
        ("tampered result files", str(summary["tampered_files"])),
        ("  refused at load (explicit error)", str(summary["tampered_refused"])),
        ("  loaded, then verified", str(summary["tampered_loaded"])),
        ("  exceptions (must be 0)", str(summary["tamper_exceptions"])),
        ("certainly broken plans", str(summary["broken_plans"])),
        ("  verified feasible (must be 0)", str(summary["tampered_accepted"])),
    ]
    rows += [(f"problem: {k}", str(v)) for k, v in summary["problems"].items()
             if k not in ("exception", "exception in verify", "feasible but rejected")]
    rows += [
        ("median solve", f"{summary['median_solve_s']:.2f} s"),
        ("max solve", f"{summary['max_solve_s']:.2f} s"),
        ("scenes", str(summary["scenes"])),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v:>8}" for k, v in rows)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--count", type=int, default=300, help="number of scenes (default: 300)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the scene generator and of the refinement (default: 0)")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT,
                   help=f"JSON output (default: {DEFAULT_OUT})")
    p.add_argument("--tampers", type=int, default=8,
                   help="structural tampers of each scene's result file (default: 8)")
    p.add_argument("--quiet", action="store_true", help="no line per scene")
    p.add_argument("--degenerate", type=int, default=100,
                   help="degenerate-geometry cases checked with shapely (default: 100)")
    p.add_argument("--readers", type=int, default=50,
                   help="damaged files per reader (grid, task record, SVG, result; "
                        "benchmarks/fuzz_readers.py; default: 50)")
    args = p.parse_args(argv)
    if args.count < 0:
        p.error("--count must be >= 0")

    rows = []
    t0 = time.perf_counter()
    rng = random.Random(args.seed)
    folder = Path(tempfile.mkdtemp(prefix="fuzz-results-"))
    for i, fz in enumerate(random_scenes(args.count, args.seed)):
        row = run_one(i, fz, args.seed)
        if "_result" in row and args.tampers > 0:
            row["tamper"] = tamper_one(row, args.tampers, rng, folder)
            row["tamper"]["files"] = args.tampers + row["tamper"].get("broken", 0)
            if row["tamper"]["exceptions"]:
                row["problem"] = row["problem"] or "tamper exception"
            if row["tamper"]["accepted"]:
                row["problem"] = row["problem"] or "tampered accepted"
            if row["problem"]:
                row["scene"] = fz.text
        row.pop("_result", None)
        row.pop("_scene", None)
        rows.append(row)
        if not args.quiet:
            t = f"{row['solve_s']:6.2f} s" if row["solve_s"] is not None else "      -"
            flag = f"  PROBLEM: {row['problem']}" if row["problem"] else ""
            print(f"[{i + 1:4d}/{args.count}] {row['status']:<10} {t}  {fz.layout:<15} "
                  f"{fz.obstacles} obstacles{flag}", flush=True)
    shutil.rmtree(folder, ignore_errors=True)
    summary = summarize(rows)
    degenerate, degenerate_rows = fuzz_geometry.run(args.degenerate, args.seed)
    summary["degenerate"] = degenerate
    readers, reader_problems = fuzz_readers.run(args.readers, args.seed)
    summary["readers"] = readers
    summary["wall_s"] = time.perf_counter() - t0
    summary["seed"] = args.seed
    print(table(summary))
    print(fuzz_geometry.table(degenerate))
    print(fuzz_readers.table(readers))
    write_atomic(args.out, json.dumps({"summary": summary, "scenes": rows,
                                       "degenerate": degenerate_rows,
                                       "reader_problems": reader_problems}, indent=1,
                                      default=float) + "\n")
    print(f"wrote {args.out}")
    clean = (summary["exceptions"] == summary["feasible_but_rejected"] ==
             summary["tamper_exceptions"] == summary["tampered_accepted"] ==
             degenerate["false_feasible"] == degenerate["exceptions"] == 0
             and fuzz_readers.clean(readers))
    return 0 if clean else 1


if __name__ == "__main__":
    sys.exit(main())
