"""Copies of the first entries of a 1-d field to and from numpy (the list's fields hold the
capacity, often many times the list: a whole copy would move it all)."""

# No "from __future__ import annotations": Taichi reads ti.template() annotations as objects.

import numpy as np
import taichi as ti


@ti.kernel
def _read_rows(field: ti.template(), m: ti.i32, out: ti.types.ndarray()):
    for k in range(m):
        for c in ti.static(range(field.n)):
            out[k, c] = field[k][c]


@ti.kernel
def _write_rows(field: ti.template(), m: ti.i32, rows: ti.types.ndarray()):
    for k in range(m):
        for c in ti.static(range(field.n)):
            field[k][c] = rows[k, c]


@ti.kernel
def _read_values(field: ti.template(), m: ti.i32, out: ti.types.ndarray()):
    for k in range(m):
        out[k] = field[k]


def read_prefix(field: ti.Field, m: int) -> np.ndarray:
    """The first ``m`` entries of a 1-d field: (m,), or (m, n) for a vector field."""
    vector = isinstance(field, ti.MatrixField)
    dtype = np.float64 if field.dtype == ti.f64 else np.int32
    out = np.zeros((m, field.n) if vector else (m,), dtype=dtype)
    if m:
        (_read_rows if vector else _read_values)(field, m, out)
    return out


def write_prefix(field: ti.Field, rows: np.ndarray) -> None:
    """Set the first ``len(rows)`` entries of a 1-d vector field to ``rows`` (m, n)."""
    if len(rows):
        _write_rows(field, len(rows), np.ascontiguousarray(rows, dtype=np.float64))
