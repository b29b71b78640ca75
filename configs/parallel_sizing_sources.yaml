# Sizing of the energy sources on the parallel-hybrid bus (docs/architectures.md): for battery
# capacities 20..150 Ah the minimum engine power (vehicle.engine.max_power_kW, the ADVISOR
# FC_CI205 maps scaled by fc_trq_scale as the vehicle file does) for which the fuel-optimal DP
# is feasible, by bisection to 2 kW; SOC 0.85 -> 0.85 +- 1e-3, current bounds from the battery's
# C-rates. Coarser than configs/sizing_sources.yaml (a few minutes on 2 cores): a size is
# feasible or not, the grid matters little for that. The parallel bus has no size-dependent
# mass model: the mass is the vehicle file's at every size (the series study scales it).
name: parallel_sizing_sources
description: Minimum engine power of the parallel bus over battery capacity (as thesis 6.2)
vehicle:
  base: vehicles/parallel_bus.yaml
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
  soc_final_tolerance: 1.0e-3  # the battery alone serves the final standstill (no charging in
                             # neutral): on this coarse grid a +-2e-5 band is missed there
study:
  kind: sizing_sources
  soc0: 0.85
  soc_final: 0.85
  sizing:
    source_power_min_kW: 10     # the engine's rated power
    source_power_max_kW: 300
    tolerance_kW: 2
sweep:
  vehicle.battery.capacity_Ah: [20, 40, 80, 150]   # 10 Ah cannot launch the bus electrically (5.7 km/h in 1st at idle)
