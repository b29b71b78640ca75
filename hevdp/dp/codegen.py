"""Binding a model's numba functions into the engine's kernel templates.

numba inlines a called jitted function only when it is a compile-time global, and it cannot
cache a kernel that receives functions as arguments. So the engine keeps its kernels as
templates (``template_*.py``) and, for each model, writes a copy into a kernel cache folder,
then imports that module. numba's on-disk cache then works as for any module: a second run
does not recompile. In the copy, the line ``#include model imports`` becomes one import per
model function (``from hevdp.vehicles.series.dp_model import soc_cost as MODEL_COST``) and the line
``#include template_common`` the text of ``template_common.py`` (the helpers both kernel
templates share).

The generated file name carries a hash of the generated text and the source files of the
model's modules and of every module they import within their own top-level package,
transitively (``model_sources``: a helper the model inlines from another module of hevdp, a
constant it reads), so a change of any produces a fresh module (numba alone does not notice
changes in called functions of other modules).

Trust: the cache folder holds code this process imports (the generated ``.py``, its ``.pyc``)
and numba's pickles (``.nbi``/``.nbc``), which run code when loaded. So the folder (the cache
root, ``kernels/`` and its ``__pycache__/``) must belong to the current user and not be
writable by group or others, and so must the files of a kernel before it is imported;
otherwise ``KernelCacheError`` (exit 2) names the folder and the cure. hevdp creates the
folders 0700 and its files 0600. A damaged numba entry (truncated or empty pickle) is discarded
and the kernel recompiled, with one warning line (``docs/reliability.md``).
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import os
import pickle
import stat
import subprocess
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

from filelock import FileLock

from ..errors import InputError

_TEMPLATE_DIR = Path(__file__).resolve().parent
ENTRY_POINTS = ("backward", "backward_family", "forward", "reach_forward")   # called from Python: first call locked
COMPILED_APART = ("backward", "backward_family")   # entry points a child process compiles (fresh parallel code is slow)
_LOADED: dict[str, ModuleType] = {}


class KernelCacheError(InputError):
    """A kernel cache folder or file that another user could have written (exit code 2)."""


def _cache_root() -> Path:
    root = os.environ.get("HEVDP_CACHE_DIR")
    return Path(root) if root else Path.home() / ".cache" / "hevdp"


_CURE = "it holds code that hevdp imports and runs"


def _check_private(path: Path, folder: Path) -> None:
    """``path`` must belong to the current user and not be writable by group or others."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return
    kind = "folder" if stat.S_ISDIR(st.st_mode) else "file"
    fix = (f"remove it or point HEVDP_CACHE_DIR to a folder of your own (hevdp creates it "
           f"private); kernel cache {folder}")
    if st.st_uid != os.geteuid():
        raise KernelCacheError(
            f"kernel cache {kind} {path} belongs to uid {st.st_uid}, not to you (uid {os.geteuid()}); "
            f"{_CURE}: {fix}")
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        raise KernelCacheError(
            f"kernel cache {kind} {path} is writable by group or others (mode {stat.S_IMODE(st.st_mode):04o}); "
            f"{_CURE}: make it private (chmod go-w {path}) or {fix}")


def checked_cache_dir(create: bool = True) -> Path:
    """The kernel cache folder after the trust check of the folders hevdp uses (the cache root,
    ``kernels/``, ``kernels/__pycache__/``); missing ones are created 0700 (with ``create``).
    Raises ``KernelCacheError``."""
    root = _cache_root()
    folder = root / "kernels"
    for path in (root, folder, folder / "__pycache__"):
        if create and not path.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
            try:
                os.mkdir(path, 0o700)
            except FileExistsError:
                pass
        _check_private(path, folder)
    return folder


def _module_files(folder: Path, mod_name: str) -> list[Path]:
    """The generated source and the cache entries (bytecode, numba index and data) of a module."""
    return [folder / f"{mod_name}.py", *sorted((folder / "__pycache__").glob(f"{mod_name}.*"))]


def _write_private(path: Path, text: str) -> None:
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)  # atomic: parallel workers never import a half-written file
    except BaseException as exc:   # a full disk or Ctrl-C: no temporary file stays, the message names the file
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError) and not exc.filename:
            exc.filename = str(path)
        raise


