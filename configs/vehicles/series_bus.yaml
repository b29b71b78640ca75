# Reference series-hybrid city bus of the thesis (chapter 5; Volvo 7700-based).
# Every value cites its source; assumptions are explained in docs/models.md.
# Tables (loss map, efficiency curves, OCV) are CSV files in hevdp/models/data/ unless a path
# (relative to the scenario file, or absolute) is given: replace them with measured ones.
name: series_bus
description: Series hybrid city bus, thesis chapter 5 (Tables 5.1-5.6) and section 6.1
body:
  mass_kg: 18900              # Table 5.1, at the mass-reference sizes below
  drag_coefficient: 0.9       # Table 5.1
  frontal_area_m2: 8.1        # Table 5.1
  rolling_resistance: 0.007   # Table 5.2
  air_density_kg_m3: 1.2      # assumption (docs/models.md)
  rotating_mass_factor: 1.0   # thesis eq. 2.5 has no rotating inertia
  max_speed_kmh: 80           # Table 5.1
drivetrain:
  gear_ratio: 21.2            # Table 5.2, eq. 5.1
  gear_efficiency: 0.92       # Table 5.2
  wheel_radius_m: 0.45        # Table 5.2
motor:                        # per motor; Table 5.3 and section 6.3.1
  count: 2
  loss_map: motor_loss_map.csv
  loss_map_continuous_torque_Nm: 400
  continuous_torque_Nm: 400
  max_torque_Nm: 600          # S2 overload torque (assumption: lets the bus follow all three cycles, docs/models.md)
  corner_speed_rpm: 3120
  max_speed_rpm: 10000
  voltage_drop_share: 0.10    # section 6.3.1
  nominal_voltage_V: 360      # U_NOM of the voltage-dependent envelope (Table 6.3)
power_electronics:            # per motor; Table 5.5
  efficiency_table: pe_efficiency.csv
  max_power_kW: 200
storage: battery              # or supercap (thesis 6.3.3): the section supercap below
battery:                      # Table 5.4 (Kokam SLPB 100216216H, 96 s)
  capacity_Ah: 40
  cells_in_series: 96
  ocv_table: battery_ocv.csv
  resistance_ohm_ref: 0.1344
  reference_capacity_Ah: 40
  max_discharge_C: 12         # thesis 10C; raised so that the bus follows all three cycles (docs/models.md)
  max_charge_C: 3
  voltage_min_V: 270.3
  voltage_nominal_V: 360
  voltage_max_V: 417.8
  mass_kg_ref: 130
  specific_heat_J_per_kgK: 650
supercap:                     # Table 6.6 (EMHSP-0051C0-340R0), used with storage: supercap
  capacitance_F: 51
  voltage_max_V: 340
  resistance_ohm_ref: 0.0245
  max_current_A: 700          # I_DIS = I_CH (assumed in the thesis)
  mass_kg_ref: 384
  reference_capacitance_F: 51
egu:                          # Table 5.6, Fig. 5.6 b
  max_power_kW: 160           # section 6.1 reference configuration
  efficiency_table: egu_efficiency.csv
  efficiency_scale: 0.91      # the one calibration factor: Braunschweig IDP fuel = 6.399 l within 1 % (docs/models.md)
  idle_fuel_fraction: 0.0095  # Willans-line idle of the ADVISOR FC_CI205 map (hevdp/models/data/egu_idle.csv)
  fuel_density_kg_per_L: 0.832
  fuel_lhv_MJ_per_kg: 42.8
  mass_kg_ref: 440
  reference_power_kW: 200
auxiliaries:
  power_kW: 10                # section 6.1
mass_reference:               # sizes at which body.mass_kg holds (section 6.1 reference configuration)
  capacity_Ah: 40
  egu_power_kW: 160
