"""Battery pack (thesis 5.4, Table 5.4): equivalent circuit of an open-circuit voltage and an
internal resistance, 96 cells in series, scalable by capacity.

Sign convention: current and power are positive when the battery DIScharges; the state of
charge falls then: SOC_k+1 = SOC_k - I * dt / (3600 * C). (The thesis prints
x_k+1 = u dt / (C 3600) + x_k; with discharge-positive current the sign must be negative for
the SOC to fall on discharge.)

Current limits at a state of charge: discharge I <= C_DIS * C and U_term = U_oc - R I >= U_min;
charge -I <= C_CH * C and U_term = U_oc - R I <= U_oc,max (the charge current is reduced near
the maximum open-circuit voltage, constant-current/constant-voltage charging, Fig. 5.4 b).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Battery:
    ocv_soc: np.ndarray = field(repr=False)      # SOC grid of the cell OCV table
    ocv_cell_V: np.ndarray = field(repr=False)   # cell open-circuit voltage
    capacity_Ah: float                           # C_BAT (scalable)
    cells_in_series: int                         # N_CELLS
    resistance_ohm_ref: float                    # pack R_BAT at the reference capacity
    reference_capacity_Ah: float
    max_discharge_C: float                       # C_DIS (1/h)
    max_charge_C: float                          # C_CH (1/h)
    voltage_min_V: float                         # U_min (terminal)
    voltage_max_V: float                         # U_max (terminal, = maximum OCV)
    mass_kg_ref: float                           # m_bat at the reference capacity
    specific_heat_J_per_kgK: float               # c_p

    @property
    def resistance_ohm(self) -> float:
        """R scales with 1/capacity (parallel cells)."""
        return self.resistance_ohm_ref * self.reference_capacity_Ah / self.capacity_Ah

    @property
    def mass_kg(self) -> float:
        return self.mass_kg_ref * self.capacity_Ah / self.reference_capacity_Ah

    @property
    def ocv_max_V(self) -> float:
        return float(min(self.ocv_cell_V[-1] * self.cells_in_series, self.voltage_max_V))

    def ocv_V(self, soc) -> np.ndarray:
        return np.interp(soc, self.ocv_soc, self.ocv_cell_V) * self.cells_in_series

    def max_discharge_current_A(self, soc) -> np.ndarray:
        u = self.ocv_V(soc)
        return np.minimum(self.max_discharge_C * self.capacity_Ah, np.maximum((u - self.voltage_min_V) / self.resistance_ohm, 0.0))

    def max_charge_current_A(self, soc) -> np.ndarray:
        """Largest charge current (positive number)."""
        u = self.ocv_V(soc)
        return np.minimum(self.max_charge_C * self.capacity_Ah, np.maximum((self.ocv_max_V - u) / self.resistance_ohm, 0.0))

    def terminal_voltage_V(self, soc, current_A) -> np.ndarray:
        return self.ocv_V(soc) - self.resistance_ohm * np.asarray(current_A)

    def power_W(self, soc, current_A) -> np.ndarray:
        """Terminal power (positive discharging): U_oc I - R I^2."""
        i = np.asarray(current_A, dtype=float)
        return self.ocv_V(soc) * i - self.resistance_ohm * i * i

    def loss_W(self, current_A) -> np.ndarray:
        return self.resistance_ohm * np.asarray(current_A, dtype=float) ** 2

    def soc_increment(self, current_A, dt_s: float) -> np.ndarray:
        return -np.asarray(current_A, dtype=float) * dt_s / (3600.0 * self.capacity_Ah)
