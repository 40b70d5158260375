"""Run a validated scenario on a model and assemble its summary.

The runner is model-agnostic: a model is a function ``(setup) -> Trace``
registered in :data:`MODELS`; the linear model lives in ``sim.linear``, the
multibody rig in ``sim.rig``. Everything after the Trace (metrics, summary,
recording) is shared.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from savgs_rig.control.design import (
    DEFAULT_SERVO_MODEL,
    MPC_KINDS,
    DesignSpec,
    DriveSpec,
    MpcSpec,
)
from savgs_rig.errors import RunError
from savgs_rig.hardware.hobby_servo import HobbyServoParameters
from savgs_rig.model import roads
from savgs_rig.results import metrics
from savgs_rig.results.comfort import FrequencyScaling
from savgs_rig.results.summary import SUMMARY_SCHEMA, mpc_report, to_dict
from savgs_rig.scenario import IGNORED_BY_DESIGN, SERVO_FIELDS_USED, Scenario
from savgs_rig.sim.trace import Trace
from savgs_rig.vehicle.configuration import Configuration


@dataclass(frozen=True)
class Setup:
    """Everything a model needs, derived once from the scenario."""

    scenario: Scenario
    cfg: Configuration
    road: object

    @property
    def passive(self) -> bool:
        return self.scenario.controller.type == "passive"

    @property
    def design_spec(self) -> DesignSpec:
        """The controller design the scenario asks for, as the control layer sees it."""
        return design_spec(self.scenario)

    @property
    def drive_spec(self) -> DriveSpec:
        """The link drive the scenario asks for (range in rad, cut-off, actuator...)."""
        c = self.scenario.controller
        lo, hi = (math.radians(v) for v in c.link_range_deg)
        return DriveSpec(link_range=(lo, hi), cutoff_hz=c.cutoff_hz, actuator=c.actuator,
                         command_speed_limit=c.command_speed_limit_rad_s,
                         nominal_link=self.cfg.nominal_link,
                         servo=servo_parameters(self.scenario),
                         encoder_counts=c.dc_encoder_counts_per_rev,
                         mpc=mpc_spec(self.scenario),
                         ideal_speed_limit=c.ideal_speed_limit_rad_s)

    @property
    def comfort_scaling(self) -> FrequencyScaling | None:
        """The scaled comfort measure's frequency scaling (None unless the scenario
        states a length scale: ``Scenario.comfort_length_scale``)."""
        stated = self.scenario.comfort_length_scale
        return None if stated is None else FrequencyScaling(*stated)

    @property
    def state_spec(self):
        """The controller's state source (``control.state_feed.StateSpec``)."""
        return state_spec(self.scenario, self.road)


def servo_parameters(scn: Scenario) -> HobbyServoParameters:
    """``controller.servo`` in SI units (``hardware.hobby_servo.HobbyServoParameters``)."""
    s = scn.controller.servo
    return HobbyServoParameters(
        supply=s.supply, frame_period=1.0 / s.frame_rate_hz,
        deadband=math.radians(s.deadband_us / s.pulse_us_per_deg),
        loop_gain=s.loop_gain_per_s, backlash=math.radians(s.backlash_deg),
        gear_friction=s.gear_friction_N_m, reflected_inertia=s.reflected_inertia_kg_m2)


def sensor_set(scn: Scenario):
    """The scenario's sensors as a ``hardware.sensors.SensorSet``."""
    from savgs_rig.hardware import sensors as hs

    s = scn.sensors
    if isinstance(s, str):
        return hs.SENSOR_SETS[s]
    a, t, k, w = s.accelerometer, s.travel, s.link_angle, s.wheel_accelerometer

    def acc(f):
        return hs.AccelerometerSpec(f.noise_density_m_s2_per_sqrt_hz, f.bias_m_s2,
                                    f.bandwidth_hz, f.filter_order)

    return hs.SensorSet(
        name="custom", delay_samples=s.delay_samples, accelerometer=acc(a),
        travel=hs.TravelSensorSpec(t.noise_std_m, t.range_m, t.adc_bits),
        link_angle=hs.LinkAngleSensorSpec(k.encoder_bits, k.noise_std_rad),
        wheel_accelerometer=None if w is None else acc(w))


