"""Reproduce the examples of the paper and write REPRODUCTION.md with its figures.

Solves every example of the paper's "Examples and Applications" section (bundled as scenes of
``mdmp_drake.scenes``), plus the default IAS scene, the rotate_bar turnstile and the planar_bar
scene, and writes

- ``REPRODUCTION.md`` at the repository root: per example, the paper's numbers beside ours (sum y,
  sum d, obstacles moved, planning steps, times), whether the independent verifier passed, the
  plan figure, and a sentence on why ours differ;
- ``docs/reproduction/<example>_plan.png`` (and ``<example>_discs_plan.png``): the plan views;
- ``benchmarks/out/reproduce.json``: every number of every solve.

Each example is solved four ways, sequentially:

- ``paper``: the paper's two phases alone, ``solve(scene, polish_result=False, joint=False)``
  (planning phase, then Sample-Displacement);
- ``full``: the whole pipeline, ``solve(scene)``: Sample-Displacement, then the optimisation polish
  of the displacements and the joint polish of path and displacements, each kept only when the
  verifier passes and sum d drops (a scene may switch them off in its ``refinement`` settings);
- ``discs paper`` and ``discs full``: the same on ``scene_with_disc_covers(scene)``, every box and
  polygon of a movable obstacle replaced by bounding discs (the paper's spheres). The covers
  contain the shapes, so a plan that clears the discs clears the shapes too: it is also checked
  against the exact scene.

    python benchmarks/reproduce.py                      # everything (about half an hour)
    python benchmarks/reproduce.py --examples sofa ias  # some examples only
    python benchmarks/reproduce.py --no-discs           # exact shapes only
    python benchmarks/reproduce.py --report-only        # rewrite the report from the JSON

The report's generated sections sit between ``<!-- reproduce.py: KEY -->`` and
``<!-- reproduce.py: end -->`` lines (the introduction, the summary table, each comparison, each
example); a run rewrites the blocks of the examples it ran (and the comparisons whose examples
it ran all), keeps the other blocks as they were, and keeps every line outside the markers: the
sections written by hand.
"""

import argparse
import dataclasses as dc
import datetime
import importlib.metadata
import json
import math
import os
import platform
import re
import sys
import time
from pathlib import Path

from mdmp_drake import scenes
from mdmp_drake.discs import DEFAULT_MAX_ERROR, scene_with_disc_covers
from mdmp_drake.pipeline import package_version, solve
from mdmp_drake.result import json_safe, write_atomic
from mdmp_drake.scene import Disc, Scene
from mdmp_drake.verify import verify
from mdmp_drake.visualization.figures import plot_plan, save_figure

ROOT = Path(__file__).resolve().parents[1]


@dc.dataclass
class Example:
    """One example of the paper and the bundled scene that models it."""

    scene: str
    title: str
    figure: str
    # The paper's numbers (None where the paper gives none).
    sum_y: float | None = None
    sum_d: float | None = None
    moved: int | None = None
    unit: str = "m"
    # Why our numbers differ from the paper's.
    differ: str = ""
    # Said when a run is not verified (the known cause).
    on_failure: str = ""
    # Also solve with refinement.objective = moved (the fewest obstacles moved).
    fewest_moved: bool = False


