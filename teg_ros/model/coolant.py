"""Dynamic coolant model (paper Eq. 11-13).

Eq. 11 m_TEG.col = k_pump P_pump
Eq. 12 M_col c_col dT_col/dt = Q_rej.col - Q_amb.col - Q_rad.col
Eq. 13 T_col.in = T_col - (A h / (m_rad c)) (T_col - T_air)

Eq. 13 is the first-order form of the radiator's effectiveness; it exceeds 1 (and drops
T_col.in below T_air) when hA > m c. The model uses the exact effectiveness for an air
side of much larger heat capacity, eps = 1 - exp(-hA / (m_rad c)), which equals Eq. 13
for small hA / (m c).
m_rad is the engine's thermostat flow plus the TEG pump's flow through the radiator.
Q_rej.col is a fixed share of the fuel power; Q_rad.col the heat the radiator takes from
the engine flow. The ODE is stepped implicitly in T_col, the thermostat opening with it
(an opening taken from the previous step drove the loop into a limit cycle of a few
kelvin at 10 s steps): steady at any step length, tested. The equations are the compiled
teg_ros.model.kernels_thermal.coolant.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from teg_ros.model import records
from teg_ros.model.params import ParameterSet


@dataclass(frozen=True)
class CoolantParams:
    c_j_kg_k: float
    heat_capacity_j_k: float
    rejection_fraction: np.ndarray
    ambient_ua_w_k: float
    t_open_k: float
    t_full_k: float
    engine_flow_kg_s: float
    radiator_ua_w_k: np.ndarray
    air_temp_k: float
    ambient_temp_k: float
    pump_flow_per_power: float
    pump_power_w: np.ndarray
    fuel_lhv_j_kg: float

    @classmethod
    def from_parameters(cls, p: ParameterSet) -> "CoolantParams":
        return cls(
            c_j_kg_k=p.float("coolant.specific_heat_j_kg_k"),
            heat_capacity_j_k=p.float("coolant.effective_heat_capacity_j_k"),
            rejection_fraction=np.asarray(p["coolant.heat_rejection_fraction"], dtype=float),
            ambient_ua_w_k=p.float("coolant.ambient_loss_w_k"),
            t_open_k=p.float("coolant.thermostat_opening_start_k"),
            t_full_k=p.float("coolant.thermostat_fully_open_k"),
            engine_flow_kg_s=p.float("coolant.engine_pump_flow_kg_s"),
            radiator_ua_w_k=np.asarray(p["coolant.radiator_ua_w_k"], dtype=float),
            air_temp_k=p.float("coolant.air_temp_k"),
            ambient_temp_k=p.float("vehicle.ambient_temp_k"),
            pump_flow_per_power=p.float("teg_coolant.pump_flow_per_power_kg_s_w"),
            pump_power_w=np.asarray(p["integration.pump_power_w"], dtype=float),
            fuel_lhv_j_kg=p.float("engine.fuel_lower_heating_value_j_kg"),
            kernel=records.pack(p, "coolant"),
        )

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
class CoolantStep:
    engine_coolant_temp_k: np.ndarray
    teg_coolant_inlet_temp_k: np.ndarray
    teg_coolant_mass_flow_kg_s: np.ndarray
    thermostat_opening: np.ndarray


def coolant_step(c: CoolantParams, t_col_k, fuel_rate_kg_s, dt_s: float, pump_power_w=None) -> CoolantStep:
    """Advance the engine coolant by dt_s at every point of the broadcast inputs; returns
    the new state and the TEG inlet (the compiled kernels_thermal.coolant: Eq. 11-13 stepped
    implicitly in T_col together with the thermostat opening). pump_power_w: the TEG
    pump's power, default integration.pump_power_w."""
    from teg_ros.model import kernels as KN
    cs_row, cpt = c.step_pack
    if pump_power_w is not None:
        cpt = records.with_values(cpt, integration_pump_power_w=pump_power_w)
    shape, (t_col, fuel) = KN.points(cpt.shape[0], t_col_k, fuel_rate_kg_s)
    out = KN.coolant_kernel(cs_row, cpt, t_col, fuel, float(dt_s))
    return CoolantStep(*KN.shaped(out, shape))