def state_spec(scn: Scenario, road):
    """The controller's state source: measured, or the sensors and the estimator's
    tuning. Each field the scenario leaves unset takes the road's default: on a
    highway its own V, no leak, ``HIGHWAY_BIAS_WALK`` and the highway's hold time
    when it divides the control period (so that the process model is exact there);
    on any other road ``control.estimator.BUMP_TUNING``."""
    from savgs_rig.control import estimator as est
    from savgs_rig.control.state_feed import StateSpec

    c = scn.controller
    if c.state == "measured":
        return StateSpec(kind="measured", sensors=sensor_set(scn), seed=scn.seed)
    e = c.estimator
    hold = None
    if isinstance(road, roads.WhiteNoiseHighway):
        intensity, leak, walk = road.intensity, None, est.HIGHWAY_BIAS_WALK
        ratio = scn.control_dt / road.dt
        if abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1:
            hold = road.dt
    else:
        t = est.BUMP_TUNING
        intensity, leak, walk = t["road_intensity"], t["road_leak_time"], t["bias_walk"]
    if e.road_intensity_m2_per_s is not None:
        intensity = e.road_intensity_m2_per_s
    if e.accel_bias_walk_m_s2_per_sqrt_s is not None:
        walk = e.accel_bias_walk_m_s2_per_sqrt_s
    if e.road_leak_time_s is not None:
        leak = e.road_leak_time_s or None
    preview_road = None
    if e.road_from_preview:
        leak = None
        preview_road = (road.height, c.preview_noise_m)
    return StateSpec(kind="estimated", sensors=sensor_set(scn), seed=scn.seed,
                     estimator=est.EstimatorSpec(road_intensity=intensity, road_hold_dt=hold,
                                                 bias_walk=walk, road_leak_time=leak,
                                                 force_walk=e.strut_force_walk_N_per_sqrt_s,
                                                 road_input=e.road_from_preview,
                                                 stroke_gain=(est.STROKE_GAIN if e.stroke_gain
                                                              is None else e.stroke_gain)),
                     preview_road=preview_road)


def mpc_spec(scn: Scenario) -> MpcSpec | None:
    """The scenario's MPC settings (None unless the controller is an MPC)."""
    c = scn.controller
    if c.type not in MPC_KINDS:
        return None
    m = c.mpc
    return MpcSpec(horizon_s=m.horizon_s,
                   step_s=m.step_s if m.step_s is not None else scn.control_dt,
                   input_weight=m.input_weight, angle_weight=m.angle_weight,
                   soft_weight=m.soft_weight, max_fallback_share=m.max_fallback_share,
                   on_overrun=m.on_overrun, eps=m.eps,
                   servo_model=m.servo_model or DEFAULT_SERVO_MODEL, cost=m.cost,
                   preview_s=c.preview_s if c.type == "mpc_preview" else None,
                   preview_noise_m=c.preview_noise_m, seed=scn.seed)


def check_fallbacks(trace: Trace) -> None:
    """RunError when an MPC run fell back on more of its calls than its stated share."""
    d = trace.diagnostics.get("mpc")
    if d is None:
        return
    if d["fallback_share"] > d["max_fallback_share"]:
        reasons = ", ".join(f"{k} x{v}" for k, v in sorted(d["fallbacks"].items()))
        raise RunError(f"controller.mpc.max_fallback_share: {d['fallback_share']:.1%} of "
                       f"the MPC's {d['calls']} calls fell back, more than "
                       f"{d['max_fallback_share']:.1%} ({reasons})")


def design_spec(scn: Scenario) -> DesignSpec:
    """The scenario's controller as a :class:`~savgs_rig.control.design.DesignSpec`."""
    c = scn.controller
    return DesignSpec(kind=c.type, weights=(c.weights.r1, c.weights.r2, c.weights.r3),
                      regularisation=c.regularisation, cutoff_hz=c.cutoff_hz,
                      link_stroke_weight=c.link_stroke_weight, command_weight=c.command_weight)


