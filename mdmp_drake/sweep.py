"""Sweeps: scenes x weight settings x seeds x solver options, run on Dask distributed.

A grid file names the scenes, the scene fields to vary (dotted paths such as ``weights.M_i`` or
``planner.solver``; their cartesian product, or an explicit list of cases, or both), the seeds and
the per-task limits::

    scenes: [one_obstacle, two_side_by_side, my_scene.yaml]   # bundled names or files
    grid:                      # every combination of these values
      weights.M_i: [50.0, 100.0]
    cases:                     # and/or explicit settings (combined with the grid's product)
      - {refinement.joint: false}
    seeds: [0, 1]
    limits: {time_s: 300, memory_mb: 4000}

Each task runs in a fresh Python process on a Dask worker (``python -m mdmp_drake.sweep_task``)
so that a time or memory limit can stop it and a crash of Drake cannot take the worker down. A
finished task is written to ``DIR/tasks/<id>.json`` at once, with a digest of its row, so an
interrupted sweep resumes where it stopped (a record that is damaged or does not check out runs
again); the results table is written as Parquet and CSV.

A grid is checked whole before anything runs (``load_grid``): read through
``mdmp_drake.reading``, its task count bounded before it is expanded, its seeds and limits, each
scene, and each value and case applied to each scene by the scene loader.
"""

import dataclasses as dc
import functools
import hashlib
import io
import itertools
import json
import math
import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from mdmp_drake import reading
from mdmp_drake.result import FEASIBLE, STATUSES, write_atomic
from mdmp_drake.scene import (
    FIELD_RANGES,
    Refinement,
    SceneError,
    _read_raw,
    _SafeLoader,
    parse_scene_string,
    read_scene_text,
)
from mdmp_drake.sweep_task import ERROR, base_row, field_type, json_form, overridden_text

#: Default per-task wall-clock limit, in seconds.
DEFAULT_TIME_S = 600.0
#: Default per-task memory limit (resident set of the task's process), in MiB (solves of the larger
#: scenes, such as the L-shaped robot's, can take several GiB).
DEFAULT_MEMORY_MB = 8192.0
#: How long to try to reach an existing scheduler, in seconds.
SCHEDULER_TIMEOUT_S = 20
#: How long the scheduler's address is probed (a plain TCP connect) before Dask's own wait, in
#: seconds: an address where nothing listens fails at once with the reason.
PROBE_TIMEOUT_S = 3.0
#: Largest grid file read, in bytes (a grid names scenes and values, not geometry).
MAX_GRID_BYTES = 1_000_000
#: Most YAML nodes of a grid file once aliases are expanded.
MAX_GRID_NODES = 100_000
#: Most tasks a grid may expand to (scenes x settings x seeds), checked before it is expanded.
MAX_TASKS = 100_000
#: Settings (grid combinations x cases) up to which every combination is checked on every
#: scene before the sweep runs (beyond it, each value and each case alone). Each check is one
#: read of the scene (about 0.08 s of CPU for ias), so a grid of 2 scenes, 12 values and 32
#: combinations is checked in about 1 s.
COMBINATION_CHECKS = 16
#: Largest task record read back on resume, in bytes (a row is about 1 KB).
MAX_RECORD_BYTES = 1_000_000
#: Deepest nesting of a task record (a row of scalars: 1; kept low, the record is ours).
MAX_RECORD_DEPTH = 8
#: How often a running task's memory is checked, in seconds.
POLL_S = 0.1
#: File names inside a sweep folder.
TASKS_DIR = "tasks"
TABLE_PARQUET = "results.parquet"
TABLE_CSV = "results.csv"

_GRID_KEYS = {"scenes", "grid", "cases", "seeds", "limits"}


class SweepError(ValueError):
    """A grid file or sweep request that cannot run; the message names the file and key."""


@dc.dataclass
class Limits:
    """Limits of one task."""

    # Wall-clock limit, in seconds.
    time_s: float = DEFAULT_TIME_S
    # Memory limit on the task process's resident set, in MiB.
    memory_mb: float = DEFAULT_MEMORY_MB


