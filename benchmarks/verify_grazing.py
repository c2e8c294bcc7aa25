"""The verifier's work on an adversarial path: back and forth along a rail of boxes at touching
distance, so that every gap of the walk is bisected down to the touching gap.

    python benchmarks/verify_grazing.py --passes 100 --states-per-pass 5
    python benchmarks/verify_grazing.py --verifier-file OLD_VERIFY.py   # another verify.py

The rail is ``--boxes`` fixed squares of side ``--side`` (m) in a row along x; the robot, a disc
of radius ``--side`` (``--robot box``: a square of side twice that; ``--robot turning``: the disc
and a small disc off its centre, the heading turned by 1 mrad at every other state, which the
exact swept certificate does not cover), moves along the rail's top at distance 0,
``--passes`` times from one end to the other, each pass in ``--states-per-pass`` equal segments
(the result file's size grows with the states). Prints the size of the result's JSON, the CPU
seconds of one ``verify``, the poses it checked, its verdict and violation kinds, and writes
JSON (default benchmarks/out/verify_grazing.json).
"""

import argparse
import importlib
import importlib.util
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

from mdmp_drake.result import Result, write_atomic
from mdmp_drake.scene import Box, Disc, Obstacle, Robot, Scene, Weights

DEFAULT_OUT = Path(__file__).parent / "out" / "verify_grazing.json"


def rail_scene(boxes: int, side: float, robot: str = "disc") -> Scene:
    """A rail of ``boxes`` fixed squares of side ``side`` along x, and a disc robot of radius
    ``side`` (or a square of side 2 ``side``) touching its top at the start (x = 0) and the
    goal (the far end)."""
    length = side * boxes
    y = side / 2 + side
    rail = [Obstacle(name=f"b{i}", mode="fixed", pose=[side * (i + 0.5), 0.0, 0.0],
                     geometry=[Box(size=[side, side])]) for i in range(boxes)]
    shapes = {"disc": [Disc(radius=side)], "box": [Box(size=[2 * side, 2 * side])],
              "turning": [Disc(radius=side), Disc(radius=side / 5, offset=[0.0, side / 2, 0.0])]}
    return Scene(name="rail", robot=Robot(model="point", geometry=shapes[robot]),
                 start=[0.0, y, 0.0], goal=[length, y, 0.0],
                 workspace=[-1.0, length + 1.0, -1.0, 2.0 * side + 1.0], obstacles=rail,
                 weights=Weights(M_u=[1.0, 1.0]))


def grazing_path(scene: Scene, passes: int, states_per_pass: int) -> np.ndarray:
    """``passes`` runs between the start and the goal, each in ``states_per_pass`` segments."""
    a, b = np.array(scene.start), np.array(scene.goal)
    out = [a]
    for k in range(passes):
        frm, to = (a, b) if k % 2 == 0 else (b, a)
        out += [frm + (to - frm) * j / states_per_pass for j in range(1, states_per_pass + 1)]
    return np.array(out)


def load_verify(path: str | None):
    if path is None:
        return importlib.import_module("mdmp_drake.verify")
    spec = importlib.util.spec_from_file_location("verify_under_test", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--boxes", type=int, default=200)
    ap.add_argument("--side", type=float, default=0.05)
    ap.add_argument("--passes", type=int, default=100)
    ap.add_argument("--states-per-pass", type=int, default=5)
    ap.add_argument("--robot", choices=("disc", "box", "turning"), default="disc")
    ap.add_argument("--verifier-file", default=None, help="a verify.py to load instead")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = ap.parse_args(argv)
    vmod = load_verify(args.verifier_file)
    scene = rail_scene(args.boxes, args.side, args.robot)
    traj = grazing_path(scene, args.passes, args.states_per_pass)
    if args.robot == "turning":
        traj[1::2, 2] = 1e-3
    size = len(Result(trajectory=traj.tolist(), scene={"name": scene.name,
                                                        "hash": scene.content_hash()}).to_json())
    t = time.process_time()
    check = vmod.verify(scene, traj, {}, goal_tolerance=float("inf"))
    cpu = time.process_time() - t
    row = {"boxes": args.boxes, "robot": args.robot, "passes": args.passes, "states": len(traj),
           "result_bytes": size, "path_m": float(np.abs(np.diff(traj[:, 0])).sum()),
           "cpu_s": cpu, "checks": check.checks, "touching_gaps": check.touching_gaps,
           "feasible": check.feasible,
           "violations": sorted({v.kind for v in check.violations}),
           "verifier": args.verifier_file or "mdmp_drake.verify",
           "python": sys.version.split()[0], "machine": platform.machine()}
    print(f"{row['states']} states ({size / 1000:.1f} KB), {row['path_m']:.0f} m of path: "
          f"{cpu:.2f} s CPU, {check.checks} poses, {check.touching_gaps} touching gaps, "
          f"feasible {check.feasible} {row['violations']}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(args.out, json.dumps(row, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
