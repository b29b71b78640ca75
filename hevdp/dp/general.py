"""The compiled engine of a ``StepProblem`` (``engine="compiled"`` / ``"general"``): the model's
step function compiled by numba into a general kernel (``template_general.py``) whose next
state may be any function of state, control and inputs (``engine="compiled"`` takes the
one-state shift engine instead when the increment does not depend on the state,
``shift_step``).

The rule is the NumPy prototype's (``hevdp.dp.prototype``: interpolation of the next stage's
cost-to-go at the next state, linear in each state; boundary lines in x, per layer of a
second state; the penalty option), so both give the same optimum. The kernel module is
generated once per model (the step's module and name, the number of controls) and cached on
disk (``codegen``): the first solve compiles it (a line on standard error says so, with the
time it took last time), later ones load it. The kernel module imports the step function by
name from its module; one defined in a notebook or in a script's ``__main__`` is copied into
it as source, with what it reads there (``main_source``).

What the compile costs: the kernel module holds only what a step model uses, and each entry
point (one backward stage, its serial twin, the boundary lines of a stage, the forward pass;
one and two states) compiles on its first call only, so a one-state model compiles one
parallel loop, the boundary lines and the forward pass (``docs/engine.md``, "Compile time").
"""

from __future__ import annotations

import time
import types as pytypes

import numpy as np

from ..errors import InputError
from .blocks import backward_in_blocks
from .codegen import ModelFunctions, _FirstCallLocked, _make_private, _signature, checked_cache_dir, \
    finish_compile_apart, generate, in_numba_cache, load_kernels, load_source, start_compile_apart
from .compile_notice import announce, report_compiled, step_location
from .core import BISECT_ITERS, StageGrids, kernel_data
from .prototype import StepProblem, backward_infeasible, check_trajectory, control_table, pad, solution, \
    terminal_arrays, use_boundary_lines
from .step_parts import CONTROLS_OF

TEMPLATE = "template_general"
ENTRIES = ("stage1", "stage1_serial", "edges1", "forward1", "stage2", "stage2_serial", "edges2", "forward2")
PARALLEL = ("stage1", "stage2")       # compiled in a child process (codegen.compile_apart)
_WRAPPED: dict[str, dict] = {}


def main_source(step) -> str:
    """The source of a step function defined in ``__main__`` (a notebook, the script being
    run) and of what it reads there, for the kernel module to hold: modules as imports, numbers
    as constants, the plain functions of ``__main__`` it calls as their source, functions and
    classes of importable modules as imports. Anything else (an array, a NamedTuple instance)
    is an InputError: such data goes into params."""
    import inspect
    import numbers
    import textwrap

    from .step_parts import _names

    heads: list[str] = []
    bodies: list[str] = []
    seen: set[str] = set()

    def add(f):
        f = getattr(f, "py_func", f)
        if f.__name__ in seen:
            return
        seen.add(f.__name__)
        try:
            text = textwrap.dedent(inspect.getsource(f))
        except (OSError, TypeError) as exc:
            raise InputError(f"the compiled engine cannot read the source of {f.__name__} (defined in __main__): "
                             f"{exc}; move it into a module file and import it from there") from exc
        lines = text.splitlines()
        while lines and not lines[0].lstrip().startswith("def "):
            lines.pop(0)             # decorators: the kernel module compiles it itself
        bodies.append("\n".join(lines))
        for name in sorted(_names(f.__code__)):
            if name not in f.__globals__ or name in seen:
                continue
            v = f.__globals__[name]
            raw = getattr(v, "py_func", v)
            where = getattr(raw, "__module__", None)
            if isinstance(v, pytypes.ModuleType):
                heads.append(f"import {v.__name__} as {name}")
            elif isinstance(v, numbers.Integral):
                heads.append(f"{name} = {int(v)!r}")
            elif isinstance(v, numbers.Real):
                heads.append(f"{name} = float({str(float(v))!r})")
            elif isinstance(raw, pytypes.FunctionType) and where == "__main__":
                add(raw)
            elif where not in (None, "__main__") and "." not in getattr(raw, "__qualname__", "."):
                heads.append(f"from {where} import {raw.__qualname__} as {name}")
            else:
                raise InputError(
                    f"the step function {f.__name__} reads {name} (a {type(v).__name__}) from __main__, which the "
                    f"compiled engine cannot copy into its kernel module: pass it in params, or move the model "
                    f"into a module file and import it from there")

    add(step)
    return "\n".join(dict.fromkeys(heads)) + "\n\n\n" + "\n\n\n".join(reversed(bodies)) + "\n"