@dc.dataclass
class Task:
    """One solve of a sweep: travels to a worker as plain data."""

    # Label of the scene (its bundled name or file name).
    scene: str
    # The scene file's YAML text.
    scene_text: str
    # Scene fields to change, {dotted path: value}.
    overrides: dict[str, Any]
    # Refinement sampling seed.
    seed: int
    # Per-task limits.
    limits: Limits = dc.field(default_factory=Limits)

    @functools.cached_property
    def id(self) -> str:
        """Identity of the task: a hash of the scene text, the overrides and the seed."""
        key = json.dumps([self.scene, self.scene_text, self.overrides, self.seed],
                         sort_keys=True)
        return hashlib.sha256(key.encode()).hexdigest()[:16]

    def payload(self) -> dict[str, Any]:
        return {"id": self.id, "scene": self.scene, "scene_text": self.scene_text,
                "overrides": self.overrides, "seed": self.seed}


# ------------------------------------------------------------------------------------------------
# Grid files
# ------------------------------------------------------------------------------------------------


def scene_text(spec: str, *, base: Path | None = None) -> tuple[str, str]:
    """(label, YAML text) of a bundled scene name or a scene file (relative to ``base``), read
    through ``mdmp_drake.reading`` (a regular file of at most MAX_SCENE_BYTES).

    Raises:
        SceneError: no such bundled scene, or the file cannot be read.
    """
    from mdmp_drake import scenes

    path = Path(spec)
    if path.suffix not in (".yaml", ".yml"):
        path, label = scenes.path(spec), spec
    else:
        if base is not None and not path.is_absolute():
            path = base / path
        label = path.stem
    return label, read_scene_text(path)


def _check_seeds(seeds: object, source: str) -> list[int]:
    lo, hi = FIELD_RANGES[Refinement]["seed"]
    if not isinstance(seeds, list) or not seeds or not all(
            isinstance(s, int) and not isinstance(s, bool) for s in seeds):
        raise SweepError(f"{source}: seeds: expected a non-empty list of integers")
    for i, seed in enumerate(seeds):
        if not lo <= seed <= hi:
            raise SweepError(f"{source}: seeds[{i}]: a seed is in [{lo}, {hi}], got {seed}")
    return seeds


def _check_limits(limits: object, source: str) -> Limits:
    if not isinstance(limits, dict):
        raise SweepError(f"{source}: limits: expected a mapping with keys time_s, memory_mb")
    try:
        out = Limits(**limits)
    except TypeError:
        raise SweepError(f"{source}: limits: allowed keys are time_s, memory_mb") from None
    for key in ("time_s", "memory_mb"):
        v = getattr(out, key)
        if not reading.finite_number(v) or not v > 0:
            raise SweepError(f"{source}: limits.{key}: expected a finite number > 0, got {v!r}")
    return out


def _no_repeats(values: list, key: str, source: str) -> None:
    """Refuse a value given twice in one list of the grid: it would name the same tasks twice
    (the same task id, run once but counted, tabulated and plotted as often as it is named)."""
    seen: dict[str, int] = {}
    for j, value in enumerate(values):
        form = json.dumps(json_form(value), sort_keys=True, default=str)
        if form in seen:
            raise SweepError(f"{source}: {key}[{j}]: {form:.60} is given twice (also "
                             f"{key}[{seen[form]}]); each task is run and counted once")
        seen[form] = j


def _check_grid(raw: object, source: str) -> dict[str, Any]:
    if not isinstance(raw, dict):
        raise SweepError(f"{source}: a grid file is a mapping with keys {sorted(_GRID_KEYS)}")
    unknown = set(raw) - _GRID_KEYS
    if unknown:
        raise SweepError(f"{source}: unknown keys {sorted(map(str, unknown))} (allowed: "
                         f"{', '.join(sorted(_GRID_KEYS))})")
    scenes = raw.get("scenes")
    if not isinstance(scenes, list) or not scenes or not all(isinstance(s, str) for s in scenes):
        raise SweepError(f"{source}: scenes: expected a non-empty list of scene names or files")
    grid = raw.get("grid") or {}
    if not isinstance(grid, dict) or not all(
            isinstance(k, str) and isinstance(v, list) and v for k, v in grid.items()):
        raise SweepError(f"{source}: grid: expected a mapping of field -> non-empty list")
    cases = raw.get("cases") or []
    if not isinstance(cases, list) or not all(
            isinstance(c, dict) and all(isinstance(k, str) for k in c) for c in cases):
        raise SweepError(f"{source}: cases: expected a list of mappings field -> value")
    seeds = _check_seeds(raw.get("seeds", [0]), source)
    _no_repeats(scenes, "scenes", source)
    for key, values in grid.items():
        _no_repeats(values, f"grid.{key}", source)
    _no_repeats(cases, "cases", source)
    _no_repeats(seeds, "seeds", source)
    # The task count, before anything is expanded.
    count = len(scenes) * math.prod(len(v) for v in grid.values()) * max(1, len(cases)) * len(
        seeds)
    if count > MAX_TASKS:
        raise SweepError(f"{source}: the grid expands to {count:.3g} tasks, more than "
                         f"{MAX_TASKS} (scenes x values of each grid field x cases x seeds)")
    for path in [*grid, *(k for c in cases for k in c)]:
        try:
            field_type(str(path))
        except SceneError as e:
            raise SweepError(f"{source}: {e}") from None
    return {"scenes": scenes, "grid": json_form(grid), "cases": json_form(cases) or [{}],
            "seeds": seeds, "limits": _check_limits(raw.get("limits") or {}, source)}


