# Calibrated constants (teg-ros calibrate). Rerun: teg-ros calibrate --write
'# generated': by `teg-ros calibrate --write`; do not edit by hand, rerun the command
generated_utc: '2026-12-17T14:12:57Z'
rate_hz: 10.0
cost: 0.10422447028898561
calibrated:
  exhaust.cylinder_out_temp_offset_k:
    value: 1000.0
    lower: 550.0
    upper: 1000.0
  exhaust.cylinder_out_temp_slope_k_s_kg:
    value: 368.17237185857266
    lower: 0.0
    upper: 30000.0
  exhaust.pulsation_enhancement:
    value: 1.642534258855688
    lower: 1.0
    upper: 3.0
  teg.hot_hx.htc_scale:
    value: 3.0
    lower: 0.3
    upper: 3.0
  engine.friction_scale:
    value: 0.4
    lower: 0.4
    upper: 1.1
  engine.willans_efficiency:
    value: 0.32065815138162146
    lower: 0.3
    upper: 0.45
  teg.hot_hx.darcy_coefficient:
    value: 0.014775006239417288
    closed_form_from: const120_s1_pressure_drop_pa
residuals:
  nedc_urban_s1_power_w:
    target: 72.0
    model: 66.68234879591499
    residual_pct: -7.385626672340291
    source: 'paper.md sec. 4: average P_TEG.out, NEDC urban part, scenario 1'
  nedc_urban_s2_power_w:
    target: 28.0
    model: 33.29629586240053
    residual_pct: 18.915342365716167
    source: 'paper.md sec. 4: NEDC urban, scenario 2'
  nedc_extra_urban_s1_power_w:
    target: 296.0
    model: 244.8108664129621
    residual_pct: -17.29362621183713
    source: 'paper.md sec. 4: NEDC extra-urban, scenario 1'
  nedc_extra_urban_s2_power_w:
    target: 168.0
    model: 138.49912301307148
    residual_pct: -17.560045825552688
    source: 'paper.md sec. 4: NEDC extra-urban, scenario 2'
  const120_s1_power_w:
    target: 661.0
    model: 673.6658927721517
    residual_pct: 1.9161713724889056
    source: 'paper.md sec. 4: constant 120 km/h, scenario 1'
  const120_s1_saving_pct:
    target: 3.6
    model: 3.6389787296678016
    residual_pct: 1.082742490772263
    source: 'paper.md sec. 4: Delta E_fuel with all four effects, 120 km/h, scenario 1'
  const120_s2_saving_pct:
    target: 2.4
    model: 2.305074517232241
    residual_pct: -3.9552284486566265
    source: 'paper.md sec. 4: Delta E_fuel with all four effects, 120 km/h, scenario 2'
  const120_s1_pressure_drop_pa:
    target: 900.0
    model: 900.742560068977
    residual_pct: 0.08250667433077928
    source: 'paper.md sec. 4 Table 1: increased back-pressure 800-1000 Pa (scenarios 2, 1, 1A); the middle of the range at the highest-flow profile'
  nedc_baseline_fuel_l_per_100km:
    target: 6.95
    model: 7.535306264255014
    residual_pct: 8.421672866978613
    source: 'plausibility window, not a paper result: NEDC hot-start consumption of a 2.0 L 150 kW D-segment gasoline car, about 6.4-7.5 L/100 km (type-approval values of the class); penalised only outside the window, weighted 3x: the issue requires a plausible baseline'
