"""``python -m hevdp.cli ARGS`` in the test's own process: ``hevdp(*args, cwd=...)`` returns what
``subprocess.run(..., capture_output=True, text=True)`` would, a ``CompletedProcess`` with the exit
code and the text the command wrote to its stdout and stderr.

A new interpreter costs a test about 1.2 s of CPU before the command starts (numpy, pandas,
numba, hevdp's imports), and the kernels load again in each. The command runs here as
``hevdp.cli.main`` runs it (``hevdp.cli.execute``, the warnings of a new interpreter, hevdp's
notices as ``warning:`` lines), in the folder ``cwd``, its output captured at the file
descriptors, so that what a sweep's worker processes write is captured too. An exception that
escapes is a traceback on stderr and exit code 1, as in a process.

What only a process shows stays a process: a call with ``env`` (the environment is read at
import: ``NUMBA_*``, ``HEVDP_CACHE_DIR``) or ``process=True`` (what reaches a terminal), and the
tests of signals, of what a command imports and of a new interpreter, which call ``subprocess``
themselves. ``HEVDP_TEST_CLI=process`` runs every call as a process, to compare both ways
(``test_cli_conventions.py`` compares a few commands each run)."""

from __future__ import annotations

import io
import os
import subprocess
import sys
import tempfile
import traceback
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROG = "python -m hevdp.cli"
# A sweep's cases in the command's own process, for a test of what a study writes: a pool
# worker is a new interpreter too (1.5-2 s of CPU to start, a study's kernels loaded again);
# test_sweep.py, test_caller_state.py and the reliability tests check the pool itself.
ONE_PROCESS = ("--jobs", "1")

# before any test: pytest records each test's warnings by replacing these two
_SHOW = warnings.showwarning
_SHOW_IMPL = warnings._showwarnmsg_impl


def _as_process() -> bool:
    return os.environ.get("HEVDP_TEST_CLI") == "process"


def hevdp(*args, cwd=ROOT, env=None, timeout=600, process=False) -> subprocess.CompletedProcess:
    """The command ``hevdp ARGS`` run in ``cwd``: in this process, or as a process when ``env``
    is given, ``process`` asks for one (what reaches a terminal) or ``HEVDP_TEST_CLI=process``.
    ``timeout`` applies to a process; a command that hangs in this process ends with the test
    at the suite's timeout (pytest-timeout, pyproject.toml)."""
    args = [str(a) for a in args]
    argv = [sys.executable, "-m", "hevdp.cli", *args]
    if process or env is not None or _as_process():
        return subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    rc, stdout, stderr = _in_process(args, Path(cwd))
    return subprocess.CompletedProcess(argv, rc, stdout, stderr)


def _fresh_warnings() -> None:
    """The warning filters and printing of a new interpreter, and the command line's notices."""
    from hevdp import cli
    warnings.resetwarnings()
    for category in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
        warnings.filterwarnings("ignore", category=category)
    warnings.filterwarnings("default", category=DeprecationWarning, module="__main__")
    warnings.showwarning = _SHOW
    warnings._showwarnmsg_impl = _SHOW_IMPL
    cli._notices_as_warning_lines()


def _in_process(args: list[str], cwd: Path) -> tuple[int, str, str]:
    from hevdp import cli
    here = os.getcwd()
    saved_streams = sys.stdout, sys.stderr
    with tempfile.TemporaryFile() as fo, tempfile.TemporaryFile() as fe, warnings.catch_warnings():
        sys.stdout.flush()
        sys.stderr.flush()
        saved_fds = os.dup(1), os.dup(2)
        os.dup2(fo.fileno(), 1)
        os.dup2(fe.fileno(), 2)
        sys.stdout = io.TextIOWrapper(io.FileIO(1, "w", closefd=False), encoding="utf-8", line_buffering=True)
        sys.stderr = io.TextIOWrapper(io.FileIO(2, "w", closefd=False), encoding="utf-8",
                                      errors="backslashreplace", line_buffering=True)
        try:
            _fresh_warnings()
            os.chdir(cwd)
            try:
                rc = cli.execute(args, prog_name=PROG)
            except SystemExit as exc:
                rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
                if not isinstance(exc.code, (int, type(None))):
                    print(exc.code, file=sys.stderr)
            except Exception:   # noqa: BLE001 - as the interpreter prints it
                traceback.print_exc()
                rc = 1
        finally:
            os.chdir(here)
            sys.stdout.flush()
            sys.stderr.flush()
            sys.stdout, sys.stderr = saved_streams
            os.dup2(saved_fds[0], 1)
            os.dup2(saved_fds[1], 2)
            os.close(saved_fds[0])
            os.close(saved_fds[1])
        fo.seek(0)
        fe.seek(0)
        return rc, _text(fo.read()), _text(fe.read())


def _text(raw: bytes) -> str:
    """As ``subprocess.run(text=True)`` reads a stream: UTF-8, universal newlines."""
    return raw.decode("utf-8", "replace").replace("\r\n", "\n").replace("\r", "\n")
