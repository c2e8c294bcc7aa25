"""Figures (matplotlib) and interactive views (meshcat) of a scene and its Result.

- ``plot_plan``, ``plot_overlaps``, ``save_figure``: top-down plan view and overlap profiles as
  PNG figures (``mdmp_drake.visualization.figures``; Agg-safe, never shows a window).
- ``make_meshcat``, ``PlanView``, ``save_plan_html``: a meshcat view with the animation of the plan
  and the refinement samples, and its export as one self-contained HTML file
  (``mdmp_drake.visualization.meshcat_view``).
- ``sweep_figures.plot_sweep``, ``sweep_figures.plot_trials``: a sweep's summary and a tuning
  study's trials (imported on demand by the ``mdmp sweep`` and ``mdmp tune`` commands).
"""

from .figures import plot_overlaps, plot_plan, save_figure
from .meshcat_view import PlanView, make_meshcat, save_plan_html, slide_windows

__all__ = [
    "PlanView",
    "make_meshcat",
    "plot_overlaps",
    "plot_plan",
    "save_figure",
    "save_plan_html",
    "slide_windows",
]