def configuration_for(scn: Scenario) -> Configuration:
    """The scenario's configuration (``C1``, ``C2`` or its vehicle file's, as loaded
    when the scenario was validated) with its vehicle overrides applied: the
    geometry's (``vehicle.geometry``, the corner revalidated and converted to SI by
    ``Scenario.vehicle_configuration``), then the masses', strut's and tyre's.
    Everything below (kinematics, Gamma tables, the linear model, the rig's MJCF and
    its per-process caches, keyed by the configuration) follows from it."""
    cfg = scn.vehicle_configuration
    v = scn.vehicle
    changes = {k: val for k, val in {
        "m_s": v.m_s_kg, "m_u": v.m_u_kg, "k_sus": v.k_sus_N_per_m, "c_sus": v.c_sus_Ns_per_m,
        "k_t": v.k_t_N_per_m, "c_t": v.c_t_Ns_per_m}.items() if val is not None}
    return cfg.with_changes(**changes) if changes else cfg


def vehicle_overrides_record(scn: Scenario) -> dict | None:
    """The ``vehicle.*`` fields applied (``geometry`` only when one is set); None if none."""
    out = scn.vehicle.model_dump(exclude_none=True)
    if not out.get("geometry"):
        out.pop("geometry", None)
    return out or None


def road_for(scn: Scenario):
    """The road object of the scenario (SI units)."""
    r = scn.road
    if r.type == "bump":
        # The cam exciter: both models follow the exact profile of the cam the rig
        # builds (eccentricity h_cam_m); the post: eq. 3.69.
        cam = r.exciter == "cam"
        h_e = roads.CamBump.h_e if r.h_e_m is None else r.h_e_m
        return roads.CamBump(h_cam=r.h_cam_m, h_e=h_e, f_r=r.f_r_hz,
                             theta_amp=r.theta_amp_rad, start_periods=r.start_periods,
                             profile="cam_geometry" if cam else "eq_3_69")
    if r.type == "highway":
        return roads.WhiteNoiseHighway(eps_f=r.eps_f_m, speed=r.speed_m_s,
                                       dt=r.sample_dt_s or scn.timestep_s,
                                       duration=scn.duration_s, seed=scn.seed)
    if r.type == "iso8608":
        return roads.Iso8608Road(road_class=r.road_class, speed=r.speed_m_s,
                                 duration=scn.duration_s, length_scale=r.length_scale,
                                 seed=scn.seed)
    if r.type == "profile":
        p = r.profile
        distance = p.over == "distance"
        return roads.ProfileRoad(abscissa=p.abscissa, heights=p.heights, over=p.over,
                                 speed=r.speed_m_s if distance else None,
                                 length_scale=r.length_scale if distance else 1.0)
    return roads.SineRoad(amplitude=r.amplitude_m, frequency=r.frequency_hz)


def _simulate_linear(setup: Setup) -> Trace:
    from savgs_rig.sim.linear import simulate_linear

    scn = setup.scenario
    return simulate_linear(setup.cfg, setup.road, duration=scn.duration_s,
                           timestep=scn.timestep_s, k_eq_form=scn.k_eq_form,
                           design_spec=setup.design_spec,
                           drive_spec=None if setup.passive else setup.drive_spec,
                           control_dt=scn.control_dt,
                           state_spec=None if setup.passive else setup.state_spec)


def rig_controller(setup: Setup, servo=None):
    """The rig's controller of an active ``setup`` (``sim.rig.control.RigController``),
    its link on the physical servo ``servo`` (``rig_link_servo``) or kinematic (None)."""
    from savgs_rig.sim.rig.control import RigController

    scn = setup.scenario
    return RigController(setup.cfg, setup.drive_spec, setup.design_spec,
                         control_dt=scn.control_dt, timestep=scn.timestep_s,
                         k_eq_form=scn.k_eq_form, state_spec=setup.state_spec,
                         link_servo=servo, road=setup.road)


def _simulate_multibody(setup: Setup) -> Trace:
    from savgs_rig.sim.rig.loop import simulate_multibody

    scn = setup.scenario
    servo = None if setup.passive else rig_link_servo(setup.drive_spec)
    controller = None if setup.passive else rig_controller(setup, servo)
    trace = simulate_multibody(setup.cfg, setup.road, duration=scn.duration_s,
                               timestep=scn.timestep_s, exciter=scn.road.exciter,
                               controller=controller, friction=rig_friction(scn),
                               link_servo=servo)
    if controller is not None:
        controller.finish(trace)
    return trace


