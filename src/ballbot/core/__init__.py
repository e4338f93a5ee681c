"""The types below every layer: signals and linear models (no dependency on the rest)."""
