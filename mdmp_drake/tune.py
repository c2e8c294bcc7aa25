"""Automatic tuning of the planning-phase weights with Optuna (TPE), trials run on Dask.

The paper tunes M_u, M_x, M_i and M_g "by trial and error" for each problem. Here each weight is
the scene's own value times a factor in [1/FACTOR_RANGE, FACTOR_RANGE] drawn on a log scale (so
the search is centred on the hand-tuned weights, whatever their units), and a trial is one whole
solve of the scene with those weights, the same task a sweep runs (``mdmp_drake.sweep``: its own
process, its time and memory limits). The objective is the verified sum d; a trial that is not
feasible (the verifier says no, the planner fails, or the time limit is hit: time enters as a
constraint) scores ``PENALTY``. Trial 0 is always the scene's own weights, so the best trial is
never worse than them.
"""

import dataclasses as dc
import io
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from mdmp_drake.result import FEASIBLE, write_atomic
from mdmp_drake.scene import Weights, load_scene_string
from mdmp_drake.sweep import Limits, Task, run_limited

#: Each weight ranges over its scene value times [1 / FACTOR_RANGE, FACTOR_RANGE].
FACTOR_RANGE = 10.0
#: The weights tuned, as Weights fields (each a scalar or a diagonal scaled by one factor).
TUNED = ("M_u", "M_x", "M_i", "M_g")
#: Objective of an infeasible trial: above any verified sum d of the bundled scenes (< 10, in m
#: or rad) by two orders of magnitude, so TPE ranks every feasible trial above it.
PENALTY = 1000.0


@dc.dataclass
class TuneSetup:
    """What a study tunes: the scene (as text, sent to the workers) and its own weights."""

    # Label of the scene.
    scene: str
    # The scene file's YAML text.
    scene_text: str
    # The scene's own weights (the centre of the search, and trial 0).
    weights: Weights
    # Seed of the sampler and of the solves' refinement.
    seed: int = 0
    # Per-trial limits.
    limits: Limits = dc.field(default_factory=Limits)

    @classmethod
    def from_text(cls, label: str, text: str, *, seed: int = 0, time_s: float = 300.0
                  ) -> "TuneSetup":
        """Validate the scene text (SceneError names the field) and take its weights."""
        scene = load_scene_string(text, source=label)
        return cls(label, text, scene.weights, seed, Limits(time_s=time_s))

    def weights_for(self, factors: dict[str, float]) -> dict[str, Any]:
        """The weights overrides ({"weights.M_i": ...}) for one factor per tuned weight."""
        out = {}
        for key in TUNED:
            base = getattr(self.weights, key)
            f = factors[key]
            out[f"weights.{key}"] = ([float(v) * f for v in base] if isinstance(base, list)
                                     else float(base) * f)
        return out


@dc.dataclass
class TuneOutcome:
    """The trials of a study, in trial order."""

    setup: TuneSetup
    # One dict per trial: trial, factor.*, weights.*, status, feasible, sum_d, objective, wall_s.
    trials: list[dict[str, Any]]
    penalty: float = PENALTY

    def values(self) -> list[float]:
        return [t["objective"] for t in self.trials]

    @property
    def default_value(self) -> float:
        """Objective of trial 0, the scene's own weights."""
        return self.trials[0]["objective"]

    @property
    def best(self) -> dict[str, Any]:
        """The trial of lowest objective (the earliest among equals)."""
        return min(self.trials, key=lambda t: (t["objective"], t["trial"]))

    @property
    def best_feasible(self) -> bool:
        return bool(self.best["feasible"])


def objective(row: dict[str, Any]) -> float:
    """Verified sum d of a feasible trial's row, else ``PENALTY``."""
    if row.get("status") == FEASIBLE and row.get("feasible"):
        value = float(row["sum_d"])
        if math.isfinite(value):
            return value
    return PENALTY


def _suggest(trial) -> dict[str, float]:
    return {key: trial.suggest_float(key, 1.0 / FACTOR_RANGE, FACTOR_RANGE, log=True)
            for key in TUNED}


def _trial_row(setup: TuneSetup, number: int, factors: dict[str, float], row: dict) -> dict:
    out: dict[str, Any] = {"trial": number}
    out.update({f"factor.{k}": v for k, v in factors.items()})
    out.update(setup.weights_for(factors))
    out.update(status=row["status"], feasible=bool(row["feasible"]), sum_y=row["sum_y"],
               sum_d=row["sum_d"], moved=row["moved"], objective=objective(row),
               wall_s=row["wall_s"], error=row.get("error", ""))
    return out