def rig_link_servo(drive_spec):
    """The physical servo the rig drives its link through for ``drive_spec``
    (``mg996r``: ``hardware.servo_mechanics`` from ``controller.servo``), or None for
    the kinematic drive (``ideal``, ``servo_ideal``, the DC motors). The linear model
    keeps the Python model.

    Raises
    ------
    ScenarioError
        A servo parameter the rig's servo cannot build (one line, the field named).
    """
    if drive_spec.actuator != "mg996r":
        return None
    from savgs_rig.errors import ScenarioError
    from savgs_rig.hardware.servo_mechanics import mechanics_from

    try:
        return mechanics_from(drive_spec.servo)
    except ValueError as exc:
        raise ScenarioError(f"{exc} (model multibody)") from None


def rig_friction(scn: Scenario):
    """The rig's friction as the scenario asks (``sim.rig.builder.RigFriction``), or
    None for the frictionless rig. With ``controller.actuator: mg996r`` (its active
    runs drive the link through the physical servo; its passive runs are their
    reference) the friction sticks (``RigFriction.stick``); with the kinematic drives
    it keeps MuJoCo's default softness (stiff, it opened the loop by up to 10 um
    against the imposed link: notes/hardware-friction.md)."""
    from savgs_rig.sim.rig.builder import RigFriction
    from savgs_rig.vehicle.configuration import strut_friction_from_test

    kind, rail = scn.friction.applied(scn.model, scn.controller.actuator)
    if kind == "none" and rail == 0.0:
        return None
    strut = strut_friction_from_test() if kind == "table_2_2" else None
    coulomb = strut.coulomb_n if strut else 0.0
    if strut and scn.friction.strut_coulomb_N is not None:
        coulomb = scn.friction.strut_coulomb_N
    return RigFriction(strut_coulomb_n=coulomb,
                       strut_viscous_ns_per_m=strut.viscous_ns_per_m if strut else None,
                       rail_coulomb_n=rail,
                       stick=scn.controller.actuator == "mg996r")


def k_eq_form_used(scn: Scenario) -> bool:
    """The equivalent stiffness form matters: the linear model's plant, or the design
    model of an active run on either model (the rig has the full form physically)."""
    return scn.model == "linear" or scn.controller.type != "passive"


def friction_block(scn: Scenario) -> dict | None:
    """The summary's record of the friction the rig applied (None: frictionless or
    the linear model, which has none)."""
    fr = rig_friction(scn) if scn.model == "multibody" else None
    if fr is None:
        return None
    strut, _ = scn.friction.applied(scn.model, scn.controller.actuator)
    return {"strut": strut, "strut_coulomb_N": fr.strut_coulomb_n,
            "strut_viscous_Ns_per_m": fr.strut_viscous_ns_per_m,
            "rail_coulomb_N": fr.rail_coulomb_n, "sticks": fr.stick}


MODELS = {"linear": _simulate_linear, "multibody": _simulate_multibody}


def road_block(scn: Scenario, road) -> dict:
    """The summary's road: the scenario's fields as asked, then what was applied.

    ``applied_peak_m``: the highest road point at the tyre over the run (for the
    bump, the peak of the profile actually applied; for the others, the largest
    |z_r| on the run's step grid). ``profile`` (bump): ``eq_3_69`` (post exciter) or
    ``cam_geometry`` (cam exciter: both models follow the exact profile of the cam
    built, ``roads.cam_road_height``), with the cam's geometry and what the
    recording draws it with, and eq. 3.69's peak for comparison.
    """
    import numpy as np

    d = scn.road.model_dump(by_alias=True)
    grid = np.arange(int(round(scn.duration_s / scn.timestep_s)) + 1) * scn.timestep_s
    if isinstance(road, roads.WhiteNoiseHighway):
        d["intensity_m2_per_s"] = road.intensity
    if isinstance(road, roads.Iso8608Road):
        # the PSD level and band applied (scaled), and the road's sinusoids
        d["gd_n0_m3"] = road.gd_n0
        d["band_cycles_per_m"] = list(road.band)
        d["components"] = road.n_components
        d["length_m"] = road.length
    if isinstance(road, roads.ProfileRoad):
        # the file by its name and content, and how it was applied
        p = scn.road.profile
        d["file"] = p.name
        d["sha256"] = p.sha256
        d["samples"] = p.samples
        d["over"] = p.over
        d["interpolation"] = "linear"
        d["start_offset_m"] = road.start_offset_m
        d["span_s"] = road.span_s
    if isinstance(road, roads.CamBump):
        d["applied_peak_m"] = (road.bump_height if road.peak_time <= scn.duration_s
                               else float(np.max(road.height(grid))))
        d["profile"] = road.profile
        if road.profile == "cam_geometry":
            default = road.h_cam == roads.CAM_ECCENTRICITY
            d["cam"] = {
                "eccentricity_m": road.h_cam, "radius_m": roads.CAM_RADIUS,
                "tyre_radius_m": roads.TYRE_RADIUS,
                "peak_speed_rad_s": road.peak_cam_speed,
                "eq_3_69_peak_m": (road.h_cam + road.h_e) * math.sin(road.peak_angle),
                "drawing": ("meshes/cam.stl (this cam)" if default else
                            f"meshes/cam.stl: the recording draws the default "
                            f"{roads.CAM_ECCENTRICITY * 1e3:g} mm cam, not this one"),
            }
    else:
        d["applied_peak_m"] = float(np.max(np.abs(road.height(grid))))
    return d


