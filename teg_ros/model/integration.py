"""Integration effects and the fuel saving (paper Eq. 14-21).

Eq. 17 P_back = work_factor * Delta p * V_d * omega_ic / (4 pi)    (pumping work, see config)
Eq. 19 P_TEG.mod = P_TEG.out eta_DC-DC - P_back - P_pump
Eq. 20 Tq_TEG.ic = Tq_ic + Tq_mTEG - P_TEG.mod / (omega_ic eta_alt)   (the sign: docs/reading.md item 1)
Eq. 21 Delta E_fuel = (E_fuel(Tq_ic) - E_fuel(Tq_TEG.ic)) / E_fuel(Tq_ic) * 100 %

With options.electrical_load_cap (config/options.yaml) the DC-DC output that relieves the
alternator is capped at the car's electrical demand (engine.electrical_load_w plus the
charged pump power): P_used = min(P_TEG.out eta, P_load + P_pump), P_unused = P_TEG.out eta
- P_used, and P_TEG.mod = P_used - P_back - P_pump.

Each effect can be switched off: then its cost is not charged (the pump still moves the
coolant, the TEG still weighs nothing, the DC-DC is lossless, Delta p costs nothing).
The equations are the compiled teg_ros.model.kernels_vehicle.electrical_of.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from teg_ros.errors import InputError
from teg_ros.model import records
from teg_ros.model.params import ParameterSet

EFFECTS = ("mass", "pump", "backpressure", "dcdc")  # in the kernels' flag order (kernels_vehicle.F_*)


def parse_effects(text: str) -> frozenset[str]:
    """`all`, `none` or a comma list of mass,pump,backpressure,dcdc."""
    t = text.strip().lower()
    if t == "all":
        return frozenset(EFFECTS)
    if t in ("none", ""):
        return frozenset()
    items = [s.strip() for s in t.split(",") if s.strip()]
    bad = [s for s in items if s not in EFFECTS]
    if bad:
        raise InputError(f"--effects {text}", f"has unknown effect(s) {', '.join(bad)}",
                         f"use all, none or a comma list of {','.join(EFFECTS)}")
    return frozenset(items)


def effects_text(effects: frozenset[str]) -> str:
    if effects == frozenset(EFFECTS):
        return "all"
    if not effects:
        return "none"
    return ",".join(e for e in EFFECTS if e in effects)


@dataclass(frozen=True)
class IntegrationParams:
    added_mass_kg: np.ndarray
    pump_power_w: np.ndarray
    dcdc_efficiency: np.ndarray
    back_pressure_scale: np.ndarray
    back_pressure_work_factor: float
    displacement_m3: float
    alternator_efficiency: np.ndarray
    electrical_load_w: np.ndarray

    @classmethod
    def from_parameters(cls, p: ParameterSet) -> "IntegrationParams":
        arr = lambda n: np.asarray(p[n], dtype=float)  # noqa: E731
        eta = arr("integration.dcdc_efficiency")
        return cls(arr("integration.added_mass_kg"), arr("integration.pump_power_w"), eta,
                   arr("integration.back_pressure_scale"), p.float("integration.back_pressure_work_factor"),
                   p.float("engine.displacement_m3"), arr("engine.alternator_efficiency"),
                   arr("engine.electrical_load_w"), kernel=records.pack(p, "integration"))

    kernel: tuple = field(default=(), repr=False, compare=False)

    @property
    def kernel_pack(self) -> tuple:
        """(scalar record, per-variant table) for teg_ros.model.kernels (teg_ros.model.records)."""
        return self.kernel

    @functools.cached_property
    def step_pack(self) -> tuple:
        """kernel_pack with its scalar record as one row (records.row): the one-step kernels' form."""
        return (records.row(self.kernel_pack[0]),) + tuple(self.kernel_pack[1:])


@dataclass(frozen=True)
class ElectricalStep:
    power_teg_out_w: np.ndarray
    power_mod_w: np.ndarray
    power_back_w: np.ndarray
    power_pump_w: np.ndarray
    dcdc_efficiency: np.ndarray
    power_dcdc_loss_w: np.ndarray
    alternator_torque_relief_nm: np.ndarray
    torque_teg_nm: np.ndarray
    power_unused_w: np.ndarray  # DC-DC output above the car's electrical demand (load cap), else 0


_FLAGS: dict[frozenset, np.ndarray] = {}


def effect_flags(effects: frozenset[str]) -> np.ndarray:
    """The enabled effects as the kernels' flags (mass, pump, backpressure, dcdc)."""
    key = frozenset(effects)
    flags = _FLAGS.get(key)
    if flags is None:
        flags = _FLAGS[key] = np.array([e in key for e in EFFECTS])
    return flags


def electrical_step(ip: IntegrationParams, effects: frozenset[str], power_teg_out_w, pressure_drop_pa,
                    engine_speed_rad_s, torque_baseline_nm, torque_added_mass_nm,
                    pump_power_w=None) -> ElectricalStep:
    """Eq. 17-20 for one step and one set of enabled effects at every point of the
    broadcast inputs (the compiled kernels_vehicle.electrical). pump_power_w: the pump power the
    TEG step ran (the optimal-pump choice); default integration.pump_power_w."""
    from teg_ros.model import kernels as KN
    isc_row, ipt = ip.step_pack
    pump = ip.pump_power_w if pump_power_w is None else pump_power_w
    shape, args = KN.points(ipt.shape[0], power_teg_out_w, pressure_drop_pa, engine_speed_rad_s, torque_baseline_nm,
                            torque_added_mass_nm, pump)
    out = KN.electrical_kernel(isc_row, ipt, effect_flags(effects), *args)
    return ElectricalStep(*KN.shaped(out, shape))


def fuel_saving_pct(fuel_baseline_kg, fuel_teg_kg):
    """Eq. 21."""
    base = np.asarray(fuel_baseline_kg, dtype=float)
    if base.size == 1 and np.shape(fuel_teg_kg) == base.shape:
        # one variant (the fuel node's step, ~7 us by np.where): the same IEEE operations on floats
        b = base.item()
        return np.full(base.shape, (b - float(np.asarray(fuel_teg_kg).item())) / b * 100.0 if b > 0.0 else 0.0)
    return np.where(base > 0.0, (base - np.asarray(fuel_teg_kg, dtype=float)) / np.where(base > 0, base, 1.0) * 100.0, 0.0)