def tune(setup: TuneSetup, *, trials: int, client,
         progress: Callable[[int, int], None] | None = None) -> TuneOutcome:
    """Run a TPE study of ``trials`` trials, as many at once as the cluster has worker threads.

    Args:
        setup: the scene and its weights.
        trials: number of trials, the first being the scene's own weights.
        client: a Dask client (``mdmp_drake.sweep.open_client``).
        progress: called with (trials finished, trials) after each one.
    """
    import optuna
    from distributed import as_completed

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=setup.seed, n_startup_trials=min(8, trials))
    study = optuna.create_study(direction="minimize", sampler=sampler)
    study.enqueue_trial(dict.fromkeys(TUNED, 1.0))
    slots = max(1, sum(w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values()))
    running = as_completed()
    pending: dict[Any, tuple[Any, dict[str, float]]] = {}

    def launch() -> None:
        trial = study.ask()
        factors = _suggest(trial)
        task = Task(setup.scene, setup.scene_text, setup.weights_for(factors), setup.seed,
                    setup.limits)
        future = client.submit(run_limited, task.payload(), task.limits, pure=False)
        pending[future] = (trial, factors)
        running.add(future)

    for _ in range(min(slots, trials)):
        launch()
    launched, rows = min(slots, trials), []
    for future in running:
        trial, factors = pending.pop(future)
        row = _trial_row(setup, trial.number, factors, future.result())
        study.tell(trial, row["objective"])
        rows.append(row)
        if progress is not None:
            progress(len(rows), trials)
        if launched < trials:
            launch()
            launched += 1
    rows.sort(key=lambda r: r["trial"])
    return TuneOutcome(setup, rows)


def best_weights(outcome: TuneOutcome) -> Weights:
    """The best trial's weights as a Weights (the scene's huber_delta kept)."""
    best = outcome.best
    return dc.replace(outcome.setup.weights,
                      **{k: best[f"weights.{k}"] for k in TUNED})


def weights_snippet(outcome: TuneOutcome) -> str:
    """The best weights as a ``weights:`` block to paste into the scene file."""
    best = outcome.best
    header = (f"# Planning weights tuned for scene {outcome.setup.scene} over "
              f"{len(outcome.trials)} trials (Optuna TPE, seed {outcome.setup.seed}):\n"
              f"# verified sum d {best['objective']:.4f} (trial {best['trial']}) against "
              f"{outcome.default_value:.4f} with the scene's own weights.\n")
    body = {"weights": dc.asdict(best_weights(outcome))}
    return header + yaml.safe_dump(body, default_flow_style=None, sort_keys=False)


def write_outputs(outcome: TuneOutcome, out_dir: str | Path) -> None:
    """Write ``best_weights.yaml``, ``trials.csv`` and ``trials.parquet`` (atomically)."""
    import pandas as pd

    out_dir = Path(out_dir)
    write_atomic(out_dir / "best_weights.yaml", weights_snippet(outcome))
    table = pd.DataFrame([{k: (str(v) if isinstance(v, list) else v) for k, v in t.items()}
                          for t in outcome.trials])
    write_atomic(out_dir / "trials.csv", table.to_csv(index=False))
    buf = io.BytesIO()
    table.to_parquet(buf, index=False)
    write_atomic(out_dir / "trials.parquet", buf.getvalue())


def summary(outcome: TuneOutcome, out_dir: Path | None = None) -> str:
    best = outcome.best
    n_ok = sum(t["feasible"] for t in outcome.trials)
    lines = [f"{len(outcome.trials)} trials ({n_ok} feasible); scene's own weights: sum d "
             f"{outcome.default_value:.4f}; best: sum d {best['objective']:.4f} "
             f"(trial {best['trial']})"]
    if out_dir is not None:
        lines.append(f"weights: {out_dir / 'best_weights.yaml'}; trials: "
                     f"{out_dir / 'trials.csv'}, {out_dir / 'trials.png'}")
    return "\n".join(lines)


__all__ = ["PENALTY", "TuneOutcome", "TuneSetup", "best_weights", "objective", "tune",
           "weights_snippet", "write_outputs"]
