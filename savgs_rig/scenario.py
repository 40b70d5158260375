"""Scenario files: YAML, safely loaded, validated once with pydantic.

A scenario is data: it is read with a restricted ``yaml.SafeLoader`` and
``--set`` values are parsed as YAML scalars the same way, so nothing in a file
or on the command line can make the program run code.

The boundary: every bad input becomes a :class:`ScenarioError` whose message is
one line of at most :data:`MAX_MESSAGE_CHARS` characters naming the file and the
field (values quoted in it are cut to :data:`QUOTE_CHARS`); closed sets list
their valid choices. Refused, besides wrong fields and values:

* files that are not regular files (directories, FIFOs, devices: never opened),
  larger than :data:`MAX_FILE_BYTES` (checked before reading), binary, not UTF-8;
* YAML with duplicate keys, nested deeper than :data:`MAX_YAML_DEPTH`, or whose
  aliases expand past :data:`MAX_YAML_NODES` nodes (the "billion laughs");
* non-finite numbers, bools or strings where numbers belong (strict types; an
  int is fine for a float), seeds outside 0..2^63-1;
* physics steps outside the range a model is validated for, control periods and
  road sample times that do not fit the step or the run, link ranges without the
  nominal link angle, settings the chosen design or model ignores, and runs whose
  per-step arrays would need more than :data:`MEMORY_CAP_BYTES`
  (:func:`memory_estimate_bytes`).
"""

from __future__ import annotations

import copy
import math
import os
import re
import stat
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from savgs_rig.errors import ScenarioError
from savgs_rig.vehicle.configuration import CONFIGURATIONS

MODELS = ("linear", "multibody")
ROAD_TYPES = ("bump", "highway", "sine")
CONTROLLER_TYPES = ("passive", "lqr", "lqr_filter_aware")
ACTUATORS = ("ideal", "servo", "dc_thesis", "dc_datasheet")
DEFAULT_CONTROL_DT_S = 1e-3  # 1 kHz unless the scenario says otherwise

QUOTE_CHARS = 60             # a value quoted in a message (repr, cut with "...")
MAX_SOURCE_CHARS = 120       # the file name in a message (its tail when longer)
MAX_FILE_BYTES = 256 * 1024  # a scenario file (the shipped ones are < 6 KiB)
MAX_YAML_NODES = 10_000      # nodes of one document after alias expansion (~60 used)
MAX_YAML_DEPTH = 32          # nesting of one document (4 used)
MAX_NAME_CHARS = 120
MAX_SEED = 2**63 - 1         # numpy's PCG64 takes any int; 63 bits are plenty

# Physics steps a model is validated for [s].
# Multibody: notes/validation-multibody.md's timestep study covered 1e-4 .. 1e-3 s.
# Coarser than 1 ms the wishbone loop residual passes 1 um (1.5-1.7 um at 1 ms
# already, 1 ms keeps the 1 % agreement with the finer steps; coarser steps
# were not studied and fail). Finer than 1e-4 s nothing was validated (and a 6 s
# run would take over a million MuJoCo steps). The rig samples every
# MULTIBODY_SAMPLE_DT_S, so its step must divide that.
MULTIBODY_TIMESTEP_S = (1e-4, 1e-3)
MULTIBODY_SAMPLE_DT_S = 1e-3  # simulate_multibody's sample_dt, as runner runs the rig
# Linear: the ZOH discretisation is exact for any step, but the step is also the
# sample time of every signal, the control period's floor and (by default) the
# highway's hold time. 5 ms is a tenth of the period of the fastest mode of the
# shipped vehicle (wheel hop, 17-20 Hz): coarser, the trace cannot resolve wheel
# hop (rms and peaks of tyre deflection and body acceleration are undersampled).
LINEAR_MAX_TIMESTEP_S = 5e-3

MEMORY_CAP_BYTES = 2 * 1024**3  # per-step arrays of one run (memory_estimate_bytes)


def _q(value: Any) -> str:
    """repr of a value for a message, cut to QUOTE_CHARS characters."""
    try:
        r = repr(value) if not isinstance(value, (dict, list, tuple)) else _short_repr(value)
    except Exception:  # a value whose repr fails (huge int, ...)
        r = f"<{type(value).__name__}>"
    return r if len(r) <= QUOTE_CHARS else r[: QUOTE_CHARS - 3] + "..."


