"""Multi-start solve: the whole pipeline once per guide route, keeping the best verified plan.

The receding-horizon planning phase is local: it commits to the corridor that its warm start and
the goal pull first find, and the refinement and the polishes only improve the displacements
along that corridor. Here the planner's goal pull follows, in each start, another route of the
guide (``mdmp_drake.guide.Guide.routes``: routes that differ in the gaps they take); start 1 is
the single solve (the guide's field, the goal when in sight). Each start is a whole solve
(planning, refinement, polishes, the closed loop) in a worker process, given the scene's text
and its route index, so it depends on nothing but those and the seed: the result is the same for
any number of workers and any finishing order. The plan kept is the verified one with the lowest
sum d (ties: fewer obstacles moved, then the lower route index), else start 1's; every start is
recorded in ``Result.starts`` and the message says which was kept and why.
"""

import concurrent.futures as cf
import multiprocessing
import os
import time
from collections.abc import Callable

from mdmp_drake.guide import guide_for
from mdmp_drake.loader import load_scene_string
from mdmp_drake.progress import RepeatedLogs
from mdmp_drake.result import FEASIBLE, Result, StartRecord
from mdmp_drake.scene import Scene
from mdmp_drake.wording import counted

#: A whole solve of a scene with the goal pull on a route: (scene, route) -> Result. It travels
#: to the worker processes, so it must pickle (a module-level function or a partial of one).
SolveRoute = Callable[[Scene, int], Result]


def route_count(scene: Scene, starts: int) -> int:
    """How many of ``starts`` starts the scene has distinct routes for (at least 1)."""
    guide = guide_for(scene)
    if starts <= 1 or not guide.reachable(scene.start):
        return 1
    return 1 + len(guide.routes(scene.start, starts - 1))


def default_workers(n: int) -> int:
    """Worker processes for n starts: one per start, at most one per CPU this process may use."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(n, cpus))


def multi_start(scene: Scene, solve_route: SolveRoute, starts: int, *,
                workers: int | None = None) -> Result:
    """Solve ``scene`` once per route, up to ``starts`` routes (see the module docstring).

    Args:
        scene: a validated scene.
        solve_route: the whole solve of one start (picklable).
        starts: how many starts (routes) at most.
        workers: processes solving starts at once, this one included (default
            ``default_workers``); 1 solves the starts one after another in this process.

    Returns:
        the kept start's Result, with every start in ``Result.starts``.
    """
    t0, sent = time.perf_counter(), time.time()
    n = route_count(scene, starts)
    routes = list(range(1, n + 1))
    text = scene.to_yaml()
    workers = default_workers(n) if workers is None else max(1, int(workers))
    if workers == 1 or n == 1:
        ran = [_solve_start(solve_route, text, r) for r in routes]
    else:
        # This process is one of the workers: it solves route 1 while the pool (started
        # first, since starting its processes takes seconds) solves the others.
        context = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=min(workers, n) - 1, mp_context=context) as pool:
            rest = pool.map(_solve_start, [solve_route] * (n - 1), [text] * (n - 1), routes[1:])
            ran = [_solve_start(solve_route, text, 1), *rest]
    for route, (_, _, _, logs) in zip(routes, ran, strict=True):
        RepeatedLogs.replay(logs, f"in route {route}")
    done = [(r, w) for r, w, _, _ in ran]
    return _keep(done, starts, time.perf_counter() - t0,
                 began=[b - sent for _, _, b, _ in ran], workers=min(workers, n))


def _solve_start(solve_route: SolveRoute, text: str, route: int
                 ) -> tuple[Result, float, float, dict]:
    """One start, from the scene's text (in a worker process, or in this one): its Result, its
    solve time (s), when it began (``time.time()``, comparable across processes) and the
    counts of Drake's log messages it held back (``RepeatedLogs``; none in this process when
    a RepeatedLogs around the multi-start takes them first)."""
    began = time.time()
    scene = load_scene_string(text, source="<multi-start scene>", warn=False)
    t = time.perf_counter()
    with RepeatedLogs() as logs:  # Drake's repeated warnings, once each with their count
        result = solve_route(scene, route)
    return result, time.perf_counter() - t, began, dict(logs.counts)


def _keep(done: list[tuple[Result, float]], starts: int, wall_s: float, *,
          began: list[float] | None = None, workers: int = 1) -> Result:
    """The verified start with the lowest sum d (ties: fewer moved, then the lower route),
    else start 1's; the message says which and why, and (``began``: seconds from the
    multi-start's beginning to each start's, in ``workers`` processes) where the wall clock
    went."""
    results = [r for r, _ in done]
    records = [StartRecord(k + 1, r.sum_y, r.sum_d, r.moved, r.status, w)
               for k, (r, w) in enumerate(done)]
    def rank(k: int) -> tuple:
        r = results[k]
        return (0, r.sum_d, r.moved, k) if r.status == FEASIBLE else (1, 0.0, 0, k)

    best = min(range(len(results)), key=rank)
    n_verified = sum(r.status == FEASIBLE for r in results)
    if not n_verified:
        why = "no start gave a verified plan; route 1's"
    elif n_verified == 1:
        why = "the only verified plan"
    else:
        why = f"the lowest verified sum d, {results[best].sum_d:.4f}"
        if best > 0 and results[0].status == FEASIBLE:
            why += f", against route 1's {results[0].sum_d:.4f}"
    results[best].starts = records
    records[best].kept = True
    kept = results[best]
    kept.timings.total_s = wall_s
    of = f"{len(records)}" + (f" (of {starts} asked: the guide found no more distinct routes)"
                              if len(records) < starts else "")
    kept.message = (f"starts: route {best + 1} of {of} kept ({why})"
                    f"{_where_time_went(done, wall_s, began, workers)}; {kept.message}")
    return kept


def _where_time_went(done: list[tuple[Result, float]], wall_s: float,
                     began: list[float] | None, workers: int) -> str:
    """", 3 routes solved in 32.8 s together in 2 processes, 25.8 s of wall clock: route 1
    here from 0.3 s, routes 2 and 3 in 1 worker process from 7.7 s and 19.1 s (its start-up,
    then one after another)", or "" without ``began``."""
    if began is None or len(done) < 2:
        return ""
    solving = sum(w for _, w in done)
    text = (f", {counted(len(done), 'route')} solved in {solving:.1f} s together in "
            f"{counted(workers, 'process', 'processes')}, {wall_s:.1f} s of wall clock")
    if workers < 2:
        return text + " (one after another)"
    others = ", ".join(f"{b:.1f} s" for b in began[1:])
    pool = workers - 1
    rest = {2: "route 2", 3: "routes 2 and 3"}.get(len(done), f"routes 2 to {len(done)}")
    return (text + f": route 1 here from {began[0]:.1f} s, {rest} in "
            f"{counted(pool, 'worker process', 'worker processes')} from {others} (worker "
            f"start-up, then {'one after another' if pool < len(done) - 1 else 'at once'})")
