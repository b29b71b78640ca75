# The studies of the reproduction report (`hevdp reproduce`), in the order of chapter 6. One
# entry per study: its scenario file, output folder (under the results root), the thesis tables
# it feeds, its figures with the thesis's figure numbers, and its quick-mode settings (`--set`
# overrides on coarse grids and fewer sweep points, or `skip` with the reason). An entry with
# `optional: true` whose config does not exist is reported as skipped, with its reason.
# `runner`: `run` (default, `hevdp run CONFIG --out`), `table62` (`hevdp table 6.2`) or `models`
# (`hevdp plot models`: the component figures of the config's vehicle);
# `include`: Markdown tables of the study shown as they are (no thesis values to compare).
# `warm`: the `--set` overrides of the background run that compiles the study's kernels while
# the studies before it run (`hevdp/report/warm.py`; default: the quick ones).
quick_cycles: [braunschweig]   # quick mode: the cycle with the thesis's printed values
studies:
  - id: models
    runner: models
    config: configs/reference.yaml
    make: make models
    section: "5 / 6.3.1"
    figures:
      - {file: motor_efficiency.png, figure: "6.9 (a)", caption: "Traction motor efficiency with S1 and S2 torques (c_ov = 1.5 = 600/400 Nm; thesis Fig. 6.9 a: c_ov = 3)"}
      - {file: battery_ocv.png, figure: "5.4", caption: "Battery OCV and terminal voltages at the admissible maximum currents"}
      - {file: pe_efficiency.png, figure: "5.5", caption: "Power electronics efficiency"}
      - {file: egu_efficiency.png, figure: "5.6", caption: "Best EGU efficiency over its electrical power"}
  - id: reference
    config: configs/reference.yaml
    make: make run
    section: "6.1"
    tables: ["6.1", "6.2"]
    figures:
      - {file: plots/soc.png, figure: "(6.1)", caption: "Fuel-optimal SOC trajectories with the speed traces"}
      - {file: plots/idp_iterations_braunschweig.png, figure: "6.3", caption: "IDP passes on Braunschweig: tube and SOC per pass, fuel per pass"}
      - {file: plots/egu_efficiency_histogram.png, figure: "6.4", caption: "EGU efficiency distribution (idle its own bar), energy-weighted"}
    quick:
      set: [solver.soc_step=0.004, solver.current_step_A=2, solver.iterations=3]
  - id: table_6_2
    runner: table62
    config: configs/reference.yaml
    make: make table-6.2
    section: "6.1"
    tables: ["6.2"]
    quick:
      skip: "the DP rows of Table 6.2 use up to 32 001 SOC nodes x 4 801 currents (about 93 s per cycle, BENCHMARKS.md); the IDP rows come from the reference study"
  - id: periodic
    config: configs/periodic.yaml
    make: make periodic
    section: "6.1"
    figures:
      - {file: plots/periodic_braunschweig.png, figure: "6.2 (a)", caption: "Periodic continuation, Braunschweig"}
      - {file: plots/periodic_manhattan.png, figure: "6.2 (b)", caption: "Periodic continuation, Manhattan"}
      - {file: plots/periodic_orange_county.png, figure: "6.2 (c)", caption: "Periodic continuation, Orange County"}
    quick:
      skip: "15 repetitions of each cycle from three SOC_0 (even 3 repetitions on a coarse grid take minutes on 2 shared cores)"
    warm: [solver.soc_step=0.005, solver.current_step_A=4, solver.iterations=2, study.repetitions=1]
  - id: sizing_sources
    config: configs/sizing_sources.yaml
    make: make sizing
    section: "6.2"
    include: [tables/pareto_sources.md]
    figures:
      - {file: plots/fig_6_5.png, figure: "6.5", caption: "Minimum EGU power over the battery capacity"}
      - {file: plots/fig_6_6.png, figure: "6.6", caption: "Fuel at the minimum EGU power"}
    quick:
      set: [solver.soc_step=0.005, solver.current_step_C=0.1, study.sizing.tolerance_kW=10, "sweep.vehicle.battery.capacity_Ah=[20, 40, 100]"]
  - id: sizing_motors
    config: configs/sizing_motors.yaml
    make: make sizing-motors
    section: "6.3.2"
    tables: ["6.5"]
    figures:
      - {file: plots/fig_6_13.png, figure: "6.13", caption: "Motor temperatures at the S1 size"}
    quick:
      set: [solver.soc_step=0.005, solver.current_step_A=4, study.motors.tolerance_Nm=25]
  - id: sizing_motors_gears
    config: configs/sizing_motors_gears.yaml
    make: make sizing-motors
    section: "6.3.2"
    include: [tables/second_gear.md]
    figures:
      - {file: plots/fig_6_14.png, figure: "6.14", caption: "Motor sizes over the second gear ratio"}
      - {file: plots/fig_6_15.png, figure: "6.15", caption: "Fuel over the second gear ratio"}
    quick:
      skip: "every bisection step solves the two-state DP with the gear as second control (5.4 min for two factors on two cycles on coarse grids, 2 shared cores)"
    warm: [solver.soc_step=0.005, solver.current_step_A=4, solver.iterations=1, study.motors.tolerance_Nm=50, "sweep.study.motors.gear2_factor=[1.4]"]
  - id: sizing_motors_supercap
    config: configs/sizing_motors_supercap.yaml
    make: make sizing-supercap
    section: "6.3.3"
    tables: ["6.6", "6.7"]
    quick:
      set: [solver.soc_step=0.005, solver.current_step_A=4, study.motors.tolerance_Nm=25]
  - id: sizing_motors_supercap_min
    config: configs/sizing_motors_supercap_min.yaml
    make: make sizing-supercap
    section: "6.3.3"
    tables: ["6.8"]
    quick:
      skip: "a capacitance bisection around the motor bisections (tens of DP runs per case)"
  - id: cost_optimal
    config: configs/cost_optimal.yaml
    make: make cost
    section: "6.4"
    tables: ["6.9", "6.10", "6.11", "6.12", "6.13", "6.14", "C.1", "C.2", "C.3", "C.4", "C.5", "C.6"]
    figures:
      - {file: plots/fig_6_20_braunschweig.png, figure: "6.20", caption: "Fuel and cyclic aging over beta, Braunschweig"}
      - {file: plots/fig_6_21_braunschweig.png, figure: "6.21", caption: "Operating costs over beta, Braunschweig"}
      - {file: plots/fig_6_22_braunschweig.png, figure: "6.22", caption: "Minimum operating and fuel costs over the capacity, Braunschweig"}
      - {file: plots/fig_6_23_braunschweig.png, figure: "6.23", caption: "Minimum life-cycle costs over the capacity, Braunschweig"}
      - {file: plots/fig_6_22_manhattan.png, figure: "C.1", caption: "Minimum operating and fuel costs, Manhattan"}
      - {file: plots/fig_6_22_orange_county.png, figure: "C.2", caption: "Minimum operating and fuel costs, Orange County"}
      - {file: plots/fig_6_21_manhattan.png, figure: "C.3", caption: "Operating costs over beta, Manhattan"}
      - {file: plots/fig_6_21_orange_county.png, figure: "C.4", caption: "Operating costs over beta, Orange County"}
      - {file: plots/fig_6_23_manhattan.png, figure: "C.5", caption: "Minimum life-cycle costs, Manhattan"}
      - {file: plots/fig_6_23_orange_county.png, figure: "C.6", caption: "Minimum life-cycle costs, Orange County"}
    quick:
      set: [solver.soc_step=0.005, solver.current_step_C=0.1, solver.iterations=1, "sweep.vehicle.battery.capacity_Ah=[40, 80]", "sweep.objective.beta=[0, 0.1, 1]"]
  - id: thermal
    config: configs/thermal.yaml
    make: make thermal
    section: "6.5"
    tables: ["6.15"]
    figures:
      - {file: plots/fig_6_27.png, figure: "6.27", caption: "Cooling power over the demand and battery temperature over time"}
    quick:
      set: [solver.soc_step=0.005, solver.current_step_A=4, solver.iterations=1, "sweep.study.thermal.cop=[2]"]
  - id: start_stop
    config: configs/start_stop.yaml
    make: make start-stop
    section: "6.6"
    include: [tables/start_stop.md]
    figures:
      - {file: plots/fig_6_29.png, figure: "6.29", caption: "Engine starts over the minimum idle time"}
      - {file: plots/fig_6_30.png, figure: "6.30", caption: "Fuel over the minimum idle time"}
    quick:
      set: [solver.soc_step=0.005, solver.current_step_A=4, solver.iterations=1, "sweep.study.start_stop.t_idle_min_s=[0, 5, 30]"]
  - id: causal
    config: configs/causal.yaml
    optional: true
    absent: "configs/causal.yaml does not exist (the causal-strategy benchmark)"
    make: make causal
    section: "benchmark"
    include: [tables/causal.md]
    figures:
      - {file: "plots/*.png", figure: "(benchmark)", caption: "Causal strategies against the DP optimum"}
    quick:
      set: [solver.soc_step=0.005, solver.current_step_A=4]
