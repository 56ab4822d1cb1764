"""Quasi-static backward vehicle model (paper Eq. 1-4) and the engine's fuel map (the
Willans line, or a vehicle file's table): its parameters and the step as the callers see it.

Backward: from the cycle's speed and acceleration to wheel torque, through gearbox and
final drive to engine speed and torque, then the fuel map gives the fuel flow. No
iteration, no state. The equations are the compiled scalar functions of
teg_ros.model.kernels_vehicle (wheel_torque, select_gear, gearbox_to_engine, engine_base, fuel_rate);
the functions here evaluate them elementwise over broadcast numpy arrays.

The fuel map is engine.fuel_map: ``willans`` (the paper car's), ``efficiency_over_power_fraction``
(FASTSim's form: engine.efficiency_map_power_fraction and _efficiency, over the fraction of
engine.max_power_w) or ``bsfc_speed_torque`` (engine.bsfc_map_speed_rad_s x
engine.bsfc_map_torque_nm, engine.bsfc_map_g_kwh a row per speed, bilinear). fuel_map_table
checks the table and packs it into the one float64 vector the kernels read (fmap).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from teg_ros.errors import InputError
from teg_ros.model import records
from teg_ros.model.params import ParameterSet


@dataclass(frozen=True)
class VehicleParams:
    mass_kg: np.ndarray
    frontal_area_m2: np.ndarray
    drag_coefficient: np.ndarray
    tyre_radius_m: float
    rolling_resistance_coefficient: np.ndarray
    wheel_inertia_kg_m2: float
    engine_inertia_kg_m2: float
    air_density_kg_m3: float
    gravity_m_s2: float
    final_drive_ratio: float
    min_engine_speed_rad_s: float
    torque_reserve: float
    standstill_speed_m_s: float
    displacement_m3: float
    idle_speed_rad_s: float
    max_speed_rad_s: float
    full_load_speed_rad_s: np.ndarray
    full_load_torque_nm: np.ndarray
    willans_efficiency: np.ndarray
    friction_mep_coefficients_pa: np.ndarray
    friction_scale: np.ndarray
    pumping_mep_at_no_load_pa: float
    fuel_lower_heating_value_j_kg: float
    fuel_density_kg_m3: float
    air_fuel_ratio: float
    fuel_cut_min_speed_rad_s: float
    electrical_load_w: np.ndarray
    alternator_efficiency: np.ndarray

    @classmethod
    def from_parameters(cls, p: ParameterSet) -> "VehicleParams":
        arr = lambda n: np.asarray(p[n], dtype=float)  # noqa: E731 - may be a per-variant array
        ratios = np.asarray(p["gearbox.ratios"], dtype=float)
        if ratios.ndim != 1 or ratios.size == 0 or np.any(ratios <= 0) or np.any(np.diff(ratios) >= 0):
            raise InputError("parameter gearbox.ratios", f"must be a decreasing list of positive ratios, got {p['gearbox.ratios']}", "")
        fl_w = np.asarray(p["engine.full_load_speed_rad_s"], dtype=float)
        fl_t = np.asarray(p["engine.full_load_torque_nm"], dtype=float)
        if fl_w.shape != fl_t.shape or fl_w.size < 2 or np.any(np.diff(fl_w) <= 0):
            raise InputError("parameters engine.full_load_*", "need equal-length lists with increasing speeds", "")
        return cls(
            mass_kg=arr("vehicle.mass_kg"),
            frontal_area_m2=arr("vehicle.frontal_area_m2"),
            drag_coefficient=arr("vehicle.drag_coefficient"),
            tyre_radius_m=p.float("vehicle.tyre_radius_m"),
            rolling_resistance_coefficient=arr("vehicle.rolling_resistance_coefficient"),
            wheel_inertia_kg_m2=p.float("vehicle.wheel_inertia_kg_m2"),
            engine_inertia_kg_m2=p.float("vehicle.engine_inertia_kg_m2"),
            air_density_kg_m3=p.float("vehicle.air_density_kg_m3"),
            gravity_m_s2=p.float("vehicle.gravity_m_s2"),
            final_drive_ratio=p.float("gearbox.final_drive_ratio"),
            min_engine_speed_rad_s=p.float("gearbox.min_engine_speed_rad_s"),
            torque_reserve=p.float("gearbox.torque_reserve"),
            standstill_speed_m_s=p.float("gearbox.standstill_speed_m_s"),
            displacement_m3=p.float("engine.displacement_m3"),
            idle_speed_rad_s=p.float("engine.idle_speed_rad_s"),
            max_speed_rad_s=p.float("engine.max_speed_rad_s"),
            full_load_speed_rad_s=fl_w,
            full_load_torque_nm=fl_t,
            willans_efficiency=arr("engine.willans_efficiency"),
            friction_mep_coefficients_pa=np.asarray(p["engine.friction_mep_coefficients_pa"], dtype=float),
            friction_scale=arr("engine.friction_scale"),
            pumping_mep_at_no_load_pa=p.float("engine.pumping_mep_at_no_load_pa"),
            fuel_lower_heating_value_j_kg=p.float("engine.fuel_lower_heating_value_j_kg"),
            fuel_density_kg_m3=p.float("engine.fuel_density_kg_m3"),
            air_fuel_ratio=p.float("engine.air_fuel_ratio"),
            fuel_cut_min_speed_rad_s=p.float("engine.fuel_cut_min_speed_rad_s"),
            electrical_load_w=arr("engine.electrical_load_w"),
            alternator_efficiency=arr("engine.alternator_efficiency"),
            kernel=_kernel(p, ratios, fl_w, fl_t, fuel_map_table(p)),
        )

    kernel: tuple = field(default=(), repr=False, compare=False)

    @property
    def kernel_pack(self) -> tuple:
        """(scalar record, per-variant table, gear ratios, full-load speeds, full-load
        torques, fuel-map table) for teg_ros.model.kernels (teg_ros.model.records)."""
        return self.kernel

    @functools.cached_property
    def step_pack(self) -> tuple:
        """kernel_pack with its scalar record as one row (records.row): the one-step kernels' form."""
        return (records.row(self.kernel_pack[0]),) + tuple(self.kernel_pack[1:])

    @functools.cached_property
    def friction_warm_temp_k(self) -> float:
        """The scalar record's engine_friction_warm_temp_k as a float: a record field is read
        in ~1.7 us, and the engine and fuel nodes read it once per step."""
        return float(self.kernel_pack[0].engine_friction_warm_temp_k)


