"""The polish from other starts and the fewest-moved objective (``mdmp_drake.multistart``).

Per case: the solve without the other starts (``OVERSHOOT_RATIO`` set to infinity, so the trigger
never fires; the rescue of a capped sampling is off with it) and with them, or with each
objective; sum y, sum d after the sampling, after the polishes and final, obstacles moved, the
verifier's verdict and the time. Prints a table and writes JSON (default
benchmarks/out/multistart.json).

    python benchmarks/multistart.py
    python benchmarks/multistart.py --cases overshoot ias_dct_few
"""

import argparse
import dataclasses as dc
import json
import math
import platform
import time
from pathlib import Path

from mdmp_drake import multistart, scenes
from mdmp_drake.loader import load_scene
from mdmp_drake.pipeline import solve
from mdmp_drake.result import write_atomic

ROOT = Path(__file__).resolve().parents[1]
OVERSHOOT = ROOT / "tests" / "data" / "scenes" / "overshoot.yaml"


def _capped_bar():
    bar = scenes.load("rotate_bar")
    return dc.replace(bar, name="rotate_bar_cap30",
                      refinement=dc.replace(bar.refinement, max_increments=30))


#: Case name -> (scene builder, [(variant label, starts on, objective)]).
CASES = {
    "overshoot": (lambda: load_scene(OVERSHOOT),
                  [("no other starts", False, "displacement"),
                   ("other starts", True, "displacement"), ("objective moved", True, "moved")]),
    "rotate_bar_cap30": (_capped_bar, [("no rescue", False, "displacement"),
                                       ("rescue", True, "displacement")]),
    "ias_dct_few": (lambda: scenes.load("ias_dct_few"),
                    [("objective displacement", True, "displacement"),
                     ("objective moved", True, "moved")]),
    "ias_dct_less": (lambda: scenes.load("ias_dct_less"),
                     [("objective displacement", True, "displacement"),
                      ("objective moved", True, "moved")]),
}


def run(scene, starts: bool, objective: str) -> dict:
    saved = multistart.OVERSHOOT_RATIO, multistart.polished
    if not starts:
        multistart.OVERSHOOT_RATIO = math.inf

        def never(program, label, *args, **kwargs):
            return multistart.Candidate(label, {}, math.inf, 0, False, "switched off")
        multistart.polished = never
    try:
        t0 = time.perf_counter()
        r = solve(scene, objective=objective, rounds=1)
        wall = time.perf_counter() - t0
    finally:
        multistart.OVERSHOOT_RATIO, multistart.polished = saved
    return {"status": r.status, "sum_y": r.sum_y, "sum_d_sampling": r.sum_d_sampling,
            "sum_d_polish": r.sum_d_polish, "sum_d": r.sum_d, "moved": r.moved,
            "moved_1mm": sum(1 for o in r.obstacles if o.d > 1e-3), "feasible": r.feasible,
            "starts": [dc.asdict(s) for s in r.refinement.starts] if r.refinement else [],
            "timings": dc.asdict(r.timings), "wall_s": wall}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES))
    ap.add_argument("--out", default="benchmarks/out/multistart.json")
    args = ap.parse_args()
    header = (f"{'case':<18}{'variant':<24}{'status':<11}{'sum y':>7}{'samp':>8}{'polish':>8}"
              f"{'final':>8}{'moved':>6}{'>1mm':>5}{'pol s':>7}{'joint s':>8}{'time s':>8}")
    print(header)
    print("-" * len(header))
    rows = []
    for name in args.cases:
        build, variants = CASES[name]
        scene = build()
        for label, starts, objective in variants:
            row = {"case": name, "variant": label, **run(scene, starts, objective)}
            rows.append(row)
            print(f"{name:<18}{label:<24}{row['status']:<11}{row['sum_y']:>7.3f}"
                  f"{row['sum_d_sampling']:>8.3f}{row['sum_d_polish']:>8.3f}{row['sum_d']:>8.3f}"
                  f"{row['moved']:>6}{row['moved_1mm']:>5}{row['timings']['polish_s']:>7.2f}"
                  f"{row['timings']['joint_s']:>8.2f}{row['wall_s']:>8.2f}", flush=True)
    meta = {"python": platform.python_version(), "machine": platform.machine(),
            "cpus": __import__("os").cpu_count(), "overshoot_ratio": multistart.OVERSHOOT_RATIO}
    write_atomic(Path(args.out), json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
