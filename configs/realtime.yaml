# Real-time strategies from the optimum (docs/realtime.md): for each bus cycle, stochastic DP
# (discounted and shortest-path), DP-horizon MPC (perfect preview and a causal forecast), a
# look-up table fitted to DP optima and the A-ECMS, each trained on the other cycles of the
# list (leave-one-out) and tested on the one left out against its DP optimum (SOC-corrected).
name: realtime
description: SDP, DP-horizon MPC, DP rules and A-ECMS trained on the other bus cycles, tested on one
vehicle:
  base: vehicles/series_bus.yaml
# Every bus cycle of the library the series bus can follow with a causal strategy: New York bus
# and WVU interstate are infeasible for its DP (configs/cycle_library_causal.yaml), and on WVU
# suburban every causal strategy runs out of power at t = 1237 s; as a training cycle its peaks
# make the SDP hold the SOC at the window's top (6-10 % gaps on the others, docs/realtime.md).
cycle:
  name: [braunschweig, manhattan, orange_county, cbd, cbd14, wvu_city, nuremberg_r36]
  dt_s: 1.0
objective:
  kind: fuel
solver:
  method: idp
  soc_step: 1.0e-3
  current_step_A: 2.0
  current_min_A: -120
  current_max_A: 480
  iterations: 5
  reduction_factor: 0.5
study:
  kind: realtime
  soc0: 0.85
  soc_final: 0.85
  realtime:
    strategies: [sdp, sdp_shortest_path, mpc_preview, mpc_forecast, rules, aecms]
    split: leave_one_out
    train_cycles: null              # the cycles of cycle.name
    # the policies' SOC window around the optima's (0.85 +- about 0.05): the discounted SDP over
    # the whole window [0, 1] drains the battery (nothing in eq. 4.11 prices the charge left)
    sdp: {soc_min: 0.7, soc_max: 0.95, soc_nodes: 101}
    shortest_path: {soc_min: 0.7, soc_max: 0.95, soc_nodes: 101}
    mpc:
      horizons_s: [10, 30, 60]
      preview_horizons_s: [10, 30, 60, 300]   # the preview's approach to the optimum over H
      forecasts: [constant_speed, markov]
      terminal: equivalence         # s_0 of the A-ECMS, trained on the training cycles
    ecms: {s_min: 1.0, s_max: 8.0, soc_tolerance: 1.0e-3}
    aecms: {soc_ref: 0.85, soc_min: 0.75, n_soc: 1, soc_tol: 0.01}
