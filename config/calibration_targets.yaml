# Calibration targets: the paper's results kept in paper.md section 4. `teg-ros calibrate`
# fits the calibrated constants (listed below with their bounds) to these and writes
# config/calibrated.yaml with the residuals.
targets:
  - {name: nedc_urban_s1_power_w, cycle: NEDC, start: cold, scenario: S1, quantity: phase_power_w, phase: urban, value: 72.0, weight: 1.0, source: "paper.md sec. 4: average P_TEG.out, NEDC urban part, scenario 1"}
  - {name: nedc_urban_s2_power_w, cycle: NEDC, start: cold, scenario: S2, quantity: phase_power_w, phase: urban, value: 28.0, weight: 1.0, source: "paper.md sec. 4: NEDC urban, scenario 2"}
  - {name: nedc_extra_urban_s1_power_w, cycle: NEDC, start: cold, scenario: S1, quantity: phase_power_w, phase: extra-urban, value: 296.0, weight: 1.0, source: "paper.md sec. 4: NEDC extra-urban, scenario 1"}
  - {name: nedc_extra_urban_s2_power_w, cycle: NEDC, start: cold, scenario: S2, quantity: phase_power_w, phase: extra-urban, value: 168.0, weight: 1.0, source: "paper.md sec. 4: NEDC extra-urban, scenario 2"}
  - {name: const120_s1_power_w, cycle: CONST120, scenario: S1, quantity: power_w, value: 661.0, weight: 1.0, source: "paper.md sec. 4: constant 120 km/h, scenario 1"}
  - {name: const120_s1_saving_pct, cycle: CONST120, scenario: S1, quantity: saving_pct, value: 3.6, weight: 1.0, source: "paper.md sec. 4: Delta E_fuel with all four effects, 120 km/h, scenario 1"}
  - {name: const120_s2_saving_pct, cycle: CONST120, scenario: S2, quantity: saving_pct, value: 2.4, weight: 1.0, source: "paper.md sec. 4: Delta E_fuel with all four effects, 120 km/h, scenario 2"}
  - {name: const120_s1_pressure_drop_pa, cycle: CONST120, scenario: S1, quantity: pressure_drop_pa, value: 900.0, weight: 1.0, source: "paper.md sec. 4 Table 1: increased back-pressure 800-1000 Pa (scenarios 2, 1, 1A); the middle of the range at the highest-flow profile"}
# The NEDC power targets are evaluated from the regulatory cold start (everything at the
# ambient 298.15 K, UNECE R83 type I test), decided 2026-12-18 (docs/calibration_study.md):
# - the paper's own validation runs the NEDC from its test data (exhaust model against
#   NEDC measurements of the reference engine, sec. 3.2.2, Fig. 7; coolant model against
#   NEDC data of a Jaguar S-type, sec. 3.2.3, Fig. 9): type-approval NEDC data are cold
#   start, and its section 4 gives phase averages of the same cycle;
# - the paper's S2/S1 ratios, 0.39 urban and 0.57 extra-urban, are the signature of a cold
#   start: the urban phase is where the main TWC and the pipe still store heat. A hot
#   start gives ~0.5 in both phases for any calibrated constants (the study's refits);
#   the cold start gives 0.35 and 0.60 with the two-node catalyst.
# That is an inference, the paper does not state its start. The earlier hot start was
# chosen because the cold urban S1 target needs a hot cylinder-out gas; the cold urban
# phase is still low (docs/model.md section 12). The fuel plausibility window below stays
# a hot start (the issue's window is for a warmed-up car).
  - {name: nedc_baseline_fuel_l_per_100km, cycle: NEDC, start: hot, scenario: S1, quantity: fuel_l_per_100km, value: 6.95, range: [6.4, 7.5], weight: 3.0, source: "plausibility window, not a paper result: NEDC hot-start consumption of a 2.0 L 150 kW D-segment gasoline car, about 6.4-7.5 L/100 km (type-approval values of the class); penalised only outside the window, weighted 3x: the issue requires a plausible baseline"}
# The constants fitted, with bounds (each documented in its config file); the start values
# are the solution of a 1 Hz run (`teg-ros calibrate --rate 1 --from-start`, 2026-12-18,
# two-node catalyst, cold-start NEDC power targets).
parameters:
  exhaust.cylinder_out_temp_offset_k: {start: 1000.0, lower: 550.0, upper: 1000.0}
  exhaust.cylinder_out_temp_slope_k_s_kg: {start: 236.6, lower: 0.0, upper: 30000.0}
  exhaust.pulsation_enhancement: {start: 1.0, lower: 1.0, upper: 3.0}
  teg.hot_hx.htc_scale: {start: 1.203, lower: 0.3, upper: 3.0}
  engine.friction_scale: {start: 0.622, lower: 0.4, upper: 1.1}
  engine.willans_efficiency: {start: 0.3215, lower: 0.30, upper: 0.45}
# teg.hot_hx.darcy_coefficient enters only the pressure drop, linearly (Eq. 16): it is set
# in closed form from the pressure-drop target at every iteration.
linear:
  teg.hot_hx.darcy_coefficient: {target: const120_s1_pressure_drop_pa}
