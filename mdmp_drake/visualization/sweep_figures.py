"""Figures of a sweep's results table and of a tuning study's trials (matplotlib, no pyplot)."""

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from mdmp_drake.wording import counted

#: Marker of each task status in the sweep summary (the colour is the scene's).
STATUS_MARKERS = {"feasible": "o", "infeasible": "^", "failed": "s", "error": "X"}
#: The stage timings of a task row whose sum is the solve time plotted (the process's start-up,
#: imports and scene loading are in ``wall_s`` only).
STAGE_COLUMNS = ("planning_s", "refinement_s", "polish_s", "joint_s", "verify_s")
#: The panels of each column of the summary: (row key, axis label).
PANELS = (("sum_d", "Σd (verified)"), ("stage_sum_s", "solve [s]\n(sum of stage timings)"),
          ("wall_s", "wall [s]\n(process start-up included)"))


def _axis_values(column) -> tuple[np.ndarray, list[str] | None]:
    """Positions on the x axis: the numbers themselves, or category indices with their labels."""
    try:
        return column.astype(float).to_numpy(), None
    except (TypeError, ValueError):
        labels = sorted(column.astype(str).unique())
        index = {v: i for i, v in enumerate(labels)}
        return np.array([index[v] for v in column.astype(str)], float), labels


def stage_sum(table) -> np.ndarray:
    """Each row's solve time: the sum of its stage timings (NaN where a row has none)."""
    present = [c for c in STAGE_COLUMNS if c in table.columns]
    if not present:
        return np.full(len(table), np.nan)
    return table[present].astype(float).to_numpy().sum(axis=1)


def scene_colors(scenes) -> dict[str, tuple]:
    """A distinct colour per scene name, in sorted order."""
    from matplotlib import colormaps

    names = sorted({str(s) for s in scenes})
    cmap = colormaps["tab10" if len(names) <= 10 else "turbo"]
    if len(names) <= 10:
        return {n: cmap(i) for i, n in enumerate(names)}
    return {n: cmap(0.05 + 0.9 * i / (len(names) - 1)) for i, n in enumerate(names)}


def plot_sweep(table, swept: list[str]) -> Figure:
    """Sum d, solve time and wall time against each swept parameter, one column of three panels
    each; every task a point coloured by its scene and shaped by its status.

    The solve time is the sum of the row's stage timings (``STAGE_COLUMNS``: the solve inside
    the task's process); the wall time, apart, also holds the process's start-up and imports.

    Args:
        table: the sweep's results (a pandas DataFrame with ``scene``, ``status``, ``sum_d``,
            ``wall_s`` and the stage timings).
        swept: the columns to plot against; none gives one column against the task index.
    """
    columns = swept or ["task"]
    fig = Figure(figsize=(max(4.5, 3.8 * len(columns)), 7.5), layout="constrained")
    axes = fig.subplots(len(PANELS), len(columns), squeeze=False, sharex="col")
    values = {"sum_d": table["sum_d"].astype(float).to_numpy(), "stage_sum_s": stage_sum(table),
              "wall_s": table["wall_s"].astype(float).to_numpy()}
    scenes = (table["scene"].astype(str).to_numpy() if "scene" in table.columns
              else np.full(len(table), "?"))
    colors = scene_colors(scenes)
    statuses = table["status"].astype(str).to_numpy()
    for j, col in enumerate(columns):
        if col == "task":
            x, labels = np.arange(len(table), dtype=float), None
        else:
            x, labels = _axis_values(table[col])
        for i, (key, name) in enumerate(PANELS):
            ax = axes[i, j]
            for scene, color in colors.items():
                for status in sorted(set(statuses)):
                    rows = (scenes == scene) & (statuses == status)
                    if rows.any():
                        ax.scatter(x[rows], values[key][rows], color=color, s=26, alpha=0.85,
                                   marker=STATUS_MARKERS.get(status, "D"), edgecolors="none")
            ax.set_ylabel(name)
            ax.grid(True, linewidth=0.4, alpha=0.5)
            if labels is not None:
                ax.set_xticks(range(len(labels)), labels)
                ax.margins(x=0.2)
            elif col != "task" and np.issubdtype(table[col].dtype, np.integer):
                ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        axes[-1, j].set_xlabel(col.removeprefix("param."))
    handles = [Line2D([], [], marker="o", color=c, linestyle="none", markersize=7, label=s)
               for s, c in colors.items()]
    handles += [Line2D([], [], marker=STATUS_MARKERS.get(s, "D"), color="0.35", linestyle="none",
                       markersize=7, label=s) for s in sorted(set(statuses))]
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 6),
               frameon=False)
    fig.suptitle(f"sweep: {counted(len(table), 'task')} (colour: scene, marker: status)")
    return fig


def plot_trials(values: list[float], *, default: float | None = None,
                penalty: float | None = None) -> Figure:
    """A tuning study: each trial's objective and the best so far.

    Args:
        values: objective (verified sum d, or the penalty) of each trial, in trial order.
        default: the objective of the scene's own weights, drawn as a reference line.
        penalty: the value infeasible trials get; those trials are drawn as crosses.
    """
    v = np.asarray(values, float)
    fig = Figure(figsize=(7.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    n = np.arange(len(v))
    bad = np.isclose(v, penalty) if penalty is not None else np.zeros(len(v), bool)
    ax.scatter(n[~bad], v[~bad], color=(0.1, 0.45, 0.8), s=24, label="trial (feasible)")
    if bad.any():
        ax.scatter(n[bad], np.full(bad.sum(), np.nanmin(v) if (~bad).any() else 0.0),
                   marker="x", color=(0.8, 0.1, 0.1), label="infeasible (penalised)")
    shown = np.where(bad, np.inf, v)
    ax.step(n, np.minimum.accumulate(shown), where="post", color="black", label="best so far")
    if default is not None:
        ax.axhline(default, color=(0.5, 0.5, 0.5), linestyle="--", label="scene's weights")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("trial")
    ax.set_ylabel("Σd (verified)")
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.legend(fontsize=8)
    return fig


__all__ = ["plot_sweep", "plot_trials", "scene_colors", "stage_sum"]
