# Sizing of the energy sources on the fuel-cell hybrid bus (docs/architectures.md): for battery
# capacities 20..150 Ah the minimum net fuel-cell system power (vehicle.fuel_cell.max_power_kW,
# the ADVISOR FC_ANL50H2 map scaled as the vehicle file does) for which the fuel-optimal DP is
# feasible, by bisection to 2 kW; SOC 0.85 -> 0.85, current bounds from the battery's C-rates.
# Coarser than configs/sizing_sources.yaml (as configs/parallel_sizing_sources.yaml): a size is
# feasible or not, the grid matters little for that. No size-dependent mass model: the mass
# is the vehicle file's at every size.
name: fuelcell_sizing_sources
description: Minimum fuel-cell power of the fuel-cell bus over battery capacity (as thesis 6.2)
vehicle:
  base: vehicles/fuelcell_bus.yaml
cycle:
  name: [braunschweig, manhattan, orange_county]
objective:
  kind: fuel
solver:
  method: dp                 # one pass per bisection step
  soc_step: 5.0e-3
  current_step_C: 0.125
  current_min_A: null        # -3C
  current_max_A: null        # +12C
study:
  kind: sizing_sources
  soc0: 0.85
  soc_final: 0.85
  sizing:
    source_power_min_kW: 10     # the fuel cell's net power
    source_power_max_kW: 300
    tolerance_kW: 2
sweep:
  vehicle.battery.capacity_Ah: [20, 40, 80, 150]
