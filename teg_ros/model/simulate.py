"""The solver: composes the sub-models and steps them over a cycle, in-process.

The step order is the node graph's: cycle -> engine -> coolant -> exhaust -> TEG ->
electrical -> fuel. simulate_steps runs the whole loop compiled (kernels.run_kernel); the
step functions below, which the nodes call, run one step of one sub-model through the same
compiled scalar functions, so a run here and a run of the graph give the same floats.
Everything is vectorised over variants
(arrays of shape (n_variants,)): many scenarios or parameter points in one pass.

Hot-start cycles (initial_state "hot") are preceded by one preconditioning run of the
same cycle, whose steps are flagged and left out of every average and of the fuel
account; cold-start cycles start with every temperature at ambient.
"""

from __future__ import annotations

import os

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from teg_ros.model import coolant as coolant_model
from teg_ros.model import exhaust as exhaust_model
from teg_ros.model import teg as teg_model
from teg_ros.model import vehicle as vehicle_model
from teg_ros.io.cycles import (DEFAULT_RATE_HZ, START_STATES, CycleSteps, DriveCycle, RunSteps,  # noqa: F401 - the API
                            load_cycle, run_steps)
from teg_ros.model import kernels as KN
from teg_ros.model import kernels_options as KO
from teg_ros.model.integration import (EFFECTS, ElectricalStep, IntegrationParams, effect_flags, effects_text,  # noqa: F401
                                  electrical_step, fuel_saving_pct, parse_effects)
from teg_ros.errors import InputError
from teg_ros.model.options import OptionParams
from teg_ros.model.params import ParameterSet, scenario_parameters
from teg_ros.model.records import rows

@dataclass(frozen=True)
class Model:
    """All sub-model parameters of one parameter set."""

    vehicle: vehicle_model.VehicleParams
    exhaust: exhaust_model.ExhaustParams
    coolant: coolant_model.CoolantParams
    teg: teg_model.TegParams
    integration: IntegrationParams
    ambient_temp_k: float
    options: OptionParams

    @classmethod
    def from_parameters(cls, p: ParameterSet) -> "Model":
        return cls(
            vehicle=vehicle_model.VehicleParams.from_parameters(p),
            exhaust=exhaust_model.ExhaustParams.from_parameters(p),
            coolant=coolant_model.CoolantParams.from_parameters(p),
            teg=teg_model.TegParams.from_parameters(p),
            integration=IntegrationParams.from_parameters(p),
            ambient_temp_k=p.float("vehicle.ambient_temp_k"),
            options=OptionParams.from_parameters(p),
        )


@dataclass
class State:
    exhaust_walls_k: np.ndarray
    coolant_k: np.ndarray
    teg: teg_model.TegState


def initial_state(model: Model, n_variants: int) -> State:
    t = model.ambient_temp_k
    return State(
        exhaust_model.initial_wall_temps(model.exhaust, t, n_variants),
        np.full(n_variants, t),
        teg_model.initial_state(model.teg, t, n_variants),
    )


# -- the seven node steps, as the nodes call them -------------------------------------
# Each calls the compiled scalar step of teg_ros.model.kernels through a batched kernel of one
# step: the very functions run_kernel (simulate_steps) inlines, so a node and the
# in-process solver give the same floats. Results are (n_variants,) float64 arrays
# (gear int64, fuel_cut and full_load_exceeded bool), exhaust node temperatures (n_variants,
# n_nodes: every segment's gas-side node, then every catalyst's can).

def _n_variants(*sizes: int) -> int:
    n = max(sizes)
    if any(s not in (1, n) for s in sizes):
        raise InputError("variants", f"parameters and state hold different numbers of variants {sorted(set(sizes))}",
                         "give every per-variant parameter the same number of values")
    return n


def _vec(x, n: int) -> np.ndarray:
    # A float (a node's input value, or a numpy float64) takes the short way: broadcast_to
    # and a copy of its read-only view cost ~11 us per value of a node's step (the same floats)
    if isinstance(x, float):
        return np.array((x,)) if n == 1 else np.full(n, x)
    a = np.asarray(x, dtype=np.float64)
    if a.shape != (n,):
        a = np.full(n, a.reshape(-1)[0]) if a.size == 1 else np.broadcast_to(a, (n,))
    return KN.f64(a)


