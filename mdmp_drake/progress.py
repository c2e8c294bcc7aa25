"""What a solve shows while it runs, and what it says about repeated solver warnings.

``SolveProgress`` is the ``progress`` argument of ``mdmp_drake.pipeline.solve``: called after
every planning step with (k, x_k), it measures the planning phase by the distance covered
towards the goal (the step limit, ``planner.max_steps``, is a cap, not a length: a crossing of
ias takes about 50 of its 600 steps), and estimates the time left from the rate at which that
distance shrinks. Its ``phase`` method, called by the pipeline as each phase begins, keeps the
elapsed time of every phase (planning, refinement, polish, joint polish, polish on the joint
path, verify), so the one status line reads, for example::

    planning 0.71 s · refinement 0.05 s · polish 0.21 s · joint polish 1.1 s...

``RepeatedLogs`` collects the messages Drake logs during a solve (through Python's ``logging``,
logger ``drake``) and says each distinct one once, with its count: IPOPT's "terminated after
exceeding the maximum iteration limit" comes once per planning step that hits the iteration
limit, 33 times in a solve of one scene.
"""

import functools
import logging
import math
import threading
import time
from collections import Counter
from collections.abc import Callable

import numpy as np

from mdmp_drake.wording import counted

#: Seconds between redraws of the status line while a phase runs without reporting.
REFRESH_S = 0.5
#: Fraction of the start-goal distance the robot must have covered before the time left is
#: estimated: the first steps often turn in place or wait behind an obstacle, so an early rate
#: says little.
ESTIMATE_AFTER = 0.05
#: Separator between the phases of the status line.
SEP = " · "


def _seconds(s: float) -> str:
    return f"{s:.2f} s" if s < 10 else f"{s:.0f} s"


class SolveProgress:
    """The status line of one solve (see the module docstring).

    Args:
        start, goal: the scene's start and goal states (x, y, theta; m, m, rad).
        write: called with each new text of the line (None: the line is only kept, ``text``).
        clock: seconds, monotonic (``time.monotonic``; a test passes its own).
        refresh_s: seconds between redraws by the background thread (None: no thread).
    """

    def __init__(self, start, goal, *, write: Callable[[str], None] | None = None,
                 clock: Callable[[], float] = time.monotonic, refresh_s: float | None = None):
        self.goal = np.asarray(goal, float)[:2]
        #: the planning phase's length: the start-goal distance (m).
        self.total_m = float(np.linalg.norm(self.goal - np.asarray(start, float)[:2]))
        self.covered_m = 0.0
        self.step = 0
        self.rounds = 0
        self._write = write
        self._clock = clock
        self._done: list[tuple[str, float]] = []
        self._round_from = 0  # the first of _done in the current round
        self._phase: str | None = None
        self._began = clock()
        self._planning_began = self._began
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None
        if refresh_s is not None and write is not None:
            self._thread = threading.Thread(target=self._refresh, args=(refresh_s,),
                                            daemon=True)
            self._thread.start()

    @classmethod
    def for_scene(cls, scene, **kwargs) -> "SolveProgress":
        """The status line of a solve of ``scene``."""
        return cls(scene.start, scene.goal, **kwargs)

    # The pipeline's hooks ------------------------------------------------------------------

    def __call__(self, k: int, x) -> None:
        """After planning step k, the robot at x."""
        with self._lock:
            if self._phase != "planning":
                self._enter("planning")
            self.step = int(k) + 1
            left = float(np.linalg.norm(self.goal - np.asarray(x, float)[:2]))
            self.covered_m = max(self.covered_m, self.total_m - left)
        self._show()

    def phase(self, name: str) -> None:
        """Phase ``name`` begins (the previous one ends)."""
        with self._lock:
            self._enter(name)
        self._show()

    def close(self) -> None:
        """The solve ended: the last phase ends, the background thread stops."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        with self._lock:
            self._enter(None)

    # The line ------------------------------------------------------------------------------

    def _enter(self, name: str | None) -> None:
        now = self._clock()
        if self._phase is not None:
            self._done.append((self._phase, now - self._began))
        if name == "planning":
            # Another planning phase: the next round of the closed loop (mdmp_drake.rounds);
            # the line sums up the rounds before it.
            self.rounds += 1
            self._round_from = len(self._done)
            self.covered_m, self.step = 0.0, 0
            self._planning_began = now
        self._phase, self._began = name, now

    def phases(self) -> list[tuple[str, float]]:
        """(phase, elapsed s) of the phases that ended, in order."""
        with self._lock:
            return list(self._done)

    def planning_text(self, now: float) -> str:
        """The planning phase's part of the line: steps, distance covered, time left."""
        label = "planning" if self.rounds <= 1 else f"planning (round {self.rounds})"
        text = (f"{label}: {counted(self.step, 'step')}, {self.covered_m:.2f} of "
                f"{self.total_m:.2f} m to the goal covered")
        elapsed = now - self._planning_began
        if self.total_m > 0 and self.covered_m >= ESTIMATE_AFTER * self.total_m and elapsed > 0:
            left = (self.total_m - self.covered_m) / (self.covered_m / elapsed)
            text += f", about {_seconds(left)} left"
        return text

    def text(self) -> str:
        """The status line now."""
        with self._lock:
            now = self._clock()
            before = math.fsum(s for _, s in self._done[:self._round_from])
            parts = [f"rounds 1 to {self.rounds - 1} {_seconds(before)}" if self.rounds > 2
                     else f"round 1 {_seconds(before)}"] if self._round_from else []
            parts += [f"{name} {_seconds(s)}" for name, s in self._done[self._round_from:]]
            if self._phase == "planning":
                parts.append(self.planning_text(now))
            elif self._phase is not None:
                parts.append(f"{self._phase} {_seconds(now - self._began)}...")
            return SEP.join(parts)

    def _show(self) -> None:
        if self._write is not None:
            self._write(self.text())

    def _refresh(self, every: float) -> None:
        while not self._stop.wait(every):
            self._show()


