"""State estimators: from the raw sensors of :mod:`ballbot.imu` to the 10-state.

Each estimator is one law in the law subset (:mod:`ballbot.estimators.laws`), run once per IMU
sample; its definition, tuning and runner are in :mod:`ballbot.estimators.definition`, its
scenario-file section in :mod:`ballbot.estimators.spec`. See ``docs/estimation.md``.
"""

from ballbot.estimators.definition import (
    ESTIMATOR_KINDS,
    EstimatorSpec,
    LawEstimator,
    estimator_definition,
    estimator_law,
)

__all__ = ["ESTIMATOR_KINDS", "EstimatorSpec", "LawEstimator", "estimator_definition",
           "estimator_law"]
