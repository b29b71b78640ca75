"""Termination signals (docs/reliability.md, "Interrupts").

Ctrl-C (SIGINT), ``scancel`` / ``kill`` (SIGTERM) and a closed terminal (SIGHUP) all stop a
run the same way: Python's ``KeyboardInterrupt`` (``Terminated`` for SIGTERM and SIGHUP, a
subclass), so every path that keeps the finished cases of an interrupted run serves all three.
The exit code is 128 + the signal's number: 130, 143, 129.

``install`` (the command line only: a library does not take its caller's signals) handles
SIGTERM and SIGHUP; SIGINT keeps Python's own handler, which raises ``KeyboardInterrupt``.
``deferred`` holds a signal back while a summary is rewritten, so it is never cut half way;
``shielded`` drops further signals while an interrupted run rebuilds its summary (a second
Ctrl-C 50 ms after the first must not leave a stale one).
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Iterator

HANDLED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_NAMES = {signal.SIGINT: "SIGINT", signal.SIGTERM: "SIGTERM", signal.SIGHUP: "SIGHUP"}

_state = {"depth": 0, "pending": None, "last": signal.SIGINT, "stopped": None}


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, handled like Ctrl-C."""

    def __init__(self, signum: int):
        super().__init__(_NAMES.get(signum, str(signum)))
        self.signum = signum


def exit_code(signum: int | None = None) -> int:
    """128 + the signal's number (130 SIGINT, 143 SIGTERM, 129 SIGHUP); the last signal received
    when none is given."""
    return 128 + int(signum if signum is not None else _state["last"])


def last_signal() -> int:
    """The last termination signal received (SIGINT when none was)."""
    return _state["last"]


def note_stopped(report: BaseException) -> None:
    """The report of a run a signal stopped (``errors.Interrupted``: the cases kept), kept until
    the command ends (``stopped``): a further signal while the first one's clean-up unwinds
    would otherwise replace it with a bare interrupt."""
    _state["stopped"] = report


def stopped() -> BaseException | None:
    """The last report ``note_stopped`` kept since ``forget_stopped`` (None: none)."""
    return _state["stopped"]


def forget_stopped() -> None:
    _state["stopped"] = None


def name(signum: int) -> str:
    return _NAMES.get(signum, f"signal {signum}")


def _interrupt(signum: int) -> KeyboardInterrupt:
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


def _handler(signum, frame) -> None:
    _state["last"] = signum
    if _state["depth"]:
        _state["pending"] = signum
        return
    raise _interrupt(signum)


def install() -> None:
    """SIGTERM and SIGHUP raise ``Terminated`` (the command line's entry point calls this); a
    signal a parent set to be ignored (``nohup``) stays ignored."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in (signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(sig) == signal.SIG_DFL:
            signal.signal(sig, _handler)


def ignore_all() -> None:
    """Ignore every termination signal from now on (the process is about to exit)."""
    if threading.current_thread() is threading.main_thread():
        for sig in HANDLED:
            signal.signal(sig, signal.SIG_IGN)


def in_worker() -> None:
    """A pool worker: the parent handles the signals and stops the workers."""
    for sig in HANDLED:
        signal.signal(sig, signal.SIG_IGN)


def start_resource_tracker() -> None:
    """Start multiprocessing's resource tracker with SIGHUP ignored, as it ignores SIGINT and
    SIGTERM itself: a closed terminal must not kill it before the run's clean-up (its restart
    prints tracebacks of semaphores it never saw)."""
    if threading.current_thread() is not threading.main_thread():
        return
    from multiprocessing import resource_tracker
    old = signal.signal(signal.SIGHUP, signal.SIG_IGN)   # an ignored signal stays ignored across exec
    try:
        resource_tracker.ensure_running()
    finally:
        signal.signal(signal.SIGHUP, old)


@contextmanager
def _holding(raise_pending: bool) -> Iterator[None]:
    main = threading.current_thread() is threading.main_thread()
    swapped = {}
    if main:   # Python's own SIGINT handler (or ours) is routed through _handler meanwhile
        for sig in HANDLED:
            old = signal.getsignal(sig)
            if old is signal.default_int_handler or old is _handler:
                swapped[sig] = old
                signal.signal(sig, _handler)
    _state["depth"] += 1
    try:
        yield
    finally:
        _state["depth"] -= 1
        for sig, old in swapped.items():
            signal.signal(sig, old)
        pending = _state["pending"]
        if not _state["depth"]:
            _state["pending"] = None
        if raise_pending and pending is not None and not _state["depth"]:
            raise _interrupt(pending)


def deferred():
    """A signal that arrives inside is raised at its end (the work inside is never cut)."""
    return _holding(raise_pending=True)


def shielded():
    """Signals that arrive inside are dropped (the clean-up of an interrupted run)."""
    return _holding(raise_pending=False)