def engine_step(model: Model, sample: dict, coolant_k=None) -> vehicle_model.EngineStep:
    """coolant_k: the engine coolant temperature of the step before (the engine's friction;
    the fused run's order), None a fully warm engine."""
    # (1,) inputs: a node's step gives (n_variants,) arrays, a single variant included
    return vehicle_model.engine_step(model.vehicle, (float(sample["speed_m_s"]),), float(sample["accel_m_s2"]),
                                     float(sample["grade_rad"]), int(sample["gear"]), model.integration.added_mass_kg,
                                     coolant_k)


def coolant_step(model: Model, coolant_k, engine: vehicle_model.EngineStep, dt_s: float) -> coolant_model.CoolantStep:
    return coolant_model.coolant_step(model.coolant, coolant_k, engine.fuel_rate_baseline_kg_s, dt_s)


def exhaust_step(model: Model, walls_k, engine: vehicle_model.EngineStep, coolant: coolant_model.CoolantStep,
                 speed_m_s: float, dt_s: float) -> exhaust_model.ExhaustStep:
    return exhaust_model.exhaust_step(model.exhaust, walls_k, engine.fuel_rate_baseline_kg_s, speed_m_s,
                                      coolant.engine_coolant_temp_k, model.ambient_temp_k, dt_s)


def teg_step(model: Model, state: teg_model.TegState, exhaust: exhaust_model.ExhaustStep,
             coolant: coolant_model.CoolantStep, dt_s: float) -> teg_model.TegStep:
    """The TEG step with the controls of config/options.yaml (kernels_options.teg_controlled):
    with every option off, the paper's step, bit for bit."""
    t = model.teg
    isc, ipt = model.integration.kernel_pack
    hot = KN.f64(state.hot_k)
    n = _n_variants(hot.shape[0], np.size(exhaust.mass_flow_kg_s), np.size(coolant.teg_coolant_inlet_temp_k),
                    t.kernel_variants.shape[0], ipt.shape[0])
    if hot.shape[0] != n:
        hot = KN.f64(np.broadcast_to(hot, (n, hot.shape[1])))
    cold = state.cold_k
    cold = KN.f64(cold) if np.shape(cold) == hot.shape else KN.f64(np.broadcast_to(cold, hot.shape))
    out, hot_new, cold_new, ctl = KN.teg_controlled_kernel(
        model.options.step_pack, hot, cold, _vec(state.current_a, n), _vec(exhaust.mass_flow_kg_s, n),
        _vec(exhaust.teg_inlet_temp_k, n), _vec(coolant.teg_coolant_mass_flow_kg_s, n),
        _vec(coolant.teg_coolant_inlet_temp_k, n), float(dt_s), t.kernel_variants, t.step_scalars,
        t.kernel_polys, ipt, float(model.ambient_temp_k))
    return teg_model.step_from_kernel(
        out, hot_new, cold_new,
        bypass_fraction=ctl[:, KO.CTL_BYPASS], bypassed_heat_w=ctl[:, KO.CTL_BYPASSED_HEAT],
        catalyst_inlet_temp_k=ctl[:, KO.CTL_T_CAT], hot_side_limited=ctl[:, KO.CTL_LIMITED],
        pump_power_w=ctl[:, KO.CTL_PUMP])


def electrical(model: Model, effects: frozenset[str], engine, teg) -> ElectricalStep:
    return electrical_step(model.integration, effects, teg.power_out_w, teg.pressure_drop_pa,
                           engine.engine_speed_rad_s, engine.torque_baseline_nm, engine.torque_added_mass_nm,
                           teg.pump_power_w)


def fuel_rate_teg(model: Model, engine, elec, coolant_k=None) -> np.ndarray:
    """coolant_k: the one engine_step was given."""
    return vehicle_model.fuel_rate_kg_s(model.vehicle, elec.torque_teg_nm, engine.engine_speed_rad_s, engine.fuel_cut,
                                        coolant_k)


# -- recorded series -------------------------------------------------------------------