def _short_repr(value: Any, budget: int = QUOTE_CHARS + 1) -> str:
    """repr of a container without building all of it (aliases may share subtrees)."""
    out: list[str] = []
    size = 0

    def emit(s: str) -> bool:
        nonlocal size
        out.append(s)
        size += len(s)
        return size < budget

    def walk(v, depth) -> bool:
        if depth > MAX_YAML_DEPTH:
            return emit("...")
        if isinstance(v, dict):
            if not emit("{"):
                return False
            for i, (k, x) in enumerate(v.items()):
                if (i and not emit(", ")) or not walk(k, depth + 1) or not emit(": ") \
                        or not walk(x, depth + 1):
                    return False
            return emit("}")
        if isinstance(v, (list, tuple)):
            if not emit("["):
                return False
            for i, x in enumerate(v):
                if (i and not emit(", ")) or not walk(x, depth + 1):
                    return False
            return emit("]")
        r = repr(v) if not isinstance(v, int) or abs(v) < 10**QUOTE_CHARS else "<int>"
        return emit(r[:budget])

    walk(value, 0)
    return "".join(out)


def _src(source: str) -> str:
    """The file name for a message: its tail when it is long."""
    source = str(source)
    if len(source) > MAX_SOURCE_CHARS:
        return "..." + source[-(MAX_SOURCE_CHARS - 3):]
    return source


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


RoadSpec = Annotated[BumpRoad | HighwayRoad | SineRoad, Field(discriminator="type")]


class Weights(_Strict):
    """LQR output weights of J = E[r1 y1^2 + r2 y2^2 + r3 y3^2] (eq. 3.48)."""

    r1: float = Field(ge=0)
    r2: float = Field(ge=0)
    r3: float = Field(ge=0)


class ControllerSpec(_Strict):
    type: Literal["passive", "lqr", "lqr_filter_aware"] = "passive"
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
    actuator: Literal["ideal", "servo", "dc_thesis", "dc_datasheet"] = "servo"
    control_dt_s: float | None = Field(None, gt=0)
    # Limit on the SAVGS block's link speed command [rad/s]; None: the actuator's
    # no-load speed (no limit for the ideal actuator).
    command_speed_limit_rad_s: float | None = Field(None, gt=0)

    @field_validator("link_range_deg", mode="before")
    @classmethod
    def _pair(cls, v):
        # YAML gives a list; strict mode takes only a tuple (the items stay strict).
        return tuple(v) if isinstance(v, list) else v

    @field_validator("link_range_deg")
    @classmethod
    def _range(cls, v):
        lo, hi = v
        if not (0.0 <= lo < hi <= 180.0):
            raise ValueError(f"must satisfy 0 <= low < high <= 180 deg, got [{lo:g}, {hi:g}]")
        return v


# Controller fields a design does not use: set explicitly, they are refused.
IGNORED_BY_DESIGN = {
    "lqr": ("link_stroke_weight", "command_weight"),
    "lqr_filter_aware": ("regularisation",),
}


class VehicleOverrides(_Strict):
    """Optional overrides of Table 3.1 values (SI units)."""

    m_s_kg: float | None = Field(None, gt=0)
    m_u_kg: float | None = Field(None, gt=0)
    k_sus_N_per_m: float | None = Field(None, gt=0)
    c_sus_Ns_per_m: float | None = Field(None, ge=0)
    k_t_N_per_m: float | None = Field(None, gt=0)
    c_t_Ns_per_m: float | None = Field(None, ge=0)


def _whole_multiple(big: float, small: float) -> tuple[bool, float]:
    ratio = big / small
    if not math.isfinite(ratio):
        return False, ratio
    if ratio > 2.0**52:  # no float tells a whole ratio here; the memory cap refuses it
        return True, ratio
    return ratio >= 1 - 1e-9 and abs(ratio - round(ratio)) <= 1e-6 * ratio, ratio


