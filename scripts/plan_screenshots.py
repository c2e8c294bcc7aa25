"""Regenerate the plan views shown in the README: ``docs/plan_ias.png`` and
``docs/plan_rotate_bar.png`` (each scene solved with seed 0, then drawn as ``mdmp solve`` draws
its plan.png).

    .venv/bin/python scripts/plan_screenshots.py [--out docs] [SCENE ...]   # from the root
"""

import argparse
import sys
from pathlib import Path

from mdmp_drake import scenes, solve
from mdmp_drake.visualization.figures import plot_plan, save_figure

#: The scenes drawn by default: the default crossing (many moved obstacles, numbered with a key)
#: and a turned bar (its pivot and angle).
SCENES = ("ias", "rotate_bar")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", default=list(SCENES), help="bundled scene names")
    parser.add_argument("--out", default="docs",
                        help="folder for plan_<scene>.png (default: docs, from the repository's "
                             "root)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in args.scenes:
        scene = scenes.load(name)
        result = solve(scene, seed=0)
        path = save_figure(plot_plan(scene, result), out / f"plan_{name}.png")
        print(f"{path}: {result.status}, sum d {result.sum_d:.4f}, moved {result.moved}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
