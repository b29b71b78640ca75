"""The kernel cache filled in the background while ``hevdp reproduce`` runs.

On an empty kernel cache each study compiles its kernels when its first case needs them, and
meanwhile one of the two cores mostly waits (the other worker at the kernel's lock). The report's
first studies leave a core idle for minutes as well (Table 6.2 and the periodic continuation
run in one process, partly serial). ``WarmUp`` starts one process at the lowest CPU priority
(``nice 19``) that runs the later studies of the report on coarse grids into a scratch folder
(``plan``: each entry's ``warm`` settings, else its ``quick`` ones, on the quick cycles, one
process) only for what they leave behind in the kernel cache; their results are thrown away.
A kernel the report reaches while this process compiles it is waited for at the kernel's lock,
then loaded, as from any other process. It runs in the report's session at a higher nice, so
the report's kernels leave it out of their count of competitors (``hevdp.threads.peers``) and
keep their threads: it gets the CPU they leave idle, and the later studies load what it has
compiled by then (figures: ``docs/studies.md``). The scratch folder is removed and the process
stopped when the report ends, however it ends.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

ENV_SWITCH = "HEVDP_WARM_UP"   # "0": no background warm-up


def plan(spec: dict, ids: list[str]) -> list[tuple[str, list[str]]]:
    """(study id, ``--set`` overrides) to warm, in the report's order: the studies of ``ids``
    that run scenarios (``run`` runner; Table 6.2's rows use the reference study's kernels) but
    the first of them (the report compiles its kernels at once itself), with their ``warm``
    settings, else their quick ones (``quick.set``); a study with neither is not warmed."""
    runs = [e for e in spec["studies"] if e["id"] in ids and e.get("runner", "run") == "run"]
    out = []
    for e in runs[1:]:
        sets = e.get("warm", (e.get("quick") or {}).get("set"))
        if sets is not None:
            out.append((e["id"], list(sets)))
    return out


class WarmUp:
    """A context manager: the background warm-up of the studies ``ids`` (``plan``) while the
    block runs; nothing when there is nothing to warm or ``HEVDP_WARM_UP=0``."""

    def __init__(self, ids: list[str]):
        self.ids = ids
        self.proc: subprocess.Popen | None = None
        self.scratch: Path | None = None

    def __enter__(self) -> "WarmUp":
        from ..errors import InputError
        from .entries import study_entries
        mode = os.environ.get(ENV_SWITCH, "1")
        if mode not in ("0", "1"):
            raise InputError(f"{ENV_SWITCH}={mode[:40]!r}: use 1 (the default: warm the kernel cache in the "
                             f"background) or 0")
        if mode == "0" or not plan(study_entries(), self.ids):
            return self
        try:
            self.scratch = Path(tempfile.mkdtemp(prefix="hevdp-warm-up-"))   # private (0700)
            with open(self.scratch / "log.txt", "wb") as log:
                # a process group of its own (``stop`` ends it with its compile children) in the
                # report's session: with the scheduler's autogroups (``sched_autogroup_enabled``,
                # common on desktops) a new session is a group of its own, and nice orders
                # processes only within one group: the warm-up would take a core from the
                # report's sweep workers as an equal
                self.proc = subprocess.Popen([sys.executable, "-m", "hevdp.report.warm", str(self.scratch), *self.ids],
                                             stdin=subprocess.DEVNULL, stdout=log, stderr=log, cwd=os.getcwd(),
                                             process_group=0)
        except OSError:   # no scratch folder or no process: the report runs without (only slower)
            self.stop()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def stop(self) -> None:
        """Stop the process and its compile children (SIGTERM to its process group; SIGKILL
        after 30 s) and remove the scratch folder."""
        if self.proc is not None:
            for sig in (signal.SIGTERM, signal.SIGKILL):
                try:
                    os.killpg(self.proc.pid, sig)
                except ProcessLookupError:   # ended (and no child of it left)
                    break
                try:
                    self.proc.wait(30)
                    break
                except subprocess.TimeoutExpired:
                    continue
            self.proc.wait()
            self.proc = None
        if self.scratch is not None:
            shutil.rmtree(self.scratch, ignore_errors=True)
            self.scratch = None


def main(argv: list[str]) -> int:
    """``python -m hevdp.report.warm SCRATCH ID ...`` (at the lowest CPU priority): run the plan
    of these studies into SCRATCH; a study that fails is skipped (the report runs it itself and
    says why)."""
    from .entries import StudyRun, config_path, run_entry, study_entries
    spec = study_entries()
    entries = {e["id"]: e for e in spec["studies"]}
    scratch = Path(argv[0])
    parent = os.getppid()
    for sid, sets in plan(spec, argv[1:]):
        if os.getppid() != parent:   # the report ended without stopping this process (SIGKILL)
            shutil.rmtree(scratch, ignore_errors=True)
            return 0
        cfg = config_path(entries[sid])
        if not cfg.is_file():
            continue
        run = StudyRun(sid, cfg, scratch / sid, sets, entry=entries[sid])
        run_entry(run, spec.get("quick_cycles"), lambda m, f: None, 1)
        print(f"{sid}: {run.status} in {run.seconds:.0f} s {run.reason}", flush=True)
    return 0


if __name__ == "__main__":
    from .. import signals
    from ..errors import Interrupted
    signals.install()   # SIGTERM from ``WarmUp.stop`` as a Ctrl-C: the compile children stop too
    os.nice(19)
    try:
        sys.exit(main(sys.argv[1:]))
    except (Interrupted, KeyboardInterrupt):
        sys.exit(signals.exit_code())
