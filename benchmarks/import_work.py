"""CPU time of ``mdmp import namosim`` on inputs whose work grows: comb-shaped walls, many
subpaths in one movable, and namosim's own larger maps.

    python benchmarks/import_work.py [--maps SCENARIOS_DIR]

For each case: the convex decomposition alone (``convex_pieces`` over the walls and movables),
then the whole conversion (``convert_file``, which ends with the scene loader's own checks and
the Drake world of its geometric check), in CPU seconds of this process. Prints a Markdown table.
"""

import argparse
import sys
import tempfile
import time
import warnings
from pathlib import Path

import mdmp_drake.importers.namosim as namosim
from mdmp_drake.testing import comb_path

#: A 3 m x 2 m room (cm, y down) with the robot and goal of the tests' map; WALL and CRATE are
#: replaced by each case's path data.
MAP = """<?xml version="1.0" encoding="UTF-8"?>
<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 WIDTH 200">
  <namo_config><agent agent_id="robot_0"><goal goal_id="goal_0"/></agent></namo_config>
  <path id="wall" type="wall" d="WALL"/>
  <path id="crate" type="movable" d="CRATE"/>
  <path id="robot_0" d="M 50,60 L 40,70 L 30,60 L 40,50 Z"/>
  <path id="goal_0" d="M 270,60 L 260,70 L 250,60 L 260,50 Z"/>
</svg>
"""


def squares(n: int) -> str:
    """``n`` squares of 0.5 cm as the subpaths of one path."""
    return " ".join(f"M {x % 280},{100 + 2 * (x // 280)} h 0.5 v 0.5 h -0.5 z" for x in range(n))


def cases(maps: Path | None) -> list[tuple[str, str | Path]]:
    box = "M 140,50 h 20 v 20 h -20 z"
    wall = "M 0,0 H 300 V 10 H 0 Z"
    out: list[tuple[str, str | Path]] = []
    for teeth in (300, 1000):
        out.append((f"comb of {teeth} teeth", MAP.replace("WIDTH", str(20 + 4 * teeth))
                    .replace("WALL", comb_path(teeth)).replace("CRATE", box)))
    for n in (1000, 3000):
        out.append((f"{n} subpaths in one movable", MAP.replace("WIDTH", "300")
                    .replace("WALL", wall).replace("CRATE", squares(n))))
    if maps is not None:
        for name in ("citi_lab_base", "willow_garage_multi_shape", "intersections_base", "rrt"):
            if (maps / f"{name}.svg").exists():
                out.append((name, maps / f"{name}.svg"))
    return out


def measure(name: str, source: str | Path, folder: Path) -> str:
    path = source if isinstance(source, Path) else folder / "case.svg"
    if not isinstance(source, Path):
        path.write_text(source)
    size = path.stat().st_size / 1000
    root = namosim._read_svg(path)
    t0 = time.process_time()
    try:
        height = namosim._viewbox(root, name)[1]
        entries = namosim._paths(root, name)
        pieces = sum(len(namosim.convex_pieces(namosim._geometry(e, height, k, namosim._Budget())))
                     for k, e in entries.items() if e[0].get("type") in ("wall", "movable"))
        t1 = time.process_time()
        namosim.convert_file(path)
    except namosim.NamosimError as e:
        return (f"| {name} | {size:.0f} KB | refused: {str(e).rsplit(': ', 1)[-1]} | "
                f"{time.process_time() - t0:.2f} | |")
    t2 = time.process_time()
    return f"| {name} | {size:.0f} KB | {pieces} | {t1 - t0:.2f} | {t2 - t1:.2f} |"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--maps", type=Path, default=None, help="folder of namosim SVG scenarios")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore")  # scene warnings of the generated maps' overlaps
    print("| case | size | convex pieces | pieces CPU s | convert CPU s |")
    print("|---|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for name, source in cases(args.maps):
            print(measure(name, source, Path(tmp)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
