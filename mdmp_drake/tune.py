"""Automatic tuning of the planning-phase weights with Optuna (TPE), trials run on Dask.

The paper tunes M_u, M_x, M_i and M_g "by trial and error" for each problem. Here each weight is
the scene's own value times a factor in [1/FACTOR_RANGE, FACTOR_RANGE] drawn on a log scale (so
the search is centred on the hand-tuned weights, whatever their units), and a trial is one whole
solve of the scene with those weights, the same task a sweep runs (``mdmp_drake.sweep``: its own
process, its time and memory limits). The objective is the verified sum d; a trial that is not
feasible (the verifier says no, the planner fails, or the time limit is hit: time enters as a
constraint) scores ``PENALTY``. Trial 0 is always the scene's own weights, so the best trial is
never worse than them; and the study recommends other weights only when they beat the scene's
own by ``KEEP_MARGIN`` (relative), so that a gain of round-off size does not replace weights
tuned by hand. Each factor's range is clipped so that every proposed weight stays inside the
range the scene loader accepts (``scene.FIELD_RANGES``).
"""

import dataclasses as dc
import io
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from mdmp_drake.loader import load_scene_string
from mdmp_drake.result import FEASIBLE, write_atomic
from mdmp_drake.scene import FIELD_RANGES, Refinement, Weights
from mdmp_drake.sweep import Limits, Task, run_limited
from mdmp_drake.wording import counted

#: Each weight ranges over its scene value times [1 / FACTOR_RANGE, FACTOR_RANGE].
FACTOR_RANGE = 10.0
#: The weights tuned, as Weights fields (each a scalar or a diagonal scaled by one factor).
TUNED = ("M_u", "M_x", "M_i", "M_g")
#: A trial's weights are recommended over the scene's own only when its verified sum d is below
#: (1 - KEEP_MARGIN) times theirs: a 1 % gain at least, so that a trial that wins by round-off
#: (1e-10 m has been seen) does not replace hand-tuned weights by ones up to 10 times larger.
KEEP_MARGIN = 0.01
#: Most trials of one study.
MAX_TRIALS = 10_000
#: Objective of an infeasible trial: above any verified sum d of the bundled scenes (< 10, in m
#: or rad) by two orders of magnitude, so TPE ranks every feasible trial above it.
PENALTY = 1000.0


def check_arguments(*, trials: object, seed: object, time_limit: object) -> str | None:
    """Why the study's arguments cannot run (one line naming the argument), or None."""
    lo, hi = FIELD_RANGES[Refinement]["seed"]
    if isinstance(trials, bool) or not isinstance(trials, int) or not 1 <= trials <= MAX_TRIALS:
        return f"--trials must be an integer in [1, {MAX_TRIALS}], got {trials!r}"
    if isinstance(seed, bool) or not isinstance(seed, int) or not lo <= seed <= hi:
        return f"--seed must be an integer in [{lo}, {hi}], got {seed!r}"
    if (isinstance(time_limit, bool) or not isinstance(time_limit, int | float)
            or not math.isfinite(time_limit) or not time_limit > 0):
        return f"--time-limit must be a finite number of seconds > 0, got {time_limit!r}"
    return None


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
        """Validate the scene text (SceneError names the field) and take its weights.

        Raises:
            SceneError: the scene is not valid.
            ValueError: the seed or the time limit is out of range (``check_arguments``).
        """
        problem = check_arguments(trials=1, seed=seed, time_limit=time_s)
        if problem:
            raise ValueError(problem)
        scene = load_scene_string(text, source=label)
        return cls(label, text, scene.weights, seed, Limits(time_s=time_s))

    def factor_range(self, key: str) -> tuple[float, float]:
        """The factors of weight ``key``: [1 / FACTOR_RANGE, FACTOR_RANGE], clipped so that
        every entry times the factor stays inside the loader's range of the field."""
        lo, hi = FIELD_RANGES[Weights][key]
        base = getattr(self.weights, key)
        values = [abs(float(v)) for v in (base if isinstance(base, list) else [base])]
        f_lo, f_hi = 1.0 / FACTOR_RANGE, FACTOR_RANGE
        if max(values, default=0.0) > 0:
            f_hi = min(f_hi, hi / max(values))
        positive = [v for v in values if v > 0]
        if positive and lo > 0:
            f_lo = max(f_lo, lo / min(positive))
        return f_lo, max(f_lo, f_hi)

    def weights_for(self, factors: dict[str, float]) -> dict[str, Any]:
        """The weights overrides ({"weights.M_i": ...}) for one factor per tuned weight, each
        weight kept inside the loader's range of its field (against round-off at the ends)."""
        out = {}
        for key in TUNED:
            lo, hi = FIELD_RANGES[Weights][key]
            base = getattr(self.weights, key)
            f = factors[key]

            def scaled(v: float, f: float = f, lo: float = lo, hi: float = hi) -> float:
                return min(hi, max(lo, float(v) * f))

            out[f"weights.{key}"] = ([scaled(v) for v in base] if isinstance(base, list)
                                     else scaled(base))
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
    def lowest(self) -> dict[str, Any]:
        """The trial of lowest objective (the earliest among equals)."""
        return min(self.trials, key=lambda t: (t["objective"], t["trial"]))

    @property
    def best(self) -> dict[str, Any]:
        """The recommended trial: the lowest when it beats the scene's own weights (trial 0) by
        KEEP_MARGIN, relative, else trial 0."""
        lowest, own = self.lowest, self.trials[0]
        if lowest["objective"] < own["objective"] * (1.0 - KEEP_MARGIN):
            return lowest
        return own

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


def _suggest(trial, setup: TuneSetup) -> dict[str, float]:
    out = {}
    for key in TUNED:
        lo, hi = setup.factor_range(key)
        out[key] = trial.suggest_float(key, lo, hi, log=True) if hi > lo else lo
    return out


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
        factors = _suggest(trial, setup)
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
              f"{counted(len(outcome.trials), 'trial')} (Optuna TPE, seed {outcome.setup.seed}):\n"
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
    lines = [f"{counted(len(outcome.trials), 'trial')} ({n_ok} feasible); scene's own "
             f"weights: sum d {outcome.default_value:.4f}; best: sum d {best['objective']:.4f} "
             f"(trial {best['trial']})"]
    lowest = outcome.lowest
    if lowest is not best:
        lines.append(f"trial {lowest['trial']} reached sum d {lowest['objective']:.6g}, less "
                     f"than {KEEP_MARGIN:.0%} below the scene's own: its weights are kept")
    if out_dir is not None:
        lines.append(f"weights: {out_dir / 'best_weights.yaml'}; trials: "
                     f"{out_dir / 'trials.csv'}, {out_dir / 'trials.png'}")
    return "\n".join(lines)


__all__ = ["KEEP_MARGIN", "PENALTY", "TuneOutcome", "TuneSetup", "best_weights",
           "check_arguments", "objective", "tune", "weights_snippet", "write_outputs"]
