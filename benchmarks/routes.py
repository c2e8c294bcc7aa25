"""Route distribution benchmark: the holonomic NLP from random routes, per route setting.

Per scene, seed and setting (s range and spread of ``global_joint.random_route``'s weights,
"LOW,HIGH,SPREAD"), the holonomic NLP of ``mdmp_drake.global_joint`` is solved from the first
``--routes`` random-route starts (start indices k not a multiple of ``ROUTE_EVERY``, from 1;
``HolonomicProgram.start_guess(k, seed)`` with no guide lines, so every one of them follows a
random route), in worker processes. Prints the best sum d, the three best starts and how many
ended clear, and writes JSON (default benchmarks/out/routes.json). Only the NLP runs: no
pipeline, no verifier (``benchmarks/quality.py --global-starts`` runs the whole solve).

    python benchmarks/routes.py --scenes ias --seeds 0 1 --routes 24
    python benchmarks/routes.py --scenes clutter35 --seeds 0 1 --routes 12 \\
        --settings 2,16,0.7 0.5,128,2.0
"""

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
from bench_scenes import load

from mdmp_drake import global_joint
from mdmp_drake.planning import robot_system
from mdmp_drake.result import write_atomic

#: Settings compared by default: the earlier one, a middle one and the current default.
SETTINGS = ["2,16,0.7", "1,64,1.5", "0.5,128,2.0"]


def parse_setting(text: str) -> tuple[tuple[float, float], float]:
    low, high, spread = (float(v) for v in text.split(","))
    if not (0 < low <= high and spread >= 0):
        raise ValueError(f"a setting is LOW,HIGH,SPREAD with 0 < LOW <= HIGH, SPREAD >= 0: "
                         f"{text!r}")
    return (low, high), spread


def run(name: str, seed: int, routes: int, setting: str, workers: int) -> dict:
    scale, spread = parse_setting(setting)
    scene = load(name)
    hp = global_joint.HolonomicProgram(scene, robot_system(scene))
    ks = [k for k in range(1, global_joint.ROUTE_EVERY * routes)
          if k % global_joint.ROUTE_EVERY][:routes]
    # Start k's route as ``start_guess`` draws it (``default_rng((seed, k, 1))``), with this
    # setting's weights, handed to it as start k's line.
    lines = [None] * (max(ks) + 1)
    for k in ks:
        lines[k] = global_joint.random_route(scene, np.random.default_rng((seed, k, 1)),
                                             scale=scale, spread=spread)
    guesses = [hp.start_guess(k, seed, lines) for k in ks]
    t = time.perf_counter()
    results = global_joint.solve_starts(hp, guesses, [f"k{k}" for k in ks], workers)
    clear = sorted((h.sum_d, h.label) for h in results if h.feasible)
    return {"scene": name, "seed": seed, "setting": setting, "routes": routes,
            "best": clear[0][0] if clear else None, "top": clear[:3], "clear": len(clear),
            "wall_s": time.perf_counter() - t}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="*", default=["ias", "clutter35"])
    ap.add_argument("--seeds", nargs="*", type=int, default=[0, 1])
    ap.add_argument("--routes", type=int, default=24)
    ap.add_argument("--settings", nargs="*", default=SETTINGS)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="benchmarks/out/routes.json")
    args = ap.parse_args()
    for s in args.settings:
        parse_setting(s)
    rows = []
    print(f"{'scene':<12} {'seed':>4} {'setting':<14} {'best':>7} {'clear':>7} "
          f"{'wall s':>7}  three best")
    for name in args.scenes:
        for seed in args.seeds:
            for setting in args.settings:
                row = run(name, seed, args.routes, setting, args.workers)
                rows.append(row)
                best = "-" if row["best"] is None else f"{row['best']:.4f}"
                top = ", ".join(f"{d:.4f} ({label})" for d, label in row["top"])
                print(f"{name:<12} {seed:>4} {setting:<14} {best:>7} "
                      f"{row['clear']:>3}/{args.routes:<3} {row['wall_s']:7.1f}  {top}",
                      flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out, json.dumps({"machine": platform.processor() or platform.machine(),
                                  "rows": rows}, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
