"""The program contract: what a user adds to the receding-horizon program holds on the plan.

``RecedingHorizonProgram`` (``mdmp_drake.planning``) is a plain ``MathematicalProgram`` over the
horizon's knots X[0..L] (states) and U[0..L-1] (controls); a user may add constraints, costs and
bounds to it. Each added binding is read here once, when a solve starts (``added_terms``), as
terms over the knots, and its meaning on a whole path is "for every receding-horizon window":
the planning step at time t solves the program with X[l] = x_{t+l} and U[l] = u_{t+l}, so a
term over knots k_1..k_m maps to the path's states and controls at t + k_1..t + k_m, for every
shift t that keeps them on the path (``Term.copies``). A bounding box on X[1:, 1] therefore
bounds y at every state of the path from the first planned one.

Bindings that act on each variable or row separately are split first (a bounding box per
variable, a linear constraint per row, a linear cost per variable, a quadratic cost per block of
its Hessian): each part then reaches every path state its knot can become, to the path's end.
Any other binding is kept whole, and maps only to the shifts where all its knots fall on the
path.

Phases that optimise the path add the mapped terms to their own programs (``add_to_program``:
the joint polishes' programs, on their variables; a cost once per window that holds it); the
others keep the path as it is. A candidate plan that breaks a mapped constraint is not kept, and
the pipeline checks the final plan's states and controls against every one (``check``) right
after the verifier: a violated one makes the result not feasible, with a message naming it.
A constraint over variables other than the knots (a user's own decision variables) cannot be
mapped to a path: it is reported and the result is not feasible.

This module evaluates the recorded evaluators only: it imports neither the planning phase's nor
the refinement's modules.
"""

import dataclasses as dc
import functools
import math

import numpy as np
from pydrake.solvers import (
    BoundingBoxConstraint,
    LinearConstraint,
    LinearCost,
    LinearEqualityConstraint,
    MathematicalProgram,
    QuadraticCost,
)

from mdmp_drake.wording import plural

#: Largest violation of an added constraint (in the constraint's own units) that the final check
#: accepts. The planner accepts a step whose dynamics residual is up to
#: ``planning.FEASIBILITY_TOL`` (1e-5), and the executed state is the system's own step of the
#: planned control, so a bound that holds at the planned knot may be exceeded by about that
#: much on the executed path; the joint polish's result is likewise a rollout.
CONSTRAINT_TOL = 1e-5

#: (kind, knot, component) of a term's input: kind STATE for X[knot, component], CONTROL for
#: U[knot, component].
STATE, CONTROL = 0, 1


@dc.dataclass(frozen=True)
class Term:
    """One added binding, or one independent part of it, over the horizon's knots.

    Attributes:
        evaluator: a pydrake ``Constraint`` or ``Cost``, evaluated on the values of ``refs``.
        refs: per input of the evaluator, (kind, knot, component): kind ``STATE`` for
            X[knot, component], ``CONTROL`` for U[knot, component].
        label: the binding's name in messages (its description, or its type and number).
    """

    evaluator: object
    refs: tuple[tuple[int, int, int], ...]
    label: str

    def shifts(self, steps: int) -> range:
        """The shifts t for which every knot of the term falls on a path of ``steps`` steps
        (states 0..steps, controls 0..steps - 1)."""
        last_x = max((k for kind, k, _ in self.refs if kind == STATE), default=0)
        last_u = max((k for kind, k, _ in self.refs if kind == CONTROL), default=-1)
        return range(max(0, min(steps - last_x, steps - 1 - last_u) + 1))

    def copies(self, steps: int):
        """(t, refs shifted by t) for every shift of ``shifts``."""
        for t in self.shifts(steps):
            yield t, tuple((kind, k + t, i) for kind, k, i in self.refs)


@dc.dataclass(frozen=True)
class ProgramTerms:
    """What a user added to a receding-horizon program, as terms over its knots.

    Attributes:
        constraints: the added constraints (split where they act per variable or row).
        costs: the added costs (likewise).
        unmapped: labels of added constraints over variables other than the knots.
        unmapped_costs: labels of added costs over variables other than the knots (the
            phases after planning leave them out).
    """

    constraints: tuple[Term, ...] = ()
    costs: tuple[Term, ...] = ()
    unmapped: tuple[str, ...] = ()
    unmapped_costs: tuple[str, ...] = ()

    def __bool__(self) -> bool:
        return bool(self.constraints or self.costs or self.unmapped or self.unmapped_costs)


#: Nothing added (the program of a solve without a prebuilt program).
NO_TERMS = ProgramTerms()


def own_bindings(prog: MathematicalProgram) -> set:
    """The constraint and cost bindings ``prog`` holds now (``added_terms`` leaves them out)."""
    return set(prog.GetAllConstraints()) | set(prog.GetAllCosts())