class TerminalLine:
    """Writes a status line in place on a terminal stream (carriage return, erase to the end),
    cut to the terminal's width; ``clear`` erases it."""

    def __init__(self, stream, width: Callable[[], int]):
        self.stream = stream
        self.width = width
        self._lock = threading.Lock()

    def __call__(self, text: str) -> None:
        w = max(20, self.width() - 1)
        if len(text) > w:
            text = "..." + text[-(w - 3):]
        with self._lock:
            self.stream.write("\r" + text + "\x1b[K")
            self.stream.flush()

    def clear(self) -> None:
        with self._lock:
            self.stream.write("\r\x1b[K")
            self.stream.flush()


class RepeatedLogs(logging.Filter):
    """Holds back the records of a logger (default ``drake``) while installed and counts them
    by message; ``lines`` says each distinct message once, with its count.

    Use as a context manager around a solve; records of level below ``level`` pass through.
    A record logged by ``replay`` (the counts of another process) counts as its ``repeats``
    records of its ``said`` message.
    """

    def __init__(self, logger: str = "drake", level: int = logging.WARNING):
        super().__init__()
        self.logger = logging.getLogger(logger)
        self.level = level
        self.counts: Counter[tuple[str, str]] = Counter()

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno < self.level:
            return True
        said = getattr(record, "said", None) or record.getMessage()
        self.counts[(record.levelname.lower(), said)] += getattr(record, "repeats", 1)
        return False

    def __enter__(self) -> "RepeatedLogs":
        self.logger.addFilter(self)
        return self

    def __exit__(self, *exc) -> None:
        self.logger.removeFilter(self)

    def lines(self) -> list[str]:
        """One line per distinct message, in the order first seen: "drake warning (33 times):
        IPOPT terminated after ..."."""
        out = []
        for (level, message), n in self.counts.items():
            out.append(f"{self.logger.name} {level} ({_times(n)}): {_one_line(message)}")
        return out

    @staticmethod
    def replay(counts: dict[tuple[str, str], int], where: str, logger: str = "drake") -> None:
        """Log each counted message once, at its level, with its count and ``where`` it came
        from ("IPOPT terminated ... (12 times in route 2)"): the counts of a worker process, in
        the process that reports them (a ``RepeatedLogs`` there adds them to its own)."""
        log = logging.getLogger(logger)
        for (level, message), n in counts.items():
            log.log(logging.getLevelName(level.upper()),
                    f"{_one_line(message)} ({_times(n)} {where})",
                    extra={"said": message, "repeats": n})


def logs_said_once(fn):
    """``fn`` with Drake's log messages held back while it runs and then said once each,
    with their count (``RepeatedLogs.replay``, "... (33 times during solve())"). A
    RepeatedLogs installed before (``mdmp``'s, or an outer call's) takes the messages first
    and says them itself."""

    @functools.wraps(fn)
    def said_once(*args, **kwargs):
        logs = RepeatedLogs().__enter__()
        try:
            return fn(*args, **kwargs)
        finally:
            logs.__exit__()
            RepeatedLogs.replay(logs.counts, f"during {fn.__name__}()")

    return said_once


def _times(n: int) -> str:
    """How often a message came: "once", "3 times"."""
    return "once" if n == 1 else f"{n} times"


def _one_line(message: str) -> str:
    """A log message on one line, its runs of white space one space."""
    return " ".join(message.split())


__all__ = ["REFRESH_S", "RepeatedLogs", "SolveProgress", "TerminalLine", "logs_said_once"]
