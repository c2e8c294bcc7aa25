"""SceneGraph build cost: the time to register one more proximity geometry as a world grows.

Every World of the project (the planning, refinement, joint-polish and verifier plants) is built
by ``MultibodyPlant.RegisterCollisionGeometry`` one shape at a time. This measures, on a bare
plant, the mean wall time of that call per block of registrations, anchored to the world body
with the proximity role: boxes, and octagonal ``Convex`` prisms like the swept hull pieces of the
refinement's world for the L-shaped robot; and, for comparison, boxes registered to SceneGraph
with no role. So the cost of a world with n geometries can be read off: a registration
costs more the more geometries the plant already holds. Prints a table and writes JSON (default
benchmarks/out/scene_graph_build.json).

    python benchmarks/scene_graph_build.py --count 1500 --block 250
"""

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
from pydrake.geometry import Box, Convex, GeometryInstance, ProximityProperties, SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from mdmp_drake.result import write_atomic

#: An octagonal prism's vertices (3 x 16), the size of a swept hull piece of the L-shaped robot.
_OCTAGON = np.array([[0.2 * np.cos(a), 0.2 * np.sin(a)] for a in np.arange(8) * np.pi / 4])
_PRISM = np.vstack([np.hstack([_OCTAGON, np.full((8, 1), z)]) for z in (-0.25, 0.25)]).T


def _proximity(count: int, make) -> np.ndarray:
    """Seconds of each RegisterCollisionGeometry call of ``make(i)`` on one plant (world body,
    proximity role)."""
    plant, _ = AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.0)
    out = np.empty(count)
    for i in range(count):
        shape = make(i)
        t = time.perf_counter()
        plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform([float(i), 0.0, 0.0]),
                                        shape, f"g{i}", ProximityProperties())
        out[i] = time.perf_counter() - t
    return out


def _no_role(count: int) -> np.ndarray:
    """Seconds of each anchored registration on a bare SceneGraph, no role assigned."""
    sg = SceneGraph()
    source = sg.RegisterSource("bench")
    out = np.empty(count)
    for i in range(count):
        t = time.perf_counter()
        sg.RegisterAnchoredGeometry(source, GeometryInstance(
            RigidTransform([float(i), 0.0, 0.0]), Box(0.3, 0.2, 0.5), f"g{i}"))
        out[i] = time.perf_counter() - t
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=1500)
    ap.add_argument("--block", type=int, default=250)
    ap.add_argument("--out", default="benchmarks/out/scene_graph_build.json")
    args = ap.parse_args()
    kinds = {"box": _proximity(args.count, lambda i: Box(0.3, 0.2, 0.5)),
             "convex": _proximity(args.count, lambda i: Convex(_PRISM, f"c{i}")),
             "box no role": _no_role(args.count)}
    print(f"{'geometries held':>16}" + "".join(f"{k + ' ms':>16}" for k in kinds))
    rows = []
    for a in range(0, args.count, args.block):
        b = min(a + args.block, args.count)
        row = {"from": a, "to": b, **{k: float(v[a:b].mean() * 1e3) for k, v in kinds.items()}}
        rows.append(row)
        print(f"{f'{a}-{b}':>16}" + "".join(f"{row[k]:>16.3f}" for k in kinds))
    totals = {k: float(v.sum()) for k, v in kinds.items()}
    print("total s: " + ", ".join(f"{k} {v:.2f}" for k, v in totals.items()))
    meta = {"python": platform.python_version(), "machine": platform.machine(),
            "count": args.count, "block": args.block}
    write_atomic(Path(args.out), json.dumps({"meta": meta, "rows": rows, "total_s": totals},
                                            indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