def added_terms(prog: MathematicalProgram, X: np.ndarray, U: np.ndarray, own: set
                ) -> ProgramTerms:
    """The constraints and costs of ``prog`` that are not in ``own`` (``own_bindings`` when the
    program was built), as terms over the knot variables X ((L+1) x n_x) and U (L x n_u)."""
    where = {}
    for kind, V in ((STATE, X), (CONTROL, U)):
        for (k, i), v in np.ndenumerate(V):
            where[v.get_id()] = (kind, k, i)
    constraints, costs, unmapped, unmapped_costs = [], [], [], []
    for bindings, into in ((prog.GetAllConstraints(), constraints),
                           (prog.GetAllCosts(), costs)):
        number = 0
        for b in bindings:
            if b in own:
                continue
            number += 1
            e = b.evaluator()
            label = (repr(e.get_description()) if e.get_description()
                     else f"{type(e).__name__} #{number}")
            refs = [where.get(v.get_id()) for v in b.variables()]
            if any(r is None for r in refs):
                (unmapped if into is constraints else unmapped_costs).append(label)
                continue
            into.extend(Term(part, tuple(refs[j] for j in cols), label)
                        for part, cols in _parts(e))
    return ProgramTerms(tuple(constraints), tuple(costs), tuple(unmapped),
                        tuple(unmapped_costs))


def _parts(e) -> list[tuple[object, list[int]]]:
    """(evaluator, the inputs of ``e`` it takes) for each independent part of ``e``: per
    variable of a bounding box or a linear cost, per row of a linear constraint, per block of
    a quadratic cost's Hessian; ``e`` whole otherwise."""
    n = e.num_vars()
    if isinstance(e, BoundingBoxConstraint):
        lo, hi = e.lower_bound(), e.upper_bound()
        return [(BoundingBoxConstraint(lo[j:j + 1], hi[j:j + 1]), [j]) for j in range(n)
                if math.isfinite(lo[j]) or math.isfinite(hi[j])]
    if isinstance(e, LinearConstraint):
        A, lo, hi = e.GetDenseA(), e.lower_bound(), e.upper_bound()
        out = []
        for r in range(len(A)):
            cols = [int(j) for j in np.flatnonzero(A[r])]
            if not cols:
                continue
            row = A[r:r + 1, cols]
            part = (LinearEqualityConstraint(row, lo[r:r + 1])
                    if isinstance(e, LinearEqualityConstraint)
                    else LinearConstraint(row, lo[r:r + 1], hi[r:r + 1]))
            out.append((part, cols))
        return out
    if isinstance(e, LinearCost):
        a, cols = e.a(), [int(j) for j in np.flatnonzero(e.a())]
        return [(LinearCost(a[j:j + 1], e.b() / len(cols)), [j]) for j in cols] or [(e, [])]
    if isinstance(e, QuadraticCost):
        blocks = _blocks(e.Q())
        return [(QuadraticCost(e.Q()[np.ix_(cols, cols)], e.b()[cols], e.c() / len(blocks),
                               e.is_convex()), cols) for cols in blocks]
    return [(e, list(range(n)))]


def _blocks(Q: np.ndarray) -> list[list[int]]:
    """The inputs of a quadratic form grouped by the blocks of its Hessian's sparsity."""
    n = len(Q)
    linked = (Q != 0) | (Q.T != 0)
    group = list(range(n))

    def root(j):
        while group[j] != j:
            group[j] = group[group[j]]
            j = group[j]
        return j

    for a, b in zip(*np.nonzero(linked), strict=True):
        group[root(a)] = root(b)
    out: dict[int, list[int]] = {}
    for j in range(n):
        out.setdefault(root(j), []).append(j)
    return list(out.values())


def _signature(e) -> tuple:
    """Equal for two evaluators of the same kind and data (linear ones), else for the same
    evaluator object."""
    if isinstance(e, LinearConstraint):
        return (type(e).__name__, e.GetDenseA().tobytes(), e.lower_bound().tobytes(),
                e.upper_bound().tobytes())
    if isinstance(e, QuadraticCost):
        return ("QuadraticCost", e.Q().tobytes(), e.b().tobytes(), e.c())
    if isinstance(e, LinearCost):
        return ("LinearCost", e.a().tobytes(), e.b())
    return ("object", id(e))


@functools.lru_cache(maxsize=8)
def path_copies(terms: tuple[Term, ...], steps: int) -> tuple[tuple[Term, int, tuple, int], ...]:
    """Every copy of ``terms`` on a path of ``steps`` steps, equal copies (the same data on
    the same path entries) merged: (term, first shift, path refs, how many merged). Kept for
    the last few (terms, steps): the checks of one solve's candidates ask again."""
    merged: dict[tuple, list] = {}
    for term in terms:
        sig = _signature(term.evaluator)
        for t, refs in term.copies(steps):
            entry = merged.setdefault((sig, refs), [term, t, refs, 0])
            entry[3] += 1
    return tuple(tuple(v) for v in merged.values())


