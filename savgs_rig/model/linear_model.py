"""The linear quarter car's public names in one namespace (a thin re-export).

The maths lives in, by concern:

- :mod:`savgs_rig.model.plant` -- the energy-equivalent plant (eq. 3.45-3.46) and
  its design checks (controllability, observability, Lyapunov matrix);
- :mod:`savgs_rig.model.savgs_filter` -- the SAVGS low pass and its damping ratio;
- :mod:`savgs_rig.model.closed_loops` -- passive, ideal, filtered and filter-aware
  loops (``LoopSystem``);
- :mod:`savgs_rig.model.loop_statistics` -- exact stationary white-noise statistics;
- :mod:`savgs_rig.model.sampled_loops` -- sampled-noise statistics, finite runs and
  exact LTI simulation;
- :mod:`savgs_rig.model.lti` -- the one zero/first-order-hold discretisation.

This module only re-exports them, because the sweep study and six test modules
address the linear model as one namespace (``linear_model.augmented_loop``, ...);
new code imports from the module that holds the name.
"""

from savgs_rig.errors import LinearModelError
from savgs_rig.model.closed_loops import (
    FILTER_STATE_NAMES,
    OUTPUT_NAMES,
    LoopSystem,
    augmented_loop,
    filter_aware_loop,
    filtered_plant,
    ideal_loop,
    passive_loop,
)
from savgs_rig.model.loop_statistics import (
    RMS_KEYS,
    core_map,
    drift_gain,
    exact_rms,
    exact_variances,
    is_stable,
    link_drift_gain,
    loop_poles,
    normalised_rms,
    stationary_covariance,
)
from savgs_rig.model.plant import (
    LinearModel,
    build_linear_model,
    controllability_determinant,
    controllability_matrix,
    lyapunov_eigenvalues,
    lyapunov_matrix,
    observability_rank,
    plant_matrices,
)
from savgs_rig.model.sampled_loops import (
    LtiRun,
    discrete_stationary_variances,
    discretise,
    expected_mean_square_finite,
    mean_square_sampling_std,
    simulate_lti,
)
from savgs_rig.model.savgs_filter import DEFAULT_ZETA

__all__ = [
    "DEFAULT_ZETA", "FILTER_STATE_NAMES", "OUTPUT_NAMES", "RMS_KEYS", "LinearModel",
    "LinearModelError", "LoopSystem", "LtiRun", "augmented_loop", "build_linear_model",
    "controllability_determinant", "controllability_matrix", "core_map",
    "discrete_stationary_variances", "discretise", "drift_gain", "exact_rms",
    "exact_variances", "expected_mean_square_finite", "filter_aware_loop", "filtered_plant",
    "ideal_loop", "is_stable", "link_drift_gain", "loop_poles", "lyapunov_eigenvalues",
    "lyapunov_matrix", "mean_square_sampling_std", "normalised_rms", "observability_rank",
    "passive_loop", "plant_matrices", "simulate_lti", "stationary_covariance",
]
