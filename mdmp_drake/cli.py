"""The ``mdmp`` command: solve, verify, show (and sweep, tune, import from ``sweep_cli``).

Exit codes: 0 feasible (verified), 1 the planner finished without a feasible plan (or verify
found violations), 2 bad input (one line on stderr naming the file and field, or the argument),
130 interrupted (Ctrl-C; a solve then leaves the output folder as it was).

A solve stages its outputs in a folder inside ``--out`` and swaps them in at the end, removing
the previous solve's outputs it did not write, so the folder always holds one solve's set.
"""

import argparse
import contextlib
import logging
import math
import os
import shutil
import signal
import socket
import sys
import tempfile
import threading
import warnings
from pathlib import Path

EXIT_FEASIBLE = 0
EXIT_NOT_FEASIBLE = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def _load_scene(spec: str):
    """The scene of a file or a bundled name; its warnings (``SceneWarning``) are printed as
    one line each on stderr."""
    from mdmp_drake import scenes
    from mdmp_drake.loader import load_scene
    from mdmp_drake.scene_warnings import SceneWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SceneWarning)
        if spec in scenes.names("namosim"):  # converted namosim maps, "namosim/NAME"
            scene = scenes.load(spec)
        elif (path := Path(spec)).suffix in (".yaml", ".yml") or path.exists() or "/" in spec:
            scene = load_scene(path)
        else:
            scene = _bundled_scene(spec)
    for w in caught:
        if issubclass(w.category, SceneWarning):
            print(f"mdmp: warning: {' '.join(str(w.message).split())}", file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return scene


def _bundled_scene(name: str):
    """The bundled scene ``name``; when there is none, the error says how a scene file is
    named (by its path, with its suffix), and names ``name``.yaml when it is there."""
    from mdmp_drake import scenes
    from mdmp_drake.scene import SceneError

    try:
        return scenes.load(name)
    except SceneError as e:
        files = [f"{name}{s}" for s in (".yaml", ".yml") if Path(f"{name}{s}").is_file()]
        hint = (f"did you mean the file {files[0]}?" if files else
                "a scene file is named by its path, e.g. my_scene.yaml")
        raise SceneError(f"{e}; {hint}") from None


def _is_bundled(name: str) -> bool:
    """Whether ``name`` names a bundled scene (``mdmp_drake.scenes``)."""
    from mdmp_drake import scenes

    return name in scenes.names() or any(name in scenes.names(f) for f in scenes.NAMESPACES)


#: What |d_i| is for each mode, as the summary states it (``mdmp_drake.geometry``).
SIZE_BY_MODE = {
    "translate": "|shift| m",
    "rotate": "|turn| rad, counted as m (1 m per rad)",
    "planar": "|shift| + rho_i |turn| m (rho_i m per rad)",
}


def _obstacle_rows(scene, result) -> list[str]:
    """The moved obstacles' table (index, name, mode, shift in m, turn in rad, cost c_i |d_i|)
    and how sum d adds them up, for the modes among them."""
    from mdmp_drake.geometry import displacement_parts, rotation_length

    by_name = {o.name: (i, o) for i, o in enumerate(scene.obstacles)}
    moved = [o for o in result.obstacles if o.d > 0 and o.name in by_name]
    if not moved:
        return []
    rows = [("obstacle", "mode", "shift (m)", "turn (rad)", "c_i", "cost c_i |d_i|")]
    for o in moved:
        i, ob = by_name[o.name]
        shift, turn = displacement_parts(o.mode, o.displacement)
        mode = o.mode if o.mode != "planar" else f"planar (rho_i {rotation_length(ob):.3g} m)"
        rows.append((f"[{i}] {o.name}", mode,
                     f"{math.hypot(*shift):.4f}" if shift else "-",
                     f"{abs(turn[0]):.4f}" if turn else "-", f"{ob.weight:g}",
                     f"{ob.weight * o.d:.4f}"))
    widths = [max(len(r[j]) for r in rows) for j in range(len(rows[0]))]
    lines = ["  " + "  ".join(c.ljust(w) if j < 2 else c.rjust(w)
                              for j, (c, w) in enumerate(zip(r, widths, strict=True)))
             for r in rows]
    modes = [m for m in SIZE_BY_MODE if any(o.mode == m for o in moved)]
    lines.append(f"  sum d = sum of c_i |d_i| = {result.sum_d:.4f}, |d_i| = "
                 + "; ".join(f"{SIZE_BY_MODE[m]} ({m})" for m in modes))
    return lines


def _moved_text(result) -> str:
    """``Result.moved`` and how many of those moved by at least ``pipeline.SNAP_TOL`` (the
    threshold plan.png counts by): "19 (16 by |d| >= 0.001)"; the bare count when they agree."""
    from mdmp_drake.pipeline import SNAP_TOL

    visible = sum(o.d >= SNAP_TOL for o in result.obstacles)
    if visible == result.moved:
        return str(result.moved)
    return f"{result.moved} ({visible} by |d| >= {SNAP_TOL:g})"


def _start_rows(result) -> list[tuple[str, str]]:
    """One row per start of a multi-start solve (``Result.starts``) and where its time went."""
    from mdmp_drake.wording import counted

    if not result.starts:
        return []
    rows = [(f"route {r.route}" + (" (kept)" if r.kept else ""),
             f"{r.status}, sum d {r.sum_d:.4f}, {r.moved} moved, {r.wall_s:.2f} s")
            for r in result.starts]
    solving = math.fsum(r.wall_s for r in result.starts)
    rows.append(("starts' time", f"{counted(len(result.starts), 'route')} solved in "
                 f"{solving:.2f} s together, {result.timings.total_s:.2f} s of wall clock "
                 f"(the phase times above are the kept route's)"))
    return rows


def _summary(result, out_dir: Path | None, written=(), removed=(), scene=None,
             outputs_s: float | None = None) -> str:
    """The summary a solve prints: the result's figures, times and message, and the table of
    the moved obstacles (with ``scene``)."""
    t = result.timings
    rows = [
        ("status", result.status),
        ("feasible (verifier)", str(result.feasible)),
        ("sum y (planning)", f"{result.sum_y:.4f}"),
        ("sum d (sampling)", f"{result.sum_d_sampling:.4f}"),
        ("sum d (polish)", f"{result.sum_d_polish:.4f}"),
        ("sum d (final)", f"{result.sum_d:.4f}"),
        ("obstacles touched / moved", f"{result.touched} / {_moved_text(result)}"),
        ("planning steps", f"{t.steps} (median {t.step_median_ms:.1f} ms, "
                           f"max {t.step_max_ms:.1f} ms)"),
        ("time planning / refine / polish / joint / verify",
         f"{t.planning_s:.2f} / {t.refinement_s:.2f} / {t.polish_s:.2f} / {t.joint_s:.2f} / "
         f"{t.verify_s:.2f} s"),
        *_start_rows(result),
        ("total", f"{t.total_s:.2f} s"),
    ]
    if outputs_s is not None:
        rows.append(("writing outputs", f"{outputs_s:.2f} s"))
    if out_dir is not None:
        rows.append(("output", f"{out_dir}: {', '.join(written)}"))
        if removed:
            rows.append(("removed (stale, not written)", ", ".join(removed)))
    width = max(len(k) for k, _ in rows)
    lines = [f"{k:<{width}}  {v}" for k, v in rows]
    lines.append(f"{'message':<{width}}  {result.message}")
    if scene is not None and (table := _obstacle_rows(scene, result)):
        lines += ["moved obstacles:", *table]
    return "\n".join(lines)


def _bad_input(message: str) -> int:
    print(f"mdmp: error: {' '.join(message.split())}", file=sys.stderr)
    return EXIT_BAD_INPUT


class BadInput(Exception):
    """Input the command refuses before doing any work; the message names the argument."""


#: Everything one solve may write into its output folder.
OUTPUTS = ("result.json", "plan.png", "overlaps.png", "plan.html")


def check_host(host: str) -> str:
    """``host`` resolves to an address of this machine that can be bound ("*": all)."""
    if host == "*":
        return host
    try:
        infos = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)
        family, _, _, _, address = infos[0]
        with socket.socket(family, socket.SOCK_STREAM) as sock:
            sock.bind(address)
    except (OSError, UnicodeError) as e:
        raise BadInput(f"--host {host}: cannot listen there ({getattr(e, 'strerror', e)})"
                       ) from None
    return host


