"""How single changes of the model move the calibration targets: `teg-ros calibrate --sensitivity`.

Each case is the calibrated parameter set with a few values changed (no refit). For every
case this evaluates every target of config/calibration_targets.yaml, the weighted cost the
fit minimises, and three ratios of the paper's power targets that no single constant
should be able to move freely if the model's structure decides them:

- extra-urban S1 / 120 km/h S1 (paper 296 / 661 = 0.448): how much of the full-load power
  the model keeps at part load;
- urban S2 / S1 (paper 28 / 72 = 0.39) and extra-urban S2 / S1 (168 / 296 = 0.57): the loss
  between the two TEG positions.

`STUDY_CASES` are the cases of docs/calibration_study.md ("Sensitivity"); `--set
NAME=VALUE` runs a case of the user's own instead.
Plain Python, no ROS.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from teg_ros.studies.calibrate import CalibrationSpec, evaluate, load_spec, relative_residual, residuals
from teg_ros.errors import InputError
from teg_ros.model.params import parse_overrides, scenario_parameters

DEFAULT_RATE_HZ = 1.0  # the 1 Hz cost is within 1-2 % of the 10 Hz one (docs/calibration_study.md)

#: (label, numerator target, denominator target)
RATIOS = (
    ("EU/120 S1", "nedc_extra_urban_s1_power_w", "const120_s1_power_w"),
    ("urban S2/S1", "nedc_urban_s2_power_w", "nedc_urban_s1_power_w"),
    ("EU S2/S1", "nedc_extra_urban_s2_power_w", "nedc_extra_urban_s1_power_w"),
)


@dataclass(frozen=True)
class Case:
    name: str
    overrides: Mapping[str, Any] = field(default_factory=dict)


#: The cases of docs/calibration_study.md ("Sensitivity"): each case changes one thing from
#: the calibration (absolute values, so a later refit keeps the labels true).
STUDY_CASES = (
    Case("as calibrated"),
    Case("legs 1.7 x 1.7 mm (Table A.4's other reading), R_ct 0.03 ohm",
         {"teg_module.leg_area_m2": 2.89e-6, "teg_module.electrical_contact_resistance_ohm": 0.03}),
    Case("k_exh.0 900 K", {"exhaust.cylinder_out_temp_offset_k": 900.0}),
    Case("k_exh.1 0 K s/kg", {"exhaust.cylinder_out_temp_slope_k_s_kg": 0.0}),
    Case("pulsation factor 1.5", {"exhaust.pulsation_enhancement": 1.5}),
    Case("h_hxr multiplier 0.5", {"teg.hot_hx.htc_scale": 0.5}),
    Case("h_hxr multiplier 2.0", {"teg.hot_hx.htc_scale": 2.0}),
    Case("friction scale 0.7", {"engine.friction_scale": 0.7}),
    Case("manifold 1.0 kg", {"exhaust.segments.manifold.wall_mass_kg": 1.0}),
    Case("CCC substrate 0.2 kg", {"exhaust.segments.close_coupled_catalyst.substrate_mass_kg": 0.2}),
    Case("F_v eps 0.3", {"exhaust.view_factor_emissivity": 0.3}),
    Case("manifold-head conduction 3 W/(m2 K)", {"exhaust.engine_conduction_w_m2_k": 3.0}),
    Case("hot contact 0.5 W/K per module", {"teg_module.thermal_contact_conductance_hot_w_k": 0.5}),
    Case("R_ct 0.02 ohm (module at 1.45 W/cm3)", {"teg_module.electrical_contact_resistance_ohm": 0.02}),
)


@dataclass(frozen=True)
class CaseResult:
    case: Case
    quantities: dict[str, float]
    residual_pct: dict[str, float]
    cost: float
    ratios: dict[str, float]


def spec_with_start(spec: CalibrationSpec, start: str | None) -> CalibrationSpec:
    """The spec with the NEDC power targets evaluated from `start` (hot or cold); the
    consumption window keeps its own start (it is the consumption of a warmed-up car)."""
    if start is None:
        return spec
    if start not in ("hot", "cold"):
        raise InputError(f"--start {start}", "is not a start state", "use hot or cold")
    targets = tuple(dataclasses.replace(t, start=start) if t.quantity == "phase_power_w" else t for t in spec.targets)
    return dataclasses.replace(spec, targets=targets)


def run_case(spec: CalibrationSpec, case: Case, rate_hz: float,
             progress: Callable[[str], None] | None = None) -> CaseResult:
    """Every target of `spec` for the calibrated parameters with the case's changes."""
    pset = scenario_parameters("S1", dict(case.overrides) or None)  # also checks the names
    values = np.array([[float(pset[n]) for n in spec.names]])
    linear = {n: np.array([float(pset[n])]) for n in spec.linear}
    rest = {k: v for k, v in case.overrides.items() if k not in spec.names and k not in spec.linear}
    q = {k: float(v[0]) for k, v in evaluate(spec, values, linear, rate_hz, progress, rest or None).items()}
    res = {t.name: float(relative_residual(t, q[t.name])) * 100.0 for t in spec.targets}
    cost = float(np.sum(residuals(spec, {k: np.array([v]) for k, v in q.items()})[0] ** 2))
    ratios = {label: q[a] / q[b] for label, a, b in RATIOS if a in q and b in q and q[b] != 0.0}
    return CaseResult(case, q, res, cost, ratios)


