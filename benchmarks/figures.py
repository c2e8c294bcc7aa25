"""Time of drawing and saving plan.png and overlaps.png (``mdmp_drake.visualization.figures``).

Each scene is solved once (seed 0), then each figure is drawn and saved ``--repeats`` times; the
minimum is printed (s). ``--baseline FILE`` times a second copy of the figures module as well
(for example an older one, ``git show REV:mdmp_drake/visualization/figures.py > old.py``),
interleaved with the current one so that both see the same machine load.

    .venv/bin/python benchmarks/figures.py [SCENE ...] [--repeats 6] [--baseline old.py]
"""

import argparse
import importlib.util
import sys
import tempfile
import time
from pathlib import Path

from mdmp_drake import scenes, solve
from mdmp_drake.visualization import figures

FIGURES = ("plot_plan", "plot_overlaps")


def load_module(path: str):
    spec = importlib.util.spec_from_file_location("baseline_figures", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", default=["ias", "rotate_bar"])
    parser.add_argument("--repeats", type=int, default=6)
    parser.add_argument("--baseline", default=None, help="another copy of figures.py to time")
    args = parser.parse_args(argv)
    modules = {"current": figures}
    if args.baseline:
        modules = {"baseline": load_module(args.baseline), **modules}
    out = Path(tempfile.mkdtemp()) / "figure.png"
    print(f"{'scene':<12} {'figure':<14} " + " ".join(f"{m:>9}" for m in modules))
    for name in args.scenes:
        scene = scenes.load(name)
        result = solve(scene, seed=0)
        best = {(m, f): float("inf") for m in modules for f in FIGURES}
        for _ in range(args.repeats):
            for label, module in modules.items():
                for f in FIGURES:
                    t = time.perf_counter()
                    module.save_figure(getattr(module, f)(scene, result), out)
                    best[label, f] = min(best[label, f], time.perf_counter() - t)
        for f in FIGURES:
            print(f"{name:<12} {f:<14} " + " ".join(f"{best[m, f]:9.3f}" for m in modules))
    return 0


if __name__ == "__main__":
    sys.exit(main())
