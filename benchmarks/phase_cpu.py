"""Per-phase CPU benchmark: where one whole solve spends its CPU time, step by step.

Each scene is solved (seed 0) ``--repeat`` times in this process, with the pipeline's steps
(``mdmp_drake.pipeline``: plan, refine, polish, polish_more, polish_jointly, on_joint_path,
more_joint_starts, snap, _finish, _new_run) and the verifier's checks wrapped by a timer of
``time.process_time`` (CPU time of this process, steadier than wall time on a shared machine).
Each step's time is exclusive: a verifier check inside a polish counts as "verify", not as the
polish's; "other" is snap, _finish and _new_run. "rest" is the solve's CPU less every step's:
what it pays between them. A digest of the result (its trajectory, controls and every
obstacle's displacement, exact bits) says whether two versions of the code gave the same plan.
Prints the median per scene and writes JSON (default benchmarks/out/phase_cpu.json).

    python benchmarks/phase_cpu.py --bundled ias ias_lshape_short --clutter 35 --repeat 3
    PYTHONPATH=<a checkout of main> python <that checkout>/benchmarks/phase_cpu.py ...  # before
"""

import argparse
import functools
import hashlib
import importlib
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np
from bench_scenes import load

from mdmp_drake import pipeline
from mdmp_drake.result import write_atomic

#: Pipeline steps timed, by the name of the column they are added to.
STEPS = {"plan": "plan", "refine": "refine", "polish_displacements": "polish",
         "polish_more": "polish", "polish_jointly": "joint", "more_joint_starts": "joint",
         "on_joint_path": "on_joint_path", "snap": "snap", "_finish": "finish",
         "_new_run": "new_run"}
#: Columns of the table: "other" is snap, _finish and _new_run (the Result, the scene's hash).
COLUMNS = ["plan", "refine", "polish", "on_joint_path", "joint", "verify", "other", "rest"]


class Timers:
    """Exclusive CPU seconds per label of the functions wrapped by ``wrap``."""

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self._inner: list[float] = []

    def wrap(self, owner, name: str, label: str) -> None:
        fn = getattr(owner, name)

        @functools.wraps(fn)
        def timed(*args, **kwargs):
            t = time.process_time()
            self._inner.append(0.0)
            try:
                return fn(*args, **kwargs)
            finally:
                spent = time.process_time() - t
                inner = self._inner.pop()
                self.seconds[label] = self.seconds.get(label, 0.0) + spent - inner
                if self._inner:
                    self._inner[-1] += spent

        setattr(owner, name, timed)


def digest(result) -> str:
    """A short digest of a Result's trajectory, controls and displacements (exact bits)."""
    h = hashlib.sha256()
    for a in (result.trajectory, result.controls):
        h.update(np.asarray(a, float).tobytes())
    for ob in result.obstacles:
        h.update(np.asarray(ob.displacement, float).tobytes())
    return h.hexdigest()[:12]


def run_scene(name: str, repeat: int, timers: Timers) -> dict:
    """The row of one scene: median CPU seconds of the solve and of each column."""
    runs = []
    for _ in range(repeat):
        scene = load(name)
        timers.seconds.clear()
        t = time.process_time()
        r = pipeline.solve(scene, seed=0)
        cpu = time.process_time() - t
        cols = {c: 0.0 for c in COLUMNS}
        for label, s in timers.seconds.items():
            cols[label if label in cols else "other"] += s
        cols["rest"] = cpu - sum(timers.seconds.values())
        runs.append({"cpu_s": cpu, **cols, "status": r.status, "sum_d": r.sum_d,
                     "digest": digest(r)})
    return {"scene": name, "runs": runs, "digests": sorted({x["digest"] for x in runs}),
            **{k: statistics.median(x[k] for x in runs) for k in ["cpu_s", *COLUMNS]},
            "status": runs[-1]["status"], "sum_d": runs[-1]["sum_d"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bundled", nargs="*", default=["ias", "ias_lshape_short"])
    ap.add_argument("--clutter", nargs="*", type=int, default=[35])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--out", default="benchmarks/out/phase_cpu.json")
    args = ap.parse_args()
    if args.repeat < 1:
        ap.error("--repeat must be 1 or more")
    timers = Timers()
    for name, label in STEPS.items():
        timers.wrap(pipeline, name, label)
    verifier = importlib.import_module("mdmp_drake.verify").Verifier
    timers.wrap(verifier, "verify", "verify")
    names = list(args.bundled) + [f"clutter{n}" for n in args.clutter]
    print(f"{'scene':<20} {'status':>9} {'sum d':>8} {'cpu':>7} "
          + " ".join(f"{c[:9]:>9}" for c in COLUMNS) + "  digest")
    rows = []
    for name in names:
        row = run_scene(name, args.repeat, timers)
        rows.append(row)
        print(f"{name:<20} {row['status']:>9} {row['sum_d']:8.3f} {row['cpu_s']:7.2f} "
              + " ".join(f"{row[c]:9.3f}" for c in COLUMNS) + "  " + ",".join(row["digests"]),
              flush=True)
    meta = {"python": platform.python_version(), "machine": platform.machine(),
            "repeat": args.repeat, "load_average": Path("/proc/loadavg").read_text().split()[:3]
            if Path("/proc/loadavg").exists() else None}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out, json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