class Scenario(_Strict):
    name: str = Field(min_length=1)
    description: str = ""
    configuration: Literal["C1", "C2"]
    model: Literal["linear", "multibody"] = "linear"
    duration_s: float = Field(gt=0)
    timestep_s: float = Field(gt=0)
    seed: int = Field(0, ge=0, le=MAX_SEED)
    road: RoadSpec
    controller: ControllerSpec = ControllerSpec()
    vehicle: VehicleOverrides = VehicleOverrides()
    # Equivalent stiffness of the linear model (the plant, and the design model of
    # an active run on either model). The rig has the full stiffness physically,
    # so a passive multibody run does not use it.
    k_eq_form: Literal["simple", "full"] = "simple"

    @field_validator("name")
    @classmethod
    def _name(cls, v: str):
        if len(v) > MAX_NAME_CHARS:
            raise ValueError(f"{len(v)} characters, more than {MAX_NAME_CHARS}")
        if not v.isprintable():
            bad = next(c for c in v if not c.isprintable())
            raise ValueError(f"control character {bad!r} not allowed")
        return v

    @model_validator(mode="after")
    def _checks(self):
        dt, dur, c = self.timestep_s, self.duration_s, self.controller
        if dt > dur:
            raise ValueError(f"timestep_s: must not exceed duration_s ({dt:g} > {dur:g})")
        if self.model == "multibody":
            lo, hi = MULTIBODY_TIMESTEP_S
            if dt > hi * (1 + 1e-9):
                raise ValueError(
                    f"timestep_s: {dt:g} s is coarser than the {hi:g} s the multibody rig is "
                    f"validated for (coarser, its wishbone loop residual passes 1 um)")
            if dt < lo * (1 - 1e-9):
                raise ValueError(
                    f"timestep_s: {dt:g} s is finer than the {lo:g} s the multibody rig's "
                    f"timestep study covered (not validated there)")
            ok, ratio = _whole_multiple(MULTIBODY_SAMPLE_DT_S, dt)
            if not ok:
                raise ValueError(
                    f"timestep_s: the multibody rig samples every {MULTIBODY_SAMPLE_DT_S:g} s; "
                    f"the step must divide it ({MULTIBODY_SAMPLE_DT_S:g} / {dt:g} = {ratio:.6g})")
        elif dt > LINEAR_MAX_TIMESTEP_S * (1 + 1e-9):
            raise ValueError(
                f"timestep_s: {dt:g} s is coarser than the {LINEAR_MAX_TIMESTEP_S:g} s the linear "
                f"model allows (a tenth of the wheel-hop period: coarser, the trace "
                f"cannot resolve it)")
        if self.road.type == "highway" and self.road.sample_dt_s is not None:
            ok, ratio = _whole_multiple(self.road.sample_dt_s, dt)
            if not ok:
                raise ValueError(
                    f"road.sample_dt_s: must be a whole multiple of timestep_s "
                    f"({self.road.sample_dt_s:g} / {dt:g} = {ratio:.6g})")
            if self.road.sample_dt_s > dur:
                raise ValueError(f"road.sample_dt_s: must not exceed duration_s "
                                 f"({self.road.sample_dt_s:g} > {dur:g})")
        cdt = c.control_dt_s
        if cdt is not None:
            ok, ratio = _whole_multiple(cdt, dt)
            if not ok:
                raise ValueError(f"controller.control_dt_s: must be a whole multiple of "
                                 f"timestep_s ({cdt:g} / {dt:g} = {ratio:.6g})")
        if (cdt is not None or c.type != "passive") and self.control_dt > dur * (1 + 1e-9):
            what = "controller.control_dt_s" if cdt is not None else \
                "controller.control_dt_s (default: the step multiple nearest 1 ms)"
            raise ValueError(f"{what}: the control period {self.control_dt:g} s is longer "
                             f"than duration_s {dur:g}: the controller would never act")
        nominal = math.degrees(CONFIGURATIONS[self.configuration].nominal_link)
        lo, hi = c.link_range_deg
        if not lo < nominal < hi:
            raise ValueError(f"controller.link_range_deg: [{lo:g}, {hi:g}] must contain the "
                             f"nominal link angle {nominal:g} deg strictly inside (the link "
                             f"starts there and the design is made about it)")
        for fld in IGNORED_BY_DESIGN.get(c.type, ()):
            # null is "not set" (the design's default), e.g. --set controller.command_weight=null
            if fld in c.model_fields_set and getattr(c, fld) is not None:
                raise ValueError(f"controller.{fld}: not used by controller type {c.type!r}; "
                                 f"remove it (it would be recorded but not applied)")
        if self.model == "multibody" and c.type == "passive" and \
                "k_eq_form" in self.model_fields_set:
            raise ValueError("k_eq_form: not used by a passive multibody run (the rig has the "
                             "full stiffness physically); remove it")
        est = memory_estimate_bytes(self)
        if est > MEMORY_CAP_BYTES:
            raise ValueError(
                f"timestep_s: {self.duration_s / dt:.3g} steps over duration_s {dur:g} need an "
                f"estimated {est:.3g} bytes ({est / 2**30:.3g} GiB) of per-step arrays, more "
                f"than the {MEMORY_CAP_BYTES / 2**30:g} GiB cap")
        return self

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


