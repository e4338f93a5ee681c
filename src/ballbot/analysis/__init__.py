"""Analysis of models: linearisation (and, by other modules, controllability, modes)."""

from ballbot.analysis.linearize import LinearModel, finite_difference_jacobians, linearize

__all__ = ["LinearModel", "finite_difference_jacobians", "linearize"]