SERIES_FIELDS = {
    "cycle": ("time_s", "speed_m_s", "accel_m_s2"),
    "engine": ("engine_speed_rad_s", "torque_baseline_nm", "torque_added_mass_nm", "gear", "fuel_cut",
               "fuel_rate_baseline_kg_s", "full_load_exceeded"),
    "exhaust": ("mass_flow_kg_s", "cylinder_out_temp_k", "teg_inlet_temp_k", "pipe_wall_temp_k"),
    "coolant": ("engine_coolant_temp_k", "teg_coolant_inlet_temp_k", "teg_coolant_mass_flow_kg_s"),
    "teg": ("power_out_w", "voltage_v", "current_a", "hot_side_temp_max_k", "hot_side_temp_mean_k",
            "cold_side_temp_mean_k", "exhaust_out_temp_k", "coolant_out_temp_k", "pressure_drop_pa",
            "heat_absorbed_w", "heat_rejected_w", "heat_stored_rate_w",
            "bypass_fraction", "bypassed_heat_w", "catalyst_inlet_temp_k", "hot_side_limited", "pump_power_w"),
    "electrical": ("power_mod_w", "power_back_w", "power_pump_w", "torque_teg_nm", "power_unused_w"),
    "fuel": ("fuel_rate_baseline_kg_s", "fuel_rate_teg_kg_s", "fuel_baseline_kg", "fuel_teg_kg"),
}


assert KN.RECORDED == tuple(f"{t}.{f}" for t, fs in SERIES_FIELDS.items() for f in fs)


@dataclass
class Series:
    """Time series of a run, (n_steps, n_variants) per field, keyed 'topic.field'."""

    data: dict[str, np.ndarray] = field(default_factory=dict)

    def __getitem__(self, key: str) -> np.ndarray:
        return self.data[key]


@dataclass
class RunResult:
    cycle: DriveCycle
    scenario: str
    effects: frozenset[str]
    rate_hz: float
    run: RunSteps
    series: Series
    model: Model

    def summary(self, variant: int = 0, breakdown: bool | None = None) -> dict[str, Any]:
        return summarize(self.model, self.cycle.name, self.scenario, self.effects, self.run, self.series, variant,
                         breakdown)


MIN_VARIANTS_PER_THREAD = 16  # below this a thread's start-up is not paid back