# Bytes of the per-step arrays of one run (memory_estimate_bytes). A float64 is 8 B;
# a Python float in a list 32 B (24 B object + 8 B slot).
_F8 = 8
# linear_sim.simulate_linear, per physics step (n + 1 samples):
#   t, z_r, w, S (6 columns), U, acc, dz_r, tyre_force, susp_defl = 14 float64, plus
#   2 for the temporaries while acc and tyre_force are formed, plus 6 for the peak
#   of linear_sim.end_stops' temporaries (arm angle, link angle, F and E
#   coordinates, strut length; measured: 8 s at 0.2 ms went from ratio 0.84 to 1.02).
_LINEAR_PER_STEP = (14 + 2 + 6) * _F8
# ... active, LinkDrive.fill: the index map (2 int64) and the 7 drive signals put
# on the step grid, and link_power = 10 float64 per step.
_LINEAR_ACTIVE_PER_STEP = 10 * _F8
# LinkDrive per control step: the row list (a 7-tuple, 96 B, of 5 float objects,
# 24 B each, and its 8 B slot: 224 B) and two array copies of it (arrays() in fill
# and in diagnostics, 7 float64 each).
_DRIVE_PER_CONTROL = 224 + 2 * 7 * _F8
# WhiteNoiseHighway.samples() and height(), per road sample (each call draws them
# again): the normal draws, their scaled copy, the cumulative sum and the heights
# at the samples = 4 float64.
_ROAD_PER_SAMPLE = 4 * _F8
# ... and per evaluation point of height(t)/velocity(t): t/dt, its floor, the
# int64 index, the clipped index, z_k[k], w[k] and the product = 7 float64.
_ROAD_PER_POINT = 7 * _F8
# multibody.simulate_multibody, per sample (every MULTIBODY_SAMPLE_DT_S):
#   sensordata (33 float64), and in _to_trace and the loop check t, z_s, z_u,
#   body_acc, tyre_force, susp_defl, loop residual (twice), patch, slide,
#   penetration, tyre_defl, strut_defl, z_r and dz_r formulas = 15 float64, plus
#   about 10 temporaries (the loop residual's 3-vector differences and norms).
_MB_SENSORS = 33
_MB_PER_SAMPLE = (_MB_SENSORS + 15 + 10) * _F8
# ... the cam exciter's road height and velocity from the cam angle: 2 float64.
_MB_CAM_PER_SAMPLE = 2 * _F8
# ... active: link_cmd, torque, link_angle, link_angle_cmd (and its hold's
# index arrays, 3), link_power, stroke (and 3 temporaries), strut_defl, and
# RigController.finish: the end-stop snap, the control index (and 2 temporaries),
# u_star, Gamma(angle), u, link_angle_cmd, lqr_state (4) = 26 float64.
_MB_ACTIVE_PER_SAMPLE = 26 * _F8
# RigController per control step: times (32 B), the state 4-tuple (72 B + 4 floats
# 96 B + slot 8 B), its array (4 float64), the time array (1 float64) and the drive.
_MB_PER_CONTROL = 32 + 176 + 5 * _F8 + _DRIVE_PER_CONTROL
# Per chunk (the gcd of the sample and control periods): tau, target, speed
# (3 float64) and their two lists (2 x 32 B).
_MB_PER_CHUNK = 3 * _F8 + 2 * 32
# Per pose (every 10th sample): the pose buffers (9 bodies x (3 + 4), 8 sites x 3)
# and their per-body copies in _poses (about as many again) = 174 float64.
_MB_PER_POSE = 2 * (9 * 7 + 8 * 3) * _F8


