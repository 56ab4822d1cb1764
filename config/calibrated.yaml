# Calibrated constants (teg-ros calibrate). Rerun: teg-ros calibrate --write
'# generated': by `teg-ros calibrate --write`; do not edit by hand, rerun the command
generated_utc: '2026-12-17T11:18:48Z'
rate_hz: 10.0
cost: 0.12232458866090608
calibrated:
  exhaust.cylinder_out_temp_offset_k:
    value: 1000.0
    lower: 550.0
    upper: 1000.0
  exhaust.cylinder_out_temp_slope_k_s_kg:
    value: 314.4454721632123
    lower: 0.0
    upper: 30000.0
  exhaust.pulsation_enhancement:
    value: 1.6496571316972068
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
    value: 0.3208022290713426
    lower: 0.3
    upper: 0.45
  teg.hot_hx.darcy_coefficient:
    value: 0.01479940189178883
    closed_form_from: const120_s1_pressure_drop_pa
residuals:
  nedc_urban_s1_power_w:
    target: 72.0
    model: 66.36107725682419
    residual_pct: -7.8318371432997385
    source: 'paper.md sec. 4: average P_TEG.out, NEDC urban part, scenario 1'
  nedc_urban_s2_power_w:
    target: 28.0
    model: 33.34823227512771
    residual_pct: 19.100829554027523
    source: 'paper.md sec. 4: NEDC urban, scenario 2'
  nedc_extra_urban_s1_power_w:
    target: 296.0
    model: 243.6025822365115
    residual_pct: -17.701830325502872
    source: 'paper.md sec. 4: NEDC extra-urban, scenario 1'
  nedc_extra_urban_s2_power_w:
    target: 168.0
    model: 132.45676978470846
    residual_pct: -21.15668465195925
    source: 'paper.md sec. 4: NEDC extra-urban, scenario 2'
  const120_s1_power_w:
    target: 661.0
    model: 669.8446252209282
    residual_pct: 1.3380673556623526
    source: 'paper.md sec. 4: constant 120 km/h, scenario 1'
  const120_s1_saving_pct:
    target: 3.6
    model: 3.6149800742959592
    residual_pct: 0.41611317488775434
    source: 'paper.md sec. 4: Delta E_fuel with all four effects, 120 km/h, scenario 1'
  const120_s2_saving_pct:
    target: 2.4
    model: 2.2631528051056717
    residual_pct: -5.701966453930341
    source: 'paper.md sec. 4: Delta E_fuel with all four effects, 120 km/h, scenario 2'
  const120_s1_pressure_drop_pa:
    target: 900.0
    model: 900.0
    residual_pct: 0.0
    source: 'paper.md sec. 4 Table 1: increased back-pressure 800-1000 Pa (scenarios 2, 1, 1A); the middle of the range at the highest-flow profile'
  nedc_baseline_fuel_l_per_100km:
    target: 6.95
    model: 7.53192203116763
    residual_pct: 8.372978865721292
    source: 'plausibility window, not a paper result: NEDC hot-start consumption of a 2.0 L 150 kW D-segment gasoline car, about 6.4-7.5 L/100 km (type-approval values of the class); penalised only outside the window, weighted 3x: the issue requires a plausible baseline'
