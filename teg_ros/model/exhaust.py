"""Dynamic exhaust model (paper Eq. 5-10): from the engine's fuel flow to the gas at the TEG.

Eq. 5  m_exh = (1 + lambda) m_fuel            (lambda: air-fuel mass ratio)
Eq. 6  T_cly = k_exh.0 + k_exh.1 m_exh         (capped at the SI exhaust limit)
Eq. 7  T_out = T_wal + (T_in - T_wal) exp(-h A / (m c))   per segment
Eq. 8  m_wal c_wal dT_wal/dt = Q_i - Q_e
Eq. 9  Q_i: heat the gas gives the wall. Read as m c (T_in - T_out), the heat Eq. 7
       takes from the gas, so energy is conserved; it equals h A (T_in - T_wal) when
       hA/(m c) is small, which is Eq. 9 as printed.
Eq. 10 Q_e = A [h_cv (T_wal - T_amb) + h_cd (T_wal - T_eng) + F eps sigma (T_wal^4 - T_amb^4)]

A lit catalyst (substrate at or above catalyst.light_off_temp_k) converts most of the CO,
H2 and HC the engine leaves unburnt, and their heat of reaction enters its substrate: the
catalyst exotherm, (1 - eta_comb) m_fuel H_l times the conversion, which the paper's
exhaust model (Eq. 5-10, inert walls) leaves out.

The line is a chain of such segments (manifold, catalysts, pipes) ending at the TEG; the
scenario's position picks the chain. A pipe is one node, its wall. A catalyst is two
nodes (the substrate/shell split of catalyst thermal models: Koltsakis & Stamatelos 1997,
Prog. Energy Combust. Sci. 23, 1-39; Guzzella & Onder 2010): the gas exchanges
heat with the substrate only (Eq. 7 with the substrate as T_wal), the substrate with the
can (can, cones, heat shield) through the support mat, and the can with the surroundings
by Eq. 10. The node temperatures are the state: first the gas-side node of every segment
(pipe wall or substrate), then the can of every catalyst. The node ODEs are stepped
implicitly in the convective and conductive terms (stable at any step length; a
catalyst's two nodes are solved together) with radiation linearised about the previous
outer temperature, and the gas-side heat is computed from the same new temperatures, so
every segment's energy balance closes exactly. The equations are the compiled stages of
teg_ros.model.kernels_thermal (exhaust, exhaust_block and the stage functions they share).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from teg_ros.errors import InputError
from teg_ros.model import records
from teg_ros.model.params import ParameterSet

SEGMENT_FIELDS = ("length_m", "diameter_m", "wall_mass_kg", "substrate_mass_kg", "substrate_area_m2",
                  "outer_area_m2", "inner_area_m2", "runners", "engine_contact", "exposed_fraction")
# fields of a catalyst segment only (substrate_area_m2 > 0)
CATALYST_FIELDS = ("substrate_channel_diameter_m", "support_mat_area_m2")
# the per-segment arrays of ExhaustParams that the kernels read (seg[i].<name>)
SEGMENT_TABLE = ("diameter_m", "gas_node_heat_capacity_j_k", "can_heat_capacity_j_k", "mat_conductance_w_k",
                 "can_node", "substrate_area_m2", "substrate_channel_m", "outer_area_m2", "inner_area_m2",
                 "runners", "engine_contact")


@dataclass(frozen=True)
class ExhaustParams:
    position: str
    segment_names: tuple[str, ...]
    air_fuel_ratio: float
    h_still: float
    h_per_speed: float
    f_eps: float
    # per segment arrays (n_seg,)
    diameter_m: np.ndarray
    gas_node_heat_capacity_j_k: np.ndarray  # the node the gas meets: pipe wall, or substrate
    can_heat_capacity_j_k: np.ndarray       # a catalyst's can, cones and shield (0 for a pipe)
    mat_conductance_w_k: np.ndarray         # substrate -> can through the support mat (0 for a pipe)
    can_node: np.ndarray                    # state column of a catalyst's can node, -1 for a pipe
    substrate_area_m2: np.ndarray
    substrate_channel_m: np.ndarray
    outer_area_m2: np.ndarray
    inner_area_m2: np.ndarray
    runners: np.ndarray
    engine_contact: np.ndarray
    kernel: tuple = field(default=(), repr=False, compare=False)

    @classmethod
    def from_parameters(cls, p: ParameterSet, position: str | None = None) -> "ExhaustParams":
        position = position or str(p["teg.position"])
        key = f"exhaust.positions.{position}"
        if key not in p:
            known = [n.rsplit(".", 1)[-1] for n in p.names("exhaust.positions.")]
            raise InputError(f"parameter teg.position={position!r}", "is not a known TEG position",
                             f"use one of {', '.join(known)} or add it to config/exhaust.yaml")
        names = tuple(str(s) for s in p[key])
        seg = {f: [] for f in SEGMENT_FIELDS + CATALYST_FIELDS}
        for name in names:
            base = f"exhaust.segments.{name}."
            for f in SEGMENT_FIELDS:
                seg[f].append(p.float(base + f))
            catalyst = seg["substrate_area_m2"][-1] > 0.0
            for f in CATALYST_FIELDS:
                if catalyst and base + f not in p:
                    raise InputError(f"exhaust segment {name!r}", f"is a catalyst (substrate_area_m2 > 0) without {f}",
                                     f"add exhaust.segments.{name}.{f} to config/exhaust.yaml")
                # 1.0 keeps a pipe's unused channel diameter away from a division by 0
                seg[f].append(p.float(base + f) if catalyst else (1.0 if f == "substrate_channel_diameter_m" else 0.0))
            if catalyst and not seg["support_mat_area_m2"][-1] > 0.0:
                raise InputError(f"exhaust.segments.{name}.support_mat_area_m2", "must be > 0 for a catalyst",
                                 "give the substrate's lateral area, which the support mat covers")
        a = {f: np.asarray(v, dtype=float) for f, v in seg.items()}
        c_wall = p.float("exhaust.wall_specific_heat_j_kg_k")
        c_sub = p.float("exhaust.substrate_specific_heat_j_kg_k")
        catalyst = a["substrate_area_m2"] > 0.0
        # a catalyst's can node follows the gas-side nodes of all segments, in line order
        can_node = np.where(catalyst, len(names) + np.cumsum(catalyst) - 1, -1).astype(np.int64)
        return cls(
            position=position, segment_names=names,
            air_fuel_ratio=p.float("engine.air_fuel_ratio"),
            h_still=p.float("exhaust.outer_convection_still_w_m2_k"),
            h_per_speed=p.float("exhaust.outer_convection_per_speed_w_m2_k_per_m_s"),
            f_eps=p.float("exhaust.view_factor_emissivity"),
            diameter_m=a["diameter_m"],
            gas_node_heat_capacity_j_k=np.where(catalyst, a["substrate_mass_kg"] * c_sub, a["wall_mass_kg"] * c_wall),
            can_heat_capacity_j_k=np.where(catalyst, a["wall_mass_kg"] * c_wall, 0.0),
            # the mat lies between the brick's lateral surface and the can, shielded or not
            mat_conductance_w_k=p.float("exhaust.support_mat_conductance_w_m2_k") * a["support_mat_area_m2"],
            can_node=can_node,
            substrate_area_m2=a["substrate_area_m2"],
            substrate_channel_m=a["substrate_channel_diameter_m"],
            outer_area_m2=a["outer_area_m2"] * a["exposed_fraction"],  # heat shields cover the rest
            inner_area_m2=a["inner_area_m2"],
            runners=a["runners"],
            engine_contact=a["engine_contact"],
            kernel=records.pack(p, "exhaust"),
        )

    @property
    def n_segments(self) -> int:
        return len(self.segment_names)

    @property
    def n_nodes(self) -> int:
        """State size: a node per segment (pipe wall or substrate), plus a can per catalyst."""
        return self.n_segments + int(np.count_nonzero(self.can_node >= 0))

    @property
    def heat_capacity_j_k(self) -> np.ndarray:
        """(n_nodes,) heat capacity of every state node, in state order."""
        return np.concatenate([self.gas_node_heat_capacity_j_k, self.can_heat_capacity_j_k[self.can_node >= 0]])

    @functools.cached_property
    def kernel_pack(self) -> tuple:
        """(scalar record, per-variant table, segment table (n_seg,)) for teg_ros.model.kernels
        (teg_ros.model.records): the segment table's fields are this class's per-segment arrays."""
        return self.kernel + (records.table({n: getattr(self, n) for n in SEGMENT_TABLE}),)

    @functools.cached_property
    def step_pack(self) -> tuple:
        """kernel_pack with its scalar record as one row (records.row): the one-step kernels' form."""
        return (records.row(self.kernel_pack[0]),) + tuple(self.kernel_pack[1:])


