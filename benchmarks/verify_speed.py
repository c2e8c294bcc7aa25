"""Verifier speed: the 6.4 m weaving path of a 0.2 m disc through 35 obstacles
(``mdmp_drake.generate.weave_case``), which must verify in well under TIME_BUDGET_S.

Prints min / median / max over the runs and writes JSON (default
benchmarks/out/verify_speed.json); exit code 1 when the median exceeds the budget.

    python benchmarks/verify_speed.py --runs 5
"""

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

from mdmp_drake.generate import weave_case
from mdmp_drake.result import write_atomic
from mdmp_drake.verify import verify

#: Target for one verification of the case, in seconds.
TIME_BUDGET_S = 1.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--out", default="benchmarks/out/verify_speed.json")
    args = ap.parse_args()
    scene, path, displacements = weave_case()
    times, feasible = [], True
    for _ in range(max(1, args.runs)):
        tic = time.perf_counter()
        result = verify(scene, path, displacements)
        times.append(time.perf_counter() - tic)
        feasible &= bool(result.feasible)
    row = {"case": "weave_35", "runs": len(times), "min_s": min(times),
           "median_s": statistics.median(times), "max_s": max(times), "feasible": feasible,
           "budget_s": TIME_BUDGET_S}
    print(f"{'case':<10}{'runs':>6}{'min s':>8}{'median s':>10}{'max s':>8}{'feasible':>10}")
    print(f"{row['case']:<10}{row['runs']:>6}{row['min_s']:>8.3f}{row['median_s']:>10.3f}"
          f"{row['max_s']:>8.3f}{feasible!s:>10}")
    meta = {"python": platform.python_version(), "machine": platform.machine()}
    write_atomic(Path(args.out), json.dumps({"meta": meta, "rows": [row]}, indent=1) + "\n")
    return 0 if feasible and row["median_s"] < TIME_BUDGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