def _values(refs: tuple, X: np.ndarray, U: np.ndarray) -> np.ndarray:
    return np.array([X[k, i] if kind == STATE else U[k, i] for kind, k, i in refs])


@dc.dataclass
class ProgramCheck:
    """The final plan against the added constraints.

    Attributes:
        ok: every mapped constraint holds within CONSTRAINT_TOL and none is unmapped.
        message: empty when ok; else which constraint, where and by how much.
        worst: the largest violation found (0 when none).
    """

    ok: bool
    message: str = ""
    worst: float = 0.0


def violation(term: Term, values: np.ndarray) -> float:
    """How far ``term``'s constraint is from holding at ``values`` (0 when it holds)."""
    e = term.evaluator
    v = np.asarray(e.Eval(values), float)
    gap = np.maximum(e.lower_bound() - v, v - e.upper_bound())
    return float(np.max(gap, initial=0.0)) if np.all(np.isfinite(v)) else math.inf


def check(terms: ProgramTerms, trajectory: np.ndarray, controls: np.ndarray, *,
          tol: float = CONSTRAINT_TOL) -> ProgramCheck:
    """Evaluate every mapped constraint of ``terms`` on the path (states ``trajectory``,
    controls ``controls``); the check fails at an unmapped constraint or a violation above
    ``tol``, naming the worst one."""
    if not terms.constraints and not terms.unmapped:
        return ProgramCheck(True)
    if terms.unmapped:
        n = len(terms.unmapped)
        return ProgramCheck(False, f"added {plural(n, 'constraint')} "
                            + ", ".join(terms.unmapped) + " over variables other than the "
                            f"program's X and U: no phase can keep {plural(n, 'it', 'them')} "
                            "on the path", math.inf)
    X = np.asarray(trajectory, float)
    steps = len(X) - 1
    U = np.asarray(controls, float).reshape(steps, -1) if steps else np.zeros((0, 0))
    worst, where = 0.0, None
    for term, t, refs, _ in path_copies(terms.constraints, steps):
        gap = violation(term, _values(refs, X, U))
        if gap > worst:
            worst, where = gap, (term, t, refs)
    if worst <= tol:
        return ProgramCheck(True, worst=worst)
    term, t, refs = where
    at = ", ".join(f"{'x' if kind == STATE else 'u'}[{k}][{i}]" for kind, k, i in refs)
    return ProgramCheck(False, f"added constraint {term.label} violated by {worst:.4g} at "
                        f"{at} (the receding-horizon window from step {t})", worst)


def add_to_program(prog: MathematicalProgram, terms: ProgramTerms, X: np.ndarray,
                   U: np.ndarray, X0: np.ndarray, U0: np.ndarray,
                   fixed: set[int] = frozenset()) -> int:
    """Add every copy of ``terms`` on a path of len(U0) steps to ``prog``, on its variables X
    ((T + 1) x n_x) and U (T x n_u), where an entry None is held at the seed's value (X0, U0)
    and the knots ``fixed`` are variables held at the seed. A copy over held and fixed entries
    only is left out (nothing can change it); held entries of a copy that the program can
    change become new variables bounded to the seed's values. Costs are added once per window
    that holds them (equal copies merged into one, scaled). Returns the number of copies
    added."""
    steps = len(U0)
    added = 0
    for group, is_cost in ((terms.constraints, False), (terms.costs, True)):
        for term, _, refs, count in path_copies(group, steps):
            free = [(kind == STATE and k not in fixed and X[k, i] is not None)
                    or (kind == CONTROL and U[k, i] is not None) for kind, k, i in refs]
            if not any(free):
                continue
            v = np.empty(len(refs), dtype=object)
            for j, (kind, k, i) in enumerate(refs):
                var = X[k, i] if kind == STATE else U[k, i]
                if var is None:
                    seed = float(X0[k, i] if kind == STATE else U0[k, i])
                    var = prog.NewContinuousVariables(1, "held")[0]
                    prog.AddBoundingBoxConstraint(seed, seed, var)
                v[j] = var
            if is_cost:
                for e in _scaled(term.evaluator, count):
                    prog.AddCost(e, v)
            else:
                prog.AddConstraint(term.evaluator, v)
            added += 1
    return added


def _scaled(e, count: int) -> list:
    """``count`` times cost ``e``: one scaled evaluator for a linear or quadratic cost, else
    ``e`` ``count`` times."""
    if count == 1:
        return [e]
    if isinstance(e, QuadraticCost):
        return [QuadraticCost(count * e.Q(), count * e.b(), count * e.c(), e.is_convex())]
    if isinstance(e, LinearCost):
        return [LinearCost(count * e.a(), count * e.b())]
    return [e] * count
