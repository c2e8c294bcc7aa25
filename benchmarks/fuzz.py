"""Fuzz the solver with random valid scenes and tabulate the outcomes.

    python benchmarks/fuzz.py --count 300 --seed 0 --out benchmarks/out/fuzz.json

Every scene comes from ``fuzz_scenes.random_scenes`` (the generator the robustness tests use
through Hypothesis). For each one: load it, ``solve`` it, and check the outcome independently:
``solve`` must not raise, the status must be feasible, infeasible or failed, a plan that is not
feasible must say why, and a feasible plan must pass ``verify`` on its own. The table counts the
statuses, the exceptions and the feasible plans the verifier rejects (both must be 0), and gives
the median and largest solve time. The JSON holds the summary and one row per scene (with the
scene text of every problem case, so that it can be replayed).

Exit code: 0 when there was no exception and no rejected "feasible", 1 otherwise.
"""

import argparse
import collections
import json
import statistics
import sys
import time
import traceback
from pathlib import Path

from fuzz_scenes import random_scenes

from mdmp_drake.loader import load_scene_string
from mdmp_drake.result import STATUSES, write_atomic
from mdmp_drake.scene import SceneError
from mdmp_drake.solve import solve
from mdmp_drake.verify import verify

DEFAULT_OUT = Path(__file__).parent / "out" / "fuzz.json"


def run_one(index: int, fz, seed: int) -> dict:
    row = {"index": index, "layout": fz.layout, "obstacles": fz.obstacles, "modes": fz.modes,
           "features": fz.features, "status": None, "problem": None, "message": "",
           "solve_s": None}
    try:
        scene = load_scene_string(fz.text, source=f"fuzz[{index}]")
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
    row["message"] = result.message
    row["planning"] = result.steps[-1]["status"] if result.steps else None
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
    return row


def summarize(rows: list[dict]) -> dict:
    counts = collections.Counter(r["status"] for r in rows)
    problems = collections.Counter(r["problem"] for r in rows if r["problem"])
    times = [r["solve_s"] for r in rows if r["solve_s"] is not None]
    return {
        "scenes": len(rows),
        "status": dict(sorted(counts.items())),
        "exceptions": problems.get("exception", 0) + problems.get("exception in verify", 0),
        "feasible_but_rejected": problems.get("feasible but rejected", 0),
        "problems": dict(sorted(problems.items())),
        "median_solve_s": statistics.median(times) if times else 0.0,
        "max_solve_s": max(times) if times else 0.0,
        "total_solve_s": sum(times),
    }


def table(summary: dict) -> str:
    rows = [(f"status {k}", str(v)) for k, v in summary["status"].items()]
    rows += [
        ("exceptions (must be 0)", str(summary["exceptions"])),
        ("feasible but rejected (must be 0)", str(summary["feasible_but_rejected"])),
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
    p.add_argument("--quiet", action="store_true", help="no line per scene")
    args = p.parse_args(argv)
    if args.count < 0:
        p.error("--count must be >= 0")

    rows = []
    t0 = time.perf_counter()
    for i, fz in enumerate(random_scenes(args.count, args.seed)):
        row = run_one(i, fz, args.seed)
        rows.append(row)
        if not args.quiet:
            t = f"{row['solve_s']:6.2f} s" if row["solve_s"] is not None else "      -"
            flag = f"  PROBLEM: {row['problem']}" if row["problem"] else ""
            print(f"[{i + 1:4d}/{args.count}] {row['status']:<10} {t}  {fz.layout:<15} "
                  f"{fz.obstacles} obstacles{flag}", flush=True)
    summary = summarize(rows)
    summary["wall_s"] = time.perf_counter() - t0
    summary["seed"] = args.seed
    print(table(summary))
    write_atomic(args.out, json.dumps({"summary": summary, "scenes": rows}, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0 if summary["exceptions"] == 0 and summary["feasible_but_rejected"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
