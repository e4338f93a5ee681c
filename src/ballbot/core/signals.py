"""A named signal: name, unit and meaning (the states, inputs and outputs of every model)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Signal:
    """A named signal with its unit and meaning."""

    name: str
    unit: str
    description: str
