"""How many threads the numba kernels use: the cores this process actually gets.

Two things go wrong with numba's defaults (measured: ``docs/dev/notes.md``):

* numba starts one thread per CPU of the machine (``os.cpu_count()``), not per CPU this process
  may use (its affinity mask, its cgroup's CPU quota: a container, a batch slot);
* its OpenMP threads spin at the barrier that ends every parallel region (one per DP stage,
  thousands per pass). When another process takes a core, one of the two threads is descheduled
  while the other spins for it: the reference IDP took 16 s instead of 4.3 s beside one
  CPU-bound process and 252 s beside three, where one thread takes 6.7 s and 10 s. No fixed
  setting is good both idle and loaded (a passive wait policy costs 50 % idle).

So the thread count is chosen while the engine runs. Between two blocks of stages (about
0.25 s each, :mod:`hevdp.dp.blocks`) the engine calls :func:`adapt`, which estimates how many
cores the *other* processes of the machine want, as the larger of two measures:

* the CPU time they took since the last call (``/proc/stat``: busy time of all CPUs, the time the
  hypervisor stole included, minus this process's own), which sees a competitor while we leave
  it a core;
* how many of their threads are runnable (``procs_running`` of ``/proc/stat`` minus this
  process's running threads, the smaller of this call's and the last call's count), which sees a
  competitor that our spinning threads starve.
  A niced process of another session counts like any other: the scheduler shares the CPU
  between sessions first (autogroups, ``kernel.sched_autogroup_enabled``) and applies nice only
  within one, so beside a ``nice -n 19`` process of another session two spinning threads took
  145-209 s for a 3.4 s IDP, each of its time slices stopping one thread while the other spins.
  Processes of this process's own session that run at a higher nice than it (``peers``: the
  report's background warm-up, ``hevdp.report.warm``, and its compile children) get only what
  this process leaves idle, so their CPU time and runnable threads are left out: beside one
  the two threads took 3.4-3.6 s, as on an idle machine, where counting it cost a thread
  (5.1 s).

and gives the kernels the cores left over:

    threads = clamp(floor(cores - others + MARGIN), 1, budget)

``cores`` is :func:`hevdp.limits.available_cores` (affinity and cgroup quota); ``budget`` is
what this caller may use at most: all the cores for a single solve, ``cores // workers`` for a
sweep worker (:func:`limit`), so workers x threads never exceed the cores. On a machine without
``/proc/stat``, or with ``HEVDP_THREADS=fixed`` in the environment (to measure the difference),
the thread count is the budget.

The thread count never changes a result: the kernels' parallel loops write disjoint blocks of
states (``tests/test_threads.py`` switches between 1 and 2 threads at every block and checks that
not a bit changes).
"""

from __future__ import annotations

import os
import threading
import time
from contextlib import contextmanager
from contextvars import ContextVar

from .limits import available_cores

MARGIN = 0.3      # cores: another process must take more than 0.3 cores to cost us a thread
WINDOW_S = 0.2    # shortest interval a CPU share is measured over (/proc/stat counts 10 ms ticks)
PEERS_S = 1.0     # how often the session's niced processes are looked for (a scan of /proc: 1 ms)
STAT = "/proc/stat"
PROC = "/proc"
TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100   # /proc's CPU times: ticks

_BUDGET: ContextVar[int | None] = ContextVar("hevdp_thread_budget", default=None)
_LOCAL = threading.local()   # per calling thread: the last /proc/stat sample and the choice


def launched() -> int:
    """Threads numba's pool has (``NUMBA_NUM_THREADS``): the most :func:`numba.set_num_threads`
    accepts."""
    import numba
    return int(numba.config.NUMBA_NUM_THREADS)


def budget() -> int:
    """The most threads a kernel of this caller may use: the sweep's share if one is set, else
    every core this process may run on (never more than numba's pool)."""
    b = _BUDGET.get()
    if b is None:
        b = available_cores()
    return max(1, min(b, launched()))


@contextmanager
def limit(n: int | None):
    """Within the block, this caller's kernels use at most ``n`` threads (``None``: all the
    available cores). A sweep worker runs its case under ``limit(cores // workers)``."""
    token = _BUDGET.set(None if n is None else max(1, int(n)))
    try:
        yield
    finally:
        _BUDGET.reset(token)


def _fields(path: str) -> list[bytes] | None:
    """The fields of a ``/proc/.../stat`` file after the command name (state first), or None."""
    try:
        with open(path, "rb") as f:
            text = f.read()
    except OSError:
        return None
    return text[text.rfind(b")") + 2:].split()   # comm may hold spaces or parens


def _running_threads(pid: str) -> int:
    """Threads of process ``pid`` (a number, or "self") in state R (running or runnable) now."""
    try:
        tids = os.listdir(f"{PROC}/{pid}/task")
    except OSError:
        return 0
    n = 0
    for tid in tids:
        f = _fields(f"{PROC}/{pid}/task/{tid}/stat")
        n += 1 if f and f[0] == b"R" else 0
    return n


def _own_running() -> int:
    """Threads of this process in state R (running or runnable) now (at least this one)."""
    return max(_running_threads("self"), 1)


def _stat() -> tuple[float, int] | None:
    """(busy CPU s of the machine, runnable threads now) from /proc/stat."""
    try:
        with open(STAT, "rb") as f:
            text = f.read()
    except OSError:
        return None
    lines = text.split(b"\n")
    fields = lines[0].split()
    if len(fields) < 9 or fields[0] != b"cpu":
        return None
    try:
        user, nice, system, _idle, _iowait, irq, softirq, steal = (int(x) for x in fields[1:9])
        running = next((int(ln.split()[1]) for ln in lines if ln.startswith(b"procs_running ")), 0)
    except (ValueError, IndexError):
        return None
    return (user + nice + system + irq + softirq + steal) / TICK, running


