"""The series bus's SOC problem (``hevdp.vehicles.series.problems``) written as a step function,
``step(k, x, u, w, params) -> (x_next, cost)``, the front door of ``docs/extending.md``: the
same balance and limits as ``hevdp.vehicles.series.dp_model.soc_cost`` (eq. 6.4) and the same Coulomb
counting as the shift engine's increments, so that the general kernel solves the reference
problem the shift engine solves (``benchmarks/run.py --only general``,
``tests/test_step_engines.py``)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from hevdp.vehicles import ocv_table
from hevdp.vehicles.series import dp_model as sd


class BusStepParams(NamedTuple):
    """The fields of ``SeriesParams`` and ``SeriesTables`` the SOC model reads, in one NamedTuple
    (numba's parallel loops take no tuple of NamedTuples), and the battery's capacity."""

    r: float
    egu_max: float
    fuel_inv_dp: float
    imax_dis: float
    imax_ch: float
    umin: float
    uocmax: float
    dt: float
    beta: float
    fuel_zero: float
    surplus: float
    ocv: np.ndarray
    fuel: np.ndarray
    capacity_As: float


def bus_step(k, soc, u, w, P):
    """u the battery current, A; w = (P_aux + P_dc,lo, P_aux + P_dc,hi), W; P: BusStepParams
    (as series_dp's p and t)."""
    ocv = ocv_table.ocv_at(soc, P)
    i_lo = -min(P.imax_ch, max((P.uocmax - ocv) / P.r, 0.0))
    i_hi = min(P.imax_dis, max((ocv - P.umin) / P.r, 0.0))
    pb = ocv * u - P.r * u * u
    pg = max(w[0] - pb, 0.0)
    ok = (u >= i_lo) & (u <= i_hi) & (pb <= w[1] + P.surplus) & (pg <= P.egu_max)
    fuel = sd._fuel_rate(pg, P, P) if ok else np.inf
    return soc + -u * P.dt / P.capacity_As, sd.soc_cost_finish(fuel, u, P.beta, P)


def step_problem(prob, bus, dt_s: float):
    """The one-state problem ``prob`` (``build_soc_problem``) as a step problem on the general kernel."""
    from hevdp.dp import StepProblem

    P, T = prob.params, prob.tables
    params = BusStepParams(*(getattr(P, f) for f in BusStepParams._fields[:11]), ocv=T.ocv, fuel=T.fuel,
                           capacity_As=3600.0 * bus.battery.capacity_Ah)
    assert params.dt == dt_s
    return StepProblem(step=bus_step, controls=np.asarray(prob.controls), exo=np.asarray(prob.exo), params=params,
                       state="soc",
                       x0=prob.x0, x_bounds=prob.x_bounds, x_final=prob.x_final, x_final_tol=prob.x_final_tol,
                       terminal_weight=prob.terminal_weight, engine="general")