EXAMPLES = [
    Example("ias_lshape_short", "L-shaped robot, shortest path", "Fig. 1(b)", 13.08, 18.52, 13,
            differ=(
                "The paper does not publish the IAS layout, the obstacle sizes or the L's "
                "dimensions; its sums are several times ours, which suggests larger obstacles "
                "or deeper overlaps. Ours is the bundled IAS layout (35 bins, chairs, tables "
                "and crates, 0.3-0.7 m across) with a 0.6 m x 0.4 m L, and a low overlap "
                "weight M_i = 1 for the shortest-path setting."),
            on_failure=(
                "On bounding discs the straight path overlaps more of the (fatter) covers, "
                "pushes propagate through the clutter, and Sample-Displacement stops at its "
                "wall-clock limit (`sample_displacement(time_limit_s=120)`) with obstacles still "
                "in collision; where it stops depends on the machine's speed and load.")),
    Example("ias_lshape_heavy", "L-shaped robot, displacements heavily penalised", "Fig. 1(c)",
            7.53, 12.12, 10,
            differ=(
                "Same layout and robot as the shortest-path run, with a high overlap weight "
                "M_i; the paper's weights and geometry are not published, so only the trend "
                "(less displacement than the shortest path) is comparable.")),
    Example("ias_dct_few", "IAS, dct robot: fewer obstacles moved", "Fig. C(a)", 1.19, 1.32, 7,
            fewest_moved=True,
            differ=(
                "Our IAS clutter is denser than the paper's (no path exists even for a robot of "
                "radius 0.15 m): every crossing pushes two obstacles per column of the grid, "
                "and pushes propagate to neighbours, so more obstacles move and the sums are "
                "larger. The weights were tuned by hand, as in the paper.")),
    Example("ias_dct_less", "IAS, dct robot: less displacement, more obstacles", "Fig. C(b)",
            1.01, 1.05, 10, fewest_moved=True,
            differ=(
                "As for the fewer-obstacles run: a denser layout than the paper's and our own "
                "weights.")),
    Example("rotation_discs", "Pure rotation, bounding spheres", "Fig. rot(b, c)", 1.01, 1.01, 2,
            unit="rad",
            differ=(
                "The block sizes are not published; ours are 0.96 m x 0.1 m blocks in a 1 m "
                "band, each covered by four discs. The sum y of a rotation is the planner's "
                "first-order estimate (overlap depth over lever arm), so it need not equal the "
                "final rotation as it does in the paper.")),
    Example("rotation_exact", "Pure rotation, exact rectangles", "Fig. rot(d)", None, 0.98, 2,
            unit="rad",
            differ=(
                "Same band and blocks as the sphere run, the overlap measured on the rectangles. "
                "The paper's 0.98 rad against 1.01 rad with spheres is the comparison to make "
                "(see the comparisons above); the bounding-disc runs here use the finer "
                "default covers (six discs per block), not rotation_discs' four.")),
    Example("sofa", "Sofa domain", "Fig. world(c)", None, None, 4,
            differ=(
                "The paper gives only the number of sofas moved (4) and a picture; ours is a "
                "6 m x 4 m room with two rows of sofas, each row blocking the room with gaps "
                "narrower than the robot.")),
    Example("ias", "IAS domain, dct disc robot, default weights", "(project default)",
            differ="Not a figure of the paper: the bundled default scene, for reference."),
    Example("rotate_bar", "Turnstile (one rotating bar)", "(project scene)", unit="rad",
            differ="Not a figure of the paper: the project's single-rotation scene.",
            on_failure=(
                "The runs on bounding discs fail when the planning phase, stalled against "
                "the row of discs, pushes through the middle of the bar near its pivot: no "
                "rotation clears a path there, so the refinement reaches its cap and the "
                "verifier rejects the plan.")),
    Example("planar_bar", "A bar that slides and turns (planar)", "(project scene)",
            differ=(
                "Not a figure of the paper, which names obstacles that both translate and rotate "
                "as future work: the project's planar scene, a tilted bar across a corridor, "
                "cheap to turn (rho = 0.2 m per rad). Its cheapest clearing turns it level "
                "(0.3 rad, cost 0.06) and slides it about 1 cm; the same bar as a translate "
                "obstacle ends at sum d 0.159 m, and as a rotate obstacle has no feasible plan "
                "(level, it still leaves less than the robot's width on each side); see "
                "`tests/test_planar.py`.")),
]

#: Displacements (m or rad) above which an obstacle counts in the "moved > 1 mm" column: the
#: polishes minimise a smoothed |d| and can leave obstacles displaced by a fraction of a millimetre,
#: which ``Result.moved`` counts as moved.
MOVED_TOL = 1e-3

#: The variants solved per example: (key, on disc covers, polish and joint polish).
VARIANTS = [("paper", False, False), ("full", False, True), ("discs paper", True, False),
            ("discs full", True, True)]
