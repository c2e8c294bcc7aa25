"""Refinement speed benchmark: CPU time of the refinement program's parts on the planned path.

Per scene: the planning phase runs once (not timed); then, ``--repeat`` times, the refinement
program is built on its path (its world with the swept hulls), Sample-Displacement runs (seed
0) and the displacement polish runs from its result, each timed with ``time.process_time`` (CPU
time of this process, steadier than wall time on a shared machine). Prints the median CPU
seconds of each part and a digest of the sampling's and the polish's displacements and of the
sampling's tried candidates (equal digests: bit-identical results, so two versions of the code
can be compared on the same paths); writes JSON (default benchmarks/out/refinement_speed.json).

    python benchmarks/refinement_speed.py
    python benchmarks/refinement_speed.py --bundled ias_lshape_heavy --repeat 5
"""

import argparse
import hashlib
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from mdmp_drake import scenes
from mdmp_drake.generate import clutter_scene
from mdmp_drake.planning import plan
from mdmp_drake.refinement import RefinementProgram, polish, sample_displacement
from mdmp_drake.result import write_atomic


def _digest(value) -> str:
    """A short digest of displacements or samples (every float's exact bits)."""
    text = json.dumps(value, sort_keys=True, default=lambda v: np.asarray(v).tolist())
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def _cpu(fn, *args, **kwargs):
    t = time.process_time()
    out = fn(*args, **kwargs)
    return out, time.process_time() - t


def run_scene(scene, repeat: int) -> dict:
    """The row of one scene: median CPU seconds of the build, the sampling and the polish."""
    p = plan(scene)
    ref = scene.refinement
    build, sample, pol = [], [], []
    for _ in range(repeat):
        program, t = _cpu(RefinementProgram, scene, p.trajectory)
        build.append(t)
        r, t = _cpu(sample_displacement, program, p.overlaps, delta=ref.delta,
                    samples=ref.samples, max_increments=ref.max_increments, seed=0)
        sample.append(t)
        pr, t = _cpu(polish, program, r.displacements)
        pol.append(t)
    return {"scene": scene.name, "states": len(p.trajectory), "ghost_pieces": sum(
        o.kind == "ghost" for o in program.world.owners.values()),
        "build_s": statistics.median(build), "sample_s": statistics.median(sample),
        "polish_s": statistics.median(pol), "sampling_ok": r.success, "polish_ok": pr.success,
        "sampled": _digest(r.displacements), "tried": _digest(r.samples),
        "polished": _digest(pr.displacements)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bundled", nargs="*", default=["ias_lshape_heavy", "ias_lshape_short",
                                                       "ias"])
    ap.add_argument("--clutter", nargs="*", type=int, default=[])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default="benchmarks/out/refinement_speed.json")
    args = ap.parse_args()
    if args.repeat < 1:
        raise SystemExit(f"--repeat must be 1 or more, got {args.repeat}")
    todo = [scenes.load(n) for n in args.bundled]
    todo += [clutter_scene(n, seed=0) for n in args.clutter]
    header = (f"{'scene':<20}{'pieces':>7}{'build':>7}{'sample':>8}{'polish':>8}"
              f"{'sampled':>14}{'tried':>14}{'polished':>14}")
    print(header)
    print("-" * len(header))
    rows = []
    for scene in todo:
        row = run_scene(scene, args.repeat)
        rows.append(row)
        print(f"{row['scene']:<20}{row['ghost_pieces']:>7}{row['build_s']:>7.2f}"
              f"{row['sample_s']:>8.2f}{row['polish_s']:>8.2f}{row['sampled']:>14}"
              f"{row['tried']:>14}{row['polished']:>14}", flush=True)
    meta = {"python": platform.python_version(), "machine": platform.machine(),
            "repeat": args.repeat, "load": Path("/proc/loadavg").read_text().split()[:3]
            if Path("/proc/loadavg").exists() else None}
    write_atomic(Path(args.out), json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
