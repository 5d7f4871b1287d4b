"""Estimation (science §7), by job: least squares and its statistics (:mod:`sysid.ols`), the
pitching-moment fit (:mod:`sysid.moment_fit`), actuator time constants
(:mod:`sysid.actuator_fit`) and stepwise regression (:mod:`sysid.stepwise`). Their names are
re-exported here; the export of an identified model is :mod:`sysid.export`.
"""

from sysid.actuator_fit import TAU_RANGE_S, ActuatorFit, fit_actuators
from sysid.moment_fit import (
    COEFFS,
    STRUCTURES,
    MomentFit,
    fit_moment,
    moment_regressors,
    regressors,
    thrust_regressors,
)
from sysid.ols import (
    OLSResult,
    autocorrelation,
    effective_size,
    fit_metrics,
    hac_covariance,
    newey_west_bandwidth,
    newey_west_lags,
    ols,
    segment_groups,
)
from sysid.stepwise import (
    STEPWISE_VARIABLES,
    StepwiseResult,
    candidate_pool,
    pool_size,
    stepwise,
    stepwise_moment,
)

__all__ = ["ActuatorFit", "COEFFS", "MomentFit", "OLSResult", "STEPWISE_VARIABLES", "STRUCTURES",
           "StepwiseResult", "TAU_RANGE_S", "autocorrelation", "candidate_pool",
           "effective_size", "fit_actuators", "fit_metrics", "fit_moment", "hac_covariance",
           "moment_regressors", "newey_west_bandwidth", "newey_west_lags", "ols", "pool_size",
           "regressors", "segment_groups", "stepwise", "stepwise_moment", "thrust_regressors"]
