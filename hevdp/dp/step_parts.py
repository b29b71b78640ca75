"""Small numba pieces the general kernel (``template_general.py``) binds by the shape of a
model's ``step``: the control value handed to ``step`` (a float for one control, a tuple for
several) and the conversion of what ``step`` returns to floats (a model written with
``np.where`` returns 0-d arrays under numba, plain floats otherwise)."""

from __future__ import annotations

import types as pytypes

from numba import njit, types
from numba.extending import overload


def as_float(v):
    """``float(v)``; under numba also for a 0-d array (``np.where`` of scalars)."""
    return float(v)


@overload(as_float, inline="always")
def _as_float_numba(v):
    if isinstance(v, types.Array):
        return lambda v: v.item()
    return lambda v: float(v)


@njit(cache=True, inline="always")
def one_control(U, j):
    """The value of control combination j of a model with one control: a float."""
    return U[j, 0]


@njit(cache=True, inline="always")
def two_controls(U, j):
    """The values of control combination j of a model with two controls: a pair."""
    return U[j, 0], U[j, 1]


@njit(cache=True, inline="always")
def three_controls(U, j):
    """The values of control combination j of a model with three controls: a triple."""
    return U[j, 0], U[j, 1], U[j, 2]


CONTROLS_OF = {1: "one_control", 2: "two_controls", 3: "three_controls"}


def jit_step(fn, inline: bool = False):
    """The model's step function for the general kernel: numba-compiled, with the
    plain Python helper functions of its own module that it calls (directly or through other
    helpers) compiled as well, so that a model needs no numba decorator at all. The model's
    module is not changed: the compiled copies call each other through a globals mapping of
    their own. A numba function (``@njit``) is compiled from its Python source the same way.
    ``inline``: the step itself is inlined at numba's level where it is called (its helpers
    stay calls)."""
    from numba import njit as _njit

    done: dict = {}

    def jitted(f):
        f = getattr(f, "py_func", f)
        if f in done:
            return done[f]
        glb = dict(f.__globals__)
        copy = pytypes.FunctionType(f.__code__, glb, f.__name__, f.__defaults__, f.__closure__)
        out = _njit(copy, inline="always") if inline and f is top else _njit(copy)
        done[f] = out
        for name in _names(f.__code__):
            v = glb.get(name)
            if isinstance(v, pytypes.FunctionType) and v.__module__ == fn_module:
                glb[name] = jitted(v)
        return out

    top = getattr(fn, "py_func", fn)
    fn_module = getattr(top, "__module__", None)
    return jitted(fn)


def _names(code) -> set[str]:
    """The global names a code object and its nested code objects read."""
    out = set(code.co_names)
    for c in code.co_consts:
        if isinstance(c, pytypes.CodeType):
            out |= _names(c)
    return out
