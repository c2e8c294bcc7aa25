"""The verifier against degenerate geometry, checked independently with shapely.

    python benchmarks/fuzz_geometry.py --count 300 --seed 0

Each case comes from ``mdmp_drake.fuzz_scenes.degenerate_cases``: a wall with an extra vertex next
to a corner, a robot polygon with one, or a scene scaled from about 1 um to about 100 m and placed
up to 5 km from the origin; each with a plan that jumps over the wall in one segment, drives
through it, or grazes its face at a small signed distance. The scene goes to the verifier twice:
as built in Python (``verify``) and as a scene file (``load_scene_string``, which may refuse it,
then ``verify``).

The oracle is shapely (GEOS), independent of the verifier's code: the robot and the wall are
exact polygons (a disc robot is its centre and radius), the path is sampled at
ORACLE_SAMPLES_PER_SEGMENT poses a segment plus its middle, and

- "certainly overlapping": at some sampled pose the robot's overlap with the wall (for a disc,
  radius minus the centre's distance to the wall; for a polygon, the intersection eroded by the
  margin is not empty) exceeds the margin: the verifier's stated hidden-overlap bound for the
  scene (``scene_tolerances``: touching tolerance plus half the smallest gap) plus rounding at
  the coordinates' size;
- "certainly clear": every segment's swept area (a disc: the segment's distance to the wall; a
  polygon, which only translates here: the hull of its two end placements) keeps more than the
  margin from the wall.

The table counts refusals, verdicts, and the two errors: "false feasible" (the verifier says
feasible for a certainly overlapping plan; must be 0) and "false infeasible" (not feasible for a
certainly clear one, not counting refusals). Exit code 1 when a false feasible or an exception
occurs.
"""

import argparse
import collections
import itertools
import json
import sys
import time
from pathlib import Path

import numpy as np
import shapely

from mdmp_drake.fuzz_scenes import degenerate_cases
from mdmp_drake.loader import load_scene_string
from mdmp_drake.result import write_atomic
from mdmp_drake.scene import Box, Disc, SceneError
from mdmp_drake.verify import Verifier, scene_tolerances, smallest_feature

DEFAULT_OUT = Path(__file__).parent / "out" / "fuzz_geometry.json"
#: Poses per path segment at which the oracle looks for an overlap (plus each segment's middle,
#: where a jump over the wall is deepest).
ORACLE_SAMPLES_PER_SEGMENT = 400
#: Relative rounding slack of the oracle's margin (times the largest coordinate).
ROUNDING_RTOL = 1e-12