def applied_controller_settings(scn: Scenario) -> dict:
    """The controller fields the run applied: those its design ignores are left out
    (the scenario boundary refuses them when set), so none is recorded as applied."""
    c = scn.controller
    ignored = set(IGNORED_BY_DESIGN.get(c.type, ()))
    if c.state == "measured":
        ignored.add("estimator")  # no estimator runs (the rules refuse it when set)
    out = c.model_dump(exclude=ignored)
    # controller.servo: only the fields the actuator used (none: no block).
    used = SERVO_FIELDS_USED.get(c.actuator, ())
    out["servo"] = {k: v for k, v in out["servo"].items() if k in used} or None
    if not c.actuator.startswith("dc_"):
        del out["dc_encoder_counts_per_rev"]
    if c.actuator != "ideal":
        del out["ideal_speed_limit_rad_s"]
    if isinstance(out.get("mpc"), dict):   # the servo's QP model as applied (mg996r only)
        if c.actuator == "mg996r":
            out["mpc"]["servo_model"] = c.mpc.servo_model or DEFAULT_SERVO_MODEL
        else:
            del out["mpc"]["servo_model"]
    return out


def _with_estimator_tuning(settings: dict, setup: Setup) -> dict:
    """The estimator's tuning as applied (the road's defaults filled in for the
    fields the scenario left unset), in the scenario's units and names."""
    if "estimator" not in settings:
        return settings
    e = setup.state_spec.estimator
    settings["estimator"] = {"road_intensity_m2_per_s": e.road_intensity,
                             "accel_bias_walk_m_s2_per_sqrt_s": e.bias_walk,
                             "road_leak_time_s": e.road_leak_time or 0.0,
                             "road_hold_s": e.road_hold_dt,
                             "strut_force_walk_N_per_sqrt_s": e.force_walk,
                             "road_from_preview": e.road_input,
                             "stroke_gain": e.stroke_gain}
    return settings


def summarise(setup: Setup, trace: Trace, *, scenario_path: str, total_wall_s: float) -> dict:
    """summary.json content for one run (schema :data:`summary.SUMMARY_SCHEMA`).

    The typed sections (``rms``, ``peak``, ``constraints``) come from ``metrics``,
    the only place each reported quantity is computed. ``configuration`` is the
    vehicle's name; a run of a vehicle file adds ``vehicle_file`` (its name, path and
    SHA-256).
    """
    scn, cfg = setup.scenario, setup.cfg
    r = to_dict(metrics.rms_block(trace, setup.comfort_scaling))
    intensity = setup.road.intensity if isinstance(setup.road, roads.WhiteNoiseHighway) \
        else None
    # The rig's typed report first, then what the controller or the linear model added.
    diag = trace.rig_diagnostics.summary() if trace.rig_diagnostics is not None else {}
    diag.update(trace.diagnostics)
    diag["total_wall_s"] = total_wall_s
    return {
        "schema": SUMMARY_SCHEMA,
        "scenario": {"name": scn.name, "path": scenario_path},
        "model": scn.model,
        "configuration": scn.base_configuration.name,
        **_vehicle_file_record(scn),
        "controller": scn.controller.type,
        "controller_settings": None if setup.passive else _with_estimator_tuning(
            applied_controller_settings(scn), setup),
        "road": road_block(scn, setup.road),
        "vehicle_overrides": vehicle_overrides_record(scn),
        "k_eq_form": scn.k_eq_form if k_eq_form_used(scn) else None,
        "friction": friction_block(scn),
        "sensors": sensors_block(setup),
        "estimator": _estimator_block(trace),
        "duration_s": scn.duration_s,
        "timestep_s": scn.timestep_s,
        "seed": scn.seed,
        "rms": r,
        "normalised_rms": metrics.normalised(r, intensity),
        "peak": to_dict(metrics.peaks(trace)),
        "link": trace.diagnostics.get("link") if not setup.passive else None,
        "constraints": to_dict(metrics.constraints(trace, cfg)),
        "comfort": _maybe_dict(metrics.comfort_block(trace, setup.comfort_scaling)),
        "tyre_load": to_dict(metrics.tyre_load_block(trace)),
        "mpc": _maybe_dict(mpc_report(trace.diagnostics.get("mpc"))),
        "diagnostics": _scalar_diagnostics(diag),
    }


