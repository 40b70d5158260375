"""Typed sections of summary.json and compare.json: one key, one meaning.

Every reported quantity is computed in one place (``metrics``) and lands in one
field of one of these dataclasses; ``to_dict`` gives the JSON form. The schema
names carry a version: version 2 added the end-stop times, the contact-based
lift-off as the only lift-off figure, and compare.json's ``checks``.

Schema 2, what changed from 1 (keys are added, none renamed):
- ``constraints``: ``strut_stop_s``, ``arm_stop_s`` (time at an end stop of the strut
  stroke / the lower-arm travel [s], null where a model cannot tell), ``end_stop_ok``,
  ``rattle_space_ok`` (rms <= y2_max/3 and peak <= y2_max), ``liftoff_force_n`` (the
  force at or below which the tyre counts as lifted off). ``tyre_liftoff_s`` is the
  only lift-off figure: from the contact force on the rig, from the tyre force on the
  linear model; ``diagnostics`` no longer carries lift-off or end-stop keys.
- ``road``: ``applied_peak_m`` (the peak height at the tyre of the road actually
  applied), ``profile`` (``eq_3_69`` or ``cam_geometry``) and, for the cam, ``cam``
  (its geometry, peak speed, eq. 3.69's peak, what the recording draws); the asked
  fields stay (``bump_height_m`` is gone: ``applied_peak_m`` replaces it).
- ``recording``, ``recording_sha256``: the recording's file name and digest (null
  without one); the summary is committed after it.
- ``vehicle_overrides`` (the ``vehicle.*`` fields applied, ``geometry`` among them
  when one is set; null if none), ``k_eq_form``
  (null where no model used it: a passive rig run), ``friction`` (what the rig applied,
  null when frictionless), ``vehicle_file`` (name, path, SHA-256; only when the
  configuration is a file).
- ``controller_settings`` lists only the fields the design applied; ``link`` adds
  ``time_at_range_clamp_s`` (the commanded angle held at the range's ends).
- ``sensors`` (the controller's sensors as run: ``name`` ideal / realistic / custom,
  ``delay_samples``, ``accelerometer`` {noise_density_m_s2_per_sqrt_hz, bias_m_s2,
  bandwidth_hz, filter_order}, ``travel`` {noise_std_m, range_m, adc_bits, step_m},
  ``link_angle`` {encoder_bits, noise_std_rad, step_rad}, ``read_by``: ``estimator`` or
  null when the controller got the exact state; null for a passive run);
  ``controller_settings.state`` (measured / estimated) and, estimated,
  ``controller_settings.estimator``; ``estimator`` (:class:`EstimatorReport`, null
  unless estimated).
- ``link`` adds the actuator's own figures (``hardware.actuator_figures``):
  ``tracking_error_rms_rad``/``tracking_error_peak_rad`` (the SAVGS block's commanded
  link angle alpha minus the angle the actuator reached, per control step [rad]),
  ``time_in_deadband_s`` (the hobby servo's motor off [s]), ``backlash_reversals``
  (flank changes in the gear play) and ``time_in_play_s`` (on neither flank [s]), both
  hobby servo with backlash; ``time_at_supply_limit_s`` (DC motor at its 12 V [s]);
  each null for an actuator that has no such part; ``actuator_parameters`` (the
  actuator's parameters as run, SI units in the keys).
- ``controller_settings.actuator``: ``servo`` is now ``servo_ideal``;
  ``controller_settings.servo`` holds the ``controller.servo`` fields the actuator
  used (``mg996r``: all; ``servo_ideal``: ``supply``; null for the others);
  ``controller_settings.dc_encoder_counts_per_rev`` only for ``dc_*``.
- compare.json: ``checks`` (one entry per verdict check: ``name``, ``passive``,
  ``active``, ``limit``, ``unit``, ``rule``, ``passed``), ``command_speed_cap_s``;
  ``configuration`` is the vehicle's name, as in the summaries.

Added within schema 2 (standard measures, issue 11; keys added, none renamed):
- ``rms.body_acc_wk``: the ISO 2631-1 Wk-weighted body acceleration a_w [m/s^2], the
  weighting applied unscaled (``results/comfort.py``); ``rms.dynamic_tyre_load``:
  rms of (F_t - F_static) / F_static [-].
- ``comfort`` (:class:`Comfort`): ``vdv`` [m/s^1.75], ``mtvv`` [m/s^2] (1 s running
  rms), their ratios to a_w and ``basic_method_ok`` (ISO 2631-1 6.3.3).
- ``tyre_load`` (:class:`TyreLoad`): ``static_force_n``, ``dynamic_load_peak``,
  ``liftoff_share``.
- ``road`` of an ``iso8608`` road: ``class``, ``speed_m_s``, ``length_scale`` as asked,
  and ``gd_n0_m3``, ``band_cycles_per_m``, ``components``, ``length_m`` as applied.
- ``road`` of a ``profile`` road (a CSV file): ``file`` (the file's name), ``sha256``
  (of its bytes), ``samples``, ``over`` (distance or time), ``interpolation``
  (linear), ``start_offset_m`` (the first sample's height, taken off), ``span_s``
  (the time the profile lasts when driven) and ``applied_peak_m``.
- ``rms.body_acc_wk_scaled``: a_w with Wk frequency-scaled for the mini rig read as a
  full-size car at length scale lambda (Froude: the rig's f weighted at f sqrt(lambda),
  ``comfort.FrequencyScaling``); only when the scenario states lambda
  (``road.length_scale`` set on a scaled road, or ``comfort.length_scale``), else
  absent (null). ``comfort.scaled_weighting`` (:class:`ScaledWeighting`) states the
  scaling used; compare.json's ``improvement_pct`` adds ``body_acc_wk_scaled`` (None
  without it) and the printed table the row ``acc_wk_scl``.
- compare.json's ``improvement_pct``: ``body_acc_wk``, ``dynamic_tyre_load``, ``vdv``,
  ``mtvv`` (None where a summary lacks them); the printed table's rows ``acc_wk``,
  ``vdv``, ``mtvv``, ``tyre_load``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

SUMMARY_SCHEMA = "savgs-rig.summary/2"
# Added within schema 2 (MPC, issue 10): ``mpc`` (:class:`MpcReport`, null unless the
# controller is ``mpc`` or ``mpc_preview``).
COMPARE_SCHEMA = "savgs-rig.compare/2"


@dataclass(frozen=True)
class Rms:
    """rms of each performance signal over the whole run [SI unit of the signal]."""

    body_acc: float        # sprung-mass acceleration [m/s^2]
    susp_defl: float       # body-to-wheel travel z_s - z_u (rattle space) [m]
    strut_defl: float      # equivalent spring deflection x1 = z_a - z_u [m]
    tyre_defl: float       # tyre deflection z_u - z_r [m]
    control_u: float | None  # achieved equivalent actuator speed u [m/s]; None if passive
    # ISO 2631-1 Wk-weighted body acceleration a_w [m/s^2], unscaled (``comfort``);
    # None when the samples are not uniform.
    body_acc_wk: float | None = None
    # (F_t - F_static) / F_static of the tyre-road force [-]; None when the model does
    # not state its static tyre load.
    dynamic_tyre_load: float | None = None
    # a_w with Wk frequency-scaled (Froude, length scale lambda: the rig's f weighted
    # at f sqrt(lambda)) [m/s^2]; None unless the scenario states lambda.
    body_acc_wk_scaled: float | None = None


@dataclass(frozen=True)
class ScaledWeighting:
    """The frequency scaling behind ``rms.body_acc_wk_scaled`` (``comfort.FrequencyScaling``).

    ``key``: the summary key it applies to; ``length_scale``: lambda [-];
    ``frequency_factor``: sqrt(lambda) [-] (a rig frequency f is weighted at
    f sqrt(lambda)); ``source``: the scenario field lambda came from; ``law``: the
    scaling law in words.
    """

    key: str
    length_scale: float
    frequency_factor: float
    source: str
    law: str


@dataclass(frozen=True)
class Comfort:
    """ISO 2631-1:1997 measures of the body acceleration (``results/comfort.py``).

    ``weighting``: the frequency weighting applied to the acceleration (Wk, vertical);
    ``frequency_scaling``: None (the mini rig's signal weighted as it is: a_w, VDV
    and MTVV here are unscaled); ``scaled_weighting``: the scaling of
    ``rms.body_acc_wk_scaled`` (:class:`ScaledWeighting`), None without one.
    ``vdv``: vibration dose value (integral a_w^4 dt)^(1/4) [m/s^1.75] (eq. 5);
    ``mtvv``: maximum transient vibration value, the largest running rms over
    ``mtvv_window_s`` [m/s^2] (eq. 3-4). ``mtvv_ratio`` = MTVV / a_w and
    ``vdv_ratio`` = VDV / (a_w T^(1/4)) [-]; ``basic_method_ok``: both within the
    standard's 1.5 and 1.75 (section 6.3.3), i.e. a_w alone describes the run; a bump
    run exceeds them (None when a_w is zero).
    """

    weighting: str
    frequency_scaling: float | None
    vdv: float
    mtvv: float
    mtvv_window_s: float
    mtvv_ratio: float | None
    vdv_ratio: float | None
    basic_method_ok: bool | None
    scaled_weighting: ScaledWeighting | None = None


@dataclass(frozen=True)
class TyreLoad:
    """The tyre-road force over the run (SPEC section 8).

    ``static_force_n``: the static tyre load F_static the model states [N] (the linear
    model (m_s + m_u) g; the rig the contact force at its equilibrium, contact body
    included); ``dynamic_load_peak``: max |F_t - F_static| / F_static [-] (its rms is
    ``rms.dynamic_tyre_load``); ``liftoff_share``: ``constraints.tyre_liftoff_s`` over
    the run's length [-].
    """

    static_force_n: float | None
    dynamic_load_peak: float | None
    liftoff_share: float


@dataclass(frozen=True)
class Peaks:
    """Largest absolute value of each signal over the run [SI unit of the signal]."""

    body_acc: float
    susp_defl: float
    strut_defl: float
    tyre_defl: float


@dataclass(frozen=True)
class Constraints:
    """The hardware's constraints over one run (SPEC section 5 and 2).

    ``*_ok``: the 99.7 % rule rms <= y_max/3 the thesis states; ``*_ok_thesis``:
    rms <= y_max (its plotted limits); ``*_peak_ok``: the peak within y_max.
    ``rattle_space_ok``: both the 99.7 % rule and the peak rule for ``susp_defl``.
    ``tyre_liftoff_s``: time with the tyre-road force at or below ``liftoff_force_n``
    (contact force on the rig; on the linear model the tyre force, whose rms values are
    not physical while it is > 0). ``strut_stop_s``/``arm_stop_s``: time at an end stop
    of the strut's stroke / the lower arm's travel, None where the model cannot tell.
    """

    susp_defl_max_m: float
    tyre_defl_max_m: float
    susp_defl_ok: bool
    tyre_defl_ok: bool
    susp_defl_ok_thesis: bool
    tyre_defl_ok_thesis: bool
    susp_defl_peak_m: float
    tyre_defl_peak_m: float
    susp_defl_peak_ok: bool
    tyre_defl_peak_ok: bool
    rattle_space_ok: bool
    liftoff_force_n: float
    tyre_liftoff_s: float
    tyre_contact_ok: bool
    strut_stop_s: float | None
    arm_stop_s: float | None
    end_stop_ok: bool | None


@dataclass(frozen=True)
class EstimatorReport:
    """The Kalman estimator against the true state, per state x1, x2, dz_s, dz_u.

    ``error_rms``: rms of (estimate - true state) over the run's control steps (the
    rig's true state from its exact measurements) [m, m, m/s, m/s]; ``signal_rms``:
    rms of the true state there; ``predicted_std``: the steady-state filter's
    predicted error std (DARE, the delay's prediction included);
    ``measurement_std``: the std the filter assumed for x1 [m] and the body
    acceleration [m/s^2]; ``bias_estimate_m_s2``: the accelerometer bias estimate at
    the end (null without a bias state) and ``bias_predicted_std_m_s2``.
    """

    state_names: list[str]
    error_rms: list[float]
    signal_rms: list[float]
    predicted_std: list[float]
    measurement_std: list[float]
    bias_estimate_m_s2: float | None
    bias_predicted_std_m_s2: float | None


@dataclass(frozen=True)
class MpcReport:
    """The MPC's calls, fallbacks and solve times over a run (``control.mpc_link``).

    ``fallbacks``: count per reason (``"<cause>: LQR"``, ``"<cause>: previous plan
    shifted"`` or ``"<cause>: LQR clipped"``, in the order ``control.mpc`` tries them;
    cause the solver's status, ``residual above tolerance`` or ``overrun``);
    ``fallback_share``: fallbacks / calls; the run fails past
    ``max_fallback_share``. ``overruns``: solves whose time (``solve_s_*``: the
    process's CPU time) exceeded ``call_period_s`` (a frame for the hobby servo, the QP
    step otherwise), applied or not by ``on_overrun``; ``wall_s_*``: OSQP's wall time
    on this shared machine [s]. ``soft_bound_active_calls``: calls whose plan used a
    soft bound's slack. ``speed_clipped_steps``: control steps whose mapped link speed
    was clipped to the no-load speed, ``speed_clip_max_excess_rad_s`` the most the clip
    removed [rad/s]; ``gamma_row_updates``: calls that re-set the QP's torque-speed and
    torque rows at Gamma(alpha) along the plan; ``time_actuator_speed_limited_s``: time the
    actuator clipped its speed itself [s].
    """

    model: str
    horizon_steps: int
    step_s: float
    call_period_s: float
    preview_steps: int
    calls: int
    fallbacks: dict
    fallback_share: float
    max_fallback_share: float
    on_overrun: str
    overruns: int
    soft_bound_active_calls: int
    speed_clipped_steps: int
    speed_clip_max_excess_rad_s: float
    gamma_row_updates: int
    time_actuator_speed_limited_s: float
    solve_s_mean: float | None
    solve_s_median: float | None
    solve_s_p95: float | None
    solve_s_p99: float | None
    solve_s_max: float | None
    wall_s_median: float | None
    wall_s_p99: float | None
    wall_s_max: float | None
    gamma: str


def mpc_report(d: dict | None) -> MpcReport | None:
    """The typed report from the drive's MPC diagnostics (None: no MPC)."""
    if d is None:
        return None
    return MpcReport(**{k: d[k] for k in MpcReport.__dataclass_fields__})


@dataclass(frozen=True)
class Check:
    """One check of a passive-vs-active verdict.

    ``passive``/``active``: the value each run reached (None where it has none);
    ``limit``: the bound the active value is held to; ``rule``: the rule in words.
    """

    name: str
    passive: float | None
    active: float | None
    limit: float | None
    unit: str
    rule: str
    passed: bool


def to_dict(obj) -> dict:
    """JSON form of one of the dataclasses above."""
    return asdict(obj)
