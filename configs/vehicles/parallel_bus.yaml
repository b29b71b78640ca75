# Parallel-hybrid city bus of the reference bus's size (docs/architectures.md): engine, clutch,
# one electric machine on the gearbox input shaft, six-speed automatic gearbox.
# Not given here and taken from the reference series bus (configs/vehicles/series_bus.yaml),
# so that the two compare at equal battery and body: body (mass, c_w, A, f_r), motor (the
# machine, one of the series bus's two), power_electronics, battery, auxiliaries, and the fuel
# density / heating value of the engine. Assumptions are marked; sources in docs/architectures.md.
architecture: parallel
name: parallel_bus
description: Parallel-hybrid (P2) city bus, series reference bus body and battery, ADVISOR FC_CI205 engine
motor:
  count: 1                    # one machine of the series bus's type (130.7 kW S1, 600 Nm S2)
motor_coupling:
  ratio: 4.0                  # assumption: machine 10000 rpm at 2500 rpm shaft, above the engine's 2100 rpm
  efficiency: 0.98            # assumption, as the EGU's gearbox (docs/maps.md, section 3)
gearbox:
  ratios: [3.364, 1.909, 1.421, 1.000, 0.720, 0.615]   # assumption: six-speed city-bus automatic (ZF EcoLife class)
  final_drive_ratio: 5.74     # assumption: city-bus axle; 80 km/h at 1665 rpm in 6th, idle speed at 5.7 km/h in 1st
  efficiency: 0.92            # as the series bus's drivetrain (Table 5.2)
  wheel_radius_m: 0.45        # Table 5.2
engine:                       # ADVISOR FC_CI205, DDC Series 50 (docs/maps.md, section 5)
  fuel_map: engine_fuel_map.csv
  max_torque_table: engine_max_torque.csv
  max_power_kW: null          # the map's own size, 205.1 kW
  idle_speed_rpm: 650         # fc_idle_spd of FC_CI205
  max_speed_rpm: 2100         # highest speed of the FC_CI205 map