def memory_breakdown(scn: Scenario) -> dict[str, float]:
    """Estimated bytes of the per-step arrays one run of ``scn`` allocates, by item.

    Counted: the arrays whose length grows with the run (per physics step, sample,
    control step, road sample), each at 8 B per float64 and 32 B per Python float
    kept in a list; see the ``_*_PER_*`` constants above for which arrays. Not
    counted: fixed costs (the interpreter, numpy, MuJoCo's model and data, about
    100-150 MB) and the recording (written by a helper process). Computed in
    floats from the scenario's numbers alone, so it is cheap and never overflows.
    """
    dur, dt = scn.duration_s, scn.timestep_s
    active = scn.controller.type != "passive"
    controls = dur / scn.control_dt + 2 if active else 0.0
    out: dict[str, float] = {}
    if scn.model == "linear":
        points = dur / dt + 1
        out["linear per-step arrays"] = points * _LINEAR_PER_STEP
        if active:
            out["controller per-step arrays"] = points * _LINEAR_ACTIVE_PER_STEP
            out["controller per-control-step rows"] = controls * _DRIVE_PER_CONTROL
        road_points = points
    else:
        samples = dur / MULTIBODY_SAMPLE_DT_S + 1
        out["multibody per-sample arrays"] = samples * (
            _MB_PER_SAMPLE + (_MB_CAM_PER_SAMPLE if scn.road.exciter == "cam" else 0))
        n_sample = max(1, round(MULTIBODY_SAMPLE_DT_S / dt))
        n_ctrl = max(1, round(scn.control_dt / dt)) if active else n_sample
        chunks = dur / (math.gcd(n_sample, n_ctrl) * dt) + 1
        out["multibody per-chunk targets"] = chunks * _MB_PER_CHUNK
        out["multibody poses"] = (samples / 10 + 1) * _MB_PER_POSE
        if active:
            out["controller per-sample arrays"] = samples * _MB_ACTIVE_PER_SAMPLE
            out["controller per-control-step rows"] = controls * _MB_PER_CONTROL
        road_points = max(chunks, samples)
    if scn.road.type == "highway":
        hold = scn.road.sample_dt_s or dt
        out["road: highway samples"] = (dur / hold + 2) * _ROAD_PER_SAMPLE
        out["road: highway evaluation"] = road_points * _ROAD_PER_POINT
    return out


def memory_estimate_bytes(scn: Scenario) -> float:
    """Estimated peak bytes of the per-step arrays of one run (from
    :func:`memory_breakdown`; compared with :data:`MEMORY_CAP_BYTES`).

    Measured (tracemalloc peak of ``runner.execute`` + ``runner.summarise``, the
    fixed costs subtracted; tests/test_scenario_properties.py checks a linear run
    stays within 0.9..1.4, measured 1.08 for 8 s at 0.2 ms):
    estimate / measured = 1.12 (linear, filter-aware LQR, 20 s at 0.2 ms: 22.5 MB
    against 20.1 MB), 1.13 (linear passive, same), 1.17 (linear highway, active,
    30 s at 0.2 ms: 41.3 / 35.4 MB), 0.97-0.99 (multibody passive bump, 8 and 40 s:
    the measurement includes the rig's ~1 MB of fixed allocations), 0.89-1.18
    (multibody active highway post, 3 and 12 s). Process RSS adds the fixed
    costs on top.
    """
    items = memory_breakdown(scn)
    road = sum(v for k, v in items.items() if k.startswith("road:"))
    run = sum(v for k, v in items.items() if not k.startswith("road:"))
    # The road is drawn and evaluated before the trace's arrays exist and its
    # temporaries are freed by then: the peak is the larger of the two phases.
    est = float(max(run, road))
    return est if math.isfinite(est) else math.inf


_CHOICES = {
    ("configuration",): tuple(CONFIGURATIONS),
    ("model",): MODELS,
    ("road", "type"): ROAD_TYPES,
    ("controller", "type"): CONTROLLER_TYPES,
    ("controller", "actuator"): ACTUATORS,
}


def _part(p) -> str:
    s = str(p) if not isinstance(p, str) else p
    return s if len(s) <= QUOTE_CHARS else s[: QUOTE_CHARS - 3] + "..."


