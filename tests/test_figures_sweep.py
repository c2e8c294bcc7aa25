"""The sweep summary colours tasks by scene and plots the solve time apart from the wall time
(``mdmp_drake.visualization.sweep_figures``), on a results table built by hand."""

import numpy as np
import pandas as pd
import pytest
from matplotlib.colors import to_rgba

from mdmp_drake.visualization.figures import save_figure
from mdmp_drake.visualization.sweep_figures import (
    PANELS,
    STAGE_COLUMNS,
    plot_sweep,
    scene_colors,
    stage_sum,
)

#: Stage timings of every row (s) and the process start-up each row's wall time adds on top.
STAGES = {"planning_s": 0.5, "refinement_s": 0.1, "polish_s": 0.2, "joint_s": 0.3,
          "verify_s": 0.05}
START_UP_S = 4.0


def table() -> pd.DataFrame:
    rows = []
    for scene, sum_d in (("one_obstacle", 0.102), ("two_side_by_side", 0.31)):
        for m_i in (50.0, 100.0):
            for seed in (0, 1):
                status = "infeasible" if (scene, seed) == ("two_side_by_side", 1) else "feasible"
                rows.append({"scene": scene, "param.weights.M_i": m_i, "seed": seed,
                             "status": status, "sum_d": sum_d, **STAGES,
                             "wall_s": sum(STAGES.values()) + START_UP_S})
    rows.append({"scene": "one_obstacle", "param.weights.M_i": 50.0, "seed": 2,
                 "status": "error", "sum_d": np.nan, **dict.fromkeys(STAGES, np.nan),
                 "wall_s": 1.0})
    return pd.DataFrame(rows)


def test_stage_sum_is_the_solve_time():
    t = table()
    solve = stage_sum(t)
    assert set(STAGES) == set(STAGE_COLUMNS)
    np.testing.assert_allclose(solve[:-1], sum(STAGES.values()))
    assert np.isnan(solve[-1])


def test_sweep_summary_colours_by_scene_and_splits_time(tmp_path):
    t = table()
    fig = plot_sweep(t, ["scene", "param.weights.M_i", "seed"])
    save_figure(fig, tmp_path / "summary.png", dpi=60)
    axes = np.asarray(fig.axes).reshape(len(PANELS), 3)
    assert [ax.get_ylabel().split("\n")[0] for ax in axes[:, 0]] == ["Σd (verified)",
                                                                      "solve [s]", "wall [s]"]
    colors = scene_colors(t["scene"])
    assert len(set(colors.values())) == 2
    # Each scene's points carry its colour; the solve panel holds the stage sums, the wall
    # panel the wall times (the start-up on top), for the same tasks.
    for row, column in ((1, stage_sum(t)), (2, t["wall_s"].to_numpy())):
        for scene, color in colors.items():
            ys = [np.asarray(coll.get_offsets())[:, 1] for coll in axes[row, 1].collections
                  if np.allclose(coll.get_facecolor()[0], to_rgba(color, 0.85))]
            expected = column[(t["scene"] == scene).to_numpy()]
            np.testing.assert_allclose(np.sort(np.concatenate(ys)), np.sort(expected))
    labels = [x.get_text() for x in fig.legends[0].get_texts()]
    assert labels == ["one_obstacle", "two_side_by_side", "error", "feasible", "infeasible"]


@pytest.mark.parametrize("n", [3, 12])
def test_scene_colours_are_distinct(n):
    colors = scene_colors([f"s{i}" for i in range(n)])
    assert len(colors) == n and len(set(colors.values())) == n
