"""The DP engine: deterministic dynamic programming. It knows nothing about vehicles; a model
hands it one step function (the front door) or numba functions for the shift engines, whose
state has an increment that does not depend on it (``x_{k+1} = x_k + S[k, j]``), optionally
times a layered secondary state y (``docs/engine.md``, ``docs/extending.md``).

Entry points:

* ``StepProblem``: a model as one function ``step(k, x, u, w, params) -> (x_next, cost)``, any
  next state, controls by name, an optional ``SecondState``; solved as a NumPy prototype
  (``hevdp.dp.prototype``) or compiled (``engine="compiled"``: the general kernel,
  ``hevdp.dp.general``, or the one-state shift engine when the increment does not depend on
  the state, ``hevdp.dp.shift_step``);
* ``ModelSpec``: a model's numba functions, optional parts and promises (``hevdp.dp.model``);
* ``OneStateProblem`` / ``LayeredProblem``: a problem on the one-state or the layered engine;
* ``solve(problem, grids)``: one backward pass and the forward reconstruction on ``grids``;
* ``solve_idp(problem, dx0, iterations, reduction)``: iterative DP (thesis 4.1.2);
* ``run(problem, dx, method)``: IDP or one full-grid pass (what the studies call);
* ``first_pass_family(problems, dx)``: the full-grid pass of problems that differ only in a
  model parameter (``onestate.solve_family``) or only in x0 (``onestate.solve_starts``), in one
  backward recursion, for ``run(first=)``;
* ``StageGrids``, ``LayerGrid``, ``Solution``, ``IDPResult``: grids and results.
"""

from __future__ import annotations

from ..numba_cache import install as _recover_stale_numba_caches

_recover_stale_numba_caches()   # before the engine's and the models' numba functions are defined

from .core import IDPResult, Solution, StageGrids, run, solve_idp  # noqa: E402
from .layered import LayeredProblem, LayerGrid  # noqa: E402
from .model import ModelSpec  # noqa: E402
from .onestate import OneStateProblem  # noqa: E402
from .prototype import SecondState, StepProblem  # noqa: E402

__all__ = ["IDPResult", "LayerGrid", "LayeredProblem", "ModelSpec", "OneStateProblem", "Solution", "StageGrids",
           "SecondState", "StepProblem", "backward_pass", "first_pass_family", "run", "solve", "solve_idp"]


def _engine(problem):
    from . import layered, onestate, prototype
    if isinstance(problem, LayeredProblem):
        return layered
    if isinstance(problem, OneStateProblem):
        return onestate
    if isinstance(problem, StepProblem):
        if problem.engine in ("compiled", "general"):
            from . import general
            return general
        return prototype
    raise TypeError(f"not a DP problem: {type(problem).__name__}")


def solve(problem, grids: StageGrids, screen_start: bool = False) -> Solution:
    """One DP pass on ``grids`` (backward recursion, forward reconstruction from x0) with the
    problem's engine. Raises ``InfeasibleError`` with the first infeasible time step.
    ``screen_start``: first check whether the problem fails in its first stages
    (``core.start_fails``; the one-state and layered engines)."""
    return _engine(problem).solve(problem, grids, screen_start=screen_start)


def backward_pass(problem, grids: StageGrids) -> tuple:
    """The backward recursion alone (the engine's arrays; see ``onestate.backward_pass`` and
    ``layered.backward_pass``)."""
    return _engine(problem).backward_pass(problem, grids)


def first_pass_family(problems, dx: float) -> "list[Solution] | None":
    """The full-grid pass (spacing ``dx`` over ``x_bounds``: the first pass of ``run``) of
    every problem of a family in one backward recursion, when their engine can (the one-state
    engine's ``solve_family``: problems that differ only in their model's family parameter,
    such as the current weight beta of a cost study); hand each member's pass to
    ``run(..., first=)``. Bit for bit the passes ``run`` would compute. None when they are no
    such family or the shared pass does not succeed: solve them one by one. Problems that
    differ only in their initial state x0 (the periodic study's SOC_0 values with a free end)
    share their backward recursion the same way (``onestate.solve_starts``); a member without
    a trajectory from its x0 gets the ``InfeasibleError`` its pass raises (``run(first=)``
    raises it)."""
    if not problems:
        return None
    engine = _engine(problems[0])
    lo, hi = problems[0].x_bounds
    grids = StageGrids.full(lo, hi, dx, problems[0].n_stages)
    for shared in (getattr(engine, "solve_family", None), getattr(engine, "solve_starts", None)):
        sols = None if shared is None else shared(problems, grids)
        if sols is not None:
            return sols
    return None