def _loc_path(loc) -> str:
    # Drop the discriminator tag pydantic inserts ("road.bump.h_cam_m" -> "road.h_cam_m").
    parts = [_part(p) for i, p in enumerate(loc) if i == 0 or p not in ROAD_TYPES]
    return ".".join(parts)


def _format_error(err: dict) -> str:
    loc = tuple(err["loc"])
    path = _loc_path(loc)
    typ = err["type"]
    key = tuple(p for p in loc if p not in ROAD_TYPES)
    if typ in ("literal_error", "union_tag_invalid", "union_tag_not_found") or key in _CHOICES:
        if typ == "union_tag_not_found":
            return f"{path}.type: missing; valid: {', '.join(ROAD_TYPES)}"
        choices = _CHOICES.get(key) or _CHOICES.get(key + ("type",))
        if choices is not None and typ != "missing":
            got = err.get("input")
            if typ == "union_tag_invalid":
                got = err.get("ctx", {}).get("tag", got)
                path = f"{path}.type"
            return f"{path}: unknown value {_q(got)}; valid: {', '.join(choices)}"
    if typ == "extra_forbidden":
        return f"{path}: unknown field"
    if typ == "missing":
        return f"{path}: required field missing"
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    if not path:  # model-level check: the message names its fields
        return msg
    if "input" in err and typ != "value_error":
        return f"{path}: {msg} (got {_q(err['input'])})"
    return f"{path}: {msg}"


def validate_scenario(data: Any, source: str) -> Scenario:
    """Validate raw data into a :class:`Scenario`; ScenarioError names ``source``."""
    src = _src(source)
    if not isinstance(data, dict):
        kind = "empty" if data is None else type(data).__name__
        raise ScenarioError(f"{src}: expected a mapping of scenario fields, found {kind}")
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors()
        more = len(errors) - 1
        tail = f" (and {more} more error{'s' if more > 1 else ''})" if more else ""
        raise ScenarioError(f"{src}: {_format_error(errors[0])}{tail}") from None


_FILE_KINDS = (
    (stat.S_ISDIR, "is a directory, not a scenario file"),
    (stat.S_ISFIFO, "is a FIFO, not a regular file"),
    (stat.S_ISCHR, "is a character device, not a regular file"),
    (stat.S_ISBLK, "is a block device, not a regular file"),
    (stat.S_ISSOCK, "is a socket, not a regular file"),
)


def _kind_error(mode: int) -> str | None:
    for test, what in _FILE_KINDS:
        if test(mode):
            return what
    return None if stat.S_ISREG(mode) else "is not a regular file"


def read_scenario_text(path: str | Path) -> str:
    """Read a scenario file as text.

    ScenarioError for a missing file, anything but a regular file (directory,
    FIFO, device, socket: named as such and never opened), a file larger than
    :data:`MAX_FILE_BYTES` (its size checked before reading), binary or non-UTF-8
    content.
    """
    src = _src(str(path))
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise ScenarioError(f"{src}: scenario file not found") from None
    except NotADirectoryError:
        raise ScenarioError(f"{src}: scenario file not found (a parent is not a "
                            f"directory)") from None
    except (OSError, ValueError) as exc:
        raise ScenarioError(f"{src}: cannot read the scenario file "
                            f"({getattr(exc, 'strerror', None) or exc})") from None
    what = _kind_error(st.st_mode)
    if what:
        raise ScenarioError(f"{src}: {what}")
    if st.st_size > MAX_FILE_BYTES:
        raise ScenarioError(f"{src}: {st.st_size} bytes, more than the {MAX_FILE_BYTES} "
                            f"a scenario file may have")
    # O_NONBLOCK: should the path be swapped for a FIFO after the stat, opening it
    # does not block; fstat then refuses it.
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise ScenarioError(f"{src}: cannot read the scenario file "
                            f"({exc.strerror or exc})") from None
    with os.fdopen(fd, "rb") as f:
        what = _kind_error(os.fstat(fd).st_mode)
        if what:
            raise ScenarioError(f"{src}: {what}")
        raw = f.read(MAX_FILE_BYTES + 1)
    if len(raw) > MAX_FILE_BYTES:
        raise ScenarioError(f"{src}: more than the {MAX_FILE_BYTES} bytes a scenario file "
                            f"may have")
    if b"\x00" in raw:
        raise ScenarioError(f"{src}: not a text file (binary content)")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{src}: not UTF-8 text ({exc.reason} at byte {exc.start})") \
            from None