def _table_of(p: ParameterSet, name: str, fix: str) -> np.ndarray:
    if name not in p:
        raise InputError(f"parameter {name}", f"is needed by engine.fuel_map = {p['engine.fuel_map']}", fix)
    try:
        arr = np.asarray(p[name], dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"parameter {name}", "must be a list of numbers (a list of rows for a 2-D table)",
                         fix) from None
    if arr.size == 0 or not np.all(np.isfinite(arr)):
        raise InputError(f"parameter {name}", "must be a non-empty table of finite numbers", fix)
    return arr


def _axis(p: ParameterSet, name: str, fix: str) -> np.ndarray:
    arr = _table_of(p, name, fix)
    if arr.ndim != 1 or arr.size < 2 or np.any(np.diff(arr) <= 0) or arr[0] < 0:
        raise InputError(f"parameter {name}", "must be an increasing list of at least 2 values >= 0", fix)
    return arr


def fuel_map_table(p: ParameterSet) -> np.ndarray:
    """The fuel map's table as the kernels read it (kernels_vehicle.map_fuel_rate): [0]
    for the Willans line; [n, fractions, efficiencies] for efficiency_over_power_fraction;
    [n_w, n_t, speeds, torques, bsfc row per speed] for bsfc_speed_torque. An InputError
    names a table that is missing or malformed."""
    from teg_ros.model import kernels as KN
    kind = p["engine.fuel_map"]
    fix = "see docs/model.md (Vehicle files) and config/vehicles/fastsim_2012_ford_fusion.yaml"
    if kind == "efficiency_over_power_fraction":
        frac = _axis(p, "engine.efficiency_map_power_fraction", fix)
        eff = _table_of(p, "engine.efficiency_map_efficiency", fix)
        if eff.shape != frac.shape or np.any(eff <= 0) or np.any(eff > 1):
            raise InputError("parameter engine.efficiency_map_efficiency",
                             f"must hold {frac.size} efficiencies in (0, 1], one per power fraction", fix)
        if frac[0] != 0.0 or frac[-1] < 1.0:
            raise InputError("parameter engine.efficiency_map_power_fraction",
                             "must cover the engine's range, from 0 to at least 1 (full power)", fix)
        return KN.f64(np.concatenate(([frac.size], frac, eff)))
    if kind == "bsfc_speed_torque":
        w = _axis(p, "engine.bsfc_map_speed_rad_s", fix)
        t = _axis(p, "engine.bsfc_map_torque_nm", fix)
        z = _table_of(p, "engine.bsfc_map_g_kwh", fix)
        if z.shape != (w.size, t.size) or np.any(z <= 0):
            raise InputError("parameter engine.bsfc_map_g_kwh",
                             f"must be {w.size} rows (one per speed) of {t.size} positive values (one per torque), "
                             f"got shape {z.shape}", fix)
        return KN.f64(np.concatenate(([w.size, t.size], w, t, z.reshape(-1))))
    return KN.f64(np.zeros(1))


