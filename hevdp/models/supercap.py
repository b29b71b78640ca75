"""Supercapacitor storage (thesis 6.3.3, Table 6.6, Fig. 6.16): open-circuit voltage linear in
the state of charge, U_oc = SOC * U_max (charge Q = C U), state of energy SOE = SOC^2
(E = C U^2 / 2), series resistance and mass scaling with the capacitance (parallel cells:
R ~ 1/C, m ~ C), +-700 A.

The supercap is expressed as an equivalent ``Battery`` (a linear OCV table, capacity in Ah =
C U_max / 3600, C-rate limits equal to +-700 A), so every DP model and engine of the battery
works unchanged (Coulomb counting is exact for a capacitor: dSOC = -I dt / (C U_max)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .battery import Battery


@dataclass(frozen=True)
class Supercap:
    capacitance_F: float                      # C (Table 6.6, EMHSP-0051C0-340R0)
    voltage_max_V: float                      # U_max
    resistance_ohm_ref: float                 # R_SC at the reference capacitance
    max_current_A: float                      # I_DIS = I_CH (assumed in the thesis)
    mass_kg_ref: float                        # m_sc at the reference capacitance
    reference_capacitance_F: float
    voltage_min_V: float = 1.0                # terminal voltage floor (A: the inverter needs some voltage)

    @property
    def resistance_ohm(self) -> float:
        return self.resistance_ohm_ref * self.reference_capacitance_F / self.capacitance_F

    @property
    def mass_kg(self) -> float:
        return self.mass_kg_ref * self.capacitance_F / self.reference_capacitance_F

    @property
    def capacity_Ah(self) -> float:
        return self.capacitance_F * self.voltage_max_V / 3600.0

    @property
    def energy_max_Wh(self) -> float:
        return 0.5 * self.capacitance_F * self.voltage_max_V ** 2 / 3600.0

    def ocv_V(self, soc) -> np.ndarray:
        return np.asarray(soc, dtype=float) * self.voltage_max_V

    @staticmethod
    def state_of_energy(soc) -> np.ndarray:
        return np.asarray(soc, dtype=float) ** 2

    def energy_Wh(self, soc) -> np.ndarray:
        return 0.5 * self.capacitance_F * self.ocv_V(soc) ** 2 / 3600.0

    def as_battery(self) -> Battery:
        """The equivalent battery (one 'cell' with a linear OCV; mass and R at this size)."""
        c_rate = self.max_current_A / self.capacity_Ah
        return Battery(
            ocv_soc=np.array([0.0, 1.0]), ocv_cell_V=np.array([0.0, self.voltage_max_V]),
            capacity_Ah=self.capacity_Ah, cells_in_series=1, resistance_ohm_ref=self.resistance_ohm,
            reference_capacity_Ah=self.capacity_Ah, max_discharge_C=c_rate, max_charge_C=c_rate,
            voltage_min_V=self.voltage_min_V, voltage_max_V=self.voltage_max_V, mass_kg_ref=self.mass_kg,
            specific_heat_J_per_kgK=float("nan"),   # no thermal model of the supercap (the thermal study refuses it)
        )
