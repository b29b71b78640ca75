"""Fault tests of the process side (docs/reliability.md): kernel cache trust and damage,
interrupts, orphan workers, size limits before work, warnings on the terminal."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from test_cli import short_cycle  # noqa: F401  (fixture: the first 300 s of Braunschweig)

ROOT = Path(__file__).resolve().parents[1]
COARSE = ["--set", "solver.soc_step=0.01", "--set", "solver.current_step_A=10", "--set", "solver.iterations=2"]

TINY_TEMPLATE = '''
from numba import njit
from __MODEL_MODULE__ import __MODEL_COST__ as MODEL_COST


@njit(cache=True)
def _inner(x):
    return MODEL_COST(x) + 1.0


@njit(cache=True)
def forward(x):
    s = 0.0
    for i in range(x.shape[0]):
        s += _inner(x[i])
    return s
'''

TINY_MODEL = '''
from numba import njit


@njit(cache=True, inline="always")
def cost(x):
    return 2.0 * x + 0.25
'''

TINY_DRIVER = '''
import sys
from pathlib import Path
import numpy as np
sys.path.insert(0, sys.argv[1])
from hevdp.dp import codegen
codegen._TEMPLATE_DIR = Path(sys.argv[1])
m = codegen.load_kernels("template_tiny", codegen.ModelFunctions("tiny_model_rel", (("__MODEL_COST__", "cost"),)))
print(repr(m.forward(np.linspace(0.0, 1.0, 7))))
'''


def hevdp(*args, env=None, cwd=ROOT, timeout=600):
    return subprocess.run([sys.executable, "-m", "hevdp.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=env)


def env_with(**kw) -> dict:
    env = dict(os.environ)
    env.update({k: str(v) for k, v in kw.items()})
    return env


@pytest.fixture
def tiny(tmp_path) -> Path:
    """A folder with a small kernel template, its model and a driver script."""
    d = tmp_path / "tiny"
    d.mkdir()
    (d / "template_tiny.py").write_text(TINY_TEMPLATE)
    (d / "tiny_model_rel.py").write_text(TINY_MODEL)
    (d / "drive.py").write_text(TINY_DRIVER)
    return d


def run_tiny(tiny: Path, cache: Path):
    return subprocess.run([sys.executable, str(tiny / "drive.py"), str(tiny)], capture_output=True, text=True,
                          timeout=300, env=env_with(HEVDP_CACHE_DIR=cache), cwd=ROOT)


# --- 1. kernel cache trust ---------------------------------------------------------------

def test_cache_folders_created_private(tmp_path, tiny):
    cache = tmp_path / "cache"
    r = run_tiny(tiny, cache)
    assert r.returncode == 0, r.stderr
    for d in (cache, cache / "kernels", cache / "kernels" / "__pycache__"):
        assert stat.S_IMODE(d.stat().st_mode) == 0o700, d
    for f in (cache / "kernels").rglob("*"):
        if f.is_file() and f.suffix != ".lock":
            assert not f.stat().st_mode & 0o022, f


@pytest.mark.parametrize("which", ["root", "kernels", "pycache"])
def test_cache_folder_writable_by_others_refused(tmp_path, tiny, which):
    cache = tmp_path / "cache"
    bad = {"root": cache, "kernels": cache / "kernels", "pycache": cache / "kernels" / "__pycache__"}[which]
    bad.mkdir(parents=True)
    os.chmod(bad, 0o777)
    before = sorted(p.name for p in cache.rglob("*"))
    r = run_tiny(tiny, cache)
    assert r.returncode != 0
    assert f"kernel cache folder {bad} is writable by group or others (mode 0777)" in r.stderr
    assert "chmod go-w" in r.stderr and "HEVDP_CACHE_DIR" in r.stderr
    assert sorted(p.name for p in cache.rglob("*")) == before  # nothing written, nothing imported


def test_cache_file_writable_by_others_refused(tmp_path, tiny):
    cache = tmp_path / "cache"
    assert run_tiny(tiny, cache).returncode == 0
    nbi = next((cache / "kernels" / "__pycache__").glob("*forward*.nbi"))
    os.chmod(nbi, 0o666)
    r = run_tiny(tiny, cache)
    assert r.returncode != 0 and f"kernel cache file {nbi} is writable by group or others" in r.stderr


@pytest.mark.skipif(os.geteuid() != 0, reason="chown to another uid needs root")
def test_cache_folder_of_another_user_refused(tmp_path, tiny):
    cache = tmp_path / "cache"
    (cache / "kernels").mkdir(parents=True, mode=0o700)
    os.chown(cache / "kernels", 54321, 54321)
    r = run_tiny(tiny, cache)
    assert r.returncode != 0
    assert f"kernel cache folder {cache / 'kernels'} belongs to uid 54321, not to you" in r.stderr


def test_run_with_untrusted_cache_exit_2(tmp_path, short_cycle):
    cache = tmp_path / "cache"
    (cache / "kernels").mkdir(parents=True)
    os.chmod(cache / "kernels", 0o777)
    out = tmp_path / "out"
    r = hevdp("run", "configs/reference.yaml", "--out", str(out), "--quiet", "--set", f"cycle.name={short_cycle}",
              *COARSE, env=env_with(HEVDP_CACHE_DIR=cache), timeout=120)
    assert r.returncode == 2, r.stderr
    assert f"{cache / 'kernels'} is writable by group or others" in r.stderr and "Traceback" not in r.stderr
    assert list((cache / "kernels").iterdir()) == []
    assert not (out / "summary.parquet").exists()


# --- 2. damaged numba cache --------------------------------------------------------------

@pytest.mark.parametrize("damage", ["truncated_nbc", "empty_nbi", "both"])
def test_damaged_numba_cache_recompiles_with_one_warning(tmp_path, tiny, damage):
    cache = tmp_path / "cache"
    first = run_tiny(tiny, cache)
    assert first.returncode == 0, first.stderr
    pyc = cache / "kernels" / "__pycache__"
    if damage in ("truncated_nbc", "both"):  # both: the entry point recompiles and meets a damaged callee
        nbc = next(pyc.glob("*forward*.nbc" if damage == "truncated_nbc" else "*_inner*.nbc"))
        nbc.write_bytes(nbc.read_bytes()[:100])
    if damage in ("empty_nbi", "both"):
        next(pyc.glob("*forward*.nbi")).write_bytes(b"")
    second = run_tiny(tiny, cache)
    assert second.returncode == 0, second.stderr
    assert second.stdout == first.stdout
    warnings = [ln for ln in second.stderr.splitlines() if "damaged numba cache" in ln]
    assert len(warnings) == 1 and str(pyc) in warnings[0] and "recompiling" in warnings[0], second.stderr
    third = run_tiny(tiny, cache)  # the cache is whole again
    assert third.stdout == first.stdout and "damaged" not in third.stderr