def prepare_out(out: Path) -> Path:
    """Check that the output folder can take a solve's outputs before solving; return an empty
    staging folder inside it (same file system, so the outputs are swapped in by renames)."""
    if out.exists() and not out.is_dir():
        raise BadInput(f"--out {out}: exists and is not a folder")
    for name in OUTPUTS:
        if (out / name).is_dir():
            raise BadInput(f"--out {out}: {name} there is a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=".mdmp-solve-", dir=out))
    except OSError as e:
        raise BadInput(f"--out {out}: cannot write there ({e.strerror})") from None
    return staging


def commit_outputs(staging: Path, out: Path) -> tuple[list[str], list[str]]:
    """Move the staged outputs into ``out`` and remove the previous solve's outputs that this
    solve did not write, so that the folder holds one solve's set. Returns (written, removed)."""
    written, removed = [], []
    for name in OUTPUTS:
        target = out / name
        if (staging / name).exists():
            os.replace(staging / name, target)
            written.append(name)
        elif target.exists() or target.is_symlink():
            target.unlink()
            removed.append(name)
    shutil.rmtree(staging, ignore_errors=True)
    return written, removed


class SolveInterrupts:
    """Ctrl-C during a solve exits at once with 130, the previous outputs untouched.

    A KeyboardInterrupt raised inside the planner's Python costs, which SNOPT calls, is caught at
    the C++ boundary as a failed evaluation: the solve went on and wrote a "failed" result. So
    SIGINT gets a handler that does not raise: it removes the staging folder and ends the
    process. While the outputs are being swapped in (``committing``) it only takes note, and
    the process ends right after the swap, so the folder holds either the old set or the new.
    """

    def __init__(self) -> None:
        self.staging: Path | None = None
        #: erases the status line before the interrupt is reported (None: nothing drawn).
        self.erase = None
        self._committing = False
        self._pending = False
        self._old = None

    def __enter__(self) -> "SolveInterrupts":
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        if self._committing:
            self._pending = True
            return
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
        if self.erase is not None:
            self.erase()
        print("mdmp: interrupted", file=sys.stderr, flush=True)
        os._exit(EXIT_INTERRUPTED)

    @contextlib.contextmanager
    def committing(self):
        """Interrupts wait until the block is done."""
        self._committing = True
        try:
            yield
        finally:
            self._committing = False
        if self._pending:
            self._handle(signal.SIGINT, None)

    def __exit__(self, *exc) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)