def paper_ratios(spec: CalibrationSpec) -> dict[str, float]:
    value = {t.name: t.value for t in spec.targets}
    return {label: value[a] / value[b] for label, a, b in RATIOS if a in value and b in value}


def markdown_table(spec: CalibrationSpec, results: list[CaseResult]) -> str:
    """One row per case: cost, every target's residual in %, the ratios (paper's in the header)."""
    paper = paper_ratios(spec)
    fit = [t for t in spec.targets if t.name not in spec.linear.values()]
    head = (["case", "cost"] + [t.name for t in fit]
            + [f"{label} (paper {paper[label]:.3f})" for label in paper])
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for r in results:
        cells = [r.case.name, f"{r.cost:.4f}"]
        for t in fit:
            if t.range is not None:  # the window: the value itself says more than a residual
                cells.append(f"{r.quantities[t.name]:.2f}")
            else:
                cells.append(f"{r.residual_pct[t.name]:+.1f}")
        cells += [f"{r.ratios[label]:.3f}" if label in r.ratios else "-" for label in paper]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(rate_hz: float | None, start: str | None, sets: list[str], case_names: list[str],
         log: Callable[[str], None] | None = None) -> str:
    """The table for the named study cases (all when none is named), or for the user's
    --set case next to the calibration; returns the markdown text."""
    spec = spec_with_start(load_spec(), start)
    rate = DEFAULT_RATE_HZ if rate_hz is None else rate_hz
    if sets and case_names:
        raise InputError("--case with --set", "give one or the other",
                         "--case picks study cases; --set makes one case of your own")
    if sets:
        cases = [STUDY_CASES[0], Case(", ".join(sets), parse_overrides(sets))]  # checked by run_case
    elif case_names:
        known = {c.name: c for c in STUDY_CASES}
        missing = [n for n in case_names if n not in known]
        if missing:
            raise InputError(f"--case {missing[0]!r}", "is not a study case",
                             "known cases: " + "; ".join(known))
        cases = [known[n] for n in case_names]
    else:
        cases = list(STUDY_CASES)
    results = []
    for c in cases:
        if log:
            log(f"case: {c.name}")
        results.append(run_case(spec, c, rate))
    starts = sorted({t.start for t in spec.targets if t.quantity == "phase_power_w"})
    return (f"Sensitivity of the calibration targets, {rate:g} Hz, NEDC power targets from a "
            f"{'/'.join(starts)} start, no refit; residuals in %, the consumption window in L/100 km.\n\n"
            + markdown_table(spec, results))
