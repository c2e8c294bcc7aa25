"""Import every namosim scenario of a folder and solve each imported scene; tabulate the outcomes.

    python benchmarks/namosim_set.py SCENARIOS_DIR --out benchmarks/out/namosim_set.json

Each SVG goes through ``mdmp import namosim`` (exit 0: a scene that loads; 2: refused with a
one-line reason), then ``mdmp solve`` (exit 0: a plan the independent verifier accepts; 1: none),
each in its own process under a wall-clock limit (``--import-timeout``, ``--solve-timeout``),
so that the table also shows what does not finish. The JSON holds one row per file.
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MDMP = [sys.executable, "-m", "mdmp_drake.cli"]


def _run(argv: list[str], timeout: float) -> tuple[int | None, float, str]:
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None, time.perf_counter() - t0, f"timed out after {timeout:g} s"
    tail = (proc.stderr.strip().splitlines() or proc.stdout.strip().splitlines() or [""])[-1]
    return proc.returncode, time.perf_counter() - t0, tail


def run_one(svg: Path, work: Path, import_timeout: float, solve_timeout: float) -> dict:
    scene = work / f"{svg.stem}.yaml"
    rc, t_import, why = _run([*MDMP, "import", "namosim", str(svg), "--out", str(scene)],
                             import_timeout)
    row = {"map": svg.stem, "import_rc": rc, "import_s": round(t_import, 2), "import_why": why,
           "solve_rc": None, "solve_s": None, "solve_why": ""}
    if rc != 0:
        return row
    rc, t_solve, why = _run([*MDMP, "solve", str(scene), "--out", str(work / svg.stem),
                             "--no-html", "--no-png"], solve_timeout)
    row.update(solve_rc=rc, solve_s=round(t_solve, 2), solve_why=why)
    return row


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("folder", type=Path)
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "out" / "namosim_set.json")
    p.add_argument("--import-timeout", type=float, default=60.0)
    p.add_argument("--solve-timeout", type=float, default=120.0)
    args = p.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for svg in sorted(args.folder.glob("*.svg")):
            row = run_one(svg, Path(tmp), args.import_timeout, args.solve_timeout)
            rows.append(row)
            print(json.dumps(row), flush=True)
    imported = sum(r["import_rc"] == 0 for r in rows)
    feasible = sum(r["solve_rc"] == 0 for r in rows)
    print(f"{len(rows)} maps: {imported} imported, {feasible} solved feasible (verified)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"rows": rows, "imported": imported, "feasible": feasible},
                                   indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
