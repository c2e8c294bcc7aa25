"""Figures of a sweep's results table and of a tuning study's trials (matplotlib, no pyplot)."""

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

#: Colour of each task status in the sweep summary.
STATUS_COLORS = {"feasible": (0.1, 0.55, 0.2), "infeasible": (0.9, 0.55, 0.0),
                 "failed": (0.8, 0.1, 0.1), "error": (0.35, 0.35, 0.35)}


def _axis_values(column) -> tuple[np.ndarray, list[str] | None]:
    """Positions on the x axis: the numbers themselves, or category indices with their labels."""
    try:
        return column.astype(float).to_numpy(), None
    except (TypeError, ValueError):
        labels = sorted(column.astype(str).unique())
        index = {v: i for i, v in enumerate(labels)}
        return np.array([index[v] for v in column.astype(str)], float), labels


def plot_sweep(table, swept: list[str]) -> Figure:
    """Sum d and solve time against each swept parameter, one column of two panels each.

    Args:
        table: the sweep's results (a pandas DataFrame with ``status``, ``sum_d``, ``wall_s``).
        swept: the columns to plot against; none gives one column against the task index.
    """
    columns = swept or ["task"]
    fig = Figure(figsize=(max(4.0, 3.6 * len(columns)), 6.0), layout="constrained")
    axes = fig.subplots(2, len(columns), squeeze=False)
    for j, col in enumerate(columns):
        if col == "task":
            x, labels = np.arange(len(table), dtype=float), None
        else:
            x, labels = _axis_values(table[col])
        for status, color in STATUS_COLORS.items():
            rows = (table["status"] == status).to_numpy()
            if not rows.any():
                continue
            for i, (key, name) in enumerate((("sum_d", "Σd (verified)"), ("wall_s", "time [s]"))):
                y = table[key].astype(float).to_numpy()[rows]
                axes[i, j].scatter(x[rows], y, color=color, s=22, label=status, alpha=0.8)
                axes[i, j].set_ylabel(name)
        for ax in axes[:, j]:
            ax.grid(True, linewidth=0.4, alpha=0.5)
            if labels is not None:
                ax.set_xticks(range(len(labels)), labels)
                ax.margins(x=0.2)
            elif col != "task" and np.issubdtype(table[col].dtype, np.integer):
                ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        axes[1, j].set_xlabel(col.removeprefix("param."))
    handles, names = axes[0, 0].get_legend_handles_labels()
    for ax in axes.flat:
        for h, n in zip(*ax.get_legend_handles_labels(), strict=True):
            if n not in names:
                handles.append(h)
                names.append(n)
    fig.legend(handles, names, loc="outside lower center", ncol=len(names), frameon=False)
    fig.suptitle(f"sweep: {len(table)} tasks")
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


__all__ = ["plot_sweep", "plot_trials"]