def _check_values(spec: dict[str, Any], label: str, text: str, source: str) -> None:
    """Each grid value and each case applied alone to the scene must give a valid scene (the
    loader's checks without the world's: types, ranges, list lengths, shapes), so that a bad
    value is a bad grid file, not a failed task."""
    checks = [(f"grid.{key}[{j}]", {key: v}) for key, values in spec["grid"].items()
              for j, v in enumerate(values)]
    checks += [(f"cases[{j}]", case) for j, case in enumerate(spec["cases"]) if case]
    combos = settings(spec["grid"], spec["cases"]) if math.prod(
        len(v) for v in spec["grid"].values()) * len(spec["cases"]) <= COMBINATION_CHECKS else []
    checks += [(f"setting {json.dumps(c, default=str)}", c) for c in combos if len(c) > 1]
    raw = _read_raw(text, label)
    for where, overrides in checks:
        try:
            parse_scene_string(overridden_text(text, overrides, source=label, raw=raw),
                               source=label)
        except SceneError as e:
            raise SweepError(f"{source}: {where}: on scene {label}: {e.field or ''}"
                             f"{': ' if e.field else ''}{e.reason}") from None


def settings(grid: dict[str, list], cases: list[dict]) -> list[dict[str, Any]]:
    """Every combination of the grid's values, each merged with each case."""
    keys = list(grid)
    combos = [dict(zip(keys, values, strict=True))
              for values in itertools.product(*(grid[k] for k in keys))]
    return [{**combo, **case} for combo in combos for case in cases]


def load_grid(path: str | Path) -> list[Task]:
    """The tasks of a grid file (scenes x settings x seeds).

    The file is read through ``mdmp_drake.reading`` (a regular file of at most MAX_GRID_BYTES,
    YAML nesting and alias caps), its task count checked against MAX_TASKS before it is
    expanded, each scene read and validated, and each value checked on each scene.

    Raises:
        SweepError: the file is not a valid grid, or a scene or value is not valid; the message
            names the file and key.
    """
    path = Path(path)
    try:
        text = reading.read_text(path, max_bytes=MAX_GRID_BYTES)
        raw = reading.load_yaml(text, source=str(path), loader=_SafeLoader,
                                max_nodes=MAX_GRID_NODES)
    except reading.ReadError as e:
        raise SweepError(str(e)) from None
    spec = _check_grid(raw, str(path))
    texts = []
    for i, name in enumerate(spec["scenes"]):
        try:
            label, scene = scene_text(name, base=path.parent)
            parse_scene_string(scene, source=label)
        except SceneError as e:
            raise SweepError(f"{path}: scenes[{i}]: {e}") from None
        _check_values(spec, label, scene, str(path))
        texts.append((label, scene))
    tasks, first = [], {}
    for i, (label, scene) in enumerate(texts):
        for overrides in settings(spec["grid"], spec["cases"]):
            for seed in spec["seeds"]:
                task = Task(label, scene, overrides, seed, spec["limits"])
                said = (f"scenes[{i}] ({spec['scenes'][i]}) with "
                        f"{json.dumps(overrides, default=str):.80}")
                if task.id in first:  # two names of one scene, or a case repeating a value
                    raise SweepError(f"{path}: {said}, seed {seed}: the same task as "
                                     f"{first[task.id]}; each task is run and counted once")
                first[task.id] = said
                tasks.append(task)
    return tasks


# ------------------------------------------------------------------------------------------------
# Running one task under its limits
# ------------------------------------------------------------------------------------------------


def _rss_mb(proc) -> float:
    import psutil

    try:
        p = psutil.Process(proc.pid)
        procs = [p, *p.children(recursive=True)]
        return sum(q.memory_info().rss for q in procs) / 2**20
    except psutil.Error:
        return 0.0