def sensors_block(setup: Setup) -> dict | None:
    """The summary's record of the sensors as run (``SensorSet.record``) and what read
    them: ``read_by`` is ``estimator`` or null (the exact state went to the
    controller: ``controller.state: measured``); null for a passive run."""
    if setup.passive:
        return None
    rec = sensor_set(setup.scenario).record()
    rec["read_by"] = "estimator" if setup.scenario.controller.state == "estimated" else None
    return rec


def _estimator_block(trace: Trace) -> dict | None:
    rep = trace.diagnostics.get("estimator")
    return None if rep is None else to_dict(metrics.estimator_report(rep))


def _maybe_dict(block) -> dict | None:
    return None if block is None else to_dict(block)


def _vehicle_file_record(scn: Scenario) -> dict:
    """``vehicle_file`` for a run of a vehicle file: its name, path (as the scenario
    resolved it) and SHA-256; nothing for ``C1``/``C2`` (``configuration`` names them)."""
    vf = scn.vehicle_file
    if vf is None:
        return {}
    return {"vehicle_file": {"name": vf.configuration.name, "path": vf.path,
                             "sha256": vf.sha256}}


def _scalar_diagnostics(diag: dict) -> dict:
    """Diagnostics fit for summary.json: time series stay in the Trace (``Trace.series``)
    and the recording; ``link`` has its own section."""
    import numpy as np

    out = {}
    for k, v in diag.items():
        if k in ("link", "estimator", "mpc"):  # their own sections
            continue
        if isinstance(v, np.ndarray) and v.size > 16:
            continue
        if isinstance(v, (list, tuple)) and len(v) > 16:
            continue
        out[k] = _scalar_diagnostics(v) if isinstance(v, dict) else v
    return out


def execute(scn: Scenario) -> tuple[Setup, Trace, float]:
    """Build the setup and simulate; returns (setup, trace, wall time of it all)."""
    t0 = time.perf_counter()
    setup = Setup(scenario=scn, cfg=configuration_for(scn), road=road_for(scn))
    trace = MODELS[scn.model](setup)
    _check_finite(trace)
    check_fallbacks(trace)
    return setup, trace, time.perf_counter() - t0


def _check_finite(trace: Trace) -> None:
    import numpy as np

    for name, x in trace.signals().items():
        if not np.all(np.isfinite(x)):
            k = int(np.argmax(~np.isfinite(x)))
            raise RunError(f"signal {name} became non-finite at t = {trace.t[k]:.6f} s")


def lockstep_key(scn: Scenario) -> tuple | None:
    """What passive rig runs must share to be stepped together, or None.

    Passive multibody scenarios with equal keys run on one compiled rig over the
    same grids (:func:`execute_lockstep`); their roads may differ. None for any
    other scenario.
    """
    if scn.model != "multibody" or scn.controller.type != "passive":
        return None
    from savgs_rig.sim.rig.exciter import cam_eccentricity

    return (configuration_for(scn), scn.road.exciter, scn.timestep_s, scn.duration_s,
            cam_eccentricity(scn.road.exciter, road_for(scn)), rig_friction(scn))