def _rotated(v: np.ndarray, theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return v @ np.array([[c, s], [-s, c]])


def _shape_polygon(shape, pose) -> shapely.Polygon:
    """A Box or Polygon shape of a body at pose (x, y, theta) as an exact shapely polygon."""
    x, y, th = shape.offset
    if isinstance(shape, Box):
        a, b = shape.size[0] / 2, shape.size[1] / 2
        local = np.array([[-a, -b], [a, -b], [a, b], [-a, b]])
    else:
        local = np.asarray(shape.vertices, float)
    body = _rotated(local, th) + np.array([x, y])
    return shapely.Polygon(_rotated(body, pose[2]) + np.asarray(pose[:2]))


def oracle(scene, trajectory) -> dict:
    """shapely's view of the plan: overlap depth seen, clear or not, and the margin used."""
    traj = np.asarray(trajectory, float)
    touch, min_gap = scene_tolerances(scene, 0.005)
    scale = float(np.abs(np.asarray(scene.workspace)).max())
    margin = touch + min_gap / 2 + ROUNDING_RTOL * scale
    ob = scene.obstacles[0]
    wall = _shape_polygon(ob.geometry[0], np.asarray(ob.pose, float))
    robot = scene.robot.geometry[0]
    overlap, clear = -np.inf, True
    pairs = list(itertools.pairwise(traj)) or [(traj[0], traj[0])]
    for a, b in pairs:
        poses = np.vstack([a + (b - a) * np.linspace(0, 1, ORACLE_SAMPLES_PER_SEGMENT)[:, None],
                           (a + b) / 2])
        if isinstance(robot, Disc):
            dist = shapely.distance(shapely.points(poses[:, :2]), wall)
            inside = shapely.contains_xy(wall, poses[:, 0], poses[:, 1])
            depth = np.where(inside, robot.radius + margin * 2, robot.radius - dist)
            overlap = max(overlap, float(depth.max()))
            seg = shapely.LineString([a[:2], b[:2]]) if np.any(a != b) else shapely.Point(a[:2])
            clear &= shapely.distance(seg, wall) > robot.radius + margin
        else:
            for p in poses:
                inter = _shape_polygon(robot, p).intersection(wall)
                if not inter.is_empty and not inter.buffer(-margin).is_empty:
                    overlap = max(overlap, 2 * margin)
            hull = shapely.union(_shape_polygon(robot, a), _shape_polygon(robot, b)).convex_hull
            clear &= hull.distance(wall) > margin
    return {"overlap": overlap > margin, "clear": bool(clear), "margin": margin}


def _verdict(scene, traj) -> tuple[str, list[str]]:
    check = Verifier(scene).verify(traj, {})
    kinds = sorted({v.kind for v in check.violations})
    return ("feasible" if check.feasible else "infeasible"), kinds


def run_case(i: int, case) -> dict:
    row = {"index": i, "kind": case.kind, "plan": case.plan, "detail": case.detail,
           "problem": None}
    truth = oracle(case.scene, case.trajectory)
    row.update(truth)
    try:
        row["python"], row["python_violations"] = _verdict(case.scene, case.trajectory)
        try:
            loaded = load_scene_string(case.scene.to_yaml(), source=f"degenerate[{i}]")
        except SceneError as e:
            row["file"], row["refusal"] = "refused", str(e)
        else:
            row["file"], row["file_violations"] = _verdict(loaded, case.trajectory)
    except Exception as e:  # counted; must not happen
        row["problem"] = f"exception: {type(e).__name__}: {e}"
        return row
    verdicts = [row["python"], row["file"]]
    if truth["overlap"] and "feasible" in verdicts:
        row["problem"] = "false feasible"
    elif truth["clear"] and row["file"] == "infeasible":
        row["false_infeasible"] = True
    row["feature"] = smallest_feature(case.scene)
    return row


def summarize(rows: list[dict]) -> dict:
    by = collections.Counter
    return {
        "cases": len(rows),
        "kinds": dict(by(r["kind"] for r in rows)),
        "plans": dict(by(r["plan"] for r in rows)),
        "certainly_overlapping": sum(r["overlap"] for r in rows),
        "certainly_clear": sum(r["clear"] for r in rows),
        "file_refused": sum(r.get("file") == "refused" for r in rows),
        "file_feasible": sum(r.get("file") == "feasible" for r in rows),
        "file_infeasible": sum(r.get("file") == "infeasible" for r in rows),
        "python_feasible": sum(r.get("python") == "feasible" for r in rows),
        "python_bad_input": sum("bad_input" in r.get("python_violations", []) for r in rows),
        "false_feasible": sum(r["problem"] == "false feasible" for r in rows),
        "false_infeasible": sum(bool(r.get("false_infeasible")) for r in rows),
        "exceptions": sum(str(r["problem"]).startswith("exception") for r in rows),
    }


def table(summary: dict) -> str:
    rows = [
        ("cases", summary["cases"]),
        ("  certainly overlapping (shapely)", summary["certainly_overlapping"]),
        ("  certainly clear (shapely)", summary["certainly_clear"]),
        ("scene file refused by the loader", summary["file_refused"]),
        ("scene file loaded: feasible", summary["file_feasible"]),
        ("scene file loaded: not feasible", summary["file_infeasible"]),
        ("built in Python: feasible", summary["python_feasible"]),
        ("built in Python: bad_input", summary["python_bad_input"]),
        ("false feasible (must be 0)", summary["false_feasible"]),
        ("false infeasible (clear, loaded, not feasible)", summary["false_infeasible"]),
        ("exceptions (must be 0)", summary["exceptions"]),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v:>6}" for k, v in rows)


def run(count: int, seed: int) -> tuple[dict, list[dict]]:
    rows = [run_case(i, c) for i, c in enumerate(degenerate_cases(count, seed))]
    return summarize(rows), rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    summary, rows = run(args.count, args.seed)
    summary["wall_s"] = time.perf_counter() - t0
    print(table(summary))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(args.out, json.dumps({"summary": summary, "cases": rows}, indent=1,
                                      default=float) + "\n")
    print(f"wrote {args.out}")
    return 1 if summary["false_feasible"] or summary["exceptions"] else 0


if __name__ == "__main__":
    sys.exit(main())