@dataclass(frozen=True)
class ExhaustStep:
    mass_flow_kg_s: np.ndarray
    cylinder_out_temp_k: np.ndarray
    teg_inlet_temp_k: np.ndarray
    pipe_wall_temp_k: np.ndarray       # wall of the last segment, the one before the TEG
    wall_temps_k: np.ndarray           # new state (..., n_nodes): gas-side nodes, then the cans
    heat_to_walls_w: np.ndarray        # gas -> walls, all segments
    heat_to_surroundings_w: np.ndarray  # walls -> ambient and engine
    reaction_heat_w: np.ndarray        # released on the lit catalysts' substrates (kernels_thermal.reaction_heat)


def initial_wall_temps(e: ExhaustParams, temp_k, n_variants: int) -> np.ndarray:
    """(n_variants, n_nodes): every node of the line at temp_k."""
    return np.full((n_variants, e.n_nodes), 0.0) + np.asarray(temp_k, dtype=float).reshape(-1, 1)


def exhaust_step(e: ExhaustParams, wall_temps_k, fuel_rate_kg_s, vehicle_speed_m_s, engine_temp_k,
                 ambient_temp_k: float, dt_s: float) -> ExhaustStep:
    """Advance the exhaust line by one step of dt_s for every variant (the rows of
    wall_temps_k, or of the broadcast inputs): the compiled kernels_thermal.exhaust."""
    from teg_ros.model import kernels as KN
    es_row, ept, seg = e.step_pack
    walls = np.atleast_2d(np.asarray(wall_temps_k, dtype=float))
    if walls.shape[-1] != e.n_nodes:
        # the kernel indexes the nodes unchecked: a wrong state shape must not reach it
        raise InputError("exhaust state", f"has shape {walls.shape}, the line {e.n_nodes} nodes",
                         "start from exhaust.initial_wall_temps (a catalyst has two nodes: substrate and can)")
    (n,), (fuel, speed, t_eng, _) = KN.points(ept.shape[0], fuel_rate_kg_s, vehicle_speed_m_s, engine_temp_k,
                                              walls[:, 0])
    walls = KN.f64(walls if walls.shape == (n, e.n_nodes) else np.broadcast_to(walls, (n, e.n_nodes)))
    out, new = KN.exhaust_kernel(es_row, ept, seg, walls, fuel, speed, t_eng, float(ambient_temp_k), float(dt_s))
    return ExhaustStep(out[0], out[1], out[2], new[:, e.n_segments - 1].copy(), new, out[3], out[4], out[5])


def steady_outlet_temp_k(p: ParameterSet, segments: tuple[str, ...], fuel_rate_kg_s, vehicle_speed_m_s,
                         engine_temp_k: float, ambient_temp_k: float, steps: int = 400,
                         dt_s: float = 30.0) -> np.ndarray:
    """The gas leaving the first `segments` of the line at a steady operating point (every
    variant of `p`): exhaust_step on that chain alone, held at the point until its walls
    settle (the implicit step is stable at any dt; 400 x 30 s is hours against time
    constants of minutes). For the exhaust evidence: the gas entering the close-coupled
    catalyst, segments = ("manifold",) (docs/validation.md, "Exhaust")."""
    key = "exhaust.positions._steady_outlet"
    e = ExhaustParams.from_parameters(p.with_values({key: list(segments)}, strict=False), "_steady_outlet")
    n = max(np.size(fuel_rate_kg_s), e.kernel_pack[1].shape[0])
    walls = initial_wall_temps(e, engine_temp_k, n)
    for _ in range(steps):
        st = exhaust_step(e, walls, fuel_rate_kg_s, vehicle_speed_m_s, engine_temp_k, ambient_temp_k, dt_s)
        walls = st.wall_temps_k
    return st.teg_inlet_temp_k