def _watch(proc: subprocess.Popen, limits: Limits) -> tuple[str, float]:
    """Wait for ``proc`` under the limits; (why it was stopped or "", peak RSS in MiB)."""
    t0 = time.monotonic()
    peak = 0.0
    while proc.poll() is None:
        peak = max(peak, _rss_mb(proc))
        if peak > limits.memory_mb:
            proc.kill()
            return f"memory limit exceeded ({peak:.0f} MiB > {limits.memory_mb:g} MiB)", peak
        if time.monotonic() - t0 > limits.time_s:
            proc.kill()
            return f"time limit exceeded ({limits.time_s:g} s)", peak
        time.sleep(POLL_S)
    return "", peak


def run_limited(payload: dict[str, Any], limits: Limits) -> dict[str, Any]:
    """Run one task in a fresh Python process under ``limits``; its row (never raises).

    This is the function a sweep submits to the Dask workers.
    """
    t0 = time.perf_counter()
    with subprocess.Popen([sys.executable, "-m", "mdmp_drake.sweep_task"],
                          stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True) as proc:
        proc.stdin.write(json.dumps(payload))
        proc.stdin.close()
        # Read the pipes on threads so a chatty task cannot block on a full pipe.
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(2) as pool:
            out = pool.submit(proc.stdout.read)
            err = pool.submit(proc.stderr.read)
            stopped, peak = _watch(proc, limits)
            proc.wait()
            stdout, stderr = out.result(), err.result()
    row = base_row(payload)
    if not stopped:
        lines = stdout.strip().splitlines()
        try:
            row = json.loads(lines[-1])
        except (IndexError, json.JSONDecodeError):
            tail = stderr.strip().splitlines()[-1:] or [""]
            stopped = f"the task process exited with code {proc.returncode}: {tail[0]}"
    if stopped:
        row["status"], row["error"] = ERROR, stopped
    row["wall_s"] = time.perf_counter() - t0
    row["peak_rss_mb"] = peak
    return row


# ------------------------------------------------------------------------------------------------
# The sweep
# ------------------------------------------------------------------------------------------------


def probe_scheduler(address: str, *, timeout: float = PROBE_TIMEOUT_S) -> None:
    """Connect to a ``tcp://host:port`` scheduler address once, so that an address where
    nothing listens fails at once with the reason (other protocols are left to Dask).

    Raises:
        SweepError: the address is malformed, or nothing answers there.
    """
    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    if parts.scheme != "tcp":
        return
    try:
        host, port = parts.hostname, parts.port
    except ValueError as e:
        raise SweepError(f"--scheduler {address}: {e}") from None
    if not host or port is None:
        raise SweepError(f"--scheduler {address}: expected tcp://host:port")
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as e:
        why = e.strerror or type(e).__name__
        raise SweepError(f"--scheduler {address}: cannot connect to {host}:{port} ({why})"
                         ) from None


def open_client(scheduler: str | None = None, *, workers: int = 2):
    """A Dask client: of the cluster at ``scheduler`` (``tcp://host:8786``, probed first with
    ``probe_scheduler``), or of a new LocalCluster of ``workers`` single-threaded worker
    processes bound to localhost."""
    from distributed import Client, LocalCluster

    if scheduler:
        probe_scheduler(scheduler)
        return Client(scheduler, timeout=SCHEDULER_TIMEOUT_S)
    if workers < 1:
        raise SweepError(f"--workers must be >= 1, got {workers}")
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address="127.0.0.1:0")
    return Client(cluster)


def close_client(client) -> None:
    cluster = client.cluster
    client.close()
    if cluster is not None:
        cluster.close()


#: Keys of a task record and the kinds of their values (a record lacking one, or with another
#: kind, is damaged).
_RECORD_KINDS: dict[str, tuple[type, ...]] = {
    "task_id": (str,), "scene": (str,), "seed": (int,), "status": (str,), "feasible": (bool,),
    "sum_y": (int, float), "sum_d": (int, float), "moved": (int,), "touched": (int,),
    "message": (str,), "error": (str,), "digest": (str,)}


def record_digest(row: dict[str, Any]) -> str:
    """SHA-256 of a row's canonical JSON, the ``digest`` key left out. The row holds its task's
    id (itself a digest of the scene text, the overrides and the seed), so the digest covers
    the task's inputs and its result."""
    body = {k: v for k, v in row.items() if k != "digest"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, allow_nan=True, default=str)
                          .encode()).hexdigest()