def default_threads(n_variants: int) -> int:
    """Threads for a batch of n_variants: the CPUs this process may use, at most one per
    MIN_VARIANTS_PER_THREAD variants; TEG_ROS_THREADS overrides (1 = one thread)."""
    env = os.environ.get("TEG_ROS_THREADS", "").strip()
    if env:
        try:
            wanted = int(env)
        except ValueError:
            raise InputError(f"TEG_ROS_THREADS={env!r}", "is not a whole number", "e.g. TEG_ROS_THREADS=2") from None
        if wanted < 1:
            raise InputError(f"TEG_ROS_THREADS={env!r}", "must be >= 1", "e.g. TEG_ROS_THREADS=2")
    else:
        wanted = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(wanted, n_variants // MIN_VARIANTS_PER_THREAD))


def kernel_inputs(model: Model, run: RunSteps, effects: frozenset[str], n_variants: int):
    """run_kernel's (Cycle, dt, Params) for a run of n_variants."""
    s = run.steps
    idx = np.arange(run.n_steps) % s.n_steps
    vs, vpt, gears, fl_w, fl_t, fmap = model.vehicle.kernel_pack
    cs, cpt = model.coolant.kernel_pack
    es, ept, seg = model.exhaust.kernel_pack
    isc, ipt = model.integration.kernel_pack
    tpt = model.teg.kernel_variants
    for table, what in ((vpt, "vehicle"), (cpt, "coolant"), (ept, "exhaust"), (ipt, "integration"), (tpt, "TEG")):
        if table.shape[0] not in (1, n_variants):
            raise InputError("variants", f"{what} parameters hold {table.shape[0]} variants, the run {n_variants}",
                             "give every per-variant parameter n_variants values")
    cyc = KN.Cycle(KN.f64(s.time_s[idx]), KN.f64(s.speed_m_s[idx]), KN.f64(s.accel_m_s2[idx]),
                   KN.f64(s.grade_rad[idx]), np.ascontiguousarray(s.gear[idx], dtype=np.int64),
                   np.array(run.preconditioning, dtype=np.bool_))
    par = KN.Params(vs, vpt, gears, fl_w, fl_t, fmap, cs, cpt, es, ept, seg, float(model.ambient_temp_k),
                    model.teg.kernel_scalars, model.teg.kernel_polys, tpt, isc, ipt, effect_flags(effects),
                    model.options.kernel_pack)
    return cyc, float(s.dt_s), par


def variants(par, a: int, b: int):
    """Params of variants a:b (the per-variant tables' rows; shared ones as they are)."""
    return par._replace(vpt=rows(par.vpt, a, b), cpt=rows(par.cpt, a, b), ept=rows(par.ept, a, b),
                        tpt=rows(par.tpt, a, b), ipt=rows(par.ipt, a, b))


def kernel_state(model: Model, state: State, n_variants: int):
    """run_kernel's State: fresh (n_variants, ...) float64 copies of the state's arrays."""
    nv = n_variants
    return KN.State(np.array(np.broadcast_to(state.exhaust_walls_k, (nv, model.exhaust.n_nodes)), dtype=np.float64),
                    np.array(_vec(state.coolant_k, nv)),
                    np.array(np.broadcast_to(state.teg.hot_k, (nv, model.teg.n_seg)), dtype=np.float64),
                    np.array(np.broadcast_to(state.teg.cold_k, (nv, model.teg.n_seg)), dtype=np.float64),
                    np.array(_vec(state.teg.current_a, nv)))


def simulate_steps(model: Model, run: RunSteps, effects: frozenset[str], n_variants: int = 1,
                   state: State | None = None, threads: int | None = None) -> Series:
    """Step the whole graph over the run in one compiled loop (kernels.run_kernel);
    returns the recorded series. The state passed in is not modified.

    A batch is split into contiguous chunks of variants run on ``threads`` threads
    (default: default_threads); variants never interact, so the floats are the same for
    any number of threads."""
    nv = int(n_variants)
    cyc, dt, par = kernel_inputs(model, run, effects, nv)
    st = kernel_state(model, state or initial_state(model, nv), nv)
    out = np.empty((KN.N_REC, run.n_steps, nv))

    def chunk(a: int, b: int) -> None:
        # the chunk writes its columns a:b of out (no concatenation of the chunks after)
        KN.run_kernel(cyc, dt, variants(par, a, b), KN.State(*(x[a:b] for x in st)), out, a)

    n_threads = default_threads(nv) if threads is None else max(1, min(int(threads), nv))
    if n_threads == 1:
        chunk(0, nv)
    else:
        from concurrent.futures import ThreadPoolExecutor

        bounds = np.linspace(0, nv, n_threads + 1).astype(int)
        with ThreadPoolExecutor(n_threads) as pool:
            list(pool.map(chunk, bounds[:-1], bounds[1:]))
    return Series({name: out[i] for i, name in enumerate(KN.RECORDED)})


def summarize(model: Model, cycle_name: str, scenario: str, effects: frozenset[str], run: RunSteps, series: Series,
              variant: int = 0, breakdown: bool | None = None) -> dict[str, Any]:
    """The `teg-ros simulate --json` object, from the recorded series alone."""
    m = ~run.preconditioning
    dt = run.steps.dt_s
    v = variant
    col = lambda key: series[key][m, v]  # noqa: E731
    fuel_base = float(series["fuel.fuel_baseline_kg"][-1, v])
    fuel_teg = float(series["fuel.fuel_teg_kg"][-1, v])
    distance_m = float(np.sum(col("cycle.speed_m_s")) * dt)
    rho = model.vehicle.fuel_density_kg_m3
    p_out = col("teg.power_out_w")
    phase_idx = run.steps.phase_index[np.arange(run.n_steps)[m] % run.steps.n_steps]
    phases = {}
    for i, name in enumerate(run.steps.phase_names):
        sel = phase_idx == i
        if np.any(sel):
            phases[name] = {"duration_s": float(np.count_nonzero(sel) * dt),
                            "teg_power_out_avg_w": float(np.mean(p_out[sel]))}
    hot = col("teg.hot_side_temp_max_k")
    hot_max = float(np.max(hot))
    limit = float(model.teg.module.hot_side_limit_k)
    out: dict[str, Any] = {
        "cycle": cycle_name,
        "scenario": scenario,
        "effects": effects_text(effects),
        "duration_s": float(np.count_nonzero(m) * dt),
        "distance_km": distance_m / 1000.0,
        "fuel_baseline_kg": fuel_base,
        "fuel_baseline_l_per_100km": fuel_base / rho * 1000.0 / (distance_m / 1000.0) * 100.0 if distance_m > 0 else None,
        "fuel_teg_kg": fuel_teg,
        "fuel_saving_pct": float(fuel_saving_pct(fuel_base, fuel_teg)),
        "teg_power_out_avg_w": float(np.mean(p_out)),
        "teg_power_mod_avg_w": float(np.mean(col("electrical.power_mod_w"))),
        "teg_hot_side_max_k": hot_max,
        # the paper's model does not limit the hot side: say how long it passed the rating
        "teg_hot_side_limit_k": limit,
        "teg_hot_side_above_limit_s": (float(np.count_nonzero(hot > limit) * dt) if np.isfinite(hot_max)
                                       else float("nan")),
        "pressure_drop_avg_pa": float(np.mean(col("teg.pressure_drop_pa"))),
        "full_load_exceeded_steps": int(np.count_nonzero(col("engine.full_load_exceeded"))),
        "phases": phases,
        "options": options_summary(model, series, m, dt, v),
    }
    if breakdown if breakdown is not None else effects == frozenset(EFFECTS):
        out["breakdown"] = effect_breakdown(model, run, series, v)
    return out


def options_summary(model: Model, series: Series, mask: np.ndarray, dt: float, variant: int = 0) -> dict[str, Any]:
    """The settings of config/options.yaml and what they did over the measured steps:
    the bypassed exhaust energy, the time the hot-side limit closed the TEG path, the time
    the gas entering the main TWC was below light-off, the mean pump power and the unused
    electrical energy (all zero, or the constant pump, with the options off)."""
    col = lambda key: series[key][mask, variant]  # noqa: E731
    frac = col("teg.bypass_fraction")
    limited = col("teg.hot_side_limited") > 0.5
    n = max(int(np.count_nonzero(mask)), 1)
    return {
        **model.options.text(),
        "bypassed_energy_kwh": float(np.sum(col("teg.bypassed_heat_w")) * dt / 3.6e6),
        "bypass_fraction_avg": float(np.sum(frac) / n),
        "hot_side_limit_time_s": float(np.count_nonzero(limited) * dt),
        "catalyst_bypass_time_s": float(np.count_nonzero((frac > 0.0) & ~limited) * dt),
        # None when the TEG is downstream of the main TWC: its outlet feeds no catalyst
        "catalyst_below_light_off_time_s": float(
            np.count_nonzero(col("teg.catalyst_inlet_temp_k") < model.options.light_off_temp_k) * dt)
        if model.options.upstream_of_twc else None,
        "pump_power_avg_w": float(np.sum(col("teg.pump_power_w")) / n),
        "electrical_unused_energy_kwh": float(np.sum(col("electrical.power_unused_w")) * dt / 3.6e6),
        "electrical_unused_avg_w": float(np.sum(col("electrical.power_unused_w")) / n),
    }


def fuel_with_effects(model: Model, series: Series, mask: np.ndarray, dt: float, effects: frozenset[str],
                      variant: int) -> tuple[float, float]:
    """Baseline and TEG fuel over the measured steps for one set of effects, recomputed
    from recorded engine and TEG states (Eq. 19-21): the TEG's power and pressure drop do
    not depend on which effects are charged."""
    v = variant
    s = lambda key: series[key][mask, v]  # noqa: E731
    isc_row, ipt = model.integration.step_pack
    vs_row, vpt, _, fl_w, fl_t, fmap = model.vehicle.step_pack
    omega = KN.f64(s("engine.engine_speed_rad_s"))
    elec = KN.electrical_kernel(isc_row, ipt[v:v + 1] if ipt.shape[0] > 1 else ipt, effect_flags(effects),
                                KN.f64(s("teg.power_out_w")), KN.f64(s("teg.pressure_drop_pa")), omega,
                                KN.f64(s("engine.torque_baseline_nm")), KN.f64(s("engine.torque_added_mass_nm")),
                                KN.f64(s("teg.pump_power_w")))
    # the engine's friction saw the coolant temperature of the step before (run_kernel's order)
    t_col = series["coolant.engine_coolant_temp_k"][:, v]
    t_before = KN.f64(np.concatenate(([float(model.ambient_temp_k)], t_col[:-1]))[mask])
    rate = KN.fuel_kernel(vs_row, vpt[v:v + 1] if vpt.shape[0] > 1 else vpt, fl_w, fl_t, fmap, elec[7], omega,
                          s("engine.fuel_cut") != 0.0, t_before)
    base = np.cumsum(s("engine.fuel_rate_baseline_kg_s") * dt)[-1]
    teg = np.cumsum(rate * dt)[-1]
    return float(base), float(teg)


#: Below this gross saving (no effect charged, % of the baseline fuel) the loss shares are
#: not given (None, with "loss_share_note"). The added mass and the pump cost 0.2-0.8 % of
#: the fuel from the first second of a run while a cold TEG gives almost nothing (first
#: 30-200 s of NEDC S1, WLTC S1B, UDDS S2 from cold): a share of a gross saving below
#: 0.5 % is mostly that cost over how little the TEG has given yet (99 % to 10^7 %, tens of
#: points per 0.1 % of gross saving), not a part of the saving. Every shipped profile x
#: scenario x start has a gross saving of 1.29 % (CONST120 S1B-bypass) or more.
MIN_GROSS_SAVING_PCT = 0.5


def effect_breakdown(model: Model, run: RunSteps, series: Series, variant: int = 0) -> dict[str, Any]:
    """share_x = (saving with no effects - saving with only x) / saving with no effects x 100;
    None (with the reason in "loss_share_note") for a gross saving below MIN_GROSS_SAVING_PCT."""
    m = ~run.preconditioning
    dt = run.steps.dt_s
    base, teg_none = fuel_with_effects(model, series, m, dt, frozenset(), variant)
    s_none = float(fuel_saving_pct(base, teg_none))
    shares = {}
    savings = {}
    given = s_none >= MIN_GROSS_SAVING_PCT
    for e in EFFECTS:
        _, teg_only = fuel_with_effects(model, series, m, dt, frozenset({e}), variant)
        s_only = float(fuel_saving_pct(base, teg_only))
        savings[e] = s_only
        shares[e] = (s_none - s_only) / s_none * 100.0 if given else None
    out = {"no_effects_saving_pct": s_none, "only_effect_saving_pct": savings, "loss_share_pct": shares}
    if not given:
        out["loss_share_note"] = (f"shares n/a: the gross saving {s_none:.4f} % is below {MIN_GROSS_SAVING_PCT:g} % "
                                  "of the baseline fuel, so each effect's cost (the saving with only it, above) is "
                                  "of the order of the saving itself and a share of it says little")
    return out


def simulate(cycle: str | DriveCycle, scenario: str = "S1", effects: str | frozenset[str] = "all",
             rate_hz: float = DEFAULT_RATE_HZ, overrides: dict | None = None,
             parameters: ParameterSet | None = None, start: str = "cycle", vehicle: str | None = None) -> RunResult:
    """Run one cycle and scenario in-process (the `teg-ros simulate` job) for a vehicle
    (a shipped name or a vehicle file; None: the default car)."""
    cyc = cycle if isinstance(cycle, DriveCycle) else load_cycle(cycle)
    eff = effects if isinstance(effects, frozenset) else parse_effects(effects)
    pset = parameters if parameters is not None else scenario_parameters(scenario, overrides, vehicle=vehicle)
    model = Model.from_parameters(pset)
    run = run_steps(cyc, rate_hz, start)
    series = simulate_steps(model, run, eff)
    return RunResult(cyc, str(pset.get("scenario.name", scenario)), eff, rate_hz, run, series, model)