def _kernel(p: ParameterSet, ratios, fl_w, fl_t, fmap) -> tuple:
    from teg_ros.model import kernels as KN
    from teg_ros.model import records
    c = np.asarray(p["engine.friction_mep_coefficients_pa"], dtype=float)
    a, b = oil_walther(p.float("engine.oil_viscosity_40c_mm2_s"), p.float("engine.oil_viscosity_100c_mm2_s"))
    nu_warm = oil_viscosity_mm2_s(a, b, p.float("engine.friction_warm_temp_k"))
    vs, vpt = records.pack(p, "vehicle", {"friction_mep_c0_pa": c[0], "friction_mep_c1_pa": c[1],
                                          "friction_mep_c2_pa": c[2], "oil_walther_a": a, "oil_walther_b": b,
                                          "oil_viscosity_warm_mm2_s": nu_warm})
    return vs, vpt, KN.f64(ratios), KN.f64(fl_w), KN.f64(fl_t), fmap


def oil_walther(nu_40c_mm2_s: float, nu_100c_mm2_s: float) -> tuple[float, float]:
    """(A, B) of the Walther equation log10 log10(nu + 0.7) = A - B log10 T (ASTM D341, nu
    in mm^2/s, T in K) through the oil's kinematic viscosities at 40 and 100 degC."""
    if not nu_40c_mm2_s > nu_100c_mm2_s > 0.0:
        raise InputError("parameters engine.oil_viscosity_40c_mm2_s, engine.oil_viscosity_100c_mm2_s",
                         f"need nu(40 C) > nu(100 C) > 0, got {nu_40c_mm2_s}, {nu_100c_mm2_s}",
                         "give the oil's data-sheet viscosities, e.g. 62 and 10.5 mm^2/s for a 5W-30")
    y40, y100 = (np.log10(np.log10(n + 0.7)) for n in (nu_40c_mm2_s, nu_100c_mm2_s))
    x40, x100 = np.log10(313.15), np.log10(373.15)
    b = float((y40 - y100) / (x100 - x40))
    return float(y40 + b * x40), b


def oil_viscosity_mm2_s(a: float, b: float, temp_k):
    """The Walther equation's kinematic viscosity [mm^2/s] at temp_k."""
    return 10.0 ** (10.0 ** (a - b * np.log10(temp_k))) - 0.7


@dataclass(frozen=True)
class EngineStep:
    """The baseline car's engine operating point for one step (arrays over variants)."""

    engine_speed_rad_s: np.ndarray
    torque_baseline_nm: np.ndarray
    torque_added_mass_nm: np.ndarray
    gear: np.ndarray                 # int, 0 = clutch open
    fuel_cut: np.ndarray             # bool
    fuel_rate_baseline_kg_s: np.ndarray
    wheel_torque_nm: np.ndarray
    wheel_speed_rad_s: np.ndarray
    full_load_exceeded: np.ndarray   # bool


def engine_step(v: VehicleParams, speed_m_s, accel_m_s2, grade_rad, prescribed_gear, added_mass_kg,
                engine_temp_k=None) -> EngineStep:
    """One step of the QSS model (Eq. 1-3) for the baseline car, plus the torque the TEG's
    added mass would add (Eq. 14), at every point of the broadcast inputs: the compiled
    kernels_vehicle.engine, as the engine node and the fused run call it. engine_temp_k:
    the engine coolant temperature of the step before (its friction,
    kernels_vehicle.friction_warmup); None is a fully warm engine."""
    from teg_ros.model import kernels as KN
    vs_row, vpt, gears, fl_w, fl_t, fmap = v.step_pack
    t_eng = v.friction_warm_temp_k if engine_temp_k is None else engine_temp_k
    shape, (speed, accel, grade, added, t_eng) = KN.points(vpt.shape[0], speed_m_s, accel_m_s2, grade_rad,
                                                           added_mass_kg, t_eng)
    gear = KN.points_of(prescribed_gear, shape, np.int64)
    f, g, flags = KN.engine_kernel(vs_row, vpt, gears, fl_w, fl_t, fmap, added, speed, accel, grade, gear, t_eng)
    return EngineStep(*KN.shaped((f[0], f[1], f[2], g, flags[0], f[3], f[4], f[5], flags[1]), shape))


def fuel_rate_kg_s(v: VehicleParams, torque_nm, omega_rad_s, fuel_cut, engine_temp_k=None) -> np.ndarray:
    """Eq. 3 (the vehicle's fuel map, kernels_vehicle.fuel_rate) at every point of the
    broadcast inputs; engine_temp_k as engine_step's (None: fully warm)."""
    from teg_ros.model import kernels as KN
    vs_row, vpt, _, fl_w, fl_t, fmap = v.step_pack
    t_eng = v.friction_warm_temp_k if engine_temp_k is None else engine_temp_k
    shape, (torque, omega, t_eng) = KN.points(vpt.shape[0], torque_nm, omega_rad_s, t_eng)
    cut = KN.points_of(fuel_cut, shape, np.bool_)
    return KN.fuel_kernel(vs_row, vpt, fl_w, fl_t, fmap, torque, omega, cut, t_eng).reshape(shape)
