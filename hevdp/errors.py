"""Error types. Every error a user can cause by their input derives from ``InputError``;
the CLI prints its message (no traceback) and exits with its ``exit_code``: 2, or 3 for an
infeasible scenario; ``EnvironmentFailure`` (a full disk, a read-only or vanished folder, no
memory) gives 4, ``Interrupted`` 128 + the signal."""

from __future__ import annotations


class InputError(Exception):
    """Bad user input: a scenario, a cycle file, an option. CLI exit code 2."""

    exit_code = 2


class ConfigError(InputError):
    """A scenario file or override that does not validate."""


class CycleError(InputError):
    """A driving-cycle file that cannot be read or is malformed."""


class VehicleCannotFollowCycle(InputError):
    """The drivetrain cannot serve a stage of the cycle whatever the battery gives: an error
    of the vehicle file (exit 2), raised before any DP; the source-sizing study reads it as a
    source too small for the cycle."""


class InfeasibleError(InputError):
    """The optimisation problem has no feasible solution. CLI exit code 3.

    ``stage`` is the first time step (0-based) from which no feasible continuation exists,
    ``reason`` says why in physical terms where the model can tell.
    """

    exit_code = 3

    def __init__(self, message: str, stage: int | None = None, reason: str | None = None):
        super().__init__(message)
        self.stage = stage
        self.reason = reason


class EnvironmentFailure(Exception):
    """The machine, not the input, failed the run: a full disk, a read-only, replaced or
    vanished folder, no memory, a lost cluster. CLI exit code 4; a rerun resumes."""

    exit_code = 4


class Interrupted(Exception):
    """A run stopped by a signal (Ctrl-C / SIGINT, SIGTERM, SIGHUP; ``hevdp.signals``):
    ``kept`` of ``total`` cases are finished and on disk (summary.parquet holds exactly them).
    CLI exit code 128 + the signal's number: 130, 143, 129. ``context`` says more of what was
    kept (e.g. the studies of a report that are done)."""

    def __init__(self, kept: int, total: int | None, signum: int | None = None, context: str = ""):
        from .signals import last_signal, name, note_stopped
        import signal

        self.kept, self.total = kept, total
        self.signum = last_signal() if signum is None else signum
        self.context = context
        head = "interrupted" if self.signum == signal.SIGINT else f"terminated by {name(self.signum)}"
        msg = f"{head}; {kept} of {total} cases kept" if total is not None else \
            f"{head} before any case started; nothing was written"
        super().__init__(msg + (f"; {context}" if context else ""))
        note_stopped(self)   # a second signal while this unwinds keeps this report (the command line)

    @property
    def exit_code(self) -> int:
        return 128 + int(self.signum)


class HevdpWarning(UserWarning):
    """A study's notice (a skipped cycle, a case already done) when no ``warn`` is given."""


def warn_user(message: str) -> None:
    """A study's notice as a ``HevdpWarning``, pointing at the caller of the function that
    received no ``warn`` callback (``hevdp.run``, ``hevdp.solve``, ``hevdp.benchmark``)."""
    import warnings
    warnings.warn(message, HevdpWarning, stacklevel=3)