def kernel_module(problem: StepProblem):
    """The general kernel module bound to the problem's step, its entry points wrapped (the
    first call of each holds the kernel's file lock; the parallel ones compile in a child)."""
    module, name = step_location(problem.step)
    nu = control_table(problem.controls)[1].shape[1]
    if nu not in CONTROLS_OF:
        raise InputError(f"the compiled engine takes 1 to {max(CONTROLS_OF)} controls, got {nu}: combine some into one")
    funcs = ModelFunctions(module, (("__MODEL_STEP_SOURCE__", name),
                                    ("__CONTROLS_OF__", "hevdp.dp.step_parts", CONTROLS_OF[nu])))
    try:
        if module == "__main__":     # a notebook or a script: the kernel module holds the step's source
            line = f"from __main__ import {name} as MODEL_STEP_SOURCE"
            src = generate(TEMPLATE, funcs)
            assert line in src
            k = load_source(TEMPLATE, src.replace(line, f"{main_source(problem.step)}\nMODEL_STEP_SOURCE = {name}\n"))
        else:
            k = load_kernels(TEMPLATE, funcs)
    except ImportError as exc:
        raise InputError(f"the compiled engine cannot import the step function {name} from {module}: {exc}") from exc
    if k.__name__ not in _WRAPPED:
        folder = checked_cache_dir()
        lock = folder / f"{k.__name__}.lock"
        _WRAPPED[k.__name__] = {e: _FirstCallLocked(getattr(k, e), lock, folder, k.__name__,
                                                    apart=e if e in PARALLEL else None) for e in ENTRIES}
    return _WRAPPED[k.__name__]


def _compile_overlapped(entries: dict, cold: list[tuple[str, tuple]]) -> None:
    """Compile the cold entry points under the kernel's file lock: the parallel ones in child
    processes (``codegen.compile_apart``: this process then loads them from the cache and runs
    them at full speed), started first, while this process compiles the serial ones, so that on
    two cores the two compiles overlap. A child that fails leaves its kernel to this process (as
    ``compile_apart``). The entries count as warm afterwards (their first call is done)."""
    from filelock import FileLock

    some = entries[cold[0][0]]
    children = []
    try:
        with FileLock(str(some._lock_path)):
            for name, args in cold:
                if name in PARALLEL:
                    started = start_compile_apart(entries[name]._fn, args, some._folder, some._mod_name, name)
                    if started is not None:
                        children.append((name, *started))
            for name, args in cold:
                if name not in PARALLEL:
                    entries[name]._fn(*args)
            for name, proc, sig in children:
                finish_compile_apart(entries[name]._fn, proc, sig)
            children = []
            for name, args in cold:
                if name in PARALLEL:
                    entries[name]._fn(*args)
            _make_private(some._folder, some._mod_name)
    finally:
        for _, proc, _ in children:     # the model failed to compile here: its children too
            proc.kill()
            proc.wait()
    for name, _ in cold:
        entries[name]._warm = True


def _compiled_on_first_calls(entries: dict, calls: list[tuple[str, tuple]], states: int, quiet: bool) -> None:
    """Call each (entry, args) once (on scratch outputs) when some of them is not compiled or
    cached yet, announcing it first: the compile as a phase of its own, timed and recorded for
    the next announcement. A model numba cannot compile is an InputError."""
    from numba.core.errors import NumbaError

    cold = []
    for name, args in calls:
        fn = entries[name]._fn
        sig = _signature(fn, args)
        if sig not in fn.overloads and in_numba_cache(fn, sig) is not True:
            cold.append((name, args))
    if not cold:
        return
    t0 = announce(states, quiet)
    try:
        _compile_overlapped(entries, cold)
    except (NumbaError, TypeError) as exc:
        first = "\n".join(str(exc).strip().splitlines()[:12])
        raise InputError(
            f"numba cannot compile the step function for the compiled engine: {first}\n(the compiled engine "
            f"needs a function numba compiles: arithmetic, math and NumPy functions, np.where, tuples; params "
            f"as a float, an array or one NamedTuple of floats and arrays, not a tuple holding NamedTuples, "
            f"which numba's parallel loops cannot take; engine=\"prototype\" runs any Python)") from exc
    report_compiled(states, t0, quiet)


def backward_pass(problem: StepProblem, grids: StageGrids, parallel: bool = True, quiet: bool = False):
    """(Jext, BL, BH, YL, YH, transitions, first infeasible stage or -1), as
    ``prototype.backward_pass``; ``parallel=False``: the serial twins of the stage kernels."""
    return _backward(problem, grids, parallel, quiet)[:7]