#: The active rig runs stepped together (``sim.rig.lockstep_active``): these
#: controllers on these actuators, on the exact measured state (the thesis's idealised
#: rig, which its carpets and bandwidth studies sweep); the others run one at a time.
ACTIVE_LOCKSTEP_CONTROLLERS = ("lqr", "lqr_filter_aware")
ACTIVE_LOCKSTEP_ACTUATORS = ("ideal", "servo_ideal")


def active_lockstep_key(scn: Scenario) -> tuple | None:
    """What active rig runs must share to be stepped together, or None.

    Active multibody scenarios with equal keys (:data:`ACTIVE_LOCKSTEP_CONTROLLERS` on
    :data:`ACTIVE_LOCKSTEP_ACTUATORS`, ``controller.state: measured``) run on one
    compiled rig over the same grids, with one controller type, actuator and control
    period (``sim.rig.lockstep_active``); their roads, weights, cut-offs, link
    ranges and speed caps may differ. None for any other scenario.
    """
    c = scn.controller
    if (scn.model != "multibody" or c.type not in ACTIVE_LOCKSTEP_CONTROLLERS
            or c.actuator not in ACTIVE_LOCKSTEP_ACTUATORS or c.state != "measured"):
        return None
    from savgs_rig.sim.rig.exciter import cam_eccentricity

    return (configuration_for(scn), scn.road.exciter, scn.timestep_s, scn.duration_s,
            cam_eccentricity(scn.road.exciter, road_for(scn)), rig_friction(scn),
            scn.control_dt, c.type, c.actuator)


def group_key(scn: Scenario) -> tuple | None:
    """``("passive", lockstep_key)`` or ``("active", active_lockstep_key)``: scenarios
    of one group key can run together (:func:`execute_lockstep`); None: alone."""
    key = lockstep_key(scn)
    if key is not None:
        return ("passive", key)
    key = active_lockstep_key(scn)
    return None if key is None else ("active", key)


def execute_lockstep(scns: list[Scenario], nthread: int = 1) -> list[tuple | None]:
    """Rig runs of scenarios of one :func:`group_key`, stepped together.

    As :func:`execute` on each (the same setup, model call and checks), through
    ``sim.rig.lockstep.simulate_passive_lockstep`` (passive) or
    ``sim.rig.lockstep_active.simulate_active_lockstep`` (active). Returns per
    scenario its ``(setup, trace, this run's share of the batch's wall time [s])`` or
    None for a run the batch hands back (a MuJoCo warning, divergence, a controller
    fault, a failed check, a design that cannot be made): run that one with
    :func:`execute`, which reports it as it always does.
    """
    from savgs_rig.sim.rig.lockstep import simulate_passive_lockstep
    from savgs_rig.sim.rig.lockstep_active import simulate_active_lockstep

    t0 = time.perf_counter()
    keys = {group_key(s) for s in scns}
    if len(keys) != 1 or None in keys:
        raise ValueError("execute_lockstep: the scenarios need one lockstep key")
    setups = [Setup(scenario=s, cfg=configuration_for(s), road=road_for(s)) for s in scns]
    s0 = scns[0]
    kw = dict(duration=s0.duration_s, timestep=s0.timestep_s, exciter=s0.road.exciter,
              friction=rig_friction(s0), nthread=nthread)
    traces: list = [None] * len(scns)
    if keys.pop()[0] == "passive":
        traces = simulate_passive_lockstep(setups[0].cfg, [st.road for st in setups], **kw)
    else:
        controllers = []
        for st in setups:
            try:
                controllers.append(rig_controller(st))
            except Exception:  # alone, the run reports its own error
                controllers.append(None)
        live = [i for i, c in enumerate(controllers) if c is not None]
        got = simulate_active_lockstep(setups[0].cfg, [setups[i].road for i in live],
                                       [controllers[i] for i in live], **kw)
        for i, trace in zip(live, got, strict=True):
            if trace is not None:
                try:
                    controllers[i].finish(trace)
                except Exception:  # alone, the run reports its own error
                    trace = None
            traces[i] = trace
    share = (time.perf_counter() - t0) / len(scns)
    out: list[tuple | None] = []
    for setup, trace in zip(setups, traces, strict=True):
        if trace is not None:
            try:
                _check_finite(trace)
                check_fallbacks(trace)
            except RunError:
                trace = None
        out.append(None if trace is None else (setup, trace, share))
    return out