def check_record(data: Any, task_id: str) -> str | None:
    """Why a task record read back is not to be trusted, or None when it is: its shape, its
    digest, its task's id, and a result that could have come from a solve (a feasible status
    with a finite sum d >= 0, an error with its message)."""
    if not isinstance(data, dict):
        return f"not a JSON object ({type(data).__name__})"
    for key, kinds in _RECORD_KINDS.items():
        if key not in data:
            return f"no {key!r}"
        value = data[key]
        if (isinstance(value, bool) and bool not in kinds) or not isinstance(value, kinds):
            kind = " or ".join(k.__name__ for k in kinds)
            return f"{key}: expected {kind}, got {value!r:.40}"
    if data["digest"] != record_digest(data):
        return "its digest does not match its contents (damaged or edited)"
    if data["task_id"] != task_id:
        return f"it records task {data['task_id']!r:.40}, not {task_id!r}"
    status = data["status"]
    if status not in (*STATUSES, ERROR):
        return f"status {status!r:.40} is none of {', '.join((*STATUSES, ERROR))}"
    if (status == FEASIBLE) != data["feasible"]:
        return f"status {status!r} with feasible {data['feasible']}"
    if status == FEASIBLE and not (math.isfinite(data["sum_d"]) and data["sum_d"] >= 0):
        return f"a feasible plan with sum d {data['sum_d']!r}"
    if status == ERROR and not data["error"]:
        return "an error without its message"
    return None


def _task_mismatch(data: dict[str, Any], task: Task) -> str | None:
    """Why a record (trusted otherwise) is not the record of ``task``: its scene, seed or
    parameters differ from the task's."""
    expected = base_row(task.payload())
    for key in ("scene", "seed", *(k for k in expected if k.startswith("param."))):
        if data.get(key) != expected[key]:
            return f"{key} {data.get(key)!r:.40} is not the task's {expected[key]!r:.40}"
    extra = sorted(k for k in data if k.startswith("param.") and k not in expected)
    return f"{extra[0]} is no parameter of the task" if extra else None


def check_tasks_folder(out_dir: str | Path) -> Path:
    """``out_dir/tasks``, where the sweep records its tasks; SweepError when it exists and is
    not a folder (checked before any solve)."""
    folder = Path(out_dir) / TASKS_DIR
    if folder.exists() and not folder.is_dir():
        raise SweepError(f"{folder}: exists and is not a folder (the sweep records its tasks "
                         "there)")
    return folder


def read_records(out_dir: str | Path, tasks: Iterable[Task] | None = None,
                 ) -> tuple[dict[str, dict[str, Any]], list[str]]:
    """The trusted records of the tasks already finished in ``out_dir``, by task id, and one
    note per record not trusted (its task runs again).

    Args:
        out_dir: the sweep's folder.
        tasks: the grid's tasks: only their records are read (other files in the folder are
            not this grid's and are left alone, however many), and each must record its task's
            scene, seed and parameters. None: every ``*.json`` in the folder.

    Raises:
        SweepError: ``out_dir/tasks`` exists and is not a folder.
    """
    folder = check_tasks_folder(out_dir)
    if not folder.is_dir():
        return {}, []
    by_id = None if tasks is None else {t.id: t for t in tasks}
    paths = (sorted(folder.glob("*.json")) if by_id is None else
             [folder / f"{tid}.json" for tid in by_id if os.path.lexists(folder / f"{tid}.json")])
    rows, notes = {}, []
    for path in paths:
        try:
            data = reading.read_json(path, max_bytes=MAX_RECORD_BYTES,
                                     max_depth=MAX_RECORD_DEPTH)
            why = check_record(data, path.stem)
            if why is None and by_id is not None:
                why = _task_mismatch(data, by_id[path.stem])
        except reading.ReadError as e:
            why = e.reason
        if why is None:
            rows[path.stem] = {k: v for k, v in data.items() if k != "digest"}
        else:
            notes.append(f"{path}: task record not trusted ({why}); the task runs again")
    return rows, notes


def finished_rows(out_dir: Path) -> dict[str, dict[str, Any]]:
    """Rows of the tasks already finished in ``out_dir``, by task id (trusted records only)."""
    return read_records(out_dir)[0]