def _backward(problem: StepProblem, grids: StageGrids, parallel: bool, quiet: bool):
    """``backward_pass`` and the forward pass to call: (..., (entry points, (name, arguments)))."""
    e = kernel_module(problem)
    N, n, d, pen = problem.n_stages, grids.n, float(grids.d), problem.pen
    U = control_table(problem.controls)[1]
    W = np.ascontiguousarray(np.asarray(problem.exo, dtype=float).reshape(N, -1))
    P = kernel_data(problem.params) if isinstance(problem.params, np.ndarray) else problem.params
    G0 = np.ascontiguousarray(grids.g0, dtype=np.float64)
    Jext, BL, BH, YL, YH = terminal_arrays(problem, grids)
    edges = use_boundary_lines(problem)
    two = problem.second is not None
    states = 2 if two else 1
    stage = e[("stage2" if two else "stage1") + ("" if parallel else "_serial")]
    if two:
        yg = problem.second.grid
        Jk = np.empty((n, yg[2]))
        args = lambda k: (k, U, W, P, (G0[k], d, n), (Jext[k + 1], G0[k + 1], BL[k + 1], BH[k + 1], YL[k + 1],
                                                       YH[k + 1]), yg, pen, Jk)
        fwd = ("forward2", (float(problem.x0), float(problem.second.x0), U, W, P, (G0, d, n), (Jext, BL, BH), yg,
                            (YL, YH), pen))
    else:
        Jk = np.empty(n)
        args = lambda k: (k, U, W, P, (G0[k], d, n), (Jext[k + 1], G0[k + 1], BL[k + 1], BH[k + 1]), pen, Jk)
        fwd = ("forward1", (float(problem.x0), U, W, P, (G0, d, n), (Jext, BL, BH), pen))
    if two:
        edge_args = lambda k, out, bl, bh: (k, U, W, P, (G0[k], d, n), args(k)[5], yg, Jk, out, bl, bh, BISECT_ITERS)
        edge_scratch = (np.empty((n + 1, yg[2] + 1)), np.empty(yg[2] + 1), np.empty(yg[2] + 1))
    else:
        edge_args = lambda k, out: (k, U, W, P, (G0[k], d, n), (Jext[k + 1], G0[k + 1], BL[k + 1], BH[k + 1]), Jk,
                                    out, BISECT_ITERS)
        edge_scratch = (np.empty(n + 1),)
    calls = [(stage_name(two, parallel), args(N - 1)), fwd]
    if edges:
        calls.append(("edges2" if two else "edges1", edge_args(N - 1, *edge_scratch)))
    _compiled_on_first_calls(e, calls, states, quiet)

    def stages(k_lo, k_hi):
        for k in range(k_hi - 1, k_lo - 1, -1):
            stage(*args(k))
            if edges and two:
                ok = e["edges2"](*edge_args(k, Jext[k], BL[k], BH[k]))
            elif edges:
                ok, BL[k], BH[k] = e["edges1"](*edge_args(k, Jext[k]))
            else:
                ok = bool((Jk < np.inf).any())
                Jext[k] = pad(Jk)
            if not ok:
                return (N - k) * n * (yg[2] if two else 1) * U.shape[0], k
        return (k_hi - k_lo) * n * (yg[2] if two else 1) * U.shape[0], -1

    transitions, bad = backward_in_blocks(N, stages)
    return Jext, BL, BH, YL, YH, int(transitions), int(bad), (e, fwd)


def stage_name(two: bool, parallel: bool) -> str:
    return ("stage2" if two else "stage1") + ("" if parallel else "_serial")


def solve(problem: StepProblem, grids: StageGrids, screen_start: bool = False, parallel: bool = True,
          quiet: bool = False):
    """One backward pass of the compiled engine on ``grids`` and the forward reconstruction
    from x0. ``engine="compiled"``: on the one-state shift engine when the problem fits there
    (``shift_step.shift_problem``; ``screen_start`` as ``onestate.solve``), else the general
    kernel (``screen_start`` ignored, as in the prototype)."""
    if problem.engine == "compiled":
        from . import shift_step
        shifted = shift_step.shift_problem(problem)
        if shifted is not None:
            return shift_step.solve(problem, shifted, grids, screen_start, quiet)
    t0 = time.perf_counter()
    Jext, BL, BH, YL, YH, transitions, bad, (e, (fname, fargs)) = _backward(problem, grids, parallel, quiet)
    if bad >= 0:
        raise backward_infeasible(problem, grids, bad)
    out = e[fname](*fargs)
    if problem.second is None:
        X, jidx, L, fail = out
        Y = None
    else:
        X, Y, jidx, L, fail = out
    check_trajectory(problem, grids, X, Y, L, fail)
    return solution(problem, grids, X, Y, jidx, L, transitions, t0, Jext[0], BL, BH)