class _DocumentError(Exception):
    """A YAML document the scenario loader refuses (message without the file)."""


class _Loader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys in a mapping."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue  # "<<: *base" merges; explicit keys override merged ones
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:
                    continue  # unhashable: SafeConstructor refuses it below
                line = key_node.start_mark.line + 1
                if first is not None:
                    raise _DocumentError(f"duplicate key {_q(key)} at line {line} (first at "
                                         f"line {first})")
                seen[key] = line
        return super().construct_mapping(node, deep=deep)


class _LongNumber:
    """A YAML integer with more digits than any field takes (parsing it would be slow
    or, past 4300 digits, refused by Python): kept as a token that fails validation
    with the field's name."""

    MAX_CHARS = 400  # a float's largest integer has 309 digits

    def __init__(self, text: str):
        self.chars = len(text)

    def __repr__(self) -> str:
        return f"<integer of {self.chars} characters>"


def _construct_int(loader: _Loader, node):
    text = loader.construct_scalar(node)
    if len(text) > _LongNumber.MAX_CHARS:
        return _LongNumber(text)
    return yaml.SafeLoader.construct_yaml_int(loader, node)


_Loader.add_constructor("tag:yaml.org,2002:int", _construct_int)
# YAML 1.1 (PyYAML) reads 1e-3 and 1e9 as strings (a float needs a dot and an
# exponent sign there); strict fields would refuse them. Read them as YAML 1.2 does.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def _expanded_size(node, depth: int, memo: dict[int, int]) -> int:
    """Nodes of ``node`` with every alias expanded; refuses too many or too deep."""
    if depth > MAX_YAML_DEPTH:
        raise _DocumentError(f"nested deeper than {MAX_YAML_DEPTH} levels (or an alias "
                             f"that contains itself)")
    known = memo.get(id(node))
    if known is not None:
        return known
    n = 1
    if isinstance(node, yaml.SequenceNode):
        for child in node.value:
            n += _expanded_size(child, depth + 1, memo)
    elif isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            n += _expanded_size(k, depth + 1, memo) + _expanded_size(v, depth + 1, memo)
    if n > MAX_YAML_NODES:
        raise _DocumentError(f"expands to more than {MAX_YAML_NODES} YAML nodes (aliases)")
    memo[id(node)] = n
    return n


def _load_yaml(text: str) -> Any:
    """One YAML document as plain data, through :class:`_Loader`, size-checked."""
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _expanded_size(node, 0, {})
        return loader.construct_document(node)
    finally:
        loader.dispose()


def _yaml_problem(exc: BaseException) -> tuple[str, str]:
    """(where, problem) of an exception raised while loading YAML."""
    if isinstance(exc, _DocumentError):
        return "", str(exc)
    if isinstance(exc, RecursionError):
        return "", "nested too deeply"
    if isinstance(exc, yaml.YAMLError):
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or (str(exc).splitlines() or ["?"])[0]
        return where, problem
    # ValueError and the like from a scalar's constructor (an int of more than
    # 4300 digits, a date out of range)
    first = (str(exc).splitlines() or [type(exc).__name__])[0]
    return "", f"bad value ({first[:QUOTE_CHARS]})"


_LOAD_ERRORS = (yaml.YAMLError, _DocumentError, RecursionError, ValueError, OverflowError,
                TypeError)


def parse_yaml(text: str, source: str) -> Any:
    """Parse scenario YAML; ScenarioError (naming the line) for anything refused."""
    try:
        return _load_yaml(text)
    except _LOAD_ERRORS as exc:
        where, problem = _yaml_problem(exc)
        label = "" if isinstance(exc, _DocumentError) else "malformed YAML"
        msg = f"{label}{where}: {problem}" if label else problem
        raise ScenarioError(f"{_src(source)}: {msg}") from None


