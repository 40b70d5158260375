"""The time series every simulation (linear or multibody) returns.

One plain container so that metrics, summaries and recordings do not care which
model produced the run. Deflections are measured from static equilibrium.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

import numpy as np


@dataclass
class BodyPoses:
    """World poses of one rig body over the trace's sample times.

    Attributes
    ----------
    pos : ndarray, shape (n, 3)
        Body frame origin [m].
    quat : ndarray, shape (n, 4)
        Orientation, MuJoCo order (w, x, y, z).
    mesh : str or None
        Mesh file in ``meshes/`` (repository-relative) to draw the body with.
    t : ndarray or None
        Sample times of the poses [s] when they are decimated from the trace's.
    """

    pos: np.ndarray
    quat: np.ndarray
    mesh: str | None = None
    t: np.ndarray | None = None


@dataclass(frozen=True)
class ServoLimits:
    """Limits of the cam's servo: stall torque [N m], no-load speed [rad/s], source."""

    stall_torque_nm: float
    no_load_speed_rad_s: float
    source: str


@dataclass(frozen=True)
class CamCheck:
    """The cam's road against eq. 3.69 and its servo's speed and torque (cam runs).

    Attributes
    ----------
    cam_eccentricity_m, cam_radius_m, tyre_radius_m : float
        The cam built [m].
    cam_drawing : str
        What the recording draws the cam with.
    cam_road_vs_profile_max_diff_m : float
        Road applied against the cam's exact profile at the commanded angle [m].
    cam_road_peak_m, formula_road_peak_m : float
        Peak of the road applied and of the formula [m].
    cam_road_peak_error_rel, cam_road_rms_diff_rel_peak : float
        Peak error and rms difference to the formula, relative to the peak (NaN
        when the run ends before the bump).
    cam_road_max_diff_m : float
        Largest difference to the formula [m].
    cam_peak_speed_rad_s [rad/s], cam_peak_torque_nm [N m] : float
        The cam servo's peaks.
    cam_servo_within_limits : bool
        The torque within the servo's speed-torque line throughout.
    cam_servo_limits : ServoLimits
    """

    cam_eccentricity_m: float
    cam_radius_m: float
    tyre_radius_m: float
    cam_drawing: str
    cam_road_vs_profile_max_diff_m: float
    cam_road_peak_m: float
    formula_road_peak_m: float
    cam_road_peak_error_rel: float
    cam_road_rms_diff_rel_peak: float
    cam_road_max_diff_m: float
    cam_peak_speed_rad_s: float
    cam_peak_torque_nm: float
    cam_servo_within_limits: bool
    cam_servo_limits: ServoLimits


@dataclass(frozen=True)
class RigDiagnostics:
    """What the multibody rig reports about one run (``notes/validation-multibody.md``).

    :meth:`summary` gives them as summary.json's ``diagnostics`` keys (the field names,
    the cam check's flattened in).

    Attributes
    ----------
    max_loop_residual_m : float
        Largest wishbone loop gap [m].
    max_contact_penetration_change_m : float
        Largest change of the tyre contact's penetration [m].
    dHz_dIz : float
        Contact patch's height change per wheel travel (NaN if the wheel hardly moved).
    track_change_m : float
        Range of the wheel centre's lateral position [m].
    static_tyre_spring_force_n, static_contact_force_n : float
        Tyre spring-damper force and contact force at the first sample [N].
    model, exciter : str
        "multibody"; "post" or "cam".
    timestep_s, sample_dt_s : float
        Physics step and sampling period [s].
    steps : int
        Physics steps of the run.
    wall_s, wall_per_step_s : float
        Wall time of the stepping loop, and per step [s].
    realtime_factor : float
        Simulated over wall time of the loop.
    mujoco_warnings : dict of int
        Count of each MuJoCo warning type.
    build_s, compile_s, statics_s, equilibrium_s : float
        Wall times of the rig's build, compile, statics and settling [s].
    equilibrium_lower_arm_angle_rad, equilibrium_lower_arm_angle_deg : float
        alpha_LA at rest [rad, deg].
    equilibrium_lower_arm_angle_minimal_link_deg : float
        alpha_LA at rest with the link at its minimal state [deg].
    equilibrium_residual_qvel : float
        Largest joint speed left after settling [m/s or rad/s].
    strut_free_length_m [m], strut_static_force_n, strut_extra_force_n [N] : float
        The statics' strut free length and forces.
    link_static_torque_nm : float
        Torque holding the link at rest [N m].
    link_control : str
        "kinematic" (a controller drives it) or "locked".
    link_torque_source : str or None
        How the link torque is measured (None when locked).
    link_clipped_samples : int
        Controller commands put back into the link hinge's range.
    meshes_match_configuration : bool
        The shipped meshes draw this configuration.
    cam : CamCheck or None
        The cam's checks (cam runs).
    mujoco_warning_summary : str
        One line of MuJoCo's warnings ('' if none).
    """

    max_loop_residual_m: float
    max_contact_penetration_change_m: float
    dHz_dIz: float
    track_change_m: float
    static_tyre_spring_force_n: float
    static_contact_force_n: float
    model: str
    exciter: str
    timestep_s: float
    sample_dt_s: float
    steps: int
    wall_s: float
    wall_per_step_s: float
    realtime_factor: float
    mujoco_warnings: dict[str, int]
    build_s: float
    compile_s: float
    statics_s: float
    equilibrium_s: float
    equilibrium_lower_arm_angle_rad: float
    equilibrium_lower_arm_angle_deg: float
    equilibrium_lower_arm_angle_minimal_link_deg: float
    equilibrium_residual_qvel: float
    strut_free_length_m: float
    strut_static_force_n: float
    strut_extra_force_n: float
    link_static_torque_nm: float
    link_control: str
    link_torque_source: str | None
    link_clipped_samples: int
    meshes_match_configuration: bool
    cam: CamCheck | None = None
    mujoco_warning_summary: str = ""

    def summary(self) -> dict:
        """The fields by name, the cam check's (and its servo limits as a dict) in
        place of ``cam``; a new dict."""
        out: dict = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "cam":
                if value is not None:
                    out.update(asdict(value))
            else:
                out[f.name] = dict(value) if isinstance(value, dict) else value
        return out


