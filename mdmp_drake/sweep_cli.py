"""The ``mdmp sweep``, ``mdmp tune`` and ``mdmp import`` subcommands.

``mdmp_drake.cli`` registers them with ``add_parsers``. Exit codes as for ``mdmp solve``: 0 done
(every task finished without an error; tune found a feasible plan; import wrote a scene that
loads), 1 the run finished but some tasks failed (or no trial was feasible), 2 bad input.
"""

import argparse
import os
import sys
from pathlib import Path

from mdmp_drake.result import write_atomic
from mdmp_drake.wording import counted

EXIT_OK = 0
EXIT_NOT_OK = 1
EXIT_BAD_INPUT = 2


def _bad_input(message: str) -> int:
    print(f"mdmp: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _note(line: str) -> None:
    print(f"mdmp: note: {line}", file=sys.stderr)


def _out_dir(spec: str) -> Path | None:
    """The output folder, or None when the path exists and is not a folder."""
    out = Path(spec)
    return None if out.exists() and not out.is_dir() else out


def _progress_bar(total: int, desc: str, quiet: bool):
    """A tqdm bar on a terminal (None otherwise) and its update callback."""
    if quiet or not sys.stderr.isatty() or total == 0:
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="task")

    def update(done: int, _total: int) -> None:
        bar.n = done
        bar.refresh()

    return bar, update


def _on_cluster(args, total: int, desc: str, work):
    """Run ``work(client, progress)`` on the cluster the arguments name, with a progress bar.

    Returns:
        (the output folder, what ``work`` returned, None), or (None, None, exit code) when the
        output folder or the cluster cannot be used.
    """
    from mdmp_drake import sweep

    out = _out_dir(args.out)
    if out is None:
        return None, None, _bad_input(f"--out {args.out}: exists and is not a folder")
    # Before the cluster starts: the nearest folder that exists must take the new one.
    there = Path(os.path.abspath(out))
    while not there.exists() and there != there.parent:
        there = there.parent
    if not there.is_dir() or not os.access(there, os.W_OK | os.X_OK):
        return None, None, _bad_input(f"--out {args.out}: cannot make the folder: {there} is "
                                      "not a writable folder")
    try:
        client = sweep.open_client(args.scheduler, workers=args.workers)
    except (sweep.SweepError, OSError, TimeoutError, ValueError) as e:
        return None, None, _bad_input(f"cannot start or reach the Dask cluster: {e}")
    try:  # /proc and the like pass the check above and refuse here, before any work
        out.mkdir(parents=True, exist_ok=True)
        probe = write_atomic(out / ".write-check", "")
        probe.unlink()
    except OSError as e:
        sweep.close_client(client)
        return None, None, _bad_input(f"--out {args.out}: cannot make or write the folder: "
                                      f"{e.strerror or e}")
    bar, update = _progress_bar(total, desc, args.quiet)
    try:
        return out, work(client, update), None
    finally:
        if bar is not None:
            bar.close()
        sweep.close_client(client)


def cmd_sweep(args) -> int:
    from mdmp_drake import sweep
    from mdmp_drake.visualization.figures import save_figure
    from mdmp_drake.visualization.sweep_figures import plot_sweep

    try:
        tasks = sweep.load_grid(args.grid)
        sweep.check_tasks_folder(args.out)  # a tasks "folder" that is a file: before any solve
    except sweep.SweepError as e:
        return _bad_input(str(e))
    try:
        out, outcome, failed = _on_cluster(args, len(tasks), "sweep", lambda client, update: (
            sweep.run_sweep(tasks, Path(args.out), client=client, progress=update,
                            retry_errors=args.retry_errors, note=_note)))
    except sweep.SweepError as e:  # the records folder cannot be written
        return _bad_input(str(e))
    if failed is not None:
        return failed
    rows, skipped = outcome
    table = sweep.write_table(rows, out)
    save_figure(plot_sweep(table, sweep.swept_columns(table)), out / "summary.png")
    counts = sweep.summary_counts(rows)
    if not args.quiet:
        tally = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
        print(f"{counted(len(rows), 'task')} ({skipped} already finished, skipped): {tally}")
        print(f"table: {out / sweep.TABLE_PARQUET}, {out / sweep.TABLE_CSV}; "
              f"plot: {out / 'summary.png'}")
    return EXIT_OK if counts.get(sweep.ERROR, 0) == 0 else EXIT_NOT_OK


