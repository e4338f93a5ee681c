"""Annotations of law functions: what each argument is, for the printers.

A law's functions are annotated with these names (:mod:`ballbot.law.definition`). In Python
they are only aliases; the C printer (:mod:`ballbot.targets.c`) reads them to type the
arguments: ``Vector`` is a one-dimensional real array passed by pointer, ``IntVector`` the same
of integers, and the record and signal names are the roles of the entry functions' arguments.
"""

from __future__ import annotations

from typing import Any

import numpy as np

Vector = np.ndarray
"""A one-dimensional real array (C: ``real *``)."""

IntVector = np.ndarray
"""A one-dimensional integer array (C: ``long *``)."""

Params = Any
"""The law's parameter record (read only)."""

State = Any
"""The law's state record (kept between samples)."""

Work = Any
"""The law's work record (scratch; written before it is read within a sample)."""

Signals = Any
"""The law's signal record (what it reports besides the command)."""

Measurement = np.ndarray
"""The measurement vector, shape (n_y,) (C: the measurement struct, as an array)."""

Reference = np.ndarray
"""The reference vector, shape (n_r,) (C: the reference struct, as an array)."""

Command = np.ndarray
"""The command vector the law writes, shape (n_u,) (C: the command struct's array)."""

ARRAY_TYPES = {"Vector": "real", "IntVector": "int"}
SCALAR_TYPES = {"float": "real", "int": "int", "bool": "int"}
RECORD_TYPES = {"Params": "params", "State": "state", "Work": "work", "Signals": "signals"}
VECTOR_ROLES = {"Measurement": "y", "Reference": "r", "Command": "u"}
