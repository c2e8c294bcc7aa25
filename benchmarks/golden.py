"""The golden results: status, sum y, sum d (sampling, polish, final) and moved of every bundled
scene and clutter35, solved by default.

    python benchmarks/golden.py                   # print the table, compare with the stored file
    python benchmarks/golden.py --write           # store them in tests/data/golden.json

``tests/test_golden.py`` solves the same scenes and compares with the stored file; a change that
is meant to keep every result (a refactor, a speed-up) must leave it unchanged.
"""

import argparse
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
GOLDEN = HERE.parent / "tests" / "data" / "golden.json"
#: The fields stored per scene.
FIELDS = ("status", "sum_y", "sum_d_sampling", "sum_d_polish", "sum_d", "moved")


def scene_names() -> list[str]:
    """Every bundled scene, then clutter35 (``generate.clutter_scene(35, seed=0)``)."""
    from mdmp_drake import scenes

    return [*scenes.names(), "clutter35"]


def golden_row(name: str) -> dict:
    """Solve one scene by default and return its golden fields."""
    sys.path.insert(0, str(HERE))
    import bench_scenes

    from mdmp_drake import solve

    result = solve(bench_scenes.load(name))
    return {f: getattr(result, f) for f in FIELDS}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="store the results as the golden")
    parser.add_argument("--scenes", help="comma-separated scene names (default: all)")
    args = parser.parse_args(argv)
    names = args.scenes.split(",") if args.scenes else scene_names()
    stored = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}
    rows, same = {}, True
    print(f"{'scene':18} {'status':9} {'sum y':>14} {'sum d':>14} {'moved':>5} {'s':>6}  golden")
    for name in names:
        start = time.perf_counter()
        row = golden_row(name)
        wall = time.perf_counter() - start
        match = stored.get(name) == row
        same &= match
        rows[name] = row
        print(f"{name:18} {row['status']:9} {row['sum_y']:14.10f} {row['sum_d']:14.10f} "
              f"{row['moved']:5d} {wall:6.2f}  {'same' if match else 'DIFFERENT'}", flush=True)
    if args.write:
        GOLDEN.write_text(json.dumps({**stored, **rows}, indent=1) + "\n")
        print(f"wrote {GOLDEN}")
    return 0 if same or args.write else 1


if __name__ == "__main__":
    raise SystemExit(main())
