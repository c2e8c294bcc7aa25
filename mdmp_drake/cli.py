"""The ``mdmp`` command: solve, verify, show (and sweep, tune, import from ``sweep_cli``).

Exit codes: 0 feasible (verified), 1 the planner finished without a feasible plan (or verify
found violations), 2 bad input (one line on stderr naming the file and field).
"""

import argparse
import json
import sys
from pathlib import Path

EXIT_FEASIBLE = 0
EXIT_NOT_FEASIBLE = 1
EXIT_BAD_INPUT = 2


def _load_scene(spec: str):
    from mdmp_drake import scenes
    from mdmp_drake.scene import load_scene

    if spec in scenes.names("namosim"):  # converted namosim maps, "namosim/NAME"
        return scenes.load(spec)
    path = Path(spec)
    if path.suffix in (".yaml", ".yml") or path.exists() or "/" in spec:
        return load_scene(path)
    return scenes.load(spec)


def _summary(result, out_dir: Path | None) -> str:
    t = result.timings
    rows = [
        ("status", result.status),
        ("feasible (verifier)", str(result.feasible)),
        ("sum y (planning)", f"{result.sum_y:.4f}"),
        ("sum d (sampling)", f"{result.sum_d_sampling:.4f}"),
        ("sum d (polish)", f"{result.sum_d_polish:.4f}"),
        ("sum d (final)", f"{result.sum_d:.4f}"),
        ("obstacles touched / moved", f"{result.touched} / {result.moved}"),
        ("planning steps", f"{t.steps} (median {t.step_median_ms:.1f} ms, "
                           f"max {t.step_max_ms:.1f} ms)"),
        ("time planning / refine / polish / joint / verify",
         f"{t.planning_s:.2f} / {t.refinement_s:.2f} / {t.polish_s:.2f} / {t.joint_s:.2f} / "
         f"{t.verify_s:.2f} s"),
        ("total", f"{t.total_s:.2f} s"),
    ]
    if out_dir is not None:
        rows.append(("output", str(out_dir)))
    width = max(len(k) for k, _ in rows)
    lines = [f"{k:<{width}}  {v}" for k, v in rows]
    lines.append(f"{'message':<{width}}  {result.message}")
    return "\n".join(lines)


def _bad_input(message: str) -> int:
    print(f"mdmp: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def cmd_solve(args) -> int:
    from mdmp_drake.scene import SceneError

    try:
        scene = _load_scene(args.scene)
    except SceneError as e:
        return _bad_input(str(e))
    from mdmp_drake.pipeline import solve

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        return _bad_input(f"--out {out}: exists and is not a folder")
    progress = None
    bar = None
    if sys.stderr.isatty() and not args.quiet:
        from tqdm import tqdm

        bar = tqdm(total=scene.planner.max_steps, desc="planning", unit="step", leave=False)

        def progress(k, x):
            bar.update(1)

    try:
        result = solve(scene, seed=args.seed, solver=args.solver,
                       polish_result=False if args.no_polish else None,
                       joint=False if args.no_joint else None, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    out.mkdir(parents=True, exist_ok=True)
    result.save(out / "result.json")
    if not args.no_png:
        from mdmp_drake.visualization.figures import plot_overlaps, plot_plan, save_figure

        save_figure(plot_plan(scene, result), out / "plan.png")
        save_figure(plot_overlaps(scene, result), out / "overlaps.png")
    if not args.no_html:
        from mdmp_drake.visualization.meshcat_view import make_meshcat, save_plan_html

        meshcat = make_meshcat(host=args.host)
        save_plan_html(scene, result, out / "plan.html", meshcat=meshcat)
    if not args.quiet:
        print(_summary(result, out))
    return EXIT_FEASIBLE if result.feasible else EXIT_NOT_FEASIBLE


def cmd_verify(args) -> int:
    from mdmp_drake.result import Result
    from mdmp_drake.scene import SceneError
    from mdmp_drake.verify import format_violations, verify

    try:
        scene = _load_scene(args.scene)
    except SceneError as e:
        return _bad_input(str(e))
    try:
        result = Result.load(args.result)
    except (OSError, ValueError, TypeError, json.JSONDecodeError) as e:
        return _bad_input(f"{args.result}: not a readable result file: {e}")
    want = result.scene.get("hash")
    if want != scene.content_hash():
        return _bad_input(f"{args.result}: the result belongs to scene "
                          f"{result.scene.get('name')!r} (hash {str(want)[:12]}), not to "
                          f"{args.scene} (hash {scene.content_hash()[:12]})")
    check = verify(scene, result.trajectory, result.displacements())
    if check.feasible:
        print(f"feasible: {check.checks} poses checked, minimum clearance "
              f"{check.min_clearance:.4g} m")
        return EXIT_FEASIBLE
    print(f"not feasible: {len(check.violations)} violation(s)")
    print(format_violations(check))
    return EXIT_NOT_FEASIBLE


def cmd_show(args) -> int:
    from mdmp_drake.result import Result
    from mdmp_drake.scene import SceneError
    from mdmp_drake.visualization.meshcat_view import PlanView, make_meshcat

    try:
        result = Result.load(args.result)
    except (OSError, ValueError, TypeError, json.JSONDecodeError) as e:
        return _bad_input(f"{args.result}: not a readable result file: {e}")
    try:
        scene = _load_scene(args.scene or result.scene.get("name", ""))
    except SceneError as e:
        return _bad_input(str(e))
    meshcat = make_meshcat(host=args.host, port=args.port)
    view = PlanView(scene, meshcat)
    view.animate(result)
    view.show_samples(result)
    print(f"meshcat: {meshcat.web_url()}  (Ctrl-C to stop)", flush=True)
    if args.once:
        return EXIT_FEASIBLE
    try:
        import time

        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        return EXIT_FEASIBLE


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mdmp", description="Minimum displacement motion planning.")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("solve", help="solve a scene and write its outputs")
    s.add_argument("scene", nargs="?", default="ias",
                   help="a scene file or a bundled scene name (default: ias)")
    s.add_argument("--out", default="out", help="output folder (default: out)")
    s.add_argument("--seed", type=int, default=None, help="refinement sampling seed")
    s.add_argument("--solver", choices=("snopt", "ipopt", "rti"), default=None)
    s.add_argument("--no-polish", action="store_true", help="skip the optimisation polish")
    s.add_argument("--no-joint", action="store_true",
                   help="skip the joint polish of path and displacements")
    s.add_argument("--no-html", action="store_true", help="do not write plan.html")
    s.add_argument("--no-png", action="store_true", help="do not write the PNG figures")
    s.add_argument("--host", default="localhost",
                   help="meshcat host used to render plan.html (default: localhost)")
    s.add_argument("--quiet", action="store_true", help="print nothing on success")
    s.set_defaults(func=cmd_solve)
    v = sub.add_parser("verify", help="verify a saved result against its scene")
    v.add_argument("scene")
    v.add_argument("result")
    v.set_defaults(func=cmd_verify)
    w = sub.add_parser("show", help="serve the live meshcat view of a saved result")
    w.add_argument("result")
    w.add_argument("--scene", default=None, help="scene file or name (default: from the result)")
    w.add_argument("--host", default="localhost")
    w.add_argument("--port", type=int, default=None)
    w.add_argument("--once", action="store_true", help="draw, print the URL and exit")
    w.set_defaults(func=cmd_show)
    from mdmp_drake import sweep_cli  # sweep, tune, import

    sweep_cli.add_parsers(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("mdmp: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
