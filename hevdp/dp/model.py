"""A model as the engine sees it: ``ModelSpec``, declared next to the model's numba functions.

A model gives its numba functions by reference (``@njit(cache=True)``, defined at the top level
of an importable module: the engine writes a kernel module that imports them by name, so numba
inlines them into the loops and caches the result, see ``codegen``). The optional parts take
the engine's defaults below; the promises are named fields the engine spot-checks before each
backward pass (``layered._check_promises``).

One-state models (``OneStateProblem``)::

    features(x, p, t, out)                 per-state features of x into out[:n_features]
    cost(k, F, i, u, w, p, t) -> float     stage cost from the state of column i of F; +inf: infeasible
    cost_shared(k, F, i, u, w, p, t) -> float   optional, with cost_finish and family_parameter:
    cost_finish(s, u, q, p) -> float            the cost split for a family of problems that differ
                                                only in the parameter p.<family_parameter> = q:
                                                cost == cost_finish(cost_shared(...), u, q, p)
                                                bit for bit, +inf exactly where cost_shared is, and
                                                cost_shared not reading the parameter (the engine
                                                then solves a family's full-grid pass at once,
                                                ``onestate.solve_family``)

Layered models (``LayeredProblem``; y the secondary state, v the second control)::

    features(x, p, t, out)
    cost(k, F, i, y, u, v, w, p, t) -> float
    next(k, F, i, y, u, v, w, p, t) -> float                 next y (default: y, one layer)
    control_range(k, F, i, y, v, w, p, t) -> (u_lo, u_hi)    a superset of the u with a finite
                                                              cost (default: every u)
    cost_lower_bound(k, F, i, y, ua, ub, v, w, p, t) -> (c_a, c_b)  a line in u below cost over
                                                              [ua, ub], its values at ua and ub
                                                              (default: none, no branch and bound)
    reset_class(k, F, i, u, v, w, p, t) -> int               0 infeasible, 1 a reset (same cost
                                                              and next y from every layer), 2 depends
                                                              on the layer (default: none, no resets)
    next_of_class(k, c, y, v, w, p, t) -> float              required with reset_class: the next y
                                                              of every transition of class c (1, 2)
                                                              from y (next may depend on x and u
                                                              only through the class)

k: stage; F: the features of a block of states (column i); w: the exogenous inputs of stage k
(row k of ``exo``); p, t: the problem's ``params`` and ``tables``: a float64 array or a
``NamedTuple`` of floats and arrays (named fields instead of index constants; numba compiles
and caches them as any argument).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from numba import njit

from .codegen import ModelFunctions


@njit(cache=True, inline="always")
def same_layer(k, F, i, y, u, v, w, p, t):
    """Default next secondary value: y itself (a problem with one layer, e.g. a second control
    without a second state)."""
    return y


@njit(cache=True, inline="always")
def every_control(k, F, i, y, v, w, p, t):
    """Default admissible control range: says nothing (every u)."""
    return -np.inf, np.inf


@njit(cache=True, inline="always")
def no_lower_bound(k, F, i, y, ua, ub, v, w, p, t):
    """Default cost lower bound: says nothing (never used: no branch and bound without one)."""
    return -np.inf, -np.inf


@njit(cache=True, inline="always")
def same_layer_of_class(k, c, y, v, w, p, t):
    """Default next y per transition class, unused without resets: y itself."""
    return y


@njit(cache=True, inline="always")
def layer_dependent(k, F, i, u, v, w, p, t):
    """Default transition class: every transition depends on the layer (no resets)."""
    return 2


@njit(cache=True, inline="always")
def shared_is_cost(s, u, q, p):
    """Default cost_finish: the shared part is the whole cost (no family parameter)."""
    return s


def _where(fn) -> tuple[str, str]:
    """(module, name) of a top-level numba function."""
    py = getattr(fn, "py_func", None)
    if py is None:
        raise TypeError(f"{fn!r} is not a numba function: decorate it with @njit(cache=True)")
    if "<locals>" in py.__qualname__ or py.__module__ == "__main__":
        raise TypeError(f"{py.__qualname__} must be defined at the top level of an importable module "
                        f"(the engine's kernel module imports it by name), not in {py.__module__}")
    return py.__module__, py.__name__


@dataclass(frozen=True)
class ModelSpec:
    """A model's numba functions (by reference), optional parts and promises.

    features, cost, n_features: required (see the module docstring for the signatures).
    next, control_range, cost_lower_bound, reset_class: optional, layered engine only; None
    takes the default (``same_layer``, ``every_control``, no branch and bound, no resets).
    Giving ``cost_lower_bound`` turns the branch and bound on (with y_next_independent_of_x);
    giving ``reset_class`` turns the reset phase on.
    Promises (layered engine; spot-checked, a broken one raises ValueError):
    y_next_independent_of_x: ``next`` does not depend on x (the kernel then computes it once
    per layer and control pair); cost_independent_of_y: with it, ``cost`` does not depend on y
    either (one cost evaluation for all layers). ``next_of_class``, required with
    ``reset_class``: ``next`` depends on x and u only through the transition's class and equals
    ``next_of_class`` of that class (the reset kernels look the next layer up once per layer
    and v instead of once per transition; spot-checked as the promises).
    family_parameter, cost_shared, cost_finish: optional together, one-state engine only: the
    cost split of a family (module docstring); ``onestate.solve_family`` checks the split
    against ``cost`` on sample transitions before it uses it.
    """

    features: Callable
    cost: Callable
    n_features: int
    next: Callable | None = None
    control_range: Callable | None = None
    cost_lower_bound: Callable | None = None
    reset_class: Callable | None = None
    next_of_class: Callable | None = None
    y_next_independent_of_x: bool = False
    cost_independent_of_y: bool = False
    family_parameter: str | None = None
    cost_shared: Callable | None = None
    cost_finish: Callable | None = None

    def __post_init__(self):
        if int(self.n_features) < 1:
            raise ValueError("n_features must be at least 1 (a model without features fills a dummy one)")
        for name in ("features", "cost", "next", "control_range", "cost_lower_bound", "reset_class", "next_of_class",
                     "cost_shared", "cost_finish"):
            fn = getattr(self, name)
            if fn is not None:
                _where(fn)
        if self.cost_independent_of_y and not self.y_next_independent_of_x:
            raise ValueError("cost_independent_of_y needs y_next_independent_of_x")
        if (self.next_of_class is None) != (self.reset_class is None):
            raise ValueError("reset_class and next_of_class go together: the reset kernels take the next y "
                             "of each transition class from next_of_class")
        if len({self.family_parameter is None, self.cost_shared is None, self.cost_finish is None}) > 1:
            raise ValueError("family_parameter, cost_shared and cost_finish go together: the family kernel "
                             "evaluates cost_shared once for all members and cost_finish per member")

    @property
    def resets(self) -> bool:
        return self.reset_class is not None

    @property
    def prunes(self) -> bool:
        """Whether the layered engine runs its branch and bound for this model."""
        return self.cost_lower_bound is not None and self.y_next_independent_of_x

    def functions(self, layered: bool) -> ModelFunctions:
        """The kernel template's placeholders bound to this model's functions (and defaults)."""
        roles = [("__MODEL_FEATURES__", self.features), ("__MODEL_COST__", self.cost)]
        if not layered:
            roles += [("__MODEL_COST_SHARED__", self.cost_shared or self.cost),
                      ("__MODEL_COST_FINISH__", self.cost_finish or shared_is_cost)]
        if layered:
            roles += [("__MODEL_NEXT__", self.next or same_layer),
                      ("__MODEL_CLASS__", self.reset_class or layer_dependent),
                      ("__MODEL_NEXT_OF_CLASS__", self.next_of_class or same_layer_of_class),
                      ("__MODEL_URANGE__", self.control_range or every_control),
                      ("__MODEL_COST_LB__", self.cost_lower_bound or no_lower_bound)]
        module = _where(self.cost)[0]
        # what the layered kernel may run for this model (template_layered.backward)
        constants = (("MODEL_RESETS", self.resets), ("MODEL_YFIX", self.y_next_independent_of_x),
                     ("MODEL_YSHARED", self.cost_independent_of_y), ("MODEL_PRUNES", self.prunes)) if layered else ()
        return ModelFunctions(module, tuple((ph, *_where(fn)) for ph, fn in roles), constants)
