# Sizing of the energy sources (thesis 6.2): for battery capacities 10..150 Ah the minimum
# EGU power for which the fuel-optimal DP is feasible (bisection to 0.5 kW), masses of battery
# and EGU scaled with size, SOC 0.85 -> 0.85, current bounds from the battery's C-rates.
name: sizing_sources
description: Minimum EGU power over battery capacity (thesis 6.2, Fig. 6.5 and 6.6)
vehicle:
  base: vehicles/series_bus.yaml
cycle:
  name: [braunschweig, manhattan, orange_county]
objective:
  kind: fuel
solver:
  method: dp                 # one pass per bisection step (IDP refines the fuel, not feasibility)
  soc_step: 1.0e-3
  current_step_C: 0.0125
  current_min_A: null        # -3C
  current_max_A: null        # +12C (thesis 10C, docs/models.md)
study:
  kind: sizing_sources
  soc0: 0.85
  soc_final: 0.85
  sizing:
    source_power_min_kW: 1
    source_power_max_kW: 600
    tolerance_kW: 0.5
    source_price_EUR_per_kW: 100
    battery_price_EUR_per_kWh: 500
sweep:
  vehicle.battery.capacity_Ah: [10, 20, 30, 40, 60, 80, 100, 120, 150]