#: The variant solved with refinement.objective = moved, for the examples that ask for it.
FEWEST = "fewest moved"
#: Row labels of the variants in an example's table.
LABELS = {"paper": "ours: paper's refinement only", "full": "ours: + polish + joint polish",
          "discs paper": "ours, bounding discs: refinement only",
          "discs full": "ours, bounding discs: + polish + joint polish",
          FEWEST: "ours: full pipeline, objective moved (fewest moved)"}


# ------------------------------------------------------------------------------------------------
# Solving
# ------------------------------------------------------------------------------------------------


def has_non_disc_obstacle(scene: Scene) -> bool:
    return any(not isinstance(s, Disc) for o in scene.movable() for s in o.geometry)


def disc_count(scene: Scene) -> int:
    return sum(len(o.geometry) for o in scene.movable())


def summarise(scene: Scene, result, wall_s: float) -> dict:
    t = result.timings
    moved_sampling = sum(1 for o in result.obstacles if getattr(o, "d_sampling", 0.0) > 0)
    return {
        "status": result.status, "feasible": bool(result.feasible),
        "message": result.message,
        "sum_y": result.sum_y, "sum_d": result.sum_d,
        "sum_d_sampling": result.sum_d_sampling,
        "sum_d_polish": getattr(result, "sum_d_polish", None),
        "moved": result.moved, "moved_1mm": sum(1 for o in result.obstacles if o.d > MOVED_TOL),
        "moved_sampling": moved_sampling, "touched": result.touched,
        "steps": t.steps, "planning_s": t.planning_s, "refinement_s": t.refinement_s,
        "polish_s": t.polish_s, "joint_s": getattr(t, "joint_s", 0.0), "verify_s": t.verify_s,
        "total_s": t.total_s, "wall_s": wall_s,
        "violations": len(result.violations),
        "displacements": {o.name: o.displacement for o in result.obstacles if o.d > 0},
    }


def run_example(ex: Example, *, discs: bool, fig_dir: Path, report_dir: Path, log) -> dict:
    scene = scenes.load(ex.scene)
    covered = scene_with_disc_covers(scene) if discs and has_non_disc_obstacle(scene) else None
    out = {"example": dc.asdict(ex), "weights": dc.asdict(scene.weights),
           "planner": dc.asdict(scene.planner), "refinement": dc.asdict(scene.refinement),
           "robot": {"model": scene.robot.model, "shapes": len(scene.robot.geometry)},
           "obstacles": len(scene.obstacles), "variants": {}, "figures": {}}
    if covered is not None:
        out["discs"] = {"max_error": DEFAULT_MAX_ERROR, "shapes": disc_count(scene),
                        "discs": disc_count(covered)}
    variants = VARIANTS + ([(FEWEST, False, True)] if ex.fewest_moved else [])
    for key, on_discs, polished in variants:
        if on_discs and covered is None:
            continue
        sc = covered if on_discs else scene
        kwargs = {} if polished else {"polish_result": False, "joint": False}
        if key == FEWEST:
            kwargs = {"objective": "moved"}
        log(f"  {ex.scene:<18} {key:<12} ...")
        t0 = time.perf_counter()
        result = solve(sc, **kwargs)
        wall = time.perf_counter() - t0
        row = summarise(sc, result, wall)
        if on_discs and result.reached_goal:
            # The covers contain the shapes: the plan must also be feasible for the exact scene.
            check = verify(scene, result.trajectory, result.displacements())
            row["feasible_exact"] = bool(check.feasible)
        out["variants"][key] = row
        log(f"  {ex.scene:<18} {key:<12} {row['status']:<10} sum y {row['sum_y']:.3f}  "
            f"sum d {row['sum_d']:.3f}  moved {row['moved']}  {wall:.1f} s")
        if polished and key != FEWEST:
            name = f"{ex.scene}_discs_plan.png" if on_discs else f"{ex.scene}_plan.png"
            title = (f"{ex.scene}{' (bounding discs)' if on_discs else ''} — "
                     f"Σy = {result.sum_y:.3f}, Σd = {result.sum_d:.3f} {ex.unit}, "
                     f"moved = {result.moved}"
                     + ("" if result.feasible else f" ({result.status})"))
            fig = plot_plan(sc, result, title=title)
            save_figure(fig, fig_dir / name)
            out["figures"][key] = Path(os.path.relpath(fig_dir / name, report_dir)).as_posix()
    return out