def peers() -> list[int]:
    """Processes of this process's session (not this one) running at a higher nice than it:
    under the scheduler's autogroups (one per session) and without them alike, they get only
    the CPU this process leaves idle. From ``/proc/<pid>/stat`` (session, nice)."""
    try:
        own, sid, nice = os.getpid(), os.getsid(0), os.getpriority(os.PRIO_PROCESS, 0)
        pids = [int(p) for p in os.listdir(PROC) if p.isdigit()]
    except (OSError, AttributeError):
        return []
    out = []
    for pid in pids:
        f = _fields(f"{PROC}/{pid}/stat")
        try:
            if pid != own and f is not None and int(f[3]) == sid and int(f[16]) > nice:
                out.append(pid)
        except (IndexError, ValueError):
            continue
    return out


def _peer_load(pids: list[int]) -> tuple[dict[int, float], int]:
    """({pid: CPU s so far}, runnable threads now) of the processes ``pids`` (gone ones left out)."""
    cpu: dict[int, float] = {}
    running = 0
    for pid in pids:
        f = _fields(f"{PROC}/{pid}/stat")
        if f is None:
            continue
        try:
            cpu[pid] = (int(f[11]) + int(f[12])) / TICK   # utime + stime of all its threads
        except (IndexError, ValueError):
            continue
        running += _running_threads(str(pid))
    return cpu, running


def _session_peers() -> list[int]:
    """``peers()``, looked for again at most every PEERS_S (per calling thread)."""
    now = time.monotonic()
    at = getattr(_LOCAL, "peers_at", None)
    if at is None or now - at >= PEERS_S:
        _LOCAL.peers = peers()
        _LOCAL.peers_at = now
    return _LOCAL.peers


def _sample() -> tuple[float, float, float, float, dict[int, float]] | None:
    """(wall s, busy CPU s of the machine, own CPU s, other processes' runnable threads now,
    {peer pid: its CPU s so far}). The runnable count is the smaller of two readings (a thread
    of ours that changes state between reading the machine's count and our own must not look
    like a competitor) and leaves the session's niced processes (``peers``) out."""
    first = _stat()
    if first is None:
        return None
    busy, running = first
    peer_cpu, peer_running = _peer_load(_session_peers())
    others = running - _own_running()
    again = _stat()
    if again is not None:
        others = min(others, again[1] - _own_running())
    others -= peer_running
    return (time.monotonic(), busy, time.process_time(), float(max(0, others)) if running else 0.0,
            peer_cpu)


def cpu_share(prev, now) -> float:
    """Cores the other processes kept busy between two samples (per second of wall time),
    without the session's niced processes: the CPU time of those seen in both samples."""
    wall = now[0] - prev[0]
    peers_cpu = sum(now[4][p] - prev[4][p] for p in now[4].keys() & prev[4].keys())
    return max(0.0, (now[1] - prev[1] - (now[2] - prev[2]) - peers_cpu) / wall) if wall > 0 else 0.0


def choose(cores: int, others: float, cap: int) -> int:
    """Threads for ``cores`` available cores of which ``others`` are taken, at most ``cap``."""
    return max(1, min(cap, int(cores - others + MARGIN)))


def _fixed() -> bool:
    mode = os.environ.get("HEVDP_THREADS", "adaptive")
    if mode not in ("adaptive", "fixed"):
        from .errors import InputError
        raise InputError(f"HEVDP_THREADS={mode!r}: use 'adaptive' (the default) or 'fixed'")
    return mode == "fixed"


def adapt() -> int:
    """Set the numba threads of the calling thread for the next block of stages from the CPU the
    other processes took since the last call; returns the count set.

    A count set from outside (``numba.set_num_threads(1)`` around a solve, as the serial-twin
    tests do) is respected as an upper bound until it is changed again."""
    import numba
    fixed = _fixed()
    cur = numba.get_num_threads()
    if cur != getattr(_LOCAL, "threads", None):   # first call, or set by someone else
        _LOCAL.cap = cur
    cap = min(budget(), _LOCAL.cap)
    n = cap
    if cap > 1 and not fixed:
        now = _sample()
        if now is not None:
            prev = getattr(_LOCAL, "sample", None)
            if prev is None or now[0] - prev[0] >= WINDOW_S:
                if prev is not None:
                    _LOCAL.share = cpu_share(prev, now)
                _LOCAL.sample = now
            # runnable competitors must be seen at two calls in a row: one of our own threads
            # caught between two states, or a kernel thread's instant, must not cost a block
            runnable = min(now[3], getattr(_LOCAL, "runnable", 0.0))
            _LOCAL.runnable = now[3]
            others = max(getattr(_LOCAL, "share", 0.0), runnable)
            n = choose(available_cores(), others, cap)
    numba.set_num_threads(n)   # a thread-local integer: cheap
    _LOCAL.threads = n
    return n


@contextmanager
def adapting():
    """Around a pass whose blocks call :func:`adapt`: the caller's numba thread count is
    restored at the end, so that code running after the solve gets the count it had."""
    import numba
    outer = numba.get_num_threads()
    try:
        yield
    finally:
        numba.set_num_threads(outer)


def reset() -> None:
    """Forget the last sample (the next :func:`adapt` uses the whole budget)."""
    _LOCAL.__dict__.clear()
