"""The studies hevdp runs, one list (``STUDIES``): the schema's ``study.kind`` (``KINDS``), the
studies each architecture allows (``studies_for``, read by ``hevdp.vehicles``), the function
that runs each kind (``hevdp.studies.registry``, checked against this list), the report's
entries (``hevdp/report/studies.yaml``: each runs a scenario of one of these kinds, and every
kind of the thesis has one) and the study targets of ``make help`` (``python3
hevdp/config/studies.py``, no installation needed: this module imports nothing of hevdp) all
come from here or are checked against it."""

from __future__ import annotations

from dataclasses import dataclass

ALL_ARCHITECTURES = frozenset({"series", "parallel", "fuelcell"})
SERIES = frozenset({"series"})


@dataclass(frozen=True)
class Study:
    kind: str                       # study.kind
    title: str
    section: str                    # of the thesis (or "benchmark")
    architectures: frozenset[str]   # vehicle.architecture values it is defined for
    sweep: bool = True              # takes a sweep block (its cases run through the runner)
    report: bool = True             # in the reproduction report (a study of the thesis)
    make: tuple[tuple[str, str], ...] = ()   # (Makefile target, what it writes) for make help


STUDIES: tuple[Study, ...] = (
    Study("reference", "fuel-optimal operating strategy on each cycle", "6.1", ALL_ARCHITECTURES,
          make=(("run", "set up .venv and run the reference study (configs/reference.yaml)"),)),
    Study("periodic", "periodic continuation of a cycle from several initial SOCs", "6.1", SERIES, sweep=False,
          make=(("periodic", "the 15-fold periodic continuation of Fig. 6.2"),)),
    Study("sizing_sources", "minimum source power over the battery capacity", "6.2", ALL_ARCHITECTURES,
          make=(("sizing", "energy-source sizing (thesis 6.2) -> results/sizing_sources/"),)),
    Study("sizing_motors", "minimum S2 / S1 torques of the traction motors", "6.3", SERIES,
          make=(("sizing-motors", "minimum S2/S1 motor torques (thesis 6.3.2, Table 6.5) -> results/sizing_motors/"),
                ("sizing-supercap", "motor sizes with a supercap (thesis 6.3.3, Tables 6.7/6.8) (long)"))),
    Study("cost_optimal", "cost-optimal strategy and battery size", "6.4", ALL_ARCHITECTURES,
          make=(("cost", "the cost-optimal study (thesis 6.4) -> results/cost_optimal/, tables -> results/tables/"),)),
    Study("thermal", "battery thermal management", "6.5", SERIES,
          make=(("thermal", "battery thermal management (thesis 6.5): Table 6.15, Fig. 6.27 -> results/thermal/"),)),
    Study("start_stop", "engine start/stop over the minimum idle time", "6.6", SERIES,
          make=(("start-stop", "engine start/stop over t_idle,min (thesis 6.6): Figs. 6.29/6.30 -> results/start_stop/"),)),
    Study("causal", "causal strategies against the DP optimum", "benchmark", ALL_ARCHITECTURES,
          make=(("causal", "causal strategies (thermostat, ECMS, A-ECMS) against the DP optimum (ch. 3), three buses -> results/causal*/"),)),
    # not in the report: the thesis names these strategies and studies none of them (SDP "excluded
    # in this thesis", 4.2); series only: trained and tested on the series bus alone
    Study("realtime", "real-time strategies from the optimum (SDP, DP-horizon MPC, DP rules), leave-one-out",
          "4.2, 3.3", SERIES, sweep=False, report=False,
          make=(("realtime", "SDP, MPC, DP rules and A-ECMS trained on the other bus cycles -> results/realtime/ "
                             "(docs/realtime.md)"),)),
    Study("architectures", "series, parallel and fuel-cell bus at equal battery", "comparison", ALL_ARCHITECTURES,
          report=False, make=(("architectures", "series vs parallel vs fuel-cell bus at equal battery -> results/architectures/ (docs/architectures.md)"),
                               ("cycle-library", "reference, parallel and fuel-cell bus on every bus cycle of the library -> results/cycle_library/"))),
)
KINDS: tuple[str, ...] = tuple(s.kind for s in STUDIES)
BY_KIND = {s.kind: s for s in STUDIES}


def studies_for(architecture: str) -> frozenset[str]:
    """The study kinds defined for a vehicle architecture."""
    return frozenset(s.kind for s in STUDIES if architecture in s.architectures)


def make_help() -> str:
    """The study targets of ``make help``, one line each (``make TARGET  what it writes``)."""
    return "\n".join(f"make {t:<10} {what}" for s in STUDIES for t, what in s.make)


if __name__ == "__main__":
    print(make_help())