def _progress(scene, quiet: bool):
    """The solve's status line (``mdmp_drake.progress.SolveProgress``), drawn on stderr when it
    is a terminal, and the function that erases it (None when nothing is drawn)."""
    from mdmp_drake.progress import REFRESH_S, SolveProgress, TerminalLine

    if quiet or not sys.stderr.isatty():
        return SolveProgress.for_scene(scene), None
    line = TerminalLine(sys.stderr, lambda: shutil.get_terminal_size((100, 20)).columns)
    return SolveProgress.for_scene(scene, write=line, refresh_s=REFRESH_S), line.clear


def _write_outputs(args, scene, result, staging: Path) -> None:
    result.save(staging / "result.json")
    if not args.no_png:
        from mdmp_drake.visualization.figures import plot_overlaps, plot_plan, save_figure

        save_figure(plot_plan(scene, result), staging / "plan.png")
        save_figure(plot_overlaps(scene, result), staging / "overlaps.png")
    if not args.no_html:
        from mdmp_drake.visualization.meshcat_view import write_plan_html

        write_plan_html(scene, result, staging / "plan.html", host=args.host)


def cmd_solve(args) -> int:
    with SolveInterrupts() as interrupts:
        from mdmp_drake.scene import SceneError

        try:
            scene = _load_scene(args.scene)
            check_host(args.host)
            out = Path(args.out)
            interrupts.staging = staging = prepare_out(out)
        except (SceneError, BadInput) as e:
            return _bad_input(str(e))
        from mdmp_drake.pipeline import solve
        from mdmp_drake.progress import RepeatedLogs

        progress, erase = _progress(scene, args.quiet)
        interrupts.erase = erase
        starts = scene.planner.starts if args.starts is None else args.starts
        try:
            with RepeatedLogs() as logs:
                if starts > 1:  # the starts report no steps: their phase is the whole solve
                    progress.phase(f"{starts} starts")
                result = solve(scene, seed=args.seed, solver=args.solver,
                               polish_result=False if args.no_polish else None,
                               joint=False if args.no_joint else None, progress=progress,
                               objective=args.objective, starts=args.starts,
                               joint_starts=args.joint_starts,
                               global_starts=args.global_starts)
            progress.phase("writing outputs")
            _write_outputs(args, scene, result, staging)
            with interrupts.committing():
                written, removed = commit_outputs(staging, out)
        finally:
            progress.close()
            if erase is not None:
                erase()
            shutil.rmtree(staging, ignore_errors=True)
    for line in logs.lines():
        print(f"mdmp: {line}", file=sys.stderr)
    if not args.quiet:
        print(_summary(result, out, written, removed, scene=scene,
                       outputs_s=dict(progress.phases()).get("writing outputs")))
    return EXIT_FEASIBLE if result.feasible else EXIT_NOT_FEASIBLE


