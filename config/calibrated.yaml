# Calibrated constants (teg-ros calibrate). Rerun: teg-ros calibrate --write
'# generated': by `teg-ros calibrate --write`; do not edit by hand, rerun the command
generated_utc: '2026-12-17T11:01:31Z'
rate_hz: 10.0
cost: 0.1852489352964732
calibrated:
  exhaust.cylinder_out_temp_offset_k:
    value: 1000.0
    lower: 550.0
    upper: 1000.0
  exhaust.cylinder_out_temp_slope_k_s_kg:
    value: 0.0
    lower: 0.0
    upper: 30000.0
  exhaust.pulsation_enhancement:
    value: 1.0
    lower: 1.0
    upper: 3.0
  teg.hot_hx.htc_scale:
    value: 2.0415285221022006
    lower: 0.3
    upper: 3.0
  engine.friction_scale:
    value: 0.6455098269153426
    lower: 0.4
    upper: 1.1
  engine.willans_efficiency:
    value: 0.33474028360700514
    lower: 0.3
    upper: 0.45
  teg.hot_hx.darcy_coefficient:
    value: 0.013251806736478572
    closed_form_from: const120_s1_pressure_drop_pa
residuals:
  nedc_urban_s1_power_w:
    target: 72.0
    model: 55.8737080812287
    residual_pct: -22.39762766496014
    source: 'paper.md sec. 4: average P_TEG.out, NEDC urban part, scenario 1'
  nedc_urban_s2_power_w:
    target: 28.0
    model: 19.560307491721026
    residual_pct: -30.141758958139192
    source: 'paper.md sec. 4: NEDC urban, scenario 2'
  nedc_extra_urban_s1_power_w:
    target: 296.0
    model: 282.93017436385236
    residual_pct: -4.415481633833663
    source: 'paper.md sec. 4: NEDC extra-urban, scenario 1'
  nedc_extra_urban_s2_power_w:
    target: 168.0
    model: 171.19154493532764
    residual_pct: 1.8997291281712152
    source: 'paper.md sec. 4: NEDC extra-urban, scenario 2'
  const120_s1_power_w:
    target: 661.0
    model: 713.5204386608831
    residual_pct: 7.945603428272782
    source: 'paper.md sec. 4: constant 120 km/h, scenario 1'
  const120_s1_saving_pct:
    target: 3.6
    model: 3.573839947877083
    residual_pct: -0.7266681145254738
    source: 'paper.md sec. 4: Delta E_fuel with all four effects, 120 km/h, scenario 1'
  const120_s2_saving_pct:
    target: 2.4
    model: 2.469416123300518
    residual_pct: 2.8923384708549236
    source: 'paper.md sec. 4: Delta E_fuel with all four effects, 120 km/h, scenario 2'
  const120_s1_pressure_drop_pa:
    target: 900.0
    model: 900.0000000000002
    residual_pct: 2.5263741715914672e-14
    source: 'paper.md sec. 4 Table 1: increased back-pressure 800-1000 Pa (scenarios 2, 1, 1A); the middle of the range at the highest-flow profile'
  nedc_baseline_fuel_l_per_100km:
    target: 6.95
    model: 7.965818006185624
    residual_pct: 14.616086419937036
    source: 'plausibility window, not a paper result: NEDC hot-start consumption of a 2.0 L 150 kW D-segment gasoline car, about 6.4-7.5 L/100 km (type-approval values of the class); penalised only outside the window, weighted 3x: the issue requires a plausible baseline'
