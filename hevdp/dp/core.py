"""What the one-state and the layered engine share: stage grids and IDP windows, the final
band / penalty / free end of the shift state, the solution and IDP result types, the
infeasibility diagnosis, and ``run``, the choice between IDP and one full-grid pass.

An engine module (``onestate``, ``layered``) adds its problem type (which names its kernel
template, ``KERNEL_TEMPLATE``), ``backward_pass`` and ``solve(problem, grids)``;
``hevdp.dp.solve`` picks the engine from the problem's type. Its kernel module (``kernels``),
the kernels' arrays (``kernel_model``) and the infeasibility diagnosis (``diagnose``) are here.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import InfeasibleError
from .codegen import load_kernels

# Boundary states by bisection to 2**-BISECT_ITERS of a grid cell (template_common._bisect), in
# both engines. 16 halvings (1.5e-5 of a cell) are far below the interpolation error of the
# cost-to-go, which is what the boundary state feeds: on the reference IDP (Braunschweig, five
# passes down to 6e-5) 16, 24 and 32 halvings give the same fuel to the last bit (the
# one-state engine used 32, the layered one 16, for no stated reason). Each halving tests
# "some control is feasible" once; in the layered engine that is a scan of every (u, v) pair.
BISECT_ITERS = 16


def template_constant(name: str) -> float:
    """A constant of the kernels (``template_common.py``: EPS_INDEX, SNAP, ...; the templates
    cannot be imported), for Python code that must agree with them."""
    text = (Path(__file__).resolve().parent / "template_common.py").read_text()
    return float(re.search(rf"^{name} = ([0-9.e+-]+)", text, re.M).group(1))


@dataclass(frozen=True, kw_only=True)
class BaseProblem:
    """What every DP problem (``OneStateProblem``, ``LayeredProblem``, ``StepProblem``) gives
    the shared code here (final band, diagnosis, IDP), keyword-only fields after its own:

    exo       : exogenous inputs per stage, shape (N, nw) (N stages).
    x0        : initial state; x_bounds: physical state range (lo, hi).
    x_final   : target final state (None: free); x_final_tol: hard tolerance band half-width.
    terminal_weight: if set, a soft terminal cost weight * (x_N - x_final)^2 replaces the band.
    explain   : optional callable(stage, x_lo, x_hi) -> str giving the physical reason why no
                control is admissible at ``stage`` from states in [x_lo, x_hi].
    """

    exo: np.ndarray
    x0: float
    x_bounds: tuple[float, float]
    x_final: float | None
    x_final_tol: float = 1e-5
    terminal_weight: float | None = None
    explain: Callable[[int, float, float], str] | None = field(default=None, compare=False)

    # per-stage fields, (N, ...) arrays or None, that ``head`` cuts
    STAGE_FIELDS = ("exo",)

    @property
    def n_stages(self) -> int:
        return np.asarray(self.exo).shape[0]

    def head(self, stages: int):
        """The problem's first ``stages`` stages with a free end (``start_fails``); a window
        range function (``control_range_fn``) sees all stages, its rows past the head dropped."""
        cut = {f: getattr(self, f)[:stages] for f in self.STAGE_FIELDS if getattr(self, f) is not None}
        fn, n = getattr(self, "control_range_fn", None), self.n_stages
        if fn is not None:
            cut["control_range_fn"] = lambda lo, hi: np.asarray(fn(np.resize(lo, n), np.resize(hi, n)))[:stages]
        return replace(self, x_final=None, terminal_weight=None, **cut)


@dataclass(frozen=True)
class StageGrids:
    """Uniform grids of n nodes with spacing d; stage k starts at g0[k] (N + 1 stages)."""

    g0: np.ndarray
    d: float
    n: int

    @staticmethod
    def nodes(lo: float, hi: float, d: float) -> int:
        """Nodes of the full grid of spacing about ``d`` on [lo, hi]."""
        return int(round((hi - lo) / d)) + 1

    @classmethod
    def full(cls, lo: float, hi: float, d: float, n_stages: int) -> "StageGrids":
        n = cls.nodes(lo, hi, d)
        return cls(np.full(n_stages + 1, lo), (hi - lo) / (n - 1), n)

    @classmethod
    def tube(cls, center: np.ndarray, width: float, n: int, lo: float, hi: float) -> "StageGrids":
        """Window of the given width around ``center`` per stage, shifted to stay in [lo, hi]."""
        width = min(width, hi - lo)
        g0 = np.clip(center - 0.5 * width, lo, hi - width)
        return cls(g0, width / (n - 1), n)

    def kernel_grid(self) -> tuple:
        """(G0, d, n) as the kernels take it."""
        return np.ascontiguousarray(self.g0, dtype=np.float64), float(self.d), int(self.n)


@dataclass
class Solution:
    """One DP pass: the optimal trajectory from x0 and what the pass did.

    x: states, N + 1; control_index, control: the (first) control per stage, N; stage_cost, N;
    cost: sum of the stage costs (+ terminal cost); transitions: evaluated (state, control)
    pairs in the backward pass; grids: the pass's state grids. One-state engine: cost_to_go_x0
    (interpolated J(0, x0), equals ``cost`` up to interpolation error), bounds_lo / bounds_hi
    (boundary lines, N + 1). Layered engine: y (secondary states, N + 1), control2_index,
    control2 (the second control), bounds (lower bounds evaluated by the branch and bound).
    Step problems: bounds_lo / bounds_hi per stage (two states: (N + 1, ny), per layer), y and
    control2 (a second state and control, when there are), named (every state and control by
    the model's own names; ``sol["soc"]``)."""

    x: np.ndarray
    control_index: np.ndarray
    control: np.ndarray
    stage_cost: np.ndarray
    cost: float
    transitions: int
    runtime_s: float
    grids: StageGrids
    cost_to_go_x0: float = float("nan")
    bounds_lo: np.ndarray | None = None
    bounds_hi: np.ndarray | None = None
    y: np.ndarray | None = None
    control2_index: np.ndarray | None = None
    control2: np.ndarray | None = None
    bounds: int = 0
    named: dict | None = None

    def __getitem__(self, name: str) -> np.ndarray:
        """A state (N + 1) or control (N) of the trajectory by the model's own name (a
        ``StepProblem``'s ``state``, ``second`` and ``controls``)."""
        if not self.named or name not in self.named:
            raise KeyError(f"no state or control named {name!r}; the solution has {sorted(self.named or ())}")
        return self.named[name]


@dataclass
class IDPResult:
    """The passes of an IDP (or the one pass of a plain DP), the last one final."""

    iterations: list[Solution]

    @property
    def final(self) -> Solution:
        return self.iterations[-1]

    @property
    def runtime_s(self) -> float:
        return sum(s.runtime_s for s in self.iterations)

    @property
    def transitions(self) -> int:
        return sum(s.transitions for s in self.iterations)


def terminal_cost(problem, grids: StageGrids) -> tuple[np.ndarray, float, float]:
    """Cost-to-go of the last stage on its grid with the padding node (n + 1 values) and the
    band [lo, hi] of admitted final states: a soft penalty ``terminal_weight (x - x_final)**2``,
    a free end (0 everywhere) or the hard band x_final +- x_final_tol. Raises InfeasibleError
    when the band misses the last stage's grid."""
    N = problem.n_stages
    x = grids.g0[N] + grids.d * np.arange(grids.n)
    lo_win, hi_win = x[0], x[-1]
    J = np.empty(grids.n + 1)
    if problem.terminal_weight is not None:
        J[: grids.n] = problem.terminal_weight * (x - problem.x_final) ** 2
        J[grids.n] = J[grids.n - 1]
        return J, lo_win, hi_win
    if problem.x_final is None:  # free final state
        J[:] = 0.0
        return J, lo_win, hi_win
    lo = max(problem.x_final - problem.x_final_tol, lo_win)
    hi = min(problem.x_final + problem.x_final_tol, hi_win)
    if lo > hi:
        raise InfeasibleError(
            f"final state {problem.x_final} lies outside the state grid of the last stage "
            f"[{lo_win:.6g}, {hi_win:.6g}]",
            stage=N,
        )
    # J_N = 0 on the band; nodes within one cell of it carry 0 so that interpolation inside
    # the band is exact (the next-state range test keeps everything outside the band out).
    inside = (x >= lo - grids.d) & (x <= hi + grids.d)
    J[: grids.n] = np.where(inside, 0.0, np.inf)
    J[grids.n] = J[grids.n - 1]
    return J, lo, hi


def trajectory_cost(problem, stage_costs: np.ndarray, x_end: float) -> float:
    """The cost of a trajectory: the sum of its stage costs plus, with a soft final state, the
    terminal penalty ``terminal_weight (x_N - x_final)**2`` (the same as ``terminal_cost``)."""
    cost = float(stage_costs.sum())
    if problem.terminal_weight is not None:
        cost += problem.terminal_weight * (x_end - problem.x_final) ** 2
    return cost


def control_range(problem) -> np.ndarray:
    """(N, 2) first and last control index per stage the kernels try: the problem's
    ``control_range`` or every control. A stage whose first index exceeds its last
    (``empty_range``) has no admissible control at any state (``empty_stage``)."""
    if problem.control_range is None:
        JR = np.zeros((problem.n_stages, 2), dtype=np.int64)
        JR[:, 1] = problem.controls.shape[0] - 1
        return JR
    return np.array(problem.control_range, dtype=np.int64)


def window_control_range(problem, grids: "StageGrids") -> np.ndarray:
    """``control_range`` narrowed per stage to the controls that can be admissible from the
    states of that stage's grid (``control_range_fn(x_lo, x_hi)`` of the problem, when it has
    one: a superset for the window, e.g. the power balance at the OCV range of an IDP tube). An
    empty intersection stays empty (``empty_stage``)."""
    JR = control_range(problem)
    fn = getattr(problem, "control_range_fn", None)
    if fn is not None:
        lo = grids.g0[:-1]
        W = np.asarray(fn(lo, lo + grids.d * (grids.n - 1)), dtype=np.int64)
        JR[:, 0] = np.maximum(JR[:, 0], W[:, 0])
        JR[:, 1] = np.minimum(JR[:, 1], W[:, 1])
    return np.ascontiguousarray(JR)


def empty_range(nu: int) -> tuple[int, int]:
    """The control range (first, last) of a stage without any admissible control among ``nu``:
    first > last, and the union (min of firsts, max of lasts) or the intersection (max, min)
    with any other range behaves as the empty set."""
    return nu, -1


def empty_stage(JR: np.ndarray) -> int:
    """The last stage whose control range is empty (first > last), -1 when none. Such a stage
    has no admissible control from any state (the range is a superset of the admissible
    controls), so the DP is infeasible, known before any backward stage: the engines report it
    at once instead of after the backward pass reaches it (a sizing bisection's undersized
    machines, 0.5-1 s of stages each, ``docs/engine.md``)."""
    bad = np.flatnonzero(JR[:, 0] > JR[:, 1])
    return int(bad[-1]) if bad.size else -1


def kernels(problem):
    """The kernel module of the problem's engine: its template (``KERNEL_TEMPLATE`` of the
    problem's type) bound to the problem's model, generated and compiled on first use."""
    template = type(problem).KERNEL_TEMPLATE
    return load_kernels(template, problem.model.functions(layered=template == "template_layered"))


def kernel_model(problem) -> tuple:
    """((*arrays, nf), P, T) as the kernels take them: the problem's fields named by
    ``KERNEL_ARRAYS`` of its type (increments, control grids, exogenous inputs, in the order of
    its template's ``model`` group) as ``kernel_array`` gives them, the model's number of
    features, the problem's params and tables."""
    A = tuple(kernel_array(getattr(problem, f)) for f in type(problem).KERNEL_ARRAYS)
    return (*A, int(problem.model.n_features)), kernel_data(problem.params), kernel_data(problem.tables)


def prepared(problem, grids: "StageGrids") -> tuple:
    """(kernel module, ((*arrays, nf), P, T)) of a problem on ``grids``, after the memory check
    (``memory.check_problem``, before any allocation and before the kernel load). A solve takes
    them once and hands them to its backward pass."""
    from .memory import check_problem

    check_problem(problem, grids.n)
    return kernels(problem), kernel_model(problem)


def kernel_data(a):
    """A problem's params or tables as the kernels take them: an array as contiguous float64,
    a NamedTuple (named floats and arrays) as it is."""
    if isinstance(a, tuple):
        return a
    return np.ascontiguousarray(a, dtype=np.float64)


def kernel_array(a: np.ndarray) -> np.ndarray:
    """A problem array as the kernels take it: float64, contiguous. A 2-D array whose rows are
    one row broadcast over the stages (``np.broadcast_to(row, (N, nu))``, stride 0: e.g. the SOC
    increments of a constant time step) stays one row in memory; the kernels read such arrays
    by row k once per stage or control, outside their node loops (67 MB saved on the finest
    grid)."""
    a = np.asarray(a)
    if a.ndim == 2 and a.dtype == np.float64 and a.strides[0] == 0 and a.strides[1] == a.itemsize:
        return a
    return np.ascontiguousarray(a, dtype=np.float64)


def same_value(a, b) -> bool:
    """Equal values; arrays (also inside tuples) element by element, NaN equal to NaN."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.shape == b.shape
                and np.array_equal(a, b, equal_nan=a.dtype.kind == "f"))
    if isinstance(a, tuple) and isinstance(b, tuple):
        return type(a) is type(b) and len(a) == len(b) and all(same_value(x, y) for x, y in zip(a, b))
    return a == b or (a != a and b != b)


def features_at_ends(k, problem, nf: int, P, T) -> np.ndarray:
    """The model's features (kernel module ``k``) at both ends of the problem's state range,
    columns 0 and 1: where the engines spot-check a model's promises."""
    F = np.empty((nf, 2))
    col = np.empty(nf)
    for i, x in enumerate(problem.x_bounds):
        k.MODEL_FEATURES(float(x), P, T, col)
        F[:, i] = col
    return F


def check_shift(problem, S: np.ndarray) -> None:
    N, nu = problem.n_stages, problem.controls.shape[0]
    if S.shape != (N, nu):
        raise ValueError(f"shift must have shape (N, nu) = {(N, nu)}, got {S.shape}")


def final_out_of_reach(problem, LO: np.ndarray, HI: np.ndarray) -> str | None:
    """Why a hard final band cannot be met when it lies outside the states reachable at the
    last stage (LO[N]..HI[N] of ``reach_forward``); None when it does not."""
    if problem.x_final is None or problem.terminal_weight is not None:
        return None
    lo, hi = problem.x_final - problem.x_final_tol, problem.x_final + problem.x_final_tol
    if LO[-1] <= hi and lo <= HI[-1]:
        return None
    return (f"the final state {problem.x_final} ± {problem.x_final_tol} lies outside the states reachable "
            f"from x0 = {problem.x0}, {LO[-1]:.6g}..{HI[-1]:.6g} at the last stage")


def infeasible(problem, stage: int, what: str, x_lo: float, x_hi: float) -> InfeasibleError:
    """The error of an infeasible problem, with the model's physical reason (``explain``)."""
    reason = problem.explain(stage, x_lo, x_hi) if problem.explain is not None else None
    msg = f"infeasible problem: {what} (time step {stage})"
    if reason:
        msg += f": {reason}"
    return InfeasibleError(msg, stage=stage, reason=reason)


def diagnose(problem, reach: tuple, stage: int, from_start: bool, start: str, final: str) -> InfeasibleError:
    """Turn a failing stage into the first stage from which the problem is infeasible.
    ``reach``: (LO, HI, first empty stage or -1) of the engine's forward reachable set from x0;
    ``start``, ``final``: the initial and the final state in words."""
    LO, HI, empty = reach
    lo, hi = problem.x_bounds
    if empty >= 0:
        return infeasible(problem, empty, "no admissible control from any reachable state", LO[empty], HI[empty])
    what = final_out_of_reach(problem, LO, HI)
    if what:
        return infeasible(problem, problem.n_stages, what, LO[-1], HI[-1])
    if from_start:
        return infeasible(problem, stage, f"no admissible control keeps the trajectory from {start} able to reach "
                                          f"{final}", lo, hi)
    return infeasible(problem, stage, f"from this stage on no state can reach {final}", lo, hi)


def start_fails(problem, grids: StageGrids, reach: tuple, solve_fn: Callable) -> bool:
    """Whether the problem is infeasible already in the stages before the one where the states
    reachable from x0 run out (``reach``: the engine's ``reach_forward``, empty at stage e),
    checked by solving stages 0..e with a free end (``solve_fn(problem, grids)``, the engine's
    solve) before the whole backward pass. The head's last stage admits every state, so stage
    by stage its bands contain the whole problem's (a bisection on a larger feasible set ends no
    higher at a lower edge, no lower at an upper one), and a head that fails means the whole
    problem fails (``tests/test_start_screen.py`` checks the decisions against the whole pass
    over machine sizes across the threshold). The whole pass would report the same error
    (``diagnose``: the stage where the reach runs out). False when the reach does not run out
    or runs out in the last stage (nothing to save). For searches over sizes (``run`` with one
    full-grid pass): an undersized machine fails within the first seconds of a cycle, after a
    backward pass over all of it."""
    empty = reach[2]
    if empty < 0 or empty >= problem.n_stages - 1:
        return False
    stages = empty + 1
    try:
        solve_fn(problem.head(stages), StageGrids(grids.g0[: stages + 1], grids.d, grids.n))
    except InfeasibleError:
        return True
    return False


def screened_reach(problem, grids: StageGrids, reach_fn: Callable, solve_fn: Callable, start: str,
                   final: str) -> tuple:
    """The screen of one full-grid pass: the forward reach from x0 (``reach_fn()``), after
    raising the whole problem's error (``diagnose``) when ``start_fails``. The engine keeps the
    reach for its diagnosis if the whole pass fails."""
    reach = reach_fn()
    if start_fails(problem, grids, reach, solve_fn):
        raise diagnose(problem, reach, reach[2], False, start, final)
    return reach


def solve_idp(
    problem,
    dx0: float,
    iterations: int = 5,
    reduction: float = 0.5,
    on_iteration: Callable[[int, Solution], None] | None = None,
    solve_fn: Callable | None = None,
    first: "Solution | InfeasibleError | None" = None,
) -> IDPResult:
    """Iterative DP (thesis 4.1.2): a full grid of spacing ``dx0``, then ``iterations - 1``
    passes on a tube around the last trajectory whose width shrinks by ``reduction`` while
    the number of nodes stays the same (so the spacing shrinks by ``reduction`` too). The tube
    is on the shift state x (layers stay fixed). ``solve_fn(problem, grids)``: the one-pass
    solver (default: ``hevdp.dp.solve``, the problem's engine). ``first``: the full-grid pass,
    when it is solved already (``first_pass_family``), or the error that pass raised."""
    if solve_fn is None:
        from . import solve as solve_fn
    lo, hi = problem.x_bounds
    grids = StageGrids.full(lo, hi, dx0, problem.n_stages)
    sols: list[Solution] = []
    width = hi - lo
    for it in range(iterations):
        if it > 0:
            width *= reduction
            grids = StageGrids.tube(sols[-1].x, width, grids.n, lo, hi)
        if it == 0 and isinstance(first, InfeasibleError):   # the shared pass found none from x0
            raise first
        sol = first if it == 0 and first is not None else solve_fn(problem, grids)
        sols.append(sol)
        if on_iteration is not None:
            on_iteration(it, sol)
    return IDPResult(sols)


def run(problem, dx: float, method: str = "idp", iterations: int = 5, reduction: float = 0.5,
        on_iteration: Callable[[int, Solution], None] | None = None,
        memory_hint: str | None = None, first: "Solution | InfeasibleError | None" = None) -> IDPResult:
    """Solve ``problem`` by IDP (``method="idp"``: ``iterations`` passes, the first on the full
    grid of spacing ``dx`` over ``problem.x_bounds``) or by one DP pass on that grid
    (``"dp"``, which first tries whether the problem fails in its first stages, ``start_fails``:
    a search over sizes solves many problems that do). Refuses a problem whose arrays cannot fit
    in memory before any work (``memory_hint``: what to change, for the message). ``first``:
    the full-grid pass when it is solved already (``first_pass_family``; IDP only), or the
    InfeasibleError it raised (raised here)."""
    from . import solve
    from .memory import GENERIC_HINT, check_problem

    lo, hi = problem.x_bounds
    check_problem(problem, StageGrids.nodes(lo, hi, dx), memory_hint or GENERIC_HINT)
    if method == "idp":
        return solve_idp(problem, dx, iterations, reduction, on_iteration, first=first)
    if method != "dp":
        raise ValueError(f"method must be 'idp' or 'dp', got {method!r}")
    sol = solve(problem, StageGrids.full(lo, hi, dx, problem.n_stages), screen_start=True)
    if on_iteration:
        on_iteration(0, sol)
    return IDPResult([sol])
