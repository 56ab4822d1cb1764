"""The kernels' parameter records, derived from teg_ros.model.declarations.

A sub-model's compiled functions read its parameters as named fields of two numpy
structured values (numba records): a scalar record, and a per-variant table of shape (k,)
(k = 1 when every per-variant value is a scalar, else the number of variants), ``vp =
table[v]``. The fields are the declared parameters of the record (declarations.
record_fields: vehicle.mass_kg is ``vehicle_mass_kg``) and the quantities the sub-model
derives from them (its ``derived`` fields, named where they are computed). A parameter
added to a YAML file and declared in declarations.py is therefore a field of its
sub-model's record without further code; the kernels read it by name.
"""

from __future__ import annotations

import functools
from typing import Any, Mapping

import numpy as np

from teg_ros.model import declarations as D


@functools.lru_cache(maxsize=None)
def _dtype(names: tuple[str, ...]) -> np.dtype:
    return np.dtype([(n, np.float64) for n in names])


def record(values: Mapping[str, Any]) -> np.record:
    """A record of float64 fields from a name -> value mapping (rec.name in Python and in
    compiled code)."""
    dtype = _dtype(tuple(values))
    return np.array([tuple(float(v) for v in values.values())], dtype).view(np.recarray)[0]


def row(rec: np.record) -> np.ndarray:
    """A scalar record as a one-row structured array, the form every kernel of one step
    takes (teg_ros.model.kernels): numba types a record argument in ~4.5 us per call, a
    one-row array in ~0.5 us (a node calls one or two kernels per step)."""
    return np.array([rec.item()], dtype=_dtype(rec.dtype.names))


def table(values: Mapping[str, Any]) -> np.ndarray:
    """A (k,) structured array of float64 fields from name -> scalar or (k,) values; k = 1
    when all are scalars."""
    dtype = _dtype(tuple(values))
    arrs = [np.asarray(v, dtype=np.float64) for v in values.values()]
    if all(a.ndim == 0 for a in arrs):
        return np.array([tuple(float(a) for a in arrs)], dtype)
    for n, a in zip(values, arrs):
        if a.ndim > 1:
            raise ValueError(f"per-variant parameter {n} must be a scalar or a 1-d array, got shape {a.shape}")
    (k,) = np.broadcast_shapes(*(a.shape for a in arrs))
    out = np.empty(k, dtype)
    for n, a in zip(values, arrs):
        out[n] = a
    return out


_record_fields = functools.lru_cache(maxsize=None)(D.record_fields)


def pack(p, name: str, derived: Mapping[str, Any] | None = None,
         derived_vary: Mapping[str, Any] | None = None) -> tuple[np.record, np.ndarray]:
    """(scalar record, per-variant table) of kernel record `name` from the parameter set
    p: its declared fields, then the sub-model's derived ones."""
    scalars, vary = _record_fields(name)
    sc = {D.field_name(d.key): float(D.field_value(d, p[d.key])) for d in scalars}
    pv = {D.field_name(d.key): D.field_value(d, p[d.key]) for d in vary}
    sc.update(derived or {})
    pv.update(derived_vary or {})
    if not pv:
        pv = {"none": 0.0}
    return record(sc), table(pv)


def with_values(t: np.ndarray, **values) -> np.ndarray:
    """A copy of per-variant table t with fields replaced (broadcast to a common k)."""
    fields = {n: t[n] if t.shape[0] > 1 else t[n][0] for n in t.dtype.names}
    fields.update(values)
    return table(fields)


def rows(t: np.ndarray, a: int, b: int) -> np.ndarray:
    """Variants a:b of a per-variant table (the table itself when k = 1)."""
    return t if t.shape[0] == 1 else np.ascontiguousarray(t[a:b])