@dataclass(frozen=True)
class ModelFunctions:
    """Where a model's numba functions live: per template placeholder (``"__MODEL_COST__"``)
    the function's name in ``module`` (``("__MODEL_COST__", "soc_cost")``) or, for a function
    of another module, ``(placeholder, module, name)``. ``hevdp.dp.model.ModelSpec`` builds it
    from the functions themselves. ``constants``: what the model is, as module constants of the
    kernel (``MODEL_RESETS = True``); numba drops a branch on a constant before typing it, so
    a kernel never compiles the stage functions its model cannot use."""

    module: str
    names: tuple[tuple[str, ...], ...]
    constants: tuple[tuple[str, bool], ...] = ()   # (name, value): module constants of the kernel

    def imports(self) -> list[tuple[str, str, str]]:
        """(alias in the template, module, function name) per placeholder."""
        out = []
        for entry in self.names:
            placeholder, *where = entry
            module, name = (self.module, where[0]) if len(where) == 1 else where
            out.append((placeholder.strip("_"), module, name))
        return out

    def modules(self) -> list[str]:
        return sorted({m for _, m, _ in self.imports()} | {self.module})


def _module_path(module_name: str) -> Path | None:
    """The source file of a module (None for a namespace package or a module without one)."""
    try:
        spec = importlib.util.find_spec(module_name)
    except (ImportError, ValueError):
        return None
    if spec is None or spec.origin is None or not spec.origin.endswith(".py"):
        return None
    return Path(spec.origin)


@functools.lru_cache(maxsize=512)
def _imports_of(digest: str, data: bytes, module_name: str, is_package: bool) -> tuple[str, ...]:
    """The absolute names a module's top-level statements import (a ``from X import y`` also as
    ``X.y``, which may be a submodule); memoised on the source's digest, since every solve
    computes its kernel's name."""
    package = module_name if is_package else module_name.rpartition(".")[0]
    names: list[str] = []
    todo = list(ast.parse(data).body)
    while todo:
        node = todo.pop()
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            try:
                base = importlib.util.resolve_name("." * node.level + (node.module or ""), package) \
                    if node.level else node.module
            except (ImportError, ValueError):
                continue
            names += [base] + [f"{base}.{a.name}" for a in node.names if a.name != "*"]
        elif isinstance(node, (ast.If, ast.Try)):   # imports under a guard still run at import
            todo += [*node.body, *node.orelse, *getattr(node, "finalbody", []),
                     *(s for h in getattr(node, "handlers", []) for s in h.body)]
    return tuple(names)


def model_sources(modules: list[str]) -> dict[str, str]:
    """Module name -> sha256 of its source, for the model's ``modules`` and every module they
    import at their top level within their own top-level package (for hevdp's models: within
    hevdp), transitively. A kernel inlines the model's functions and the helpers they call and
    freezes the globals they read, from whichever of these modules they come."""
    out: dict[str, str] = {}
    todo = list(modules)
    roots = {m.partition(".")[0] for m in modules}
    while todo:
        name = todo.pop()
        if name in out or name.partition(".")[0] not in roots:
            continue
        path = _module_path(name)
        if path is None:
            if name in modules:
                raise ImportError(f"model module {name!r} not found")
            continue
        data = path.read_bytes()
        out[name] = hashlib.sha256(data).hexdigest()
        todo += _imports_of(out[name], data, name, path.name == "__init__.py")
    return out


def kernel_sources(model: ModelFunctions) -> str:
    """What of the model's code a kernel's name covers (``model_sources``), as one text."""
    return "".join(f"{name}:{digest}\n" for name, digest in sorted(model_sources(model.modules()).items()))


INCLUDE_IMPORTS = "#include model imports"
INCLUDE_COMMON = "#include template_common"
INCLUDE_ONESTATE = "#include template_onestate"   # a template built on the one-state kernels, whole


def generate(template: str, model: ModelFunctions) -> str:
    """The text of the kernel module of ``template`` bound to ``model``."""
    src = (_TEMPLATE_DIR / f"{template}.py").read_text()
    if INCLUDE_ONESTATE in src:
        src = src.replace(INCLUDE_ONESTATE, (_TEMPLATE_DIR / "template_onestate.py").read_text())
    imports = "\n".join([f"from {m} import {name} as {alias}" for alias, m, name in model.imports()]
                        + [f"{name} = {bool(value)!r}" for name, value in model.constants])
    src = src.replace(INCLUDE_IMPORTS, imports)
    if INCLUDE_COMMON in src:
        common = (Path(__file__).resolve().parent / "template_common.py").read_text()
        body = common[common.index("INF = "):]  # the helpers, without its header and imports
        src = src.replace(INCLUDE_COMMON, body)
    src = src.replace("__MODEL_MODULE__", model.module)   # placeholder imports of a template of its own
    for placeholder, *where in model.names:
        src = src.replace(placeholder, where[-1])
    return src