# ------------------------------------------------------------------------------------------------
# The report
# ------------------------------------------------------------------------------------------------


def _num(v, digits: int = 3) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float) and not math.isfinite(v):
        return "—"
    return f"{v:.{digits}f}"


def _secs(v) -> str:
    return "—" if v is None else f"{v:.1f}"


def _weights_line(w: dict) -> str:
    return (f"M_u = {w['M_u']}, M_x = {w['M_x']}, M_i = {w['M_i']:g}, M_g = {w['M_g']}, "
            f"huber_delta = {w['huber_delta']:g}")


def _variant_table(entry: dict) -> list[str]:
    ex = entry["example"]
    unit = ex["unit"]
    lines = [
        f"| run | Σy ({unit}) | Σd ({unit}) | moved | moved > 1 mm | touched | steps | "
        "planning s | refinement s | polish s | joint s | verify s | total s | verified |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    if any(ex[k] is not None for k in ("sum_y", "sum_d", "moved")):
        lines.append(f"| paper ({ex['figure']}) | {_num(ex['sum_y'], 2)} | {_num(ex['sum_d'], 2)}"
                     f" | {_num(ex['moved'])} | — | — | — | — | — | — | — | — | — | — |")
    for key, row in entry["variants"].items():
        verified = "yes" if row["feasible"] else f"**no** ({row['status']})"
        if "feasible_exact" in row:
            verified += " (exact: " + ("yes" if row["feasible_exact"] else "**no**") + ")"
        lines.append(
            f"| {LABELS[key]} | {_num(row['sum_y'])} | {_num(row['sum_d'])} | {row['moved']} | "
            f"{row['moved_1mm']} | {row['touched']} | {row['steps']} | "
            f"{_secs(row['planning_s'])} | "
            f"{_secs(row['refinement_s'])} | {_secs(row['polish_s'])} | "
            f"{_secs(row['joint_s'])} | {_secs(row['verify_s'])} | {_secs(row['total_s'])} | "
            f"{verified} |")
    return lines


def _get(entries: dict, scene: str, variant: str = "full") -> dict | None:
    e = entries.get(scene)
    return None if e is None else e["variants"].get(variant)


def _lshape(entries: dict) -> list[str]:
    out = []
    for variant, what in (("paper", "the paper's refinement alone"),
                          ("full", "the full pipeline")):
        s, h = _get(entries, "ias_lshape_short", variant), _get(entries, "ias_lshape_heavy",
                                                                 variant)
        if s and h:
            holds = h["sum_d"] < s["sum_d"]
            out.append(
                f"- **Shortest path vs heavy penalty (L-shaped robot, {what}).** Heavy penalty: "
                f"Σd = {h['sum_d']:.3f} m, {h['moved']} moved; shortest path: Σd = "
                f"{s['sum_d']:.3f} m, {s['moved']} moved. "
                + ("As in the paper, penalising displacement lowers the total displacement."
                   if holds else
                   "Unlike the paper, the heavy-penalty run does not displace less here."))
    return out


def _few_less(entries: dict) -> list[str]:
    out = []
    for variant, what in (("paper", "the paper's refinement alone"),
                          ("full", "the full pipeline")):
        f, le = _get(entries, "ias_dct_few", variant), _get(entries, "ias_dct_less", variant)
        if f and le:
            shows = f["moved"] < le["moved"] and f["sum_d"] > le["sum_d"]
            shows_1mm = f["moved_1mm"] < le["moved_1mm"]
            out.append(
                f"- **Fewer obstacles vs less displacement (dct robot, {what}).** "
                f"ias_dct_few: {f['moved']} moved ({f['moved_1mm']} by more than 1 mm), Σd = "
                f"{f['sum_d']:.3f} m; ias_dct_less: {le['moved']} moved ({le['moved_1mm']} by "
                f"more than 1 mm), Σd = {le['sum_d']:.3f} m. "
                + ("This shows the paper's point: the smaller total displacement moves more "
                   "obstacles, so minimum displacement does not imply the minimum number moved"
                   + ("." if shows_1mm else
                      " (counting only displacements above 1 mm, it does not).")
                   if shows else
                   "This pair does not show the paper's point (the run that moves more "
                   "obstacles does not displace less in total)."))
    return out


def _fewest(entries: dict) -> list[str]:
    """The objective moved beside the default objective, on the Fig. C pair."""
    out = []
    for name in ("ias_dct_few", "ias_dct_less"):
        full, few = _get(entries, name), _get(entries, name, FEWEST)
        if not (full and few):
            continue
        fewer = full["moved"] - few["moved"]
        out.append(
            f"- **Fewest moved vs least displacement ({name}, the full pipeline).** Objective "
            f"displacement: {full['moved']} moved ({full['moved_1mm']} by more than 1 mm), "
            f"Σd = {full['sum_d']:.3f} m; objective moved (`--objective moved`): "
            f"{few['moved']} moved ({few['moved_1mm']}), Σd = {few['sum_d']:.3f} m. "
            + (f"The objective moves {fewer} fewer obstacle{'s' if fewer != 1 else ''}"
               if fewer > 0 else "On this path the objective moves no fewer obstacles")
            + (f", but {few['moved_1mm']} against {full['moved_1mm']} above 1 mm: what it "
               "removes are sub-millimetre displacements the default objective leaves (the "
               "snap drops those only where the verifier agrees)"
               if fewer > 0 and few["moved_1mm"] >= full["moved_1mm"] else "")
            + (f"; Σd {few['sum_d'] - full['sum_d']:+.3f} m"
               + (" (its rounds on the joint polish's path lower Σd as well)"
                  if few["sum_d"] < full["sum_d"] else "")
               + ". The obstacles the path overlaps must move, so on one path the count "
               f"cannot fall below *touched* ({few['touched']})."))
    return out


def _rotation(entries: dict) -> list[str]:
    out = []
    for variant, what in (("paper", "the paper's refinement alone"),
                          ("full", "the full pipeline")):
        d, e = _get(entries, "rotation_discs", variant), _get(entries, "rotation_exact", variant)
        if d and e:
            holds = e["sum_d"] <= d["sum_d"] + 1e-9
            why = ""
            if not holds and abs(e["sum_d"] - e["sum_y"]) < 1e-9:
                why = (" The exact run's rotation is the planning phase's first-order estimate "
                       "itself (overlap depth over the contact's lever arm about the pivot), "
                       "which was already clear, so Sample-Displacement kept it: for a contact "
                       "near a block's end the lever arm is short and the estimate overshoots, "
                       "and the sampling only ever grows a displacement.")
            out.append(
                f"- **Bounding spheres vs exact rectangles (rotation, {what}).** Exact: "
                f"{e['sum_d']:.3f} rad, discs: {d['sum_d']:.3f} rad (paper: 0.98 and 1.01). "
                + ("As in the paper, the exact shapes need no more rotation than the spheres, and "
                   "the spheres are a close approximation."
                   if holds else "Here the exact shapes needed more rotation than the spheres."
                   + why))
    return out


def _sofa(entries: dict) -> list[str]:
    so = _get(entries, "sofa")
    return [f"- **Sofa domain.** {so['moved']} pieces moved (paper: 4), Σd = "
            f"{so['sum_d']:.3f} m."] if so else []


#: The comparisons the paper draws: (block key, the examples it needs, its sentences).
FINDINGS = [("lshape", ("ias_lshape_short", "ias_lshape_heavy"), _lshape),
            ("few-less", ("ias_dct_few", "ias_dct_less"), _few_less),
            ("fewest-moved", ("ias_dct_few", "ias_dct_less"), _fewest),
            ("rotation", ("rotation_discs", "rotation_exact"), _rotation),
            ("sofa", ("sofa",), _sofa)]


def _intro() -> list[str]:
    return [
        "# Reproduction of the paper's examples",
        "",
        "Thomas & Mastrogiovanni, *Minimum Displacement Motion Planning for Movable Obstacles*: "
        "every example of the section \"Examples and Applications\", solved with this package "
        "by `python benchmarks/reproduce.py` (each example's section says when, and with which "
        "versions); the raw numbers of a run are in `benchmarks/out/reproduce.json`.",
        "",
        "Σy is the planning phase's total overlap (for a rotation, the first-order rotation that "
        "clears it), Σd the total displacement of the final plan (weights c_i = 1), *moved* the "
        "obstacles with a non-zero displacement (`Result.moved`), *moved > 1 mm* those displaced "
        "by more than 1 mm (the polishes can leave sub-millimetre displacements that "
        "`Result.moved` counts), and *touched* those the planned path overlaps. "
        "*steps* counts receding-horizon steps; times are wall-clock seconds, sequential, one "
        "solve at a time. *verified* is the independent verifier (`mdmp_drake.verify`, "
        "Definition 1 of the paper on the continuous path); for the bounding-disc runs it is "
        "also applied to the plan against the exact shapes.",
        "",
        "Runs per example: *paper's refinement only* is the paper's method, the planning phase "
        "then Sample-Displacement (`solve(scene, polish_result=False, joint=False)`); *+ polish + "
        "joint polish* adds the optimisation of the displacements and then of path and "
        "displacements together, each kept only when verified and better (`solve(scene)`); the "
        "*bounding discs* runs solve `scene_with_disc_covers(scene)`, every box and polygon "
        f"replaced by discs that contain it (at most {DEFAULT_MAX_ERROR} m of excess), the "
        "paper's sphere approximation. On the Fig. C pair, *objective moved* is "
        "`solve(scene, objective=\"moved\")`: the fewest obstacles moved, ties broken by Σd "
        "(`mdmp_drake.multistart`).",
        "",
        "The paper publishes neither its scene geometry nor its weights (they were tuned by "
        "trial and error, as ours were), so our scenes are reconstructions from the figures and "
        "the text, and the absolute numbers are not expected to match: the comparisons within "
        "an example pair (shortest path vs heavy penalty, fewer vs less, spheres vs exact) are "
        "the reproducible part.",
        "",
        "The sections between `<!-- reproduce.py: ... -->` markers are written by "
        "`benchmarks/reproduce.py` (a run of some examples rewrites theirs and keeps the "
        "others'); everything outside the markers is written by hand and kept.",
    ]


def _summary_row(name: str, e: dict) -> str:
    ex = e["example"]
    paper = (f"{_num(ex['sum_y'], 2)} → {_num(ex['sum_d'], 2)}, {_num(ex['moved'])}"
             if any(ex[k] is not None for k in ("sum_y", "sum_d", "moved")) else "—")
    p, f = e["variants"].get("paper"), e["variants"].get("full")
    ours_p = (f"{p['sum_y']:.3f} → {p['sum_d']:.3f}, {p['moved']} ({p['moved_1mm']})"
              if p else "—")
    ours_f = (f"{f['sum_d']:.3f}, {f['moved']} ({f['moved_1mm']})" if f else "—")
    ok = all(v["feasible"] for v in e["variants"].values())
    return (f"| [{name}](#{name.replace('_', '-')}) | {ex['figure']} | {paper} | "
            f"{ours_p} | {ours_f} | {'all' if ok else '**not all**'} |")


SUMMARY_HEAD = [
    "## Summary", "", "Moved counts in parentheses: obstacles displaced by more than 1 mm.", "",
    "| example | paper | paper Σy → Σd, moved | ours: refinement only Σy → Σd, moved | "
    "ours: full Σd, moved | verified |",
    "|---|---|---|---|---|---|"]


def _summary(entries: dict, old: str | None) -> list[str]:
    """The summary table: this run's rows, and the earlier rows of the examples not run."""
    rows = {name: _summary_row(name, e) for name, e in entries.items()}
    for line in (old or "").splitlines():
        m = re.match(r"^\| \[([^\]]+)\]\(", line)
        if m and m.group(1) not in rows:
            rows[m.group(1)] = line
    order = [e.scene for e in EXAMPLES]
    names = sorted(rows, key=lambda n: order.index(n) if n in order else len(order))
    return SUMMARY_HEAD + [rows[n] for n in names]


def _example_section(name: str, e: dict) -> list[str]:
    ex = e["example"]
    where = ("not in the paper" if ex["figure"].startswith("(") else f"paper {ex['figure']}")
    n_shapes, n_obst = e["robot"]["shapes"], e["obstacles"]
    lines = [f"## {name}", "", f"**{ex['title']}** — {where}. "
             f"Scene `mdmp_drake/scenes/{name}.yaml`: {e['robot']['model']} robot "
             f"({n_shapes} shape{'s' if n_shapes != 1 else ''}), "
             f"{n_obst} obstacle{'s' if n_obst != 1 else ''}. "
             f"Weights: {_weights_line(e['weights'])}; "
             f"horizon {e['planner']['horizon']}, Delta {e['refinement']['delta']:g}.", ""]
    meta = e.get("meta")
    if meta:
        lines += [f"Solved on {meta['date']} (mdmp_drake {meta['version']}, Drake "
                  f"{meta['drake']}, Python {meta['python']}, {meta['cpus']} CPUs, "
                  f"{meta['machine']}).", ""]
    if "discs" in e:
        k = e["discs"]["shapes"]
        lines += [f"Bounding discs: {k} obstacle shape{'s' if k != 1 else ''} "
                  f"become{'s' if k == 1 else ''} {e['discs']['discs']} discs.", ""]
    lines += _variant_table(e)
    lines += ["", f"Why ours differ: {ex['differ']}", ""]
    for key, label in (("full", "plan"), ("discs full", "plan on bounding discs")):
        fig = e["figures"].get(key)
        if fig:
            lines += [f"![{name} {label}]({fig})", ""]
    bad = [k for k, v in e["variants"].items() if not v["feasible"]]
    for k in bad:
        lines += [f"Run *{k}* not verified: {e['variants'][k]['message']}", ""]
    if bad and ex["on_failure"]:
        lines += [ex["on_failure"], ""]
    return lines


def report_blocks(entries: dict, old: dict[str, str]) -> dict[str, str]:
    """The generated blocks of the report for ``entries`` (block key -> markdown); ``old``:
    the blocks of the report as it stands (the summary keeps the rows of examples not run)."""
    blocks = {"intro": "\n".join(_intro()),
              "summary": "\n".join(_summary(entries, old.get("summary")))}
    blocks["findings"] = "## What the comparisons show"
    for key, needs, sentences in FINDINGS:
        if all(n in entries for n in needs):
            blocks[f"findings {key}"] = "\n".join(sentences(entries))
    for name, e in entries.items():
        blocks[f"example {name}"] = "\n".join(_example_section(name, e)).rstrip()
    return blocks


#: Marker lines around a generated block: the block's key is the rest of the begin line.
BEGIN, END = "<!-- reproduce.py: ", "<!-- reproduce.py: end -->"


def split_report(text: str) -> list[tuple[str | None, str]]:
    """The report as (block key, text) pieces in order; key None for text written by hand."""
    pieces: list[tuple[str | None, str]] = []
    key, buf = None, []
    for line in text.splitlines():
        if line == END and key is not None:
            pieces.append((key, "\n".join(buf).strip("\n")))
            key, buf = None, []
        elif line.startswith(BEGIN) and line.endswith(" -->") and key is None:
            if buf:
                pieces.append((None, "\n".join(buf)))
            key, buf = line[len(BEGIN):-4], []
        else:
            buf.append(line)
    if key is not None:
        raise ValueError(f"generated block {key!r} has no end marker ({END})")
    if buf:
        pieces.append((None, "\n".join(buf)))
    return pieces


def merge_report(old_text: str | None, blocks: dict[str, str]) -> str:
    """The report with ``blocks`` in place: each block replaces the old one of its key, new
    keys follow the last generated block, and text outside the markers stays as it was."""
    pieces = [(k, blocks.get(k, v) if k else v)
              for k, v in (split_report(old_text) if old_text else [])]
    for key, text in blocks.items():
        if any(k == key for k, _ in pieces):
            continue
        generated = [i for i, (k, _) in enumerate(pieces) if k is not None]
        group = [i for i in generated if pieces[i][0].split()[0] == key.split()[0]]
        at = (group or generated or [len(pieces) - 1])[-1] + 1
        pieces.insert(at, (key, text))
    out = [v if k is None else f"{BEGIN}{k} -->\n\n{v}\n\n{END}" for k, v in pieces]
    return "\n".join(out).rstrip() + "\n"


def write_report(entries: dict, path: Path) -> None:
    """Write the generated blocks for ``entries`` into the report at ``path``, keeping its
    other blocks and everything written by hand."""
    old_text = path.read_text(encoding="utf-8") if path.exists() else None
    old = {k: v for k, v in split_report(old_text or "") if k is not None}
    write_atomic(path, merge_report(old_text, report_blocks(entries, old)))


# ------------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", nargs="*", default=None,
                    help="examples to run (default: all): " + ", ".join(e.scene for e in EXAMPLES))
    ap.add_argument("--no-discs", action="store_true", help="skip the bounding-disc runs")
    ap.add_argument("--report", default=str(ROOT / "REPRODUCTION.md"))
    ap.add_argument("--figures", default=str(ROOT / "docs" / "reproduction"))
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "out" / "reproduce.json"))
    ap.add_argument("--report-only", action="store_true",
                    help="solve nothing: rewrite the report from the JSON of an earlier run")
    args = ap.parse_args(argv)
    if args.report_only:
        data = json.loads(Path(args.json).read_text())
        texts = {e.scene: dc.asdict(e) for e in EXAMPLES}
        for name, entry in data["examples"].items():
            entry["example"] = texts.get(name, entry["example"])
        write_report(data["examples"], Path(args.report))
        print(f"wrote {args.report} from {args.json}")
        return 0
    chosen = EXAMPLES
    if args.examples is not None:
        known = {e.scene for e in EXAMPLES}
        unknown = sorted(set(args.examples) - known)
        if unknown:
            ap.error(f"unknown examples {unknown} (known: {', '.join(sorted(known))})")
        chosen = [e for e in EXAMPLES if e.scene in args.examples]
    fig_dir = Path(args.figures).resolve()
    fig_dir.mkdir(parents=True, exist_ok=True)

    def log(msg: str) -> None:
        print(msg, flush=True)

    try:
        drake_version = importlib.metadata.version("drake")
    except importlib.metadata.PackageNotFoundError:
        drake_version = "?"
    meta = {"date": datetime.date.today().isoformat(), "version": package_version(),
            "drake": drake_version, "python": platform.python_version(),
            "machine": platform.machine(), "cpus": os.cpu_count(), "argv": sys.argv[1:]}
    entries: dict[str, dict] = {}
    t0 = time.perf_counter()
    for ex in chosen:
        entries[ex.scene] = run_example(ex, discs=not args.no_discs, fig_dir=fig_dir,
                                        report_dir=Path(args.report).resolve().parent, log=log)
        entries[ex.scene]["meta"] = meta
        # Write as we go, so that an interrupted run leaves what it had.
        meta["wall_s"] = time.perf_counter() - t0
        write_atomic(Path(args.json), json.dumps(json_safe({"meta": meta, "examples": entries}),
                                                 indent=1, allow_nan=False) + "\n")
    # Only the examples run are rewritten; the report keeps the others' sections.
    write_report(entries, Path(args.report))
    log(f"wrote {args.report}, {args.json} and figures in {fig_dir} "
        f"({time.perf_counter() - t0:.0f} s)")
    return 0 if all(v["feasible"] for e in entries.values() for v in e["variants"].values()) \
        else 1


if __name__ == "__main__":
    raise SystemExit(main())