@dataclass
class Trace:
    """Sampled signals of one run; every array has the shape of ``t``.

    Attributes
    ----------
    t : sample times [s]
    z_r, dz_r : road height [m] and velocity [m/s]
    z_s, z_u : body and wheel displacement from equilibrium [m]
    dz_s, dz_u : their velocities [m/s]
    body_acc : sprung-mass acceleration d2z_s [m/s^2]
    susp_defl : body-to-wheel travel z_s - z_u [m]
    strut_defl : equivalent spring deflection x1 = z_a - z_u [m]
    tyre_defl : tyre deflection z_u - z_r [m]
    tyre_force : vertical force between the tyre and the road, compression positive,
        static load included [N]: on the rig the contact's normal force (zero when the
        tyre has lifted off), on the linear model the tyre spring-damper force (which
        goes negative where a real tyre would lift off). Lift-off is computed from this
        signal only (``metrics.liftoff_s``).
    tyre_static_force : the static tyre load F_static the model has at rest [N] (the
        linear model (m_s + m_u) g; the rig the contact force at its equilibrium),
        the reference of the dynamic tyre load (None where a model does not state it)
    u_star, u : commanded and achieved equivalent actuator speed [m/s] (None if passive)
    link_angle, link_angle_cmd : link rotation from the minimal state [rad]
    link_speed [rad/s], link_torque [N m], link_power [W]
    strut_stop, arm_stop : bool per sample: the strut at an end stop of its stroke, the
        lower arm at an end stop of its travel (None where a model cannot tell)
    bodies : world poses of rig bodies (multibody runs), keyed by body name
    rig_diagnostics : the multibody rig's report (:class:`RigDiagnostics`; None on the
        linear model)
    diagnostics : the other numbers reported about the run, by name: the linear
        model's (``model``, ``steps``, ...) and the rig controller's (``link``,
        ``controller_gain``, ``controller_kind``, ``control_dt_s``); no time series
    series : time series besides the signals, each of the shape of ``t`` (first axis),
        by name. The rig's: ``z_r_formula``, ``dz_r_formula`` (the road's formula,
        eq. 3.69 for the bump [m, m/s]), ``loop_residual`` (wishbone loop gap [m]),
        ``contact_force`` (tyre contact's normal force [N]), ``tyre_spring_force``
        (the tyre's spring-damper force [N]), ``strut_length`` [m]; the rig
        controller's: ``lqr_state`` (the state the LQR was given, shape (n, 4)),
        ``actuator_load_torque`` (the load given to the actuator model [N m])
    """

    t: np.ndarray
    z_r: np.ndarray
    dz_r: np.ndarray
    z_s: np.ndarray
    z_u: np.ndarray
    dz_s: np.ndarray
    dz_u: np.ndarray
    body_acc: np.ndarray
    susp_defl: np.ndarray
    strut_defl: np.ndarray
    tyre_defl: np.ndarray
    tyre_force: np.ndarray
    tyre_static_force: float | None = None
    u_star: np.ndarray | None = None
    u: np.ndarray | None = None
    link_angle: np.ndarray | None = None
    link_angle_cmd: np.ndarray | None = None
    link_speed: np.ndarray | None = None
    link_torque: np.ndarray | None = None
    link_power: np.ndarray | None = None
    strut_stop: np.ndarray | None = None
    arm_stop: np.ndarray | None = None
    bodies: dict[str, BodyPoses] = field(default_factory=dict)
    rig_diagnostics: RigDiagnostics | None = None
    diagnostics: dict = field(default_factory=dict)
    series: dict[str, np.ndarray] = field(default_factory=dict)

    SIGNALS = ("z_r", "dz_r", "z_s", "z_u", "dz_s", "dz_u", "body_acc", "susp_defl",
               "strut_defl", "tyre_defl", "tyre_force", "u_star", "u", "link_angle",
               "link_angle_cmd", "link_speed", "link_torque", "link_power")

    def signals(self) -> dict[str, np.ndarray]:
        """The signals that are present, by name."""
        return {k: getattr(self, k) for k in self.SIGNALS if getattr(self, k) is not None}