def load_kernels(template: str, model: ModelFunctions) -> ModuleType:
    """Import (generating it first when needed) the kernel module of ``template`` bound to ``model``."""
    src = generate(template, model)
    return load_source(template, src, kernel_sources(model))


def kernel_name(template: str, model: ModelFunctions) -> str:
    """The name of the kernel module ``load_kernels`` imports for ``template`` and ``model``
    (nothing generated, written or compiled)."""
    return _module_name(template, generate(template, model), kernel_sources(model))


def _module_name(template: str, src: str, sources: str) -> str:
    return f"hevdp_kernel_{template}_{hashlib.sha256((src + sources).encode()).hexdigest()[:16]}"


def load_source(template: str, src: str, sources: str = "") -> ModuleType:
    """Import the kernel module of ``template`` whose text is ``src`` (written to the private
    kernel cache first when needed); ``sources``: digests of the modules it imports, part of its
    name. ``load_kernels`` for a generated text; a text that holds the model's code itself (a
    step function from ``__main__``, ``hevdp.dp.general``) comes here directly."""
    mod_name = _module_name(template, src, sources)
    folder = checked_cache_dir()
    if mod_name in _LOADED:
        return _LOADED[mod_name]
    for f in _module_files(folder, mod_name):
        _check_private(f, folder)
    path = folder / f"{mod_name}.py"
    if not path.exists() or path.read_text() != src:
        _write_private(path, src)
    spec = importlib.util.spec_from_file_location(mod_name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    spec.loader.exec_module(module)
    lock = folder / f"{mod_name}.lock"
    for name in ENTRY_POINTS:
        if hasattr(module, name):
            setattr(module, name, _FirstCallLocked(getattr(module, name), lock, folder, mod_name,
                                                   apart=name if name in COMPILED_APART else None))
    _LOADED[mod_name] = module
    return module


class _FirstCallLocked:
    """A kernel entry point whose first call in this process (where numba compiles it or
    loads it from its cache) holds an exclusive file lock: sweep workers starting at the same
    time must not write numba's cache files of the same kernel concurrently (found in
    development: two workers compiling one kernel left a cache that crashed later loads).

    A numba cache entry that fails to load (an exception raised in numba's caching code: a
    truncated ``.nbc``, an empty ``.nbi``) discards the module's cache entries and the call is
    repeated, which recompiles; one warning line names the cache. Afterwards the module's cache
    files lose any group/other write bit a permissive umask gave them (the trust check).

    ``apart`` (the entry point's name): when numba's cache has no entry for the call's
    argument types, a child process compiles it (``compile_apart``) and this process loads it
    from the cache. A process runs the parallel kernels it compiled itself 3.3-3.6x slower than
    the same kernels loaded from the cache (numba issue 10617, measured in
    ``docs/dev/notes.md``): without this, the first run on a fresh machine, a
    sweep worker that compiled, a benchmark worker with a cold cache all ran the slow code for
    as long as they lived."""

    def __init__(self, fn, lock_path: Path, folder: Path | None = None, mod_name: str | None = None,
                 apart: str | None = None):
        self._fn = fn
        self._lock_path = lock_path
        self._folder = folder
        self._mod_name = mod_name
        self._apart = apart
        self._warm = False
        self.__doc__ = fn.__doc__

    def _first_call(self, args):
        if self._apart is not None and self._folder is not None:
            compile_apart(self._fn, args, self._folder, self._mod_name, self._apart)
        try:
            return self._fn(*args)
        except Exception as exc:
            if self._folder is None or not _from_numba_cache(exc):
                raise
            gone = _discard_entries(self._folder, self._mod_name)
            sys.stderr.write(
                f"warning: damaged numba cache of kernel {self._mod_name} in {self._folder / '__pycache__'} "
                f"({type(exc).__name__}: {(str(exc).splitlines() or [''])[0][:80]}): {gone} entries "
                f"discarded, recompiling\n")
            sys.stderr.flush()
            return self._fn(*args)

    def __call__(self, *args):
        if self._warm:
            return self._fn(*args)
        with FileLock(str(self._lock_path)):
            out = self._first_call(args)
            if self._folder is not None:
                _make_private(self._folder, self._mod_name)
        self._warm = True
        return out


def _signature(fn, args) -> tuple:
    """The numba argument types of a call of dispatcher ``fn`` (as the dispatcher types them)."""
    return tuple(fn.typeof_pyval(a) for a in args)


def in_numba_cache(fn, sig: tuple) -> bool | None:
    """Whether numba's disk cache of dispatcher ``fn`` has an entry for the argument types
    ``sig`` (for this process's code generator: CPU and features); None when it cannot tell
    (no disk cache, or numba internals other than those of 0.59-0.68)."""
    try:
        cache = fn._cache
        key = cache._index_key(sig, fn.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except (AttributeError, OSError, EOFError, pickle.UnpicklingError, TypeError, ValueError):
        return None


def compile_apart(fn, args, folder: Path, mod_name: str, name: str) -> bool:
    """Compile kernel ``name`` of module ``mod_name`` (in ``folder``) for the types of ``args``
    in a child process, so that this process loads it from numba's cache (``_FirstCallLocked``).
    Nothing to do when this process has it or the cache holds it already. Returns whether the
    cache holds it afterwards; when the child fails (e.g. a model module this process imported
    from a path the child cannot see), this process compiles it itself as before (slower code,
    the same results)."""
    started = start_compile_apart(fn, args, folder, mod_name, name)
    if started is None:
        return True
    return finish_compile_apart(fn, *started)


def start_compile_apart(fn, args, folder: Path, mod_name: str, name: str):
    """``compile_apart``'s child, started and not waited for (this process may compile other
    kernels meanwhile): (process, signature), or None when nothing is to be done or the child
    cannot start. ``finish_compile_apart`` waits for it."""
    sig = _signature(fn, args)
    if sig in fn.overloads or in_numba_cache(fn, sig) is not False:
        return None
    payload = pickle.dumps({"folder": str(folder), "module": mod_name, "name": name, "sig": sig,
                            "path": list(sys.path)})
    try:
        proc = subprocess.Popen([sys.executable, "-m", "hevdp.dp.codegen"], stdin=subprocess.PIPE,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        proc.stdin.write(payload)
        proc.stdin.close()
    except OSError:
        return None
    return proc, sig


def finish_compile_apart(fn, proc, sig, timeout: float = 3600) -> bool:
    """Wait for a child of ``start_compile_apart``; whether the cache holds the kernel now."""
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return False
    return proc.returncode == 0 and in_numba_cache(fn, sig) is True


def _compile_child() -> int:
    """The child of ``compile_apart``: reads its request (a pickle on standard input, from the
    parent process), imports the kernel module from the private kernel cache (the same trust
    checks as ``load_kernels``) and compiles the kernel for the requested types (numba saves
    it to its cache)."""
    req = pickle.loads(sys.stdin.buffer.read())
    sys.path[:] = req["path"]
    folder = checked_cache_dir()
    if Path(req["folder"]).resolve() != folder.resolve():
        return 2
    mod_name = req["module"]
    for f in _module_files(folder, mod_name):
        _check_private(f, folder)
    spec = importlib.util.spec_from_file_location(mod_name, folder / f"{mod_name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    spec.loader.exec_module(module)
    getattr(module, req["name"]).compile(req["sig"])
    return 0


def _from_numba_cache(exc: BaseException) -> bool:
    """Whether the exception (or one it was raised from) came out of numba's cache loading."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        for frame in traceback.extract_tb(exc.__traceback__):
            if frame.filename.replace(os.sep, "/").endswith("numba/core/caching.py"):
                return True
        exc = exc.__cause__ or exc.__context__
    return False


def _discard_entries(folder: Path, mod_name: str) -> int:
    """Remove the numba index and data files of a kernel module; returns how many."""
    n = 0
    for f in (folder / "__pycache__").glob(f"{mod_name}.*"):
        if f.suffix in (".nbi", ".nbc"):
            f.unlink(missing_ok=True)
            n += 1
    return n


def _make_private(folder: Path, mod_name: str) -> None:
    for f in _module_files(folder, mod_name):
        try:
            mode = stat.S_IMODE(os.stat(f).st_mode)
            if mode & 0o022:
                os.chmod(f, mode & ~0o022)
        except FileNotFoundError:
            pass


if __name__ == "__main__":
    sys.exit(_compile_child())
