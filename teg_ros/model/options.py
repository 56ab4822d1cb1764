"""The improvements proposed for the paper's TEG, as options of the model (config/options.yaml).

- ``options.bypass_control``: ``none`` (the paper), ``hot_side`` (the hot-side limit alone)
  or ``module``: module-based bypass-valve control. Each step the largest share x of the
  exhaust through the TEG such that every module's hot-side junction at the state the step
  leaves stays at or below ``teg_module.hot_side_limit_k`` and the gas entering the main
  TWC (the TEG outlet gas mixed, by enthalpy, with the bypassed gas) stays at or above
  ``catalyst.light_off_temp_k``; when the gas reaching the TEG is itself below the
  light-off temperature, all of it bypasses the TEG (the catalyst comes first). The
  light-off rule applies to a TEG upstream of the main TWC only.
- ``options.pump_control``: ``constant`` (the paper's ``integration.pump_power_w``) or
  ``optimal``: each step the pump power in [min, max] that maximises the net power
  P_TEG.out eta_DC-DC - P_pump predicted ``options.pump_horizon_s`` ahead.
- ``options.electrical_load_cap``: ``false`` (the paper's Eq. 20) or ``true``: the TEG can
  only relieve the alternator of the car's electrical demand; the surplus is unused.

Each is off by default; the compiled step is teg_ros.model.kernels_options.teg_controlled (bypass
and pump) and kernels_vehicle.electrical_of (cap). See docs/model.md section 13. The settings' kinds
and ranges are declared in teg_ros.model.declarations.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field

import numpy as np

from teg_ros.errors import InputError
from teg_ros.model import records
from teg_ros.model.params import ParameterSet


@dataclass(frozen=True)
class OptionParams:
    bypass_control: str
    pump_control: str
    electrical_load_cap: bool
    hot_side_limit_k: float
    light_off_temp_k: float
    pump_power_min_w: float
    pump_power_max_w: float
    pump_horizon_steps: int
    pump_horizon_s: float
    pump_flow_per_power: float
    upstream_of_twc: bool  # teg.position: the TEG's outlet gas feeds the main TWC
    kernel: object = field(default=None, repr=False, compare=False)

    @classmethod
    def _settings(cls, p: ParameterSet) -> "OptionParams":
        lo, hi = p.float("options.pump_power_min_w"), p.float("options.pump_power_max_w")
        if not 0.0 < lo < hi:
            raise InputError(f"parameters options.pump_power_min_w={lo}, options.pump_power_max_w={hi}",
                             "must satisfy 0 < min < max", "e.g. 3 and 30 W")
        limit = p.float("teg_module.hot_side_limit_k")
        light_off = p.float("catalyst.light_off_temp_k")
        return cls(
            bypass_control=str(p["options.bypass_control"]),
            pump_control=str(p["options.pump_control"]),
            electrical_load_cap=bool(p["options.electrical_load_cap"]),
            hot_side_limit_k=limit,
            light_off_temp_k=light_off,
            pump_power_min_w=lo,
            pump_power_max_w=hi,
            pump_horizon_steps=int(p["options.pump_horizon_steps"]),
            pump_horizon_s=p.float("options.pump_horizon_s"),
            pump_flow_per_power=p.float("teg_coolant.pump_flow_per_power_kg_s_w"),
            upstream_of_twc=str(p["teg.position"]) == "upstream_twc",
        )

    @classmethod
    def from_parameters(cls, p: ParameterSet) -> "OptionParams":
        o = cls._settings(p)
        rule = 2.0 if o.catalyst_rule else (1.0 if o.bypass else 0.0)
        return dataclasses.replace(o, kernel=records.pack(p, "options", {"bypass_rule": rule})[0])

    @property
    def bypass(self) -> bool:
        return self.bypass_control != "none"

    @property
    def catalyst_rule(self) -> bool:
        """The light-off rule: only for a TEG whose outlet gas feeds the main TWC (a TEG
        downstream of the TWC, scenario 2, keeps the hot-side rule alone)."""
        return self.bypass_control == "module" and self.upstream_of_twc

    @property
    def optimal_pump(self) -> bool:
        return self.pump_control == "optimal"

    def text(self) -> dict[str, object]:
        """The option settings, as the summary reports them."""
        return {"bypass_control": self.bypass_control, "pump_control": self.pump_control,
                "electrical_load_cap": self.electrical_load_cap}

    @property
    def kernel_pack(self):
        """The scalar record for teg_ros.model.kernels (teg_ros.model.records): the declared options
        and bypass_rule, 0 off, 1 the hot-side limit, 2 that and the catalyst's light-off."""
        return self.kernel

    @functools.cached_property
    def step_pack(self) -> np.ndarray:
        """kernel_pack as one row (records.row): the one-step kernels' form."""
        return records.row(self.kernel)
