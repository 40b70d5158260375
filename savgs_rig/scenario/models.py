"""The scenario's typed fields: pydantic models, strict, frozen, no unknown key.

Strict types (no bool or string for a number; an int is fine for a float), every
float finite, closed sets as literals. The rules across fields are ``rules``; a
field's messages are made in ``messages``. ``configuration`` is ``C1``, ``C2`` or a
path to a vehicle file (``savgs_rig.vehicle.files``), loaded and checked when the
scenario is validated; the loaded vehicle stays with the scenario
(:attr:`Scenario.base_configuration`, :attr:`Scenario.vehicle_file`).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, field_validator, model_validator

from savgs_rig.errors import VehicleFileError
from savgs_rig.hardware import hobby_servo as hs
from savgs_rig.hardware.dc_motor import DC_ENCODER_COUNTS
from savgs_rig.hardware.sensors import REALISTIC as _REAL
from savgs_rig.hardware.servo import SUPPLIES as SERVO_SUPPLIES
from savgs_rig.scenario.reading import DEFAULT_CONTROL_DT_S, MAX_NAME_CHARS, MAX_SEED
from savgs_rig.scenario.rules import check_scenario
from savgs_rig.vehicle.configuration import (
    CONFIGURATIONS,
    SHIPPED,
    SHIPPED_DATA,
    Configuration,
)
from savgs_rig.vehicle.files import (
    VEHICLE_SUFFIXES,
    VehicleFile,
    is_vehicle_path,
    load_vehicle_file,
    vehicle_with_geometry,
)
from savgs_rig.vehicle.schema import VehicleData, check_link_range_deg


@lru_cache(maxsize=64)
def _with_geometry(data: VehicleData, changes: tuple[tuple[str, float], ...]) -> Configuration:
    """``files.vehicle_with_geometry`` once per (corner, changes): a sweep's points
    validate the same corner again as each is resolved."""
    return vehicle_with_geometry(data, dict(changes), "vehicle.geometry.")


#: What ``configuration`` takes, as the messages list it.
CONFIGURATION_CHOICES = (*SHIPPED, f"a path to a vehicle file ({', '.join(VEHICLE_SUFFIXES)})")


class _Strict(BaseModel):
    # strict: no bool -> number, no string -> number (an int is fine for a float);
    # allow_inf_nan=False: every float field finite.
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class BumpRoad(_Strict):
    """Eccentric-cam bump, thesis eq. 3.69-3.71.

    ``exciter: cam`` (the default) drives the rig's tyre with a physical cam of
    eccentricity ``h_cam_m`` turned along eq. 3.70 by ``theta_amp_rad``, ``f_r_hz``
    and ``start_periods``; both models then see that cam's exact profile
    (``roads.cam_road_height``), so ``h_e_m`` (eq. 3.69's term, a geometric term of
    the thesis's own cam) has no meaning there and is refused. ``exciter: post``
    drives both models with eq. 3.69 itself (``h_e_m`` default 0.15 mm). A cam the
    rig cannot have is refused: its eccentricity must stay inside the 36 mm disc,
    and the cam servo (MG996R, 6.16 rad/s no-load at 4.8 V) must be able to turn it
    at eq. 3.70's peak speed theta_amp_rad * 2 pi f_r_hz.
    """

    type: Literal["bump"]
    # Declared first so that the field checks below know the exciter.
    exciter: Literal["cam", "post"] = "cam"
    h_cam_m: float = Field(5e-3, gt=0)
    # None: 0.15 mm with the post exciter (eq. 3.69); must stay unset with the cam.
    h_e_m: float | None = Field(None, ge=0)
    f_r_hz: float = Field(1.984, gt=0)
    theta_amp_rad: float = Field(0.3708, gt=0, le=math.pi / 2, validate_default=True)
    start_periods: float = Field(6.0, ge=0)

    @field_validator("h_cam_m")
    @classmethod
    def _cam_eccentricity(cls, v, info):
        from savgs_rig.model.roads import CAM_RADIUS, TYRE_RADIUS

        if info.data.get("exciter") == "cam" and not v < CAM_RADIUS:
            raise ValueError(
                f"the cam exciter cannot make this road: a cam of {v * 1e3:g} mm "
                f"eccentricity does not fit the rig's {CAM_RADIUS * 1e3:g} mm cam disc (its "
                f"axis must lie inside the disc; tyre sphere {TYRE_RADIUS * 1e3:g} mm); "
                f"use h_cam_m < {CAM_RADIUS} m, or road.exciter=post for eq. 3.69 with any "
                f"height")
        return v

    @field_validator("h_e_m")
    @classmethod
    def _no_offset_on_the_cam(cls, v, info):
        if v is not None and info.data.get("exciter") == "cam":
            raise ValueError(
                "the cam exciter ignores it: a physical cam's road follows from its "
                "eccentricity h_cam_m and radii (the thesis's h_e is a geometric term of its "
                "own 5 mm cam, not a free offset); remove road.h_e_m, or set "
                "road.exciter=post to drive eq. 3.69 with it")
        return v

    @field_validator("theta_amp_rad")
    @classmethod
    def _cam_servo_speed(cls, v, info):
        from savgs_rig.hardware.servo import MG996R_4V8

        f_r = info.data.get("f_r_hz")
        if info.data.get("exciter") == "cam" and f_r is not None:
            peak = v * 2.0 * math.pi * f_r
            limit = MG996R_4V8["no_load_speed"]
            if peak > limit:
                raise ValueError(
                    f"the cam servo cannot turn the cam that fast: eq. 3.70 peaks at "
                    f"theta_amp_rad * 2 pi f_r_hz = {peak:.3f} rad/s, above the MG996R's "
                    f"no-load {limit:.2f} rad/s (4.8 V); lower road.theta_amp_rad or "
                    f"road.f_r_hz, or use road.exciter=post")
        return v


class HighwayRoad(_Strict):
    """White-noise road velocity of intensity V = 2 pi eps_f v (eq. 3.66)."""

    type: Literal["highway"]
    eps_f_m: float = Field(4.9e-6, gt=0)
    speed_m_s: float = Field(25.0, gt=0)
    # Hold time of the noise samples [s]; None: the physics timestep. Fixing it makes
    # the road (and the rig's lift-off) independent of the step size. A whole
    # multiple of the timestep (Scenario checks).
    sample_dt_s: float | None = Field(None, gt=0)
    exciter: Literal["post"] = "post"


class SineRoad(_Strict):
    """Sinusoidal road height."""

    type: Literal["sine"]
    amplitude_m: float = Field(1e-3, gt=0)
    frequency_hz: float = Field(2.0, gt=0)
    exciter: Literal["post"] = "post"


class Iso8608Road(_Strict):
    """A random road of an ISO 8608 class (``model.roads.Iso8608Road``, SPEC section 8).

    ``class``: A .. H (the class's geometric-mean PSD level at n0 = 0.1 cycles/m);
    ``speed_m_s``: the speed over the (scaled) road; ``length_scale``: lambda, the
    road's heights and lengths times lambda (1: full scale; a mini rig sets its own,
    its scenario says which and why). The post exciter (the cam makes only the bump);
    seeded by the scenario's ``seed``.
    """

    # "class" is a Python keyword: the field is road_class, written "class" in YAML
    # (road_class is accepted too, as a scenario copied in code dumps it).
    model_config = ConfigDict(populate_by_name=True)

    type: Literal["iso8608"]
    road_class: Literal["A", "B", "C", "D", "E", "F", "G", "H"] = Field(alias="class")
    speed_m_s: float = Field(gt=0)
    length_scale: float = Field(1.0, gt=0, le=1.0)
    exciter: Literal["post"] = "post"


class ProfileRoad(_Strict):
    """A measured road profile from a CSV file (``scenario.road_file``,
    ``model.roads.ProfileRoad``): linear between its samples.

    ``file``: the CSV's path (relative to the scenario file, as ``configuration``'s
    vehicle file; one set with ``--set`` relative to the working directory), header
    ``x_m,z_m`` (height over distance) or ``t_s,z_m`` (height over time).
    ``speed_m_s``: the speed over the (scaled) road, required over distance and
    refused over time; ``length_scale``: lambda (heights and lengths times lambda,
    as the ISO 8608 road; distance only). The post exciter (the cam makes only the
    bump). The file is read and checked when the scenario is validated
    (:meth:`Scenario._checks`); the profile must last the run (and an MPC's preview).
    """

    type: Literal["profile"]
    file: str = Field(min_length=1)
    speed_m_s: float | None = Field(None, gt=0)
    length_scale: float = Field(1.0, gt=0, le=1.0)
    exciter: Literal["post"] = "post"
    _profile: object = PrivateAttr(None)

    @property
    def profile(self):
        """The file as read (``scenario.road_file.RoadProfileFile``), read again for a
        copy made without validation."""
        from savgs_rig.scenario.road_file import read_road_profile

        loaded = self._profile
        if loaded is None or loaded.path != self.file:
            loaded = read_road_profile(self.file)
            self._profile = loaded
        return loaded

    def _load(self) -> None:
        """Read the file and check the fields against what it is over."""
        from savgs_rig.errors import ScenarioError
        from savgs_rig.scenario.road_file import read_road_profile

        try:
            self._profile = read_road_profile(self.file)
        except ScenarioError as exc:
            raise ValueError(f"road.file: {exc}") from None
        over = self._profile.over
        if over == "distance" and self.speed_m_s is None:
            raise ValueError("road.speed_m_s: required for a profile over distance "
                             "(header x_m,z_m)")
        if over == "time":
            for fld in ("speed_m_s", "length_scale"):
                if fld in self.model_fields_set:
                    raise ValueError(
                        f"road.{fld}: a profile over time (header t_s,z_m) is played as "
                        f"recorded; remove it (it would be recorded but not applied)")


RoadSpec = Annotated[BumpRoad | HighwayRoad | SineRoad | Iso8608Road | ProfileRoad,
                     Field(discriminator="type")]


class Weights(_Strict):
    """LQR output weights of J = E[r1 y1^2 + r2 y2^2 + r3 y3^2] (eq. 3.48)."""

    r1: float = Field(ge=0)
    r2: float = Field(ge=0)
    r3: float = Field(ge=0)


class EstimatorFields(_Strict):
    """The Kalman estimator's tuning (``controller.state: estimated`` only).

    Each None takes the road's default (``runner.state_spec``): on a highway its own
    V, no leak and a bias walk of ``control.estimator.HIGHWAY_BIAS_WALK``; on any
    other road ``control.estimator.BUMP_TUNING`` (assumptions tuned on the bump).
    ``road_intensity_m2_per_s``: the road velocity's assumed white-noise intensity V.
    ``accel_bias_walk_m_s2_per_sqrt_s``: random-walk intensity of the accelerometers'
    bias states; 0: no bias state. ``road_leak_time_s``: time constant of a
    mean-reverting (first-order Gauss-Markov) road height in the estimator's model
    (``control.estimator.road_model``); 0: none (the road height a random walk).
    """

    road_intensity_m2_per_s: float | None = Field(None, gt=0)
    accel_bias_walk_m_s2_per_sqrt_s: float | None = Field(None, ge=0)
    road_leak_time_s: float | None = Field(None, ge=0)
    # Random walk of an unknown force in the suspension (the strut's dry friction),
    # equivalent coordinate [N/sqrt(s)]; 0 (the default): no force state.
    strut_force_walk_N_per_sqrt_s: float = Field(0.0, ge=0)
    # mpc_preview only: the road velocity under the wheel is known from the preview's
    # look-ahead reading (with its controller.preview_noise_m) and enters the filter's
    # model as an input; road_intensity_m2_per_s is then the known road's error, and no
    # leaky road (control.estimator.EstimatorSpec.road_input).
    road_from_preview: bool = False
    # The share of the link encoder's stroke in the filter's input over each step (1:
    # the encoder's differences, 0: the commanded u; control.estimator.STROKE_GAIN).
    stroke_gain: float | None = Field(None, ge=0, le=1)


class ServoSpec(_Strict):
    """The MG996R's parameters (``controller.servo``; ``hardware.hobby_servo``).

    ``mg996r`` uses every field; ``servo_ideal`` only ``supply`` (its torque-speed
    line); the others refuse a set field (``rules``). Defaults and sources:
    ``hardware.hobby_servo`` (SPEC section 10 or stated assumptions). Bounds keep a
    hobby servo: frames 1-1000 Hz (analog 50 Hz, digital up to a few hundred), a
    deadband up to 100 us, 2-50 us of pulse per degree (500-2500 us spans
    40-1000 deg ... 180 deg at 11.1), backlash up to 10 deg, gear friction below the
    supply's stall torque.
    """

    supply: Literal["4.8V", "6V"] = "4.8V"
    frame_rate_hz: float = Field(1.0 / hs.MG996R_FRAME_PERIOD, ge=1.0, le=1000.0)
    deadband_us: float = Field(hs.MG996R_DEADBAND_PULSE * 1e6, ge=0, le=100.0)
    pulse_us_per_deg: float = Field(hs.MG996R_PULSE_PER_RAD * 1e6 * math.pi / 180.0,
                                    ge=2.0, le=50.0)
    backlash_deg: float = Field(math.degrees(hs.MG996R_BACKLASH), ge=0, le=10.0)
    loop_gain_per_s: float = Field(hs.MG996R_LOOP_GAIN, gt=0, le=1e4)
    gear_friction_N_m: float = Field(hs.MG996R_GEAR_FRICTION, ge=0)
    reflected_inertia_kg_m2: float = Field(hs.MG996R_REFLECTED_INERTIA, ge=0, le=0.1)

    @model_validator(mode="after")
    def _friction_below_stall(self):
        stall = SERVO_SUPPLIES[self.supply]["stall_torque"]
        if not self.gear_friction_N_m < stall:
            raise ValueError(
                f"controller.servo.gear_friction_N_m: {self.gear_friction_N_m:g} N m is not "
                f"below the {self.supply} stall torque {stall:.3f} N m (the servo could "
                f"not move)")
        return self


class MpcFields(_Strict):
    """The linear MPC's settings (``controller.type: mpc`` or ``mpc_preview`` only;
    ``control.mpc``, ``control.mpc_link``).

    ``horizon_s``: prediction horizon [s] (assumption: 0.4 s, with which the ideal
    link's MPC reached +98.8 % on the C1 bump, notes/bound-mpc.md);
    ``step_s``: the QP's step [s], None: the control period (a whole multiple of it;
    with the mg996r a whole divisor of its 20 ms frame); ``input_weight``: weight on
    the (scaled) decision as a fraction of trace(Q) [-]; ``angle_weight``: on the link
    angle, same unit; ``soft_weight``: penalty on the soft bounds' normalised slack
    (rattle space |x1| <= y2_max, tyre x2 <= y3_max; quadratic, ``control.horizon_qp``),
    same unit; ``max_fallback_share``:
    the run fails (exit 1) when more of its calls than this fall back;
    ``on_overrun``: ``fallback`` (a solve whose CPU time exceeds the call period is not
    applied, as on a real controller: the run then depends on this machine's speed) or
    ``count`` (applied and counted: the run is deterministic); ``eps``: OSQP's
    absolute and relative tolerance [-]; ``servo_model`` (mg996r only): the hobby
    servo's QP model, ``torque`` (the default, ``control.design.DEFAULT_SERVO_MODEL``:
    the servo's torque-driven loop with its inertia and load droop) or ``first_order``
    (the inertia- and load-free loop; worse on every shipped file on both models:
    notes/bound-mpc.md); ``cost``: the outputs' cost at each QP step's start
    (``sampled``) or their mean square over the step (``integrated``; control/qp_model.py).
    """

    horizon_s: float = Field(0.4, gt=0, le=2.0)
    step_s: float | None = Field(None, gt=0)
    input_weight: float = Field(1e-6, ge=0)
    angle_weight: float = Field(1e-6, ge=0)
    soft_weight: float = Field(1e4, gt=0)
    max_fallback_share: float = Field(0.05, ge=0, le=1)
    on_overrun: Literal["fallback", "count"] = "fallback"
    eps: float = Field(1e-5, gt=0, le=1e-2)
    servo_model: Literal["first_order", "torque"] | None = None
    cost: Literal["sampled", "integrated"] = "sampled"


class ControllerSpec(_Strict):
    type: Literal["passive", "lqr", "lqr_filter_aware", "mpc", "mpc_preview"] = "passive"
    weights: Weights = Weights(r1=1.0, r2=1.0, r3=1.0)
    # Plant LQR only (synthesis.design_lqr): extra weight on the body velocity, as a
    # fraction of trace(Q): moves the cost's invariant zero at s = 0 into the left
    # half plane (SPEC section 4).
    regularisation: float = Field(1e-6, ge=0)
    # Filter-aware design only (synthesis.filter_aware_lqr): weight on the link
    # angle deviation q_a [1/rad^2] and on the link speed command r_v [s^2/rad^2];
    # None takes the design's defaults (r2 Gamma^2 and r1 (c_eq Gamma/m_s)^2).
    link_stroke_weight: float | None = Field(None, gt=0)
    command_weight: float | None = Field(None, gt=0)
    cutoff_hz: float = Field(0.7, gt=0)
    # Link rotation from its minimal state [deg]; must contain the nominal angle.
    link_range_deg: tuple[float, float] = (20.0, 160.0)
    # "servo" was renamed "servo_ideal" (refused with a message naming the new names).
    actuator: Literal["ideal", "servo_ideal", "dc_thesis", "dc_datasheet",
                      "mg996r"] = "mg996r"
    # The MG996R's parameters: mg996r uses them all, servo_ideal only the supply.
    servo: ServoSpec = ServoSpec()
    # dc_* only: counts per motor turn of the encoder the DC motor's position loop
    # reads (hardware.dc_motor.DC_ENCODER_COUNTS, an assumption); null: the exact angle.
    dc_encoder_counts_per_rev: int | None = Field(DC_ENCODER_COUNTS, gt=0, le=2**24)
    control_dt_s: float | None = Field(None, gt=0)
    # Limit on the SAVGS block's link speed command [rad/s]; None: the actuator's
    # no-load speed (no limit for the ideal actuator).
    command_speed_limit_rad_s: float | None = Field(None, gt=0)
    # actuator: ideal only: the ideal link's speed limit [rad/s], the limit a run is
    # judged against and the MPC's and the bound's plans stay within (the ideal link
    # follows any command; the SAVGS block is not capped by it); None: the MG996R's
    # 6.16 rad/s at 4.8 V (SPEC section 10), against which an ideal run is checked.
    ideal_speed_limit_rad_s: float | None = Field(None, gt=0)
    # The controller's state: the model's exact state (measured), or the sensors'
    # readings through the steady-state Kalman filter (estimated, control.estimator).
    state: Literal["measured", "estimated"] = "estimated"
    estimator: EstimatorFields = EstimatorFields()
    # MPC only (control.mpc_link): its settings; mpc_preview: the road over the next
    # preview_s [s] enters the prediction (at most the horizon), read with a seeded
    # Gaussian error of preview_noise_m [m] on each height (a look-ahead sensor).
    mpc: MpcFields = MpcFields()
    preview_s: float | None = Field(None, gt=0)
    preview_noise_m: float = Field(0.0, ge=0)

    @field_validator("actuator", mode="before")
    @classmethod
    def _renamed(cls, v):
        if v == "servo":
            raise ValueError("'servo' was renamed 'servo_ideal' (the idealised MG996R); "
                             "'mg996r' is the realistic hobby servo")
        return v

    @field_validator("link_range_deg", mode="before")
    @classmethod
    def _pair(cls, v):
        # YAML gives a list; strict mode takes only a tuple (the items stay strict).
        return tuple(v) if isinstance(v, list) else v

    @field_validator("link_range_deg")
    @classmethod
    def _range(cls, v):
        return check_link_range_deg(v)



class AccelerometerFields(_Strict):
    """The body accelerometer (defaults: ``hardware.sensors.REALISTIC``)."""

    noise_density_m_s2_per_sqrt_hz: float = Field(
        _REAL.accelerometer.noise_density, ge=0)
    bias_m_s2: float = _REAL.accelerometer.bias
    # None: no low pass of its own.
    bandwidth_hz: float | None = Field(_REAL.accelerometer.bandwidth_hz, gt=0)
    filter_order: Literal[1, 2] = _REAL.accelerometer.filter_order


class TravelFields(_Strict):
    """The travel sensor z_s - z_u through an ADC (defaults: ``REALISTIC``)."""

    noise_std_m: float = Field(_REAL.travel.noise_std, ge=0)
    range_m: float = Field(_REAL.travel.range_m, gt=0)
    # None: not quantised.
    adc_bits: int | None = Field(_REAL.travel.adc_bits, ge=1, le=32)


class LinkAngleFields(_Strict):
    """The link angle's encoder (defaults: ``REALISTIC``)."""

    # None: not quantised.
    encoder_bits: int | None = Field(_REAL.link_angle.encoder_bits, ge=1, le=32)
    noise_std_rad: float = Field(_REAL.link_angle.noise_std, ge=0)


class SensorsSpec(_Strict):
    """The sensors as a mapping: each field not given takes the realistic set's value."""

    accelerometer: AccelerometerFields = AccelerometerFields()
    travel: TravelFields = TravelFields()
    link_angle: LinkAngleFields = LinkAngleFields()
    # Control periods between a reading and its use.
    delay_samples: int = Field(_REAL.delay_samples, ge=0, le=1000)
    # An accelerometer on the wheel hub (SPEC section 10's optional one; the realistic
    # set's, of the body's part class); null: none.
    wheel_accelerometer: AccelerometerFields | None = AccelerometerFields()


class VehicleGeometry(_Strict):
    """Optional overrides of the corner's geometry, in the vehicle file's fields and
    units (mm, deg; ``vehicle/data/c1.yaml``, ``vehicle.schema.GEOMETRY_FIELDS``).

    Set ones replace the configuration's values and the whole corner is revalidated
    as a vehicle file with those values would be (``files.vehicle_with_geometry``: the
    schema's rules, the wishbone loop closing over the arm's travel, a static
    equilibrium at the link's minimal state, the stroke rising over the link's case-1
    range); a refusal names ``vehicle.geometry.<field>``. The static pose stays the
    file's alpha_la_eq_deg (the strut's free length follows the geometry), so the
    kinematics, Gamma tables, linear model and the rig all follow from the changed
    corner (``runner.configuration_for``).
    """

    l_sl_mm: float | None = None           # single-link length |FG| [mm]
    alpha_sl_min_deg: float | None = None  # link's minimal-state angle to horizontal [deg]
    dg_y_mm: float | None = None           # link pivot G relative to D, y [mm]
    dg_z_mm: float | None = None           # link pivot G relative to D, z [mm]
    bc_mm: float | None = None             # upper arm C->B [mm]
    ad_mm: float | None = None             # lower arm D->A [mm]
    ab_mm: float | None = None             # knuckle A->B [mm]
    theta_f_deg: float | None = None       # angle of AB to the knuckle axis [deg]
    dj_mm: float | None = None             # strut mount E along the lower arm [mm]
    ej_mm: float | None = None             # strut mount E below the lower arm [mm]
    ai_y_mm: float | None = None           # wheel centre I in the knuckle frame, y [mm]
    ai_z_mm: float | None = None           # wheel centre I in the knuckle frame, z [mm]
    cd_y_mm: float | None = None           # upper-arm pivot C relative to D, y [mm]
    cd_z_mm: float | None = None           # upper-arm pivot C relative to D, z [mm]
    nominal_link_deg: float | None = None  # nominal link rotation from minimal state [deg]

    def changes(self) -> dict[str, float]:
        """The set fields (vehicle-file field -> value), in declaration order."""
        return {k: v for k, v in self.model_dump().items() if v is not None}


class VehicleOverrides(_Strict):
    """Optional overrides of Table 3.1 values (SI units) and of the geometry
    (``geometry``: the vehicle file's units)."""

    m_s_kg: float | None = Field(None, gt=0)
    m_u_kg: float | None = Field(None, gt=0)
    k_sus_N_per_m: float | None = Field(None, gt=0)
    c_sus_Ns_per_m: float | None = Field(None, ge=0)
    k_t_N_per_m: float | None = Field(None, gt=0)
    c_t_Ns_per_m: float | None = Field(None, ge=0)
    geometry: VehicleGeometry = VehicleGeometry()



#: The rig's default rail friction [N]: an assumption (no measurement of the rig's
#: linear bearings exists): 1 % of the chassis's weight (0.5 kg x 9.81 m/s^2), the
#: order of a pair of sealed linear ball bushings on their rods. The breakdown
#: (``savgs-rig breakdown``) shows what it costs.
RAIL_COULOMB_DEFAULT_N = 0.05


class FrictionSpec(_Strict):
    """Friction on the multibody rig (issue: hardware the verdict can stand on).

    ``strut``: ``none`` (the frictionless, validated rig: viscous c_sus only) or
    ``table_2_2`` (Coulomb plus viscous, fitted to Table 2.2's three drop tests:
    ``vehicle.configuration.strut_friction_from_test``, 0.425 N + 28.9 N s/m in place
    of the averaged 42.26 N s/m). ``rail_coulomb_N``: dry friction of the chassis's
    linear bearings [N], an assumption (no measurement exists).

    Unset (None), each takes the hardware's own: on the rig with the realistic servo
    (``controller.actuator: mg996r``, which drives the link through its physical
    servo, so the friction can stick) the realistic friction (``table_2_2`` and
    :data:`RAIL_COULOMB_DEFAULT_N`); with the idealised actuators (the link imposed
    kinematically: stiff friction against it opens the wishbone loop,
    notes/hardware-friction.md) none, as on the linear model (which has no dry
    friction and refuses a friction set explicitly). :meth:`applied` says what a run
    applies; the summary records that.
    """

    strut: Literal["none", "table_2_2"] | None = None
    # The strut's Coulomb level [N] in place of the fit's 0.425 N (``table_2_2`` only):
    # the fit's intercept is 0.425 +- 0.099 N (one standard error, one degree of
    # freedom), so a study of the verdict against it needs the level as a field.
    strut_coulomb_N: float | None = Field(None, ge=0, le=10.0)
    rail_coulomb_N: float | None = Field(None, ge=0, le=10.0)

    @model_validator(mode="after")
    def _coulomb_needs_the_fit(self):
        if self.strut_coulomb_N is not None and self.strut == "none":
            raise ValueError("friction.strut_coulomb_N: not used with friction.strut=none "
                             "(it sets the Coulomb level of the table_2_2 fit); remove it")
        return self

    def applied(self, model: str, actuator: str) -> tuple[str, float]:
        """(strut, rail Coulomb force [N]) a run of ``model`` with ``actuator`` applies."""
        if model != "multibody":
            return "none", 0.0
        real = actuator == "mg996r"
        strut = ("table_2_2" if real else "none") if self.strut is None else self.strut
        rail = ((RAIL_COULOMB_DEFAULT_N if real else 0.0) if self.rail_coulomb_N is None
                else self.rail_coulomb_N)
        return strut, rail

    @property
    def explicit(self) -> bool:
        """Friction set in the file (not none): the linear model refuses it."""
        return (self.strut not in (None, "none") or self.strut_coulomb_N is not None
                or self.rail_coulomb_N not in (None, 0.0))


class ComfortSpec(_Strict):
    """How the comfort measures read the mini rig (``results/comfort.py``).

    ``length_scale``: lambda [-], the rig as a model of a full-size car (rig lengths
    over a car's): with it the summary adds ``rms.body_acc_wk_scaled``, Wk weighting
    the rig's frequency f at f sqrt(lambda) (Froude similarity). For a road that has
    no length scale of its own (bump, highway, sine, a profile over time), refused on
    one that has (ISO 8608, a profile over distance: its stated ``road.length_scale``
    is the one source, and left unstated it is a full-scale road). Unset, and no road
    scale stated: no scaled key.
    """

    length_scale: float | None = Field(None, gt=0, le=1.0)


class Scenario(_Strict):
    name: str = Field(min_length=1)
    description: str = ""
    # C1, C2 or a path to a vehicle file (load_scenario resolves one relative to the
    # scenario file; here it is relative to the working directory).
    configuration: str = Field(min_length=1)
    model: Literal["linear", "multibody"] = "linear"
    duration_s: float = Field(gt=0)
    timestep_s: float = Field(gt=0)
    seed: int = Field(0, ge=0, le=MAX_SEED)
    road: RoadSpec
    controller: ControllerSpec = ControllerSpec()
    vehicle: VehicleOverrides = VehicleOverrides()
    # The rig's friction (multibody only; the linear model refuses a non-default one).
    friction: FrictionSpec = FrictionSpec()
    # Equivalent stiffness of the linear model (the plant, and the design model of
    # an active run on either model). The rig has the full stiffness physically,
    # so a passive multibody run does not use it.
    k_eq_form: Literal["simple", "full"] = "simple"
    # What the controller's sensors are (hardware.sensors): ideal, realistic (with a
    # wheel accelerometer), realistic_body (without), ideal_wheel, or a mapping of
    # each sensor's parameters. Read only with controller.state: estimated.
    sensors: Literal["ideal", "realistic", "realistic_body", "ideal_wheel"] | SensorsSpec = \
        "realistic"
    # The comfort measures' frequency scaling (ComfortSpec).
    comfort: ComfortSpec = ComfortSpec()
    # The vehicle file loaded by the last validation (None for C1/C2).
    _vehicle_file: VehicleFile | None = PrivateAttr(None)

    @field_validator("name")
    @classmethod
    def _name(cls, v: str):
        if len(v) > MAX_NAME_CHARS:
            raise ValueError(f"{len(v)} characters, more than {MAX_NAME_CHARS}")
        if not v.isprintable():
            bad = next(c for c in v if not c.isprintable())
            raise ValueError(f"control character {bad!r} not allowed")
        return v

    @field_validator("configuration")
    @classmethod
    def _configuration(cls, v: str):
        if v in SHIPPED or is_vehicle_path(v):
            return v
        raise ValueError(f"unknown value; valid: {', '.join(CONFIGURATION_CHOICES)}")

    @model_validator(mode="after")
    def _checks(self):
        if self.road.type == "profile":
            self.road._load()
        cfg = self.base_configuration if self.configuration in SHIPPED \
            else self._load_vehicle_file()
        if self.vehicle.geometry.changes():
            cfg = self.vehicle_configuration
        check_scenario(self, math.degrees(cfg.nominal_link))
        if self.comfort.length_scale is not None and self._road_length_scale() is not None:
            raise ValueError(
                f"comfort.length_scale: the road states its own length_scale "
                f"({self.road.length_scale:g}), which the scaled comfort measure uses "
                f"(one source); remove comfort.length_scale")
        if self.comfort.length_scale is not None and self._road_has_scale():
            # left at its default: a full-scale road (lambda 1), not the rig's model
            raise ValueError(
                "comfort.length_scale: this road has a length scale of its own "
                "(road.length_scale, default 1: full scale); scale the road with "
                "road.length_scale, which the scaled comfort measure then uses, and "
                "remove comfort.length_scale")
        return self

    def _road_has_scale(self) -> bool:
        """The road has a ``length_scale`` field that applies (ISO 8608; a profile over
        distance), stated or not."""
        r = self.road
        return r.type == "iso8608" or (r.type == "profile" and r.profile.over == "distance")

    def _road_length_scale(self) -> float | None:
        """``road.length_scale`` where the scenario states one (None if left default)."""
        r = self.road
        if r.type in ("iso8608", "profile") and "length_scale" in r.model_fields_set:
            return r.length_scale
        return None

    @property
    def comfort_length_scale(self) -> tuple[float, str] | None:
        """(lambda, the field it came from) of the scaled comfort measure: the road's
        stated ``length_scale``, else ``comfort.length_scale``; None when neither is
        stated (then no scaled key: none guessed)."""
        lam = self._road_length_scale()
        if lam is not None:
            return lam, "road.length_scale"
        if self.comfort.length_scale is not None:
            return self.comfort.length_scale, "comfort.length_scale"
        return None

    def _load_vehicle_file(self) -> Configuration:
        try:
            loaded = load_vehicle_file(self.configuration)
        except VehicleFileError as exc:
            raise ValueError(f"configuration: {exc}") from None
        self._vehicle_file = loaded
        return loaded.configuration

    @property
    def vehicle_file(self) -> VehicleFile | None:
        """The vehicle file this scenario names, as loaded when it was validated
        (None for ``C1``/``C2``)."""
        if self.configuration in SHIPPED:
            return None
        loaded = self._vehicle_file
        if loaded is None or loaded.path != self.configuration:
            # A copy made without validation (model_copy) names another file.
            loaded = load_vehicle_file(self.configuration)
        return loaded

    @property
    def base_configuration(self) -> Configuration:
        """The vehicle this scenario names, before its ``vehicle`` overrides (SI)."""
        if self.configuration in SHIPPED:
            return CONFIGURATIONS[self.configuration]
        return self.vehicle_file.configuration

    @property
    def vehicle_configuration(self) -> Configuration:
        """The vehicle with its ``vehicle.geometry`` overrides applied (SI; the base
        configuration when none is set). ValueError naming ``vehicle.geometry.<field>``
        for a corner that cannot be built (raised when the scenario is validated)."""
        changes = self.vehicle.geometry.changes()
        if not changes:
            return self.base_configuration
        data = (SHIPPED_DATA[self.configuration] if self.configuration in SHIPPED
                else self.vehicle_file.data)
        return _with_geometry(data, tuple(changes.items()))

    @property
    def control_dt(self) -> float:
        """Control period [s]: controller.control_dt_s, else the whole multiple of the
        step nearest 1 ms (every step if the step is longer)."""
        if self.controller.control_dt_s is not None:
            return self.controller.control_dt_s
        ratio = DEFAULT_CONTROL_DT_S / self.timestep_s
        if not ratio < 2.0**52:  # a step of ~1e-19 s or less: 1 ms is the nearest multiple
            return DEFAULT_CONTROL_DT_S
        return max(1, round(ratio)) * self.timestep_s

