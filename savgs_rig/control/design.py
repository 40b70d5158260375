"""The controller a run asks for, as typed data (design and drive), and its synthesis.

:class:`DesignSpec` is what the control layer needs to know of a scenario's
controller (the runner builds it from the scenario: ``runner.design_spec``);
:func:`design_for` turns it into a design on a linear model.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from savgs_rig.hardware.dc_motor import DC_ENCODER_COUNTS
from savgs_rig.hardware.hobby_servo import HobbyServoParameters

if TYPE_CHECKING:
    from savgs_rig.model.linear_model import LinearModel


#: The hobby servo's QP model when the scenario names none: ``torque``, the servo's
#: own torque-driven loop with its rotor inertia and load droop (what
#: ``hardware.hobby_servo`` integrates, and what the bound plans with). It beats the
#: inertia-free ``first_order`` loop on every shipped MPC file on both models
#: (notes/bound-mpc.md, "The default servo model").
DEFAULT_SERVO_MODEL = "torque"


@dataclass(frozen=True)
class MpcSpec:
    """The MPC's settings as the control layer sees them (``runner`` builds them;
    ``control.mpc_link`` uses them).

    Attributes
    ----------
    horizon_s, step_s : float  Horizon and QP step [s] (step a multiple of the control
        period).
    input_weight, angle_weight, soft_weight : float  Fractions of trace(Q) [-].
    max_fallback_share : float  Share of calls past which the run fails [-].
    on_overrun : {"fallback", "count"}
    eps : float  OSQP eps_abs = eps_rel [-].
    preview_s : float or None  Road seen ahead [s]; None: no preview.
    preview_noise_m : float  Error std of each previewed height [m].
    seed : int  The scenario's seed (the preview error's stream).
    servo_model : {"first_order", "torque"}  The hobby servo's QP model
        (``control.mpc_link.actuator_model``; default ``DEFAULT_SERVO_MODEL``).
    cost : {"sampled", "integrated"}  The QP's output cost (``control.qp_model``).
    """

    horizon_s: float
    step_s: float
    input_weight: float = 1e-6
    angle_weight: float = 1e-6
    soft_weight: float = 1e4
    max_fallback_share: float = 0.05
    on_overrun: str = "fallback"
    eps: float = 1e-5
    preview_s: float | None = None
    preview_noise_m: float = 0.0
    seed: int = 0
    servo_model: str = DEFAULT_SERVO_MODEL
    cost: str = "sampled"


#: Design kinds that are an MPC (``control.mpc_link``): no gain, no SAVGS block.
MPC_KINDS = ("mpc", "mpc_preview")


@dataclass(frozen=True)
class DesignSpec:
    """A controller design.

    Attributes
    ----------
    kind : str
        "passive", "lqr" (output-weighted LQR on the plant, SPEC section 4),
        "lqr_filter_aware" (the SAVGS filter and link angle inside the design), "mpc"
        or "mpc_preview" (``control.mpc_link``; the drive's ``mpc`` holds its settings).
    weights : (float, float, float)
        r1, r2, r3 of J = E[r1 y1^2 + r2 y2^2 + r3 y3^2] [1/(m/s^2)^2, 1/m^2, 1/m^2].
    regularisation : float
        Body-velocity weight as a fraction of trace(Q) ("lqr" only) [-].
    cutoff_hz : float
        SAVGS filter cut-off [Hz] ("lqr_filter_aware" uses it in the design).
    link_stroke_weight, command_weight : float or None
        Filter-aware weights on the link angle [1/rad^2] and the link speed command
        [s^2/rad^2]; None: the design's defaults.
    """

    kind: str
    weights: tuple[float, float, float]
    regularisation: float
    cutoff_hz: float
    link_stroke_weight: float | None = None
    command_weight: float | None = None

    @property
    def passive(self) -> bool:
        return self.kind == "passive"


@dataclass(frozen=True)
class DriveSpec:
    """The link drive's own parameters (``runner.Setup.drive_spec`` builds them; used by
    ``control.link_drive.LinkDrive``).

    Attributes
    ----------
    link_range : (float, float)
        Link range from the minimal state [rad].
    cutoff_hz : float
        The SAVGS block's low-pass cut-off [Hz].
    actuator : str
        ``ideal``, ``servo_ideal``, ``dc_thesis``, ``dc_datasheet`` or ``mg996r``
        (``control.link_drive.make_actuator``).
    command_speed_limit : float or None
        Cap on the link speed command [rad/s]; None: the actuator's no-load speed
        (no cap for the ideal actuator).
    nominal_link : float
        Nominal link rotation [rad]: where the link starts, and the filter-aware
        law's reference alpha_0.
    servo : HobbyServoParameters
        The MG996R's parameters (``controller.servo``): all of them for ``mg996r``,
        the supply for ``servo_ideal``; unused by the other actuators.
    encoder_counts : int or None
        Counts per motor turn of the DC motor's encoder (``dc_*`` only); None: the
        exact angle.
    mpc : MpcSpec or None
        The MPC's settings (an MPC design only).
    ideal_speed_limit : float or None
        The ideal actuator's speed limit [rad/s] (``ideal`` only): what its run is
        checked against and the MPC plans within; None: the MG996R's no-load speed.
    """

    link_range: tuple[float, float]
    cutoff_hz: float
    actuator: str
    command_speed_limit: float | None
    nominal_link: float
    servo: HobbyServoParameters = field(default_factory=HobbyServoParameters)
    encoder_counts: int | None = DC_ENCODER_COUNTS
    mpc: MpcSpec | None = None
    ideal_speed_limit: float | None = None


@dataclass(frozen=True)
class MpcDesign:
    """An MPC design: its cost; the controller itself is built by the link drive, which
    knows the actuator and the control period (``control.mpc_link.MpcLink``)."""

    kind: str
    weights: tuple[float, float, float]
    regularisation: float
    K: tuple = ()


def design_for(spec: DesignSpec, lm: LinearModel):
    """The design ``spec`` asks for on ``lm`` (an ``LqrDesign``), or None when passive."""
    # Imported here: synthesis pulls in python-control (about 1 s to import), which a
    # passive run never needs.
    from savgs_rig.control import synthesis

    if spec.kind == "lqr":
        return synthesis.design_lqr(lm, spec.weights, regularisation=spec.regularisation)
    if spec.kind in MPC_KINDS:
        return MpcDesign(kind=spec.kind, weights=spec.weights,
                         regularisation=spec.regularisation)
    if spec.kind == "lqr_filter_aware":
        return synthesis.filter_aware_lqr(lm, spec.weights, spec.cutoff_hz,
                                          link_stroke_weight=spec.link_stroke_weight,
                                          command_weight=spec.command_weight)
    return None
