"""scripts/calibration_bounds.py: the diagnostic refits that say which target holds which
calibrated constant on its bound (docs/calibration_study.md, "Ranges")."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from teg_ros.studies import calibrate
from tests.conftest import REPO_ROOT


def _script():
    spec = importlib.util.spec_from_file_location("calibration_bounds", REPO_ROOT / "scripts" / "calibration_bounds.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


cb = _script()


def test_near_bound_is_two_per_cent_of_the_bound():
    assert cb.near_bound(3.0, 0.3, 3.0)
    assert cb.near_bound(2.95, 0.3, 3.0)       # 1.7 % below the upper bound
    assert not cb.near_bound(2.9, 0.3, 3.0)    # 3.3 % below
    assert cb.near_bound(0.61, 0.6, 1.0)
    assert not cb.near_bound(0.615, 0.6, 1.0)
    assert cb.near_bound(100.0, 0.0, 30000.0)  # a zero bound: 2 % of the range
    assert not cb.near_bound(700.0, 0.0, 30000.0)


def test_each_case_changes_the_specification_it_names():
    spec = calibrate.load_spec()
    base = calibrate.scenario_parameters("S1")
    freed = cb.CASES["h_cxr free"][1](spec, base)
    assert freed.names[-1] == "teg.cold_hx.htc_w_m2_k" and freed.names[:-1] == spec.names
    assert (freed.lower[-1], freed.upper[-1]) == (2000.0, 5000.0)
    assert freed.start[-1] == pytest.approx(float(base["teg.cold_hx.htc_w_m2_k"]))
    dropped = {t.name: t.weight for t in cb.CASES["no 120 km/h savings"][1](spec, base).targets}
    assert dropped["const120_s1_saving_pct"] == dropped["const120_s2_saving_pct"] == 0.0
    assert dropped["const120_s1_power_w"] == 1.0
    widened = {t.name: t.range for t in cb.CASES["window to 8.2"][1](spec, base).targets}
    assert widened["nedc_baseline_fuel_l_per_100km"] == (6.4, 8.2)
    with pytest.raises(SystemExit, match="no target"):
        cb._drop("no_such_target")(spec, base)


def test_a_freed_power_constant_moves_towards_more_power_and_the_table_marks_bounds():
    # the finding of "Ranges": every constant that adds TEG power is pushed the way of more
    # power (here h_cxr, from its physical 3000 W/(m^2 K)), since every power target is low
    r = cb.run_case("h_cxr free", rate_hz=1.0, iterations=6)
    values = r["values"]
    assert values["teg.cold_hx.htc_w_m2_k"] > 3000.0
    spec = r["spec"]
    assert np.all([spec.lower[j] <= values[n] <= spec.upper[j] for j, n in enumerate(spec.names)])
    text = cb.table({"h_cxr free": r})
    assert "`teg.cold_hx.htc_w_m2_k`" in text and "(bound)**" in text  # h_hxr stays on its 3.0
