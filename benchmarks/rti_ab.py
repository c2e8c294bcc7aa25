"""Paired timing of the rti planning phase: this checkout against another one's rti step.

The rti step (``mdmp_drake/rti.py``) and the overlap penalty (``mdmp_drake/overlap.py``) of the
checkout at ``--baseline`` are loaded as separate modules, and the planning phase of each scene
runs alternately with theirs and with this checkout's, in one process: both see the same load,
so their ratio holds on a busy machine where separate runs' times do not. Per scene: the median
over runs of the median step CPU time (this thread's, of the step's attempt ladder), the
planning CPU time (without building the program), their paired ratios (this / baseline), and
whether every run made the same plan (a digest of the executed states). The baseline's rti
module imports this checkout's ``RobotPairs`` (its fixed-geometry rows, in scenes with fixed
obstacles or walls near the path).

    python benchmarks/rti_ab.py --baseline ../main --runs 6 --scenes ias clutter35
"""

import argparse
import hashlib
import importlib.util
import json
import time
from pathlib import Path

import numpy as np

from mdmp_drake import planning, scenes
from mdmp_drake.generate import clutter_scene
from mdmp_drake.planning import PlanningOptions, RecedingHorizonProgram, plan
from mdmp_drake.result import write_atomic

OPTIONS = PlanningOptions(solver="rti")


def _module(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _program(scene, baseline):
    """A program planned with this checkout's step, or (``baseline``: its overlap and rti
    modules) with the baseline's step and overlap penalty on the same overlap world."""
    rhp = RecedingHorizonProgram(scene, options=OPTIONS)
    if baseline is not None:
        overlap, rti = baseline
        rhp.overlap = overlap.OverlapPenalty(scene, rhp.overlap.world,
                                             local=rhp.overlap.robot_pairs.local)
        rhp._rti = rti.RtiSolver(rhp, OPTIONS.rti)
    return rhp


def _run(scene, baseline, steps: list) -> tuple[float, float, str]:
    rhp = _program(scene, baseline)
    steps.clear()
    c = time.thread_time()
    p = plan(scene, options=OPTIONS, program=rhp)
    cpu = time.thread_time() - c
    digest = hashlib.sha1(np.ascontiguousarray(p.trajectory, float).tobytes()).hexdigest()
    return float(np.median(steps)), cpu, digest


def compare(scene, baseline, runs: int) -> dict:
    """Alternate baseline and this checkout (ABBA...) ``runs`` times each."""
    steps: list[float] = []
    solve_step = planning.solve_step

    def timed(*args, **kwargs):
        c = time.thread_time()
        try:
            return solve_step(*args, **kwargs)
        finally:
            steps.append((time.thread_time() - c) * 1e3)

    planning.solve_step = timed
    out = {"base": [], "this": []}
    try:
        for i in range(runs):
            for side in (("base", "this") if i % 2 == 0 else ("this", "base")):
                out[side].append(_run(scene, baseline if side == "base" else None, steps))
    finally:
        planning.solve_step = solve_step
    b, t = np.array([r[:2] for r in out["base"]]), np.array([r[:2] for r in out["this"]])
    return {"scene": scene.name, "runs": runs,
            "step_cpu_ms_base": float(np.median(b[:, 0])),
            "step_cpu_ms": float(np.median(t[:, 0])),
            "step_ratio": float(np.median(t[:, 0] / b[:, 0])),
            "plan_cpu_s_base": float(np.median(b[:, 1])), "plan_cpu_s": float(np.median(t[:, 1])),
            "plan_ratio": float(np.median(t[:, 1] / b[:, 1])),
            "same_plan": len({r[2] for r in out["base"] + out["this"]}) == 1}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", required=True, help="the other checkout's root directory")
    ap.add_argument("--scenes", nargs="*", default=None,
                    help="bundled scenes or clutterN (default: every bundled scene, clutter35)")
    ap.add_argument("--runs", type=int, default=6, help="runs of each side per scene")
    ap.add_argument("--out", default="benchmarks/out/rti_ab.json")
    args = ap.parse_args()
    root = Path(args.baseline) / "mdmp_drake"
    baseline = (_module("baseline_overlap", root / "overlap.py"),
                _module("baseline_rti", root / "rti.py"))
    names = args.scenes if args.scenes is not None else [*scenes.names(), "clutter35"]
    print(f"{'scene':<20}{'step cpu ms base / this':>26}{'ratio':>7}"
          f"{'plan cpu s base / this':>25}{'ratio':>7}  same plan")
    rows = []
    for name in names:
        scene = (clutter_scene(int(name[7:]), seed=0) if name.startswith("clutter")
                 else scenes.load(name))
        row = compare(scene, baseline, args.runs)
        rows.append(row)
        print(f"{name:<20}{row['step_cpu_ms_base']:>14.2f} / {row['step_cpu_ms']:<8.2f}"
              f"{row['step_ratio']:>7.2f}{row['plan_cpu_s_base']:>14.3f} / "
              f"{row['plan_cpu_s']:<7.3f}{row['plan_ratio']:>7.2f}  "
              f"{'yes' if row['same_plan'] else 'NO'}", flush=True)
    write_atomic(Path(args.out), json.dumps({"baseline": args.baseline, "rows": rows},
                                            indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
