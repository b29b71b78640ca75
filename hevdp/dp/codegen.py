"""Binding a model's numba functions into the engine's kernel templates.

numba inlines a called jitted function only when it is a compile-time global, and it cannot
cache a kernel that receives functions as arguments. So the engine keeps its kernels as
templates (``template_*.py``) and, for each model, writes a copy whose placeholder imports name
the model's functions into a kernel cache folder, then imports that module. numba's on-disk
cache then works as for any module: a second run does not recompile.

The generated file name carries a hash of the template, the model's source file and the
function names, so a change of either produces a fresh module (numba alone does not notice
changes in called functions of other modules).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

from filelock import FileLock

_TEMPLATE_DIR = Path(__file__).resolve().parent
ENTRY_POINTS = ("backward", "forward", "reach_forward")   # called from Python: first call locked
_LOADED: dict[str, ModuleType] = {}


def kernel_cache_dir() -> Path:
    """Folder of generated kernel modules: ``$HEVDP_CACHE_DIR`` or ``~/.cache/hevdp/kernels``."""
    root = os.environ.get("HEVDP_CACHE_DIR")
    base = Path(root) if root else Path.home() / ".cache" / "hevdp"
    return base / "kernels"


@dataclass(frozen=True)
class ModelFunctions:
    """Where a model's numba functions live: an importable module and the function names
    that replace the template's placeholders (``{"__MODEL_COST__": "soc_cost", ...}``)."""

    module: str
    names: tuple[tuple[str, str], ...]


def _source_digest(module_name: str) -> str:
    spec = importlib.util.find_spec(module_name)
    if spec is None or spec.origin is None:
        raise ImportError(f"model module {module_name!r} not found")
    return hashlib.sha256(Path(spec.origin).read_bytes()).hexdigest()


def load_kernels(template: str, model: ModelFunctions) -> ModuleType:
    """Import (generating it first when needed) the kernel module of ``template`` bound to ``model``."""
    src = (_TEMPLATE_DIR / f"{template}.py").read_text()
    src = src.replace("__MODEL_MODULE__", model.module)
    for placeholder, name in model.names:
        src = src.replace(placeholder, name)
    digest = hashlib.sha256(
        (src + _source_digest(model.module)).encode()
    ).hexdigest()[:16]
    mod_name = f"hevdp_kernel_{template}_{digest}"
    if mod_name in _LOADED:
        return _LOADED[mod_name]
    folder = kernel_cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{mod_name}.py"
    if not path.exists() or path.read_text() != src:
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(src)
        os.replace(tmp, path)  # atomic: parallel workers never import a half-written file
    spec = importlib.util.spec_from_file_location(mod_name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    spec.loader.exec_module(module)
    lock = folder / f"{mod_name}.lock"
    for name in ENTRY_POINTS:
        if hasattr(module, name):
            setattr(module, name, _FirstCallLocked(getattr(module, name), lock))
    _LOADED[mod_name] = module
    return module


class _FirstCallLocked:
    """A kernel entry point whose first call in this process (where numba compiles it or
    loads it from its cache) holds an exclusive file lock: sweep workers starting at the same
    time must not write numba's cache files of the same kernel concurrently (found in
    development: two workers compiling one kernel left a cache that crashed later loads)."""

    def __init__(self, fn, lock_path: Path):
        self._fn = fn
        self._lock_path = lock_path
        self._warm = False
        self.__doc__ = fn.__doc__

    def __call__(self, *args):
        if self._warm:
            return self._fn(*args)
        with FileLock(str(self._lock_path)):
            out = self._fn(*args)
        self._warm = True
        return out