def _result_scene(result) -> tuple[object, object]:
    """(name, hash) of the scene a result names (a mapping or a record)."""
    s = result.scene
    if isinstance(s, dict):
        return s.get("name"), s.get("hash")
    return getattr(s, "name", None), getattr(s, "hash", None)


def _load_result(path: str):
    from mdmp_drake.result import Result

    try:
        return Result.load(path)
    except (OSError, ValueError, TypeError) as e:
        why = e.strerror if isinstance(e, OSError) and e.strerror else e
        raise BadInput(f"{path}: not a readable result file: {why}") from None


def _check_same_scene(result, scene, result_path: str, scene_spec: str) -> None:
    name, want = _result_scene(result)
    if want != scene.content_hash():
        raise BadInput(f"{result_path}: the result belongs to scene {name!r} (hash "
                       f"{str(want)[:12]}), not to {scene_spec} (hash "
                       f"{scene.content_hash()[:12]})")


def cmd_verify(args) -> int:
    from mdmp_drake.scene import SceneError
    from mdmp_drake.verify import format_violations, verify

    try:
        scene = _load_scene(args.scene)
        result = _load_result(args.result)
        _check_same_scene(result, scene, args.result, args.scene)
    except (SceneError, BadInput) as e:
        return _bad_input(str(e))
    check = verify(scene, result.trajectory, result.displacements())
    if check.feasible:
        print(f"feasible: {check.checks} poses checked, minimum clearance "
              f"{check.min_clearance:.4g} m")
        return EXIT_FEASIBLE
    # One verdict: format_violations' first line ("infeasible: N violations (...)") is said as
    # this command's "not feasible", the numbered violations follow.
    first, *listed = format_violations(check).splitlines()
    print("\n".join([f"not feasible: {first.partition(': ')[2]}", *listed]))
    return EXIT_NOT_FEASIBLE


def cmd_show(args) -> int:
    from mdmp_drake.scene import SceneError
    from mdmp_drake.visualization.meshcat_view import PlanView, make_meshcat

    try:
        check_host(args.host)
        result = _load_result(args.result)
        name, _ = _result_scene(result)
        spec = args.scene or (name if isinstance(name, str) else "")
        if not args.scene and not _is_bundled(spec):
            raise BadInput(f"{args.result}: the result's scene {spec!r} is not a bundled "
                           f"scene: pass its file with --scene FILE")
        scene = _load_scene(spec)
        _check_same_scene(result, scene, args.result, spec)
    except (SceneError, BadInput) as e:
        return _bad_input(str(e))
    drake_log = logging.getLogger("drake")  # its "Meshcat listening" line: the URL below
    level = drake_log.level
    drake_log.setLevel(logging.WARNING)
    try:
        meshcat = make_meshcat(host=args.host, port=args.port)
    finally:
        drake_log.setLevel(level)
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


