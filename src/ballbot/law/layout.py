"""Named layouts: the records a law reads and writes, described once for every target.

A law (:mod:`ballbot.law.definition`) works on a few records: its parameters (gains, matrices,
flags: read only), its state (integrators: kept between samples), its work space (scratch of one
sample) and its signals (what it reports besides the command). A :class:`Layout` lists the fields
of one such record with their shape, type, unit and meaning. From it

* Python and numba get a named tuple of NumPy arrays (:meth:`Layout.make`): attribute access
  by name, compiled by numba as a static structure, the arrays shared and written in place;
* C gets a ``struct`` whose members carry the unit in a comment, and the parameters a ``const``
  initialiser (:mod:`ballbot.targets.c`).

State, work and signal fields are arrays (a scalar is shape ``(1,)``), because a named tuple's
arrays can be written in place where its scalars cannot; parameter fields may be scalars.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

DTYPES = ("real", "int")
"""Element types of a field: ``real`` (float64, or float in a C ``float`` build) and ``int``."""

ROLES = ("params", "state", "work", "signals")
"""What a record is to its law (see the module docstring)."""


@dataclass(frozen=True)
class Field:
    """One named member of a record.

    Parameters
    ----------
    name : str
        Identifier (also the C member's name).
    shape : tuple of int
        ``()`` for a scalar (parameters only), else the array's dimensions (each >= 0).
    unit : str
        SI unit of the entries, or a short phrase where entries differ (``"N m per unit of w"``).
    doc : str
        Meaning, one line.
    dtype : str
        ``"real"`` or ``"int"`` (:data:`DTYPES`).
    names : tuple of str
        Names of the entries of a one-dimensional field (signals: ``x5_yz``), or empty for
        ``name_1``, ``name_2``...
    units : tuple of str
        Units of the entries, where they differ (else empty: every entry has ``unit``).
    """

    name: str
    shape: tuple[int, ...]
    unit: str = ""
    doc: str = ""
    dtype: str = "real"
    names: tuple[str, ...] = ()
    units: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not self.name.isidentifier() or self.name.startswith("_"):
            raise ValueError(f"field name {self.name!r} must be an identifier without a leading _")
        if self.dtype not in DTYPES:
            raise ValueError(f"field {self.name}: dtype {self.dtype!r} not in {DTYPES}")
        shape = tuple(int(n) for n in self.shape)
        if any(n < 0 for n in shape):
            raise ValueError(f"field {self.name}: negative dimension in {shape}")
        object.__setattr__(self, "shape", shape)
        names = tuple(self.names)
        if names and (len(shape) != 1 or len(names) != shape[0]):
            raise ValueError(f"field {self.name}: {len(names)} entry names for shape {shape}")
        object.__setattr__(self, "names", names)
        units = tuple(self.units)
        if units and (len(shape) != 1 or len(units) != shape[0]):
            raise ValueError(f"field {self.name}: {len(units)} entry units for shape {shape}")
        object.__setattr__(self, "units", units)

    def entry_units(self) -> tuple[str, ...]:
        """A unit per entry (:attr:`units`, else :attr:`unit` for each)."""
        return self.units if self.units else (self.unit,) * self.size

    def entry_names(self) -> tuple[str, ...]:
        """A name per entry: :attr:`names`, else ``name`` (size 1) or ``name_1``, ..."""
        if self.names:
            return self.names
        if self.size == 1:
            return (self.name,)
        return tuple(f"{self.name}_{i + 1}" for i in range(self.size))

    @property
    def size(self) -> int:
        """Number of entries (1 for a scalar)."""
        return math.prod(self.shape)

    @property
    def numpy_dtype(self) -> type:
        """The NumPy element type in Python and numba."""
        return np.float64 if self.dtype == "real" else np.int64


class Layout:
    """The fields of one record of a law, in order.

    Parameters
    ----------
    name : str
        The record's type name (``LtiParams``); also the named tuple's class name.
    role : str
        One of :data:`ROLES`.
    fields : iterable of Field
    """

    def __init__(self, name: str, role: str, fields: Iterable[Field]) -> None:
        if role not in ROLES:
            raise ValueError(f"role {role!r} not in {ROLES}")
        self.name = name
        self.role = role
        self.fields: tuple[Field, ...] = tuple(fields)
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"{name}: duplicate field names in {names}")
        if role != "params":
            scalars = [f.name for f in self.fields if f.shape == ()]
            if scalars:
                raise ValueError(f"{name}: {role} fields must be arrays (shape (1,) for one "
                                 f"value), not scalars: {scalars}")
        # A named tuple needs at least one field for numba to type it; an empty record carries
        # a placeholder that no law reads.
        self._tuple = collections.namedtuple(name, names or ["unused"])  # type: ignore[misc]

    def __repr__(self) -> str:
        return f"Layout({self.name!r}, {self.role!r}, {[f.name for f in self.fields]})"

    def __iter__(self):
        return iter(self.fields)

    def field(self, name: str) -> Field:
        """A field by name."""
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(f"{self.name} has no field {name!r} (fields: "
                       f"{', '.join(f.name for f in self.fields)})")

    @property
    def tuple_type(self) -> type:
        """The named tuple class of this record."""
        return self._tuple

    def make(self, values: Mapping[str, Any] | None = None, **kw: Any) -> Any:
        """A record: the named tuple with every field as a fresh array of its shape and type.

        Parameters
        ----------
        values, **kw : mapping
            Field values (missing array fields are zeros). A scalar parameter is stored as a
            Python ``float`` or ``int``.

        Raises
        ------
        ValueError
            For an unknown field, a value of the wrong shape, or a missing scalar parameter.
        """
        given = dict(values or {}, **kw)
        unknown = set(given) - {f.name for f in self.fields}
        if unknown:
            raise ValueError(f"{self.name}: unknown fields {sorted(unknown)}")
        out = []
        for f in self.fields:
            if f.shape == ():
                if f.name not in given:
                    raise ValueError(f"{self.name}.{f.name}: a value is required")
                v = given[f.name]
                out.append(float(v) if f.dtype == "real" else int(v))
                continue
            arr = np.zeros(f.shape, dtype=f.numpy_dtype)
            if f.name in given:
                v = np.asarray(given[f.name], dtype=f.numpy_dtype)
                if v.shape != f.shape:
                    raise ValueError(f"{self.name}.{f.name}: shape {v.shape}, expected {f.shape}")
                arr[...] = v
            out.append(arr)
        if not self.fields:
            out.append(np.zeros(1))
        return self._tuple(*out)

    def stack(self, records: Sequence[Any]) -> Any:
        """One record of all runs: each field's row ``k`` is ``records[k]``'s value.

        What the compiled loop holds (:mod:`ballbot.targets.numba_source`): a scalar parameter
        becomes a one-dimensional array over the runs, an array field gains a leading axis.
        """
        if not records:
            raise ValueError(f"{self.name}: no records to stack")
        out = []
        for f in self.fields:
            out.append(np.ascontiguousarray(
                np.stack([np.asarray(getattr(r, f.name), dtype=f.numpy_dtype)
                          for r in records])))
        if not self.fields:
            out.append(np.zeros((len(records), 1)))
        return self._tuple(*out)

    def rows(self, n: int) -> Any:
        """``n`` zeroed rows of this record (the compiled loop's state, work and signals)."""
        out = [np.zeros((n, *f.shape), dtype=f.numpy_dtype) for f in self.fields]
        if not self.fields:
            out.append(np.zeros((n, 1)))
        return self._tuple(*out)

    def as_dict(self, record: Any) -> dict[str, Any]:
        """The fields of a record as a plain dict (arrays copied)."""
        return {f.name: (np.array(getattr(record, f.name)) if f.shape else
                         getattr(record, f.name)) for f in self.fields}

    def describe(self) -> list[dict[str, Any]]:
        """JSON-ready list of the fields."""
        return [{"name": f.name, "shape": list(f.shape), "dtype": f.dtype, "unit": f.unit,
                 "doc": f.doc} for f in self.fields]