def cmd_tune(args) -> int:
    from mdmp_drake import sweep, tune
    from mdmp_drake.visualization.figures import save_figure
    from mdmp_drake.visualization.sweep_figures import plot_trials

    problem = tune.check_arguments(trials=args.trials, seed=args.seed,
                                   time_limit=args.time_limit)
    if problem:
        return _bad_input(problem)
    try:
        label, text = sweep.scene_text(args.scene)
        study = tune.TuneSetup.from_text(label, text, seed=args.seed, time_s=args.time_limit)
    except ValueError as e:  # SceneError included
        return _bad_input(str(e))
    out, outcome, failed = _on_cluster(args, args.trials, "tune", lambda client, update: (
        tune.tune(study, trials=args.trials, client=client, progress=update)))
    if failed is not None:
        return failed
    tune.write_outputs(outcome, out)
    save_figure(plot_trials(outcome.values(), default=outcome.default_value,
                            penalty=outcome.penalty), out / "trials.png")
    if not args.quiet:
        print(tune.summary(outcome, out))
    return EXIT_OK if outcome.best_feasible else EXIT_NOT_OK


def cmd_import_namosim(args) -> int:
    from mdmp_drake.importers import namosim

    out = Path(args.out)
    if out.is_dir() or args.out.endswith(("/", os.sep)):  # Path drops a trailing slash
        return _bad_input(f"--out {args.out}: is a folder; give the scene file to write")
    folder = out.parent if str(out.parent) else Path(".")
    if not folder.is_dir() or not os.access(folder, os.W_OK | os.X_OK):
        return _bad_input(f"--out {out}: cannot write into {folder} (not a writable folder)")
    try:
        conversion = namosim.convert_file(args.map, name=args.name)
    except namosim.NamosimError as e:
        return _bad_input(str(e))
    try:
        namosim.write_scene(conversion, out, source=Path(args.map).name)
    except OSError as e:
        return _bad_input(f"--out {out}: cannot write: {e.strerror or e}")
    scene = conversion.scene
    if not args.quiet:
        print(f"{out}: {counted(len(scene.obstacles), 'obstacle')} "
              f"({sum(o.mode == 'fixed' for o in scene.obstacles)} fixed), workspace "
              f"{scene.workspace[1]:.2f} x {scene.workspace[3]:.2f} m")
        for line in conversion.notes:
            print(f"note: {line}")
    return EXIT_OK


def _cluster_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scheduler", default=None,
                   help="address of a running Dask scheduler (tcp://host:8786); default: a "
                        "LocalCluster on this machine, bound to localhost")
    p.add_argument("--workers", type=int, default=2,
                   help="worker processes of the LocalCluster (default: 2)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")


def add_parsers(sub) -> None:
    """Add the sweep, tune and import subcommands to ``mdmp``'s subparsers."""
    s = sub.add_parser("sweep", help="run a grid of scenes x settings x seeds on Dask")
    s.add_argument("grid", help="grid file (YAML: scenes, grid, cases, seeds, limits)")
    s.add_argument("--out", required=True, help="output folder (resumed when it holds tasks)")
    s.add_argument("--retry-errors", action="store_true",
                   help="run again the tasks that ended in an error")
    _cluster_args(s)
    s.set_defaults(func=cmd_sweep)
    t = sub.add_parser("tune", help="tune a scene's planning weights with Optuna on Dask")
    t.add_argument("scene", help="a scene file or a bundled scene name")
    t.add_argument("--out", default="out/tune", help="output folder (default: out/tune)")
    t.add_argument("--trials", type=int, default=24, help="number of trials (default: 24)")
    t.add_argument("--seed", type=int, default=0, help="seed of the sampler and the solves")
    t.add_argument("--time-limit", type=float, default=300.0,
                   help="per-trial time limit in s; a trial past it counts as infeasible")
    _cluster_args(t)
    t.set_defaults(func=cmd_tune)
    i = sub.add_parser("import", help="convert a map made in another tool into a scene")
    isub = i.add_subparsers(dest="format", required=True)
    n = isub.add_parser("namosim", help="a namosim SVG scenario")
    n.add_argument("map", help="the namosim SVG file")
    n.add_argument("--out", required=True, help="the scene file to write (YAML)")
    n.add_argument("--name", default=None, help="scene name (default: the file's stem)")
    n.add_argument("--quiet", action="store_true", help="print nothing on success")
    n.set_defaults(func=cmd_import_namosim)