class Parser(argparse.ArgumentParser):
    """argparse with the project's bad-input contract: one line on stderr, exit code 2."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {' '.join(message.split())}\n")


def _ranged_int(lo: int, hi: int, what: str, *, also: tuple[int, ...] = ()):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} must be an integer, got {text!r}") from None
        if not (lo <= value <= hi or value in also):
            extra = "".join(f"{a} or " for a in also)
            raise argparse.ArgumentTypeError(f"{what} must be {extra}{lo} to {hi}, got {value}")
        return value

    return parse


#: Ports meshcat may listen on: 0 (any free port) or 1024 to 65535 (Drake refuses lower ones).
PORT_RANGE = (1024, 65535)
#: Sampling seeds (numpy seeds): 0 to 2**32 - 1, as in the scene's refinement.seed.
SEED_RANGE = (0, 2**32 - 1)
#: Starts of the multi-start solve, as planner.starts in ``scene.FIELD_RANGES``.
STARTS_RANGE = (1, 16)
#: Starts of the joint polish, as refinement.joint_starts in ``scene.FIELD_RANGES``.
JOINT_STARTS_RANGE = (0, 64)
#: Starts of the holonomic NLP, as refinement.global_starts in ``scene.FIELD_RANGES``.
GLOBAL_STARTS_RANGE = (0, 256)


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="mdmp", description="Minimum displacement motion planning.")
    sub = p.add_subparsers(dest="command", required=True)
    _add_solve(sub)
    v = sub.add_parser("verify", help="verify a saved result against its scene")
    v.add_argument("scene", help="the scene file or bundled scene name the result was solved "
                                 "for")
    v.add_argument("result", help="a result.json written by mdmp solve")
    v.set_defaults(func=cmd_verify)
    w = sub.add_parser("show", help="serve the live meshcat view of a saved result")
    w.add_argument("result", help="a result.json written by mdmp solve")
    w.add_argument("--scene", default=None, help="scene file or name (default: from the result)")
    w.add_argument("--host", default="localhost",
                   help="interface meshcat binds to (default: localhost; * for all)")
    w.add_argument("--port", type=_ranged_int(*PORT_RANGE, "--port", also=(0,)), default=None,
                   help="meshcat's port, 1024 to 65535, or 0 for any free one (default: "
                        "the first free port from 7000)")
    w.add_argument("--once", action="store_true", help="draw, print the URL and exit")
    w.set_defaults(func=cmd_show)
    from mdmp_drake import sweep_cli  # sweep, tune, import

    sweep_cli.add_parsers(sub)
    return p


def _add_solve(sub) -> None:
    """The ``solve`` command's parser."""
    s = sub.add_parser("solve", help="solve a scene and write its outputs")
    s.add_argument("scene", nargs="?", default="ias",
                   help="a scene file or a bundled scene name (default: ias)")
    s.add_argument("--out", default="out",
                   help="output folder (default: out); the previous solve's outputs there are "
                        "replaced as one set")
    s.add_argument("--seed", type=_ranged_int(*SEED_RANGE, "--seed"), default=None,
                   help="refinement sampling seed")
    s.add_argument("--solver", choices=("snopt", "ipopt", "rti"), default=None,
                   help="planning-phase solver: snopt or ipopt (nonlinear programs), rti "
                        "(real-time-iteration Gauss-Newton QPs); default the scene's "
                        "planner.solver")
    s.add_argument("--starts", type=_ranged_int(*STARTS_RANGE, "--starts"), default=None,
                   metavar="K", help="solve once per guide route, up to K routes, in worker "
                                     "processes; keep the best verified (default: the scene's "
                                     "planner.starts)")
    s.add_argument("--joint-starts", type=_ranged_int(*JOINT_STARTS_RANGE, "--joint-starts"),
                   default=None, metavar="N",
                   help="run the joint polish from N - 1 more seeds (guide routes, shifted "
                        "paths) and keep the best verified (default: the scene's "
                        "refinement.joint_starts)")
    s.add_argument("--global-starts", type=_ranged_int(*GLOBAL_STARTS_RANGE, "--global-starts"),
                   default=None, metavar="N",
                   help="solve a holonomic NLP over the path and the displacements from N "
                        "random starts, polish its best results for the robot and keep the "
                        "best verified (default: the scene's refinement.global_starts)")
    s.add_argument("--no-polish", action="store_true",
                   help="skip the displacement polishes, on the planned path and on the joint "
                        "polish's path (the joint polish still runs: --no-joint)")
    s.add_argument("--no-joint", action="store_true",
                   help="skip the joint polish of path and displacements")
    s.add_argument("--objective", choices=("displacement", "moved"), default=None,
                   help="what the polishes minimise: displacement (sum d) or moved (fewest "
                        "obstacles moved, ties broken by sum d); default the scene's "
                        "refinement.objective")
    s.add_argument("--no-html", action="store_true", help="do not write plan.html")
    s.add_argument("--no-png", action="store_true", help="do not write the PNG figures")
    s.add_argument("--host", default="localhost",
                   help="host of the short-lived meshcat that renders plan.html (default: "
                        "localhost)")
    s.add_argument("--quiet", action="store_true", help="print nothing on success")
    s.set_defaults(func=cmd_solve)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("mdmp: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