def check_records_folder(out_dir: str | Path) -> None:
    """Make ``out_dir/tasks`` and write (and remove) a file there, so that a folder where no
    record can be written (a link into /proc, a full or read-only disk) fails before any task
    runs, not after its solve.

    Raises:
        SweepError: the folder cannot be made or written, naming it and why.
    """
    folder = Path(out_dir) / TASKS_DIR
    probe = folder / ".write-check"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        write_atomic(probe, "")
        probe.unlink()
    except OSError as e:
        raise SweepError(f"{folder}: cannot write task records there: {e.strerror or e}"
                         ) from None


def _record(out_dir: Path, row: dict[str, Any]) -> None:
    row = {**row, "digest": ""}
    row["digest"] = record_digest(row)
    write_atomic(out_dir / TASKS_DIR / f"{row['task_id']}.json",
                 json.dumps(row, allow_nan=True, default=str) + "\n")


def run_sweep(tasks: Iterable[Task], out_dir: str | Path, *, client,
              retry_errors: bool = False,
              progress: Callable[[int, int], None] | None = None,
              note: Callable[[str], None] | None = None,
              ) -> tuple[list[dict[str, Any]], int]:
    """Run the tasks not yet finished in ``out_dir`` on the Dask ``client``.

    Each finished task is recorded at once (``out_dir/tasks/<id>.json``); a task that raises or
    hits a limit is recorded with its error. Tasks recorded by an earlier run are skipped (with
    ``retry_errors`` those that ended in an error run again); a record that is damaged or does
    not check out (``check_record``) is not trusted: its task runs again, and ``note`` is
    called with one line saying so.

    Raises:
        SweepError: ``out_dir/tasks`` exists and is not a folder, or no record can be written
            there (checked before any task runs), or a record cannot be written.

    Returns:
        (the rows of all the tasks, in task order; the number of tasks skipped).
    """
    from distributed import as_completed

    out_dir = Path(out_dir)
    tasks = list(tasks)
    done, notes = read_records(out_dir, tasks)
    check_records_folder(out_dir)
    for line in notes:
        if note is not None:
            note(line)
    if retry_errors:
        done = {k: r for k, r in done.items() if r.get("status") != ERROR}
    todo = {t.id: t for t in tasks if t.id not in done}
    futures = {client.submit(run_limited, t.payload(), t.limits, key=f"mdmp-task-{tid}",
                             pure=False): tid for tid, t in todo.items()}
    finished = 0
    for future in as_completed(futures):
        tid = futures[future]
        try:
            row = future.result()
        except Exception as e:  # the worker itself died or the task could not be run
            row = base_row(todo[tid].payload())
            row["error"] = f"{type(e).__name__}: {e}"
        try:
            _record(out_dir, row)
        except OSError as e:  # the disk filled or the folder went away mid-sweep
            raise SweepError(f"{out_dir / TASKS_DIR}: cannot write the record of task {tid}: "
                             f"{e.strerror or e}") from None
        done[tid] = row
        finished += 1
        if progress is not None:
            progress(finished, len(todo))
    skipped = len({t.id for t in tasks}) - len(todo)
    return [done[t.id] for t in tasks], skipped


def write_table(rows: list[dict[str, Any]], out_dir: str | Path):
    """Write the rows as ``results.parquet`` and ``results.csv`` (atomically); the DataFrame."""
    import pandas as pd

    out_dir = Path(out_dir)
    table = pd.DataFrame(rows)
    for col in table.columns:
        # A column of mixed kinds (a swept field given numbers and strings) as text, so that
        # Parquet can store it.
        if table[col].dtype == object and len({type(v) for v in table[col]}) > 1:
            table[col] = table[col].astype(str)
    buf = io.BytesIO()
    table.to_parquet(buf, index=False)
    write_atomic(out_dir / TABLE_PARQUET, buf.getvalue())
    write_atomic(out_dir / TABLE_CSV, table.to_csv(index=False))
    return table


def swept_columns(table) -> list[str]:
    """The columns that vary across the table: the scene, the parameters and the seed."""
    cols = [c for c in table.columns if c.startswith("param.")]
    cols = [c for c in ("scene", *cols, "seed") if c in table.columns]
    return [c for c in cols if table[c].astype(str).nunique() > 1]


def summary_counts(rows: list[dict[str, Any]]) -> dict[str, int]:
    """Number of rows per status."""
    counts: dict[str, int] = {}
    for row in rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    return counts


def finite(value: Any) -> bool:
    return isinstance(value, int | float) and math.isfinite(value)


__all__ = [
    "Limits",
    "SweepError",
    "Task",
    "finished_rows",
    "load_grid",
    "open_client",
    "run_limited",
    "run_sweep",
    "settings",
    "swept_columns",
    "write_table",
]