def apply_overrides(data: dict, overrides: list[str], source: str) -> dict:
    """Apply dotted ``KEY=VALUE`` overrides; values are parsed as YAML data."""
    src = _src(source)
    data = copy.deepcopy(data)
    for item in overrides:
        shown = _q(item)
        if "=" not in item:
            raise ScenarioError(f"{src}: --set {shown}: expected KEY=VALUE")
        key, _, text = item.partition("=")
        parts = key.strip().split(".")
        if not all(parts):
            raise ScenarioError(f"{src}: --set {shown}: empty field name")
        try:
            value = _load_yaml(text) if text.strip() else ""
        except _LOAD_ERRORS as exc:
            _, problem = _yaml_problem(exc)
            raise ScenarioError(f"{src}: --set {shown}: value is not plain YAML data "
                                f"({problem})") from None
        _check_path(parts, shown, src)
        node = data
        for p in parts[:-1]:
            nxt = node.get(p)
            if nxt is None:
                nxt = node[p] = {}
            if not isinstance(nxt, dict):
                raise ScenarioError(f"{src}: --set {shown}: {_part(p)} is not a mapping")
            node = nxt
        node[parts[-1]] = value
    return data


def _check_path(parts: list[str], shown: str, src: str) -> None:
    """Reject an override whose dotted path names no scenario field."""
    model: Any = Scenario
    for i, p in enumerate(parts):
        if model is None:
            break
        fields = _known_fields(model)
        if p not in fields:
            where = ".".join(_part(x) for x in parts[: i + 1])
            raise ScenarioError(f"{src}: --set {shown}: unknown field {where}; "
                                f"valid here: {', '.join(sorted(fields))}")
        model = _sub_model(model, p)


def _known_fields(model) -> set[str]:
    if isinstance(model, tuple):  # union of road models
        out: set[str] = set()
        for m in model:
            out |= set(m.model_fields)
        return out
    return set(model.model_fields)


def _sub_model(model, name):
    if isinstance(model, tuple):
        return None
    if model is Scenario and name == "road":
        return (BumpRoad, HighwayRoad, SineRoad)
    ann = model.model_fields[name].annotation
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    return None


def load_scenario(path: str | Path, overrides: list[str] | None = None
                  ) -> tuple[Scenario, str, dict]:
    """Load, override and validate a scenario file.

    Returns the scenario, the file's text and the effective raw data (after
    overrides) for logging.
    """
    source = str(path)
    src = _src(source)
    text = read_scenario_text(path)
    data = parse_yaml(text, source)
    if not isinstance(data, dict):
        validate_scenario(data, source)  # raises with the right message
    overrides = list(overrides or [])
    data = apply_overrides(data, overrides, source)
    try:
        return validate_scenario(data, source), text, data
    except ScenarioError as exc:
        # Say when the offending field came from the command line.
        msg = str(exc)[len(src) + 2:]
        for item in reversed(overrides):
            key = item.partition("=")[0].strip()
            if msg.startswith(key + ":") or msg.startswith(key + "."):
                raise ScenarioError(f"{src}: --set {_q(item)}: {msg}") from None
        raise


def with_overrides(scn: Scenario, overrides: dict) -> Scenario:
    """A copy of ``scn`` with dotted-path fields replaced, validated again.

    Fields the scenario left unset stay unset (so the checks on explicitly set
    fields judge the derived scenario by what its author wrote). A derived
    scenario drops the settings its new controller type or model ignores
    (:data:`IGNORED_BY_DESIGN`; ``k_eq_form`` for a passive multibody run) unless
    ``overrides`` sets them: the passive run compare derives from an active
    scenario, or a plant-LQR search started from a filter-aware file, is then
    valid and records only what it applies.
    """
    data = scn.model_dump(exclude_unset=True)
    for key, value in overrides.items():
        node, obj = data, scn
        parts = key.split(".")
        for p in parts[:-1]:
            obj = getattr(obj, p)
            if p not in node:  # an unset sub-model: start from its current values
                node[p] = obj.model_dump(exclude_unset=True)
            node = node[p]
        node[parts[-1]] = value
    c = data.get("controller", {})
    for fld in IGNORED_BY_DESIGN.get(c.get("type", "passive"), ()):
        if f"controller.{fld}" not in overrides:
            c.pop(fld, None)
    if data.get("model", "linear") == "multibody" and c.get("type", "passive") == "passive" \
            and "k_eq_form" not in overrides:
        data.pop("k_eq_form", None)
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(f"derived scenario {_q(scn.name)} ({_q(overrides)}): "
                            f"{_format_error(exc.errors()[0])}") from None
